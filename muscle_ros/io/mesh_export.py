"""Per-frame muscle surfaces as binary PLY files (what Blender, MeshLab, Houdini read).

What it is for: ``muscle-ros process --export-meshes DIR`` writes one file per
muscle and frame, ``DIR/<muscle>/<muscle>_<frame>.ply`` (frame numbers of six
digits from 0: a numbered sequence, as mesh-sequence importers expect).

The file is binary little-endian PLY 1.0: ``vertex`` with float32 ``x y z``
(m, the scene frame), optional uint8 ``red green blue alpha``, and ``face``
with ``list uchar ushort vertex_indices`` (``int`` above 65,535 vertices;
triangles, counter-clockwise seen from outside). The writer is numpy: one
header (kept per muscle), one float32 copy of the vertices, the face bytes built
once per muscle; :class:`PlyWriter` writes the files on a background thread,
while the caller computes the next frame. trimesh (which reads these files back in
the tests) writing the same meshes measured 3.2 ms per frame of the bundled
arm scene's 10 muscles, which alone would hold the offline run below 300
frames/s.
"""
from __future__ import annotations

import os
import queue
import threading

import numpy as np

__all__ = ["write_ply", "PlySequence", "PlyWriter", "frame_path"]


def frame_path(directory, muscle: str, frame: int) -> str:
    """``directory/muscle/muscle_000123.ply``."""
    return os.path.join(directory, muscle, f"{muscle}_{int(frame):06d}.ply")


