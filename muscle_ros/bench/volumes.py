"""Stage ``volumes``: the meshes over random postures within the joint limits.

``muscle-ros bench --stage volumes --postures 10000 [--baseline REV]``

Every posture is drawn uniformly in the box of the input joints' limits (an open or
missing limit: -pi .. pi) and reached from a reset (``scene.reset()`` then
``scene.update``), so that each figure belongs to the posture alone. Per muscle and
radial rule (``volume``, ``paper``, ``exact``): the distribution of the volume ratio
(mesh volume / rest volume); the default rule's mesh from the update itself, the
other rules' from :func:`muscle_ros.model.mesh.deform_meshes` on the same nodes,
frames and elongations. Per muscle also the smallest segment elongation, the
postures with a *collapsed* segment (elongation below :data:`COLLAPSED`, the mesh
layer's clamp :data:`muscle_ros.model.mesh.E_MIN`: below it the mesh cannot follow
the line) and those with an *inverted* mesh (:func:`muscle_ros.model.mesh.inverted_triangles`:
side triangles facing inward).

The frames: how near each muscle comes to the two places where a rule without
memory must be discontinuous (``doc/architecture.md``, "Frames"): the twist's
distance from the end of its range (pi from the posture's reference twist) and the
largest turn of an end segment in its own bone (the minimal rotation from the rest
tangent is singular at 180 degrees). And the history: a run of random postures in
sequence, each result's frames and volume ratios against a fresh evaluation of the
same nodes at the same posture.

With ``--baseline REV`` the ratio and elongation figures are measured with that
revision too, in its own process, on the same postures: the worker uses only what
old and new code both have (``Scene.from_file``, ``reset``, ``update``, the
result's scene-wide ``arrays``, ``mesh.deform_meshes`` and ``mesh.volumes``).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from ..model import mesh as M
from ..model.frames import node_frames, posture_frames, reference_twist

COLLAPSED = M.E_MIN
#: the default rule's volume ratio must stay within this; the exact rule within EXACT_TOL
VOLUME_RANGE = (0.9, 1.1)
EXACT_TOL = 1e-3

#: measured in one process with whatever ``muscle_ros`` is on its path (this code or a
#: baseline); reads one JSON job line, prints one JSON line
WORKER = r'''
import json, sys
import numpy as np
from muscle_ros import Scene
from muscle_ros.model import mesh as M
job = json.loads(sys.stdin.readline())
scene = Scene.from_file(job["scene"])
mm = scene.model.meshes
names = scene.joint_names
rules = ("volume", "paper", "exact")
default = scene.options.volume_rule
ratio = {r: [] for r in rules}
emin = []
for q in job["postures"]:
    scene.reset()
    res = scene.update(dict(zip(names, q)))
    a = res.arrays
    for r in rules:
        v = a.vertices if r == default else M.deform_meshes(mm, a.nodes, a.frames,
                                                            a.elongation, r)
        ratio[r].append((M.volumes(mm, v) / np.where(mm.closed, mm.rest_volume, 1.0)).tolist())
    emin.append([float(np.min(res[m].elongation)) for m in scene.muscle_names])
print(json.dumps({"muscles": scene.muscle_names, "ratio": ratio, "emin": emin}))
'''


def random_postures(scene, n: int, seed: int = 0) -> np.ndarray:
    """(n, J) joint vectors uniform in the box of the input joints' limits (an open
    limit: -pi .. pi), in the order of ``scene.joint_names``."""
    sk = scene.model.skeleton
    lo = np.where(np.isfinite(sk.input_lower), sk.input_lower, -np.pi)
    hi = np.where(np.isfinite(sk.input_upper), sk.input_upper, np.pi)
    rng = np.random.default_rng(seed)
    return lo + (hi - lo) * rng.random((n, len(lo)))


def run_worker(root: str, scene_path: str, postures: np.ndarray) -> dict:
    """:data:`WORKER` in a fresh process importing the ``muscle_ros`` under ``root``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    job = {"scene": os.path.abspath(scene_path), "postures": postures.tolist()}
    p = subprocess.run([sys.executable, "-c", WORKER], cwd=root, env=env, text=True,
                       input=json.dumps(job) + "\n", capture_output=True)
    if p.returncode != 0:
        raise RuntimeError(f"the volume worker for {root} failed:\n{p.stderr[-2000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def measure(scene, postures: np.ndarray) -> dict:
    """Everything this code can say about ``postures`` (n, J) on ``scene`` (a Scene,
    reset before every posture): per muscle and rule the volume ratios (n, M), the
    smallest elongation (n, M), inverted triangles (n, M) of the default rule's mesh,
    the twist's distance from its reference (n, M) rad and the largest end-segment
    turn in its bone (n, M) rad."""
    mm, fm = scene.model.meshes, scene.model.frames
    names, muscles = scene.joint_names, scene.muscle_names
    m_count = len(muscles)
    default = scene.options.volume_rule
    n = len(postures)
    out = {"ratio": {r: np.empty((n, m_count)) for r in M.RULES},
           "emin": np.empty((n, m_count)), "inverted": np.zeros((n, m_count), dtype=int),
           "twist_gap": np.empty((n, m_count)), "end_turn": np.empty((n, m_count)),
           "unconverged": np.zeros((n, m_count), dtype=bool)}
    rest = np.where(mm.closed, mm.rest_volume, 1.0)
    for i, q in enumerate(postures):
        scene.reset()
        res = scene.update(dict(zip(names, q)))
        a = res.arrays
        for r in M.RULES:
            v = a.vertices if r == default else M.deform_meshes(mm, a.nodes, a.frames,
                                                                a.elongation, r)
            out["ratio"][r][i] = M.volumes(mm, v) / rest
        out["emin"][i] = [float(np.min(res[m].elongation)) for m in muscles]
        out["unconverged"][i] = [not res[m].converged for m in muscles]
        inv = M.inverted_triangles(mm, a.nodes, a.frames, a.vertices)
        out["inverted"][i] = np.bincount(mm.tri_muscle[inv], minlength=m_count)
        ref = reference_twist(fm, scene.data.q)
        _, tw = node_frames(fm, a.nodes, a.bones, twist_ref=ref, return_twist=True)
        out["twist_gap"][i] = np.abs(tw - ref)
        R = a.bones[:, :3, :3]
        z_rest = np.einsum("eij,ej->ei", R[fm.end_bone], fm.end_local[:, :, 2])
        z = a.frames[fm.end_node][:, :, 2]
        turn = np.arccos(np.clip(np.sum(z_rest * z, axis=1), -1.0, 1.0))
        out["end_turn"][i] = np.maximum(turn[:m_count], turn[m_count:])
    return out


def _measure_chunk(job):
    scene_path, postures = job
    from ..scene import Scene
    return measure(Scene.from_file(scene_path), postures)


def measure_parallel(scene_path: str, postures: np.ndarray, jobs: int) -> dict:
    """:func:`measure` of ``postures`` split in ``jobs`` consecutive chunks, each in its
    own process (figures of one posture do not depend on the others: the result is
    the same as one process's, in the same order)."""
    jobs = max(1, min(jobs, len(postures)))
    chunks = np.array_split(postures, jobs)
    if jobs == 1:
        return _measure_chunk((scene_path, postures))
    import multiprocessing as mp
    with mp.get_context("spawn").Pool(jobs) as pool:
        parts = pool.map(_measure_chunk, [(scene_path, c) for c in chunks])
    out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k != "ratio"}
    out["ratio"] = {r: np.concatenate([p["ratio"][r] for p in parts]) for r in parts[0]["ratio"]}
    return out


