# Right upper limb: thorax, clavicle, scapula, a 3-DOF shoulder, elbow, forearm, hand;
# ten muscles as action lines with fusiform meshes. Format: doc/scene_format.md;
# how this scene was built: doc/arm_scene.md.
#
# Credit:
# - Muscle paths of biceps, brachialis and triceps and their wrap geometry from OpenSim's
#   arm26 model (Holzbaur et al. 2005, Annals of Biomedical Engineering 33:829–840;
#   OpenSim team; CC BY 3.0): the BIClong, BICshort, BRA, TRIlong and TRIlat path points,
#   the wrap objects BIClonghh, TRIlonghh, TRIlongglen and TRI, the shoulder and elbow
#   centres and the elbow axis.
# - Muscle paths of deltoid, pectoralis major and brachioradialis and their wrap geometry
#   from MyoSuite's MyoArm (myo-sim package; Apache-2.0; MoBL-ARMS lineage): the DELT1-3,
#   PECM2 and BRD sites, its wrap geoms, the clavicle, scapula, radius and hand frames and
#   the humeral rotation and pronation axes.
# The scene was authored from these models; it does not load or need them.
#
# Frame: ROS convention (x forward, y left, z up), metres, at the rest posture (all joints
# zero = anatomical pose: arm hanging at the side, elbow extended, palm forward).
# The world origin is the thorax origin of arm26 (= the MoBL thorax frame): on the midline
# at about the jugular notch (the sternoclavicular joint is 25 mm lateral of it); the right
# shoulder centre is at (-0.0175, -0.17, -0.007), the elbow centre at (-0.0114, -0.1577, -0.2974).
# Converted as ROS = (x, -z, y) of OpenSim/MoBL coordinates (x forward, y up, z right);
# arm26 points relative to its base body; MyoArm points relative to chest_r, moved
# [-0.002, -0.000035, 0.0] m (ROS) so that its shoulder centre lands on arm26's.

frame_id: world

skeleton:
  # every bone frame is parallel to the scene frame at rest (all rpy zero)
  bones: [thorax, clavicle, scapula, shoulder_link1, shoulder_link2, humerus, ulna, radius, hand]
  joints:
    # clavicle frame at the sternoclavicular joint (MyoArm clavicle_r origin)
    - name: sternoclavicular
      type: fixed
      parent: thorax
      child: clavicle
      origin: {xyz: [0.00633, -0.0255, 0.00693], rpy: [0.0, 0.0, 0.0]}
    # scapula frame at the acromioclavicular joint (MyoArm scapula_r origin); the shoulder girdle
    # does not move
    - name: scapulothoracic
      type: fixed
      parent: thorax
      child: scapula
      origin: {xyz: [-0.008, -0.161, 0.027], rpy: [0.0, 0.0, 0.0]}
    # arm26's r_shoulder_elev axis (3.4 deg from the thorax lateral axis -y): + raises the arm
    # forward; lower limit -60 deg (extension), as far as arm26's sweeps are compared
    - name: shoulder_flexion
      type: revolute
      parent: scapula
      child: shoulder_link1
      origin: {xyz: [-0.00955, -0.009, -0.034], rpy: [0.0, 0.0, 0.0]}
      axis: [-0.0588981, -0.998261, 0.0023]
      limit: {lower: -1.0472, upper: 3.1416}
    # about -x (forward axis): + raises the arm sideways, away from the body (-y)
    - name: shoulder_abduction
      type: revolute
      parent: shoulder_link1
      child: shoulder_link2
      origin: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
      axis: [-1.0, 0.0, 0.0]
      limit: {lower: -0.35, upper: 3.1416}
    # about the humeral long axis (MoBL shoulder_rot axis, pointing proximally): + internal
    # rotation
    - name: shoulder_rotation
      type: revolute
      parent: shoulder_link2
      child: humerus
      origin: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
      axis: [0.0048, -0.0424, 0.999089]
      limit: {lower: -1.5708, upper: 1.2217}
    # arm26 r_elbow_flex axis and range: + flexes (forearm comes forward and up)
    - name: elbow_flexion
      type: revolute
      parent: humerus
      child: ulna
      origin: {xyz: [0.0061, 0.0123, -0.2904], rpy: [0.0, 0.0, 0.0]}
      axis: [0.0494, -0.998108, 0.0366]
      limit: {lower: 0.0, upper: 2.2689}
    # MoBL pro_sup axis, radial head towards the distal ulna, pointing proximally: + pronates; 0 =
    # full supination (palm forward) = MoBL pro_sup -90 deg
    - name: forearm_pronation
      type: revolute
      parent: ulna
      child: radius
      origin: {xyz: [0.0004, -0.02, -0.0115], rpy: [0.0, 0.0, 0.0]}
      axis: [-0.017161, 0.119668, 0.992666]
      limit: {lower: 0.0, upper: 3.1416}
    # hand frame at the wrist (MyoArm lunate_r origin, supinated)
    - name: wrist
      type: fixed
      parent: radius
      child: hand
      origin: {xyz: [0.00832, -0.04286, -0.24001], rpy: [0.0, 0.0, 0.0]}

