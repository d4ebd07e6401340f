"""Offline runs of the core: a motion CSV through a scene, and joint sweeps."""
from __future__ import annotations

import csv
import math

import numpy as np

from .io.units import parse_joint_value, parse_number
from .scene import Scene


def read_motion(path: str, joint_names, rate: float = 30.0):
    """Read a motion CSV: optional ``t`` column (s), one column per joint.

    Joint cells take the units of ``render --pose`` (:func:`muscle_ros.io.units.
    parse_joint_value`: radians or metres, ``90deg`` for degrees); ``t`` cells are
    plain seconds and must not decrease. Returns (t (R,) float, names list, values
    (R, J) float). Unknown columns are an error naming them; a bad cell names its
    row (the file's line number) and column.
    """
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{path}: empty motion file")
    header = [h.strip() for h in rows[0]]
    cols = [h for h in header if h != "t"]
    unknown = [c for c in cols if c not in joint_names]
    if unknown:
        raise ValueError(f"{path}: columns {unknown} are not joints of the scene "
                         f"(joints: {', '.join(joint_names)})")
    data = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(f"{path}: row {r} has {len(row)} cells, header has {len(header)}")
        for c, cell in enumerate(row):
            parse = parse_number if header[c] == "t" else parse_joint_value
            try:
                data[r - 2, c] = parse(cell)
            except ValueError as exc:
                raise ValueError(f"{path}: row {r}, column '{header[c]}': {exc}") from None
    if "t" in header:
        t = data[:, header.index("t")]
        back = np.flatnonzero(np.diff(t) < 0)
        if len(back):
            r = int(back[0]) + 3                 # the later row of the pair, as a file line
            raise ValueError(f"{path}: row {r}, column 't': time goes backwards "
                             f"({t[back[0] + 1]:g} s after {t[back[0]]:g} s)")
    else:
        t = np.arange(len(data)) / rate
    idx = [header.index(c) for c in cols]
    return t, cols, data[:, idx]


def evaluate_motion(scene_path, motion_path, out_path, mode=None, rate=30.0, progress=True):
    """Run every posture of a motion through the scene and write the per-muscle CSV."""
    scene = Scene.from_file(scene_path)
    if mode is not None:
        scene.set_options(mode=mode)
    t, names, values = read_motion(motion_path, scene.joint_names, rate)
    rows = range(len(t))
    if progress:
        from tqdm import tqdm
        rows = tqdm(rows, desc="eval", unit="posture")
    with open(out_path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "muscle", "length", "elongation_min", "elongation_max", "volume_ratio"])
        for i in rows:
            res = scene.update(dict(zip(names, values[i])), t=float(t[i]))
            for m in res:
                vr = "" if m.volume is None or not m.rest_volume else f"{m.volume / m.rest_volume:.6f}"
                w.writerow([f"{t[i]:.6f}", m.name, f"{m.length:.6f}",
                            f"{m.elongation.min():.6f}", f"{m.elongation.max():.6f}", vr])


def sweep(scene_path, steps=21, progress=True, out=print):
    """Sweep each driven joint from its lower to its upper limit (or +-90 degrees)
    and print every muscle's length range and worst residual."""
    scene = Scene.from_file(scene_path)
    sk = scene.skeleton
    out(f"scene {scene_path}: {len(scene.muscle_names)} muscles, "
        f"{scene.lines.n_nodes} action-line nodes, joints {', '.join(scene.joint_names)}")
    joints = [n for n in scene.joint_names if n in sk.moving_inputs]
    plan = []
    for name in joints:
        lo, hi = -math.pi / 2, math.pi / 2
        if name in sk.joint_names:
            j = sk.joint_names.index(name)
            lo = sk.lower[j] if np.isfinite(sk.lower[j]) else lo
            hi = sk.upper[j] if np.isfinite(sk.upper[j]) else hi
        plan += [(name, v) for v in np.linspace(lo, hi, steps)] + [(name, 0.0)]
    it = plan
    if progress:
        from tqdm import tqdm
        it = tqdm(plan, desc="sweep", unit="posture")
    lengths = {m: [] for m in scene.muscle_names}
    worst = 0.0
    per_joint = {}
    for name, v in it:
        res = scene.update({name: v})
        worst = max(worst, res.residual)
        for m in res:
            lengths[m.name].append(m.length_ratio)
            per_joint.setdefault((name, m.name), []).append(m.length_ratio)
    out(f"{'muscle':24s} {'rest (m)':>9s} {'min/rest':>9s} {'max/rest':>9s}  most length change")
    for m in scene.muscle_names:
        r = np.array(lengths[m])
        best = max(joints, key=lambda j: np.ptp(per_joint[(j, m)])) if joints else "-"
        i = scene.muscle_names.index(m)
        out(f"{m:24s} {scene.rest_length[i]:9.4f} {r.min():9.3f} {r.max():9.3f}  {best}")
    out(f"worst final residual {worst:.2e} (tolerance {scene.solver.tolerance:g})")
    return lengths
