"""Stage ``accuracy``: the action line against exact wrapping lengths.

A muscle's action line is a chain of nodes: the end nodes are fixed to bones, the
inner nodes relax to the equilibrium of the belly springs and the force fields. Around
a repulsive field the relaxed chain is a polygon that lies on (just outside) the
obstacle, and its length should approach the *geodesic*: the shortest path between
the two end points that avoids the obstacle's interior. This module gives

- the exact lengths for the three cases that have one: a sphere
  (:func:`geodesic_length_sphere`), an infinite cylinder
  (:func:`geodesic_length_cylinder`) and an ellipsoid in its symmetry plane
  (:func:`geodesic_length_ellipse_plane`);
- one-muscle test scenes around each obstacle (:func:`wrap_case`,
  :func:`wrap_scene_yaml`, written by :func:`muscle_ros.synthetic.obstacle_scene_yaml`)
  with the end swept by a revolute joint about the obstacle's axis;
- :func:`error_table`, the relative length error ``(simulated - exact) / exact``
  by shape and node count over a sweep of wrap angles, with Newton iterations and a
  solver-tolerance sweep. ``muscle-ros bench --stage accuracy`` prints it.

What it shows (field strength 1e6 N/m, influence 2e-5 m):

- the error is positive (the relaxed line is a polygon circumscribing the arc, resting
  about h = influence outside the surface) and falls as ~1/n^2: per segment on the
  arc, a tangent polygon is longer by ``phi^2/12`` for a turn ``phi`` per segment, so
  the relative error is about ``(arc / length) phi^2 / 12 + h wrap / length``;
- ``DEFAULT_NODES = 16`` (ends included) keeps the worst error below 0.5 % for wraps
  up to 120 deg on the sphere (0.26 %), the cylinder (0.20 %) and round the sharp end
  of the ellipsoid (0.44 %); 12 nodes are not enough there (0.78 %), 24 give 0.22 %;
- the solver's left-over error is negligible for the length (below 2e-6 relative at
  any tolerance <= 1e-2; ``test_length_barely_depends_on_the_solver_tolerance`` in
  ``test/test_geodesic.py`` checks 1e-5 between tolerances 1e-2 and 1e-6), and every
  update of the sweeps reaches the default tolerance
  (``test_every_update_reaches_the_default_tolerance``; the table's ``conv`` column).

Units: metres, radians (degrees only where a name says ``_deg``), newtons.
Everything here is numpy/scipy; the simulation goes through :class:`muscle_ros.Scene`
(``from_yaml``, ``set_options``, ``update`` and its results only).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq
from scipy.spatial import ConvexHull

from ..synthetic import obstacle_scene_yaml

SHAPES = ("sphere", "cylinder", "ellipsoid")
#: node count (ends included) recommended for wrapping lines: worst relative length
#: error below 0.5 % for wraps up to 120 deg on all three shapes (the ellipsoid's sharp
#: end is the hardest, 0.44 %); see ``muscle-ros bench --stage accuracy``
DEFAULT_NODES = 16
NODE_COUNTS = (4, 6, 8, 12, 16, 24, 32)
WRAPS_DEG = tuple(float(w) for w in np.linspace(30.0, 120.0, 7))
TOLERANCES = (1e-2, 1e-4, 1e-6)
REFERENCE_TOLERANCE, REFERENCE_ITERATIONS = 1e-10, 2000
ELLIPSE_POINTS = 200_000


def _vec(x, n=None) -> np.ndarray:
    v = np.asarray(x, dtype=np.float64).reshape(-1)
    if n is not None and v.shape != (n,):
        raise ValueError(f"expected {n} coordinates, found {v.shape[0]}")
    if not np.isfinite(v).all():
        raise ValueError(f"expected finite coordinates, found {v.tolist()}")
    return v


def _segment_min_norm(p, q) -> float:
    """Smallest |x| on the segment p -> q (any dimension)."""
    d = q - p
    dd = float(d @ d)
    t = 0.0 if dd == 0.0 else min(max(-float(p @ d) / dd, 0.0), 1.0)
    return float(np.linalg.norm(p + t * d))


# ----------------------------------------------------------------------------
# Circle (sphere, cylinder cross-section)
# ----------------------------------------------------------------------------
def _circle_path(u, v, r):
    """Shortest path from u to v (vectors from the centre, same dimension) round a
    circle/ball of radius r. Returns (length m, arc angle rad); arc angle 0 if straight."""
    du, dv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
    if r <= 0:
        raise ValueError(f"expected a radius > 0, found {r}")
    if du < r or dv < r:
        raise ValueError(f"end points must lie outside the obstacle: distances {du:.6g}, "
                         f"{dv:.6g} m from the centre, radius {r:.6g} m")
    if _segment_min_norm(u, v) >= r:
        return float(np.linalg.norm(v - u)), 0.0
    # angles in forms that keep full precision near 0 and pi (acos does not):
    # gamma = 2 atan2(| u|v| - v|u| |, | u|v| + v|u| |) (Kahan), acos(r/d) = atan2(t, r)
    gamma = 2.0 * math.atan2(float(np.linalg.norm(u * dv - v * du)),
                             float(np.linalg.norm(u * dv + v * du)))
    ta, tb = math.sqrt((du - r) * (du + r)), math.sqrt((dv - r) * (dv + r))
    theta = gamma - math.atan2(ta, r) - math.atan2(tb, r)
    theta = max(theta, 0.0)     # chord grazing the circle: theta is 0 up to rounding
    return ta + tb + r * theta, theta


def _circle_polyline(u2, v2, r, n_arc=400):
    """Points of the shortest planar path from u2 to v2 (2D, from the centre) round
    the circle of radius r: u2, tangent point, arc points, tangent point, v2."""
    length, theta = _circle_path(u2, v2, r)
    if theta == 0.0:
        return np.array([u2, v2])
    du = np.linalg.norm(u2)
    pa, pb = math.atan2(u2[1], u2[0]), math.atan2(v2[1], v2[0])
    turn = (pb - pa + math.pi) % (2 * math.pi) - math.pi     # signed, |turn| = gamma
    s = 1.0 if turn >= 0 else -1.0
    start = pa + s * math.atan2(math.sqrt((du - r) * (du + r)), r)
    ang = start + s * np.linspace(0.0, theta, n_arc)
    arc = r * np.column_stack([np.cos(ang), np.sin(ang)])
    return np.vstack([u2, arc, v2])


def geodesic_length_sphere(a, b, centre, radius) -> float:
    """Length (m) of the shortest path from ``a`` to ``b`` (points (3,), m, outside the
    sphere) that avoids the interior of the sphere of ``centre`` (3,) m and ``radius`` m.

    The straight segment if it misses the sphere; otherwise tangent line + great-circle
    arc + tangent line, in the plane of ``a``, ``b`` and the centre:
    ``sqrt(da^2 - r^2) + sqrt(db^2 - r^2) + r (gamma - acos(r/da) - acos(r/db))`` with
    ``da, db`` the distances from the centre and ``gamma`` the angle a-centre-b.
    Raises ValueError for a point inside the sphere.
    """
    c = _vec(centre, 3)
    return _circle_path(_vec(a, 3) - c, _vec(b, 3) - c, float(radius))[0]


def _cylinder_frame(axis_dir):
    w = _vec(axis_dir, 3)
    n = np.linalg.norm(w)
    if n == 0:
        raise ValueError("expected a non-zero axis direction")
    w = w / n
    e1 = np.cross(w, [1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(w, e1), w


def geodesic_length_cylinder(a, b, axis_point, axis_dir, radius) -> float:
    """Length (m) of the shortest path from ``a`` to ``b`` (3,) m avoiding the interior of
    the infinite cylinder through ``axis_point`` (3,) m along ``axis_dir`` (3,) of ``radius`` m.

    Unrolling the cylinder: with ``L2`` the planar obstacle path in the cross-section
    (the projections of a and b, tangents + arc) and ``dz`` the axial separation, the
    length is ``sqrt(L2^2 + dz^2)`` when the projected chord hits the circle, else the
    straight distance ``|a - b|``. Raises ValueError for a point inside the cylinder.
    """
    e1, e2, w = _cylinder_frame(axis_dir)
    c = _vec(axis_point, 3)
    da, db = _vec(a, 3) - c, _vec(b, 3) - c
    ua, ub = np.array([da @ e1, da @ e2]), np.array([db @ e1, db @ e2])
    l2, theta = _circle_path(ua, ub, float(radius))
    if theta == 0.0:
        return float(np.linalg.norm(db - da))
    dz = float((db - da) @ w)
    return math.hypot(l2, dz)


# ----------------------------------------------------------------------------
# Ellipse (ellipsoid symmetry plane)
# ----------------------------------------------------------------------------
def _ellipse_hull_path(a2, b2, radii, n_points=ELLIPSE_POINTS):
    """Shortest planar path from a2 to b2 (2D, ellipse frame, m) round the ellipse of
    semi-axes ``radii`` (2,): (length m, turning angle rad, polyline (k, 2) m)."""
    rx, ry = float(radii[0]), float(radii[1])
    if rx <= 0 or ry <= 0:
        raise ValueError(f"expected radii > 0, found {[rx, ry]}")
    inv = np.array([1.0 / rx, 1.0 / ry])
    for name, p in (("a", a2), ("b", b2)):
        if np.linalg.norm(p * inv) < 1.0:
            raise ValueError(f"end point {name} = {p.tolist()} lies inside the ellipse")
    if _segment_min_norm(a2 * inv, b2 * inv) >= 1.0:
        return float(np.linalg.norm(b2 - a2)), 0.0, np.array([a2, b2])
    t = np.linspace(0.0, 2.0 * math.pi, n_points, endpoint=False)
    pts = np.vstack([np.column_stack([rx * np.cos(t), ry * np.sin(t)]), a2, b2])
    hull = ConvexHull(pts)
    ring = hull.vertices                       # counter-clockwise in 2D
    ia, ib = n_points, n_points + 1
    where = {int(v): k for k, v in enumerate(ring)}
    if ia not in where or ib not in where:     # one end in the other's shadow cone
        return float(np.linalg.norm(b2 - a2)), 0.0, np.array([a2, b2])
    ka, kb = where[ia], where[ib]
    m = len(ring)
    fwd = ring[np.arange(ka, ka + (kb - ka) % m + 1) % m]          # a -> b counter-clockwise
    bwd = ring[np.arange(ka, ka - (ka - kb) % m - 1, -1) % m]      # a -> b clockwise
    best = None
    for path in (fwd, bwd):
        poly = pts[path]
        length = float(np.linalg.norm(np.diff(poly, axis=0), axis=1).sum())
        if best is None or length < best[0]:
            best = (length, poly)
    length, poly = best
    d0, d1 = poly[1] - poly[0], poly[-1] - poly[-2]
    turn = math.acos(min(max(float(d0 @ d1) / (np.linalg.norm(d0) * np.linalg.norm(d1)),
                             -1.0), 1.0))
    return length, turn, poly


def geodesic_length_ellipse_plane(a, b, centre, radii_xy, axes=None,
                                  n_points=ELLIPSE_POINTS) -> float:
    """Length (m) of the shortest path from ``a`` to ``b`` round an ellipsoid, both
    points in its symmetry plane that holds the two radii ``radii_xy`` (2,) m, the third
    radius (perpendicular to that plane) being the largest.

    a, b, centre : (3,) or (2,) m. axes : (2, dim) unit directions of ``radii_xy[0]``
    and ``radii_xy[1]`` (default: the x and y axes). Points must lie in the plane
    (within 1e-9 m) and outside the ellipse.

    Computed numerically in 2D: the convex hull of a dense ellipse polygon
    (``n_points``, default 200 000: relative error ~1e-11) plus a and b; the hull
    boundary between a and b, the shorter way round, is tangent line + elliptic arc +
    tangent line (or the chord if it misses the ellipse).

    Why the 3D geodesic lies in the plane (a, b in the plane z = 0 of radii rx, ry;
    rz >= rx, ry perpendicular to it):

    - the plane is a mirror plane of the ellipsoid, so the in-plane path is a geodesic:
      an out-of-plane variation and its mirror image change the length equally, so
      the first variation vanishes;
    - it is the *shortest* path because rz is the largest radius. For rx = ry this is
      exact: the map z -> z rx/rz shortens every path (a contraction), keeps a and b,
      and maps the ellipsoid onto the ball of radius rx and its exterior onto the
      ball's exterior; so any path round the ellipsoid is at least as long as the
      shortest one round the ball, which is the great-circle path in the plane of a,
      b and the centre -- the plane z = 0, where ball and ellipsoid have the same
      section, so it is this planar path. For rx != ry the same holds because leaving
      the plane lifts the path towards the long axis, where the body reaches further;
      the tests check it numerically (a line relaxed from starts lifted out of the
      plane by up to rz/2 settles back in it, at this length). With the *smallest*
      radius perpendicular (an oblate body) it would be false: near-opposite points
      are then joined more shortly over the flat face.
    """
    c = _vec(centre)
    pa, pb = _vec(a, c.size) - c, _vec(b, c.size) - c
    ax = np.eye(c.size)[:2] if axes is None else np.asarray(axes, dtype=np.float64)
    if ax.shape != (2, c.size):
        raise ValueError(f"expected axes of shape (2, {c.size}), found {ax.shape}")
    a2, b2 = ax @ pa, ax @ pb
    for name, p, p2 in (("a", pa, a2), ("b", pb, b2)):
        if np.linalg.norm(p - ax.T @ p2) > 1e-9:
            raise ValueError(f"point {name} is not in the plane of the ellipse")
    return _ellipse_hull_path(a2, b2, _vec(radii_xy, 2), n_points)[0]


# ----------------------------------------------------------------------------
# Test scenes
# ----------------------------------------------------------------------------
def _rot_z(q):
    c, s = math.cos(q), math.sin(q)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class WrapCase:
    """One obstacle with a fixed origin and an insertion swept about the obstacle's axis.

    The obstacle is centred at ``centre`` with its axes along the scene axes; the
    insertion turns about the z axis through ``centre`` with the joint ``sweep`` (rad):
    ``b(q) = centre + Rz(q) (b0 - centre)``. The exact path lies in the plane z = 0
    (sphere, ellipsoid); on the cylinder it rises linearly with the arc length of its
    cross-section path (tangent, helix, tangent: a straight line once unrolled).

    shape : "sphere", "cylinder" (a capsule much longer than the path) or "ellipsoid"
    radii : (3,) m: sphere (r, r, r); cylinder (r, r, half_length); ellipsoid (rx, ry, rz)
    origin, b0 : (3,) m, the end points at the rest posture (q = 0)
    """

    shape: str
    centre: np.ndarray
    radii: np.ndarray
    origin: np.ndarray
    b0: np.ndarray
    joint: str = "sweep"
    _cache: dict = field(default_factory=dict, repr=False)

    def insertion(self, q: float) -> np.ndarray:
        """Insertion point (3,) m at joint angle ``q`` rad."""
        return self.centre + _rot_z(q) @ (self.b0 - self.centre)

    def _planar(self, q, n_points=ELLIPSE_POINTS):
        """(length m, wrap angle rad, 3D polyline) of the exact path at ``q``."""
        a, b = self.origin - self.centre, self.insertion(q) - self.centre
        if self.shape == "ellipsoid":
            length, turn, poly = _ellipse_hull_path(a[:2], b[:2], self.radii[:2], n_points)
            return length, turn, np.column_stack([poly, np.full(len(poly), a[2])])
        r = self.radii[0]
        if self.shape == "sphere":
            e1 = a / np.linalg.norm(a)
            e2 = b - (b @ e1) * e1
            e2 = e2 / np.linalg.norm(e2)
            u2, v2 = np.array([a @ e1, 0.0]), np.array([b @ e1, b @ e2])
            length, theta = _circle_path(u2, v2, r)
            poly2 = _circle_polyline(u2, v2, r)
            return length, theta, poly2[:, :1] * e1 + poly2[:, 1:] * e2
        # cylinder along z: unrolled, z grows linearly with the planar arc length
        u2, v2 = a[:2], b[:2]
        l2, theta = _circle_path(u2, v2, r)
        poly2 = _circle_polyline(u2, v2, r)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly2, axis=0), axis=1))])
        z = a[2] + (b[2] - a[2]) * s / s[-1]
        length = math.hypot(l2, b[2] - a[2]) if theta > 0 else float(np.linalg.norm(b - a))
        return length, theta, np.column_stack([poly2, z])

    def exact_length(self, q: float) -> float:
        """Geodesic length (m) at joint angle ``q`` rad, from the public exact functions
        (cached: the ellipse takes a 200 000-point hull)."""
        key = ("L", float(q))
        if key not in self._cache:
            b = self.insertion(q)
            if self.shape == "sphere":
                out = geodesic_length_sphere(self.origin, b, self.centre, self.radii[0])
            elif self.shape == "cylinder":
                out = geodesic_length_cylinder(self.origin, b, self.centre, [0, 0, 1],
                                               self.radii[0])
            else:
                out = geodesic_length_ellipse_plane(self.origin, b, self.centre, self.radii[:2])
            self._cache[key] = out
        return self._cache[key]

    def wrap_angle(self, q: float, n_points: int = ELLIPSE_POINTS) -> float:
        """Turning angle (rad) of the exact path at ``q``: the arc angle on the circle,
        the angle between the two tangent lines on the ellipse (0: straight)."""
        return self._planar(q, n_points)[1]

    def path(self, q: float) -> np.ndarray:
        """The exact path at ``q`` as a dense polyline (k, 3) m, scene frame."""
        return self._planar(q)[2] + self.centre

    def q_for_wrap(self, wrap_deg: float) -> float:
        """Joint angle (rad) at which the exact path turns by ``wrap_deg`` degrees (> 0).
        The ellipse's turning angle is found on a 20 000-point polygon (error ~1e-4 rad):
        the wrap is a nominal sweep position, the exact length is then computed at it."""
        key = ("q", round(float(wrap_deg), 9))
        if key not in self._cache:
            target = math.radians(wrap_deg)
            if not 0 < target < math.pi:
                raise ValueError(f"expected a wrap in (0, 180) deg, found {wrap_deg}")

            def f(q):
                return self.wrap_angle(q, 20_000) - target

            step = 0.05 if f(0.0) < 0 else -0.05
            lo = 0.0
            hi = lo + step
            while (f(hi) < 0) == (step > 0):
                lo, hi = hi, hi + step
                if abs(hi) > 2 * math.pi:
                    raise ValueError(f"{self.shape}: a wrap of {wrap_deg} deg is not reached")
            self._cache[key] = brentq(f, min(lo, hi), max(lo, hi), xtol=1e-12)
        return self._cache[key]

    def clearance(self, nodes) -> float:
        """Smallest scaled radius (1 on the obstacle surface) over the nodes (k, 3) m and
        over every segment's closest point: ``|D^-1 (x - c)|`` for the sphere and the
        ellipsoid (the field's own measure), distance to the axis / r for the cylinder
        (exact while every node lies within the capsule's straight part, checked)."""
        x = np.asarray(nodes, dtype=np.float64) - self.centre
        if self.shape == "cylinder":
            if np.abs(x[:, 2]).max() >= self.radii[2]:
                raise ValueError("a node lies beyond the capsule's straight part")
            q = x[:, :2] / self.radii[0]
        else:
            q = x / self.radii
        rho = float(np.linalg.norm(q, axis=1).min())
        for p, p1 in zip(q[:-1], q[1:]):
            rho = min(rho, _segment_min_norm(p, p1))
        return rho


def wrap_case(shape: str, rest_wrap_deg: float = 15.0) -> WrapCase:
    """The standard wrapping geometry for ``shape`` (m), rest posture turning by
    ``rest_wrap_deg``.

    - sphere: r = 0.04 m at the origin; both end points 1.07 r from the centre, so the
      wrap reaches 120 deg while the angle a-centre-b stays below 162 deg (far enough
      from 180 deg, where the plane of the path would be undefined);
    - cylinder: r = 0.03 m along z, a capsule of half length 0.2 m (the path stays
      within |z| <= 0.025 m, far from the caps); end points 1.07 r from the axis,
      0.05 m apart along it;
    - ellipsoid: radii (0.05, 0.03, 0.08) m (the largest perpendicular to the path's
      plane z = 0); origin on the minor-axis side, insertion turning round the
      sharp end on the circle of radius 1.07 * 0.05 m.
    """
    centre = np.zeros(3)
    if shape == "sphere":
        r = 0.04
        radii = np.array([r, r, r])
        origin = np.array([1.07 * r, 0.0, 0.0])
        b_dir = 1.07 * r
        z_b = 0.0
    elif shape == "cylinder":
        r = 0.03
        radii = np.array([r, r, 0.2])
        origin = np.array([1.07 * r, 0.0, -0.025])
        b_dir = 1.07 * r
        z_b = 0.025
    elif shape == "ellipsoid":
        radii = np.array([0.05, 0.03, 0.08])
        ang = math.radians(-80.0)
        origin = 1.1 * np.array([radii[0] * math.cos(ang), radii[1] * math.sin(ang), 0.0])
        b_dir = 1.07 * radii[0]
        z_b = 0.0
    else:
        raise ValueError(f"unknown shape '{shape}' (expected one of: {', '.join(SHAPES)})")
    case = WrapCase(shape, centre, radii, origin, origin.copy())
    # place b0 on its circle where the path turns by rest_wrap_deg: search the polar angle
    pa = math.atan2(origin[1], origin[0])

    def at(phi):
        return np.array([b_dir * math.cos(phi), b_dir * math.sin(phi), z_b])

    def turn(phi):
        case.b0 = at(phi)
        return case.wrap_angle(0.0, 20_000) - math.radians(rest_wrap_deg)

    lo = pa + 0.01
    while turn(lo) > 0:               # start from a straight (unwrapped) position
        lo -= 0.05
    hi = lo
    while turn(hi) < 0:
        hi += 0.05
    case.b0 = at(brentq(turn, hi - 0.05, hi, xtol=1e-13))
    case._cache.clear()
    return case


def _scaled(case: WrapCase, x):
    """Scaled coordinates (N, 3) and the mask of their radial components: sphere and
    ellipsoid ``(x - c) / radii`` (all three radial); cylinder ``(x/r, y/r, z)``."""
    d = np.asarray(x, dtype=np.float64) - case.centre
    if case.shape == "cylinder":
        return d / np.array([case.radii[0], case.radii[0], 1.0]), np.array([1.0, 1.0, 0.0])
    return d / case.radii, np.ones(3)


def _unscaled(case: WrapCase, q):
    if case.shape == "cylinder":
        return case.centre + q * np.array([case.radii[0], case.radii[0], 1.0])
    return case.centre + q * case.radii


#: m: a surface wrap's authored start clears the surface by 1.5 x this (any band)
SURFACE_START = 1e-4


def _initial_nodes(case: WrapCase, n_nodes: int, influence: float) -> np.ndarray:
    """``n_nodes`` points (m) at equal arc length along the exact rest path, the inner
    ones pushed outward (radially in scaled space) until every segment clears the
    obstacle by about ``influence``: a start on the intended side, the field at rest."""
    path = case.path(0.0)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    want = np.linspace(0.0, s[-1], n_nodes)
    x = np.column_stack([np.interp(want, s, path[:, k]) for k in range(3)])
    x[0], x[-1] = case.origin, case.b0
    q, radial = _scaled(case, x)
    smallest = case.radii[0] if case.shape == "cylinder" else case.radii.min()
    target = 1.0 + 1.5 * influence / smallest
    # a segment from an end point cannot clear more than that end point does: with a
    # band thicker than the end's clearance, pushing its inner node could never satisfy
    # it and multiplied the node out to 1e14 m
    ends = (float(np.linalg.norm(q[0] * radial)), float(np.linalg.norm(q[-1] * radial)))
    for _ in range(500):
        moved = False
        for i in range(n_nodes - 1):
            rho = _segment_min_norm(q[i] * radial, q[i + 1] * radial)
            goal = target
            if i == 0:
                goal = min(goal, ends[0])
            if i == n_nodes - 2:
                goal = min(goal, ends[1])
            if rho < goal * (1.0 - 1e-12):
                for j in (i, i + 1):
                    if 0 < j < n_nodes - 1:
                        q[j] = np.where(radial > 0, q[j] * (goal / rho), q[j])
                        moved = True
        if not moved:
            break
    return _unscaled(case, q)


def wrap_scene_yaml(shape: str, n_nodes: int, *, strength: float = 1e6,
                    influence: float = 2e-5, tolerance: float | None = None,
                    max_iterations: int | None = None, case: WrapCase | None = None,
                    tilt: float = 0.0, wrap: str = "band") -> str:
    """YAML text of a one-muscle scene ``wrap`` around one repulsive obstacle.

    Bones: ``base`` (root, holds the obstacle, the origin node and the inner nodes'
    predefined positions, so a warm start begins at the last equilibrium) and ``end``,
    turned by the revolute joint ``sweep`` (rad) about the z axis through the obstacle
    centre, holding the insertion node. The ``n_nodes - 2`` inner nodes are dynamic,
    authored at equal arc length along the exact rest path of ``case`` (default
    :func:`wrap_case`), pushed just outside the obstacle: the relaxation starts on the
    intended side, and since the belly springs have zero-force length 0 and equal
    tension on a frictionless obstacle means lengths in the ratio of the authored rest
    lengths, the segments stay (about) equal at every posture.

    shape : "sphere" (ellipsoid field with equal radii), "cylinder" (capsule field
    much longer than the path) or "ellipsoid". strength : field stiffness k (N/m);
    influence : field margin h (m): the line rests about h outside the surface (a
    length bias of about h * wrap / length), pressed in by (node force) / k.
    wrap : ``band`` (the geometry is the band's inner edge) or ``surface`` (the
    geometry is the surface the line lies on; the band is inside it).
    tolerance, max_iterations : solver settings written into the scene (None: defaults).
    tilt : m, lifts the inner nodes' start along z (out of the path's plane for the
    sphere and the ellipsoid) by up to this much.
    """
    if n_nodes < 3:
        raise ValueError(f"expected at least 3 nodes (one dynamic), found {n_nodes}")
    case = case or wrap_case(shape)
    if case.shape != shape:
        raise ValueError(f"shape '{shape}' does not match the case's shape '{case.shape}'")
    # a surface wrap's band lies inside the surface: its start clears the surface by the
    # same 0.15 mm whatever the band (as test_field_surface starts it), so that its rows
    # differ by the band alone
    x = _initial_nodes(case, n_nodes, influence if wrap == "band" else SURFACE_START)
    if tilt:
        x[1:-1, 2] += tilt * np.sin(np.linspace(0, math.pi, n_nodes)[1:-1])
    return obstacle_scene_yaml(shape, case.centre, case.radii, x, strength=strength,
                               influence=influence, tolerance=tolerance,
                               max_iterations=max_iterations, joint=case.joint, wrap=wrap)


# ----------------------------------------------------------------------------
# Sweeps and the error table
# ----------------------------------------------------------------------------
@dataclass
class Sweep:
    """One scene swept over the wrap angles (k positions).

    wraps_deg : (k,) nominal turning angle of the exact path (deg)
    exact, length : (k,) m; error : (k,) relative ``(length - exact) / exact``
    iterations : (k,) Newton iterations per update; residual : (k,) final largest net
    force on a dynamic node / pretension; clearance : (k,) smallest scaled radius;
    seconds : (k,) wall time of each update (s)
    """

    shape: str
    n_nodes: int
    tolerance: float
    max_iterations: int
    wraps_deg: np.ndarray
    exact: np.ndarray
    length: np.ndarray
    error: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    clearance: np.ndarray
    seconds: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def mean_error(self) -> float:
        return float(np.mean(self.error))

    @property
    def worst_error(self) -> float:
        """The error of largest magnitude, with its sign."""
        return float(self.error[np.argmax(np.abs(self.error))])

    @property
    def median_iterations(self) -> float:
        return float(np.median(self.iterations))

    @property
    def converged(self) -> int:
        """Updates whose residual reached the tolerance."""
        return int(np.sum(self.residual <= self.tolerance))


def run_sweep(shape: str, n_nodes: int, *, tolerance: float | None = None,
              max_iterations: int | None = None, wraps_deg=WRAPS_DEG,
              case: WrapCase | None = None, strength: float = 1e6,
              influence: float = 2e-5, wrap: str = "band") -> Sweep:
    """Build the wrap scene, update it through the sweep (in order, each update warm
    started from the last) and compare each relaxed length with the geodesic.
    ``tolerance`` / ``max_iterations``: solver settings (None: the scene defaults)."""
    from ..scene import Scene

    case = case or wrap_case(shape)
    scene = Scene.from_yaml(wrap_scene_yaml(shape, n_nodes, strength=strength,
                                            influence=influence, case=case, wrap=wrap))
    if tolerance is not None:
        scene.set_options(tolerance=float(tolerance))
    if max_iterations is not None:
        scene.set_options(max_iterations=int(max_iterations))
    rows = []
    for w in wraps_deg:
        q = case.q_for_wrap(w)
        t0 = time.perf_counter()
        m = scene.update({case.joint: q})["wrap"]
        dt = time.perf_counter() - t0
        exact = case.exact_length(q)
        rows.append((w, exact, m.length, (m.length - exact) / exact, m.iterations, m.residual,
                     case.clearance(m.nodes), dt))
    cols = [np.array(c, dtype=np.float64) for c in zip(*rows)]
    opts = scene.options
    return Sweep(shape, n_nodes, opts.tolerance, opts.max_iterations,
                 cols[0], cols[1], cols[2], cols[3], cols[4].astype(int), cols[5], cols[6],
                 cols[7])


def error_table(shapes=SHAPES, node_counts=NODE_COUNTS, tolerances=TOLERANCES,
                default_nodes: int = DEFAULT_NODES, wraps_deg=WRAPS_DEG, **scene_kw) -> dict:
    """Sweeps for every shape and node count (scene solver defaults), and for every
    tolerance at ``default_nodes``, plus a tightly converged reference per shape
    (tolerance 1e-10, up to 2000 iterations) that shows how much of the length error
    is left-over solver error. Returns ``{"nodes": [Sweep], "tolerance": [Sweep],
    "reference": {shape: Sweep}, ...}``; ``scene_kw`` goes to :func:`run_sweep`
    (strength, influence, max_iterations)."""
    cases = {s: wrap_case(s) for s in shapes}
    by_nodes = [run_sweep(s, n, wraps_deg=wraps_deg, case=cases[s], **scene_kw)
                for s in shapes for n in node_counts]
    by_tol = [run_sweep(s, default_nodes, tolerance=t, wraps_deg=wraps_deg, case=cases[s],
                        **scene_kw) for s in shapes for t in tolerances]
    kw = dict(scene_kw, max_iterations=REFERENCE_ITERATIONS)
    reference = {s: run_sweep(s, default_nodes, tolerance=REFERENCE_TOLERANCE,
                              wraps_deg=wraps_deg, case=cases[s], **kw) for s in shapes}
    return {"nodes": by_nodes, "tolerance": by_tol, "reference": reference,
            "default_nodes": default_nodes, "wraps_deg": np.asarray(wraps_deg, dtype=np.float64)}


def format_error_table(table: dict) -> str:
    """Plain-text rendering of :func:`error_table`."""
    wraps = table["wraps_deg"]
    by_tol = {(s.shape, s.tolerance): s for s in table["tolerance"]}
    tols = sorted({s.tolerance for s in table["tolerance"]}, reverse=True)
    out = [f"Relative length error (simulated - exact) / exact, in %, over {len(wraps)} end "
           f"positions (wrap {wraps.min():.0f}..{wraps.max():.0f} deg, revolute sweep, warm "
           "started);",
           "iterations = Newton iterations per update; conv = updates whose residual reached "
           "the tolerance.",
           "The worst-error columns on the right re-run the default node count "
           f"({table['default_nodes']}) at each solver tolerance.", ""]
    tol_head = "".join(f"  worst@{t:.0e}" for t in tols)
    head = (f"{'shape':<10}{'nodes':>6}{'mean err %':>12}{'worst err %':>13}"
            f"{'median it':>11}{'max it':>8}{'conv':>6}{'max resid':>11}{'min clear':>11}")
    out += [head + tol_head, "-" * (len(head) + len(tol_head))]
    for s in table["nodes"]:
        line = (f"{s.shape:<10}{s.n_nodes:>6}{100 * s.mean_error:>12.4f}"
                f"{100 * s.worst_error:>13.4f}{s.median_iterations:>11.1f}"
                f"{int(s.iterations.max()):>8}{s.converged:>4}/{len(s.error):<1}"
                f"{s.residual.max():>11.1e}{s.clearance.min():>11.6f}")
        if s.n_nodes == table["default_nodes"]:
            line += "".join(f"{100 * by_tol[(s.shape, t)].worst_error:>12.4f}" if
                            (s.shape, t) in by_tol else f"{'':>12}" for t in tols)
        out.append(line)
    out += ["", f"Solver tolerance sweep at {table['default_nodes']} nodes "
            "(residual: largest net force on a dynamic node / pretension):", ""]
    head2 = (f"{'shape':<10}{'tolerance':>10}{'mean err %':>12}{'worst err %':>13}"
             f"{'median it':>11}{'max it':>8}{'conv':>6}{'max resid':>11}"
             f"{'|dL|/L vs ref':>15}")
    out += [head2, "-" * len(head2)]
    ref = table.get("reference", {})
    rows = list(table["tolerance"]) + [ref[k] for k in ref]
    for s in rows:
        r = ref.get(s.shape)
        dl = "" if r is None else f"{np.abs(s.length - r.length).max() / r.length.min():>15.1e}"
        label = f"{s.tolerance:.0e}" + ("*" if s is r else "")
        out.append(f"{s.shape:<10}{label:>10}{100 * s.mean_error:>12.4f}"
                   f"{100 * s.worst_error:>13.4f}{s.median_iterations:>11.1f}"
                   f"{int(s.iterations.max()):>8}{s.converged:>4}/{len(s.error):<1}"
                   f"{s.residual.max():>11.1e}{dl}")
    if ref:
        out.append(f"* reference: tolerance {REFERENCE_TOLERANCE:.0e}, max_iterations "
                   f"{REFERENCE_ITERATIONS}; |dL|/L: largest length difference from it.")
    return "\n".join(out)


def run(quick: bool = False, out=print) -> dict:
    """Print the stage's table through ``out``; return it. ``quick``: two node counts,
    one tolerance, three wraps (a smoke run; the figures are then coarse)."""
    if quick:
        table = error_table(node_counts=(8, DEFAULT_NODES), tolerances=(1e-2,),
                            wraps_deg=WRAPS_DEG[::3])
    else:
        table = error_table()
    out("\naccuracy of wrapping action lines against exact geodesic lengths:")
    for line in format_error_table(table).splitlines():
        out("  " + line)
    return table
