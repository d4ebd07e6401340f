"""Rotations -> the angles of a chain of one-axis joints, continuous over time.

A scene moves a segment with a chain of revolute joints: three (a ball joint as
three axes, e.g. the shoulder), two (elbow flexion then forearm pronation) or one.
Given the segment's measured rotation in every frame, these functions find the
chain's angles:

* three axes n1, n2, n3 (:func:`three_axis_angles`): the exact Davenport
  decomposition ``R = R(n1, a1) R(n2, a2) R(n3, a3)`` (Shuster & Markley, "Generalization
  of the Euler angles", J. Astronaut. Sci. 51 (2003) 123-132) for any axes with n1 and
  n2, and n2 and n3, not parallel. ``a2`` solves ``n1 . R n3 = n1 . R(n2, a2) n3``
  (two roots), then ``a1`` turns ``R(n2, a2) n3`` onto ``R n3`` about n1 and ``a3``
  turns ``R^T n1`` onto ``R(n2, a2)^T n1`` about n3. When no ``a2`` solves it (axes not
  perpendicular leave a thin band of rotations unreachable) the nearest one is used.
  **Gimbal lock**: when ``R(n2, a2) n3`` is parallel to n1 the first and third axes
  coincide and only ``a1 + a3`` is defined. Within :data:`LOCK_TOLERANCE` of it the
  convention is: ``a1`` keeps its value of the previous frame (0 on the first) and
  ``a3`` takes the rest of the rotation. Frames within ``warn_deg`` of the lock are
  reported (there the angles are ill-conditioned: a small change of the rotation
  moves ``a1`` and ``a3`` a lot).
* two axes n1, n2 (:func:`two_axis_angles`), e.g. elbow then forearm twist: a
  projection, since a general rotation has three degrees of freedom and the chain
  two. ``a1`` is the angle about n1 that takes n2 nearest to ``R n2`` (the angle
  between their projections on the plane normal to n1: the swing of the forearm's
  long axis as the elbow can make it); ``a2`` is the twist about n2 of what remains,
  ``R(n1, a1)^T R`` (swing-twist decomposition). Both are exact when R is a rotation
  the chain can make. Degenerate (reported, previous value kept) when ``R n2`` is
  parallel to n1.
* one axis (:func:`one_axis_angles`): the twist of R about it (swing-twist).

**Continuity**: of the two solutions of the three-axis case, each frame takes the
one nearest to the previous frame's angles, and every angle is unwrapped over time
(2 pi added or removed to stay nearest the previous frame). The first frame takes
the solution, and per angle the multiple of 2 pi, that lies within the joints'
limits if one does, else the one of smallest angles.

Arrays: rotations (F, 3, 3) float; axes (3,) unit; angles (F,) or (F, k) rad.
"""
from __future__ import annotations

import math

import numpy as np

from ..model.transforms import axis_angle_matrix

__all__ = ["three_axis_angles", "two_axis_angles", "one_axis_angles", "twist_angles", "quaternions",
           "chain_rotation", "LOCK_TOLERANCE", "WARN_DEG"]

#: |sin| of the angle between R(n2, a2) n3 and n1 below which the chain is taken as
#: locked (the first and third angles are not separable in float64 any more).
LOCK_TOLERANCE = 1e-9
#: Frames within this many degrees of gimbal lock are reported (there an error of the
#: measured rotation is amplified about 1 / sin(distance) times: 11x at 5 deg).
WARN_DEG = 5.0
_TWO_PI = 2.0 * math.pi


def chain_rotation(axes, angles) -> np.ndarray:
    """``R(n1, a1) @ R(n2, a2) @ ...`` for axes (k, 3) and angles (F, k) -> (F, 3, 3)."""
    angles = np.atleast_2d(np.asarray(angles, dtype=np.float64))
    out = np.broadcast_to(np.eye(3), (angles.shape[0], 3, 3)).copy()
    for i, n in enumerate(np.asarray(axes, dtype=np.float64)):
        out = out @ axis_angle_matrix(np.broadcast_to(n, (angles.shape[0], 3)), angles[:, i])
    return out


def _signed_angle(axis, a, b) -> np.ndarray:
    """(F,) angle about unit ``axis`` (3,) from the projections of ``a`` to ``b`` (F, 3)."""
    a = a - (a @ axis)[:, None] * axis
    b = b - (b @ axis)[:, None] * axis
    return np.arctan2(np.cross(a, b) @ axis, np.einsum("fi,fi->f", a, b))


