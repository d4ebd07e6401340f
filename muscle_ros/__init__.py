"""muscle_ros: real-time muscle deformation driven by a joint stream.

``muscle_ros.model`` is the pure core (numpy, scipy; it never opens a file);
``muscle_ros.io`` the file adapters (scene YAML, URDF, mesh files), which produce the
specs the core compiles; ``muscle_ros.ros`` the ROS 2 node and message encoding.
``muscle_ros.Scene`` (the core's scene plus ``from_file``/``from_yaml``) is the
convenient entry point.
"""
__version__ = "0.1.0"


def __getattr__(name):
    # lazy, so that `import muscle_ros.cli` (for --help) does not load the numerics
    if name in ("Scene", "Options", "MuscleResult", "UpdateResult", "bundled_scene_path"):
        from . import scene
        return getattr(scene, name)
    raise AttributeError(f"module 'muscle_ros' has no attribute {name!r}")
