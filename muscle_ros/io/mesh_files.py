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


def _short(text: str, limit: int = 200) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _check_bytes(ext: str, data: bytes) -> str | None:
    """Why ``data`` cannot be a mesh of this format (None if it may be one). Checked
    before trimesh sees the bytes, so that every broken file gets a reason that says
    what the format needs (trimesh would guess at text encodings instead)."""
    if not data.strip():
        return "the file is empty"
    if ext == ".stl":
        if len(data) >= 84:
            count = int.from_bytes(data[80:84], "little")
            if len(data) == 84 + 50 * count:
                return None                      # binary STL
        head = data.lstrip()[:5].lower()
        if head == b"solid":
            try:
                data.decode("ascii")
                return None                      # ASCII STL
            except UnicodeDecodeError as exc:
                return (f"not a valid ASCII STL file: byte {exc.start} is not ASCII "
                        "(an ASCII STL starts with 'solid' and holds only ASCII text)")
        if len(data) >= 84:
            count = int.from_bytes(data[80:84], "little")
            return (f"not a valid STL file: as binary STL its header declares {count} "
                    f"triangles, which take {84 + 50 * count} bytes, but the file has "
                    f"{len(data)}; and it is no ASCII STL (text starting with 'solid')")
        return (f"not a valid STL file: {len(data)} bytes is shorter than a binary STL "
                "header (84 bytes), and it is no ASCII STL (text starting with 'solid')")
    if ext == ".obj":
        try:
            data.decode("utf-8")
        except UnicodeDecodeError as exc:
            return (f"not a valid OBJ file: not UTF-8 text (byte {exc.start}: {exc.reason}); "
                    "an OBJ file is text")
        return None
    if ext == ".ply":
        if not (data.startswith(b"ply\n") or data.startswith(b"ply\r\n")):
            return "not a valid PLY file: it must start with the line 'ply'"
        end = data.find(b"end_header")
        if end < 0:
            return "not a valid PLY file: no 'end_header' line"
        try:
            data[:end].decode("ascii")
        except UnicodeDecodeError as exc:
            return f"not a valid PLY file: byte {exc.start} of its header is not ASCII"
    return None


def load_mesh(path, require_closed: bool = False):
    """Read a triangle mesh.

    path : an .obj, .stl or .ply file (several objects in one file are merged).
    require_closed : raise ValueError if the mesh is not closed and consistently
        oriented.
    Returns vertices (V, 3) float64 (m, as stored) and triangles (T, 3) int64.
    Raises :class:`MeshFileError` (a ValueError) for an unknown extension, an
    unreadable, malformed or empty mesh, non-finite coordinates, triangle indices
    out of range, or an open mesh when ``require_closed``; never another exception
    for what a file holds.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise MeshFileError(path, f"expected an .obj, .stl or .ply file, found '{ext}'")
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise MeshFileError(path, f"cannot read it: {exc.strerror}") from None
    reason = _check_bytes(ext, data)
    if reason is not None:
        raise MeshFileError(path, reason)
    try:
        return _load(path, ext, data, require_closed)
    except MeshFileError:
        raise
    except Exception as exc:                   # noqa: BLE001 -- trimesh raises many kinds
        raise MeshFileError(path, f"cannot read it: {type(exc).__name__}: {_short(exc)}") \
            from None


def _load(path, ext, data, require_closed):
    import io

    import trimesh

    from ..model.mesh import is_closed, signed_volume

    mesh = trimesh.load(io.BytesIO(data), file_type=ext[1:], force="mesh", process=False)
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshFileError(path, "no triangles in it")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    t = np.asarray(mesh.faces)
    if v.ndim != 2 or v.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3:
        raise MeshFileError(path, "expected triangles of 3D vertices")
    if not np.isfinite(v).all():
        raise MeshFileError(path, "non-finite vertex coordinates")
    if t.min() < 0 or t.max() >= len(v):
        raise MeshFileError(path, f"triangle indices out of range (the file has {len(v)} "
                            "vertices)")
    with np.errstate(all="ignore"):            # huge coordinates: the caller bounds them
        mesh.merge_vertices(merge_tex=True, merge_norm=True)
        mesh.update_faces(mesh.nondegenerate_faces())
        mesh.remove_unreferenced_vertices()
    v = np.asarray(mesh.vertices, dtype=np.float64).copy()
    t = np.asarray(mesh.faces, dtype=np.int64).copy()
    if len(t) == 0:
        raise MeshFileError(path, "no triangles in it with a non-zero area")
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