def quaternions(rotations: np.ndarray) -> np.ndarray:
    """(F, 4) unit quaternions (w, x, y, z), w >= 0, of rotations (F, 3, 3) (Shepperd's
    method: from the largest of w, x, y, z, so no branch divides by a small number)."""
    r = np.asarray(rotations, dtype=np.float64)
    tr = np.trace(r, axis1=1, axis2=2)
    diag = np.stack([tr, r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], axis=1)
    k = np.argmax(diag, axis=1)
    q = np.empty((r.shape[0], 4))
    # k = 0: w largest
    s = np.sqrt(np.maximum(1.0 + tr, 1e-300)) * 2.0               # 4 w
    q0 = np.stack([0.25 * s, (r[:, 2, 1] - r[:, 1, 2]) / s, (r[:, 0, 2] - r[:, 2, 0]) / s,
                   (r[:, 1, 0] - r[:, 0, 1]) / s], axis=1)
    s = np.sqrt(np.maximum(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2], 1e-300)) * 2.0   # 4 x
    q1 = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / s, 0.25 * s, (r[:, 0, 1] + r[:, 1, 0]) / s,
                   (r[:, 0, 2] + r[:, 2, 0]) / s], axis=1)
    s = np.sqrt(np.maximum(1.0 - r[:, 0, 0] + r[:, 1, 1] - r[:, 2, 2], 1e-300)) * 2.0   # 4 y
    q2 = np.stack([(r[:, 0, 2] - r[:, 2, 0]) / s, (r[:, 0, 1] + r[:, 1, 0]) / s, 0.25 * s,
                   (r[:, 1, 2] + r[:, 2, 1]) / s], axis=1)
    s = np.sqrt(np.maximum(1.0 - r[:, 0, 0] - r[:, 1, 1] + r[:, 2, 2], 1e-300)) * 2.0   # 4 z
    q3 = np.stack([(r[:, 1, 0] - r[:, 0, 1]) / s, (r[:, 0, 2] + r[:, 2, 0]) / s,
                   (r[:, 1, 2] + r[:, 2, 1]) / s, 0.25 * s], axis=1)
    q = np.choose(k[:, None], [q0, q1, q2, q3])
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def twist_angles(rotations: np.ndarray, axis) -> np.ndarray:
    """(F,) twist angle of each rotation about unit ``axis`` (swing-twist decomposition):
    ``2 atan2(q_v . axis, q_w)`` of its quaternion, in (-pi, pi]."""
    q = quaternions(rotations)
    t = 2.0 * np.arctan2(q[:, 1:] @ np.asarray(axis, dtype=np.float64), q[:, 0])
    return np.where(t > math.pi, t - _TWO_PI, np.where(t <= -math.pi, t + _TWO_PI, t))


def _nearest(value: float, previous: float) -> float:
    """``value`` + a multiple of 2 pi, nearest ``previous``."""
    return value + _TWO_PI * round((previous - value) / _TWO_PI)


def _in_limits(value: float, lower: float, upper: float) -> float:
    """``value`` + a multiple of 2 pi inside [lower, upper] if one is, else in (-pi, pi]."""
    v = math.remainder(value, _TWO_PI)
    for cand in (v, v + _TWO_PI, v - _TWO_PI):
        if lower - 1e-12 <= cand <= upper + 1e-12:
            return cand
    return v


def _unwrap_rows(angles: np.ndarray, limits) -> np.ndarray:
    """Each column shifted by multiples of 2 pi to be nearest the previous frame; the
    first frame within the limits where possible."""
    out = angles.copy()
    for i in range(out.shape[1]):
        out[0, i] = _in_limits(out[0, i], *limits[i])
    d = np.diff(out, axis=0)
    out[1:] = out[0] + np.cumsum(d - _TWO_PI * np.round(d / _TWO_PI), axis=0)
    return out