def history(scene, postures: np.ndarray) -> dict:
    """``postures`` in sequence without a reset; at each, the result's frames and volume
    ratios against a fresh evaluation of the same nodes at the same posture
    (:func:`muscle_ros.model.frames.posture_frames`, ``deform_meshes``). Returns the
    largest frame difference and volume-ratio difference over the run."""
    mm, fm = scene.model.meshes, scene.model.frames
    names = scene.joint_names
    rest = np.where(mm.closed, mm.rest_volume, 1.0)
    scene.reset()
    worst_f = worst_v = 0.0
    for q in postures:
        r = scene.update(dict(zip(names, q)))
        a = r.arrays
        f = posture_frames(fm, a.nodes, a.bones, scene.data.q)
        v = M.deform_meshes(mm, a.nodes, f, a.elongation, scene.options.volume_rule)
        worst_f = max(worst_f, float(np.abs(f - a.frames).max()))
        worst_v = max(worst_v, float(np.abs(M.volumes(mm, v) / rest - a.volumes / rest).max()))
    return {"frames": worst_f, "volume_ratio": worst_v}


def _ratio_table(muscles, ratio, emin, label, out):
    out(f"\n{label}: volume ratio per muscle and rule, min / p1 / median / p99 / max "
        f"(postures outside {VOLUME_RANGE[0]}..{VOLUME_RANGE[1]} for volume and paper, "
        f"beyond {100 * EXACT_TOL:g} % for exact), smallest elongation:")
    res = {}
    for j, m in enumerate(muscles):
        cells = []
        for r in M.RULES:
            a = np.asarray(ratio[r])[:, j]
            bad = (np.abs(a - 1.0) > EXACT_TOL) if r == "exact" else \
                ((a < VOLUME_RANGE[0]) | (a > VOLUME_RANGE[1]))
            res[m, r] = (float(a.min()), float(a.max()), int(bad.sum()))
            cells.append(f"{r} {a.min():7.3f} {np.percentile(a, 1):6.3f} {np.median(a):6.3f} "
                         f"{np.percentile(a, 99):6.3f} {a.max():7.3f} ({int(bad.sum())} out)")
        e = np.asarray(emin)[:, j]
        res[m, "emin"] = float(e.min())
        out(f"  {m:18s} " + " | ".join(cells) + f" | e min {e.min():.3f} "
            f"({int((e < COLLAPSED).sum())} < {COLLAPSED:g})")
    return res


