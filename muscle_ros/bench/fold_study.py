"""Where a line folds, which mesh bindings turn inside out: a study, not the shipped rule.

``python -m muscle_ros.bench.fold_study [--postures 200] [--seed 0]``

The bundled scene's biceps_long folds back on itself from about 75 degrees of shoulder
flexion (its path, OpenSim's arm26 BIClong, turns by 130-176 degrees at the bound points
P2 and P3 over segments of 1-7 mm; doc/arm_scene.md, "The biceps_long fold"), and the
shipped two-plane binding (:func:`muscle_ros.model.kernels.deform_vertices`) turns its
tube inside out there. This script counts, per muscle, the random postures within the
joint limits (each from a reset, as ``bench --stage volumes`` draws them) whose mesh has
an inverted side triangle (:func:`muscle_ros.model.mesh.inverted_triangles`' test) under
variants of the binding, and each variant's volume ratios:

- ``shipped``: the update's own vertices;
- ``thin tendon R``: biceps_long's tendon radius R instead of its 4 mm;
- ``flatten``: at a node turning by more than 90 degrees, the radial part's component in
  the bend plane scaled by cos(theta / 2) / cos(45 deg) (the ring in the bisecting plane
  flattened toward the fold);
- ``flatten + axial + guard``: also the axial offsets each vertex carries in its node
  frames scaled by its segment's elongation (ring centres then monotonic along the
  segment), and on nodes between tendon segments the flattening at least down to a
  quarter of the shorter adjacent segment over the ring's reach.

The variants are evaluated on the update's nodes and frames in numpy (the radial part
and its blend as the kernel computes them: ``shipped`` is checked against the update's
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


def _inverted(mm, vertices, radial) -> np.ndarray:
    """(M,) bool: a side triangle facing against its vertices' radial parts."""
    t = mm.triangles
    v = vertices
    nrm = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    rr = radial[t].sum(axis=1)
    den = np.sqrt((nrm * nrm).sum(1) * (rr * rr).sum(1))
    fac = np.where(den > 1e-300, (nrm * rr).sum(1) / np.where(den > 1e-300, den, 1.0), 0.0)
    bad = mm.tri_side & (fac < 0.0)
    return np.bincount(mm.tri_muscle[bad], minlength=len(mm.vert_adr)) > 0


def _thin(spec, muscle: str, radius: float):
    muscles = [replace(m, mesh=replace(m.mesh, tendon_radius=radius)) if m.name == muscle
               else m for m in spec.muscles]
    return replace(spec, muscles=muscles)


def study(scene_path: str | None = None, postures: int = 200, seed: int = 0,
          thin=(0.003, 0.002, 0.001)) -> dict:
    """Per variant: inverted postures (M,) and volume ratio range (M, 2)."""
    from ..io.bundled import bundled_scene_path
    from ..io.scene_file import load_scene_file
    from ..model.scene import Scene

    spec = load_scene_file(scene_path or bundled_scene_path())
    scene = Scene(spec)
    mm, lines = scene.model.meshes, scene.model.lines
    names = scene.joint_names
    qs = random_postures(scene, postures, seed)
    reach = np.zeros(mm.n_nodes)
    np.maximum.at(reach, mm.bind_node[:, 0], mm.bind_radial)
    np.maximum.at(reach, mm.bind_node[:, 1], mm.bind_radial)
    tendon = np.zeros(max(mm.n_nodes - 1, 0), bool)
    tendon[mm.bind_node[:, 0]] = mm.vert_tendon
    variants = ["shipped", "flatten", "flatten + axial + guard"]
    inv = {v: np.zeros(len(mm.vert_adr), int) for v in variants}
    vol = {v: [] for v in variants}
    rest = np.where(mm.closed, mm.rest_volume, 1.0)
    for q in qs:
        scene.reset()
        a = scene.update(dict(zip(names, q))).arrays
        k = M.radial_factor(M.param_elongation(mm, a.elongation), mm.param_tendon, "volume")
        ax, r = _parts(mm, a.nodes, a.frames, k)
        if np.abs(ax + r - a.vertices).max() > 1e-12:
            raise AssertionError("the numpy binding differs from the update's vertices")
        rf = _flatten(mm, lines, a.nodes, r)
        ax2, r2 = _parts(mm, a.nodes, a.frames, k, a.elongation)
        rg = _flatten(mm, lines, a.nodes, r2, guard=(reach * k.max(), tendon))
        for v, (vx, rad) in zip(variants, [(ax + r, r), (ax + rf, rf), (ax2 + rg, rg)]):
            inv[v] += _inverted(mm, vx, rad)
            vol[v].append(M.volumes(mm, vx) / rest)
    out = {"muscles": scene.muscle_names, "postures": postures, "seed": seed,
           "variants": {v: {"inverted": inv[v].tolist(),
                            "volume_range": np.stack([np.min(vol[v], 0), np.max(vol[v], 0)],
                                                     1).tolist()} for v in variants}}
    for radius in thin:
        sc = Scene(_thin(spec, "biceps_long", radius))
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
