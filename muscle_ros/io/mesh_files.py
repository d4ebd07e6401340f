"""Mesh files (OBJ, STL, PLY) in and out, through trimesh.

A muscle mesh file holds the muscle's surface in the scene frame at the rest
posture (scene files reference it with ``mesh: {file: ...}``). Loading merges
duplicate vertices (an STL stores three per triangle), so that the surface is
one connected triangle mesh that binding and volume computations can use.

Watertightness is *not* required and not guaranteed: a loaded mesh is returned
as stored (merged, and flipped to outward orientation when it is closed and
inside-out). Check it with :func:`muscle_ros.model.mesh.is_closed` (every edge
shared by two triangles, consistently oriented); the model records it per
muscle (``MeshModel.closed``), and volumes and the ``exact`` volume rule are
only meaningful for closed meshes.
"""
from __future__ import annotations

import os

import numpy as np

__all__ = ["FORMATS", "MeshFileError", "load_mesh", "save_mesh"]

#: File name extensions (lower case) of the mesh formats read and written.
FORMATS = (".obj", ".stl", ".ply")


class MeshFileError(ValueError):
    """A mesh file that cannot be used. ``str(err)`` names the file; ``detail`` is the
    reason alone (for messages that already say which file), ``path`` the file."""

    def __init__(self, path: str, detail: str):
        self.path, self.detail = path, detail
        super().__init__(f"mesh file '{path}': {detail}")


def load_mesh(path, require_closed: bool = False):
    """Read a triangle mesh.

    path : an .obj, .stl or .ply file (several objects in one file are merged).
    require_closed : raise ValueError if the mesh is not closed and consistently
        oriented.
    Returns vertices (V, 3) float64 (m, as stored) and triangles (T, 3) int64.
    Raises :class:`MeshFileError` (a ValueError) for an unknown extension, an
    unreadable or empty mesh, non-finite coordinates, or an open mesh when
    ``require_closed``.
    """
    import trimesh

    from ..model.mesh import is_closed, signed_volume

    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise MeshFileError(path, f"expected an .obj, .stl or .ply file, found '{ext}'")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:                   # trimesh raises many kinds
        raise MeshFileError(path, f"cannot read it: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshFileError(path, "no triangles in it")
    if not np.isfinite(np.asarray(mesh.vertices, dtype=np.float64)).all():
        raise MeshFileError(path, "non-finite vertex coordinates")
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    v = np.asarray(mesh.vertices, dtype=np.float64).copy()
    t = np.asarray(mesh.faces, dtype=np.int64).copy()
    closed = is_closed(t)
    if closed and signed_volume(v, t, origin=v[:1])[0] < 0:
        t = t[:, ::-1].copy()
    if require_closed and not closed:
        raise MeshFileError(path, "not closed (watertight and consistently oriented)")
    return v, t


def save_mesh(path, vertices, triangles):
    """Write a triangle mesh; the format follows the extension (.obj, .stl, .ply)."""
    import trimesh

    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise MeshFileError(path, f"expected an .obj, .stl or .ply file, found '{ext}'")
    trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(triangles),
                    process=False).export(path)
