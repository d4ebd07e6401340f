"""Muscle surface meshes driven by the action-line frames (paper section 3.3).

All muscles of a scene are one mesh array: ``V`` vertices and ``T`` triangles
concatenated, muscle ``m`` owning vertices ``vert_adr[m] : vert_adr[m] +
vert_num[m]`` and triangles ``tri_adr[m] : ...`` (global vertex indices).

Rest meshes are generated from the relaxed rest action line (profiles
``fusiform`` and ``cylinder``: ``rings`` cross-sections of ``sides`` vertices
spread along the arc length, end caps closed; the mesh is closed, every edge
shared by two triangles, oriented outward) or given as arrays (a mesh file is
read by the adapter :mod:`muscle_ros.io.mesh_files`, which fills
``MeshSpec.vertices`` and ``MeshSpec.triangles``; the core never opens a file).

Binding (once, at rest, :func:`bind_vertices`): each vertex is bound to the two
nearest delimiting planes -- the planes through consecutive nodes ``a``,
``b = a + 1`` with normals ``Z_a``, ``Z_b`` -- between which it lies (signed
distances ``d_a >= 0 >= d_b``); where the planes of a bent line intersect and
several pairs qualify, the pair whose segment is nearest the vertex wins.
Vertices before the first plane follow the first frame (weight 0), beyond the
last plane the last frame (weight 1). The weight is ``w = d_a / (d_a - d_b)``;
the vertex keeps its coordinates ``p_a``, ``p_b`` in both node frames.

Deformation (every posture, :func:`deform_meshes`)::

    v = A_v + k R_v
    A_v = (1 - w) (x_a + Z_a pz_a) + w (x_b + Z_b pz_b)
    R_v = |R_v^rest| unit((1 - w) F_a pxy_a + w F_b pxy_b)

with ``k`` the vertex's radial factor: every vertex is its axial part ``A_v``
(from x and Z) plus ``k`` times its radial part ``R_v`` (from X and Y), one
pass over the vertices of the whole scene (:func:`.kernels.deform_vertices`).
The paper's ``(1 - w) F_a S p_a + w F_b S p_b`` blends the radial part linearly,
which shortens it where the two frames turn relative to each other (by cos(phi / 2)
half-way for a turn phi: a segment twisted by 77 degrees lost a quarter of its
volume); scaled back to its rest length (``bind_radial``) the blend is a normalised
interpolation of the rotation, and at rest the mesh is exactly the rest mesh.

Ring binding (``MeshSpec.binding == "rings"``, generated profiles only): for lines
that fold back on themselves, where a tube bound to the planes turns inside out (a ring
in the bisecting plane of a sharp node reaches back along a segment shorter than its
radius, and a band of triangles spans the fold with no vertex on it). The rest mesh is
``rings`` placed by :func:`ring_places` -- one at every node, the others evenly along
each segment -- and every posture places them again on the line
(:func:`.kernels.ring_axes`): a ring's centre on its chord, its axes the normalised blend
of the frames at its segment's ends, each vertex ``v = C_r + k (X_r lx + Y_r ly)`` with
its rest ring coordinates (lx, ly). At a node between two tendon segments the frame
at that end is the segment's own (perpendicular rings), and the node's ring is the mitre
of the two tubes, shrunk as a whole to reach along either segment at most RING_PINCH
cos(theta / 2) of the way to the next ring: through a fold the tube pinches to the node
(to a point at 180 degrees). The frames are the rings' own: parallel transport along the
polyline from the first end frame (each step through the node frame's Z), turned
by the node frames' twist (followed node by node, so unwrapped as theirs is) spread by
arc length; a function of the nodes and the node frames. The rest mesh is exactly the
mesh at rest.

Isotonic contraction: the per-segment elongation ``e`` (current length /
relaxed rest length) is interpolated along the line by a cubic spline, giving
each vertex its own elongation at its rest arc length ``s_v = S_a + w L_a``.
Two splines (``compile_meshes(..., spline=)``):

- ``area`` (default): the spline carries ``g = 1 / e`` -- the cross-section
  area factor of the volume rule -- as the derivative of the cubic spline
  (scipy ``CubicSpline``, not-a-knot) through its running integral at the
  nodes, ``G(S_j) = sum_{i<j} L_i g_i``. Its mean over every segment is then
  exactly ``g_i`` (``G(S_{i+1}) - G(S_i) = L_i g_i``), so a straight cylinder
  keeps its volume to round-off however unevenly its segments shorten, while
  the profile is still smooth (C1) across nodes.
- ``midpoint``: the cubic spline (not-a-knot) through ``e`` at the segment
  midpoints, held constant beyond the first and last midpoints (the paper's
  reading). It interpolates but does not preserve segment means: between a
  stiff tendon (e = 1) and a shortened belly it overshoots, and the volume rule
  then gains or loses a few per cent (figures in :mod:`muscle_ros.bench.mesh`).

A spline is linear in its data, so the map from the ``N - 1`` segment values to
the vertex values is one fixed sparse matrix (or two) compiled once. It is
evaluated at the distinct vertex parameters only (muscle, tendon flag, rest arc
length quantised to :data:`PARAM_STEP`) and gathered to the vertices. Radial factor ``k`` per rule:

- ``volume`` (default): ``k = 1 / sqrt(e)``. Cross-section area times length
  stays constant, so a shortening belly bulges and keeps its volume -- what a
  muscle does (it is nearly incompressible).
- ``paper``: ``k = sqrt(e)``, as the scanned paper reads. A shortening muscle
  then *thins*: its volume goes as ``e^2`` (-51 % at 30 % shortening), far from
  the 6 % the paper reports; the formula is most likely a scanning error for
  ``1 / sqrt(e)``. Offered to reproduce the text.
- ``exact``: ``volume`` times one extra radial factor ``lam`` per muscle,
  solved so that the closed mesh keeps its rest volume. The mesh volume (sum of
  signed tetrahedra) is exactly a cubic polynomial in ``lam`` (every vertex is
  affine in it), so its four coefficients are computed in one pass over the
  triangles and ``lam`` found by Newton's method on the cubic from ``lam = 1``
  -- exact to round-off, where a secant on re-deformed meshes would take 2-3
  volume passes and stop at their tolerance. Cost: about 4 volume passes
  (measured 5-7x linear blend skinning at 20,500 vertices). Meshes that are not
  closed keep ``lam = 1``.

Where the elongation comes from (``MeshSpec.elongation``, per muscle):

- ``segment`` (default, the paper's): each segment's own ``e``.
- ``belly``: the belly bulges as a whole: every belly segment gets one elongation,
  the rest-volume weighted mean ``e_b = sum V0_i e_i / sum V0_i`` over the belly
  segments (tendon segments keep their own), before the spline. It is for lines
  whose path points are bound to their bones (as OpenSim's are): there the belly
  segments between two points on one bone never change length and a joint-crossing
  segment takes it all, so per segment the belly would bulge at one end only. The
  volume rule still holds: segment ``i``'s part of the belly keeps its cross-sections
  scaled by ``1 / e_b`` over its length ``e_i L0_i``, so the belly's volume is ``sum
  V0_i e_i / e_b = sum V0_i``. ``V0_i = pi mean(r^2) L0_i`` from the radial lengths of
  the vertices bound to the segment at rest; ``e_b`` is linear in the segment
  elongations: one sparse map compiled once.

Tendon portions (vertices bound to a tendon segment) are not scaled (k = 1,
lam = 1). Elongations are clamped to [E_MIN, E_MAX] before use; non-finite
ones count as 1.

Units: metres, m^3. Colours: (V, 4) float32 RGBA in [0, 1].
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
from scipy.interpolate import CubicSpline

from . import kernels
from .options import VOLUME_RULES as RULES
SPLINES = ("area", "midpoint")
from .spec import MESH_PROFILES as PROFILES  # noqa: E402  (one definition, in the spec)
E_MIN, E_MAX = 0.05, 20.0        # elongation clamp
LAM_MIN, LAM_MAX = 0.2, 5.0      # exact-volume factor clamp
NEWTON_STEPS = 12
#: m: vertex arc lengths are quantised to this to share their elongation. The vertices
#: of one ring of a generated tube lie up to a few mm apart along the line where the
#: ring crosses a bent node's plane, so exact arc lengths (1e-12 m) gave 10,869
#: parameters for the bundled scene's 20,500 vertices; 1 um gives 3,891, and
#: param_elongation drops from 53 to 32 us. Over 300 random postures of the bundled
#: scene that moved vertices by at most 0.17 um and belly elongations by 4e-4; tendon
#: elongations (colour only: tendons keep their radius) by up to 0.04, where a tendon
#: string's spline is steep. 0.1 mm (761 parameters) moved belly elongations by 0.036.
#: test_mesh.py::test_quantised_parameters_move_vertices_by_under_a_micrometre
PARAM_STEP = 1e-6
VOLUME_CHUNK = 8192                 # triangles per pass of the exact rule's cubic


# ----------------------------------------------------------------------------
# Mesh utilities
# ----------------------------------------------------------------------------
def _cross(a, b):
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def is_closed(triangles) -> bool:
    """True if every edge is shared by exactly two triangles, traversed once in each
    direction (closed, manifold at edges, consistently oriented).

    triangles : (T, 3) int.
    """
    t = np.asarray(triangles, dtype=np.int64)
    if len(t) == 0:
        return False
    e = t[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    if np.any(e[:, 0] == e[:, 1]):
        return False
    base = int(t.max()) + 1
    fwd = np.sort(e[:, 0] * base + e[:, 1])
    rev = np.sort(e[:, 1] * base + e[:, 0])
    return bool(np.all(fwd[1:] != fwd[:-1]) and np.array_equal(fwd, rev))


def signed_volume(vertices, triangles, tri_group=None, n_groups=1, origin=None):
    """Signed volume (m^3) of closed triangle meshes: the sum of the signed tetrahedra
    ``(v0 - o) . ((v1 - o) x (v2 - o)) / 6``; positive for outward orientation
    (:func:`.kernels.mesh_volumes`).

    vertices : (V, 3); triangles : (T, 3) int; tri_group : optional (T,) int group
    of each triangle; origin : optional (n_groups, 3) reference points (any point
    gives the same volume for a closed mesh; one near the mesh limits round-off).
    Returns (n_groups,) float.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    t = np.ascontiguousarray(triangles, dtype=np.int64)
    g = np.zeros(len(t), dtype=np.intp) if tri_group is None else \
        np.ascontiguousarray(tri_group, dtype=np.intp)
    o = np.zeros((n_groups, 3)) if origin is None else \
        np.ascontiguousarray(origin, dtype=np.float64).reshape(n_groups, 3)
    return kernels.mesh_volumes(v, t, g, o, np.zeros(n_groups))


