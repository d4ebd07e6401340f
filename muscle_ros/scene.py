"""``Scene``: the convenient pair of a compiled model and its per-update state.

    from muscle_ros import Scene
    scene = Scene.from_file("config/arm.yaml")
    result = scene.update({"elbow_flexion": 1.2}, t=0.5)

``Scene`` is the core's :class:`muscle_ros.model.scene.Scene` (built from a
:class:`~muscle_ros.model.spec.SceneSpec`) plus :meth:`Scene.from_file` and
:meth:`Scene.from_yaml`, which read the document through :mod:`muscle_ros.io`.
"""
from __future__ import annotations

from .io.bundled import bundled_scene_path
from .io.scene_file import load_scene_file, load_scene_text
from .model import scene as _core
from .model.options import Options
from .model.result import MuscleResult, UpdateResult

__all__ = ["Scene", "Options", "MuscleResult", "UpdateResult", "bundled_scene_path"]


class Scene(_core.Scene):
    """A compiled muscle scene with its state (see :class:`muscle_ros.model.scene.Scene`).

    Build with :meth:`from_file`, :meth:`from_yaml`, or ``Scene(spec)`` from a
    :class:`~muscle_ros.model.spec.SceneSpec`; ``muscles``: names to keep (the
    others are not compiled). Bad documents raise
    :class:`~muscle_ros.model.errors.SceneError` listing every problem with its path.
    """

    @classmethod
    def from_file(cls, path, muscles=None) -> "Scene":
        """Read, validate and compile a scene file; relative paths inside it (URDF,
        mesh files) resolve against its folder."""
        return cls(load_scene_file(path), muscles)

    @classmethod
    def from_yaml(cls, text: str, base_dir: str = ".", muscles=None) -> "Scene":
        """Validate and compile scene YAML text; relative paths resolve against
        ``base_dir``."""
        return cls(load_scene_text(text, base_dir), muscles)
