"""Stage ``mesh``: the surface meshes against linear blend skinning, in the same run.

- ``Scene.update`` with meshes on the scene given, against action lines only, and the
  mesh volume per radial rule at a few postures;
- on the synthetic arm (10 muscles, 20,500 vertices by default): frames, deformation
  and both together against linear blend skinning (LBS) of the same vertices, two
  bones per vertex, ``v = sum_k w_k (R_k v0 + t_k)`` with ``(R_k, t_k)`` each bone's
  motion from rest, in two numpy forms -- the usual gather + einsum, and one fixed
  sparse matrix applied to the stacked bone matrices (the fastest numpy form we know,
  with exactly the structure of our deformation). Interleaved, round-robin, thread CPU
  time; then the same against the vertex count;
- the volume change per radial rule and spline on one straight muscle with prescribed
  shortenings and bends;
- frame propagation against the exact rotation-minimising frame on a helix.

Uses only ``Scene`` (update, options, model, results) and the public functions of
``muscle_ros.model.mesh`` and ``muscle_ros.model.frames``.
"""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from .. import synthetic
from ..model import mesh as M
from ..model.frames import FrameState, node_frames, posture_frames, transport


def _concat(result, names):
    """Node positions (N, 3) and per-segment elongation (N-1,) of a result, in model
    order (the pseudo-segments between muscles get 1; the mesh layer ignores them)."""
    x = np.concatenate([result[n].nodes for n in names])
    e = np.concatenate([np.append(result[n].elongation, 1.0) for n in names])[:-1]
    return x, e


class Setup:
    """A scene posed once, its meshes deformed from the public pieces, and LBS of the
    same vertices."""

    def __init__(self, n_muscles=10, rings=64, sides=32, scene=None):
        from ..scene import Scene
        self.scene = scene or Scene.from_yaml(synthetic.mesh_scene_yaml(n_muscles, rings, sides))
        model = self.scene.model
        self.fm, self.mm = model.frames, model.meshes
        v0 = self.mm.rest_vertices
        V = len(v0)
        # LBS weights: humerus above the elbow, forearm below, a smooth blend across it
        z = v0[:, 2]
        w1 = np.clip((-z - 0.25) / 0.1, 0.0, 1.0)
        w1 = w1 * w1 * (3 - 2 * w1)
        self.w = np.stack([1 - w1, w1], axis=1)
        self.bi = np.tile(np.array([0, 1]), (V, 1))
        self.v0 = v0
        self.rest_inv = np.linalg.inv(model.rest_bones)
        rows = np.repeat(np.arange(V), 8)
        cols = np.concatenate([self.bi * 4 + c for c in range(4)], axis=1).ravel()
        v04 = np.concatenate([v0, np.ones((V, 1))], axis=1)
        vals = np.concatenate([self.w * v04[:, c, None] for c in range(4)], axis=1).ravel()
        self.lbs_matrix = sp.csr_matrix((vals, (rows, cols)),
                                        shape=(V, 4 * len(model.rest_bones)))

    def posture(self, positions):
        r = self.scene.update(positions, meshes=True)
        self.bones = r.bones
        self.x, self.e = _concat(r, self.scene.muscle_names)
        self.q = self.scene.data.q
        self.state = FrameState()
        node_frames(self.fm, self.x, self.bones, state=self.state)
        return r

    # the timed pieces -------------------------------------------------------
    def frames(self):
        return node_frames(self.fm, self.x, self.bones)

    def frames_state(self):
        return node_frames(self.fm, self.x, self.bones, state=self.state)

    def frames_posture(self):
        """What an update uses: the frames with the posture's reference twist."""
        return posture_frames(self.fm, self.x, self.bones, self.q)

    def ours(self, rule="volume"):
        return M.deform_meshes(self.mm, self.x, self.frames(), self.e, rule)

    def deform_only(self, f, rule="volume"):
        return M.deform_meshes(self.mm, self.x, f, self.e, rule)

    def lbs_einsum(self):
        motion = self.bones @ self.rest_inv                       # (B, 4, 4)
        R, t = motion[:, :3, :3], motion[:, :3, 3]
        return (np.einsum("vk,vkij,vj->vi", self.w, R[self.bi], self.v0)
                + np.einsum("vk,vki->vi", self.w, t[self.bi]))

    def lbs_sparse(self):
        motion = self.bones @ self.rest_inv
        stack = np.concatenate([motion[:, :3, :3].transpose(0, 2, 1),
                                motion[:, None, :3, 3]], axis=1).reshape(-1, 3)
        return self.lbs_matrix @ stack