def three_axis_angles(rotations, axes, limits=None, warn_deg: float = WARN_DEG):
    """Angles (F, 3) of ``R(n1, a1) R(n2, a2) R(n3, a3) = rotations`` (F, 3, 3) for axes
    (3, 3), continuous over the frames; see the module text.

    limits : three (lower, upper) pairs, rad, for the first frame's choice (default open).
    Returns (angles (F, 3), near_lock (F,) bool: frames within ``warn_deg`` of gimbal lock,
    locked (F,) bool: frames where the lock convention was applied).
    """
    r = np.asarray(rotations, dtype=np.float64)
    n1, n2, n3 = (np.asarray(a, dtype=np.float64) for a in axes)
    limits = limits or [(-math.inf, math.inf)] * 3
    f = r.shape[0]
    a = n1 @ n3 - (n1 @ n2) * (n2 @ n3)
    b = n1 @ np.cross(n2, n3)
    c = (n1 @ n2) * (n2 @ n3)
    radius = math.hypot(a, b)
    if radius < 1e-9:
        raise ValueError("the first and second or the second and third axes are parallel: "
                         "no three-angle decomposition")
    phi = math.atan2(b, a)
    d = np.einsum("i,fij,j->f", n1, r, n3)
    spread = np.arccos(np.clip((d - c) / radius, -1.0, 1.0))
    rn3 = r @ n3                                      # (F, 3)
    rtn1 = np.einsum("fji,j->fi", r, n1)              # R^T n1
    branches = []
    for sign in (1.0, -1.0):
        a2 = phi + sign * spread
        r2 = axis_angle_matrix(np.broadcast_to(n2, (f, 3)), a2)
        v = r2 @ n3                                   # R2 n3
        u = np.einsum("fji,j->fi", r2, n1)            # R2^T n1
        a1 = _signed_angle(n1, v, rn3)
        a3 = _signed_angle(n3, rtn1, u)
        perp = np.linalg.norm(v - (v @ n1)[:, None] * n1, axis=1)   # |sin(v, n1)|
        branches.append((np.stack([a1, a2, a3], axis=1), perp))
    perp = branches[0][1]
    near = perp < math.sin(math.radians(warn_deg))
    locked = perp < LOCK_TOLERANCE

    out = np.empty((f, 3))
    prev = None
    for k in range(f):
        cands = []
        for angles, _ in branches:
            cand = angles[k].copy()
            if prev is None:
                cand = np.array([_in_limits(x, *limits[i]) for i, x in enumerate(cand)])
            else:
                cand = np.array([_nearest(x, prev[i]) for i, x in enumerate(cand)])
            if locked[k]:
                cand = _lock_convention(cand, r[k], (n1, n2, n3),
                                        0.0 if prev is None else prev[0], prev)
            cands.append(cand)
        if prev is None:
            inside = [all(lo - 1e-12 <= x <= hi + 1e-12 for x, (lo, hi) in zip(cand, limits))
                      for cand in cands]
            if inside[0] != inside[1]:
                best = cands[0] if inside[0] else cands[1]
            else:
                best = min(cands, key=lambda x: float(np.abs(x).max()))
        else:
            best = min(cands, key=lambda x: float(np.abs(x - prev).sum()))
        out[k] = best
        prev = best
    return out, near, locked


def _lock_convention(cand, r, axes, a1, prev):
    """In gimbal lock: ``a1`` held, ``a3`` the twist about n3 of what remains."""
    n1, n2, n3 = axes
    rest = (axis_angle_matrix(n1, a1) @ axis_angle_matrix(n2, cand[1])).T @ r
    a3 = float(twist_angles(rest[None], n3)[0])
    if prev is not None:
        a3 = _nearest(a3, prev[2])
    return np.array([a1, cand[1], a3])


def two_axis_angles(rotations, axes, limits=None, warn_deg: float = WARN_DEG):
    """Angles (F, 2) of a two-joint chain (axes (2, 3)) nearest ``rotations`` (F, 3, 3):
    ``a1`` by projection of the second axis, ``a2`` the remaining twist; see the module
    text. Returns (angles (F, 2), near_degenerate (F,) bool, degenerate (F,) bool)."""
    r = np.asarray(rotations, dtype=np.float64)
    n1, n2 = (np.asarray(a, dtype=np.float64) for a in axes)
    limits = limits or [(-math.inf, math.inf)] * 2
    f = r.shape[0]
    rn2 = r @ n2
    perp = np.linalg.norm(rn2 - (rn2 @ n1)[:, None] * n1, axis=1)
    degenerate = perp < LOCK_TOLERANCE
    near = perp < math.sin(math.radians(warn_deg))
    a1 = _signed_angle(n1, np.broadcast_to(n2, (f, 3)), rn2)
    a1 = _hold(a1, degenerate)
    rest = np.swapaxes(axis_angle_matrix(np.broadcast_to(n1, (f, 3)), a1), 1, 2) @ r
    a2 = twist_angles(rest, n2)
    return _unwrap_rows(np.stack([a1, a2], axis=1), limits), near, degenerate


def one_axis_angles(rotations, axis, limits=None) -> np.ndarray:
    """(F, 1) twist of each rotation about ``axis``, unwrapped over time."""
    limits = limits or [(-math.inf, math.inf)]
    return _unwrap_rows(twist_angles(rotations, axis)[:, None], limits)


def _hold(values: np.ndarray, hold: np.ndarray) -> np.ndarray:
    """``values`` with the entries flagged in ``hold`` replaced by the last unflagged one
    (0 before any)."""
    if not hold.any():
        return values
    out = values.copy()
    last = 0.0
    for k in range(len(out)):
        if hold[k]:
            out[k] = last
        else:
            last = out[k]
    return out
