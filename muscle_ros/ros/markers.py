"""Marker geometry of the node: one scene result -> serialized TRIANGLE_LIST Markers.

What it is for: everything the node draws, in one place and without rclpy.
:class:`MuscleMarkers` holds one :class:`~.marker_codec.TriangleListEncoder`
per muscle and turns an update's result into Marker bytes:

* a muscle with a surface mesh (``result[name].vertices`` / ``.triangles``):
  its triangles, gathered straight into the message by the encoder;
* a muscle the core gives no mesh: a thin closed tube of the mesh's
  ``tendon_radius`` and ``sides`` around its action line, made by the core's
  one tube generator (:func:`muscle_ros.model.mesh.tube_mesh`) on the
  result's node frames;
* with ``strain_colors``: per-vertex colours from the core's one strain colour
  map (:func:`muscle_ros.model.mesh.strain_colors`: white at rest length, blue
  at the muscle's shortening limit, red at its lengthening limit), the alpha of
  the ``color`` parameter in every vertex and ``Marker.color.a`` 1. RViz draws a
  vertex with ``Marker.color.a * colors[i].a`` and turns blending on only when a
  *vertex* alpha is below 1: the alpha belongs in the vertices, once.

:meth:`MuscleMarkers.encode_changed` leaves out the muscles whose mesh moved
less than a tolerance since they were last sent, and remembers every muscle's
last Marker so that the latched array still holds the whole scene.

:func:`apply_lod` rewrites a scene spec's mesh resolution (the ``lod``
parameter) before the scene is compiled.

The node checks every number of a result once (:func:`~.diagnostics.result_is_finite`)
before anything here runs; the geometry made here from finite numbers is finite.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..model.mesh import strain_colors, tube_mesh
from .marker_codec import TriangleListEncoder, encode_delete_all

__all__ = ["MuscleMarkers", "apply_lod", "fallback_tube", "line_frames",
           "MIN_RINGS", "MIN_SIDES"]

#: Fewest rings / sides a mesh keeps at any ``lod`` (the core's tube needs 2 / 3).
MIN_RINGS, MIN_SIDES = 2, 3
#: Shorter than this (m), a segment has no direction of its own.
_DEGENERATE = 1e-12
#: A projection shorter than this (of a unit axis) means the axis is along the line.
_PARALLEL = 1e-6


def apply_lod(spec, lod: float):
    """``spec`` (a scene spec) with every muscle mesh's ``rings`` and ``sides``
    scaled by ``lod`` (at least :data:`MIN_RINGS` / :data:`MIN_SIDES`); ``spec``
    itself is not changed. ``lod == 1``: ``spec`` as it is."""
    if lod == 1.0:
        return spec
    muscles = [replace(m, mesh=replace(m.mesh,
                                       rings=max(MIN_RINGS, int(round(m.mesh.rings * lod))),
                                       sides=max(MIN_SIDES, int(round(m.mesh.sides * lod)))))
               for m in spec.muscles]
    return replace(spec, muscles=muscles)


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ln = np.sqrt(np.einsum("ij,ij->i", v, v))
    return v / np.maximum(ln, _DEGENERATE)[:, None], ln


def line_frames(nodes) -> np.ndarray:
    """Node frames (n, 3, 3) (columns X, Y, Z) of a polyline, for a tube when the
    core returned none: Z along the line (the mean of the neighbouring segment
    directions), X the scene axis least aligned with the line, made normal to Z.
    A preview, not the paper's frames (those come with the result when the scene
    has meshes)."""
    x = np.asarray(nodes, dtype=np.float64)
    d, ln = _unit(np.diff(x, axis=0))
    d[ln < _DEGENERATE] = (0.0, 0.0, 1.0)
    z = np.concatenate([d[:1], d[:-1] + d[1:], d[-1:]])
    z, ln = _unit(z)
    z[ln < _DEGENERATE] = d[0] if len(d) else (0.0, 0.0, 1.0)   # a line folding back
    ref = np.eye(3)[int(np.argmin(np.abs(z.sum(axis=0))))]
    xa, ln = _unit(ref - z * (z @ ref)[:, None])
    bad = ln < _PARALLEL                     # Z along the reference axis at that node
    if bad.any():
        alt = np.eye(3)[(int(np.argmax(ref)) + 1) % 3]
        xa[bad] = _unit(alt - z[bad] * (z[bad] @ alt)[:, None])[0]
    return np.stack([xa, np.cross(z, xa), z], axis=2)


def fallback_tube(nodes, radius: float, rings: int, sides: int, frames=None):
    """A closed tube of ``radius`` around the action line ``nodes`` (n, 3), n >= 2:
    the core's :func:`~muscle_ros.model.mesh.tube_mesh` on ``frames`` (n, 3, 3)
    (default :func:`line_frames`). Returns ``(vertices (rings * sides + 2, 3),
    triangles (T, 3) int64, ring_segment (rings,) int)``: ``ring_segment[i]`` is
    the segment ring ``i`` lies on (for the strain colours)."""
    x = np.asarray(nodes, dtype=np.float64)
    f = line_frames(x) if frames is None else np.asarray(frames, dtype=np.float64)
    tendon = np.ones(len(x) - 1, dtype=bool)         # radius = tendon radius everywhere
    verts, tris = tube_mesh(x, f, tendon, "cylinder", radius, radius, rings, sides)
    seg_len = np.linalg.norm(np.diff(x, axis=0), axis=1)
    node_s = np.concatenate([[0.0], np.cumsum(seg_len)])
    s = np.linspace(0.0, node_s[-1], rings)
    ring_segment = np.clip(np.searchsorted(node_s, s, side="right") - 1, 0, len(seg_len) - 1)
    return verts, tris, ring_segment


class MuscleMarkers:
    """The Markers of one scene's muscles.

    muscles : the scene's muscle specs (``scene.model.spec.muscles``; those not in
        ``names`` are ignored): ranges for the colours, mesh sizes for the tube.
    names : the muscles modelled (``scene.muscle_names``), one encoder each.
    frame_id, color : ``header.frame_id`` and ``Marker.color`` RGBA (settable).
    strain : per-vertex strain colours on (settable).

    ``ranges`` : muscle -> (shortening, lengthening), the physiological range the
    colours (and the diagnostics' levels) are judged on.
    """

    def __init__(self, muscles, names, frame_id: str, color, strain: bool = False):
        specs = {m.name: m for m in muscles}
        self.names = list(names)
        self.ranges = {n: (specs[n].shortening, specs[n].lengthening) for n in self.names}
        self._tube = {n: (specs[n].mesh.tendon_radius, specs[n].mesh.rings, specs[n].mesh.sides)
                      for n in self.names}
        self._frame_id = frame_id
        self._color = [float(c) for c in color]
        self._strain = bool(strain)
        self._encoders = {n: TriangleListEncoder(n, 0, frame_id, self._marker_rgba())
                          for n in self.names}
        self._sent_vertices: dict = {}   # muscle -> vertices (V, 3) of its last Marker sent
        self._sent: dict = {}            # muscle -> its last Marker sent (bytes)

    @property
    def frame_id(self) -> str:
        return self._frame_id

    @frame_id.setter
    def frame_id(self, value: str) -> None:
        self._frame_id = value
        for enc in self._encoders.values():
            enc.frame_id = value

    @property
    def color(self) -> list:
        return list(self._color)

    @color.setter
    def color(self, rgba) -> None:
        self._color = [float(c) for c in rgba]
        self._recolor()

    @property
    def strain(self) -> bool:
        return self._strain

    @strain.setter
    def strain(self, on: bool) -> None:
        self._strain = bool(on)
        self._recolor()

    def _marker_rgba(self) -> list:
        """``Marker.color``: the ``color`` parameter; alpha 1 when the vertices carry
        colours (they carry the alpha then, see the module's text)."""
        return self._color[:3] + [1.0] if self._strain else list(self._color)

    def _recolor(self) -> None:
        rgba = self._marker_rgba()
        for enc in self._encoders.values():
            if list(enc.color_rgba) != rgba:
                enc.color_rgba = rgba

    def _colors(self, name: str, vertex_e) -> np.ndarray:
        lo, hi = self.ranges[name]
        c = strain_colors(vertex_e, lo, hi)
        c[:, 3] = self._color[3]
        return c

    def geometry(self, r):
        """``(points (V, 3), colours (V, 4) float32 or None, triangles (T, 3) int)``
        of one muscle result ``r``: the encoder sends ``points[triangles]``."""
        verts, tris = r.vertices, r.triangles
        if verts is not None and tris is not None and len(tris):
            if not self.strain:
                return verts, None, tris
            if r.colors is not None:
                c = np.array(r.colors, dtype=np.float32)      # a copy: alpha is ours
                c[:, 3] = self._color[3]
                return verts, c, tris
            # no colours from the core: the muscle's length ratio, uniformly
            return verts, self._colors(r.name, np.full(len(verts), r.length_ratio)), tris
        radius, rings, sides = self._tube[r.name]
        if len(r.nodes) < 2:
            return np.zeros((0, 3)), (np.zeros((0, 4), np.float32) if self.strain else None), \
                np.zeros((0, 3), dtype=np.int64)
        verts, tris, ring_segment = fallback_tube(r.nodes, radius, rings, sides, r.frames)
        if not self.strain:
            return verts, None, tris
        e = np.asarray(r.elongation, dtype=np.float64)
        vertex_e = np.concatenate([np.repeat(e[ring_segment], sides), e[[0, -1]]])
        return verts, self._colors(r.name, vertex_e), tris

    def encode(self, result, sec: int, nanosec: int) -> list:
        """Marker bytes of every muscle of ``result``, stamped ``sec``/``nanosec``."""
        return self.encode_changed(result, sec, nanosec, 0.0)[0]

    def encode_changed(self, result, sec: int, nanosec: int, tolerance: float) -> tuple:
        """``(markers, unchanged)``: Marker bytes of the muscles of ``result`` whose
        vertices moved more than ``tolerance`` (m, the largest distance of a vertex
        from where it was in the muscle's last Marker sent; <= 0: every muscle), and
        how many muscles were left out. A muscle never sent, or whose vertex count
        changed, is always sent. What is returned counts as sent (:attr:`sent`)."""
        out, unchanged = [], 0
        for r in result:
            pts, cols, tris = self.geometry(r)
            if tolerance > 0:
                last = self._sent_vertices.get(r.name)
                if last is not None and last.shape == pts.shape and len(pts) and \
                        float(np.einsum("ij,ij->i", pts - last, pts - last).max()) \
                        <= tolerance * tolerance:
                    unchanged += 1
                    continue
                self._sent_vertices[r.name] = np.array(pts, dtype=np.float64)
            data = self._encoders[r.name].encode(sec, nanosec, pts, cols, indices=tris)
            self._sent[r.name] = data
            out.append(data)
        return out, unchanged

    @property
    def sent(self) -> list:
        """The last Marker sent of every muscle that has been sent, in scene order."""
        return [self._sent[n] for n in self.names if n in self._sent]

    def forget(self) -> None:
        """Forget what was sent: the next :meth:`encode_changed` sends every muscle
        (after a change of colour, frame or mesh rule, or a DELETEALL)."""
        self._sent_vertices.clear()
        self._sent.clear()

    def delete_all(self, sec: int, nanosec: int) -> bytes:
        """A DELETEALL Marker in this frame (clears what a previous scene left)."""
        return encode_delete_all(sec, nanosec, self._frame_id)
