# Parameters of muscle_node; doc/node.md has the full table.
#
#   ros2 run muscle_ros muscle_node --ros-args --params-file config/muscle_node.yaml
#   muscle_node --ros-args --params-file config/muscle_node.yaml      (venv)
#
# Write doubles with a decimal point (2.0, not 2): a YAML integer given to a
# double parameter is refused when the node starts. The values below are the
# defaults. 0 / "" for a solver setting means "the scene file's value".
muscle_node:
  ros__parameters:
    scene_file: ""              # scene YAML file; "" = the bundled arm scene
    # scene_yaml: |             # or the scene itself (takes precedence, like robot_description)
    #   frame_id: world
    #   skeleton: ...
    # muscles: [biceps, triceps]  # model only these (omit for every muscle)
    frame_id: ""                # "" = the scene's frame_id (RViz's Fixed Frame)
    lod: 1.0                    # mesh rings/sides factor, 0.1 .. 4.0 (read-only)
    use_robot_description: false  # true: the skeleton from the robot_description topic (read-only)

    mode: ""                    # "" | quasi_static | dynamic
    tolerance: 0.0              # Newton residual tolerance, 0 .. 1
    max_iterations: 0           # Newton iterations per posture, 0 .. 10000
    time_step: 0.0              # s, internal step of the dynamic mode, 1e-5 .. 0.1 (0 = the scene's)
    max_gap: 0.0                # s, longest gap integrated in dynamic mode, 0 .. 60
    joint_limits: clamp         # clamp (to the joint's limits, warned) | free (used as given)

    max_lag: 0.005              # s: a JointState that waited longer while a newer one waits is skipped (latest wins)
    max_marker_rate: 30.0       # Hz of message time, 0 = every update; 30 = RViz's default frame rate
    marker_array: false         # true: one MarkerArray per update on muscle_markers_stream, no Markers
    resend_tolerance: 0.0       # m: muscles that moved less since last sent are not re-sent; 0 = off
    strain_colors: false        # per-vertex strain colours (blue shortened, red lengthened)
    color: [0.8, 0.25, 0.25, 1.0]   # RGBA in [0, 1]
    volume_rule: volume         # volume (1/sqrt(e)) | paper (sqrt(e)) | exact
    diagnostics_rate: 1.0       # Hz of the /diagnostics aggregate, 0 = off

    # QoS of the input, overridable because the subscription is created with
    # QoSOverridingOptions.with_default_policies() (defaults: best effort, keep last
    # 100; the node takes whatever waits on every callback, latest wins).
    qos_overrides:
      /joint_states:
        subscription:
          reliability: best_effort
          depth: 100
