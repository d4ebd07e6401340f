"""The pure core of muscle_ros: numpy and scipy (and numba when present) only; it
imports no adapter, never opens a file and knows no message type.

What it takes: the scene as plain data (:mod:`.spec`, built by ``muscle_ros.io``
from scene files, or by a program). A scene compiles once into an immutable
:class:`Model` (:func:`compile_model`); all per-update state is a :class:`Data`
(:func:`make_data`); :func:`update` advances one posture; :class:`Scene` pairs
the two. The entry point that also reads files is ``muscle_ros.Scene``.
"""
from .errors import Problem, SceneError
from .spec import (FIELD_EFFECTS, FIELD_SHAPES, JOINT_TYPES, MESH_PROFILES, SOLVER_MODES,
                   FieldSpec, JointSpec, MeshSpec, MuscleSpec, NodeSpec, SceneSpec, SegmentSpec,
                   SkeletonSpec, SolverSpec)

__all__ = ["SceneError", "Problem", "Scene", "Model", "Data", "Options", "compile_model",
           "make_data", "update", "MuscleResult", "UpdateResult", "SceneArrays",
           "JOINT_TYPES", "FIELD_SHAPES", "FIELD_EFFECTS", "MESH_PROFILES", "SOLVER_MODES",
           "JointSpec", "SkeletonSpec", "NodeSpec", "SegmentSpec", "MeshSpec", "MuscleSpec",
           "FieldSpec", "SolverSpec", "SceneSpec"]

_LAZY = {"Scene": "scene", "Model": "model", "compile_model": "model", "Data": "data",
         "make_data": "data", "update": "update", "Options": "options",
         "MuscleResult": "result", "UpdateResult": "result", "SceneArrays": "result"}


def __getattr__(name):
    # lazy, so that reading specs (muscle_ros.io, `muscle-ros check`) does not load the
    # numerics and their compiled kernels
    if name in _LAZY:
        from importlib import import_module
        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
