"""``muscle-ros bench``: what an update costs, stage by stage, and how it scales.

Benchmarks measure; they assert nothing. Figures are medians and spreads over
many postures of a smooth motion, printed with the machine they ran on; every
comparison is a ratio measured in the same run.
"""
from __future__ import annotations

import math
import os
import platform
import time

import numpy as np

from .scene import Scene
from .model import action_line as al
from .model import fields as fieldmod


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"


def motion(scene: Scene, n: int, seed: int = 0) -> list[dict]:
    """A smooth motion over every driven joint: sums of slow sines within the limits."""
    rng = np.random.default_rng(seed)
    sk = scene.skeleton
    names = [j for j in scene.joint_names if j in sk.moving_inputs]
    t = np.arange(n) / 100.0                      # 100 Hz samples
    out = [dict() for _ in range(n)]
    for name in names:
        lo, hi = -1.0, 1.0
        if name in sk.joint_names:
            j = sk.joint_names.index(name)
            lo = max(sk.lower[j], -1.5) if np.isfinite(sk.lower[j]) else -1.0
            hi = min(sk.upper[j], 1.5) if np.isfinite(sk.upper[j]) else 1.0
        mid, amp = (lo + hi) / 2, (hi - lo) / 2 * 0.9
        f1, f2 = rng.uniform(0.1, 0.4, size=2)
        p1, p2 = rng.uniform(0, 2 * math.pi, size=2)
        q = mid + amp * (0.7 * np.sin(2 * math.pi * f1 * t + p1) + 0.3 * np.sin(2 * math.pi * f2 * t + p2))
        for i in range(n):
            out[i][name] = float(q[i])
    return out


def _stats(samples) -> str:
    a = np.asarray(samples) * 1e6
    return f"median {np.median(a):8.1f} us   p10 {np.percentile(a, 10):8.1f}   p90 {np.percentile(a, 90):8.1f}"


def stage_costs(scene: Scene, postures: list[dict]) -> dict:
    """Time kinematics / behaviours / fields / solve for each posture.

    The field work happens inside the Newton loop, once per energy evaluation;
    its share is the cost of one evaluation with the fields minus one without,
    times the evaluations the posture took (iterations + 1), plus posing the fields.
    """
    from .model import kernels
    lm, st = scene.lines, scene.state
    kin, beh, fld, total, iters = [], [], [], [], []
    fs = lm.fields
    n = lm.n_nodes
    buf = [np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros((max(n - 1, 0), 3, 3)),
           np.zeros((n, 3, 3)), np.zeros((max(n - 1, 0), 3, 3))]
    zero = (0.0, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((max(n - 1, 0), 3)))
    none = np.zeros(0, dtype=np.intp)

    def one_eval(x, pred, rot, centre, pairs):
        t0 = time.perf_counter()
        if kernels.AVAILABLE:
            kernels.terms(x, pred, lm.seg_k, lm.seg_ell, lm.seg_delta, lm.seg_c, lm.mass, lm.anchor, lm.gravity,
                          *zero, rot, centre, fs.radii, fs.shape, fs.repel, fs.strength,
                          fs.influence, fs.scale, fs.reach, fs.minor,
                          fs.pair_field if pairs else none, fs.pair_seg if pairs else none, *buf)
        elif pairs:
            fieldmod.field_terms(fs, rot, centre, x)
        return time.perf_counter() - t0

    for p in postures:
        t0 = time.perf_counter()
        scene.joints.set(p)
        bones = scene.skeleton.forward(scene.joints.values)
        t1 = time.perf_counter()
        pred = al.predicted_positions(lm, bones)
        t2 = time.perf_counter()
        rot, centre = fieldmod.pose_fields(fs, bones)
        t3 = time.perf_counter()
        x0 = np.where(st.dynamic[:, None], st.x + (pred - st.pred), pred)
        x, it, res = al.minimise(lm, x0, st.dynamic, pred, (rot, centre), scene.solver.tolerance,
                                 scene.solver.max_iterations)
        t4 = time.perf_counter()
        st.x, st.pred = x, pred
        with_f = min(one_eval(x, pred, rot, centre, True) for _ in range(3))
        without = min(one_eval(x, pred, rot, centre, False) for _ in range(3)) \
            if kernels.AVAILABLE else 0.0
        kin.append(t1 - t0)
        beh.append(t2 - t1)
        fld.append((t3 - t2) + max(with_f - without, 0.0) * (it + 1))
        total.append(t4 - t0)
        iters.append(it)
    total = np.array(total)
    solve = total - np.array(kin) - np.array(beh) - np.array(fld)
    return dict(kinematics=kin, behaviours=beh, fields=fld, solve=solve, total=total,
                iterations=np.array(iters))