# ----------------------------------------------------------------------------
# Rest meshes generated from the rest line
# ----------------------------------------------------------------------------
def radius_profile(s, node_s, seg_tendon, profile="fusiform", belly_radius=0.01,
                   tendon_radius=0.003):
    """Radius (m) at rest arc lengths ``s`` (m) along a line.

    node_s : (n,) arc length of each node (0 at the first); seg_tendon : (n-1,) bool.
    ``cylinder``: ``belly_radius`` on belly segments, ``tendon_radius`` on tendon
    segments. ``fusiform``: ``tendon_radius`` on the tendons, and over the belly
    span (first belly segment's start to last belly segment's end) a raised-sine
    bulge ``rt + (rb - rt) sin^2(pi u)``, u in [0, 1] across the span: C1, it
    meets the tendon radius with zero slope. A line without belly segments is a
    tendon cylinder.
    """
    s = np.asarray(s, dtype=np.float64)
    node_s = np.asarray(node_s, dtype=np.float64)
    tendon = np.asarray(seg_tendon, dtype=bool)
    seg = np.clip(np.searchsorted(node_s, s, side="right") - 1, 0, len(tendon) - 1)
    if profile == "cylinder":
        return np.where(tendon[seg], tendon_radius, belly_radius)
    if profile != "fusiform":
        raise ValueError(f"unknown profile '{profile}' (expected one of {PROFILES})")
    belly = np.flatnonzero(~tendon)
    if len(belly) == 0:
        return np.full_like(s, tendon_radius)
    sa, sb = node_s[belly[0]], node_s[belly[-1] + 1]
    u = np.clip((s - sa) / (sb - sa), 0.0, 1.0)
    return tendon_radius + (belly_radius - tendon_radius) * np.sin(np.pi * u) ** 2


def tube_mesh(nodes, frames, seg_tendon, profile="fusiform", belly_radius=0.01,
              tendon_radius=0.003, rings=24, sides=16):
    """A closed, outward-oriented tube around one rest line.

    nodes : (n, 3) m; frames : (n, 3, 3) node frames (columns X, Y, Z);
    seg_tendon : (n-1,) bool. ``rings`` cross-sections at equal arc-length steps
    from the first node to the last, each of ``sides`` vertices; a ring's centre
    is on the polyline and its axes interpolate the two node frames around it
    (so the end rings lie in the end planes). Two cap centres (the end nodes)
    close the tube with triangle fans.
    Returns vertices (rings * sides + 2, 3) float64 and triangles
    (2 sides (rings - 1) + 2 sides, 3) int64. Vertex ``r * sides + i`` is ring ``r``,
    angle ``2 pi i / sides`` from X toward Y; the caps are the last two vertices.
    """
    x = np.asarray(nodes, dtype=np.float64)
    f = np.asarray(frames, dtype=np.float64)
    if rings < 2 or sides < 3:
        raise ValueError(f"need rings >= 2 and sides >= 3, found {rings}, {sides}")
    seg_len = np.linalg.norm(np.diff(x, axis=0), axis=1)
    node_s = np.concatenate([[0.0], np.cumsum(seg_len)])
    s = np.linspace(0.0, node_s[-1], rings)
    j = np.clip(np.searchsorted(node_s, s, side="right") - 1, 0, len(seg_len) - 1)
    t = np.clip((s - node_s[j]) / np.maximum(seg_len[j], 1e-300), 0.0, 1.0)[:, None]
    centre = x[j] + t * (x[j + 1] - x[j])
    z = (1 - t) * f[j, :, 2] + t * f[j + 1, :, 2]
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    xa = (1 - t) * f[j, :, 0] + t * f[j + 1, :, 0]
    xa -= _dot(xa, z)[:, None] * z
    xa /= np.linalg.norm(xa, axis=1, keepdims=True)
    ya = _cross(z, xa)
    r = radius_profile(s, node_s, seg_tendon, profile, belly_radius, tendon_radius)
    a = 2.0 * np.pi * np.arange(sides) / sides
    ring = (np.cos(a)[None, :, None] * xa[:, None, :] + np.sin(a)[None, :, None] * ya[:, None, :])
    verts = np.concatenate([(centre[:, None, :] + r[:, None, None] * ring).reshape(-1, 3),
                            x[[0, -1]]])
    return verts, tube_triangles(rings, sides)


