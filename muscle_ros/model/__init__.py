"""The pure core of muscle_ros: numpy and scipy (and numba when present), never rclpy.

A scene compiles once into an immutable :class:`Model` (:func:`compile_model`);
all per-update state is a :class:`Data` (:func:`make_data`); :func:`update`
advances one posture. :class:`Scene` pairs the two.
"""
from .data import Data, make_data
from .errors import Problem, SceneError
from .model import Model, compile_model
from .options import Options
from .result import MuscleResult, SceneArrays, UpdateResult
from .scene import Scene, bundled_scene_path
from .update import update

__all__ = ["Scene", "Model", "Data", "Options", "compile_model", "make_data", "update",
           "SceneError", "Problem", "MuscleResult", "UpdateResult", "SceneArrays",
           "bundled_scene_path"]
