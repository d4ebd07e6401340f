"""``muscle-ros bench --report DIR``: the speed-against-error report, measured in one run.

Writes ``DIR/report.md`` (tables, the machine, what was and was not measured),
``DIR/*.png`` (one plot per figure) and ``DIR/report.json`` (every figure plotted or
tabled; numbers only, never NaN/inf -- a figure that could not be measured is absent
and the Markdown says why). The stage output is kept in ``DIR/bench.log``.

Sections, each a thin driver over the existing stage modules:

* cost against error for node count, solver tolerance and wrap margin (field
  influence) against exact geodesics (:mod:`.accuracy` sweeps, each update timed);
* against OpenSim (:mod:`.osim_compare`) only when ``opensim`` is installed and a
  model is given, and the bundled scene's MyoArm muscles against MuJoCo's MyoArm
  (:mod:`.myoarm_compare`) only when ``mujoco`` and ``myo-sim`` are; otherwise the
  report says it was not measured;
* mesh resolution (:mod:`.lod`: surface deviation and volume against a fine mesh) and
  the contraction rule (volume error, :func:`.mesh.volume_table`);
* the dynamic mode's time step: node trajectories against a fine-step reference;
* cost per stage (action lines, meshes, marker encoding) and the baselines measured in
  the same run: linear blend skinning (:func:`.mesh.mesh_bench`), rclpy's Marker
  building (:func:`.markers.benchmark`), OpenSim and MuJoCo when installed;
* scaling to 200 muscles (:func:`.lines.run`) and about 1M vertices
  (:func:`.mesh.mesh_bench`) on log axes with the fitted slope.

The shipped default is marked on every cost-against-error curve. Units in the JSON:
seconds, metres or relative errors unless a key says otherwise (``_ms``, ``_us``,
``_mm``, ``_pct``).
"""
from __future__ import annotations

import importlib.util
import json
import math
import os
import time

import numpy as np

from .. import synthetic
from ..model.options import Options

#: wrap margins (field influence, m) swept at the accuracy bench's default node count,
#: for both wraps (``band``, ``surface``), up to the bundled scene's 4 mm bands (a band
#: wrap's end points, 7 % of the radius out, then lie inside its band)
INFLUENCES = (5e-6, 1e-5, 2e-5, 5e-5, 1e-4, 1e-3, 2e-3, 4e-3)
DEFAULT_INFLUENCE = 2e-5
#: dynamic-mode internal steps (s) compared with :data:`REFERENCE_TIME_STEP`
TIME_STEPS = (1e-2, 5e-3, 2e-3, 1e-3, 5e-4)
REFERENCE_TIME_STEP = 1e-4


