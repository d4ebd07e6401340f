"""``Scene``: the convenient pair of a compiled model and its per-update state.

    from muscle_ros import Scene
    scene = Scene.from_file("config/arm.yaml")
    result = scene.update({"elbow_flexion": 1.2}, t=0.5)
"""
from .model.options import Options
from .model.result import MuscleResult, UpdateResult
from .model.scene import Scene, bundled_scene_path

__all__ = ["Scene", "Options", "MuscleResult", "UpdateResult", "bundled_scene_path"]
