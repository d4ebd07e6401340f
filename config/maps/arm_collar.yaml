# Joint map: BVH clips with the "collar" arm layout (Chest -> RightCollar ->
# RightShoulder -> RightElbow -> RightWrist, as in many mocap libraries and the
# Biovision sample files) -> the bundled arm scene (config/arm.yaml).
# Format: doc/motion_capture.md.
#
# The BVH world is Y up with the character facing +Z (its left is +X); the scene is
# ROS: x forward, y left, z up.
axes: {x: +Z, y: +X, z: +Y}
# The BVH rest pose (every channel zero) is a T-pose: arm straight out to the side,
# palm down. In the scene that is the arm abducted 90 deg with the forearm pronated
# 90 deg (0 = palm forward). For a clip whose rest pose is an A-pose, change
# shoulder_abduction to the A-pose's angle.
rest:
  shoulder_abduction: 1.5707963267948966
  forearm_pronation: 1.5707963267948966
groups:
  # here RightShoulder is the upper arm (the humerus) and RightElbow the forearm
  - joints: [shoulder_flexion, shoulder_abduction, shoulder_rotation]
    segment: RightShoulder
    relative_to_parent_of: RightCollar
  - joints: [elbow_flexion, forearm_pronation]
    segment: RightElbow
    relative_to: RightShoulder
