"""Local frames along the action lines (paper section 3.2).

One right-handed orthonormal frame per action-line node, for all muscles of a
scene at once. ``frames[n]`` is a (3, 3) matrix whose columns are the node's
X, Y and Z axes in the scene frame.

- **Z**: at an inner node the normal of the bisecting plane of its two
  segments, ``normalise(u_in + u_out)`` with ``u`` the unit segment
  directions; at an end node the segment tangent.
- **X of the end nodes** (each muscle's first and last node): at rest, the
  frame of the node's dominant bone (the bone of largest weight) is rotated
  minimally so that the one of its six signed axes (+-X, +-Y, +-Z) closest to
  the node's Z meets it; that frame is stored in bone coordinates. At every
  posture it is carried by the bone and rotated minimally (exact minimal
  rotation, :func:`rotate_min`) onto the node's new Z.
- **X of the in-between nodes**: the first end's X is transported node by
  node, each step a rotation that takes ``Z_i`` to ``Z_{i+1}``: the double
  reflection of Wang et al. 2008 (default, ``method="reflection"``) or the
  minimal rotation (``method="rotation"``). The last end's X is transported
  backwards the same way, and the two are blended at each node by the signed
  angle about Z between them, weighted by the arc-length ratio from the first
  node. Each step's rotation backwards is exactly the inverse of the step
  forwards (for both methods), so that angle is the same at every node: it is
  the *twist* of the muscle, the angle at the last node from the forward-
  transported X to the last end's X. We therefore transport once, forwards,
  and turn node ``i`` by ``twist * s_i / L`` about its Z -- identical to the
  two-way blend, half the work. Blending the angle rather than the vectors
  means end frames twisted nearly 180 degrees apart do not cancel: the
  in-between X turns progressively.

The twist is an angle, defined modulo 2 pi. It is taken within pi of a
reference: the muscle's rest twist by default, or ``twist_ref``.

What an update uses is :func:`posture_frames`: a function of the nodes, the bones
and the joint values ``q`` alone -- no state from one update to the next, so the
same line at the same posture has the same frames whatever came before. Two
things cannot be continuous everywhere without memory: the twist through the end
of its range, and an end frame whose segment turns by nearly 180 degrees in its
own bone's coordinates (the minimal rotation from the bone-carried rest Z is
singular there, and ill-conditioned well before: at 150 degrees it turns X by
~3.7 times any change of Z; no continuous rule exists on the whole sphere).
:func:`reference` moves both away from the postures a scene reaches: each
muscle's *chord* (a straight line between its end nodes, each carried by its end
bone) is followed along the straight joint-space path from the rest posture to
``q`` (:data:`TWIST_SAMPLES` steps) with the memory of a :class:`FrameState` -- a
path fixed by ``q``, not the history. Its twist centres the range (the whole turns
a joint gives are counted), and an end whose Z has turned more than END_FREE (100
degrees) from its carried rest Z is blended (smoothstep in cos, fully at
END_TRACK = 140 degrees) toward the chord's end X turned minimally onto the new Z.
Below END_FREE the end X is the paper's exactly. The discontinuities left: an
actual twist pi from its chord's (a line wrapping far from its chord) and an end
segment opposite to its chord's end direction (a line folding back at its end).

:class:`FrameState` can still be carried by a caller from posture to posture
(:func:`node_frames` with ``state``): the twist is then unwrapped about the last
one and the end frames tracked from the last posture -- continuous along any
motion, but a function of the history.

The per-posture arithmetic -- segment directions, Z axes, end X, transport,
twist -- is two kernels (:func:`.kernels.frame_axes`,
:func:`.kernels.frames_from_axes`): one pass over the nodes of the whole scene,
compiled with numba or run as the same Python without it. This module compiles
the frame model at rest and keeps the sequential :func:`transport` used by the
accuracy studies and as the tests' independent reference.

Degenerate cases (all give finite, orthonormal frames):

- *Coincident nodes* (segment shorter than :data:`SEG_EPS`): the segment takes
  the direction of the previous segment of the same muscle, or, at the start
  of the line, of the next one; if every segment of a muscle has collapsed,
  the rest direction of each segment carried by its first node's dominant bone.
- *180-degree fold* (``|u_in + u_out| < FOLD_EPS``: the bisecting plane of a
  line that turns back on itself is any plane containing the line): Z is the
  unit vector perpendicular to the incoming segment closest to the node's rest
  X carried by its dominant bone (its rest Y if the rest X is within 1e-3 of
  the incoming segment). It depends continuously on the posture, and it is the
  limit of the bisector when the line folds in the plane of that carried X
  with the outgoing segment leaning toward it (an elbow closing in the plane
  of its muscle's rest X): the fold is then reached and left without a jump.
  No rule without memory can be continuous for every way of reaching a
  perfect fold (the limit depends on the side), and a line that passes
  *through* a fold (crosses itself) reverses its bisector by definition.
- *Antiparallel Z* in a minimal rotation (``1 + cos < ANTI_EPS``): the
  rotation by pi about the axis perpendicular to ``a`` closest to the rotated
  vector, so a vector perpendicular to ``a`` (an X axis) is kept as it is. This
  is reached when a muscle end turns half a turn relative to its own bone; as
  for the fold, the limit there depends on the way it is approached. Double
  reflection needs no special case (two reflections always exist).

Units: metres for positions, radians for angles.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import kernels
from .kernels import (ANTI_EPS, END_FREE, END_TRACK, FOLD_EPS,  # noqa: F401  (one definition)
                      FRAME_SEG_EPS as SEG_EPS)

METHODS = ("reflection", "rotation")
TWIST_SAMPLES = 8        # steps of the joint-space path along which the reference twist is followed
_METHOD_CODE = {"reflection": kernels.REFLECTION, "rotation": kernels.ROTATION}


# ----------------------------------------------------------------------------
# Small vector helpers (all vectorised over leading axes)
# ----------------------------------------------------------------------------
def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


_I1 = np.array([1, 2, 0])
_I2 = np.array([2, 0, 1])


def _cross(a, b):
    """Cross product of (..., 3) arrays (broadcast); cheaper than np.cross on small ones."""
    return a.take(_I1, -1) * b.take(_I2, -1) - a.take(_I2, -1) * b.take(_I1, -1)


def _unit(v, eps=0.0):
    """(unit vectors, norms). Vectors of norm <= eps (eps > 0) come back as they are;
    with eps = 0 a zero vector stays zero."""
    n = np.sqrt(_dot(v, v))
    if eps > 0:
        return v / np.where(n > eps, n, 1.0)[..., None], n
    return v / np.maximum(n, 1e-300)[..., None], n


def rotate_min(v, a, b):
    """Apply the minimal rotation taking unit ``a`` to unit ``b`` to ``v``
    (:func:`.kernels.rotate_min_vec`).

    v, a, b : (..., 3) float (broadcast). Returns (..., 3). Antiparallel
    (``1 + cos < ANTI_EPS``): the rotation by pi about the axis perpendicular to
    ``a`` closest to ``v``, which leaves a ``v`` perpendicular to ``a`` unchanged.
    """
    v, a, b = np.broadcast_arrays(*(np.asarray(t, dtype=np.float64) for t in (v, a, b)))
    out = np.empty(v.shape)
    fv, fa, fb, fo = (t.reshape(-1, 3) for t in (v, a, b, out))
    for i in range(len(fo)):
        fo[i] = kernels.rotate_min_vec(*fv[i], *fa[i], *fb[i])
    return out


def min_rotation(a, b):
    """Matrix of the minimal rotation taking unit ``a`` to unit ``b``: (..., 3, 3)
    (:func:`.kernels.min_rotate_vec` applied to the basis). Antiparallel: the
    rotation by pi about a deterministic perpendicular axis."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    out = np.empty(a.shape[:-1] + (3, 3))
    fa, fb, fo = a.reshape(-1, 3), b.reshape(-1, 3), out.reshape(-1, 3, 3)
    for i in range(len(fo)):
        for c in range(3):
            e = np.zeros(3)
            e[c] = 1.0
            fo[i, :, c] = kernels.min_rotate_vec(*e, *fa[i], *fb[i])
    return out


