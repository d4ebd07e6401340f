# Correspondence: the bundled arm scene (config/arm.yaml) -> MuJoCo's MyoArm (myo-sim, the
# composed myotorso_arm_r model), for comparing muscle paths
# (python -m muscle_ros.bench.myoarm_compare; read by muscle_ros.bench.myoarm_compare).
#
# muscles: scene muscle -> MuJoCo spatial tendon.
# joints: scene joint -> MuJoCo hinge, q_mujoco = q_scene + offset (rad). The elbow axes agree
#   to 0.00003 deg and the centres coincide (doc/arm_scene.md); the pronation axis is MoBL's;
#   MoBL's pro_sup 0 is the neutral forearm, the scene's 0 full supination (MoBL -90 deg).
# shoulder: the scene's three shoulder joints (flexion, abduction, rotation: one chain) and
#   MoBL's (elv_angle, shoulder_elv, shoulder_rot, with shoulder1_r2 = -elv_angle from its
#   equality constraint) are different parametrisations of the humerus orientation. For each
#   scene posture the three MuJoCo coordinates are solved so that `body` has, relative to
#   `reference_body`, the orientation the scene's `bone` has relative to `reference_bone`
#   (scene axes = `axes` x MuJoCo axes, ROS = (x, -z, y) of MoBL). Exact to solver precision
#   (the residual is reported); `bounds` keep shoulder_elv >= 0, MoBL's side of the sign.
# girdle: MoBL moves the clavicle and scapula with shoulder_elv (its equality polynomials:
#   the scapulohumeral rhythm); the bundled scene's girdle is fixed. Every MuJoCo joint
#   coupled by an equality polynomial follows it ("follow"), so the glenohumeral centre rises
#   and moves with elevation in MuJoCo only; "frozen" keeps the joints coupled to `driver`
#   at rest (the scene's kinematics) and measures what the fixed girdle costs.
# sweeps: scene joint, degrees; the other scene joints at zero.
muscles:
  brachioradialis: BRD_tendon
  deltoid_anterior: DELT1_tendon
  deltoid_middle: DELT2_tendon
  deltoid_posterior: DELT3_tendon
  pectoralis_major: PECM2_tendon
joints:
  elbow_flexion: {joint: elbow_flexion_r, offset: 0.0}
  forearm_pronation: {joint: pro_sup_r, offset: -1.5707963}
shoulder:
  scene_joints: [shoulder_flexion, shoulder_abduction, shoulder_rotation]
  bone: humerus
  reference_bone: thorax
  body: humerus_r
  reference_body: myoarm_r_root
  joints: [elv_angle_r, shoulder_elv_r, shoulder_rot_r]
  bounds: [[-3.1416, 3.1416], [0.0, 3.1416], [-3.1416, 3.1416]]
  axes: [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
girdle:
  driver: shoulder_elv_r
sweeps:
  - {joint: elbow_flexion, from: 0.0, to: 130.0}
  - {joint: shoulder_flexion, from: 0.0, to: 120.0}
  - {joint: shoulder_abduction, from: 0.0, to: 120.0}
