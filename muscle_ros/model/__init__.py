"""The pure core of muscle_ros: numpy and scipy (and numba when present) only; it
imports no adapter, never opens a file and knows no message type.

What it takes: the scene as plain data (:mod:`.spec`, built by ``muscle_ros.io``
from scene files, or by a program). What it gives: ``model.scene.Scene`` (compile a
``SceneSpec``, ``update(positions, t)``), :class:`Options` and the results. The
convenient entry point that also reads files is ``muscle_ros.Scene``.
"""
from .errors import Problem, SceneError
from .spec import (FIELD_EFFECTS, FIELD_SHAPES, JOINT_TYPES, MESH_PROFILES, SOLVER_MODES,
                   FieldSpec, JointSpec, MeshSpec, MuscleSpec, NodeSpec, SceneSpec, SegmentSpec,
                   SkeletonSpec, SolverSpec)

__all__ = ["SceneError", "Problem", "Options", "MuscleResult", "UpdateResult",
           "JOINT_TYPES", "FIELD_SHAPES", "FIELD_EFFECTS", "MESH_PROFILES", "SOLVER_MODES",
           "JointSpec", "SkeletonSpec", "NodeSpec", "SegmentSpec", "MeshSpec", "MuscleSpec",
           "FieldSpec", "SolverSpec", "SceneSpec"]

_LAZY = ("Options", "MuscleResult", "UpdateResult")


def __getattr__(name):
    # lazy, so that reading specs (muscle_ros.io, `muscle-ros check`) does not load the
    # numerics and their compiled kernels
    if name in _LAZY:
        from . import scene
        return getattr(scene, name)
    raise AttributeError(f"module 'muscle_ros.model' has no attribute {name!r}")
