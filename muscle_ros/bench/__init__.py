"""``muscle-ros bench``: every benchmark, one stage each.

Stages (one module each): ``lines`` (action-line updates, and their scaling with the
node count), ``mesh`` (surface meshes against linear blend skinning), ``markers``
(Marker encoding against rclpy's own), ``node`` (end to end, node and probe in one
process), ``two_process`` (end to end, the node in its own process; stage name
``two-process``), ``accuracy`` (wrapped lengths against exact geodesics),
``process`` (``muscle-ros process`` on a bag against the live node's rate) and
``volumes`` (mesh volumes, collapse, inversion and frame margins over random
postures within the joint limits; with ``--baseline`` the same postures measured by
the baseline too).

Benchmarks measure; they assert nothing. Figures are medians and spreads, printed
under a label of the machine they ran on; every comparison is a ratio measured in the
same run -- against linear blend skinning, rclpy, or (``--baseline REV``) another
revision of this code timing the same postures in alternating rounds.
Benchmarks use the public API only (``Scene`` and its results, the public functions of
``muscle_ros.model.mesh`` and ``muscle_ros.model.frames``).
"""
from __future__ import annotations

from .machine import machine

STAGES = ("lines", "mesh", "markers", "node", "two-process", "accuracy", "process",
          "volumes")
#: stages only run when named (``soak``: the node's memory over a million messages;
#: ``lod``: what the level of detail costs in accuracy, bytes and time)
EXTRA_STAGES = ("soak", "lod")
#: the stages that ``--baseline`` times with both revisions
BASELINE_STAGES = ("lines", "mesh")


def run_bench(scene_path: str, postures: int = 2000, quick: bool = False, out=print,
              stages=STAGES, muscles=None, motion: str = "smooth", baseline: str | None = None,
              rounds: int = 5, messages: int = 1_000_000) -> dict:
    """Run ``stages`` on ``scene_path``; print through ``out``; return the figures by stage.

    postures : postures per timing (``quick``: at most 60); muscles : a subset of the
    scene's muscles (lines and mesh stages); motion : ``smooth`` or ``elbow-sweep``;
    baseline : a git revision or a checkout directory to time the lines and mesh
    stages against, ``rounds`` alternating rounds each.
    """
    unknown = [s for s in stages if s not in STAGES + EXTRA_STAGES]
    if unknown:
        raise ValueError(f"unknown stages {unknown} (expected some of: {', '.join(STAGES)})")
    if quick:
        postures = min(postures, 60)
    out(f"machine: {machine()}")
    res = {}
    if "lines" in stages:
        from . import lines
        res["lines"] = lines.run(scene_path, postures, quick, muscles, motion, out)
    if "mesh" in stages:
        from . import mesh
        res["mesh"] = mesh.run(scene_path, postures, quick, muscles, motion, out)
    if baseline and any(s in stages for s in BASELINE_STAGES):
        res["baseline"] = _baseline(scene_path, postures, muscles, motion, baseline, rounds,
                                    stages, out)
    if "markers" in stages:
        from . import markers
        res["markers"] = markers.run(n_points=30000, repeats=3 if quick else 9, out=out)
    if "node" in stages:
        from . import node
        res["node"] = node.run(scene_path, quick, out)
    if "two-process" in stages:
        from . import two_process
        res["two-process"] = two_process.run(scene_path, quick, out)
    if "soak" in stages:
        from . import two_process
        res["soak"] = two_process.soak(scene_path, messages=messages, out=out)
    if "lod" in stages:
        from . import lod
        res["lod"] = lod.run(scene_path, out=out)
    if "accuracy" in stages:
        from . import accuracy
        res["accuracy"] = accuracy.run(quick, out)
    if "process" in stages:
        from . import process
        res["process"] = process.run(scene_path, quick, out)
    if "volumes" in stages:
        from . import volumes
        res["volumes"] = volumes.run(scene_path, postures, quick, baseline, out=out)
    return res


def _baseline(scene_path, postures, muscles, motion, rev, rounds, stages, out) -> dict:
    from ..scene import Scene
    from . import baseline
    from .lines import postures_for
    scene = Scene.from_file(scene_path, muscles=muscles)
    res = {}
    with baseline.checkout(rev) as (root, label):
        for stage, meshes, n in (("lines", False, postures), ("mesh", True, max(postures // 4, 20))):
            if stage not in stages:
                continue
            mot = postures_for(scene, motion, n)
            r = baseline.compare(root, scene_path, mot, muscles, meshes=meshes, rounds=rounds)
            what = "action lines (meshes=False)" if not meshes else "with meshes (meshes=True)"
            baseline.report(f"stage {stage}, Scene.update {what}, {motion} motion", r, label,
                            len(mot), rounds, out)
            res[stage] = r
    return res
