"""The pure core of muscle_ros: numpy and scipy only, never rclpy.

Public entry point: :class:`Scene` (``Scene.from_file(path)``, ``scene.update(positions, t)``).
"""
from .errors import Problem, SceneError
from .scene import MuscleResult, Scene, UpdateResult, bundled_scene_path

__all__ = ["Scene", "SceneError", "Problem", "MuscleResult", "UpdateResult", "bundled_scene_path"]