def tube_triangles(rings: int, sides: int) -> np.ndarray:
    """The triangles (2 sides (rings - 1) + 2 sides, 3) int64 of a closed tube of
    ``rings`` rings of ``sides`` vertices (vertex ``r * sides + i``) and two cap centres
    (the last two vertices), oriented outward for rings ordered along +Z with angles
    from X toward Y."""
    rr, ii = np.meshgrid(np.arange(rings - 1), np.arange(sides), indexing="ij")
    v00 = rr * sides + ii
    v01 = rr * sides + (ii + 1) % sides
    v10, v11 = v00 + sides, v01 + sides
    side_tris = np.concatenate([np.stack([v00, v01, v11], -1).reshape(-1, 3),
                                np.stack([v00, v11, v10], -1).reshape(-1, 3)])
    c0, c1 = rings * sides, rings * sides + 1
    i = np.arange(sides)
    cap0 = np.stack([np.full(sides, c0), (i + 1) % sides, i], -1)
    last = (rings - 1) * sides
    cap1 = np.stack([np.full(sides, c1), last + i, last + (i + 1) % sides], -1)
    return np.concatenate([side_tris, cap0, cap1]).astype(np.int64)


# ----------------------------------------------------------------------------
# Binding
# ----------------------------------------------------------------------------
def bind_vertices(vertices, nodes, frames):
    """Bind one muscle's rest vertices to its rest line (see the module docstring).

    vertices : (V, 3) m; nodes : (n, 3) m; frames : (n, 3, 3), n >= 2.
    Returns ``seg`` (V,) int (node pair ``seg, seg + 1``), ``w`` (V,) weight of
    the second node in [0, 1], ``local`` (V, 2, 3) m coordinates in both frames.
    """
    v = np.asarray(vertices, dtype=np.float64)
    x = np.asarray(nodes, dtype=np.float64)
    f = np.asarray(frames, dtype=np.float64)
    n = len(x)
    z = f[:, :, 2]
    d = v @ z.T - _dot(x, z)[None, :]                  # (V, n) signed plane distances
    between = (d[:, :-1] >= 0) & (d[:, 1:] <= 0)       # (V, n-1)
    seg_vec = x[1:] - x[:-1]
    c = np.maximum(_dot(seg_vec, seg_vec), 1e-300)
    rel = v[:, None, :] - x[None, :-1, :]               # (V, n-1, 3)
    tt = np.clip(np.einsum("vsk,sk->vs", rel, seg_vec) / c, 0.0, 1.0)
    gap = rel - tt[:, :, None] * seg_vec[None]
    dist = np.sqrt(np.einsum("vsk,vsk->vs", gap, gap))
    inf = np.inf
    cost = np.concatenate([np.where(between, dist, inf),
                           np.where(d[:, 0] < 0, dist[:, 0], inf)[:, None],
                           np.where(d[:, -1] > 0, dist[:, -1], inf)[:, None]], axis=1)
    pick = np.argmin(cost, axis=1)
    seg = np.where(pick == n - 1, 0, np.where(pick == n, n - 2, pick))
    da, db = d[np.arange(len(v)), seg], d[np.arange(len(v)), seg + 1]
    den = da - db
    w = np.where(den > 0, da / np.where(den > 0, den, 1.0), 0.5)
    w = np.where(pick == n - 1, 0.0, np.where(pick == n, 1.0, np.clip(w, 0.0, 1.0)))
    la = np.einsum("vji,vj->vi", f[seg], v - x[seg])
    lb = np.einsum("vji,vj->vi", f[seg + 1], v - x[seg + 1])
    return seg, w, np.stack([la, lb], axis=1)


@dataclass(frozen=True)
class RingLayout:
    """The rings of the ring-bound muscles (``binding: rings``): R rings in all, in order
    along each muscle's line (what :func:`.kernels.ring_axes` places every posture).

    m_adr, m_num : (Mr,) int     each ring-bound muscle's first node and node count
    adr : (Mr + 1,) int          its rings: ``adr[j] : adr[j + 1]``
    node : (R,) int              a segment ring's first node, or a node ring's node (global)
    t : (R,) float               a segment ring's fraction along its segment (0 at nodes)
    kind : (R,) int              kernels.SEGMENT_RING, NODE_RING or SHARP_RING
    radius : (R,) m              the profile's radius at the ring (rest)
    param : (R,) int             the vertex parameter of the ring (its radial factor)
    node_sharp : (N,) bool       the inner nodes between two tendon segments of such a muscle
    """

    m_adr: np.ndarray
    m_num: np.ndarray
    adr: np.ndarray
    node: np.ndarray
    t: np.ndarray
    kind: np.ndarray
    radius: np.ndarray
    param: np.ndarray
    node_sharp: np.ndarray


def ring_places(node_s, seg_tendon, rings: int):
    """Where a ring-bound tube has its rings along a rest line: one at every node and
    ``ceil(L / step) - 1`` evenly along each segment of rest length L, ``step`` the line's
    length over ``rings - 1``. node_s : (n,) m arc length of the nodes; seg_tendon :
    (n-1,) bool. Returns (node (R,) int: the ring's node or its segment's first node,
    t (R,) fraction along the segment, kind (R,) int, s (R,) m rest arc length,
    tendon (R,) bool: a tendon ring keeps its radius)."""
    n = len(node_s)
    L = np.diff(node_s)
    tendon = np.asarray(seg_tendon, dtype=bool)
    step = node_s[-1] / max(rings - 1, 1)
    node, t, kind = [], [], []
    for q in range(n):
        sharp = 0 < q < n - 1 and tendon[q - 1] and tendon[q]
        node.append(q)
        t.append(0.0)
        kind.append(kernels.SHARP_RING if sharp else kernels.NODE_RING)
        if q == n - 1:
            break
        m = max(1, int(np.ceil(L[q] / step))) if step > 0 else 1
        node += [q] * (m - 1)
        t += [j / m for j in range(1, m)]
        kind += [kernels.SEGMENT_RING] * (m - 1)
    node, t, kind = np.array(node, dtype=np.int64), np.array(t), np.array(kind, dtype=np.int64)
    seg = np.minimum(node, n - 2)
    at = kind != kernels.SEGMENT_RING
    s = np.where(at, node_s[node], node_s[seg] + t * L[seg])
    # a node ring is tendon where both its segments are (an end ring: its one segment)
    before, after = tendon[np.maximum(node - 1, 0)], tendon[seg]
    ends = (node == 0) | (node == n - 1)
    return node, t, kind, s, np.where(at & ~ends, before & after, after)