def interleaved(fns: dict, repeats: int) -> dict:
    """Median seconds per call of each function, run round-robin ``repeats`` times.

    Measured on this thread's CPU clock (``time.thread_time``), which other processes
    on a shared machine do not inflate the way they inflate wall time (everything
    timed here is single-threaded numpy / scipy)."""
    for f in fns.values():
        f()
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, f in fns.items():
            t0 = time.thread_time()
            f()
            times[k].append(time.thread_time() - t0)
    return {k: float(np.median(v)) for k, v in times.items()}


def helix_study() -> dict:
    """Worst angle (deg) to the exact rotation-minimising frame over one helix turn."""
    a, b = 1.0, 0.5
    c = math.hypot(a, b)
    out = {}
    for k in (8, 16, 32):
        t = np.linspace(0, 2 * math.pi, k + 1)
        p = np.stack([a * np.cos(t), a * np.sin(t), b * t], 1)
        T = np.stack([-a * np.sin(t), a * np.cos(t), np.full_like(t, b)], 1) / c
        N = np.stack([-np.cos(t), -np.sin(t), np.zeros_like(t)], 1)
        B = np.cross(T, N)
        th = -b * t / c
        rmf = np.cos(th)[:, None] * N + np.sin(th)[:, None] * B
        for method in ("projection", "rotation", "reflection"):
            X = transport(p, T, rmf[0], method)
            out[method, k] = math.degrees(np.arccos(np.clip(np.sum(X * rmf, 1), -1, 1)).max())
    return out


def volume_study(spline: str = "area") -> dict:
    """Volume change (fraction) per radial rule in named cases on one straight muscle
    with prescribed node positions and elongations: uniform, belly-only and uneven 30 %
    shortening, bends at the middle node, a bend with shortening. The scenes are
    compiled by ``Scene``; the meshes with :func:`muscle_ros.model.mesh.compile_meshes`
    and ``spline``; bone transforms come from ``Scene.update`` results."""
    from ..scene import Scene
    out = {}

    def setup(profile, tendon, belly_radius):
        sc = Scene.from_yaml(synthetic.straight_muscle_yaml(profile, tendon_ends=tendon,
                                                            belly_radius=belly_radius))
        md = sc.model
        mm = M.compile_meshes(md.lines, md.rest_nodes, md.frames.rest_frames,
                              [m.mesh for m in md.spec.muscles], spline)
        x = md.rest_nodes
        return sc, md, mm, x, np.diff(x[:, 2])

    def change(sc, md, mm, y, e, angle=0.0):
        bones = sc.update({"hinge": angle}, meshes=False).bones
        f = node_frames(md.frames, y, bones)
        return {rule: float(M.volumes(mm, M.deform_meshes(mm, y, f, e, rule))[0]
                            / mm.rest_volume[0] - 1.0) for rule in M.RULES}

    def shortened(x, L0, e):
        y = x.copy()
        y[1:, 2] = x[0, 2] + np.cumsum(L0 * e)
        return y

    def bent(sc, x, y, angle):
        bones = sc.update({"hinge": angle}, meshes=False).bones
        R = (bones[1] @ np.linalg.inv(sc.model.rest_bones[1]))[:3, :3]
        mid = len(y) // 2
        y = y.copy()
        y[mid + 1:] = y[mid] + (y[mid + 1:] - y[mid]) @ R.T
        return y

    sc, md, mm, x, L0 = setup("cylinder", False, 0.015)
    L = L0.sum()
    e = np.full(len(L0), 0.7)
    out["30% shortening, cylinder, uniform"] = change(sc, md, mm, shortened(x, L0, e), e)
    e = np.array([0.9, 0.6, 0.8, 0.7, 0.95, 0.65, 0.75, 0.6])[:len(L0)]
    e = e * 0.7 * L / (L0 * e).sum()
    out["30% shortening, cylinder, uneven"] = change(sc, md, mm, shortened(x, L0, e), e)
    for deg in (30, 60, 90, 120):
        a = math.radians(deg)
        out[f"{deg} deg bend (one node), cylinder"] = change(
            sc, md, mm, bent(sc, x, x, a), np.ones(len(L0)), a)
    sc, md, mm, x, L0 = setup("fusiform", True, 0.02)
    tendon = np.zeros(len(L0), bool)
    tendon[[0, -1]] = True
    be = (0.7 * L - L0[tendon].sum()) / L0[~tendon].sum()
    e = np.where(tendon, 1.0, be)
    out["30% shortening, fusiform, belly only"] = change(sc, md, mm, shortened(x, L0, e), e)
    a = math.radians(90)
    out["90 deg bend + 30% shortening, fusiform"] = change(
        sc, md, mm, bent(sc, x, shortened(x, L0, e), a), e, a)
    return out


