"""An imported OpenSim model against OpenSim itself: muscle lengths, moment arms and cost.

``python -m muscle_ros.bench.osim_compare MODEL.osim`` imports the model
(:func:`muscle_ros.io.osim.import_osim`, or reads ``--scene``), sweeps coordinates in
OpenSim and in the scene (quasi-static, each posture warm-started from the last, the
sweep reached from rest in small steps), and prints per muscle and sweep the worst
length error and the worst moment-arm error, both signed (scene - OpenSim) at the
posture where the magnitude is largest. The moment arm is ``-dL/dq`` by central
differences of the same samples in both (``--step-deg``, 1 deg by default). It also
times one posture of each (OpenSim: set the coordinates, realise positions, read every
muscle's length; the scene: one update with meshes) in the same run, and prints the
ratio with the absolute figures labelled with the machine.

The ``opensim`` package (4.6 on PyPI) is an optional peer, never a dependency of the
importer: without it this script stops with a message. Default sweeps are arm26's:
``r_elbow_flex`` 0..130 deg and ``r_shoulder_elev`` -60..90 deg (``--sweep
COORD:FROM:TO`` in degrees, repeatable, for other models).

A hand-built scene is compared with ``--scene SCENE.yaml --correspondence MAP.yaml``:
the map pairs scene muscles with OpenSim muscles and OpenSim coordinates with scene
joints (``config/maps/arm26_opensim.yaml`` does it for the bundled arm scene); the
scene then keeps only the paired muscles, so that both sides of the cost ratio
compute the same paths (OpenSim reads the paired muscles' lengths only).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from .machine import machine
from .peer_compare import (converged_rows, cost_sentence, interleaved_costs, parse_sweeps,
                           scene_lengths, worst, write_json)

#: A step in OpenSim's length this far (m) beyond its neighbours' is a jump of its path.
JUMP_THRESHOLD = 0.3e-3
DEFAULT_SWEEPS = (("r_elbow_flex", 0.0, 130.0), ("r_shoulder_elev", -60.0, 90.0))


def _opensim():
    try:
        import opensim  # noqa: F401  -- the optional peer
    except ImportError as exc:
        raise SystemExit("osim_compare needs the OpenSim python package (pip install "
                         f"opensim==4.6), an optional peer of muscle_ros: {exc}") from None
    return opensim


def opensim_posture(model_path: str, coordinate: str, values: np.ndarray, muscles):
    """A callable ``posture(i)``: set ``coordinate`` of a freshly loaded OpenSim model to
    ``values[i]`` (rad), the other coordinates at their defaults, realise positions and
    return the ``muscles``' path lengths (m) -- one posture of OpenSim."""
    osim = _opensim()
    model = osim.Model(model_path)
    state = model.initSystem()
    coord = model.getCoordinateSet().get(coordinate)
    forces = [osim.PathActuator.safeDownCast(model.getForceSet().get(m)) or
              model.getMuscles().get(m) for m in muscles]
    paths = [f.getGeometryPath() for f in forces]

    def posture(i):
        coord.setValue(state, float(values[i]), False)
        model.realizePosition(state)
        return [p.getLength(state) for p in paths]
    return posture


def opensim_lengths(model_path: str, coordinate: str, values: np.ndarray, muscles):
    """OpenSim's path lengths (len(values), len(muscles)) m over one coordinate sweep (rad),
    the other coordinates at their defaults, and the seconds per posture."""
    posture = opensim_posture(model_path, coordinate, values, muscles)
    out = np.empty((len(values), len(muscles)))
    start = time.perf_counter()
    for i in range(len(values)):
        out[i] = posture(i)
    return out, (time.perf_counter() - start) / len(values)


