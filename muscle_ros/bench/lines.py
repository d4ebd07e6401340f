"""Stage ``lines``: what an action-line update costs, and how it scales with the nodes.

Times ``Scene.update(posture, t, meshes=False)`` per posture of a motion (the smooth
all-joint motion or a fine elbow sweep), after a warm-up: median, p10, p90 and the
Newton iterations. Then the scaling with the node count on synthetic elbow muscles,
each size's median as a ratio to the one-muscle scene's, all in this run.
Only the public API of ``Scene`` is used.
"""
from __future__ import annotations

import time

import os

import numpy as np

from .. import synthetic

MOTIONS = ("smooth", "elbow-sweep")


def postures_for(scene, motion: str, n: int, seed: int = 0) -> list[dict]:
    """The postures of ``motion`` (one of :data:`MOTIONS`) for ``scene``."""
    if motion == "smooth":
        return synthetic.smooth_motion(scene, n, seed=seed)
    if motion == "elbow-sweep":
        return synthetic.elbow_sweep(scene, n)
    raise ValueError(f"unknown motion '{motion}' (expected one of: {', '.join(MOTIONS)})")


def update_costs(scene, postures: list[dict], meshes: bool = False, rate: float = 100.0):
    """Wall time (s) of each ``scene.update`` and its Newton iterations, per posture."""
    out = np.empty(len(postures))
    iters = np.empty(len(postures), dtype=int)
    for i, p in enumerate(postures):
        t = i / rate
        t0 = time.perf_counter()
        r = scene.update(p, t, meshes=meshes)
        out[i] = time.perf_counter() - t0
        iters[i] = r.iterations
    return out, iters


def stats(seconds) -> str:
    """``median .. us  p10 ..  p90 ..`` of samples in seconds."""
    a = np.asarray(seconds) * 1e6
    return (f"median {np.median(a):8.1f} us   p10 {np.percentile(a, 10):8.1f}   "
            f"p90 {np.percentile(a, 90):8.1f}")


def describe(scene) -> str:
    lm = scene.model.lines
    return (f"{len(scene.muscle_names)} muscles, {lm.n_nodes} nodes, {lm.fields.n} fields, "
            f"{len(lm.fields.pair_seg)} field-segment pairs")


def run(scene_path: str, postures: int = 2000, quick: bool = False, muscles=None,
        motion: str = "smooth", out=print) -> dict:
    """Print the stage's figures through ``out``; return them."""
    from ..scene import Scene
    scene = Scene.from_file(scene_path, muscles=muscles)
    mot = postures_for(scene, motion, postures)
    out(f"scene {os.path.relpath(scene_path)}: {describe(scene)}"
        + (f" (muscles {', '.join(muscles)})" if muscles else ""))
    update_costs(scene, mot[: min(50, postures)])           # warm up (compiles)
    scene.reset()
    u, it = update_costs(scene, mot)
    out(f"\naction-line update (Scene.update, meshes=False), {scene.options.mode}, warm start, "
        f"{len(mot)} postures of the {motion} motion at 100 Hz:")
    out(f"  per posture {stats(u)}")
    out(f"  Newton iterations per posture: median {np.median(it):.0f}, p90 "
        f"{np.percentile(it, 90):.0f}, max {it.max()}")
    res = {"seconds": u, "iterations": it}

    out("\nscaling: cost per posture versus total node count (synthetic elbow muscles, "
        "8 nodes each)")
    counts = [1, 5] if quick else [1, 2, 5, 10, 20, 50, 100, 200]
    base = None
    out(f"  {'muscles':>7s} {'nodes':>6s} {'median us':>10s} {'us/node':>8s} {'x 1 muscle':>10s}")
    res["scaling"] = []
    for n in counts:
        sc = Scene.from_yaml(synthetic.line_scene_yaml(n))
        mot_n = synthetic.smooth_motion(sc, max(postures // 4, 20), seed=1)
        update_costs(sc, mot_n[:10])
        med = float(np.median(update_costs(sc, mot_n)[0]))
        base = base or med
        nn = sc.model.lines.n_nodes
        res["scaling"].append((n, nn, med))
        out(f"  {n:7d} {nn:6d} {med * 1e6:10.1f} {med * 1e6 / nn:8.2f} {med / base:10.2f}")
    return res