# ----------------------------------------------------------------------------
# The compiled model
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class MeshModel:
    """All muscle meshes of a scene, bound to the rest line (immutable after compile).

    M muscles, N nodes, V vertices, T triangles, U distinct vertex parameters
    (muscle, tendon flag, rest arc length quantised to PARAM_STEP).

    muscle_names : (M,) list
    n_nodes : int
    vert_adr, vert_num, tri_adr, tri_num : (M,) int
    rest_vertices : (V, 3) m
    triangles : (T, 3) int         global vertex indices
    tri_t : (3, T) int             the same, corner-major (volume kernels)
    vert_muscle : (V,) int; tri_muscle : (T,) int
    bind_node : (V, 2) int         node pair (a, a + 1)
    bind_weight : (V,) float       weight of the second node
    bind_local : (V, 2, 3) m       coordinates in both rest frames
    bind_radial : (V,) m           length of the vertex's radial part at rest (the
                                   blended radial part keeps it, see deform_meshes)
    vert_s : (V,) m                rest arc length of the vertex's place on its line
    vert_tendon : (V,) bool        bound to a tendon segment (never scaled)
    vert_param : (V,) int          the vertex's parameter
    param_s : (U,) m; param_tendon : (U,) bool; param_muscle : (U,) int
    spline : list of sparse        parameter values = spline[-1] @ ... @ spline[0] @ data,
                                   data the (N-1,) segment values (see vertex_elongation)
    spline_kind : str              ``area`` or ``midpoint``
    closed : (M,) bool             watertight and consistently oriented
    rest_volume : (M,) m^3         signed volume at rest (meaningful where closed)
    tri_side : (T,) bool           side triangles: at rest their outward normal is within
                                   60 deg of their vertices' mean radial direction (what
                                   :func:`inverted_triangles` checks)
    pool : sparse (N-1, N-1) or None
                                   the segment elongations the spline takes, ``pool @ e``
                                   (None: ``e`` itself, no muscle pools)
    rings : RingLayout or None     the rings of ``binding: rings`` muscles (None: none)
    vert_ring : (V,) int32         a ring-bound vertex's ring (-1: bound to planes); empty
                                   when no muscle is ring-bound. Its ``bind_local[:, 0, :2]``
                                   are its ring coordinates (m), ``bind_node``/``bind_weight``
                                   its segment and fraction, ``bind_radial`` its ring radius
    """

    muscle_names: list
    n_nodes: int
    vert_adr: np.ndarray
    vert_num: np.ndarray
    tri_adr: np.ndarray
    tri_num: np.ndarray
    rest_vertices: np.ndarray
    triangles: np.ndarray
    tri_t: np.ndarray
    vert_muscle: np.ndarray
    tri_muscle: np.ndarray
    bind_node: np.ndarray
    bind_weight: np.ndarray
    bind_local: np.ndarray
    bind_radial: np.ndarray
    vert_s: np.ndarray
    vert_tendon: np.ndarray
    vert_param: np.ndarray
    param_s: np.ndarray
    param_tendon: np.ndarray
    param_muscle: np.ndarray
    spline: list
    spline_kind: str
    closed: np.ndarray
    rest_volume: np.ndarray
    tri_side: np.ndarray | None = None
    pool: object = None
    rings: RingLayout | None = None
    vert_ring: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))

    @property
    def n_vertices(self) -> int:
        return len(self.rest_vertices)

    def vertex_slice(self, m: int) -> slice:
        return slice(int(self.vert_adr[m]), int(self.vert_adr[m] + self.vert_num[m]))

    def muscle_triangles(self, m: int) -> np.ndarray:
        """(T_m, 3) triangles of muscle ``m`` indexing its own vertices."""
        a = int(self.tri_adr[m])
        return self.triangles[a:a + int(self.tri_num[m])] - self.vert_adr[m]


def _mesh_of(spec, nodes, frames, tendon):
    """(vertices, triangles) of one muscle from a MeshSpec-like (its loaded arrays, or
    its profile), an array pair or None."""
    if spec is None:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    if isinstance(spec, (tuple, list)):
        v, t = spec
        return np.asarray(v, dtype=np.float64), np.asarray(t, dtype=np.int64)
    if getattr(spec, "vertices", None) is not None:
        return (np.asarray(spec.vertices, dtype=np.float64),
                np.asarray(spec.triangles, dtype=np.int64))
    if getattr(spec, "file", None):
        raise ValueError(f"mesh file '{spec.file}' was not loaded: the core takes its arrays "
                         "(MeshSpec.vertices, MeshSpec.triangles), which muscle_ros.io fills")
    return tube_mesh(nodes, frames, tendon, spec.profile or "fusiform", spec.belly_radius,
                     spec.tendon_radius, spec.rings, spec.sides)


def _spline_rows(node_s, s, kind):
    """One muscle's spline map: coefficient matrix (4 I, n_s) taking the segment data
    to the piecewise-cubic coefficients (row 4 i + p: power 3 - p on interval i),
    and for each vertex parameter ``s`` its interval (V,) and basis (V, 4).

    ``midpoint``: the cubic spline (not-a-knot) through the data at the segment
    midpoints, constant beyond the first and last midpoints. ``area``: the
    derivative of the cubic spline (not-a-knot) through the running integral of
    the data at the nodes, so that the spline's mean over each segment equals the
    segment's value (see :func:`compile_meshes`).
    """
    seg_len = np.diff(node_s)
    n_s = len(seg_len)
    if kind == "midpoint":
        knots = 0.5 * (node_s[:-1] + node_s[1:])
        if n_s == 1:
            coef = np.zeros((4, 1, 1))
            coef[3, 0, 0] = 1.0
        else:
            coef = CubicSpline(knots, np.eye(n_s), axis=0, bc_type="not-a-knot").c
    elif kind == "area":
        knots = node_s[:-1]
        cum = np.zeros((n_s + 1, n_s))
        cum[1:] = np.tril(np.ones((n_s, n_s))) * seg_len[None, :]
        d = CubicSpline(node_s, cum, axis=0, bc_type="not-a-knot").derivative().c  # (3, n_s, n_s)
        coef = np.concatenate([np.zeros((1,) + d.shape[1:]), d])
    else:
        raise ValueError(f"unknown spline '{kind}' (expected one of {SPLINES})")
    n_int = coef.shape[1]
    lo, hi = (knots[0], knots[-1]) if kind == "midpoint" else (node_s[0], node_s[-1])
    sc = np.clip(s, lo, hi)
    i = np.clip(np.searchsorted(knots, sc, side="right") - 1, 0, n_int - 1)
    t = sc - knots[i]
    basis = np.stack([t ** 3, t ** 2, t, np.ones_like(t)], axis=1)
    cmat = coef.transpose(1, 0, 2).reshape(4 * n_int, n_s)    # row 4 i + p
    return cmat, i, basis


