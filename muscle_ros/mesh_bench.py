"""Benchmark of the mesh layer: cost per posture against linear blend skinning, cost
versus vertex count, and the volume error of each radial rule.

Run ``python -m muscle_ros.mesh_bench`` (``--quick`` for a short run). It prints
figures; it asserts nothing (timings on shared machines are noisy: compare the
ratios, which are measured side by side, interleaved, in the same run).

Baselines: linear blend skinning (LBS) of the same vertices, two bones per
vertex, ``v = sum_k w_k (R_k v0 + t_k)`` with ``(R_k, t_k)`` each bone's motion
from rest, in two numpy forms -- the usual gather + einsum, and the fastest
numpy form we know (one fixed sparse matrix applied to the stacked bone
matrices), which has exactly the structure of our deformation.
"""
from __future__ import annotations

import argparse
import math
import time
from types import SimpleNamespace

import numpy as np
import scipy.sparse as sp

from .scene import Scene
from .model import mesh as M
from .model.frames import FrameState, compile_frames, node_frames, transport
from .model.spec import MeshSpec
from .model.transforms import axis_angle_matrix, invert

HEAD = """
skeleton:
  bones: [humerus, forearm]
  joints:
    - {name: elbow, type: revolute, parent: humerus, child: forearm,
       origin: {xyz: [0, 0, -0.3]}, axis: [0, 1, 0]}
muscles:
"""
MUSCLE = """
  - name: m{i}
    nodes:
      - {{position: [{x:.4f}, {y:.4f}, -0.05], bone: humerus}}
      - {{position: [{x:.4f}, {y:.4f}, -0.12], bone: humerus}}
      - {{position: [{x:.4f}, {y:.4f}, -0.20], bone: humerus}}
      - {{position: [{x:.4f}, {y:.4f}, -0.27], bones: {{humerus: 0.7, forearm: 0.3}}}}
      - {{position: [{x:.4f}, {y:.4f}, -0.33], bones: {{humerus: 0.3, forearm: 0.7}}}}
      - {{position: [{x:.4f}, {y:.4f}, -0.40], bone: forearm}}
      - {{position: [{x:.4f}, {y:.4f}, -0.48], bone: forearm}}
      - {{position: [{x:.4f}, {y:.4f}, -0.55], bone: forearm}}
    segments: [{{tendon: true}}, {{}}, {{}}, {{}}, {{}}, {{}}, {{tendon: true}}]
    mesh: {{profile: {profile}, belly_radius: 0.012, tendon_radius: 0.003, rings: {rings},
            sides: {sides}}}
"""


def synthetic_scene_text(n_muscles=10, rings=64, sides=32, profiles=("fusiform",)) -> str:
    """Scene YAML: two bones, an elbow, ``n_muscles`` 8-node muscles around the arm
    (tendons at both ends, mesh profiles taken in turn from ``profiles``), each with
    ``rings * sides + 2`` vertices (10 x 64 x 32 gives 20,500)."""
    text = HEAD
    for i in range(n_muscles):
        a = 2 * math.pi * i / n_muscles
        text += MUSCLE.format(i=i, x=0.04 * math.cos(a), y=0.04 * math.sin(a), rings=rings,
                              sides=sides, profile=profiles[i % len(profiles)])
    return text


def synthetic_scene(n_muscles=10, rings=64, sides=32) -> Scene:
    """:func:`synthetic_scene_text` compiled, all fusiform."""
    return Scene.from_yaml(synthetic_scene_text(n_muscles, rings, sides))


class Setup:
    """A scene with frames and meshes compiled, and LBS of the same vertices."""

    def __init__(self, n_muscles, rings, sides, rule_spline="area"):
        self.scene = synthetic_scene(n_muscles, rings, sides)
        sc = self.scene
        self.fm = compile_frames(sc.lines, sc.rest_nodes, sc._rest_bones)
        self.mm = M.compile_meshes(sc.lines, sc.rest_nodes, self.fm.rest_frames,
                                   [s.mesh for s in sc.spec.muscles], rule_spline)
        v0 = self.mm.rest_vertices
        V = len(v0)
        # LBS weights: humerus above the elbow, forearm below, a smooth blend across it
        z = v0[:, 2]
        w1 = np.clip((-z - 0.25) / 0.1, 0.0, 1.0)
        w1 = w1 * w1 * (3 - 2 * w1)
        self.w = np.stack([1 - w1, w1], axis=1)
        self.bi = np.tile(np.array([0, 1]), (V, 1))
        self.v0 = v0
        self.rest_inv = invert(sc._rest_bones)
        rows = np.repeat(np.arange(V), 8)
        cols = np.concatenate([self.bi * 4 + c for c in range(4)], axis=1).ravel()
        v04 = np.concatenate([v0, np.ones((V, 1))], axis=1)
        vals = np.concatenate([self.w * v04[:, c, None] for c in range(4)], axis=1).ravel()
        self.lbs_matrix = sp.csr_matrix((vals, (rows, cols)), shape=(V, 4 * sc.skeleton.n_bones))

    def posture(self, q):
        sc = self.scene
        sc.update({"elbow": q})
        self.bones = sc.skeleton.forward(sc.joints.values)
        self.x = sc.state.x.copy()
        self.state = FrameState()
        node_frames(self.fm, self.x, self.bones, state=self.state)
        self.e = np.linalg.norm(np.diff(self.x, axis=0), axis=1) / sc.rest_segment_length

    # the timed pieces -------------------------------------------------------
    def frames(self):
        return node_frames(self.fm, self.x, self.bones)

    def frames_state(self):
        return node_frames(self.fm, self.x, self.bones, state=self.state)

    def ours(self, rule="volume"):
        f = node_frames(self.fm, self.x, self.bones)
        e = np.linalg.norm(np.diff(self.x, axis=0), axis=1) / self.scene.rest_segment_length
        return M.deform_meshes(self.mm, self.x, f, e, rule)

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


