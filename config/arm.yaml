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
    # about -y (thorax lateral axis): + raises the arm forward; arm26 r_shoulder_elev is the same
    # motion
    - name: shoulder_flexion
      type: revolute
      parent: scapula
      child: shoulder_link1
      origin: {xyz: [-0.00955, -0.009, -0.034], rpy: [0.0, 0.0, 0.0]}
      axis: [0.0, -1.0, 0.0]
      limit: {lower: -1.0, upper: 3.1416}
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
  # biceps_long: arm26 BIClong; 12 nodes, 0.429 m as authored.
  # EA 12 N belly / 850 N tendon = about 200 / 3e+04 N/m per segment
  # (mean belly segment 58 mm, tendon segment 28 mm);
  # damping about 15 % of critical for one segment and one node
  - name: biceps_long
    belly: {stiffness: 12.0, damping: 0.02}
    tendon: {stiffness: 850.0, damping: 0.1}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.018, tendon_radius: 0.004, rings: 64, sides: 32}
    range: {shortening: 0.3, lengthening: 0.3}
    nodes:
      - {position: [-0.03923, -0.14795, 0.00347], bone: scapula, dynamic: false}   # 0: BIClong-P1 (supraglenoid tubercle)
      - {position: [-0.02894, -0.15639, 0.01391], bone: scapula, dynamic: true, anchor: 3000.0}   # 1: BIClong-P2
      - {position: [-0.01729, -0.16259, 0.02336], bones: {scapula: 0.5, humerus: 0.5}, dynamic: true}   # 2: BIClonghh wrap (tangent point 1 at rest)
      - {position: [-0.004, -0.17233, 0.02198], bones: {scapula: 0.25, humerus: 0.75}, dynamic: true}   # 3: BIClonghh wrap (tangent point 2 at rest)
      - {position: [0.00376, -0.18028, 0.01093], bone: humerus, dynamic: true, anchor: 3000.0}   # 4: BIClong-P3
      - {position: [0.00623, -0.18201, -0.01211], bone: humerus, dynamic: true, anchor: 3000.0}   # 5: BIClong-P4
      - {position: [-0.0041, -0.17136, -0.03527], bone: humerus, dynamic: true}   # 6: BIClong-P5
      - {position: [-0.00687, -0.16835, -0.08436], bone: humerus, dynamic: true}   # 7: BIClong-P6
      - {position: [-0.00052, -0.17024, -0.12825], bone: humerus, dynamic: true}   # 8: BIClong-P7
      - {position: [0.00525, -0.1637, -0.1824], bone: humerus, dynamic: true}   # 9: BIClong-P8
      - {position: [0.00066, -0.1716, -0.2641], bones: {humerus: 0.5, radius: 0.5}, dynamic: true}   # 10: elbow crossing (belly/tendon junction)
      - {position: [-0.00394, -0.17949, -0.34579], bone: radius, dynamic: false}   # 11: BIClong-P9 (radial tuberosity)
    segments:   # stiffness and damping from belly / tendon
      - {tendon: true}   # 0-1
      - {tendon: true}   # 1-2
      - {tendon: true}   # 2-3
      - {tendon: true}   # 3-4
      - {tendon: true}   # 4-5
      - {tendon: true}   # 5-6
      - {tendon: false}   # 6-7
      - {tendon: false}   # 7-8
      - {tendon: false}   # 8-9
      - {tendon: false}   # 9-10
      - {tendon: true}   # 10-11
  # biceps_short: arm26 BICshort; 8 nodes, 0.342 m as authored.
  # EA 9.1 N belly / 1700 N tendon = about 200 / 3e+04 N/m per segment
  # (mean belly segment 46 mm, tendon segment 57 mm);
  # damping about 15 % of critical for one segment and one node
  - name: biceps_short
    belly: {stiffness: 9.1, damping: 0.02}
    tendon: {stiffness: 1700.0, damping: 0.3}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.016, tendon_radius: 0.004, rings: 64, sides: 32}
    range: {shortening: 0.3, lengthening: 0.3}
    nodes:
      - {position: [0.00468, -0.13475, -0.01231], bone: scapula, dynamic: false}   # 0: BICshort-P1 (coracoid process)
      - {position: [-0.00707, -0.14507, -0.04004], bone: scapula, dynamic: true, anchor: 3000.0}   # 1: BICshort-P2
      - {position: [-0.00673, -0.15203, -0.0614], bones: {scapula: 0.5, humerus: 0.5}, dynamic: true}   # 2: shoulder crossing
      - {position: [-0.00638, -0.15899, -0.08276], bone: humerus, dynamic: true}   # 3: BICshort-P3
      - {position: [-0.00052, -0.15921, -0.12825], bone: humerus, dynamic: true}   # 4: BICshort-P4
      - {position: [0.00525, -0.1637, -0.1824], bone: humerus, dynamic: true}   # 5: BICshort-P5
      - {position: [0.00066, -0.1716, -0.2641], bones: {humerus: 0.5, radius: 0.5}, dynamic: true}   # 6: elbow crossing (belly/tendon junction)
      - {position: [-0.00394, -0.17949, -0.34579], bone: radius, dynamic: false}   # 7: BICshort-P6 (radial tuberosity)
    segments:   # stiffness and damping from belly / tendon
      - {tendon: true}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: false}   # 5-6
      - {tendon: true}   # 6-7
  # brachialis: arm26 BRA; 7 nodes, 0.153 m as authored.
  # EA 5.7 N belly / 340 N tendon = about 200 / 3e+04 N/m per segment
  # (mean belly segment 28 mm, tendon segment 11 mm);
  # damping about 15 % of critical for one segment and one node
  - name: brachialis
    belly: {stiffness: 5.7, damping: 0.01}
    tendon: {stiffness: 340.0, damping: 0.06}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.015, tendon_radius: 0.005, rings: 64, sides: 32}
    range: {shortening: 0.35, lengthening: 0.3}
    nodes:
      - {position: [-0.01075, -0.1664, -0.1809], bone: humerus, dynamic: false}   # 0: BRA-P1 (anterior distal humerus)
      - {position: [-0.0051, -0.16403, -0.22644], bone: humerus, dynamic: true}   # 1: belly
      - {position: [0.00211, -0.16206, -0.27178], bone: humerus, dynamic: true}   # 2: belly
      - {position: [0.00676, -0.16121, -0.29887], bones: {humerus: 0.75, ulna: 0.25}, dynamic: true}   # 3: TRI cylinder wrap (tangent point 1 at rest)
      - {position: [0.004, -0.16084, -0.30988], bones: {humerus: 0.5, ulna: 0.5}, dynamic: true}   # 4: TRI cylinder wrap
      - {position: [-0.00385, -0.16007, -0.31806], bones: {humerus: 0.25, ulna: 0.75}, dynamic: true}   # 5: TRI cylinder wrap (tangent point 2 at rest)
      - {position: [-0.01465, -0.1586, -0.3213], bone: ulna, dynamic: false}   # 6: BRA-P2 (ulnar tuberosity)
    segments:   # stiffness and damping from belly / tendon
      - {tendon: false}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: true}   # 5-6
  # triceps_long: arm26 TRIlong; 10 nodes, 0.278 m as authored.
  # EA 16 N belly / 420 N tendon = about 250 / 3e+04 N/m per segment
  # (mean belly segment 64 mm, tendon segment 14 mm);
  # damping about 15 % of critical for one segment and one node
  - name: triceps_long
    belly: {stiffness: 16.0, damping: 0.03}
    tendon: {stiffness: 420.0, damping: 0.07}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.02, tendon_radius: 0.005, rings: 64, sides: 32}
    range: {shortening: 0.3, lengthening: 0.3}
    nodes:
      - {position: [-0.05365, -0.14723, -0.01373], bone: scapula, dynamic: false}   # 0: TRIlong-P1 (infraglenoid tubercle)
      - {position: [-0.05174, -0.15117, -0.0415], bones: {scapula: 0.5, humerus: 0.5}, dynamic: true}   # 1: shoulder crossing, behind the humeral head
      - {position: [-0.04808, -0.15733, -0.08143], bones: {scapula: 0.2, humerus: 0.8}, dynamic: true}   # 2: belly
      - {position: [-0.04469, -0.16336, -0.12141], bone: humerus, dynamic: true}   # 3: TRIlong-P2
      - {position: [-0.04938, -0.15783, -0.23337], bone: humerus, dynamic: true}   # 4: TRIlong-P3
      - {position: [-0.04458, -0.15786, -0.2471], bone: humerus, dynamic: true}   # 5: distal tendon
      - {position: [-0.03978, -0.15789, -0.26084], bones: {humerus: 0.8, ulna: 0.2}, dynamic: true}   # 6: distal tendon
      - {position: [-0.03498, -0.15792, -0.27457], bones: {humerus: 0.7, ulna: 0.3}, dynamic: true}   # 7: TRIlong-P4 (above the olecranon fossa)
      - {position: [-0.03416, -0.15742, -0.28075], bones: {humerus: 0.4, ulna: 0.6}, dynamic: true}   # 8: over the TRI cylinder in flexion
      - {position: [-0.03334, -0.15692, -0.28694], bone: ulna, dynamic: false}   # 9: TRIlong-P5 (olecranon)
    segments:   # stiffness and damping from belly / tendon
      - {tendon: true}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: true}   # 4-5
      - {tendon: true}   # 5-6
      - {tendon: true}   # 6-7
      - {tendon: true}   # 7-8
      - {tendon: true}   # 8-9
  # triceps_lateral: arm26 TRIlat; 9 nodes, 0.167 m as authored.
  # EA 9.2 N belly / 340 N tendon = about 250 / 3e+04 N/m per segment
  # (mean belly segment 37 mm, tendon segment 11 mm);
  # damping about 15 % of critical for one segment and one node
  - name: triceps_lateral
    belly: {stiffness: 9.2, damping: 0.02}
    tendon: {stiffness: 340.0, damping: 0.06}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.018, tendon_radius: 0.005, rings: 64, sides: 32}
    range: {shortening: 0.3, lengthening: 0.4}
    nodes:
      - {position: [-0.02354, -0.17428, -0.13346], bone: humerus, dynamic: false}   # 0: TRIlat-P1 (posterior humerus)
      - {position: [-0.04099, -0.17928, -0.15228], bone: humerus, dynamic: true}   # 1: TRIlat-P2
      - {position: [-0.04519, -0.16855, -0.19283], bone: humerus, dynamic: true}   # 2: belly
      - {position: [-0.04938, -0.15783, -0.23337], bone: humerus, dynamic: true}   # 3: TRIlat-P3
      - {position: [-0.04458, -0.15786, -0.2471], bone: humerus, dynamic: true}   # 4: distal tendon
      - {position: [-0.03978, -0.15789, -0.26084], bones: {humerus: 0.8, ulna: 0.2}, dynamic: true}   # 5: distal tendon
      - {position: [-0.03498, -0.15792, -0.27457], bones: {humerus: 0.7, ulna: 0.3}, dynamic: true}   # 6: TRIlat-P4 (above the olecranon fossa)
      - {position: [-0.03416, -0.15742, -0.28075], bones: {humerus: 0.4, ulna: 0.6}, dynamic: true}   # 7: over the TRI cylinder in flexion
      - {position: [-0.03334, -0.15692, -0.28694], bone: ulna, dynamic: false}   # 8: TRIlat-P5 (olecranon)
    segments:   # stiffness and damping from belly / tendon
      - {tendon: false}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: true}   # 3-4
      - {tendon: true}   # 4-5
      - {tendon: true}   # 5-6
      - {tendon: true}   # 6-7
      - {tendon: true}   # 7-8
  # brachioradialis: MyoArm BRD; 8 nodes, 0.333 m as authored.
  # EA 7.2 N belly / 1400 N tendon = about 150 / 3e+04 N/m per segment
  # (mean belly segment 48 mm, tendon segment 47 mm);
  # damping about 15 % of critical for one segment and one node
  - name: brachioradialis
    belly: {stiffness: 7.2, damping: 0.02}
    tendon: {stiffness: 1400.0, damping: 0.2}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.01, tendon_radius: 0.003, rings: 64, sides: 32}
    range: {shortening: 0.3, lengthening: 0.3}
    nodes:
      - {position: [-0.02735, -0.17223, -0.20663], bone: humerus, dynamic: false}   # 0: BRD-P1 (lateral supracondylar ridge)
      - {position: [-0.01107, -0.18314, -0.25997], bone: humerus, dynamic: true}   # 1: belly
      - {position: [0.00017, -0.19068, -0.29688], bones: {humerus: 0.6, radius: 0.4}, dynamic: true}   # 2: ElbowBICBRD wrap (tangent point 1 at rest)
      - {position: [-0.00275, -0.19792, -0.32484], bones: {humerus: 0.4, radius: 0.6}, dynamic: true}   # 3: ElbowBICBRD wrap (tangent point 2 at rest)
      - {position: [-0.01004, -0.21228, -0.37933], bone: radius, dynamic: true}   # 4: belly
      - {position: [-0.01655, -0.22656, -0.43393], bone: radius, dynamic: true}   # 5: BRD-P2
      - {position: [-0.00978, -0.23436, -0.47967], bone: radius, dynamic: true}   # 6: distal tendon
      - {position: [-0.00301, -0.24216, -0.52542], bone: radius, dynamic: false}   # 7: BRD-P3 (radial styloid)
    segments:   # stiffness and damping from belly / tendon
      - {tendon: false}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: true}   # 5-6
      - {tendon: true}   # 6-7
  # deltoid_anterior: MyoArm DELT1; 7 nodes, 0.209 m as authored.
  # EA 7.6 N belly / 600 N tendon = about 200 / 3e+04 N/m per segment
  # (mean belly segment 38 mm, tendon segment 20 mm);
  # damping about 15 % of critical for one segment and one node.
  # Its scapular via point is held by a soft anchor (30 N/m, not 3000): at full elevation the
  # humerus carries the insertion above the acromion and a stiff via point folded the line back
  # on itself (bends up to 145 deg, mesh volume -12 %); a soft one yields to the line's tension
  - name: deltoid_anterior
    belly: {stiffness: 7.6, damping: 0.02}
    tendon: {stiffness: 600.0, damping: 0.1}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.013, tendon_radius: 0.004, rings: 64, sides: 32}
    range: {shortening: 0.3, lengthening: 0.3}
    nodes:
      - {position: [-0.00767, -0.10571, 0.01799], bone: clavicle, dynamic: false}   # 0: DELT1-P4 (lateral third of the clavicle)
      - {position: [0.0139, -0.13585, 0.00648], bone: clavicle, dynamic: true}   # 1: belly
      - {position: [0.03547, -0.16599, -0.00502], bone: scapula, dynamic: true, anchor: 30.0}   # 2: DELT1-P3 (via point in front of the humeral head); a soft via point (see doc/arm_scene.md)
      - {position: [0.02321, -0.16595, -0.04011], bones: {scapula: 0.5, humerus: 0.5}, dynamic: true}   # 3: shoulder crossing
      - {position: [0.01095, -0.16592, -0.07521], bones: {scapula: 0.2, humerus: 0.8}, dynamic: true}   # 4: belly
      - {position: [-0.00132, -0.16588, -0.1103], bone: humerus, dynamic: true, anchor: 3000.0}   # 5: DELT1-P2
      - {position: [-0.00859, -0.17585, -0.12583], bone: humerus, dynamic: false}   # 6: DELT1-P1 (deltoid tuberosity)
    segments:   # stiffness and damping from belly / tendon
      - {tendon: false}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: true}   # 5-6
  # deltoid_middle: MyoArm DELT2; 7 nodes, 0.208 m as authored.
  # EA 6.9 N belly / 1000 N tendon = about 200 / 3e+04 N/m per segment
  # (mean segment 35 mm; no segment is marked tendon);
  # damping about 15 % of critical for one segment and one node.
  # Its guide node over the greater tubercle: a soft anchor (30 N/m), as for deltoid_anterior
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
  # DELT3-P2: a soft anchor (10 N/m), as for deltoid_anterior; with 3000 N/m the belly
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
      - {position: [-0.08047, -0.17333, -0.00585], bone: scapula, dynamic: true, anchor: 10.0}   # 2: DELT3-P2 (behind the humeral head); a soft via point (see doc/arm_scene.md)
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
  # pectoralis_major: MyoArm PECM2; 8 nodes, 0.164 m as authored.
  # EA 5.1 N belly / 560 N tendon = about 200 / 3e+04 N/m per segment
  # (mean belly segment 25 mm, tendon segment 19 mm);
  # damping about 15 % of critical for one segment and one node
  - name: pectoralis_major
    belly: {stiffness: 5.1, damping: 0.01}
    tendon: {stiffness: 560.0, damping: 0.1}
    node_mass: 0.01
    pretension: 1.0
    mesh: {profile: fusiform, belly_radius: 0.018, tendon_radius: 0.005, rings: 64, sides: 32}
    range: {shortening: 0.3, lengthening: 0.4}
    nodes:
      - {position: [0.02569, -0.02275, -0.04498], bone: thorax, dynamic: false}   # 0: PECM2-P4 (sternum)
      - {position: [0.02676, -0.04753, -0.04306], bone: thorax, dynamic: true}   # 1: on the chest
      - {position: [0.02784, -0.07231, -0.04114], bone: thorax, dynamic: true}   # 2: on the chest
      - {position: [0.02891, -0.09708, -0.03922], bone: thorax, dynamic: true}   # 3: PECM2-P3 (chest wall)
      - {position: [0.02028, -0.1216, -0.04176], bones: {thorax: 0.7, humerus: 0.3}, dynamic: true}   # 4: anterior axillary fold
      - {position: [0.01165, -0.14611, -0.04429], bones: {thorax: 0.4, humerus: 0.6}, dynamic: true}   # 5: anterior axillary fold
      - {position: [0.00302, -0.17062, -0.04683], bone: humerus, dynamic: true}   # 6: PECM2-P2
      - {position: [-0.00481, -0.17785, -0.04989], bone: humerus, dynamic: false}   # 7: PECM2-P1 (crest of the greater tubercle)
    segments:   # stiffness and damping from belly / tendon
      - {tendon: false}   # 0-1
      - {tendon: false}   # 1-2
      - {tendon: false}   # 2-3
      - {tendon: false}   # 3-4
      - {tendon: false}   # 4-5
      - {tendon: true}   # 5-6
      - {tendon: true}   # 6-7