def frame_angle(f0, f1):
    """Angle (rad) of the rotation between frames ``f0`` and ``f1`` (..., 3, 3)."""
    c = 0.5 * (np.einsum("...ij,...ij->...", f0, f1) - 1.0)
    return np.arccos(np.clip(c, -1.0, 1.0))


def wrap_angle(a):
    """Angles into (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=np.float64), 2.0 * np.pi)


# ----------------------------------------------------------------------------
# Single-curve transport: the sequential reference and accuracy studies
# ----------------------------------------------------------------------------
def transport(points, tangents, x0, method="reflection"):
    """Transport ``x0`` along one polyline, node by node (a plain Python loop).

    points : (K, 3) m; tangents : (K, 3) unit (the node Z axes); x0 : (3,)
    perpendicular to ``tangents[0]``. method : ``reflection`` (double
    reflection, Wang et al. 2008), ``rotation`` (minimal rotation of Z_i onto
    Z_{i+1}) or ``projection`` (the direction in the next node's plane closest
    to the previous X: the limit of the paper's circle sampling).
    Returns (K, 3) unit X axes. The scene code (:func:`node_frames`) does the
    same vectorised; this is its reference and the tool of the helix study.
    """
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(tangents, dtype=np.float64)
    out = np.empty_like(p)
    out[0] = np.asarray(x0, dtype=np.float64)
    for i in range(len(p) - 1):
        x = out[i]
        if method == "reflection":
            v1 = p[i + 1] - p[i]
            c1 = v1 @ v1
            if c1 > SEG_EPS * SEG_EPS:
                x = x - (2.0 / c1) * (v1 @ x) * v1
                tl = t[i] - (2.0 / c1) * (v1 @ t[i]) * v1
            else:
                tl = t[i]
            v2 = t[i + 1] - tl
            c2 = v2 @ v2
            if c2 > 1e-30:
                x = x - (2.0 / c2) * (v2 @ x) * v2
        elif method == "rotation":
            x = rotate_min(x, t[i], t[i + 1])
        elif method == "projection":
            x = x - (x @ t[i + 1]) * t[i + 1]
        else:
            raise ValueError(f"unknown method '{method}' (expected reflection, rotation "
                             "or projection)")
        x = x - (x @ t[i + 1]) * t[i + 1]
        out[i + 1] = x / np.linalg.norm(x)
    return out


# ----------------------------------------------------------------------------
# The compiled model
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class FrameModel:
    """What the frames of a scene need, compiled once at rest (immutable).

    N nodes, M muscles, B bones.

    adr, num : (M,) int            first node and node count per muscle
    node_muscle : (N,) int
    local : (N,) int               node index within its muscle
    first, last : (M,) int         global index of each muscle's first / last node
    seg_real : (N-1,) bool         False across muscle boundaries
    seg_first, seg_last : (N-1,) int  first / last real segment of the segment's muscle
    in_seg, out_seg : (N,) int     incoming / outgoing segment of each node, N-1 (a zero
                                   row of the padded direction array) where there is none
    node_bone : (N,) int           dominant bone (largest weight) of each node
    node_ref_local : (N, 3, 2)     rest X and Y of each node in its dominant bone's
                                   coordinates (180-degree-fold fallback)
    seg_ref_local : (N-1, 3)       rest direction of each segment in its first node's
                                   dominant bone coordinates (collapsed-muscle fallback)
    end_node : (2M,) int           first nodes, then last nodes
    end_bone : (2M,) int           their dominant bones
    end_local : (2M, 3, 3)         end frames (columns X, Y, Z) in bone coordinates
    end_axis : (2M,) int           the bone axis chosen at rest: +-1, +-2, +-3 for +-X, +-Y, +-Z
    rest_frames : (N, 3, 3)        frames of the rest line at the rest posture
    rest_twist : (M,) float        twist (rad) of each muscle at rest
    method : str                   ``reflection`` or ``rotation``
    path : tuple                   skeleton and predefined-position arrays of the
                                   reference twist (:func:`reference_twist`); empty when
                                   compiled without a skeleton
    n_bones : int                  B
    q_rest : (J,) float            input joints at the rest posture
    chord : FrameModel or None     the muscles' chords (end node to end node, each end
                                   carried by its end bone) as two-node lines
    """

    adr: np.ndarray
    num: np.ndarray
    node_muscle: np.ndarray
    local: np.ndarray
    first: np.ndarray
    last: np.ndarray
    seg_real: np.ndarray
    seg_first: np.ndarray
    seg_last: np.ndarray
    in_seg: np.ndarray
    out_seg: np.ndarray
    node_bone: np.ndarray
    node_ref_local: np.ndarray
    seg_ref_local: np.ndarray
    end_node: np.ndarray
    end_bone: np.ndarray
    end_local: np.ndarray
    end_axis: np.ndarray
    rest_frames: np.ndarray
    rest_twist: np.ndarray
    method: str = "reflection"
    path: tuple = ()
    n_bones: int = 0
    q_rest: np.ndarray | None = None
    chord: "FrameModel | None" = None

    @property
    def n_nodes(self) -> int:
        return len(self.node_muscle)


@dataclass(frozen=True)
class _ChordLines:
    """What :func:`compile_frames` reads of a line model, for the muscles' chords."""

    adr: np.ndarray
    num: np.ndarray
    pair_node: np.ndarray
    pair_bone: np.ndarray
    pair_weight: np.ndarray
    pair_local: np.ndarray