def update_costs(scene: Scene, postures: list[dict], meshes: bool = False) -> np.ndarray:
    """Wall time of ``scene.update`` per posture (s); action lines only by default."""
    out = np.empty(len(postures))
    for i, p in enumerate(postures):
        t0 = time.perf_counter()
        scene.update(p, meshes=meshes)
        out[i] = time.perf_counter() - t0
    return out


def synthetic_scene_yaml(n_muscles: int, nodes: int = 8, with_field: bool = True) -> str:
    """A scene of ``n_muscles`` parallel elbow muscles around one repulsive capsule."""
    lines = ["skeleton:", "  bones: [upper, fore]", "  joints:",
             "    - {name: elbow, type: revolute, parent: upper, child: fore, axis: [0, -1, 0],",
             "       limit: {lower: 0.0, upper: 2.4}}", "muscles:"]
    for m in range(n_muscles):
        y = 0.004 * (m - n_muscles / 2)
        z = np.linspace(0.25, -0.10, nodes)
        lines.append(f"  - name: m{m}")
        lines.append("    nodes:")
        for i, zi in enumerate(z):
            bone = "upper" if zi > 0.02 else ("fore" if zi < -0.02 else None)
            b = f"bone: {bone}" if bone else "bones: {upper: 0.5, fore: 0.5}"
            lines.append(f"      - {{position: [0.03, {y:.4f}, {zi:.4f}], {b}}}")
        lines.append("    segments: [" + ", ".join(
            "{tendon: true}" if i in (0, nodes - 2) else "{}" for i in range(nodes - 1)) + "]")
    if with_field:
        lines += ["fields:", "  - {name: elbow, shape: capsule, effect: repel, bone: upper,",
                  "     centre: [0.0, 0.0, 0.0], rpy: [1.5707963, 0, 0], radius: 0.02,",
                  "     half_length: 1.0, strength: 1.0e+5, influence: 0.002}"]
    return "\n".join(lines) + "\n"


STAGES = ("lines", "mesh", "markers", "node")


def volume_table(scene: Scene, out=print):
    """Volume ratio per rule and posture over the scene's muscles (min .. max)."""
    named = {n: n for n in scene.joint_names}
    poses = [("rest", {})]
    for key, value in (("elbow", 1.57), ("elbow", 2.2), ("abduction", 1.57),
                       ("pronation", 1.5), ("flexion", 1.57)):
        joint = next((n for n in named if key in n), None)
        if joint:
            poses.append((f"{joint}={value:g}", {joint: value}))
    out(f"\nvolume / rest volume per rule and posture ({len(scene.muscle_names)} muscles, "
        "worst muscle each side):")
    out(f"  {'posture':28s} " + " ".join(f"{r:>22s}" for r in ("volume", "paper", "exact")))
    for label, pose in poses:
        cells = []
        for rule in ("volume", "paper", "exact"):
            scene.reset()
            scene.volume_rule = rule
            res = scene.update(pose)
            ratio = np.array([m.volume / m.rest_volume for m in res if m.volume])
            cells.append(f"{100 * (ratio.min() - 1):+8.2f} .. {100 * (ratio.max() - 1):+7.2f} %")
        out(f"  {label:28s} " + " ".join(f"{c:>22s}" for c in cells))
    scene.reset()
    scene.volume_rule = "volume"