def compile_meshes(line_model, rest_nodes, rest_frames, meshes,
                   spline: str = "area") -> MeshModel:
    """Build and bind the meshes of every muscle of a scene.

    line_model : :class:`~.action_line.LineModel` (uses ``muscle_names``, ``adr``,
        ``num``, ``seg_tendon``).
    rest_nodes : (N, 3) m, the relaxed rest line; rest_frames : (N, 3, 3) its
        frames (``FrameModel.rest_frames``).
    meshes : one entry per muscle: a :class:`~.spec.MeshSpec` (profile or
        file), a ``(vertices (V, 3), triangles (T, 3))`` pair in the scene frame at
        rest, or None (no mesh).
    """
    x = np.asarray(rest_nodes, dtype=np.float64)
    fr = np.asarray(rest_frames, dtype=np.float64)
    adr = np.asarray(line_model.adr, dtype=np.intp)
    num = np.asarray(line_model.num, dtype=np.intp)
    tendon_all = np.asarray(line_model.seg_tendon, dtype=bool)
    n_nodes, m_count = len(x), len(adr)
    if len(meshes) != m_count:
        raise ValueError(f"expected {m_count} mesh entries, found {len(meshes)}")
    verts, tris, vm, tm = [], [], [], []
    b_node, b_w, b_loc, v_s, v_tend = [], [], [], [], []
    c_blocks, e_rows, e_cols, e_vals = [], [], [], []
    p_s, p_tend, p_mus, v_par = [], [], [], []
    vert_adr, vert_num, tri_adr, tri_num, closed = [], [], [], [], []
    r_parts = []
    v_off = t_off = g_off = u_off = 0
    for m in range(m_count):
        a, n = int(adr[m]), int(num[m])
        xm, fm_ = x[a:a + n], fr[a:a + n]
        tendon = tendon_all[a:a + n - 1]
        seg_len = np.linalg.norm(np.diff(xm, axis=0), axis=1)
        node_s = np.concatenate([[0.0], np.cumsum(seg_len)])
        ringed = getattr(meshes[m], "binding", "planes") == "rings"
        if ringed:
            rt = _ring_tube(meshes[m], xm, fm_, tendon, node_s)
            v, t = rt["vertices"], rt["triangles"]
        else:
            v, t = _mesh_of(meshes[m], xm, fm_, tendon)
        vert_adr.append(v_off)
        vert_num.append(len(v))
        tri_adr.append(t_off)
        tri_num.append(len(t))
        closed.append(is_closed(t) if len(t) else False)
        cmat, _, _ = _spline_rows(node_s, np.zeros(0), spline)
        c_blocks.append((g_off, a, cmat))
        if len(v):
            if ringed:
                seg, w, loc, s, v_tendon = rt["seg"], rt["w"], rt["local"], rt["s"], rt["tendon"]
            else:
                seg, w, loc = bind_vertices(v, xm, fm_)
                s = node_s[seg] + w * seg_len[seg]
                v_tendon = tendon[seg]
            # distinct (tendon, arc length) pairs: s quantised to PARAM_STEP
            key = np.stack([v_tendon.astype(np.int64),
                            np.round(s / PARAM_STEP).astype(np.int64)], 1)
            ukey, inv = np.unique(key, axis=0, return_inverse=True)
            us = np.clip(ukey[:, 1] * PARAM_STEP, node_s[0], node_s[-1])
            _, ival, basis = _spline_rows(node_s, us, spline)
            e_rows.append(np.repeat(np.arange(len(us)) + u_off, 4))
            e_cols.append(((g_off + ival) * 4)[:, None].repeat(4, 1).ravel()
                          + np.tile(np.arange(4), len(us)))
            e_vals.append(basis.ravel())
            p_s.append(us)
            p_tend.append(ukey[:, 0].astype(bool))
            p_mus.append(np.full(len(us), m))
            v_par.append(inv.ravel() + u_off)
            verts.append(v)
            tris.append(t + v_off)
            vm.append(np.full(len(v), m))
            tm.append(np.full(len(t), m))
            b_node.append(np.stack([seg + a, seg + a + 1], axis=1))
            b_w.append(w)
            b_loc.append(loc)
            v_s.append(s)
            v_tend.append(v_tendon)
            if ringed:
                r_parts.append((a, n, rt, inv.ravel()[rt["ring_first"]] + u_off, v_off, len(v)))
            u_off += len(us)
        g_off += cmat.shape[0] // 4
        v_off += len(v)
        t_off += len(t)

    def cat(parts, shape, dtype=np.float64):
        return np.concatenate(parts) if parts else np.zeros(shape, dtype=dtype)

    V = v_off
    rest_v = cat(verts, (0, 3))
    triangles = cat(tris, (0, 3), np.int32)         # int32: half the index traffic
    bind_node = cat(b_node, (0, 2), np.int32)       # int32: half the memory traffic
    w = cat(b_w, (0,))
    loc = cat(b_loc, (0, 2, 3))
    # spline: segment values -> interval coefficients -> parameter values
    cr, cc, cv = [], [], []
    for g0, a, cmat in c_blocks:
        r_, c_ = np.nonzero(np.ones_like(cmat, dtype=bool))
        cr.append(r_ + 4 * g0)
        cc.append(c_ + a)
        cv.append(cmat[r_, c_])
    N = n_nodes
    n_seg = max(N - 1, 0)
    cmap = sp.csr_matrix((cat(cv, (0,)), (cat(cr, (0,), np.intp), cat(cc, (0,), np.intp))),
                         shape=(4 * g_off, n_seg))
    emap = sp.csr_matrix((cat(e_vals, (0,)), (cat(e_rows, (0,), np.intp),
                                              cat(e_cols, (0,), np.intp))),
                         shape=(u_off, 4 * g_off))
    direct = (emap @ cmap).tocsr()
    ops = [direct] if direct.nnz <= emap.nnz + cmap.nnz else [cmap, emap]
    rings, vert_ring, radial = _ring_layout(r_parts, N, v_off)
    bind_radial = _rest_radial(fr, bind_node, w, loc)
    if rings is not None:
        bind_radial[vert_ring >= 0] = radial[vert_ring >= 0]
    mm = MeshModel(muscle_names=list(line_model.muscle_names), n_nodes=N,
                   vert_adr=np.array(vert_adr, dtype=np.intp),
                   vert_num=np.array(vert_num, dtype=np.intp),
                   tri_adr=np.array(tri_adr, dtype=np.intp),
                   tri_num=np.array(tri_num, dtype=np.intp), rest_vertices=rest_v,
                   triangles=triangles, tri_t=np.ascontiguousarray(triangles.T),
                   vert_muscle=cat(vm, (0,), np.intp), tri_muscle=cat(tm, (0,), np.int32),
                   bind_node=bind_node, bind_weight=w, bind_local=loc,
                   bind_radial=bind_radial, vert_s=cat(v_s, (0,)),
                   vert_tendon=cat(v_tend, (0,), bool), vert_param=cat(v_par, (0,), np.int32),
                   param_s=cat(p_s, (0,)), param_tendon=cat(p_tend, (0,), bool),
                   param_muscle=cat(p_mus, (0,), np.intp), spline=ops,
                   spline_kind=spline, closed=np.array(closed, dtype=bool),
                   rest_volume=np.zeros(m_count), rings=rings, vert_ring=vert_ring)
    mm = replace(mm, rest_volume=volumes(mm, rest_v),
                 pool=_belly_pool(mm, x, adr, num, tendon_all, meshes))
    return replace(mm, tri_side=_facing(mm, rest_v, x, fr) > 0.5)