def run(scene_path: str, postures: int = 2000, quick: bool = False, baseline: str | None = None,
        seed: int = 0, history_postures: int = 200, jobs: int | None = None, out=print) -> dict:
    """Print the stage's figures through ``out``; return them. ``jobs``: processes
    measuring the postures (default: the machine's cores; 1 in a quick run)."""
    from ..scene import Scene
    if quick:
        postures, history_postures = min(postures, 30), min(history_postures, 10)
    scene = Scene.from_file(scene_path)
    Q = random_postures(scene, postures, seed)
    muscles = scene.muscle_names
    out(f"\nstage volumes: {postures} random postures within the joint limits of "
        f"{scene_path} (seed {seed}), each from a reset; default rule "
        f"'{scene.options.volume_rule}'")
    jobs = 1 if quick else (jobs or os.cpu_count() or 1)
    res = {"current": measure_parallel(scene_path, Q, jobs) if jobs > 1 else measure(scene, Q)}
    cur = res["current"]
    res["table"] = _ratio_table(muscles, cur["ratio"], cur["emin"], "this code", out)
    out("\nper muscle: postures with an inverted mesh (side triangles facing inward), a "
        f"collapsed segment (elongation < {COLLAPSED:g}) or an unconverged line (the "
        "update's flag: the mesh is that of the last iterate); the frames' margins to their "
        "discontinuities (twist: pi minus the largest distance from the reference; end "
        "segment: 180 deg minus its largest turn in its bone), degrees:")
    for j, m in enumerate(muscles):
        inv = int((cur["inverted"][:, j] > 0).sum())
        col = int((cur["emin"][:, j] < COLLAPSED).sum())
        tw = 180.0 - np.degrees(cur["twist_gap"][:, j].max())
        end = 180.0 - np.degrees(cur["end_turn"][:, j].max())
        unc = int(cur["unconverged"][:, j].sum())
        out(f"  {m:18s} inverted {inv:5d}  collapsed {col:5d}  unconverged {unc:5d}  "
            f"twist margin {tw:6.1f}  end margin {end:6.1f}")
    Qh = random_postures(scene, history_postures, seed + 1)
    res["history"] = history(scene, Qh)
    out(f"\nhistory: {history_postures} random postures in sequence; largest difference "
        "to a fresh evaluation of the same nodes at the same posture: frames "
        f"{res['history']['frames']:.3g}, volume ratio {res['history']['volume_ratio']:.3g}")
    if baseline:
        from . import baseline as bl
        with bl.checkout(baseline) as (root, label):
            old_scene = bl.own_copy(scene_path, root)
            old = run_worker(root, old_scene, Q)
        res["baseline"] = old
        res["baseline_table"] = _ratio_table(
            old["muscles"], old["ratio"], old["emin"],
            f"baseline {label} on its own {os.path.relpath(old_scene, root)}, same postures"
            if old_scene != scene_path else f"baseline {label}, same postures", out)
    return res