def _interleaved(fns, repeats):
    """Median seconds per call of each function, run round-robin ``repeats`` times.

    Measured on this thread's CPU clock (``time.thread_time``), which other
    processes on a shared machine do not inflate the way they inflate wall time
    (everything timed here is single-threaded numpy / scipy)."""
    for f in fns.values():
        f()
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, f in fns.items():
            t0 = time.thread_time()
            f()
            times[k].append(time.thread_time() - t0)
    return {k: float(np.median(v)) for k, v in times.items()}


# ----------------------------------------------------------------------------
# Volume studies on single straight muscles (arrays, no scene)
# ----------------------------------------------------------------------------
def _line_model(n, tendon=None, bones=None):
    return SimpleNamespace(muscle_names=["m"], adr=np.array([0]), num=np.array([n]),
                           pair_node=np.arange(n),
                           pair_bone=np.zeros(n, int) if bones is None else np.asarray(bones),
                           pair_weight=np.ones(n),
                           seg_tendon=np.zeros(n - 1, bool) if tendon is None
                           else np.asarray(tendon, bool))


def _hinge(angle, pivot):
    bones = np.tile(np.eye(4), (2, 1, 1))
    R = axis_angle_matrix(np.array([0.0, 1.0, 0.0]), angle)
    bones[1, :3, :3] = R
    bones[1, :3, 3] = pivot - R @ pivot
    return bones


def _volume_changes(x, lm, bones_rest, spec, y, bones, e, spline):
    fm = compile_frames(lm, x, bones_rest)
    mm = M.compile_meshes(lm, x, fm.rest_frames, [spec], spline)
    f = node_frames(fm, y, bones)
    return {rule: float(M.volumes(mm, M.deform_meshes(mm, y, f, e, rule))[0]
                        / mm.rest_volume[0] - 1.0) for rule in M.RULES}