def _ring_tube(spec, x, frames, tendon, node_s):
    """One ``binding: rings`` muscle's rest mesh and binding, from its rest line x (n, 3),
    frames (n, 3, 3), seg_tendon (n-1,) and node arc lengths (n,): its rings
    (:func:`ring_places`), ``sides`` vertices each on the profile's radius, and the two cap
    centres; the rest vertices are what :func:`.kernels.ring_axes` gives at the rest line
    (so the rest mesh is exactly the mesh at rest). Returns a dict: vertices (V, 3),
    triangles (T, 3), per vertex ring (V,) (local), seg (V,), w (V,), local (V, 2, 3),
    s (V,), tendon (V,); per ring node, t, kind, radius, ring_first (its first vertex)."""
    n = len(x)
    node, t, kind, s_ring, tendon_ring = ring_places(node_s, tendon, spec.rings)
    R, sides = len(node), spec.sides
    radius = radius_profile(s_ring, node_s, tendon, spec.profile or "fusiform",
                            spec.belly_radius, spec.tendon_radius)
    a = 2.0 * np.pi * np.arange(sides) / sides
    ring = np.concatenate([np.repeat(np.arange(R), sides), [0, R - 1]])
    lx = np.concatenate([(radius[:, None] * np.cos(a)[None]).ravel(), [0.0, 0.0]])
    ly = np.concatenate([(radius[:, None] * np.sin(a)[None]).ravel(), [0.0, 0.0]])
    sharp = np.zeros(n, dtype=bool)
    sharp[node[kind == kernels.SHARP_RING]] = True
    c, ax = kernels.ring_axes(np.ascontiguousarray(x), np.ascontiguousarray(frames),
                              np.array([0]), np.array([n]), np.array([0, R]), node, t, kind,
                              radius, np.zeros(R, dtype=np.int64), sharp, np.ones(1),
                              kernels.RING_PINCH, np.empty((R, 3)), np.empty((R, 3, 2)))
    verts = c[ring] + ax[ring, :, 0] * lx[:, None] + ax[ring, :, 1] * ly[:, None]
    local = np.zeros((len(ring), 2, 3))
    local[:, :, 0], local[:, :, 1] = lx[:, None], ly[:, None]
    seg = np.minimum(node, n - 2)
    w = np.where(kind == kernels.SEGMENT_RING, t, np.where(node == n - 1, 1.0, 0.0))
    return dict(vertices=verts, triangles=tube_triangles(R, sides), ring=ring, seg=seg[ring],
                w=w[ring], local=local, s=s_ring[ring], tendon=tendon_ring[ring], node=node,
                t=t, kind=kind, radius=radius, ring_first=np.arange(R) * sides,
                radial=np.hypot(lx, ly))


def _ring_layout(parts, n_nodes, n_vertices):
    """The scene's RingLayout, each vertex's ring (V,) int32 and its ring radius (V,)
    from the ring-bound muscles' (node adr, node num, ring tube, ring params, vertex adr,
    vertex count); (None, empty, None) when there are none."""
    if not parts:
        return None, np.zeros(0, dtype=np.int32), None
    vert_ring = np.full(n_vertices, -1, dtype=np.int32)
    radial = np.zeros(n_vertices)
    sharp = np.zeros(n_nodes, dtype=bool)
    r_adr, nodes, ts, kinds, radii, params = [0], [], [], [], [], []
    for a, _n, rt, par, v0, nv in parts:
        vert_ring[v0:v0 + nv] = rt["ring"] + r_adr[-1]
        radial[v0:v0 + nv] = rt["radial"]
        nodes.append(rt["node"] + a)
        sharp[rt["node"][rt["kind"] == kernels.SHARP_RING] + a] = True
        ts.append(rt["t"])
        kinds.append(rt["kind"])
        radii.append(rt["radius"])
        params.append(par)
        r_adr.append(r_adr[-1] + len(rt["node"]))
    layout = RingLayout(m_adr=np.array([p[0] for p in parts], dtype=np.int64),
                        m_num=np.array([p[1] for p in parts], dtype=np.int64),
                        adr=np.array(r_adr, dtype=np.int64),
                        node=np.concatenate(nodes).astype(np.int64), t=np.concatenate(ts),
                        kind=np.concatenate(kinds).astype(np.int64),
                        radius=np.concatenate(radii), param=np.concatenate(params).astype(np.int64),
                        node_sharp=sharp)
    return layout, vert_ring, radial


def _belly_pool(mm, x, adr, num, tendon, meshes):
    """The map (sparse (N-1, N-1)) from segment elongations to the ones the meshes use:
    identity except on the belly segments of ``elongation: belly`` muscles, which get
    ``e_b = sum_belly w_i e_i`` with ``w_i`` the segment's share of the belly's rest
    volume, ``pi mean(r^2) L0_i`` (r the radial lengths of the vertices ``mm`` binds to
    the segment, L0 the relaxed rest segment lengths ``x`` gives); a belly no vertex is
    bound to weighs its segments by length, and one of no length keeps its own
    elongations. None when no muscle pools."""
    pooled = [m for m, spec in enumerate(meshes)
              if getattr(spec, "elongation", "segment") == "belly"]
    if not pooled:
        return None
    n_seg = max(len(x) - 1, 0)
    keep = np.ones(n_seg, dtype=bool)
    rows, cols, vals = [], [], []
    for m in pooled:
        a, n = int(adr[m]), int(num[m])
        segs = np.arange(a, a + n - 1)
        L0 = np.linalg.norm(np.diff(x[a:a + n], axis=0), axis=1)
        belly = ~tendon[segs]
        sl = mm.vertex_slice(m)
        seg_of = mm.bind_node[sl, 0].astype(np.intp) - a       # the muscle's segment index
        r2 = np.bincount(seg_of, mm.bind_radial[sl] ** 2, minlength=n - 1)
        count = np.bincount(seg_of, minlength=n - 1)
        vol = np.where(count > 0, r2 / np.maximum(count, 1), 0.0) * L0 * np.pi
        w = vol[belly] if vol[belly].sum() > 0 else L0[belly]
        if not w.sum() > 0:                 # no belly, or one of no length: per segment
            continue
        w = w / w.sum()
        keep[segs[belly]] = False
        for s in segs[belly]:
            rows.append(np.full(int(belly.sum()), s))
            cols.append(segs[belly])
            vals.append(w)
    ident = np.flatnonzero(keep)
    rows.append(ident)
    cols.append(ident)
    vals.append(np.ones(len(ident)))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                 np.concatenate(cols))), shape=(n_seg, n_seg))


