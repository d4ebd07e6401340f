"""Where a line folds, which mesh bindings turn inside out: a study.

``python -m muscle_ros.bench.fold_study [--postures 200] [--seed 0]``

The bundled scene's biceps_long folds back on itself from about 75 degrees of shoulder
flexion (its path, OpenSim's arm26 BIClong, turns by 130-176 degrees at the bound points
P2 and P3 over segments of 1-7 mm; doc/arm_scene.md, "The biceps_long fold"), and the
two-plane binding (:func:`muscle_ros.model.kernels.deform_vertices`) turns its tube
inside out there. This script counts, per muscle, the random postures within the joint
limits (each from a reset, as ``bench --stage volumes`` draws them) whose mesh has an
inverted side triangle (:func:`muscle_ros.model.mesh.inverted_triangles`' test) under
variants of the binding, and each variant's volume ratios:

- ``shipped``: the bundled scene's own meshes (biceps_long bound as rings,
  :func:`muscle_ros.model.kernels.ring_axes`, which this study led to);
- ``planes``: every mesh bound to its delimiting planes (the paper's binding, which the
  other variants change), the update's own vertices;
- ``thin tendon R``: biceps_long's tendon radius R instead of its 4 mm;
- ``flatten``: at a node turning by more than 90 degrees, the radial part's component in
  the bend plane scaled by cos(theta / 2) / cos(45 deg) (the ring in the bisecting plane
  flattened toward the fold);
- ``flatten + axial + guard``: also the axial offsets each vertex carries in its node
  frames scaled by its segment's elongation (ring centres then monotonic along the
  segment), and on nodes between tendon segments the flattening at least down to a
  quarter of the shorter adjacent segment over the ring's reach;
- ``sliding tendon`` (biceps_long only): each vertex placed by its rest arc length on
  the *current* line, the leading and trailing tendons inextensible and the belly taking
  the whole length change (belly radial factor 1 / sqrt of its elongation), the ring
  axes interpolated between the node frames at that arc length;
- ``node rings C`` (biceps_long only, its own rest mesh): rings perpendicular to their
  own segment (frames by parallel transport along the polyline, the end frames' twist
  spread by arc length) plus one ring at every node, the mitre ellipse in the bisecting
  plane pinched along its bend-plane axis only, so that its reach along either segment
  is at most C times the distance to the adjacent ring (the shipped rings binding scales
  the whole ring instead, only at nodes between two tendon segments, and keeps the
  interpolated node frames elsewhere).

The variants are evaluated on the update's nodes and frames in numpy (the radial part
and its blend as the kernel computes them: ``planes`` is checked against the update's
vertices to 1e-12 m). Nothing here is used by an update.
"""
from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from ..model import mesh as M
from .volumes import random_postures


def _parts(mm, x, frames, k, elongation=None):
    """(axial (V,3), radial (V,3)) of the two-plane binding, the radial part at its rest
    length and times k; the axial offsets scaled by the segment elongation when given."""
    bn, w, loc = mm.bind_node, mm.bind_weight, mm.bind_local
    fa, fb = frames[bn[:, 0]], frames[bn[:, 1]]
    r = ((1 - w)[:, None] * np.einsum("vij,vj->vi", fa[:, :, :2], loc[:, 0, :2])
         + w[:, None] * np.einsum("vij,vj->vi", fb[:, :, :2], loc[:, 1, :2]))
    rn = np.linalg.norm(r, axis=1)
    r *= np.where(rn > 1e-9 * mm.bind_radial, mm.bind_radial / np.maximum(rn, 1e-300), 1.0)[:, None]
    e = np.ones(len(w)) if elongation is None else \
        np.clip(np.asarray(elongation), M.E_MIN, M.E_MAX)[bn[:, 0]]
    ax = ((1 - w)[:, None] * (x[bn[:, 0]] + fa[:, :, 2] * (e * loc[:, 0, 2])[:, None])
          + w[:, None] * (x[bn[:, 1]] + fb[:, :, 2] * (e * loc[:, 1, 2])[:, None]))
    return ax, r * k[mm.vert_param][:, None]


