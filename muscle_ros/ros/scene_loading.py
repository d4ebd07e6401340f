"""The scene a node runs, from its parameters (no rclpy): ``scene_yaml`` text, else
``scene_file``, else the bundled arm scene; ``muscles`` kept, ``lod`` applied."""
from __future__ import annotations

import os

from ..io.scene_file import load_scene_file, load_scene_text
from ..scene import Scene, bundled_scene_path
from .markers import apply_lod

__all__ = ["load_scene"]


def load_scene(scene_file: str = "", scene_yaml: str = "", muscles=None,
               lod: float = 1.0, adapt=None) -> tuple[Scene, str]:
    """Build the scene the node runs; returns ``(scene, label)``.

    ``scene_yaml`` (the YAML text) takes precedence over ``scene_file``; with
    neither, the bundled arm scene. ``muscles``: names to keep (None or empty:
    all). ``lod`` scales every muscle mesh's ``rings`` and ``sides``. ``adapt``:
    optional ``spec -> spec`` applied to the document before it is compiled (e.g.
    the skeleton of a ``robot_description``).
    ``label`` names the source (used as the diagnostics' hardware_id).
    Raises :class:`SceneError` (bad document), ``FileNotFoundError`` (no bundled
    scene) or ``KeyError`` (unknown muscle names).
    """
    if scene_yaml:
        base = os.path.dirname(os.path.abspath(scene_file)) if scene_file else os.getcwd()
        spec = load_scene_text(scene_yaml, base, "scene_yaml")
        label = "scene_yaml"
    else:
        path = scene_file or bundled_scene_path()
        spec = load_scene_file(path)
        label = os.path.basename(path)
    if adapt is not None:
        spec = adapt(spec)
    return Scene(apply_lod(spec, lod), list(muscles) if muscles else None), label