def _rest_radial(frames, bind_node, w, local):
    """(V,) m: length of each vertex's blended radial part at rest,
    ``|(1 - w) F_a pxy_a + w F_b pxy_b|`` with the rest frames."""
    if len(w) == 0:
        return np.zeros(0)
    ra = np.einsum("vij,vj->vi", frames[bind_node[:, 0], :, :2], local[:, 0, :2])
    rb = np.einsum("vij,vj->vi", frames[bind_node[:, 1], :, :2], local[:, 1, :2])
    return np.linalg.norm((1.0 - w)[:, None] * ra + w[:, None] * rb, axis=1)


# ----------------------------------------------------------------------------
# Per posture
# ----------------------------------------------------------------------------
def param_elongation(mesh_model: MeshModel, elongation) -> np.ndarray:
    """Elongation (U,) at each distinct vertex parameter (see :func:`vertex_elongation`)."""
    e = np.asarray(elongation, dtype=np.float64)
    e = np.clip(np.where(np.isfinite(e), e, 1.0), E_MIN, E_MAX)
    if mesh_model.pool is not None:         # ``elongation: belly`` muscles
        e = np.clip(mesh_model.pool @ e, E_MIN, E_MAX)
    area = mesh_model.spline_kind == "area"
    if area:
        e = 1.0 / e
    for op in mesh_model.spline:
        e = op @ e
    if area:
        return 1.0 / np.clip(e, 1.0 / E_MAX, 1.0 / E_MIN)
    return np.clip(e, E_MIN, E_MAX)


def vertex_elongation(mesh_model: MeshModel, elongation) -> np.ndarray:
    """Each vertex's elongation (V,) from the segment elongations (N-1,).

    Segment elongations are clamped to [E_MIN, E_MAX] (non-finite ones count as
    1). ``spline_kind == "area"`` (default): the spline carries ``1 / e`` (the
    cross-section area factor of the volume rule) with each segment's mean
    preserved; ``"midpoint"``: the spline through ``e`` at the segment midpoints.
    The result is clamped to [E_MIN, E_MAX] too.
    """
    return param_elongation(mesh_model, elongation)[mesh_model.vert_param]


def radial_factor(vertex_e, tendon, rule="volume") -> np.ndarray:
    """Radial factor k of each vertex (or parameter) before the exact-volume
    correction: sqrt(e) (``paper``) or 1/sqrt(e) (``volume``, ``exact``); 1 where
    ``tendon``."""
    if rule == "paper":
        k = np.sqrt(vertex_e)
    elif rule in ("volume", "exact"):
        k = 1.0 / np.sqrt(vertex_e)
    else:
        raise ValueError(f"unknown rule '{rule}' (expected one of {RULES})")
    k[tendon] = 1.0
    return k


_NO_RINGS = (np.zeros((0, 3)), np.zeros((0, 3, 2)))


def ring_frames(mesh_model: MeshModel, x, frames, k):
    """Centres (R, 3) and axes (R, 3, 2) of the ring-bound muscles' rings at nodes x (N, 3)
    and frames (N, 3, 3), k (U,) the parameters' radial factors (a sharp node's ring is
    pinched on its radius times k; :func:`.kernels.ring_axes`). Empty when none."""
    rl = mesh_model.rings
    if rl is None:
        return _NO_RINGS
    R = len(rl.node)
    return kernels.ring_axes(x, frames, rl.m_adr, rl.m_num, rl.adr, rl.node, rl.t, rl.kind,
                             rl.radius, rl.param, rl.node_sharp, k, kernels.RING_PINCH,
                             np.empty((R, 3)), np.empty((R, 3, 2)))


def _deform(mm, x, frames, k, parts=False):
    """(vertices, axial parts, radial parts), each (V, 3): v = axial + k radial, k (U,)
    per vertex parameter (the parts only with ``parts``, else None)."""
    V = mm.n_vertices
    out = np.empty((V, 3))
    axial, radial = (np.empty((V, 3)), np.empty((V, 3))) if parts else (out, out)
    x = np.ascontiguousarray(x, dtype=np.float64)
    frames = np.ascontiguousarray(frames, dtype=np.float64)
    centre, ring_ax = ring_frames(mm, x, frames, k)
    kernels.deform_vertices(x, frames, mm.bind_node, mm.bind_weight, mm.bind_local,
                            mm.bind_radial, k, mm.vert_param, mm.vert_ring, centre, ring_ax,
                            axial, radial, out, parts)
    return (out, axial, radial) if parts else (out, None, None)


def _cross_t(a, b):
    """Cross product of component-major (3, T) arrays."""
    out = np.empty_like(a)
    np.multiply(a[1], b[2], out=out[0])
    out[0] -= a[2] * b[1]
    np.multiply(a[2], b[0], out=out[1])
    out[1] -= a[0] * b[2]
    np.multiply(a[0], b[1], out=out[2])
    out[2] -= a[1] * b[0]
    return out


def _dot_t(a, b):
    """Dot product of component-major (3, T) arrays -> (T,)."""
    out = a[0] * b[0]
    out += a[1] * b[1]
    out += a[2] * b[2]
    return out


def _relative(mm, v):
    """Vertices relative to one point per muscle (its first vertex), component-major
    (3, V): volumes of closed meshes do not depend on the point; a near one limits
    round-off."""
    o = v[np.minimum(mm.vert_adr, max(len(v) - 1, 0))]
    return np.ascontiguousarray((v - np.repeat(o, mm.vert_num, axis=0)).T)


def _chunks(mm):
    """Triangle ranges of VOLUME_CHUNK triangles: the exact rule's cubic is summed chunk
    by chunk so that its temporaries stay small."""
    T = len(mm.triangles)
    return [(a, min(a + VOLUME_CHUNK, T)) for a in range(0, T, VOLUME_CHUNK)]