muscles:
  # biceps_long: arm26 BIClong; 14 nodes (5 dynamic), 0.425 m as authored.
  # EA 12 N belly / 850 N tendon. arm26's path points are nodes bound to
  # their bones; dynamic nodes only where the path wraps or crosses the elbow. The tendon
  # segments of a wrapping span take the belly's EA: zero-force length 0, a string that
  # stays taut (a span of stiff tendon between bound nodes goes slack when it shortens,
  # and a slack span has no unique shape; doc/arm_scene.md)
  - name: biceps_long
    belly: {stiffness: 12.0, damping: 0.02}
    tendon: {stiffness: 850.0, damping: 0.1}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.018, tendon_radius: 0.004, rings: 64, sides: 32, elongation: belly, binding: rings}
    range: {shortening: 0.3, lengthening: 0.3}
    nodes:
      - {position: [-0.039235, -0.14795, 0.00347], bone: scapula, dynamic: false}   # 0: BIClong-P1
      - {position: [-0.028945, -0.15639, 0.01391], bone: scapula, dynamic: false}   # 1: BIClong-P2
      - {position: [-0.0219146, -0.160306, 0.01798], bones: {scapula: 0.8, humerus: 0.2}, dynamic: true}   # 2: wraps BIClonghh
      - {position: [-0.0146654, -0.164664, 0.0209435], bones: {scapula: 0.6, humerus: 0.4}, dynamic: true}   # 3: wraps BIClonghh
      - {position: [-0.0074509, -0.169926, 0.0203111], bones: {scapula: 0.4, humerus: 0.6}, dynamic: true}   # 4: wraps BIClonghh
      - {position: [-0.0014632, -0.175209, 0.0162482], bones: {scapula: 0.2, humerus: 0.8}, dynamic: true}   # 5: wraps BIClonghh
      - {position: [0.003765, -0.18028, 0.01093], bone: humerus, dynamic: false}   # 6: BIClong-P3
      - {position: [0.006235, -0.18201, -0.01211], bone: humerus, dynamic: false}   # 7: BIClong-P4
      - {position: [-0.004095, -0.17136, -0.03527], bone: humerus, dynamic: false}   # 8: BIClong-P5
      - {position: [-0.006865, -0.16835, -0.08436], bone: humerus, dynamic: false}   # 9: BIClong-P6
      - {position: [-0.000515, -0.17024, -0.12825], bone: humerus, dynamic: false}   # 10: BIClong-P7
      - {position: [0.005255, -0.1637, -0.1824], bone: humerus, dynamic: false}   # 11: BIClong-P8
      - {position: [0.00066, -0.171595, -0.264095], bones: {humerus: 0.5, radius: 0.5}, dynamic: true}   # 12: elbow crossing (belly/tendon junction)
      - {position: [-0.003935, -0.17949, -0.34579], bone: radius, dynamic: false}   # 13: BIClong-P9
    segments:
      - {tendon: true}   # 0-1
      - {tendon: true, stiffness: 12.0}   # 1-2
      - {tendon: true, stiffness: 12.0}   # 2-3
      - {tendon: true, stiffness: 12.0}   # 3-4
      - {tendon: true, stiffness: 12.0}   # 4-5
      - {tendon: true, stiffness: 12.0}   # 5-6
      - {tendon: true}   # 6-7
      - {tendon: true}   # 7-8
      - {tendon: false}   # 8-9
      - {tendon: false}   # 9-10
      - {tendon: false}   # 10-11
      - {tendon: false}   # 11-12
      - {tendon: true, stiffness: 12.0}   # 12-13
  # biceps_short: arm26 BICshort; 8 nodes (2 dynamic), 0.342 m as authored.
  # EA 9.1 N belly / 1700 N tendon. arm26's path points are nodes bound to
  # their bones; dynamic nodes only where the path wraps or crosses the elbow. The tendon
  # segments of a wrapping span take the belly's EA: zero-force length 0, a string that
  # stays taut (a span of stiff tendon between bound nodes goes slack when it shortens,
  # and a slack span has no unique shape; doc/arm_scene.md)
  - name: biceps_short
    belly: {stiffness: 9.1, damping: 0.02}
    tendon: {stiffness: 1700.0, damping: 0.3}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.016, tendon_radius: 0.004, rings: 64, sides: 32, elongation: belly}
    range: {shortening: 0.3, lengthening: 0.3}
    nodes:
      - {position: [0.004675, -0.13475, -0.01231], bone: scapula, dynamic: false}   # 0: BICshort-P1
      - {position: [-0.007075, -0.14507, -0.04004], bone: scapula, dynamic: false}   # 1: BICshort-P2
      - {position: [-0.006725, -0.15203, -0.0614], bones: {scapula: 0.5, humerus: 0.5}, dynamic: true}   # 2: shoulder crossing
      - {position: [-0.006375, -0.15899, -0.08276], bone: humerus, dynamic: false}   # 3: BICshort-P3
      - {position: [-0.000515, -0.15921, -0.12825], bone: humerus, dynamic: false}   # 4: BICshort-P4
      - {position: [0.005255, -0.1637, -0.1824], bone: humerus, dynamic: false}   # 5: BICshort-P5
      - {position: [0.00066, -0.171595, -0.264095], bones: {humerus: 0.5, radius: 0.5}, dynamic: true}   # 6: elbow crossing (belly/tendon junction)
      - {position: [-0.003935, -0.17949, -0.34579], bone: radius, dynamic: false}   # 7: BICshort-P6
    segments:
      - {tendon: true}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: false}   # 5-6
      - {tendon: true, stiffness: 9.1}   # 6-7
  # brachialis: arm26 BRA; 10 nodes (8 dynamic), 0.148 m as authored.
  # EA 5.7 N belly / 340 N tendon. arm26's path points are nodes bound to
  # their bones; dynamic nodes only where the path wraps or crosses the elbow. The tendon
  # segments of a wrapping span take the belly's EA: zero-force length 0, a string that
  # stays taut (a span of stiff tendon between bound nodes goes slack when it shortens,
  # and a slack span has no unique shape; doc/arm_scene.md)
  - name: brachialis
    belly: {stiffness: 5.7, damping: 0.01}
    tendon: {stiffness: 340.0, damping: 0.06}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.015, tendon_radius: 0.005, rings: 64, sides: 32, elongation: belly}
    range: {shortening: 0.35, lengthening: 0.3}
    nodes:
      - {position: [-0.010745, -0.1664, -0.1809], bone: humerus, dynamic: false}   # 0: BRA-P1
      - {position: [-0.007869, -0.164918, -0.210846], bones: {humerus: 0.7969, ulna: 0.2031}, dynamic: true}   # 1: wraps TRI
      - {position: [-0.0047151, -0.163483, -0.240766], bones: {humerus: 0.5938, ulna: 0.4062}, dynamic: true}   # 2: wraps TRI
      - {position: [-0.0001727, -0.16176, -0.278852], bones: {humerus: 0.3348, ulna: 0.6652}, dynamic: true}   # 3: wraps TRI
      - {position: [0.000859, -0.161405, -0.287055], bones: {humerus: 0.279, ulna: 0.721}, dynamic: true}   # 4: wraps TRI
      - {position: [0.001898, -0.161053, -0.295257], bones: {humerus: 0.2232, ulna: 0.7768}, dynamic: true}   # 5: wraps TRI
      - {position: [0.0017124, -0.1607, -0.303456], bones: {humerus: 0.1674, ulna: 0.8326}, dynamic: true}   # 6: wraps TRI
      - {position: [-0.002027, -0.160197, -0.31073], bones: {humerus: 0.1116, ulna: 0.8884}, dynamic: true}   # 7: wraps TRI
      - {position: [-0.008252, -0.159412, -0.316109], bones: {humerus: 0.0558, ulna: 0.9442}, dynamic: true}   # 8: wraps TRI
      - {position: [-0.014645, -0.1586, -0.3213], bone: ulna, dynamic: false}   # 9: BRA-P2
    segments:
      - {tendon: false}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: false}   # 5-6
      - {tendon: false}   # 6-7
      - {tendon: false}   # 7-8
      - {tendon: true, stiffness: 5.7}   # 8-9
  # triceps_long: arm26 TRIlong; 20 nodes (15 dynamic), 0.278 m as authored.
  # EA 16 N belly / 420 N tendon. arm26's path points are nodes bound to
  # their bones; dynamic nodes only where the path wraps or crosses the elbow. The tendon
  # segments of a wrapping span take the belly's EA: zero-force length 0, a string that
  # stays taut (a span of stiff tendon between bound nodes goes slack when it shortens,
  # and a slack span has no unique shape; doc/arm_scene.md)
  - name: triceps_long
    belly: {stiffness: 16.0, damping: 0.03}
    tendon: {stiffness: 420.0, damping: 0.07}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.02, tendon_radius: 0.005, rings: 64, sides: 32, elongation: belly}
    range: {shortening: 0.3, lengthening: 0.3}
    nodes:
      - {position: [-0.05365, -0.14723, -0.01373], bone: scapula, dynamic: false}   # 0: TRIlong-P1
      - {position: [-0.0532107, -0.14802, -0.0190069], bones: {scapula: 0.951, humerus: 0.049}, dynamic: true}   # 1: wraps TRIlonghh, TRIlongglen
      - {position: [-0.0527713, -0.148811, -0.0242839], bones: {scapula: 0.902, humerus: 0.098}, dynamic: true}   # 2: wraps TRIlonghh, TRIlongglen
      - {position: [-0.052332, -0.149601, -0.0295608], bones: {scapula: 0.853, humerus: 0.147}, dynamic: true}   # 3: wraps TRIlonghh, TRIlongglen
      - {position: [-0.0518927, -0.150392, -0.0348377], bones: {scapula: 0.804, humerus: 0.196}, dynamic: true}   # 4: wraps TRIlonghh, TRIlongglen
      - {position: [-0.0514533, -0.151182, -0.0401147], bones: {scapula: 0.755, humerus: 0.245}, dynamic: true}   # 5: wraps TRIlonghh, TRIlongglen
      - {position: [-0.051014, -0.151973, -0.0453916], bones: {scapula: 0.706, humerus: 0.294}, dynamic: true}   # 6: wraps TRIlonghh, TRIlongglen
      - {position: [-0.0505746, -0.152763, -0.0506685], bones: {scapula: 0.657, humerus: 0.343}, dynamic: true}   # 7: wraps TRIlonghh, TRIlongglen
      - {position: [-0.0501353, -0.153554, -0.0559455], bones: {scapula: 0.608, humerus: 0.392}, dynamic: true}   # 8: wraps TRIlonghh, TRIlongglen
      - {position: [-0.049696, -0.154344, -0.0612224], bones: {scapula: 0.5589, humerus: 0.4411}, dynamic: true}   # 9: wraps TRIlonghh, TRIlongglen
      - {position: [-0.0492566, -0.155135, -0.0664993], bones: {scapula: 0.5099, humerus: 0.4901}, dynamic: true}   # 10: wraps TRIlonghh, TRIlongglen
      - {position: [-0.0467512, -0.159642, -0.0965931], bones: {scapula: 0.2305, humerus: 0.7695}, dynamic: true}   # 11: wraps TRIlonghh, TRIlongglen
      - {position: [-0.044685, -0.16336, -0.12141], bone: humerus, dynamic: false}   # 12: TRIlong-P2
      - {position: [-0.049385, -0.15783, -0.23337], bone: humerus, dynamic: false}   # 13: TRIlong-P3
      - {position: [-0.034975, -0.15792, -0.27457], bone: humerus, dynamic: false}   # 14: TRIlong-P4
      - {position: [-0.034649, -0.15772, -0.277044], bones: {humerus: 0.8, ulna: 0.2}, dynamic: true}   # 15: wraps TRI
      - {position: [-0.034323, -0.15752, -0.279518], bones: {humerus: 0.6, ulna: 0.4}, dynamic: true}   # 16: wraps TRI
      - {position: [-0.033997, -0.15732, -0.281992], bones: {humerus: 0.4, ulna: 0.6}, dynamic: true}   # 17: wraps TRI
      - {position: [-0.033671, -0.15712, -0.284466], bones: {humerus: 0.2, ulna: 0.8}, dynamic: true}   # 18: wraps TRI
      - {position: [-0.033345, -0.15692, -0.28694], bone: ulna, dynamic: false}   # 19: TRIlong-P5
    segments:
      - {tendon: true, stiffness: 16.0}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: false}   # 5-6
      - {tendon: false}   # 6-7
      - {tendon: false}   # 7-8
      - {tendon: false}   # 8-9
      - {tendon: false}   # 9-10
      - {tendon: false}   # 10-11
      - {tendon: false}   # 11-12
      - {tendon: false}   # 12-13
      - {tendon: true}   # 13-14
      - {tendon: true, stiffness: 16.0}   # 14-15
      - {tendon: true, stiffness: 16.0}   # 15-16
      - {tendon: true, stiffness: 16.0}   # 16-17
      - {tendon: true, stiffness: 16.0}   # 17-18
      - {tendon: true, stiffness: 16.0}   # 18-19
  # triceps_lateral: arm26 TRIlat; 9 nodes (4 dynamic), 0.167 m as authored.
  # EA 9.2 N belly / 340 N tendon. arm26's path points are nodes bound to
  # their bones; dynamic nodes only where the path wraps or crosses the elbow. The tendon
  # segments of a wrapping span take the belly's EA: zero-force length 0, a string that
  # stays taut (a span of stiff tendon between bound nodes goes slack when it shortens,
  # and a slack span has no unique shape; doc/arm_scene.md)
  - name: triceps_lateral
    belly: {stiffness: 9.2, damping: 0.02}
    tendon: {stiffness: 340.0, damping: 0.06}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.018, tendon_radius: 0.005, rings: 64, sides: 32, elongation: belly}
    range: {shortening: 0.3, lengthening: 0.4}
    nodes:
      - {position: [-0.023535, -0.17428, -0.13346], bone: humerus, dynamic: false}   # 0: TRIlat-P1
      - {position: [-0.040985, -0.17928, -0.15228], bone: humerus, dynamic: false}   # 1: TRIlat-P2
      - {position: [-0.049385, -0.15783, -0.23337], bone: humerus, dynamic: false}   # 2: TRIlat-P3
      - {position: [-0.034975, -0.15792, -0.27457], bone: humerus, dynamic: false}   # 3: TRIlat-P4
      - {position: [-0.034649, -0.15772, -0.277044], bones: {humerus: 0.8, ulna: 0.2}, dynamic: true}   # 4: wraps TRI
      - {position: [-0.034323, -0.15752, -0.279518], bones: {humerus: 0.6, ulna: 0.4}, dynamic: true}   # 5: wraps TRI
      - {position: [-0.033997, -0.15732, -0.281992], bones: {humerus: 0.4, ulna: 0.6}, dynamic: true}   # 6: wraps TRI
      - {position: [-0.033671, -0.15712, -0.284466], bones: {humerus: 0.2, ulna: 0.8}, dynamic: true}   # 7: wraps TRI
      - {position: [-0.033345, -0.15692, -0.28694], bone: ulna, dynamic: false}   # 8: TRIlat-P5
    segments:
      - {tendon: false}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: true}   # 2-3
      - {tendon: true, stiffness: 9.2}   # 3-4
      - {tendon: true, stiffness: 9.2}   # 4-5
      - {tendon: true, stiffness: 9.2}   # 5-6
      - {tendon: true, stiffness: 9.2}   # 6-7
      - {tendon: true, stiffness: 9.2}   # 7-8
  # brachioradialis: MyoArm BRD; 20 nodes (11 dynamic), 0.331 m as authored = MuJoCo's path at
  # rest. MyoArm's sites (P1 humerus, P2 and P3 radius) are nodes bound to their bones
  # (dynamic: false), as MuJoCo's are; bound nodes on the chords between two sites on one bone
  # (15 mm apart: they give the mesh frames, and a chord on one bone is exact); the elbow
  # span's dynamic nodes lie on the taut path over elbow_brachioradialis at rest, on the side
  # of MuJoCo's side site (doc/arm_scene.md, "Against MyoArm"). EA 7.2 N belly / 1400 N tendon
  - name: brachioradialis
    belly: {stiffness: 7.2, damping: 0.02}
    tendon: {stiffness: 1400.0, damping: 0.2}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.01, tendon_radius: 0.003, rings: 64, sides: 32, elongation: belly}
    range: {shortening: 0.3, lengthening: 0.3}
    nodes:
      - {position: [-0.027345, -0.17223, -0.20663], bone: humerus, dynamic: false}   # 0: BRD-P1
      - {position: [-0.022135, -0.176557, -0.227159], bones: {humerus: 0.9089, radius: 0.0911}, dynamic: true}   # 1: wraps elbow_brachioradialis
      - {position: [-0.016924, -0.180885, -0.247688], bones: {humerus: 0.8177, radius: 0.1823}, dynamic: true}   # 2: wraps elbow_brachioradialis
      - {position: [-0.009817, -0.18679, -0.275696], bones: {humerus: 0.6934, radius: 0.3066}, dynamic: true}   # 3: wraps elbow_brachioradialis
      - {position: [-0.007919, -0.188367, -0.283175], bones: {humerus: 0.6602, radius: 0.3398}, dynamic: true}   # 4: wraps elbow_brachioradialis
      - {position: [-0.006021, -0.189944, -0.290653], bones: {humerus: 0.627, radius: 0.373}, dynamic: true}   # 5: wraps elbow_brachioradialis
      - {position: [-0.004162, -0.191527, -0.29814], bones: {humerus: 0.5938, radius: 0.4062}, dynamic: true}   # 6: wraps elbow_brachioradialis
      - {position: [-0.004407, -0.193423, -0.305755], bones: {humerus: 0.5605, radius: 0.4395}, dynamic: true}   # 7: wraps elbow_brachioradialis
      - {position: [-0.005136, -0.195386, -0.313347], bones: {humerus: 0.5273, radius: 0.4727}, dynamic: true}   # 8: wraps elbow_brachioradialis
      - {position: [-0.005864, -0.197349, -0.320938], bones: {humerus: 0.4941, radius: 0.5059}, dynamic: true}   # 9: wraps elbow_brachioradialis
      - {position: [-0.009942, -0.208397, -0.363661], bones: {humerus: 0.3073, radius: 0.6927}, dynamic: true}   # 10: wraps elbow_brachioradialis
      - {position: [-0.013258, -0.21748, -0.398796], bones: {humerus: 0.1536, radius: 0.8464}, dynamic: true}   # 11: wraps elbow_brachioradialis
      - {position: [-0.016548, -0.226562, -0.433934], bone: radius, dynamic: false}   # 12: BRD-P2
      - {position: [-0.014615, -0.22879, -0.447003], bone: radius, dynamic: false}   # 13: on the chord
      - {position: [-0.012681, -0.231019, -0.460071], bone: radius, dynamic: false}   # 14: on the chord
      - {position: [-0.010747, -0.233247, -0.47314], bone: radius, dynamic: false}   # 15: on the chord
      - {position: [-0.008813, -0.235475, -0.486209], bone: radius, dynamic: false}   # 16: on the chord
      - {position: [-0.006879, -0.237703, -0.499278], bone: radius, dynamic: false}   # 17: on the chord
      - {position: [-0.004945, -0.239931, -0.512346], bone: radius, dynamic: false}   # 18: on the chord
      - {position: [-0.003011, -0.24216, -0.525415], bone: radius, dynamic: false}   # 19: BRD-P3
    segments:   # stiffness and damping from belly / tendon
      - {tendon: false}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: false}   # 5-6
      - {tendon: false}   # 6-7
      - {tendon: false}   # 7-8
      - {tendon: false}   # 8-9
      - {tendon: false}   # 9-10
      - {tendon: false}   # 10-11
      - {tendon: false}   # 11-12
      - {tendon: true}   # 12-13
      - {tendon: true}   # 13-14
      - {tendon: true}   # 14-15
      - {tendon: true}   # 15-16
      - {tendon: true}   # 16-17
      - {tendon: true}   # 17-18
      - {tendon: true}   # 18-19
  # deltoid_anterior: MyoArm DELT1; 17 nodes (7 dynamic), 0.209 m as authored = MuJoCo's path at
  # rest. MyoArm's sites (P4 clavicle, P3 scapula: the via point in front of the humeral head;
  # P2, P1 humerus) are nodes bound to their bones (dynamic: false), bound nodes on the chords
  # P4-P3 (the girdle does not move) and P2-P1, seven dynamic nodes across the shoulder. MuJoCo
  # wraps it over no geom over the compared sweeps, so no field acts on it. The origin span P4-P3
  # and the first segment past P3 are drawn as tendon (that one with the belly's EA: it is in a
  # span with dynamic nodes): the line bends at P3 by 85 deg at rest and up to 130 deg, and a
  # belly radius there turned the mesh inside out (doc/arm_scene.md, "Against MyoArm").
  # EA 7.6 N belly / 600 N tendon
  - name: deltoid_anterior
    belly: {stiffness: 7.6, damping: 0.02}
    tendon: {stiffness: 600.0, damping: 0.1}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.013, tendon_radius: 0.004, rings: 64, sides: 32, elongation: belly}
    range: {shortening: 0.3, lengthening: 0.3}
    nodes:
      - {position: [-0.007665, -0.10571, 0.01799], bone: clavicle, dynamic: false}   # 0: DELT1-P4
      - {position: [-0.000475, -0.115757, 0.014155], bone: clavicle, dynamic: false}   # 1: on the chord
      - {position: [0.006715, -0.125803, 0.01032], bone: clavicle, dynamic: false}   # 2: on the chord
      - {position: [0.013905, -0.13585, 0.006485], bone: clavicle, dynamic: false}   # 3: on the chord
      - {position: [0.021095, -0.145897, 0.00265], bone: clavicle, dynamic: false}   # 4: on the chord
      - {position: [0.028285, -0.155943, -0.001185], bone: clavicle, dynamic: false}   # 5: on the chord
      - {position: [0.035475, -0.16599, -0.00502], bone: scapula, dynamic: false}   # 6: DELT1-P3
      - {position: [0.030876, -0.165976, -0.01818], bones: {scapula: 0.875, humerus: 0.125}, dynamic: true}   # 7: joint crossing
      - {position: [0.026277, -0.165962, -0.03134], bones: {scapula: 0.75, humerus: 0.25}, dynamic: true}   # 8: joint crossing
      - {position: [0.021679, -0.165949, -0.0445], bones: {scapula: 0.625, humerus: 0.375}, dynamic: true}   # 9: joint crossing
      - {position: [0.01708, -0.165935, -0.05766], bones: {scapula: 0.5, humerus: 0.5}, dynamic: true}   # 10: joint crossing
      - {position: [0.012481, -0.165921, -0.07082], bones: {scapula: 0.375, humerus: 0.625}, dynamic: true}   # 11: joint crossing
      - {position: [0.007882, -0.165907, -0.08398], bones: {scapula: 0.25, humerus: 0.75}, dynamic: true}   # 12: joint crossing
      - {position: [0.003284, -0.165894, -0.09714], bones: {scapula: 0.125, humerus: 0.875}, dynamic: true}   # 13: joint crossing
      - {position: [-0.001315, -0.16588, -0.1103], bone: humerus, dynamic: false}   # 14: DELT1-P2
      - {position: [-0.00495, -0.170865, -0.118065], bone: humerus, dynamic: false}   # 15: on the chord
      - {position: [-0.008585, -0.17585, -0.12583], bone: humerus, dynamic: false}   # 16: DELT1-P1
    segments:   # stiffness and damping from belly / tendon
      - {tendon: true}   # 0-1
      - {tendon: true}   # 1-2
      - {tendon: true}   # 2-3
      - {tendon: true}   # 3-4
      - {tendon: true}   # 4-5
      - {tendon: true}   # 5-6
      - {tendon: true, stiffness: 7.6}   # 6-7
      - {tendon: false}   # 7-8
      - {tendon: false}   # 8-9
      - {tendon: false}   # 9-10
      - {tendon: false}   # 10-11
      - {tendon: false}   # 11-12
      - {tendon: false}   # 12-13
      - {tendon: false}   # 13-14
      - {tendon: true}   # 14-15
      - {tendon: true}   # 15-16
  # deltoid_middle: MyoArm DELT2; 7 nodes, 0.208 m as authored.
  # EA 6.9 N belly / 1000 N tendon = about 200 / 3e+04 N/m per segment
  # (mean segment 35 mm; no segment is marked tendon);
  # damping about 15 % of critical for one segment and one node.
  # Its guide node over the greater tubercle: a soft anchor (30 N/m; see doc/arm_scene.md,
  # "The deltoids at full elevation")
  - name: deltoid_middle
    belly: {stiffness: 6.9, damping: 0.01}
    tendon: {stiffness: 1000.0, damping: 0.2}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.015, tendon_radius: 0.004, rings: 64, sides: 32}
    range: {shortening: 0.4, lengthening: 0.3}
    nodes:
      - {position: [-0.01878, -0.1672, 0.02666], bone: scapula, dynamic: false}   # 0: DELT2-P4 (acromion)
      - {position: [-0.00795, -0.18333, 0.02994], bone: scapula, dynamic: true, anchor: 3000.0}   # 1: DELT2-P3 (lateral acromion)
      - {position: [-0.01311, -0.20505, 0.00697], bones: {scapula: 0.7, humerus: 0.3}, dynamic: true}   # 2: over the humeral head
      - {position: [-0.02022, -0.20962, -0.01757], bones: {scapula: 0.5, humerus: 0.5}, dynamic: true, anchor: 30.0}   # 3: guide node over the greater tubercle (replaces DELT2-P2); a soft via point (see doc/arm_scene.md)
      - {position: [-0.01779, -0.19828, -0.05942], bones: {scapula: 0.2, humerus: 0.8}, dynamic: true}   # 4: belly
      - {position: [-0.01536, -0.18694, -0.10126], bone: humerus, dynamic: true}   # 5: belly
      - {position: [-0.01294, -0.1756, -0.14311], bone: humerus, dynamic: false}   # 6: DELT2-P1 (deltoid tuberosity)
    segments:   # stiffness and damping from belly / tendon
      - {tendon: false}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: false}   # 5-6
  # deltoid_posterior: MyoArm DELT3; 7 nodes, 0.154 m as authored.
  # EA 5.2 N belly / 760 N tendon = about 200 / 3e+04 N/m per segment
  # (mean segment 26 mm; no segment is marked tendon);
  # damping about 15 % of critical for one segment and one node.
  # DELT3-P2: a soft anchor (5 N/m; doc/arm_scene.md); with 3000 N/m the belly
  # segments collapsed onto it (zero length, volume ratio -0.47 .. 5.66) when the arm is raised.
  # Its last segment is belly, not tendon: near full abduction origin and insertion come within
  # a third of the rest length, and a stiff 25 mm tendon left all of that shortening to the
  # belly (elongation 0.01, the bulged mesh folding over itself). Belly radius 11 mm (13 for
  # the anterior part): there the belly still shortens to a quarter, and 13 mm x 1/sqrt(e)
  # folded over its 6 mm segments at a 24 deg bend
  - name: deltoid_posterior
    belly: {stiffness: 5.2, damping: 0.01}
    tendon: {stiffness: 760.0, damping: 0.1}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.011, tendon_radius: 0.004, rings: 64, sides: 32}
    range: {shortening: 0.3, lengthening: 0.4}
    nodes:
      - {position: [-0.06372, -0.13588, 0.02822], bone: scapula, dynamic: false}   # 0: DELT3-P1 (spine of the scapula)
      - {position: [-0.07209, -0.1546, 0.01118], bone: scapula, dynamic: true}   # 1: belly
      - {position: [-0.08047, -0.17333, -0.00585], bone: scapula, dynamic: true, anchor: 5.0}   # 2: DELT3-P2 (behind the humeral head); a soft via point (see doc/arm_scene.md)
      - {position: [-0.06422, -0.17511, -0.02514], bones: {scapula: 0.6, humerus: 0.4}, dynamic: true}   # 3: shoulder crossing
      - {position: [-0.04797, -0.17689, -0.04444], bones: {scapula: 0.4, humerus: 0.6}, dynamic: true}   # 4: belly
      - {position: [-0.03173, -0.17867, -0.06373], bone: humerus, dynamic: true}   # 5: belly
      - {position: [-0.01549, -0.18045, -0.08302], bone: humerus, dynamic: false}   # 6: DELT3-P3 (deltoid tuberosity)
    segments:   # stiffness and damping from belly / tendon
      - {tendon: false}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: false}   # 5-6 (belly: see above)
  # pectoralis_major: MyoArm PECM2 (its sternocostal part stands for the whole muscle); 13 nodes
  # (5 dynamic), 0.164 m as authored = MuJoCo's path at rest. MyoArm's sites (P4, P3 thorax; P2,
  # P1 humerus) are nodes bound to their bones (dynamic: false), bound nodes on the chord P4-P3,
  # five dynamic nodes across the shoulder. MuJoCo wraps none of its three geoms over the
  # compared sweeps, so no field acts on it (the two designed attractive fields are gone: they
  # pulled the line off MuJoCo's chord). Tendon radius 3 mm: the insertion segment P2-P1 (9 mm)
  # bends up to 154 deg in external rotation, and a 5 mm tendon turned inside out there
  - name: pectoralis_major
    belly: {stiffness: 5.1, damping: 0.01}
    tendon: {stiffness: 560.0, damping: 0.1}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.018, tendon_radius: 0.003, rings: 64, sides: 32, elongation: belly}
    range: {shortening: 0.3, lengthening: 0.4}
    nodes:
      - {position: [0.02569, -0.022745, -0.04498], bone: thorax, dynamic: false}   # 0: PECM2-P4
      - {position: [0.026334, -0.037613, -0.043828], bone: thorax, dynamic: false}   # 1: on the chord
      - {position: [0.026978, -0.052481, -0.042676], bone: thorax, dynamic: false}   # 2: on the chord
      - {position: [0.027622, -0.067349, -0.041524], bone: thorax, dynamic: false}   # 3: on the chord
      - {position: [0.028266, -0.082217, -0.040372], bone: thorax, dynamic: false}   # 4: on the chord
      - {position: [0.02891, -0.097085, -0.03922], bone: thorax, dynamic: false}   # 5: PECM2-P3
      - {position: [0.024595, -0.109341, -0.040489], bones: {thorax: 0.8333, humerus: 0.1667}, dynamic: true}   # 6: joint crossing
      - {position: [0.02028, -0.121598, -0.041757], bones: {thorax: 0.6667, humerus: 0.3333}, dynamic: true}   # 7: joint crossing
      - {position: [0.015965, -0.133854, -0.043026], bones: {thorax: 0.5, humerus: 0.5}, dynamic: true}   # 8: joint crossing
      - {position: [0.011649, -0.146111, -0.044295], bones: {thorax: 0.3333, humerus: 0.6667}, dynamic: true}   # 9: joint crossing
      - {position: [0.007334, -0.158367, -0.045563], bones: {thorax: 0.1667, humerus: 0.8333}, dynamic: true}   # 10: joint crossing
      - {position: [0.003019, -0.170624, -0.046832], bone: humerus, dynamic: false}   # 11: PECM2-P2
      - {position: [-0.004805, -0.17785, -0.04989], bone: humerus, dynamic: false}   # 12: PECM2-P1
    segments:   # stiffness and damping from belly / tendon
      - {tendon: false}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: false}   # 5-6
      - {tendon: false}   # 6-7
      - {tendon: false}   # 7-8
      - {tendon: false}   # 8-9
      - {tendon: false}   # 9-10
      - {tendon: false}   # 10-11
      - {tendon: true}   # 11-12