def _flatten(mm, lines, x, radial, guard=None):
    """The radial parts with their bend-plane component flattened at sharp nodes."""
    n = mm.n_nodes
    inner = np.zeros(n, bool)
    for a, m in zip(lines.adr, lines.num):
        inner[a + 1:a + m - 1] = True
    d = np.diff(x, axis=0)
    length = np.linalg.norm(d, axis=1)
    u = d / np.maximum(length, 1e-300)[:, None]
    half = 0.5 * np.arccos(np.clip(np.einsum("si,si->s", u[:-1], u[1:]), -1.0, 1.0))
    g = np.ones(n)
    g[1:-1] = np.minimum(1.0, np.cos(half) / np.cos(np.pi / 4))
    if guard is not None:
        reach, tendon = guard                              # (N,) m, (N-1,) bool
        short = np.minimum(length[:-1], length[1:])
        need = reach[1:-1] * np.sin(half)
        cap = np.where(need > 0.25 * short, 0.25 * short / np.maximum(need, 1e-300), 1.0)
        g[1:-1] = np.minimum(g[1:-1], np.where(tendon[:-1] & tendon[1:], cap, 1.0))
    g = np.where(inner, g, 1.0)
    bend = np.zeros((n, 3))
    dv = u[1:] - u[:-1]
    bend[1:-1] = dv / np.maximum(np.linalg.norm(dv, axis=1), 1e-300)[:, None]
    out = radial.copy()
    for end, wt in ((0, 1 - mm.bind_weight), (1, mm.bind_weight)):
        nb = bend[mm.bind_node[:, end]]
        s = (1 - g[mm.bind_node[:, end]]) * wt
        out -= (s * np.einsum("vi,vi->v", out, nb))[:, None] * nb
    return out


def _facing(t, v, radial) -> np.ndarray:
    """(T,) cosine between each triangle's normal and its vertices' summed radial parts."""
    nrm = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    rr = radial[t].sum(axis=1)
    den = np.sqrt((nrm * nrm).sum(1) * (rr * rr).sum(1))
    return np.where(den > 1e-300, (nrm * rr).sum(1) / np.where(den > 1e-300, den, 1.0), 0.0)


def _inverted(mm, vertices, radial) -> np.ndarray:
    """(M,) bool: a side triangle facing against its vertices' radial parts."""
    bad = mm.tri_side & (_facing(mm.triangles, vertices, radial) < 0.0)
    return np.bincount(mm.tri_muscle[bad], minlength=len(mm.vert_adr)) > 0


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def _turn_to(X, Z, u):
    """X (..., 3), perpendicular to Z, turned by the minimal rotation taking Z to u."""
    return X - ((X * u).sum(-1) / np.maximum(1 + (Z * u).sum(-1), 1e-12))[..., None] * (Z + u)


def _along(x, F, s):
    """Centres (V, 3) and ring frames (V, 3, 3) at arc lengths s (V,) m of the polyline
    x (n, 3) with node frames F (n, 3, 3): the chord point and the node frames'
    interpolation, as :func:`muscle_ros.model.mesh.tube_mesh` sets its rings."""
    L = np.linalg.norm(np.diff(x, axis=0), axis=1)
    S = np.concatenate([[0.0], np.cumsum(L)])
    i = np.clip(np.searchsorted(S, s, side="right") - 1, 0, len(L) - 1)
    t = np.clip((s - S[i]) / np.maximum(L[i], 1e-300), 0.0, 1.0)[:, None]
    z = _unit((1 - t) * F[i, :, 2] + t * F[i + 1, :, 2])
    xa = (1 - t) * F[i, :, 0] + t * F[i + 1, :, 0]
    xa = _unit(xa - (xa * z).sum(1)[:, None] * z)
    return x[i] + t * (x[i + 1] - x[i]), np.stack([xa, np.cross(z, xa), z], axis=2)