def _check(path, v, t) -> None:
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"{path}: vertices must be (V, 3), got {v.shape}")
    if t.ndim != 2 or t.shape[1] != 3:
        raise ValueError(f"{path}: triangles must be (T, 3), got {t.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"{path}: non-finite vertex coordinates")
    if t.size and (t.min() < 0 or t.max() >= len(v)):
        raise ValueError(f"{path}: triangle indices outside [0, {len(v)})")


def _faces(t: np.ndarray, n_vertices: int) -> tuple[bytes, str]:
    """The face element's bytes and its index type: 16-bit indices where they fit
    (a muscle mesh has a few thousand vertices): the faces are most of the bytes."""
    small = n_vertices <= 0xFFFF
    faces = np.empty(len(t), dtype=np.dtype([("n", "u1"), ("i", "<u2" if small else "<i4", 3)]))
    faces["n"], faces["i"] = 3, t
    return faces.tobytes(), ("ushort" if small else "int")


_XYZ = "property float x\nproperty float y\nproperty float z\n"
_RGBA = ("property uchar red\nproperty uchar green\n"
         "property uchar blue\nproperty uchar alpha\n")


def _vertices(v: np.ndarray, colors) -> tuple:
    """The vertex element's bytes (a buffer: a float32 array of its own, never a view
    of the caller's, so it can be written later) and its property lines."""
    props = _XYZ
    if colors is None:
        return memoryview(v).cast("B"), props
    c = np.asarray(colors, dtype=np.float64)
    if c.shape != (len(v), 4):
        raise ValueError(f"colors must be ({len(v)}, 4), got {c.shape}")
    vert = np.empty(len(v), dtype=np.dtype([("p", "<f4", 3), ("c", "u1", 4)]))
    vert["p"] = v
    vert["c"] = np.clip(np.round(c * 255.0), 0, 255).astype(np.uint8)
    return memoryview(vert).cast("B"), props + _RGBA


def _encode(n_vertices: int, n_faces: int, vert: bytes, props: str, faces: bytes,
            index_type: str) -> tuple[bytes, bytes, bytes]:
    header = (f"ply\nformat binary_little_endian 1.0\ncomment muscle_ros\n"
              f"element vertex {n_vertices}\n{props}element face {n_faces}\n"
              f"property list uchar {index_type} vertex_indices\nend_header\n").encode("ascii")
    return header, vert, faces


def _write(path, parts) -> None:
    """One file from ``parts`` (bytes), with one gathering system call: Python's
    buffered file object costs more than the write itself at a few files a frame."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        done = os.writev(fd, parts)
        rest = b"".join(parts)[done:] if done < sum(len(p) for p in parts) else b""
        while rest:                              # a short write (a full disk, a signal)
            rest = rest[os.write(fd, rest):]
    finally:
        os.close(fd)


def _own_f4(vertices) -> np.ndarray:
    """(V, 3) float32 copy of ``vertices``: a copy even when they are float32
    already, since the bytes may be written after the caller changed its array."""
    return np.array(vertices, dtype="<f4", order="C", copy=True)


def write_ply(path, vertices, triangles, colors=None) -> None:
    """Write one triangle mesh.

    vertices : (V, 3) float, m; triangles : (T, 3) int, indices into vertices;
    colors : (V, 4) float in [0, 1] (RGBA) or None. Every vertex must be finite
    and every index within range (ValueError otherwise: no broken file is written).
    """
    v = _own_f4(vertices)
    t = np.asarray(triangles).reshape(-1, 3)
    _check(path, v, t)
    vert, props = _vertices(v, colors)
    faces, index_type = _faces(t, len(v))
    _write(path, _encode(len(v), len(t), vert, props, faces, index_type))


class PlySequence:
    """One muscle's frames, ``directory/<muscle>/<muscle>_NNNNNN.ply`` (the folder
    must exist). The face bytes are built once while the triangles stay the same
    (a muscle's topology does not change from frame to frame)."""

    def __init__(self, directory, muscle: str):
        self.directory, self.muscle = directory, muscle
        self._tri = self._src = None
        self._faces = None
        self._headers: dict = {}    # (V, T, colours?) -> header bytes

    def write(self, frame: int, vertices, triangles, colors=None) -> str:
        """Write frame ``frame``; returns its path. Checks as :func:`write_ply`."""
        path, data = self.encode(frame, vertices, triangles, colors)
        _write(path, data)
        return path

    def encode(self, frame: int, vertices, triangles, colors=None) -> tuple[str, tuple]:
        """``(path, parts)`` of frame ``frame``: the file is ``b"".join(parts)``
        (header, vertices, faces). Checks as :func:`write_ply`."""
        path = os.path.join(self.directory, self.muscle, f"{self.muscle}_{int(frame):06d}.ply")
        v = _own_f4(vertices)
        t = np.asarray(triangles).reshape(-1, 3)
        # the core hands out the same read-only triangle array every frame: identity
        # is enough then; anything else is compared with the copy kept
        same = self._tri is not None and (
            (triangles is self._src and not getattr(triangles, "flags", t.flags).writeable)
            or (t.shape == self._tri.shape and np.array_equal(t, self._tri)))
        if same and len(v) == self._faces[2]:
            if not np.isfinite(v).all():
                raise ValueError(f"{path}: non-finite vertex coordinates")
        else:
            _check(path, v, t)
            self._tri, self._src = t.copy(), triangles
            self._faces = (*_faces(t, len(v)), len(v))
        vert, props = _vertices(v, colors)
        key = (len(v), len(t), props is not _XYZ)
        header = self._headers.get(key)
        if header is None:       # the same every frame while the topology stays
            header = self._headers[key] = _encode(len(v), len(t), b"", props, b"",
                                                  self._faces[1])[0]
        return path, (header, vert, self._faces[0])


class PlyWriter:
    """Writes encoded files (:meth:`PlySequence.encode`) on a background thread.

    The system calls of a file (open, writev, close) release the GIL, so the
    files of one frame are written while the next frame is computed. The queue
    is bounded (``depth`` batches): a disk slower than the model holds the caller
    back instead of filling memory. The first error of the thread is raised again
    by the next :meth:`submit` or by :meth:`close`; :meth:`abort` stops without
    writing what is still queued. Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, depth: int = 32):
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._stop = False
        self.files = 0                     # files written so far
        self._thread = threading.Thread(target=self._run, name="ply-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            try:
                batch = self._queue.get(timeout=0.1)
            except queue.Empty:
                continue
            if batch is None:
                return
            if self._error is not None:
                continue                   # drain: the caller is told, nothing more written
            try:
                for path, parts in batch:
                    _write(path, parts)
                    self.files += 1
            except BaseException as exc:   # noqa: BLE001 -- handed to the caller's thread
                self._error = exc

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    def submit(self, batch) -> None:
        """Queue ``batch``, a list of ``(path, parts)``, to be written in order."""
        self._raise()
        if not self._thread.is_alive():
            raise RuntimeError("the PLY writer is closed")
        self._queue.put(list(batch))

    def close(self) -> None:
        """Write what is queued, stop the thread; raise its first error."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        self._raise()

    def abort(self) -> None:
        """Stop the thread without writing what is queued (the folder is to go).

        Nothing is put on the queue: after Ctrl-C its lock may be held for ever
        (an interrupt between a ``with`` block's acquire and its ``try``), so
        the thread is told by a flag, which it reads at least every 0.1 s."""
        self._stop = True
        self._thread.join(timeout=5.0)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()
