# small_arm.yaml with one misspelt bone (muscles[0].nodes[1].bone: humerous).
frame_id: base_link
skeleton:
  bones: [torso, humerus, forearm]
  joints:
    - name: shoulder
      type: revolute
      parent: torso
      child: humerus
      origin: {xyz: [0.0, -0.2, 0.4]}
      axis: [0, 1, 0]
      limit: {lower: -1.0, upper: 3.0}
    - name: elbow
      type: revolute
      parent: humerus
      child: forearm
      origin: {xyz: [0.0, 0.0, -0.3]}
      axis: [0, 1, 0]
      limit: {lower: 0.0, upper: 2.6}
muscles:
  - name: biceps
    nodes:
      - {position: [0.0, -0.2, 0.40], bone: torso}
      - {position: [0.03, -0.2, 0.25], bone: humerous}
      - {position: [0.03, -0.2, 0.12], bones: {humerus: 1, forearm: 1}}
      - {position: [0.01, -0.2, 0.05], bone: forearm}
    segments: [{tendon: true}, {}, {tendon: true}]
  - name: triceps
    nodes:
      - {position: [-0.02, -0.2, 0.38], bone: humerus}
      - {position: [-0.03, -0.2, 0.22], bone: humerus}
      - {position: [-0.02, -0.2, 0.08], bone: forearm}
fields:
  - {name: humerus_shaft, shape: capsule, effect: repel, bone: humerus,
     centre: [0.0, -0.2, 0.25], radius: 0.015, half_length: 0.12}
  - {name: chest, shape: ellipsoid, effect: repel, bone: torso,
     centre: [0.0, 0.0, 0.3], radii: [0.12, 0.1, 0.2], muscles: [biceps]}
solver: {mode: quasi_static, tolerance: 1.0e-6, max_iterations: 40}
