"""Does a muscle's dynamic path settle as the time step shrinks? With and without drag.

``python -m muscle_ros.bench.drag_study [--muscle brachialis] [--drag 0 2 5] [--postures 60]``

The report's dynamic time-step study (``muscle-ros bench --report``) runs the bundled
scene's smooth motion at 100 Hz in the dynamic mode at several internal steps and
compares each run with a fine one. The bundled brachialis stays tens of mm from the
fine run at every step: its dynamic nodes swing round the elbow capsule, which its
segment dampers (stretch rate) barely resist. This study runs that motion for one muscle
with each ``drag`` (N s/m on each dynamic node's velocity relative to its bone-carried
motion; ``muscles[i].drag`` in the scene format) at steps of 10, 2, 0.5 and 0.1 ms against 0.05 ms, and against the
quasi-static line, and prints the worst node distance (mm) of each.
"""
from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

STEPS = (1e-2, 2e-3, 5e-4, 1e-4)
FINE = 5e-5


def study(muscle: str = "brachialis", drags=(0.0, 2.0, 5.0), postures: int = 60,
          steps=STEPS, fine: float = FINE, rate: float = 100.0) -> dict:
    """Per drag: the worst node distance (m) of each step's run from the ``fine`` run,
    and of the ``steps[1]`` run from the quasi-static line."""
    from .. import synthetic
    from ..io.bundled import bundled_scene_path
    from ..io.scene_file import load_scene_file
    from ..model.scene import Scene

    spec = load_scene_file(bundled_scene_path())
    motion = synthetic.smooth_motion(Scene(spec), max(postures, 2), seed=0)[:postures]
    out = {"muscle": muscle, "postures": postures, "rate_hz": rate, "fine_step": fine,
           "runs": []}
    for drag in drags:
        muscles = [replace(m, drag=float(drag)) if m.name == muscle else m
                   for m in spec.muscles]
        scene = Scene(replace(spec, muscles=muscles), muscles=[muscle])
        names = set(scene.joint_names)

        def run(dt, mode="dynamic"):
            scene.reset()
            scene.set_options(mode=mode, time_step=dt)
            return np.array([scene.update({k: v for k, v in p.items() if k in names},
                                          i / rate, meshes=False)[muscle].nodes.copy()
                             for i, p in enumerate(motion)])
        ref = run(fine)
        quasi = run(steps[1], "quasi_static")
        by_step = {float(dt): float(np.linalg.norm(run(dt) - ref, axis=-1).max())
                   for dt in steps}
        out["runs"].append({"drag": float(drag), "worst_from_fine_m": by_step,
                            "worst_from_quasi_static_m": float(np.linalg.norm(
                                run(steps[1]) - quasi, axis=-1).max())})
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m muscle_ros.bench.drag_study",
                                description=__doc__.splitlines()[0])
    p.add_argument("--muscle", default="brachialis")
    p.add_argument("--drag", type=float, nargs="+", default=[0.0, 2.0, 5.0], help="N s/m")
    p.add_argument("--postures", type=int, default=60)
    a = p.parse_args(argv)
    r = study(a.muscle, a.drag, a.postures)
    print(f"{r['muscle']}, {r['postures']} postures of the smooth motion at "
          f"{r['rate_hz']:g} Hz, dynamic mode: worst node distance from the "
          f"{r['fine_step'] * 1e3:g} ms run (mm)")
    for run in r["runs"]:
        cells = "  ".join(f"{dt * 1e3:g} ms {d * 1e3:6.2f}"
                          for dt, d in run["worst_from_fine_m"].items())
        print(f"  drag {run['drag']:g} N s/m: {cells}   "
              f"(2 ms from the quasi-static line: {run['worst_from_quasi_static_m'] * 1e3:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