def _jumps(lengths: np.ndarray, threshold: float = JUMP_THRESHOLD) -> np.ndarray:
    """(P-1, M) bool: steps where a length changes by more than ``threshold`` (m) beyond
    the median change of its neighbouring steps -- a discontinuity of the path (OpenSim's
    wrapping switches on or off abruptly), where -dL/dq has no meaning."""
    d = np.diff(lengths, axis=0)
    out = np.zeros_like(d, dtype=bool)
    for i in range(len(d)):
        local = np.median(d[max(0, i - 5):i + 6], axis=0)
        out[i] = np.abs(d[i] - local) > threshold
    return out


def read_correspondence(path: str) -> tuple[dict, dict]:
    """A correspondence file: (scene muscle -> OpenSim muscle, OpenSim coordinate -> scene
    joint). Raises ValueError naming the file and the key when it is not two mappings of
    names."""
    import yaml

    with open(path, encoding="utf-8") as f:
        doc = yaml.safe_load(f)
    out = []
    for key in ("muscles", "coordinates"):
        m = doc.get(key) if isinstance(doc, dict) else None
        if not isinstance(m, dict) or not m or not all(
                isinstance(a, str) and isinstance(b, str) for a, b in m.items()):
            raise ValueError(f"{path}: {key}: expected a mapping of names to names")
        out.append(dict(m))
    return out[0], out[1]


def compare(model_path: str, scene_path: str | None = None, sweeps=DEFAULT_SWEEPS,
            step_deg: float = 1.0, margin: str = "surface",
            correspondence: str | None = None) -> dict:
    """Every figure of the comparison as a mapping (lengths in m, angles in deg), keyed
    by the scene's muscle names."""
    from ..io.osim import import_osim, scene_document
    from ..io.scene_file import load_scene_file, read_scene
    from ..model.scene import Scene

    if scene_path:
        spec = load_scene_file(scene_path)
    else:
        spec = read_scene(scene_document(import_osim(model_path, margin=margin)), ".",
                          source=model_path)
    if correspondence:
        pairs, joints = read_correspondence(correspondence)
        missing = sorted(set(pairs) - {m.name for m in spec.muscles})
        if missing:
            raise ValueError(f"{correspondence}: muscles {missing} are not in the scene")
        unknown = sorted(set(joints.values()) - {j.name for j in spec.skeleton.joints})
        if unknown:
            raise ValueError(f"{correspondence}: coordinates: joints {unknown} are not in "
                             "the scene")
        # only the compared muscles (and the fields acting on them), so that both sides
        # of the cost ratio compute the same paths
        scene = Scene(spec, muscles=list(pairs))
    else:
        pairs, joints = {m.name: m.name for m in spec.muscles}, {}
        scene = Scene(spec)
    muscles, osim_muscles = list(pairs), list(pairs.values())
    report = {"model": os.path.basename(model_path), "scene": scene_path or "imported",
              "margin": margin if not scene_path else "as in the scene",
              "step_deg": step_deg, "machine": machine(), "muscles": pairs, "sweeps": {}}
    for coordinate, lo, hi in sweeps:
        deg = np.arange(lo, hi + 1e-9, step_deg)
        q = np.radians(deg)
        joint = joints.get(coordinate, coordinate)
        ref, _ = opensim_lengths(model_path, coordinate, q, osim_muscles)
        ours, _, unconverged, nonfinite = scene_lengths(scene, joint, q, muscles)
        ma_ref = -np.gradient(ref, q, axis=0)
        ma_ours = -np.gradient(ours, q, axis=0)
        jumps = _jumps(ref)
        smooth = np.ones_like(ref, dtype=bool)        # postures whose central difference
        for i, j in zip(*np.nonzero(jumps)):          # does not straddle an OpenSim jump
            smooth[max(i - 1, 0):i + 3, j] = False
        ok_l = converged_rows(unconverged)[:, None]
        ok_m = converged_rows(unconverged, moment_arm=True)[:, None]
        ma_err = np.where(smooth & ok_m, ma_ours - ma_ref, 0.0)
        report["sweeps"][coordinate] = {
            "range_deg": [lo, hi], "postures": len(q),
            "worst_length_error_m": dict(zip(muscles, worst(
                np.where(ok_l, ours - ref, 0.0)).tolist())),
            "worst_moment_arm_error_m": dict(zip(muscles, worst(
                np.where(ok_m, ma_ours - ma_ref, 0.0)).tolist())),
            "worst_moment_arm_error_away_from_jumps_m": dict(zip(muscles,
                                                                 worst(ma_err).tolist())),
            "opensim_jumps": {m: [[float(deg[i + 1]), float(ref[i + 1, j] - ref[i, j])]
                                  for i in np.flatnonzero(jumps[:, j])]
                              for j, m in enumerate(muscles)},
            "opensim_length_range_m": {m: [float(ref[:, i].min()), float(ref[:, i].max())]
                                       for i, m in enumerate(muscles)},
            "unconverged_updates": int(unconverged.sum()),
            "unconverged_postures_deg": [float(d) for d in deg[unconverged]],
            "nonfinite_updates": nonfinite,
            "seconds_per_posture": interleaved_costs(
                "opensim", opensim_posture(model_path, coordinate, q, osim_muscles), scene,
                joint, q),
        }
    return report


