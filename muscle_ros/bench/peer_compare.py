"""What the comparisons with a peer simulator share (:mod:`.osim_compare` for OpenSim,
:mod:`.myoarm_compare` for MuJoCo): the scene's side of a joint sweep, worst errors
over the converged updates, the cost timed in alternating rounds, the ``--sweep``
option and the JSON output.

A peer's own side (loading its model, setting a posture, reading its lengths) stays
in its module; here it is one callable per posture.
"""
from __future__ import annotations

import json
import time

import numpy as np


def scene_lengths(scene, joint: str, values: np.ndarray, muscles, approach: int = 60):
    """The scene's lengths (len(values), len(muscles)) m over a sweep of ``joint``
    (``values`` rad), reached from rest in ``approach`` steps; the seconds per update
    (with meshes, lines only); which updates did not converge (len(values),) bool; the
    number of updates with a non-finite value."""
    scene.update({joint: 0.0})
    for v in np.linspace(0.0, values[0], approach):
        scene.update({joint: float(v)})
    for v in values[:5]:                                   # compile and warm up
        scene.update({joint: float(v)})
    scene.update({joint: float(values[0])})
    out = np.empty((len(values), len(muscles)))
    unconverged = np.zeros(len(values), dtype=bool)
    nonfinite = 0
    start = time.perf_counter()
    for i, v in enumerate(values):
        r = scene.update({joint: float(v)})
        unconverged[i] = not r.converged
        out[i] = [r[m].length for m in muscles]
        nonfinite += int(not np.isfinite(r.arrays.nodes).all())
    per = (time.perf_counter() - start) / len(values)
    start = time.perf_counter()                            # the lines alone, no meshes
    for v in values[::-1]:
        scene.update({joint: float(v)}, meshes=False)
    per_lines = (time.perf_counter() - start) / len(values)
    for v in np.linspace(values[0], 0.0, approach):       # back to rest for the next sweep
        scene.update({joint: float(v)})
    return out, (per, per_lines), unconverged, nonfinite


def worst(err: np.ndarray) -> np.ndarray:
    """Per column, the signed value of largest magnitude."""
    idx = np.argmax(np.abs(err), axis=0)
    return err[idx, np.arange(err.shape[1])]


def converged_rows(unconverged: np.ndarray, moment_arm: bool = False) -> np.ndarray:
    """(P,) bool: the samples a worst error may come from -- converged updates only (an
    unconverged line is the solver's, not the model's), and for a moment arm (central
    differences) also converged neighbours."""
    ok = ~np.asarray(unconverged, dtype=bool)
    if moment_arm:
        ok = ok & np.r_[ok[1:], True] & np.r_[True, ok[:-1]]
    return ok


def interleaved_costs(peer: str, peer_posture, scene, joint: str, values: np.ndarray,
                      rounds: int = 7) -> dict:
    """Seconds per posture of the peer (``peer_posture(i)``: set posture ``i`` and read
    its lengths), of the scene (one update with meshes of ``joint`` at ``values[i]``)
    and of the scene's lines alone, timed in alternating rounds over the same postures
    so that a loaded machine weighs on all three alike; the median over rounds of each,
    and of the ratios to the peer (keys ``peer``, ``scene``, ``scene_lines_only``,
    ``scene_ratio``, ``scene_lines_only_ratio``, ``rounds``)."""
    n = len(values)
    for v in np.linspace(0.0, values[0], 30):
        scene.update({joint: float(v)})
    per = {peer: [], "scene": [], "scene_lines_only": []}
    for r in range(rounds):
        order = np.arange(n) if r % 2 == 0 else np.arange(n)[::-1]
        start = time.perf_counter()
        for i in order:
            peer_posture(i)
        per[peer].append((time.perf_counter() - start) / n)
        start = time.perf_counter()
        for i in order:
            scene.update({joint: float(values[i])})
        per["scene"].append((time.perf_counter() - start) / n)
        start = time.perf_counter()
        for i in order[::-1]:
            scene.update({joint: float(values[i])}, meshes=False)
        per["scene_lines_only"].append((time.perf_counter() - start) / n)
        scene.update({joint: float(values[order[-1]])})   # the next round starts there
    for v in np.linspace(values[0], 0.0, 30):
        scene.update({joint: float(v)})
    out = {k: float(np.median(v)) for k, v in per.items()}
    for k in ("scene", "scene_lines_only"):
        out[f"{k}_ratio"] = float(np.median(np.array(per[k]) / np.array(per[peer])))
    out["rounds"] = rounds
    return out


def cost_sentence(peer_label: str, peer: str, t: dict) -> str:
    """``per posture: PEER .. us, scene .. us with meshes, .. us lines only; ratio ...``
    from :func:`interleaved_costs`' figures ``t`` (``peer`` its key for the peer)."""
    return (f"per posture: {peer_label} {t[peer] * 1e6:.0f} us, scene {t['scene'] * 1e6:.0f} us "
            f"with meshes, {t['scene_lines_only'] * 1e6:.0f} us lines only; ratio to "
            f"{peer_label} {t['scene_ratio']:.2f} with meshes, "
            f"{t['scene_lines_only_ratio']:.2f} lines only (medians of {t['rounds']} "
            "alternating rounds)")


def parse_sweeps(options, default):
    """``--sweep NAME:FROM:TO`` options (degrees) -> [(name, from, to)], or ``default``
    when none was given."""
    if not options:
        return default
    out = []
    for s in options:
        name, lo, hi = s.rsplit(":", 2)
        out.append((name, float(lo), float(hi)))
    return out


def write_json(report: dict, path: str | None) -> None:
    """Every figure of ``report`` to ``path`` (nothing when None)."""
    if path:
        with open(path, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=1)