def run_bench(scene_path: str, postures: int = 2000, quick: bool = False, out=print,
              stages=STAGES):
    if quick:
        postures = min(postures, 60)
    out(f"machine: {machine()}")
    if "lines" in stages:
        _lines_bench(scene_path, postures, quick, out)
    if "mesh" in stages:
        scene = Scene.from_file(scene_path)
        mot = motion(scene, max(postures // 4, 20))
        lines_only = np.median([_timed(scene.update, p, meshes=False) for p in mot])
        scene.reset()
        full = np.median([_timed(scene.update, p) for p in mot])
        nv = scene.mesh_model.n_vertices
        out(f"\nScene.update on {scene_path} with meshes ({nv} vertices): median "
            f"{full * 1e6:.0f} us; action lines only {lines_only * 1e6:.0f} us")
        volume_table(scene, out)
        from .mesh_bench import mesh_bench
        if quick:
            mesh_bench(repeats=20, counts=((24, 24),), report=out)
        else:
            mesh_bench(report=out)
    if "markers" in stages:
        from .ros.marker_bench import benchmark
        r = benchmark(n_points=30000, repeats=3 if quick else 9)
        out(f"\nMarker encoding, 30000 points with colours: rclpy objects + serialize "
            f"{r['rclpy_s'] * 1e3:.1f} ms, numpy CDR encoder {r['codec_s'] * 1e3:.2f} ms: "
            f"{r['ratio']:.0f}x faster")
    if "node" in stages:
        from .ros.node_bench import run_node_bench
        import io
        buf = io.StringIO()
        run_node_bench(scene_path, updates=60 if quick else 500, warmup=10 if quick else 50,
                       flood_sec=1.0 if quick else 3.0, stream=buf)
        out("\nend to end (JointState in -> all Markers and diagnostics out):")
        for line in buf.getvalue().splitlines():
            out("  " + line)


def _timed(fn, *a, **k) -> float:
    t0 = time.perf_counter()
    fn(*a, **k)
    return time.perf_counter() - t0


def _lines_bench(scene_path, postures, quick, out):
    scene = Scene.from_file(scene_path)
    out(f"scene {scene_path}: {len(scene.muscle_names)} muscles, {scene.lines.n_nodes} nodes, "
        f"{scene.lines.fields.n} fields, {len(scene.lines.fields.pair_seg)} field-segment pairs")
    mot = motion(scene, postures)
    update_costs(scene, mot[: min(50, postures)])           # warm up
    c = stage_costs(scene, mot)
    out(f"\naction-line update, quasi-static, warm start, {postures} postures at 100 Hz:")
    for k in ("kinematics", "behaviours", "fields", "solve", "total"):
        out(f"  {k:11s} {_stats(c[k])}")
    it = c["iterations"]
    out(f"  Newton iterations per posture: median {np.median(it):.0f}, p90 "
        f"{np.percentile(it, 90):.0f}, max {it.max()}")
    u = update_costs(scene, mot)
    out(f"  Scene.update (action lines, results included) {_stats(u)}")
    out("  calibration (DESIGN.md, measured on this machine kind): OpenSim arm26 six wrapped "
        "paths ~61 us/posture; MuJoCo six tendons ~2.2 us")

    out("\nscaling: cost per posture versus total node count (synthetic elbow muscles, 8 nodes each)")
    counts = [1, 2, 5, 10, 20, 50, 100, 200] if not quick else [1, 5]
    base = None
    out(f"  {'muscles':>7s} {'nodes':>6s} {'median us':>10s} {'us/node':>8s} {'x 1 muscle':>10s}")
    for n in counts:
        sc = Scene.from_yaml(synthetic_scene_yaml(n))
        mot_n = motion(sc, max(postures // 4, 20), seed=1)
        update_costs(sc, mot_n[:10])
        med = float(np.median(update_costs(sc, mot_n)))
        base = base or med
        out(f"  {n:7d} {sc.lines.n_nodes:6d} {med * 1e6:10.1f} {med * 1e6 / sc.lines.n_nodes:8.2f} "
            f"{med / base:10.2f}")