def _volume_cubic(mm, c, r):
    """Coefficients (4, M) of each muscle's volume as a cubic in lam, for v = c + lam r:
    sum over triangles of (c_i + lam r_i) . ((c_j + lam r_j) x (c_k + lam r_k)) / 6."""
    ct, rt = _relative(mm, c), np.ascontiguousarray(r.T)
    m = len(mm.vert_adr)
    acc = np.zeros((4, m))
    for a, b in _chunks(mm):
        idx = mm.tri_t[:, a:b]
        g, h = ct.take(idx, axis=1), rt.take(idx, axis=1)     # (3 comps, 3 corners, n)
        ci, cj, ck = g[:, 0], g[:, 1], g[:, 2]
        ri, rj, rk = h[:, 0], h[:, 1], h[:, 2]
        cc = _cross_t(cj, ck)
        cr = _cross_t(cj, rk)
        cr += _cross_t(rj, ck)
        rr = _cross_t(rj, rk)
        terms = (_dot_t(ci, cc), _dot_t(ri, cc) + _dot_t(ci, cr),
                 _dot_t(ri, cr) + _dot_t(ci, rr), _dot_t(ri, rr))
        tm = mm.tri_muscle[a:b]
        for k, t in enumerate(terms):
            acc[k] += np.bincount(tm, weights=t, minlength=m)
    return acc / 6.0


def _solve_lambda(coef, target, ok):
    """Newton on a0 + a1 l + a2 l^2 + a3 l^3 = target from l = 1, per muscle."""
    a0, a1, a2, a3 = coef
    lam = np.ones_like(target)
    for _ in range(NEWTON_STEPS):
        f = a0 + lam * (a1 + lam * (a2 + lam * a3)) - target
        df = a1 + lam * (2.0 * a2 + 3.0 * lam * a3)
        good = np.abs(df) > 1e-300
        lam = np.clip(lam - np.where(good, f / np.where(good, df, 1.0), 0.0), LAM_MIN, LAM_MAX)
    return np.where(ok & np.isfinite(lam), lam, 1.0)


def deform_meshes(mesh_model: MeshModel, x, frames, elongation, rule: str = "volume",
                  out=None) -> np.ndarray:
    """Vertices of every muscle mesh at one posture.

    x : (N, 3) m, node positions; frames : (N, 3, 3) from
    :func:`.frames.node_frames`; elongation : (N-1,) per-segment current length /
    relaxed rest length (boundary pseudo-segments ignored). rule : ``volume``
    (default, k = 1/sqrt(e)), ``paper`` (k = sqrt(e)) or ``exact`` (``volume``
    plus one radial factor per muscle restoring the rest volume).
    out : optional (V, 3) float64 array to write into.
    Returns (V, 3) float64, m.
    """
    mm = mesh_model
    if rule not in RULES:
        raise ValueError(f"unknown rule '{rule}' (expected one of {RULES})")
    k = radial_factor(param_elongation(mm, elongation), mm.param_tendon, rule)   # (U,)
    verts, c, r = _deform(mm, x, frames, k, parts=rule == "exact")
    if rule == "exact":
        tend = np.flatnonzero(mm.param_tendon[mm.vert_param])
        c_fixed = c.copy()
        c_fixed[tend] += r[tend]                      # tendons do not take lam
        r_free = r * np.where(mm.param_tendon, 0.0, k)[mm.vert_param][:, None]
        coef = _volume_cubic(mm, c_fixed, r_free)
        lam = _solve_lambda(coef, mm.rest_volume, mm.closed & (mm.vert_num > 0))
        k = np.where(mm.param_tendon, 1.0, k * lam[mm.param_muscle])
        verts = c + k[mm.vert_param][:, None] * r
    if out is None:
        return verts
    out[...] = verts
    return out


def _facing(mm, vertices, x, frames) -> np.ndarray:
    """(T,) cosine between each triangle's outward normal and the mean radial direction
    of its vertices (the vertex minus its axial part, at these nodes and frames); 0
    where either is degenerate (cap triangles at the axis)."""
    _, _, radial = _deform(mm, x, frames, np.ones(len(mm.param_s)), parts=True)
    v = np.asarray(vertices, dtype=np.float64)
    t = mm.triangles
    n = _cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    r = radial[t].sum(axis=1)
    den = np.sqrt(_dot(n, n) * _dot(r, r))
    return np.where(den > 1e-300, _dot(n, r) / np.where(den > 1e-300, den, 1.0), 0.0)


def inverted_triangles(mesh_model: MeshModel, x, frames, vertices) -> np.ndarray:
    """(T,) bool: the side triangles (``tri_side``) that face inward at this posture --
    whose outward normal points against the mean radial direction of their vertices
    (cosine below 0), where at rest it is within 60 deg of it. A mesh that folds
    over itself at a sharp bend, or whose segment collapses, turns such triangles
    inside out.

    x : (N, 3) m and frames : (N, 3, 3) of the posture; vertices : (V, 3) m its mesh
    (:func:`deform_meshes`, any rule).
    """
    mm = mesh_model
    if mm.tri_side is None or len(mm.triangles) == 0:
        return np.zeros(len(mm.triangles), dtype=bool)
    return mm.tri_side & (_facing(mm, vertices, x, frames) < 0.0)


def volumes(mesh_model: MeshModel, vertices) -> np.ndarray:
    """Signed volume (M,) m^3 of each muscle's mesh (0 for a muscle without one;
    meaningful only where ``mesh_model.closed``), each relative to its own first
    vertex to limit round-off."""
    mm = mesh_model
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    origin = np.zeros((len(mm.vert_adr), 3))
    has = mm.vert_num > 0
    origin[has] = v[mm.vert_adr[has]]
    return kernels.mesh_volumes(v, mm.triangles, mm.tri_muscle, origin,
                                np.zeros(len(mm.vert_adr)))


def strain_colors(vertex_e, shortening=0.3, lengthening=None) -> np.ndarray:
    """Per-vertex strain colours (V, 4) float32 RGBA in [0, 1], opaque: white at rest
    length (e = 1), blending to blue at ``e = 1 - shortening`` and below
    (shortened) and to red at ``e = 1 + lengthening`` and above (lengthened).

    vertex_e : (V,) elongations (:func:`vertex_elongation`); shortening,
    lengthening : floats or (V,) arrays (e.g. each vertex's muscle range,
    ``ranges[mesh_model.vert_muscle]``); ``lengthening`` defaults to ``shortening``.
    """
    e = np.asarray(vertex_e, dtype=np.float64)
    e = np.where(np.isfinite(e), e, 1.0)
    lengthening = shortening if lengthening is None else lengthening
    s = np.clip((1.0 - e) / np.maximum(shortening, 1e-9), 0.0, 1.0)
    g = np.clip((e - 1.0) / np.maximum(lengthening, 1e-9), 0.0, 1.0)
    out = np.ones((len(e), 4), dtype=np.float32)
    out[:, 0] -= s                       # toward blue (0, 0, 1)
    out[:, 1] -= s + g                   # only one of s, g is non-zero
    out[:, 2] -= g                       # toward red (1, 0, 0)
    return out