def volume_table(scene, out=print) -> dict:
    """Volume / rest volume per radial rule and posture over the scene's muscles."""
    poses = [("rest", {})]
    for key, value in (("elbow", 1.57), ("elbow", 2.2), ("abduction", 1.57),
                       ("pronation", 1.5), ("flexion", 1.57)):
        joint = next((n for n in scene.joint_names if key in n), None)
        if joint:
            poses.append((f"{joint}={value:g}", {joint: value}))
    out(f"\nvolume / rest volume per rule and posture ({len(scene.muscle_names)} muscles, "
        "worst muscle each side):")
    out(f"  {'posture':28s} " + " ".join(f"{r:>22s}" for r in M.RULES))
    rule0 = scene.options.volume_rule
    res = {}
    for label, pose in poses:
        cells = []
        for rule in M.RULES:
            scene.reset()
            scene.set_options(volume_rule=rule)
            r = scene.update(pose)
            ratio = np.array([m.volume / m.rest_volume for m in r if m.volume])
            if not len(ratio):
                cells.append("no closed mesh")
                continue
            res[label, rule] = (float(ratio.min()), float(ratio.max()))
            cells.append(f"{100 * (ratio.min() - 1):+8.2f} .. {100 * (ratio.max() - 1):+7.2f} %")
        out(f"  {label:28s} " + " ".join(f"{c:>22s}" for c in cells))
    scene.reset()
    scene.set_options(volume_rule=rule0)
    return res