def _dominant_bone(n_nodes, pair_node, pair_bone, pair_weight):
    """(N,) bone of largest weight of each node (the first such pair on ties)."""
    order = np.lexsort((np.arange(len(pair_node)), -np.asarray(pair_weight), pair_node))
    pn = np.asarray(pair_node)[order]
    first = np.ones(len(pn), dtype=bool)
    first[1:] = pn[1:] != pn[:-1]
    out = np.zeros(n_nodes, dtype=np.intp)
    out[pn[first]] = np.asarray(pair_bone)[order][first]
    return out


def compile_frames(line_model, rest_nodes, bone_rest, method: str = "reflection",
                   skeleton=None) -> FrameModel:
    """Compile the frames of a scene's action lines.

    line_model : :class:`~.action_line.LineModel` (uses ``adr``, ``num``,
        ``pair_node``, ``pair_bone``, ``pair_weight``, ``pair_local``).
    rest_nodes : (N, 3) m, the relaxed rest line (``Scene.rest_nodes``).
    bone_rest : (B, 4, 4) bone transforms at the rest posture.
    method : ``reflection`` (double reflection, default) or ``rotation``.
    skeleton : optional :class:`~.skeleton.Skeleton`; with it the model can give the
        posture's reference twist (:func:`reference_twist`), without it the twist is
        taken within pi of the rest twist.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method '{method}' (expected one of {METHODS})")
    x = np.ascontiguousarray(rest_nodes, dtype=np.float64)
    bone_rest = np.asarray(bone_rest, dtype=np.float64)
    adr = np.asarray(line_model.adr, dtype=np.intp)
    num = np.asarray(line_model.num, dtype=np.intp)
    n = len(x)
    if np.any(num < 2):
        raise ValueError("every action line needs at least two nodes")
    m_count = len(adr)
    node_muscle = np.repeat(np.arange(m_count), num)
    local = np.arange(n) - adr[node_muscle]
    first, last = adr, adr + num - 1
    seg_real = np.ones(n - 1, dtype=bool)
    seg_real[last[:-1]] = False
    seg_muscle = node_muscle[:-1]
    idx = np.arange(n)
    in_seg = np.where(local > 0, idx - 1, n - 1)
    out_seg = np.where(idx < last[node_muscle], idx, n - 1)
    node_bone = _dominant_bone(n, line_model.pair_node, line_model.pair_bone,
                               line_model.pair_weight)
    R = np.ascontiguousarray(bone_rest[:, :3, :3])
    end_node = np.concatenate([first, last])
    end_bone = node_bone[end_node]
    u_rest, _ = _unit(np.diff(x, axis=0), SEG_EPS)
    fm = FrameModel(adr=adr, num=num, node_muscle=node_muscle, local=local, first=first,
                    last=last,
                    seg_real=seg_real, seg_first=first[seg_muscle], seg_last=last[seg_muscle] - 1,
                    in_seg=in_seg, out_seg=out_seg,
                    node_bone=node_bone,
                    node_ref_local=np.broadcast_to(np.eye(3)[:, :2], (n, 3, 2)).copy(),
                    seg_ref_local=np.einsum("sji,sj->si", R[node_bone[:-1]], u_rest),
                    end_node=end_node, end_bone=end_bone,
                    end_local=np.zeros((2 * m_count, 3, 3)), end_axis=np.zeros(2 * m_count, int),
                    rest_frames=np.zeros((n, 3, 3)), rest_twist=np.zeros(m_count),
                    method=method)
    # at rest the fold fallback (node_ref_local above) is the dominant bone's X and Y
    u, seg_len, z = _axes(fm, x, R)

    # end frames: the bone frame rotated minimally onto the node's Z
    Rb = R[end_bone]                                   # (2M, 3, 3), columns = bone axes
    ze = z[end_node]
    cos = np.einsum("eik,ei->ek", Rb, ze)              # cos of each axis with Z
    k = np.argmax(np.abs(cos), axis=1)
    sign = np.sign(np.take_along_axis(cos, k[:, None], axis=1)[:, 0])
    sign[sign == 0] = 1.0
    axis = sign[:, None] * np.take_along_axis(Rb, k[:, None, None], axis=2)[:, :, 0]
    Rr = min_rotation(axis, ze) @ Rb                  # rotated bone frame
    xe = np.take_along_axis(Rr, ((k + 1) % 3)[:, None, None], axis=2)[:, :, 0]
    xe = xe - _dot(xe, ze)[:, None] * ze
    xe, _ = _unit(xe)
    frames_end = np.stack([xe, _cross(ze, xe), ze], axis=-1)
    # compiled in stages: the rest frames need the end frames, the fold fallback the
    # rest frames (a frozen model: each stage is a new one)
    fm = replace(fm, end_local=np.einsum("eji,ejk->eik", Rb, frames_end),
                 end_axis=(sign * (k + 1)).astype(int))
    rest, twist = _frames(fm, x, R, None, (u, seg_len, z))
    # fold fallback at run time: the node's rest X and Y, carried by its bone
    fm = replace(fm, rest_frames=rest, rest_twist=twist,
                 node_ref_local=np.einsum("nji,njk->nik", R[node_bone], rest[:, :, :2]))
    if skeleton is None:
        return fm
    # the chord of each muscle: its two end nodes, each carried by its end bone
    m2 = 2 * m_count
    ends = np.stack([first, last], axis=1).ravel()
    xc = np.ascontiguousarray(x[ends])
    cb = node_bone[ends]
    local = np.einsum("nji,nj->ni", R[cb], xc - bone_rest[cb, :3, 3])
    chord_lines = _ChordLines(adr=np.arange(0, m2, 2), num=np.full(m_count, 2),
                              pair_node=np.arange(m2), pair_bone=cb.astype(np.intp),
                              pair_weight=np.ones(m2), pair_local=local)
    chord = compile_frames(chord_lines, xc, bone_rest, method)
    path = (skeleton.joint_origin, skeleton.joint_axis, skeleton.joint_kind,
            skeleton.joint_parent, skeleton.joint_child, skeleton._src, skeleton._mul,
            skeleton._off, skeleton.root_index, chord_lines.pair_node, chord_lines.pair_bone,
            chord_lines.pair_weight, np.ascontiguousarray(local))
    return replace(fm, path=path, n_bones=len(bone_rest),
                   q_rest=np.array(skeleton.rest, dtype=np.float64), chord=chord)


# ----------------------------------------------------------------------------
# Per posture (the arithmetic is in the kernels: frame_axes, frames_from_axes)
# ----------------------------------------------------------------------------
def _axes(fm, x, R):
    """(u (N, 3), seg_len (N-1,), z (N, 3)): segment directions, real segment lengths
    and node Z axes (:func:`.kernels.frame_axes`)."""
    n = len(x)
    u, seg_len, z = np.empty((n, 3)), np.empty(max(n - 1, 0)), np.empty((n, 3))
    kernels.frame_axes(x, R, fm.seg_real, fm.seg_first, fm.seg_last, fm.node_bone,
                       fm.seg_ref_local, fm.in_seg, fm.out_seg, fm.node_ref_local, u, seg_len, z)
    return u, seg_len, z


def _frames(fm, x, R, twist_ref, axes=None, state=None):
    """Frames (N, 3, 3) and twists (M,) (:func:`.kernels.frames_from_axes`)."""
    u, seg_len, z = _axes(fm, x, R) if axes is None else axes
    m_count = len(fm.adr)
    ref = fm.rest_twist if twist_ref is None else np.asarray(twist_ref, dtype=np.float64)
    use_state = state is not None and state.end_local is not None
    last_ends = state.end_local if use_state else np.zeros((2 * m_count, 3, 2))
    frames, twist = np.empty((len(x), 3, 3)), np.empty(m_count)
    kernels.frames_from_axes(R, u, seg_len, z, fm.adr, fm.num, fm.end_node, fm.end_bone,
                             fm.end_local, _METHOD_CODE[fm.method], ref, use_state,
                             np.ascontiguousarray(last_ends), np.empty((2 * m_count, 3)),
                             frames, twist)
    return frames, twist


def reference(frame_model: FrameModel, q, samples: int | None = None):
    """The references of the frames at input joint vector ``q``: (twist (M,) rad,
    end frames (2M, 3, 2)), a function of ``q`` alone.

    Each muscle's *chord* -- a straight line from its first to its last node, each end
    carried rigidly by its end bone -- is followed along the straight joint-space path
    from the rest posture to ``q`` in ``samples`` steps (default
    :data:`TWIST_SAMPLES`), as an update with a :class:`FrameState` follows a motion
    (:func:`.kernels.path_twist`): the twist within pi of the last step's, and an end
    frame whose segment has turned more than END_FREE from its rest direction in its
    bone tracked from the last step. The twist returned is the rest twist plus what
    the chord gained on the way: it counts the whole turns that one posture's twist,
    an angle modulo 2 pi, cannot. The end frames are the chord's at ``q`` (X and Z in
    their bones' coordinates). Without a compiled skeleton
    (``compile_frames(..., skeleton=None)``): the rest twist and no end frames (None).
    """
    fm = frame_model
    if not fm.path:
        return fm.rest_twist, None
    c = fm.chord
    q = np.ascontiguousarray(q, dtype=np.float64)
    out = np.empty(len(fm.adr))
    ends = np.empty((2 * len(fm.adr), 3, 2))
    kernels.path_twist(*fm.path, c.seg_real, c.seg_first, c.seg_last, c.node_bone,
                       c.seg_ref_local, c.in_seg, c.out_seg, c.node_ref_local, c.adr,
                       c.num, c.end_node, c.end_bone, c.end_local, _METHOD_CODE[c.method],
                       fm.n_bones, fm.q_rest, q, TWIST_SAMPLES if samples is None else samples,
                       c.rest_twist, out, ends)
    out += fm.rest_twist - c.rest_twist
    return out, ends


def reference_twist(frame_model: FrameModel, q, samples: int | None = None) -> np.ndarray:
    """The reference twist (M,) rad at ``q`` (see :func:`reference`)."""
    return reference(frame_model, q, samples)[0]


def _inputs(x, bone_T):
    """Node positions (N, 3) and bone rotations (B, 3, 3), contiguous float64."""
    return (np.ascontiguousarray(x, dtype=np.float64),
            np.ascontiguousarray(np.asarray(bone_T, dtype=np.float64)[:, :3, :3]))


def posture_frames(frame_model: FrameModel, x, bone_T, q, return_twist=False):
    """Frames (N, 3, 3) of every node at one posture, a function of (nodes, bones, q)
    alone: :func:`node_frames` with a :class:`FrameState` made of the posture's
    :func:`reference` -- each muscle's twist within pi of the reference twist, and an
    end frame whose segment has turned far (more than END_FREE) from its rest
    direction in its bone tracked from the chord's end frame instead of rotated from
    rest. What an update uses."""
    twist, ends = reference(frame_model, q)
    # a throwaway state: read by the kernel, never written back (node_frames would
    # also store the end frames it gives, a cost an update has no use for)
    frames, tw = _frames(frame_model, *_inputs(x, bone_T), twist,
                         state=FrameState(twist=twist, end_local=ends))
    return (frames, tw) if return_twist else frames


@dataclass
class FrameState:
    """What :func:`node_frames` may carry from one posture to the next.

    twist : (M,) rad or None        each muscle's last twist (the unwrapping reference)
    end_local : (2M, 3, 2) or None  last X and Z of the end nodes, in their bones'
                                    coordinates
    A fresh ``FrameState()`` (or none at all) gives the stateless frames.
    """

    twist: np.ndarray | None = None
    end_local: np.ndarray | None = None


def node_frames(frame_model: FrameModel, x, bone_T, twist_ref=None, return_twist=False,
                state: FrameState | None = None):
    """Frames of every node of the scene at one posture.

    x : (N, 3) m, node positions; bone_T : (B, 4, 4) bone transforms.
    twist_ref : optional (M,) rad; each muscle's twist is taken within pi of it
        (default: ``state.twist`` if a state has one, else the rest twist).
    state : optional :class:`FrameState`, read and updated in place. Without it
        the frames depend on this posture only (the paper's rule); with it, a
        twist is followed through +-180 degrees from rest, and an end frame
        whose segment turns more than END_FREE from its rest direction in its
        bone is tracked from the last posture instead of being rotated from
        rest (see :func:`_end_x`), so neither flips. Drift-free: back within
        END_FREE, the end frames are the stateless ones again.
    Returns (N, 3, 3) frames (columns X, Y, Z), and the (M,) twists (rad) if
    ``return_twist``.
    """
    fm = frame_model
    x, R = _inputs(x, bone_T)
    if twist_ref is None and state is not None:
        twist_ref = state.twist
    frames, twist = _frames(fm, x, R, twist_ref, state=state)
    if state is not None:
        state.twist = twist
        ends = frames[fm.end_node][:, :, [0, 2]]
        state.end_local = np.einsum("eji,ejk->eik", R[fm.end_bone], ends)
    return (frames, twist) if return_twist else frames
