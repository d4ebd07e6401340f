"""Where the scenes shipped with the package are (``config/*.yaml``).

``setup.py`` installs them to ``<prefix>/share/muscle_ros/config/``, the place a
ROS package keeps its data. :func:`bundled_scene_path` looks, in this order, in

1. the source tree (``config/`` next to the ``muscle_ros`` package: a checkout or
   an editable install),
2. the prefix the package itself is installed in (``<prefix>/lib/pythonX.Y/
   site-packages/muscle_ros`` -> ``<prefix>/share/muscle_ros/config``: a colcon
   install space, ``pip install --prefix`` or ``setup.py install --prefix``),
3. every prefix on ``AMENT_PREFIX_PATH`` (a sourced ROS 2 workspace),
4. ``sys.prefix`` (a plain ``pip install`` into an environment).
"""
from __future__ import annotations

import os
import sys

__all__ = ["bundled_scene_path", "scene_candidates"]

PACKAGE = "muscle_ros"
_LIB_DIRS = ("lib", "lib64")


def _install_prefix(package_dir: str) -> str | None:
    """The prefix of ``<prefix>/lib[64]/pythonX.Y/{site,dist}-packages/<package>``
    (or ``<prefix>/lib/python3/dist-packages/<package>``), else None."""
    site = os.path.dirname(package_dir)
    if os.path.basename(site) not in ("site-packages", "dist-packages"):
        return None
    pyver = os.path.dirname(site)
    lib = os.path.dirname(pyver)
    if not os.path.basename(pyver).startswith("python") or os.path.basename(lib) not in _LIB_DIRS:
        return None
    return os.path.dirname(lib)


def scene_candidates(name: str = "arm.yaml") -> list[str]:
    """Every path :func:`bundled_scene_path` tries for ``name``, in order."""
    package_dir = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    share = ("share", PACKAGE, "config", name)
    out = [os.path.join(os.path.dirname(package_dir), "config", name)]
    prefix = _install_prefix(package_dir)
    if prefix:
        out.append(os.path.join(prefix, *share))
    out += [os.path.join(p, *share)
            for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    out.append(os.path.join(sys.prefix, *share))
    return out


def bundled_scene_path(name: str = "arm.yaml") -> str:
    """Path of a scene shipped with the package (source tree, colcon or pip install).

    Raises ``FileNotFoundError`` naming every place it looked.
    """
    candidates = scene_candidates(name)
    for c in candidates:
        if os.path.isfile(c):
            return os.path.normpath(c)
    raise FileNotFoundError(f"bundled scene '{name}' not found (looked in "
                            f"{', '.join(os.path.normpath(c) for c in candidates)})")