def _sliding(mm, tendon, j, x0, F0):
    """The sliding-tendon variant of muscle j: a function (x, F) -> (vertices, radial)
    of its nodes and frames. x0, F0: its rest nodes and frames; tendon: (n-1,) bool."""
    sl = mm.vertex_slice(j)
    s_v = mm.vert_s[sl]
    c0, R0 = _along(x0, F0, s_v)
    p = np.einsum("vji,vj->vi", R0, mm.rest_vertices[sl] - c0)
    S0 = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x0, axis=0), axis=1))])
    first, last = np.argmax(~tendon), len(tendon) - 1 - np.argmax(~tendon[::-1])
    t1, t2 = S0[first], S0[-1] - S0[last + 1]
    b0 = S0[-1] - t1 - t2
    in_tendon = (s_v < t1) | (s_v > S0[-1] - t2)

    def deform(x, F):
        length = np.linalg.norm(np.diff(x, axis=0), axis=1).sum()
        b = max(length - t1 - t2, 0.3 * b0)         # a line too short shrinks as a whole
        sig = np.where(s_v <= t1, s_v, np.where(s_v >= S0[-1] - t2, s_v - S0[-1] + t1 + t2 + b,
                                                t1 + (s_v - t1) * b / b0))
        c, R = _along(x, F, sig * length / (t1 + t2 + b))
        k = np.where(in_tendon, 1.0, 1.0 / np.sqrt(b / b0))
        radial = k[:, None] * np.einsum("vij,vj->vi", R, p)
        return c + radial, radial
    return deform


def _segment_frames(x, F):
    """Per segment (n-1, 3, 3) frames with Z along it, X by parallel transport from the
    first end frame and turned by the end frames' twist in proportion to arc length;
    and the segment lengths (n-1,) and directions (n-1, 3)."""
    d = np.diff(x, axis=0)
    L = np.linalg.norm(d, axis=1)
    u = _unit(np.where(L[:, None] > 1e-12, d, 1e-12 * (F[:-1, :, 2] + F[1:, :, 2])))
    X = np.empty_like(u)
    X[0] = _unit(_turn_to(F[0, :, 0], F[0, :, 2], u[0]))
    for q in range(1, len(u)):
        X[q] = _unit(_turn_to(X[q - 1], u[q - 1], u[q]))
    end = _unit(_turn_to(F[-1, :, 0], F[-1, :, 2], u[-1]))
    twist = np.arctan2(np.cross(X[-1], end) @ u[-1], X[-1] @ end)
    a = twist * (np.cumsum(L) - 0.5 * L) / max(L.sum(), 1e-300)
    X = np.cos(a)[:, None] * X + np.sin(a)[:, None] * np.cross(u, X)
    return np.stack([X, np.cross(u, X), u], axis=2), L, u


def _node_rings(spec_mesh, tendon, x0, F0, c):
    """The node-ring variant: (deform (x, F, belly k) -> (vertices, radial), its
    triangles (T, 3), its side-triangle mask (T,)). Rings perpendicular to their
    segment about ``rings`` apart plus one at every node; an inner node's ring is the
    mitre ellipse pinched to a reach of at most ``c`` times the distance to the
    adjacent rings."""
    n = len(x0)
    _, L0, _ = _segment_frames(x0, F0)
    S0 = np.concatenate([[0.0], np.cumsum(L0)])
    step = S0[-1] / (spec_mesh.rings - 1)
    at_node, idx, tt = [], [], []           # per ring: at a node (idx), or on segment idx at tt
    for q in range(n - 1):
        m = max(1, int(np.ceil(L0[q] / step)))
        at_node += [True] + [False] * (m - 1)
        idx += [q] * m
        tt += [r / m for r in range(m)]
    at_node.append(True)
    idx.append(n - 1)
    tt.append(0.0)
    at_node, idx, tt = np.array(at_node), np.array(idx), np.array(tt)
    seg = np.minimum(idx, n - 2)
    s = np.where(at_node, S0[idx], S0[seg] + tt * L0[seg])
    radius = M.radius_profile(s, S0, tendon, spec_mesh.profile, spec_mesh.belly_radius,
                              spec_mesh.tendon_radius)
    ring_tendon = ~at_node & tendon[seg]
    ang = 2 * np.pi * np.arange(spec_mesh.sides) / spec_mesh.sides
    unit_ring = np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1)
    on = [tt[~at_node & (idx == q)] for q in range(n - 1)]
    first = np.array([o.min() if len(o) else 1.0 for o in on])
    last = np.array([o.max() if len(o) else 0.0 for o in on])

    def deform(x, F, k_belly=1.0):
        Fs, L, u = _segment_frames(x, F)
        zb = _unit(u[:-1] + u[1:])
        xb = _unit(_unit(_turn_to(Fs[:-1, :, 0], u[:-1], zb))
                   + _unit(_turn_to(Fs[1:, :, 0], u[1:], zb)))
        Fn = np.concatenate([Fs[:1], np.stack([xb, np.cross(zb, xb), zb], axis=2), Fs[-1:]])
        k = np.where(ring_tendon, 1.0, k_belly)
        cos_t = np.clip((u[:-1] * u[1:]).sum(1), -1.0, 1.0)
        sin_h = np.sqrt(np.maximum(0.5 * (1 - cos_t), 0.0))
        cos_h = np.sqrt(np.maximum(0.5 * (1 + cos_t), 1e-300))
        gap = np.minimum((1 - last[:-1]) * L[:-1], first[1:] * L[1:])
        rho = (radius * k)[at_node][1:-1]
        g = np.ones(n)
        g[1:-1] = np.minimum(1 / cos_h, c * gap / np.maximum(rho * sin_h, 1e-300))
        nb = np.zeros((n, 3))
        nb[1:-1] = _unit(u[1:] - u[:-1])
        # the bend-plane axis of each node ring scaled by g: the mitre ellipse, pinched
        Fn = Fn + (g - 1)[:, None, None] * nb[:, :, None] \
            * np.einsum("ni,nij->nj", nb, Fn)[:, None, :]
        centre = np.where(at_node[:, None], x[idx], x[seg] + tt[:, None] * (x[seg + 1] - x[seg]))
        frame = np.where(at_node[:, None, None], Fn[idx], Fs[seg])
        radial = (radius * k)[:, None, None] * np.einsum("rij,sj->rsi", frame, unit_ring)
        v = np.concatenate([(centre[:, None] + radial).reshape(-1, 3), x[[0, -1]]])
        return v, np.concatenate([radial.reshape(-1, 3), np.zeros((2, 3))])

    _, tri = M.tube_mesh(x0, F0, tendon, rings=len(at_node), sides=spec_mesh.sides)
    v0, r0 = deform(x0, F0)
    return deform, tri, _facing(tri, v0, r0) > 0.5


