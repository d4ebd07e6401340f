# Joint map: BVH clips with the Mixamo / CMU arm layout (Spine... -> RightShoulder ->
# RightArm -> RightForeArm -> RightHand; Mixamo's "mixamorig:" prefix is matched too)
# -> the bundled arm scene (config/arm.yaml). Format: doc/motion_capture.md.
#
# The BVH world is Y up with the character facing +Z (its left is +X); the scene is
# ROS: x forward, y left, z up.
axes: {x: +Z, y: +X, z: +Y}
# The BVH rest pose (every channel zero) is a T-pose: arm straight out to the side,
# palm down. In the scene that is the arm abducted 90 deg with the forearm pronated
# 90 deg (0 = palm forward).
rest:
  shoulder_abduction: 1.5707963267948966
  forearm_pronation: 1.5707963267948966
groups:
  # the upper arm relative to the thorax (the parent of the collar joint), so the
  # clavicle's motion, which the scene does not have, goes into the shoulder angles
  - joints: [shoulder_flexion, shoulder_abduction, shoulder_rotation]
    segment: RightArm
    relative_to_parent_of: RightShoulder
  # the forearm relative to the upper arm: elbow flexion, then forearm pronation
  - joints: [elbow_flexion, forearm_pronation]
    segment: RightForeArm
    relative_to: RightArm