def _installed(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


def _median(a) -> float:
    return float(np.median(np.asarray(a, dtype=np.float64)))


def _slope(x, y) -> float:
    """Least-squares slope of log y against log x."""
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


# ----------------------------------------------------------------------------
# Measurements (each returns plain figures)
# ----------------------------------------------------------------------------
def geodesic_figures(quick: bool, log) -> dict:
    """Node count, tolerance and wrap margin against exact geodesics, with cost."""
    from . import accuracy as A
    if quick:
        kw = dict(node_counts=(8, A.DEFAULT_NODES), tolerances=(1e-2, 1e-4),
                  wraps_deg=A.WRAPS_DEG[::3])
        infl, shapes = (1e-5, DEFAULT_INFLUENCE, 5e-5), ("sphere",)
    else:
        kw = {}
        infl, shapes = INFLUENCES, A.SHAPES
    table = A.error_table(shapes=shapes, **kw)
    for line in A.format_error_table(table).splitlines():
        log("  " + line)

    repeats = 2 if quick else 5
    wraps = kw.get("wraps_deg", A.WRAPS_DEG)
    cases = {s: A.wrap_case(s) for s in shapes}

    def cost_us(s, **sweep_kw):
        # the sweep is a handful of updates: its own timing, and (repeats - 1) re-runs of
        # the same sweep, keep the least median so the machine's noise counts least
        runs = [s.seconds] + [A.run_sweep(s.shape, s.n_nodes, wraps_deg=wraps,
                                          case=cases[s.shape], **sweep_kw).seconds
                              for _ in range(repeats - 1)]
        return 1e6 * min(_median(r) for r in runs)

    def row(s, sweep_kw=None, **extra):
        return dict(extra, shape=s.shape, worst_abs_error_pct=100 * abs(s.worst_error),
                    mean_error_pct=100 * s.mean_error, median_iterations=s.median_iterations,
                    converged_updates=s.converged, updates=len(s.error),
                    median_update_us=cost_us(s, **(sweep_kw or {})))
    res = {"default_nodes": A.DEFAULT_NODES, "default_tolerance": Options().tolerance,
           "default_influence_m": DEFAULT_INFLUENCE,
           "wraps_deg": [float(w) for w in table["wraps_deg"]],
           "cost_repeats": repeats,
           "nodes": [row(s, nodes=s.n_nodes) for s in table["nodes"]],
           "tolerance": [], "influence": []}
    for s in table["tolerance"]:
        r = table["reference"][s.shape]
        res["tolerance"].append(row(s, {"tolerance": s.tolerance}, tolerance=s.tolerance,
                                    length_vs_reference=float(
            np.abs(s.length - r.length).max() / r.length.min())))
    for wrap in ("band", "surface"):
        for shape in shapes:
            for h in infl:
                s = A.run_sweep(shape, A.DEFAULT_NODES, influence=h, case=cases[shape],
                                wraps_deg=wraps, wrap=wrap)
                res["influence"].append(row(s, {"influence": h, "wrap": wrap},
                                            influence_m=h, wrap=wrap))
                log(f"  {shape} {wrap} wrap, influence {h:.0e} m: worst error "
                    f"{100 * abs(s.worst_error):.4f} %")
    return res


def lod_figures(scene_path: str, quick: bool, log) -> list:
    from . import lod
    return lod.run(scene_path, postures=3 if quick else 12, out=log,
                   lods=(0.5, 1.0) if quick else lod.LODS)


def rule_figures(scene, postures: list, log) -> dict:
    """Per contraction rule: the volume table (worst |V/V0 - 1| over its postures and
    muscles) and the cost of an update with meshes under that rule."""
    from ..model import mesh as M
    from .lines import update_costs
    from .mesh import volume_table
    table = volume_table(scene, log)
    rule0 = scene.options.volume_rule
    res = {"default": rule0, "rules": []}
    for rule in M.RULES:
        ratios = [v for (_, r), v in table.items() if r == rule]
        if not ratios:
            continue
        scene.reset()
        scene.set_options(volume_rule=rule)
        update_costs(scene, postures[:3], meshes=True)
        scene.reset()
        cost, _ = update_costs(scene, postures, meshes=True)
        worst = max(max(abs(lo - 1), abs(hi - 1)) for lo, hi in ratios)
        res["rules"].append({"rule": rule, "worst_volume_error_pct": 100 * worst,
                             "median_update_ms": 1e3 * _median(cost)})
    scene.reset()
    scene.set_options(volume_rule=rule0)
    return res


def time_step_figures(scene, postures: list, log, steps=TIME_STEPS,
                      reference=REFERENCE_TIME_STEP, rate: float = 100.0) -> dict:
    """Dynamic mode: every muscle's nodes along ``postures`` (at ``rate`` Hz) for each
    internal step, against the same run at ``reference``; worst node distance (mm) and
    the median cost of one update."""
    opts0 = scene.options

    def trajectory(dt):
        scene.reset()
        scene.set_options(mode="dynamic", time_step=dt)
        xs, cost = [], []
        for i, p in enumerate(postures):
            t0 = time.perf_counter()
            r = scene.update(p, i / rate, meshes=False)
            cost.append(time.perf_counter() - t0)
            xs.append(np.concatenate([m.nodes for m in r]))
        return np.stack(xs), cost

    scene.reset()
    names = [m.name for m in scene.update(postures[0])]
    owner = np.concatenate([np.full(len(m.nodes), j) for j, m in
                            enumerate(scene.update(postures[0]))])

    trajectory(steps[0])                      # warm up (compiles the dynamic path)
    ref, _ = trajectory(reference)
    res = {"default_time_step": Options().time_step, "reference_time_step": reference,
           "rate_hz": rate, "postures": len(postures), "steps": []}
    for dt in steps:
        x, cost = trajectory(dt)
        dist = 1e3 * np.linalg.norm(x - ref, axis=-1)
        err = float(dist.max())
        per_muscle = {n: float(dist[:, owner == j].max()) for j, n in enumerate(names)}
        res["steps"].append({"time_step": dt, "worst_node_error_mm": err,
                             "median_node_error_mm": float(np.median(dist)),
                             "worst_node_error_by_muscle_mm": per_muscle,
                             "median_update_ms": 1e3 * _median(cost[1:])})
        log(f"  dynamic time step {dt:g} s: worst node distance from the {reference:g} s "
            f"run {err:.3f} mm, {1e3 * _median(cost[1:]):.3f} ms per update")
    scene.reset()
    scene.set_options(mode=opts0.mode, time_step=opts0.time_step)
    return res


def stage_figures(scene_path: str, scene, postures: list, quick: bool, log) -> dict:
    """Cost per stage on the scene, LBS and vertex scaling on the synthetic arm, Marker
    encoding against rclpy, action-line scaling to 200 muscles."""
    from . import lines, markers, mesh
    from .lines import update_costs
    update_costs(scene, postures[:10], meshes=True)
    scene.reset()
    lines_only, _ = update_costs(scene, postures, meshes=False)
    scene.reset()
    full, _ = update_costs(scene, postures, meshes=True)
    n_points = 3 * sum(len(m.triangles) for m in scene.update(postures[0]) if
                       m.vertices is not None)
    mk = markers.benchmark(n_points=max(n_points, 3), repeats=3 if quick else 9)
    res = {"scene": {"vertices": int(scene.model.meshes.n_vertices),
                     "muscles": len(scene.muscle_names),
                     "action_lines_ms": 1e3 * _median(lines_only),
                     "meshes_ms": 1e3 * (_median(full) - _median(lines_only)),
                     "update_with_meshes_ms": 1e3 * _median(full),
                     "marker_points": mk["n_points"],
                     "marker_codec_ms": 1e3 * mk["codec_s"],
                     "marker_rclpy_ms": 1e3 * mk["rclpy_s"],
                     "marker_ratio_rclpy_over_codec": mk["ratio"]}}
    counts = (((24, 24), (64, 32)) if quick else
              ((24, 24), (64, 32), (128, 64), (256, 128), (512, 192)))
    mb = mesh.mesh_bench(repeats=10 if quick else 100, counts=counts, out=log)
    t = mb["scene"]["times"]
    res["synthetic_arm"] = {"vertices": mb["scene"]["vertices"],
                            "muscles": mb["scene"]["muscles"],
                            **{k.replace(" ", "_") + "_ms": 1e3 * v for k, v in t.items()}}
    res["vertex_scaling"] = [{"vertices": v, "frames_ms": 1e3 * tt["frames"],
                              "deform_volume_ms": 1e3 * tt["volume"],
                              "deform_exact_ms": 1e3 * tt["exact"],
                              "lbs_sparse_ms": 1e3 * tt["lbs"],
                              "lbs_einsum_ms": 1e3 * tt["lbs_e"]} for v, tt in mb["scaling"]]
    vs = res["vertex_scaling"]
    res["vertex_slope"] = {k: _slope([r["vertices"] for r in vs], [r[k] for r in vs])
                           for k in ("deform_volume_ms", "lbs_sparse_ms")}
    ln = lines.run(scene_path, postures=40 if quick else 400, quick=quick, out=log)
    res["muscle_scaling"] = [{"muscles": n, "nodes": nn, "median_update_us": 1e6 * med}
                             for n, nn, med in ln["scaling"]]
    ms = res["muscle_scaling"]
    res["node_slope"] = _slope([r["nodes"] for r in ms], [r["median_update_us"] for r in ms])
    return res


def peer_figures(osim_model: str | None, quick: bool, log) -> dict:
    """OpenSim (with a model: the model imported, against OpenSim's own) and MuJoCo:
    measured only when installed."""
    res = {"opensim": {"installed": _installed("opensim")},
           "mujoco": {"installed": _installed("mujoco")}}
    if res["mujoco"]["installed"]:
        res["mujoco"]["myo_sim"] = _installed("myo_sim")
    log(f"  installed: opensim {res['opensim']['installed']}, mujoco "
        f"{res['mujoco']['installed']}, myo-sim {res['mujoco'].get('myo_sim', False)}")
    if res["mujoco"].get("myo_sim"):
        # the bundled scene's MyoArm muscles against MuJoCo's MyoArm (.myoarm_compare)
        from . import myoarm_compare
        try:
            rep = myoarm_compare.compare(step_deg=5.0 if quick else 2.0)
        except (Exception, SystemExit) as exc:        # noqa: BLE001 -- a peer's failure
            # is reported, the rest of the report still measured
            res["mujoco"]["error"] = f"{type(exc).__name__}: {str(exc)[:300]}"
            log(f"  MyoArm comparison failed: {res['mujoco']['error']}")
            return res
        log(json.dumps(_clean(rep["sweeps"]), indent=1))
        res["mujoco"]["model"] = rep["model"]
        res["mujoco"]["muscles"] = rep["muscles"]
        res["mujoco"]["sweeps"] = {
            c: {key + "_mm": {m: 1e3 * v for m, v in s[key + "_m"].items()}
                for key in ("worst_length_error", "worst_moment_arm_error",
                            "worst_length_error_girdle_frozen",
                            "worst_moment_arm_error_girdle_frozen")}
            | {"unconverged_updates": s["unconverged_updates"],
               "seconds_per_posture": s["seconds_per_posture"]}
            for c, s in rep["sweeps"].items()}
    if res["opensim"]["installed"] and osim_model:
        from . import osim_compare
        rep = osim_compare.compare(osim_model, step_deg=5.0 if quick else 1.0)
        res["opensim"]["model"] = os.path.basename(osim_model)
        log(json.dumps(_clean(rep["sweeps"]), indent=1))
        res["opensim"]["sweeps"] = {
            c: {"worst_length_error_mm": {m: 1e3 * v for m, v in
                                          s["worst_length_error_m"].items()},
                "worst_moment_arm_error_mm": {m: 1e3 * v for m, v in
                                              s["worst_moment_arm_error_m"].items()},
                "seconds_per_posture": s["seconds_per_posture"]}
            for c, s in rep["sweeps"].items()}
    return res


# ----------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------
def _converged(row: dict) -> str:
    """``converged/updates`` of an accuracy sweep's row."""
    return f"{row['converged_updates']}/{row['updates']}"


def _cost_table(label: str, key: str, sweeps: dict) -> list:
    """Markdown lines: the peer's and the scene's cost per posture per sweep (us) and
    their ratios, all measured in alternating rounds of this run."""
    rows = []
    for c, s in sweeps.items():
        t = s["seconds_per_posture"]
        rows.append([c, f"{1e6 * t[key]:.0f}", f"{1e6 * t['scene']:.0f}",
                     f"{1e6 * t['scene_lines_only']:.0f}", f"{t['scene_ratio']:.2f}",
                     f"{t['scene_lines_only_ratio']:.2f}"])
    return [f"Cost per posture (medians of {next(iter(sweeps.values()))['seconds_per_posture']['rounds']} "
            "alternating rounds):", ""] + _table(
        ["sweep", f"{label} us", "scene us, meshes", "scene us, lines only",
         f"scene / {label}, meshes", f"scene / {label}, lines only"], rows)


def _clean(x):
    """JSON-ready copy: numpy scalars to Python, non-finite floats refused."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        if not math.isfinite(float(x)):
            raise ValueError(f"a measured figure is not finite ({x})")
        return float(x)
    return x


def _pareto(ax, curves, xlabel, ylabel, title):
    """``curves``: [(label, xs, ys, point_labels, default_index)]; the default starred."""
    for label, xs, ys, pl, d in curves:
        line, = ax.plot(xs, ys, "o-", label=label)
        for x, y, t in zip(xs, ys, pl):
            ax.annotate(t, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        if d is not None:
            ax.plot([xs[d]], [ys[d]], "*", ms=16, color=line.get_color(), mec="k",
                    label=f"{label}: shipped default")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)


def _plots(fig_data: dict, out_dir: str) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    files = {}

    def save(fig, name, caption):
        path = os.path.join(out_dir, name)
        fig.tight_layout()
        fig.savefig(path, dpi=80)
        plt.close(fig)
        files[name] = caption

    g = fig_data["geodesic"]
    shapes = sorted({r["shape"] for r in g["nodes"]})
    for key, param, fmt, default, title in (
            ("nodes", "nodes", "{:d}", g["default_nodes"], "node count"),
            ("tolerance", "tolerance", "{:.0e}", g["default_tolerance"], "solver tolerance"),
            ("influence", "influence_m", "{:.0e}", g["default_influence_m"],
             "wrap margin (field influence, m)")):
        fig, ax = plt.subplots(figsize=(6, 4))
        curves = []
        for s in shapes:
            for wrap in (("band", "surface") if key == "influence" else (None,)):
                rows = [r for r in g[key] if r["shape"] == s and r.get("wrap") == wrap]
                vals = [r[param] for r in rows]
                d = next((i for i, v in enumerate(vals) if math.isclose(v, default)), None) \
                    if wrap in (None, "band") else None
                curves.append((s if wrap is None else f"{s}, {wrap} wrap",
                               [r["median_update_us"] for r in rows],
                               [r["worst_abs_error_pct"] for r in rows],
                               [fmt.format(v) for v in vals], d))
        _pareto(ax, curves, "median update (us)", "worst |length error| vs geodesic (%)",
                f"cost against error: {title}")
        ax.set_yscale("log")
        save(fig, f"geodesic_{key}.png",
             f"Cost against error for the {title}, wrapped lengths against exact geodesics")

    rows = fig_data["lod"]
    fig, ax = plt.subplots(figsize=(6, 4))
    lods = [r["lod"] for r in rows]
    d = lods.index(1.0) if 1.0 in lods else None
    _pareto(ax, [("surface p99", [r["update_encode_ms"] for r in rows],
                  [r["p99_mm"] for r in rows], [f"lod {v:g}" for v in lods], d),
                 ("volume max (%)", [r["update_encode_ms"] for r in rows],
                  [r["volume_max_pct"] for r in rows], ["" for _ in lods], d)],
            "update + marker encoding (ms)", "error against lod 4 (mm, or %)",
            "mesh resolution (lod)")
    save(fig, "lod.png", "Mesh resolution: surface deviation and volume error against cost")

    rr = fig_data["rules"]["rules"]
    fig, ax = plt.subplots(figsize=(6, 4))
    names = [r["rule"] for r in rr]
    d = names.index(fig_data["rules"]["default"]) if fig_data["rules"]["default"] in names else None
    _pareto(ax, [("rule", [r["median_update_ms"] for r in rr],
                  [r["worst_volume_error_pct"] for r in rr], names, d)],
            "median update with meshes (ms)", "worst |V/V0 - 1| (%)", "contraction rule")
    save(fig, "rules.png", "Contraction rule: worst volume error against cost")

    ts = fig_data["time_step"]["steps"]
    fig, ax = plt.subplots(figsize=(6, 4))
    vals = [r["time_step"] for r in ts]
    d = next((i for i, v in enumerate(vals)
              if math.isclose(v, fig_data["time_step"]["default_time_step"])), None)
    _pareto(ax, [("worst node", [r["median_update_ms"] for r in ts],
                  [max(r["worst_node_error_mm"], 1e-6) for r in ts],
                  [f"{v:g} s" for v in vals], d),
                 ("median node", [r["median_update_ms"] for r in ts],
                  [max(r["median_node_error_mm"], 1e-6) for r in ts],
                  ["" for _ in vals], d)],
            "median update (ms)", "node distance from the reference (mm)",
            f"dynamic time step (reference {fig_data['time_step']['reference_time_step']:g} s)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    save(fig, "time_step.png", "Dynamic time step: trajectory error against cost")

    st = fig_data["stages"]
    sc, arm = st["scene"], st["synthetic_arm"]
    labels = ["action lines", "meshes", "marker encoding", "rclpy Marker (baseline)",
              f"deform volume, {arm['vertices']} v", f"LBS sparse, {arm['vertices']} v (baseline)",
              f"LBS einsum, {arm['vertices']} v (baseline)"]
    vals = [sc["action_lines_ms"], max(sc["meshes_ms"], 1e-4), sc["marker_codec_ms"],
            sc["marker_rclpy_ms"], arm["deform_volume_ms"], arm["LBS_sparse_ms"],
            arm["LBS_einsum_ms"]]
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.barh(labels[::-1], vals[::-1], color=["C1", "C1", "C0", "C1", "C0", "C0", "C0"])
    ax.set_xscale("log")
    ax.set_xlabel("ms per posture (log)")
    ax.set_title("cost per stage, with the baselines of the same run", fontsize=10)
    save(fig, "stages.png", "Cost per stage and the same-run baselines")

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    ms = st["muscle_scaling"]
    a1.loglog([r["nodes"] for r in ms], [r["median_update_us"] for r in ms], "o-",
              label=f"action lines, slope {st['node_slope']:.2f}")
    for r in ms:
        a1.annotate(f"{r['muscles']} m", (r["nodes"], r["median_update_us"]), fontsize=7,
                    textcoords="offset points", xytext=(3, -9))
    a1.set_xlabel("nodes (synthetic muscles, 8 nodes each)")
    a1.set_ylabel("median update (us)")
    a1.legend(fontsize=8)
    a1.grid(True, which="both", alpha=0.3)
    vs = st["vertex_scaling"]
    v = [r["vertices"] for r in vs]
    a2.loglog(v, [r["deform_volume_ms"] for r in vs], "o-",
              label=f"deform volume, slope {st['vertex_slope']['deform_volume_ms']:.2f}")
    a2.loglog(v, [r["lbs_sparse_ms"] for r in vs], "s--",
              label=f"LBS sparse, slope {st['vertex_slope']['lbs_sparse_ms']:.2f}")
    a2.set_xlabel("vertices")
    a2.set_ylabel("ms per posture")
    a2.legend(fontsize=8)
    a2.grid(True, which="both", alpha=0.3)
    fig.suptitle("scaling (log axes, fitted slope)", fontsize=10)
    save(fig, "scaling.png", "Scaling with muscles and vertices, log axes, fitted slopes")
    return files


def _table(head, rows) -> list:
    return (["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows] + [""])


def _markdown(f: dict, plots: dict) -> str:
    g, st, ts, pe = f["geodesic"], f["stages"], f["time_step"], f["peers"]
    md = ["# muscle_ros: speed against error", "",
          f"Machine: {f['machine']}.", "",
          f"Every figure below was measured in this run ({f['date_utc']}, {f['seconds']:.0f} s"
          f"{', reduced size (--quick)' if f['quick'] else ''}) by `{f['command']}`; the "
          "figures are in `report.json`. Times are wall-clock medians on this machine, "
          "which may have been loaded by other work; ratios compare figures taken in the "
          "same run. Starred points on the plots are the shipped defaults.", ""]
    md += ["## Headline", ""]
    sc, arm = st["scene"], st["synthetic_arm"]
    shapes = sorted({r["shape"] for r in g["nodes"]})
    worst_dn = max(r["worst_abs_error_pct"] for r in g["nodes"]
                   if r["nodes"] == g["default_nodes"])
    dts = next((r for r in ts["steps"] if math.isclose(r["time_step"],
                                                        ts["default_time_step"])), None)
    lod1 = next((r for r in f["lod"] if r["lod"] == 1.0), None)
    rows = [["action-line update, scene", f"{sc['action_lines_ms']:.3f} ms",
             f"{sc['muscles']} muscles"],
            ["update with meshes, scene", f"{sc['update_with_meshes_ms']:.3f} ms",
             f"{sc['vertices']} vertices"],
            ["worst wrapped-length error, default nodes",
             f"{worst_dn:.3f} %", f"{g['default_nodes']} nodes, {', '.join(shapes)}, "
             f"wraps {min(g['wraps_deg']):.0f}-{max(g['wraps_deg']):.0f} deg"],
            ["mesh deformation / LBS sparse (synthetic arm)",
             f"{arm['deform_volume_ms'] / arm['LBS_sparse_ms']:.2f}x",
             f"{arm['vertices']} vertices"],
            ["rclpy Marker / numpy encoder",
             f"{sc['marker_ratio_rclpy_over_codec']:.0f}x", f"{sc['marker_points']} points"],
            ["action-line cost slope against nodes", f"{st['node_slope']:.2f}",
             f"up to {st['muscle_scaling'][-1]['muscles']} muscles"],
            ["deformation cost slope against vertices",
             f"{st['vertex_slope']['deform_volume_ms']:.2f}",
             f"up to {st['vertex_scaling'][-1]['vertices']} vertices"]]
    if dts:
        rows.append(["dynamic mode, default step", f"{dts['worst_node_error_mm']:.3f} mm",
                     f"{ts['default_time_step']:g} s against {ts['reference_time_step']:g} s"])
    if lod1:
        rows.append(["mesh surface p99 at lod 1", f"{lod1['p99_mm']:.2f} mm", "against lod 4"])
    md += _table(["figure", "value", "at"], rows)

    md += ["## Cost against error: action lines against exact geodesics", "",
           f"One-muscle wrap scenes ({', '.join(shapes)}), the end swept over "
           f"{len(g['wraps_deg'])} wrap angles; error = worst |simulated - exact| / exact; cost = "
           f"the least median update time over {g['cost_repeats']} runs of the sweep. "
           f"Defaults: {g['default_nodes']} nodes, tolerance {g['default_tolerance']:g}, "
           f"influence {g['default_influence_m']:g} m.", ""]
    md += ["Every error counts every update of its sweep; `converged` says how many of them "
           "reached the solver's tolerance (the others stopped at its iteration cap).", ""]
    md += _table(["shape", "nodes", "worst error %", "median update us", "median iterations",
                  "converged"],
                 [[r["shape"], r["nodes"], f"{r['worst_abs_error_pct']:.4f}",
                   f"{r['median_update_us']:.1f}", f"{r['median_iterations']:.0f}",
                   _converged(r)]
                  for r in g["nodes"]])
    md += _table(["shape", "tolerance", "worst error %", "|dL|/L vs 1e-10 reference",
                  "median update us", "converged"],
                 [[r["shape"], f"{r['tolerance']:g}", f"{r['worst_abs_error_pct']:.4f}",
                   f"{r['length_vs_reference']:.1e}", f"{r['median_update_us']:.1f}",
                   _converged(r)]
                  for r in g["tolerance"]])
    md += ["Wrap margin: `wrap: band` (the default) rests the line about one influence "
           "outside the geometry; `wrap: surface` puts the band inside it, so the error "
           "should not grow with the influence.", ""]
    md += _table(["shape", "wrap", "influence m", "worst error %", "median update us",
                  "converged"],
                 [[r["shape"], r["wrap"], f"{r['influence_m']:g}",
                   f"{r['worst_abs_error_pct']:.4f}", f"{r['median_update_us']:.1f}",
                   _converged(r)]
                  for r in g["influence"]])
    for name in ("geodesic_nodes.png", "geodesic_tolerance.png", "geodesic_influence.png"):
        md += [f"![{plots[name]}]({name})", ""]

    md += ["## Against OpenSim and MuJoCo", ""]
    osim = pe["opensim"]
    if not osim["installed"]:
        md += ["OpenSim: not installed (`pip install opensim==4.6`); not measured.", ""]
    elif "sweeps" not in osim:
        md += ["OpenSim: installed, but no model was given (`--osim MODEL.osim`); "
               "not measured.", ""]
    else:
        rws = []
        for c, s in osim["sweeps"].items():
            for m, e in s["worst_length_error_mm"].items():
                rws.append([c, m, f"{e:+.2f}", f"{s['worst_moment_arm_error_mm'][m]:+.2f}"])
        md += [f"OpenSim model {osim['model']} imported with the defaults, against OpenSim "
               "itself, measured in this run:", ""]
        md += _table(["sweep", "muscle", "worst length error mm", "worst moment-arm error mm"],
                     rws)
        md += _cost_table("OpenSim", "opensim", osim["sweeps"])
    mj = pe["mujoco"]
    if not mj["installed"]:
        md += ["MuJoCo: not installed (`pip install mujoco myo-sim`); not measured.", ""]
    elif "error" in mj:
        md += [f"MuJoCo: the MyoArm comparison failed ({mj['error']}); not measured.", ""]
    elif "sweeps" not in mj:
        md += ["MuJoCo: installed, but not myo-sim, whose MyoArm the bundled scene is "
               "compared with (`pip install myo-sim`); not measured.", ""]
    else:
        rws = []
        for c, s in mj["sweeps"].items():
            for m, e in s["worst_length_error_mm"].items():
                rws.append([c, f"{m} ({mj['muscles'][m]})", f"{e:+.2f}",
                            f"{s['worst_moment_arm_error_mm'][m]:+.2f}",
                            f"{s['worst_length_error_girdle_frozen_mm'][m]:+.2f}",
                            f"{s['worst_moment_arm_error_girdle_frozen_mm'][m]:+.2f}"])
        md += [f"MuJoCo's MyoArm ({mj['model']}) against the bundled scene's MyoArm muscles "
               "(`python -m muscle_ros.bench.myoarm_compare`), measured in this run; "
               "'girdle frozen': MyoArm with its shoulder girdle held at rest, since the "
               "scene's girdle is fixed (the fair comparison of the paths; the other "
               "columns include what the fixed girdle costs). doc/arm_scene.md says which "
               "muscles were rebuilt to MyoArm's paths (brachioradialis, deltoid_anterior, "
               "pectoralis_major) and which were not (deltoid_middle, deltoid_posterior):",
               ""]
        md += _table(["sweep", "muscle (MyoArm tendon)", "length mm", "moment arm mm",
                      "length mm, girdle frozen", "moment arm mm, girdle frozen"], rws)
        md += _cost_table("MuJoCo", "mujoco", mj["sweeps"])

    md += ["## Mesh resolution and contraction rule", ""]
    md += _table(["lod", "vertices", "MB a marker set", "update + encode ms", "surface max mm",
                  "surface p99 mm", "volume median %", "volume max %"],
                 [[f"{r['lod']:g}", r["vertices"], f"{r['bytes'] / 1e6:.2f}",
                   f"{r['update_encode_ms']:.2f}", f"{r['max_mm']:.2f}", f"{r['p99_mm']:.2f}",
                   f"{r['volume_median_pct']:.2f}", f"{r['volume_max_pct']:.2f}"]
                  for r in f["lod"]])
    md += ["![lod](lod.png)", ""]
    md += [f"Contraction rules (default `{f['rules']['default']}`), worst |V/V0 - 1| over "
           "the volume table's postures and the scene's muscles:", ""]
    md += _table(["rule", "worst volume error %", "median update with meshes ms"],
                 [[r["rule"], f"{r['worst_volume_error_pct']:.2f}",
                   f"{r['median_update_ms']:.3f}"] for r in f["rules"]["rules"]])
    md += ["![rules](rules.png)", ""]

    md += ["## Dynamic time step", "",
           f"{ts['postures']} postures of the smooth motion at {ts['rate_hz']:g} Hz in the "
           f"dynamic mode; error = worst distance of any node from the run at "
           f"{ts['reference_time_step']:g} s.", ""]
    md += _table(["time step s", "worst node error mm", "median node error mm",
                  "median update ms"],
                 [[f"{r['time_step']:g}", f"{r['worst_node_error_mm']:.4f}",
                   f"{r['median_node_error_mm']:.4f}",
                   f"{r['median_update_ms']:.3f}"] for r in ts["steps"]])
    worst = {}
    for r in ts["steps"]:
        by = r["worst_node_error_by_muscle_mm"]
        m = max(by, key=by.get)
        second = max(v for k, v in by.items() if k != m) if len(by) > 1 else 0.0
        worst[r["time_step"]] = (m, by[m], second)
    md += ["Worst muscle per step (the next worst muscle after it): " + "; ".join(
        f"{dt:g} s: {m} {v:.2f} mm (next {s2:.2f} mm)" for dt, (m, v, s2) in worst.items())
        + ".", ""]
    md += ["![time step](time_step.png)", ""]

    md += ["## Cost per stage and baselines", ""]
    md += _table(["what", "ms per posture"],
                 [["action lines (scene)", f"{sc['action_lines_ms']:.3f}"],
                  ["meshes (scene, update with meshes minus lines)", f"{sc['meshes_ms']:.3f}"],
                  [f"marker encoding, numpy ({sc['marker_points']} points)",
                   f"{sc['marker_codec_ms']:.3f}"],
                  ["baseline: rclpy Marker objects + serialize_message",
                   f"{sc['marker_rclpy_ms']:.3f}"],
                  [f"synthetic arm frames + deform volume ({arm['vertices']} vertices)",
                   f"{arm['frames+deform_volume_ms']:.3f}"],
                  ["baseline: linear blend skinning, sparse", f"{arm['LBS_sparse_ms']:.3f}"],
                  ["baseline: linear blend skinning, einsum", f"{arm['LBS_einsum_ms']:.3f}"]])
    md += ["![stages](stages.png)", ""]
    md += ["## Scaling", "",
           f"Action lines: fitted slope {st['node_slope']:.2f} of log cost against log nodes "
           f"({st['muscle_scaling'][0]['muscles']} to {st['muscle_scaling'][-1]['muscles']} "
           f"muscles). Mesh deformation: slope {st['vertex_slope']['deform_volume_ms']:.2f} "
           f"against vertices (LBS sparse {st['vertex_slope']['lbs_sparse_ms']:.2f}), "
           f"{st['vertex_scaling'][0]['vertices']} to {st['vertex_scaling'][-1]['vertices']} "
           "vertices.", ""]
    md += _table(["muscles", "nodes", "median update us"],
                 [[r["muscles"], r["nodes"], f"{r['median_update_us']:.1f}"]
                  for r in st["muscle_scaling"]])
    md += _table(["vertices", "deform volume ms", "LBS sparse ms", "ratio"],
                 [[r["vertices"], f"{r['deform_volume_ms']:.3f}", f"{r['lbs_sparse_ms']:.3f}",
                   f"{r['deform_volume_ms'] / r['lbs_sparse_ms']:.2f}"]
                  for r in st["vertex_scaling"]])
    md += ["![scaling](scaling.png)", ""]
    return "\n".join(md)


def write_report(out_dir: str, scene_path: str, quick: bool = False,
                 osim_model: str | None = None, out=print,
                 command: str = "muscle-ros bench --report DIR") -> dict:
    """Measure everything, write ``report.md``, ``report.json``, the PNGs and
    ``bench.log`` into ``out_dir`` (created); return the figures."""
    from ..scene import Scene
    from .machine import machine
    os.makedirs(out_dir, exist_ok=True)
    start = time.perf_counter()
    log_path = os.path.join(out_dir, "bench.log")
    with open(log_path, "w", encoding="utf-8") as fh:
        def log(line=""):
            fh.write(str(line) + "\n")
            fh.flush()

        def section(name):
            out(f"report: {name} ({time.perf_counter() - start:.0f} s)")
            log(f"\n== {name}")
        log(f"machine: {machine()}")
        scene = Scene.from_file(scene_path)
        postures = synthetic.smooth_motion(scene, 20 if quick else 200, seed=0)
        f = {"machine": machine(), "quick": bool(quick), "scene": os.path.basename(scene_path),
             "command": command,
             "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
        section("geodesics")
        f["geodesic"] = geodesic_figures(quick, log)
        section("peers")
        f["peers"] = peer_figures(osim_model, quick, log)
        section("lod")
        f["lod"] = lod_figures(scene_path, quick, log)
        section("contraction rules")
        f["rules"] = rule_figures(scene, postures[:10] if quick else postures[:60], log)
        section("dynamic time step")
        f["time_step"] = time_step_figures(
            scene, postures[:8] if quick else postures[:60], log,
            steps=(1e-2, Options().time_step) if quick else TIME_STEPS,
            reference=5e-4 if quick else REFERENCE_TIME_STEP)
        section("stages, baselines and scaling")
        f["stages"] = stage_figures(scene_path, scene, postures, quick, log)
        f["seconds"] = time.perf_counter() - start
    f = _clean(f)
    plots = _plots(f, out_dir)
    f["plots"] = sorted(plots)
    with open(os.path.join(out_dir, "report.json"), "w", encoding="utf-8") as fh:
        json.dump(f, fh, indent=1)
    with open(os.path.join(out_dir, "report.md"), "w", encoding="utf-8") as fh:
        fh.write(_markdown(f, plots))
    out(f"report: wrote {out_dir}/report.md, report.json and {len(plots)} plots in "
        f"{f['seconds']:.0f} s")
    return f