def _planes(spec):
    """The scene with every mesh bound to the delimiting planes (the paper's binding)."""
    return replace(spec, muscles=[replace(m, mesh=replace(m.mesh, binding="planes"))
                                  for m in spec.muscles])


def _thin(spec, muscle: str, radius: float):
    muscles = [replace(m, mesh=replace(m.mesh, tendon_radius=radius)) if m.name == muscle
               else m for m in spec.muscles]
    return replace(spec, muscles=muscles)


def study(scene_path: str | None = None, postures: int = 200, seed: int = 0,
          thin=(0.003, 0.002, 0.001), ring_pinch=(0.5, 0.3)) -> dict:
    """Per variant: inverted postures (M,) and volume ratio range (M, 2)."""
    from ..io.bundled import bundled_scene_path
    from ..io.scene_file import load_scene_file
    from ..model.scene import Scene

    spec = load_scene_file(scene_path or bundled_scene_path())
    bundled = Scene(spec)
    scene = Scene(_planes(spec))            # the variants are of the two-plane binding
    mm, lines = scene.model.meshes, scene.model.lines
    names = scene.joint_names
    qs = random_postures(scene, postures, seed)
    reach = np.zeros(mm.n_nodes)
    np.maximum.at(reach, mm.bind_node[:, 0], mm.bind_radial)
    np.maximum.at(reach, mm.bind_node[:, 1], mm.bind_radial)
    tendon = np.zeros(max(mm.n_nodes - 1, 0), bool)
    tendon[mm.bind_node[:, 0]] = mm.vert_tendon
    variants = ["shipped", "planes", "flatten", "flatten + axial + guard"]
    inv = {v: np.zeros(len(mm.vert_adr), int) for v in variants}
    vol = {v: [] for v in variants}
    rest = np.where(mm.closed, mm.rest_volume, 1.0)
    j = scene.muscle_names.index("biceps_long")
    a0, nj = int(lines.adr[j]), int(lines.num[j])
    tj = np.asarray(lines.seg_tendon[a0:a0 + nj - 1], bool)
    scene.reset()
    r0 = scene.update({}).arrays
    x0, F0 = r0.nodes[a0:a0 + nj], r0.frames[a0:a0 + nj]
    slide = _sliding(mm, tj, j, x0, F0)
    own = mm.muscle_triangles(j)
    own_side = mm.tri_side[mm.tri_adr[j]:mm.tri_adr[j] + mm.tri_num[j]]
    spec_j = next(m for m in spec.muscles if m.name == "biceps_long").mesh
    rings = {c: _node_rings(spec_j, tj, x0, F0, c) for c in ring_pinch}
    L0 = np.linalg.norm(np.diff(x0, axis=0), axis=1)
    prototypes = {"sliding tendon": 0, **{f"node rings C={c:g}": 0 for c in ring_pinch}}
    for q in qs:
        scene.reset()
        a = scene.update(dict(zip(names, q))).arrays
        x, F = a.nodes[a0:a0 + nj], a.frames[a0:a0 + nj]
        v, rad = slide(x, F)
        prototypes["sliding tendon"] += bool(np.any(own_side & (_facing(own, v, rad) < 0.0)))
        e = np.clip(np.asarray(a.elongation)[a0:a0 + nj - 1], M.E_MIN, M.E_MAX)
        k_belly = 1.0 / np.sqrt((e[~tj] * L0[~tj]).sum() / L0[~tj].sum())
        for c, (deform, tri, side) in rings.items():
            v, rad = deform(x, F, k_belly)
            prototypes[f"node rings C={c:g}"] += bool(np.any(side & (_facing(tri, v, rad) < 0.0)))
        bundled.reset()
        own_v = bundled.update(dict(zip(names, q))).arrays
        inv["shipped"] += np.bincount(
            bundled.model.meshes.tri_muscle[M.inverted_triangles(
                bundled.model.meshes, own_v.nodes, own_v.frames, own_v.vertices)],
            minlength=len(mm.vert_adr)) > 0
        vol["shipped"].append(own_v.volumes / np.where(bundled.model.meshes.closed,
                                                        bundled.model.meshes.rest_volume, 1.0))
        k = M.radial_factor(M.param_elongation(mm, a.elongation), mm.param_tendon, "volume")
        ax, r = _parts(mm, a.nodes, a.frames, k)
        if np.abs(ax + r - a.vertices).max() > 1e-12:
            raise AssertionError("the numpy binding differs from the update's vertices")
        rf = _flatten(mm, lines, a.nodes, r)
        ax2, r2 = _parts(mm, a.nodes, a.frames, k, a.elongation)
        rg = _flatten(mm, lines, a.nodes, r2, guard=(reach * k.max(), tendon))
        for v, (vx, rad) in zip(variants[1:], [(ax + r, r), (ax + rf, rf), (ax2 + rg, rg)]):
            inv[v] += _inverted(mm, vx, rad)
            vol[v].append(M.volumes(mm, vx) / rest)
    out = {"muscles": scene.muscle_names, "postures": postures, "seed": seed,
           "variants": {v: {"inverted": inv[v].tolist(),
                            "volume_range": np.stack([np.min(vol[v], 0), np.max(vol[v], 0)],
                                                     1).tolist()} for v in variants}}
    for name, count in prototypes.items():
        out["variants"][name] = {"biceps_long_inverted": count}
    for radius in thin:
        sc = Scene(_thin(_planes(spec), "biceps_long", radius))
        j = sc.muscle_names.index("biceps_long")
        count = 0
        for q in qs:
            sc.reset()
            a = sc.update(dict(zip(names, q))).arrays
            count += bool(M.inverted_triangles(sc.model.meshes, a.nodes, a.frames,
                                               a.vertices)[sc.model.meshes.tri_muscle == j].any())
        out["variants"][f"thin tendon {radius * 1e3:g} mm"] = {"biceps_long_inverted": count}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m muscle_ros.bench.fold_study",
                                description=__doc__.splitlines()[0])
    p.add_argument("--postures", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scene", default=None, help="scene YAML (default: the bundled arm)")
    a = p.parse_args(argv)
    r = study(a.scene, a.postures, a.seed)
    print(f"inverted postures of {r['postures']} random postures within the limits "
          f"(seed {r['seed']}), and the volume ratio range:")
    for v, f in r["variants"].items():
        if "inverted" in f:
            print(f"  {v}:")
            for m, n, (lo, hi) in zip(r["muscles"], f["inverted"], f["volume_range"]):
                print(f"    {m:18s} {n:4d}   volume {lo:.3f} .. {hi:.3f}")
        else:
            print(f"  {v}: biceps_long {f['biceps_long_inverted']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