fields:
  # arm26 WrapCylinder 'TRIlongglen' on base, r 3 mm, length 30 mm, quadrant x; a surface wrap: the line lies on arm26's surface
  - name: glenoid_triceps
    shape: capsule
    effect: repel
    bone: scapula
    centre: [-0.043905, -0.1478, -0.0039]
    radius: 0.003
    half_length: 0.021
    rpy: [3.10233, -0.349878, -2.45812]
    strength: 30000
    influence: 0.0015
    wrap: surface
    muscles: [triceps_long]
  # arm26 WrapEllipsoid 'TRIlonghh' on r_humerus, radii 35, 20, 20 mm, quadrant z; a surface wrap: the line lies on arm26's surface
  - name: humeral_head_triceps
    shape: ellipsoid
    effect: repel
    bone: humerus
    centre: [-0.025345, -0.1686, -0.0111]
    radii: [0.035, 0.02, 0.02]
    rpy: [1.67331, 0.459531, -2.23767]
    strength: 30000
    influence: 0.004
    wrap: surface
    muscles: [triceps_long]
  # arm26 WrapEllipsoid 'BIClonghh' on r_humerus, radii 25, 20, 20 mm, quadrant -y; a surface wrap: the line lies on arm26's surface
  - name: humeral_head_biceps
    shape: ellipsoid
    effect: repel
    bone: humerus
    centre: [-0.014245, -0.1703, 0.0003]
    radii: [0.025, 0.02, 0.02]
    rpy: [-1.05794, -0.0809459, 1.26274]
    strength: 30000
    influence: 0.004
    wrap: surface
    muscles: [biceps_long]
  # arm26 WrapCylinder 'TRI' on r_humerus, r 16 mm, length 50 mm, quadrant all; a surface wrap: the line lies on arm26's surface
  - name: elbow_cylinder
    shape: capsule
    effect: repel
    bone: humerus
    centre: [-0.014745, -0.1631, -0.2989]
    radius: 0.016
    half_length: 0.057
    rpy: [1.42895, -0.154331, 0.0156026]
    strength: 30000
    influence: 0.004
    wrap: surface
    muscles: [triceps_long, triceps_lateral, brachialis]
  # MyoArm sphere Deltoid2_ellipsoid_DELT2 (scapula_r), r 29.7 mm, centred on the humeral head.
  # MyoArm wraps DELT2 over it; here it holds the middle and posterior deltoid lines off the head
  - name: humeral_head_deltoid
    shape: ellipsoid
    effect: repel
    bone: scapula
    centre: [-0.02022, -0.17375, -0.00757]
    radii: [0.02973, 0.02973, 0.02973]
    rpy: [0.0, 0.0, 0.0]
    strength: 1.0e+4
    influence: 0.004
    muscles: [deltoid_middle, deltoid_posterior]
  # MyoArm sphere Delt3_torus (scapula_r), r 40 mm: keeps DELT3 off the back of the scapula
  - name: scapula_deltoid_posterior
    shape: ellipsoid
    effect: repel
    bone: scapula
    centre: [-0.10529, -0.124, -0.0158]
    radii: [0.04, 0.04, 0.04]
    rpy: [0.0, 0.0, 0.0]
    strength: 1.0e+4
    influence: 0.004
    muscles: [deltoid_posterior]
  # MyoArm cylinder ElbowBICBRD_ellipsoid_wrap (humerus_r), r 15 mm, half-length 100 mm; BRD wraps
  # it. A surface wrap: the line lies on MyoArm's surface; the capsule reaches two radii past the
  # cylinder's ends (MuJoCo wraps the infinite cylinder)
  - name: elbow_brachioradialis
    shape: capsule
    effect: repel
    bone: humerus
    centre: [-0.015645, -0.224, -0.296]
    radius: 0.015
    half_length: 0.13
    rpy: [1.44338, -0.012881, 0.140313]
    strength: 30000
    influence: 0.004
    wrap: surface
    muscles: [brachioradialis]

solver:
  mode: quasi_static
  tolerance: 1.0e-6
  max_iterations: 100   # converged muscles stop iterating: only the few slow ones use it
  time_step: 0.002
  max_gap: 0.1