fields:
  # arm26 WrapEllipsoid BIClonghh (r_humerus): the long-head tendon over the humeral head
  - name: humeral_head_biceps
    shape: ellipsoid
    effect: repel
    bone: humerus
    centre: [-0.01425, -0.1703, 0.0003]
    radii: [0.025, 0.02, 0.02]
    rpy: [-1.05794, -0.08095, 1.26274]
    strength: 1.0e+4
    influence: 0.0025
    muscles: [biceps_long]
  # arm26 WrapEllipsoid TRIlonghh (r_humerus): the long head behind the humeral head
  - name: humeral_head_triceps
    shape: ellipsoid
    effect: repel
    bone: humerus
    centre: [-0.02534, -0.1686, -0.0111]
    radii: [0.035, 0.02, 0.02]
    rpy: [1.67331, 0.45953, -2.23767]
    strength: 1.0e+4
    influence: 0.004
    muscles: [triceps_long]
  # arm26 WrapCylinder TRIlongglen (base = scapula), r 3 mm, length 30 mm
  - name: glenoid_triceps
    shape: capsule
    effect: repel
    bone: scapula
    centre: [-0.0439, -0.1478, -0.0039]
    radius: 0.003
    half_length: 0.015
    rpy: [3.10233, -0.34988, -2.45812]
    strength: 1.0e+4
    influence: 0.002
    muscles: [triceps_long]
  # arm26 WrapCylinder TRI (r_humerus), r 16 mm; arm26 gives it TRIlong, TRIlat, TRImed, BRA. A
  # capsule with a long half-length (60 mm instead of 25 mm) stands in for the cylinder
  - name: elbow_cylinder
    shape: capsule
    effect: repel
    bone: humerus
    centre: [-0.01475, -0.1631, -0.2989]
    radius: 0.016
    half_length: 0.06
    rpy: [1.42895, -0.15433, 0.0156]
    strength: 1.0e+4
    influence: 0.004
    muscles: [triceps_long, triceps_lateral, brachialis]
  # MyoArm sphere Deltoid2_ellipsoid_DELT2 (scapula_r), r 29.7 mm, centred on the humeral head.
  # MyoArm wraps DELT2 over it; here it holds all three deltoid lines off the head
  - name: humeral_head_deltoid
    shape: ellipsoid
    effect: repel
    bone: scapula
    centre: [-0.02022, -0.17375, -0.00757]
    radii: [0.02973, 0.02973, 0.02973]
    rpy: [0.0, 0.0, 0.0]
    strength: 1.0e+4
    influence: 0.004
    muscles: [deltoid_anterior, deltoid_middle, deltoid_posterior]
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
  # MyoArm cylinder ElbowBICBRD_ellipsoid_wrap (humerus_r), r 15 mm; BRD wraps it. MuJoCo wraps an
  # infinite cylinder: a capsule of half-length 60 mm (MyoArm: 100 mm) covers the BRD path
  - name: elbow_brachioradialis
    shape: capsule
    effect: repel
    bone: humerus
    centre: [-0.01565, -0.224, -0.296]
    radius: 0.015
    half_length: 0.06
    rpy: [1.44338, -0.01288, 0.14031]
    strength: 1.0e+4
    influence: 0.004
    muscles: [brachioradialis]
  # designed (paper fig. 1): a slender ellipsoid along the sternal half of the line, bound to the
  # thorax; the line runs inside it at rest and is pulled back when it would leave it (it keeps
  # the line on the chest wall instead of cutting the chord into the chest)
  - name: pectoral_chest
    shape: ellipsoid
    effect: attract
    bone: thorax
    centre: [0.0273, -0.05992, -0.0421]
    radii: [0.008, 0.008, 0.06232]
    rpy: [1.49354, 0.0, 0.04329]
    strength: 1.0e+4
    influence: 0.005
    muscles: [pectoralis_major]
  # designed (paper fig. 1): a second slender ellipsoid, from the chest via point PECM2-P3 toward
  # the humerus (the anterior axillary fold), bound to the thorax: it keeps the lateral half of
  # the line on its way to the humerus when the arm moves
  - name: pectoral_fold
    shape: ellipsoid
    effect: attract
    bone: thorax
    centre: [0.02028, -0.1216, -0.04176]
    radii: [0.008, 0.008, 0.03611]
    rpy: [1.66812, 0.0, -0.33852]
    strength: 1.0e+4
    influence: 0.005
    muscles: [pectoralis_major]

solver:
  mode: quasi_static
  tolerance: 1.0e-6
  max_iterations: 100   # converged muscles stop iterating: only the few slow ones use it
  time_step: 0.002
  max_gap: 0.1