def volume_study(spline="area"):
    """Volume change per rule (fractions) in named cases."""
    out = {}
    L, n = 0.2, 9
    x = np.zeros((n, 3))
    x[:, 2] = np.linspace(0, L, n)
    cyl = MeshSpec("cylinder", belly_radius=0.015, tendon_radius=0.004, rings=97, sides=32)
    fus = MeshSpec("fusiform", belly_radius=0.02, tendon_radius=0.004, rings=97, sides=32)
    eye = np.eye(4)[None]

    def shortened(e):
        y = np.zeros_like(x)
        y[1:, 2] = np.cumsum(np.diff(x[:, 2]) * e)
        return y

    e = np.full(n - 1, 0.7)
    out["30% shortening, cylinder, uniform"] = _volume_changes(
        x, _line_model(n), eye, cyl, shortened(e), eye, e, spline)
    tendon = np.zeros(n - 1, bool)
    tendon[[0, -1]] = True
    L0 = np.diff(x[:, 2])
    be = (0.7 * L - L0[tendon].sum()) / L0[~tendon].sum()
    e = np.where(tendon, 1.0, be)
    out["30% shortening, fusiform, belly only"] = _volume_changes(
        x, _line_model(n, tendon), eye, fus, shortened(e), eye, e, spline)
    e = np.array([0.9, 0.6, 0.8, 0.7, 0.95, 0.65, 0.75, 0.6])
    e *= 0.7 * L / (L0 * e).sum()
    out["30% shortening, cylinder, uneven"] = _volume_changes(
        x, _line_model(n), eye, cyl, shortened(e), eye, e, spline)
    # bends: a hinge at the middle node, lengths kept
    bones_idx = (np.arange(n) > n // 2).astype(int)
    for deg in (30, 60, 90, 120):
        b = _hinge(math.radians(deg), x[n // 2])
        y = x.copy()
        y[n // 2 + 1:] = x[n // 2 + 1:] @ b[1, :3, :3].T + b[1, :3, 3]
        out[f"{deg} deg bend (one node), cylinder"] = _volume_changes(
            x, _line_model(n, bones=bones_idx), _hinge(0.0, x[n // 2]), cyl, y, b,
            np.ones(n - 1), spline)
    # a 90 deg bend with 30 % belly shortening
    b = _hinge(math.radians(90), x[n // 2])
    e = np.where(tendon, 1.0, be)
    y = shortened(e)
    piv = y[n // 2]
    b = _hinge(math.radians(90), piv)
    y[n // 2 + 1:] = y[n // 2 + 1:] @ b[1, :3, :3].T + b[1, :3, 3]
    out["90 deg bend + 30% shortening, fusiform"] = _volume_changes(
        x, _line_model(n, tendon, bones_idx), _hinge(0.0, x[n // 2]), fus, y, b, e, spline)
    return out


def helix_study():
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


# ----------------------------------------------------------------------------
def mesh_bench(n_muscles=10, rings=64, sides=32, repeats=200,
               counts=((8, 16), (24, 24), (40, 32), (64, 32), (96, 48), (128, 64)),
               report=print) -> dict:
    """Run every measurement; print a report through ``report``; return the figures."""
    res = {}
    s = Setup(n_muscles, rings, sides)
    s.posture(1.2)
    f = s.frames()
    V = s.mm.n_vertices
    fns = {"frames": s.frames,
           "frames with state": s.frames_state,
           "deform volume": lambda: s.deform_only(f, "volume"),
           "deform paper": lambda: s.deform_only(f, "paper"),
           "deform exact": lambda: s.deform_only(f, "exact"),
           "frames+deform volume": lambda: s.ours("volume"),
           "frames+deform exact": lambda: s.ours("exact"),
           "LBS einsum": s.lbs_einsum,
           "LBS sparse": s.lbs_sparse}
    t = _interleaved(fns, repeats)
    res["scene"] = {"vertices": V, "muscles": n_muscles, "nodes": s.fm.n_nodes, "times": t}
    report(f"\nper-posture cost, {n_muscles} muscles, {s.fm.n_nodes} nodes, {V} vertices "
           f"(thread CPU time, median of {repeats}, interleaved):")
    for k, v in t.items():
        report(f"  {k:22s} {1e3 * v:8.3f} ms")
    for base in ("LBS sparse", "LBS einsum"):
        for k in ("deform volume", "frames+deform volume", "deform exact"):
            r = t[k] / t[base]
            res.setdefault("ratio", {})[k, base] = r
            report(f"  {k:22s} / {base:10s} = {r:5.2f}x")

    report("\ncost versus vertex count (ms per posture; ratio = deform volume / LBS sparse):")
    report(f"  {'vertices':>9s} {'frames':>8s} {'deform volume':>14s} {'deform exact':>13s} "
           f"{'LBS sparse':>11s} {'LBS einsum':>11s} {'ratio':>6s}")
    res["scaling"] = []
    for r_, s_ in counts:
        st = Setup(n_muscles, r_, s_)
        st.posture(1.2)
        fr = st.frames()
        tt = _interleaved({"frames": st.frames,
                           "volume": lambda: st.deform_only(fr, "volume"),
                           "exact": lambda: st.deform_only(fr, "exact"),
                           "lbs": st.lbs_sparse, "lbs_e": st.lbs_einsum},
                          max(repeats // 4, 10))
        res["scaling"].append((st.mm.n_vertices, tt))
        report(f"  {st.mm.n_vertices:9d} {1e3 * tt['frames']:8.3f} {1e3 * tt['volume']:14.3f} "
               f"{1e3 * tt['exact']:13.3f} {1e3 * tt['lbs']:11.3f} {1e3 * tt['lbs_e']:11.3f} "
               f"{tt['volume'] / tt['lbs']:6.2f}")

    for spline in M.SPLINES:
        vs = volume_study(spline)
        res["volume", spline] = vs
        report(f"\nvolume change per rule ({spline} spline):")
        for name, o in vs.items():
            report(f"  {name:42s} " + "  ".join(f"{r} {100 * o[r]:+8.3f} %" for r in M.RULES))
    hx = helix_study()
    res["helix"] = hx
    report("\nframe propagation vs exact RMF on a helix, worst angle (deg) over one turn, "
           "8 / 16 / 32 samples per turn:")
    for method in ("projection", "rotation", "reflection"):
        report(f"  {method:11s} " + " ".join(f"{hx[method, k]:10.6f}" for k in (8, 16, 32)))
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    args = ap.parse_args(argv)
    if args.quick:
        mesh_bench(repeats=30, counts=((24, 24), (64, 32)))
    else:
        mesh_bench()


if __name__ == "__main__":
    main()