def mesh_bench(n_muscles=10, rings=64, sides=32, repeats=200,
               counts=((8, 16), (24, 24), (40, 32), (64, 32), (96, 48), (128, 64)),
               out=print) -> dict:
    """The synthetic-arm measurements against LBS; print through ``out``; return them."""
    res = {}
    s = Setup(n_muscles, rings, sides)
    s.posture({"elbow": 1.2})
    f = s.frames()
    V = s.mm.n_vertices
    fns = {"frames": s.frames,
           "frames with state": s.frames_state,
           "frames of the posture": s.frames_posture,
           "deform volume": lambda: s.deform_only(f, "volume"),
           "deform paper": lambda: s.deform_only(f, "paper"),
           "deform exact": lambda: s.deform_only(f, "exact"),
           "frames+deform volume": lambda: s.ours("volume"),
           "frames+deform exact": lambda: s.ours("exact"),
           "LBS einsum": s.lbs_einsum,
           "LBS sparse": s.lbs_sparse}
    t = interleaved(fns, repeats)
    res["scene"] = {"vertices": V, "muscles": n_muscles, "nodes": s.fm.n_nodes, "times": t}
    out(f"\nper-posture cost, synthetic arm: {n_muscles} muscles, {s.fm.n_nodes} nodes, "
        f"{V} vertices (thread CPU time, median of {repeats}, interleaved):")
    for k, v in t.items():
        out(f"  {k:22s} {1e3 * v:8.3f} ms")
    for base in ("LBS sparse", "LBS einsum"):
        for k in ("deform volume", "frames+deform volume", "deform exact"):
            r = t[k] / t[base]
            res.setdefault("ratio", {})[k, base] = r
            out(f"  {k:22s} / {base:10s} = {r:5.2f}x")

    out("\ncost versus vertex count (ms per posture; ratio = deform volume / LBS sparse):")
    out(f"  {'vertices':>9s} {'frames':>8s} {'deform volume':>14s} {'deform exact':>13s} "
        f"{'LBS sparse':>11s} {'LBS einsum':>11s} {'ratio':>6s}")
    res["scaling"] = []
    for r_, s_ in counts:
        st = Setup(n_muscles, r_, s_)
        st.posture({"elbow": 1.2})
        fr = st.frames()
        tt = interleaved({"frames": st.frames,
                          "volume": lambda: st.deform_only(fr, "volume"),
                          "exact": lambda: st.deform_only(fr, "exact"),
                          "lbs": st.lbs_sparse, "lbs_e": st.lbs_einsum},
                         max(repeats // 4, 10))
        res["scaling"].append((st.mm.n_vertices, tt))
        out(f"  {st.mm.n_vertices:9d} {1e3 * tt['frames']:8.3f} {1e3 * tt['volume']:14.3f} "
            f"{1e3 * tt['exact']:13.3f} {1e3 * tt['lbs']:11.3f} {1e3 * tt['lbs_e']:11.3f} "
            f"{tt['volume'] / tt['lbs']:6.2f}")

    for spline in M.SPLINES:
        vs = volume_study(spline)
        res["volume", spline] = vs
        out(f"\nvolume change per rule, prescribed nodes ({spline} spline):")
        for name, o in vs.items():
            out(f"  {name:42s} " + "  ".join(f"{r} {100 * o[r]:+8.3f} %" for r in M.RULES))
    hx = helix_study()
    res["helix"] = hx
    out("\nframe propagation vs exact RMF on a helix, worst angle (deg) over one turn, "
        "8 / 16 / 32 samples per turn:")
    for method in ("projection", "rotation", "reflection"):
        out(f"  {method:11s} " + " ".join(f"{hx[method, k]:10.6f}" for k in (8, 16, 32)))
    return res


def run(scene_path: str, postures: int = 2000, quick: bool = False, muscles=None,
        motion: str = "smooth", out=print) -> dict:
    """Print the stage's figures through ``out``; return them."""
    from ..scene import Scene
    from .lines import postures_for, stats, update_costs
    scene = Scene.from_file(scene_path, muscles=muscles)
    mot = postures_for(scene, motion, max(postures // 4, 20))
    update_costs(scene, mot[:10], meshes=True)               # warm up (compiles)
    scene.reset()
    lines_only, _ = update_costs(scene, mot, meshes=False)
    scene.reset()
    full, _ = update_costs(scene, mot, meshes=True)
    nv = scene.model.meshes.n_vertices
    out(f"\nScene.update on {scene_path} with meshes ({len(scene.muscle_names)} muscles, {nv} "
        f"vertices), {len(mot)} postures of the {motion} motion:")
    out(f"  with meshes       {stats(full)}")
    out(f"  action lines only {stats(lines_only)}")
    res = {"full": full, "lines_only": lines_only}
    if nv:
        res["volumes"] = volume_table(scene, out)
    if quick:
        res["synthetic"] = mesh_bench(repeats=20, counts=((24, 24),), out=out)
    else:
        res["synthetic"] = mesh_bench(out=out)
    return res