def print_report(report: dict) -> None:
    sweeps = report["sweeps"]
    names = list(next(iter(sweeps.values()))["worst_length_error_m"])
    cols = []
    for c, s in sweeps.items():
        cols += [(f"{c} length", s["worst_length_error_m"]),
                 (f"{c} moment arm", s["worst_moment_arm_error_m"]),
                 ("(away from jumps)", s["worst_moment_arm_error_away_from_jumps_m"])]
    what = ("imported (" + report["margin"] + " margin)" if report["scene"] == "imported"
            else report["scene"])
    print(f"{report['model']} {what} against OpenSim; worst "
          f"error (scene - OpenSim) in mm over each sweep, {report['step_deg']:g} deg steps")
    print(f"{'muscle':<12}" + "".join(f"{h:>27}" for h, _ in cols))
    for n in names:
        label = n if report["muscles"][n] == n else f"{n} ({report['muscles'][n]})"
        print(f"{label:<12}" + "".join(f"{v[n] * 1e3:>+27.2f}" for _, v in cols))
    for c, s in sweeps.items():
        print(f"{c} {s['range_deg'][0]:g}..{s['range_deg'][1]:g} deg: {s['postures']} "
              f"postures, {s['unconverged_updates']} unconverged (left out of the worst "
              f"errors), {s['nonfinite_updates']} non-finite; "
              + cost_sentence("OpenSim", "opensim", s["seconds_per_posture"]))
        for m, js in s["opensim_jumps"].items():
            if js:
                print(f"  OpenSim's {m} path jumps at " + ", ".join(
                    f"{d:g} deg ({x * 1e3:+.2f} mm)" for d, x in js))
    print(f"machine: {report['machine']} (timings on a shared, loaded machine)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m muscle_ros.bench.osim_compare",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("model", help="the .osim file")
    p.add_argument("--scene", default=None, help="a scene YAML (default: import the model)")
    p.add_argument("--correspondence", default=None, metavar="MAP.yaml",
                   help="scene muscle -> OpenSim muscle and OpenSim coordinate -> scene "
                        "joint, for a scene not imported from the model (e.g. "
                        "config/maps/arm26_opensim.yaml with --scene config/arm.yaml)")
    p.add_argument("--margin", choices=("surface", "outside"), default="surface")
    p.add_argument("--step-deg", type=float, default=1.0)
    p.add_argument("--sweep", action="append", default=None, metavar="COORD:FROM:TO",
                   help="a coordinate sweep in degrees (default: arm26's elbow and shoulder)")
    p.add_argument("--json", default=None, help="also write every figure to this JSON file")
    args = p.parse_args(argv)
    report = compare(args.model, args.scene, parse_sweeps(args.sweep, DEFAULT_SWEEPS),
                     args.step_deg, args.margin, args.correspondence)
    print_report(report)
    write_json(report, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
