"""``muscle-ros demo``: the node on the bundled arm, driven by a built-in motion.

What it is for: seeing the node work without RViz. One process runs three
nodes in one context:

* a **motion publisher**: a smooth arm motion at 100 Hz on ``joint_states``
  (joint names from the scene; the motion per joint is chosen by name:
  ``elbow*`` flexes and extends, ``*pronation*``/``*supination*``/``forearm*``
  twists, ``shoulder*abduction*`` raises the arm sideways, any other joint a
  gentle sine);
* the **muscle node** (:class:`~muscle_ros.ros.node.MuscleNode`);
* a **recorder**: every topic the node publishes (and the input) goes to a
  rosbag2 MCAP file (:mod:`muscle_ros.io.mcap_bag`: profile ``ros2``, schemas
  ``ros2msg``, each channel's ``offered_qos_profiles``, the ``rosbag2``
  metadata record), messages the CDR bytes as received (raw subscriptions, no
  re-encoding); Foxglove opens it and ``ros2 bag play`` restores its QoS.

While it runs, a per-muscle elongation table is redrawn about twice a second;
at the end it writes ``demo.mcap`` and ``muscle_lengths.png`` (length of each
muscle over time) to ``out_dir`` and returns summary figures. It stops after
``duration`` seconds or on Ctrl-C.

    muscle-ros demo --duration 10 --out out
    python -m muscle_ros.ros.demo --help
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
import threading
import time

import numpy as np

__all__ = ["run_demo", "demo_motion", "ros2_msgdef", "add_arguments", "demo_main", "main"]

MOTION_RATE_HZ = 100.0
TABLE_PERIOD_SEC = 0.5


# ----------------------------------------------------------------------------
# The motion (pure numpy)
# ----------------------------------------------------------------------------
def _clip(q, lo, hi):
    lo = -math.inf if lo is None else lo
    hi = math.inf if hi is None else hi
    return min(max(q, lo), hi)


def demo_motion(joint_names, limits=None, prismatic=()):
    """A smooth arm motion: returns ``f(t) -> (len(joint_names),) float`` (rad or m).

    Per joint, by name (case-insensitive): ``elbow*`` flexes 0 -> 1.8 rad and back
    (4 s period); ``*pronation*``, ``*supination*``, ``forearm*`` twist +-0.8 rad
    (3 s); ``shoulder*abduction*`` raises 0 -> 0.8 rad (6 s); any other joint
    follows a gentle sine (0.15 rad, or 0.02 m for the joints named in
    ``prismatic``) with its own phase (5 s). Every motion starts at 0 at t = 0.
    Values are clipped to ``limits`` ({name: (lower, upper)}, None where none).
    """
    limits = limits or {}
    prismatic = set(prismatic)
    fns = []
    for i, name in enumerate(joint_names):
        n = name.lower()
        if name in prismatic:
            fns.append(lambda t, p=0.7 * i: 0.02 * (math.sin(2 * math.pi * t / 5.0 + p)
                                                    - math.sin(p)))
        elif n.startswith("elbow"):
            fns.append(lambda t: 0.9 * (1.0 - math.cos(2 * math.pi * t / 4.0)))
        elif "pronation" in n or "supination" in n or n.startswith("forearm"):
            fns.append(lambda t: 0.8 * math.sin(2 * math.pi * t / 3.0))
        elif re.match(r"shoulder.*abduction", n):
            fns.append(lambda t: 0.4 * (1.0 - math.cos(2 * math.pi * t / 6.0)))
        else:
            phase = 0.7 * i
            fns.append(lambda t, p=phase: 0.15 * (math.sin(2 * math.pi * t / 5.0 + p)
                                                  - math.sin(p)))
    lims = [limits.get(n, (None, None)) for n in joint_names]

    def at(t: float) -> np.ndarray:
        return np.array([_clip(f(t), lo, hi) for f, (lo, hi) in zip(fns, lims)])
    return at


# ----------------------------------------------------------------------------
# MCAP schemas: the ros2msg text of a type with its dependencies
# ----------------------------------------------------------------------------
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
               "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}
_SEP = "=" * 80


def _share_dirs():
    dirs = [os.path.join(p, "share") for p in os.environ.get("AMENT_PREFIX_PATH", "").split(
        os.pathsep) if p]
    dirs.append(os.path.join(sys.prefix, "share"))
    return dirs


def _msg_text(pkg: str, name: str) -> str | None:
    for d in _share_dirs():
        path = os.path.join(d, pkg, "msg", name + ".msg")
        if os.path.isfile(path):
            with open(path, encoding="utf-8") as fh:
                return fh.read()
    return None


_IDL_TO_MSG = {"boolean": "bool", "octet": "byte", "double": "float64", "float": "float32",
               "long": "int32", "unsigned long": "uint32"}


def _msg_text_from_introspection(pkg: str, name: str) -> str:
    """A .msg text built from the generated Python class (fields only)."""
    import importlib
    cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
    lines = []
    for field, idl in cls.get_fields_and_field_types().items():
        suffix = ""
        m = re.fullmatch(r"sequence<(.+?)(?:, (\d+))?>", idl)
        if m:
            idl, suffix = m.group(1), f"[<={m.group(2)}]" if m.group(2) else "[]"
        m = re.fullmatch(r"(.+)\[(\d+)\]", idl)
        if m:
            idl, suffix = m.group(1), f"[{m.group(2)}]"
        m = re.fullmatch(r"(w?string)<(\d+)>", idl)
        if m:
            idl = f"{m.group(1)}<={m.group(2)}"
        lines.append(f"{_IDL_TO_MSG.get(idl, idl)}{suffix} {field}")
    return "\n".join(lines) + "\n"


def _dependencies(pkg: str, text: str) -> list[str]:
    deps = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
            continue                                   # a constant
        t = re.sub(r"\[.*\]$", "", parts[0])
        t = re.sub(r"<=\d+$", "", t)
        if t in _PRIMITIVES:
            continue
        if t == "Header":
            t = "std_msgs/Header"
        elif "/" not in t:
            t = f"{pkg}/{t}"
        t = t.replace("/msg/", "/")
        if t not in deps:
            deps.append(t)
    return deps


def ros2_msgdef(type_name: str, introspection: bool = False) -> str:
    """The ``ros2msg`` schema text of ``pkg/msg/Type`` (or ``pkg/Type``): the type's
    definition, then each dependency after a ``====`` line and ``MSG: pkg/Type``,
    as rosbag2 writes it. Reads the installed ``.msg`` files (``share/<pkg>/msg``
    of the venv or of ``AMENT_PREFIX_PATH``); falls back to the Python classes'
    introspection (fields, no constants) where a file is missing."""
    pkg, _, name = type_name.replace("/msg/", "/").partition("/")

    def text_of(p, n):
        t = None if introspection else _msg_text(p, n)
        return t if t is not None else _msg_text_from_introspection(p, n)
    root = text_of(pkg, name)
    out, seen, queue = [root], set(), [(pkg, root)]
    while queue:
        p, text = queue.pop(0)
        for dep in _dependencies(p, text):
            if dep in seen:
                continue
            seen.add(dep)
            dp, dn = dep.split("/")
            dtext = text_of(dp, dn)
            out.append(f"{_SEP}\nMSG: {dep}\n{dtext}")
            queue.append((dp, dtext))
    return "\n".join(out)


class McapRecorder:
    """Raw CDR messages from subscriptions -> a rosbag2 MCAP file, through the
    package's one bag writer (:class:`muscle_ros.io.mcap_bag.BagWriter`: channel
    metadata with ``offered_qos_profiles``, the ``rosbag2`` metadata record, so
    ``ros2 bag play`` restores the QoS; written under a temporary name and moved
    in place by :meth:`close`). Schemas are the installed ``.msg`` texts
    (:func:`ros2_msgdef`). ``count``: topic -> messages written."""

    def __init__(self, path: str):
        from ..io.mcap_bag import BagWriter
        self._bag = BagWriter(path, overwrite=True)

    @property
    def count(self) -> dict:
        return {t: n for t, n in self._bag.count.items() if n}

    def channel(self, topic: str, type_name: str, offered_qos=None) -> None:
        """Declare ``topic``; ``offered_qos``: the QoS its publisher offers (a
        ``rosbags.interfaces.Qos``; default reliable, volatile, depth 10)."""
        from ..io.mcap_bag import QOS_RELIABLE
        self._bag.add_topic(topic, type_name, offered_qos or QOS_RELIABLE,
                            msgdef=ros2_msgdef(type_name))

    def write(self, topic: str, data: bytes, t_ns: int) -> None:
        self._bag.write(topic, t_ns, data)

    def close(self) -> None:
        self._bag.close()

    def abort(self) -> None:
        self._bag.abort()


# ----------------------------------------------------------------------------
# The demo
# ----------------------------------------------------------------------------
def _table(rows: dict, elapsed: float, updates: int) -> str:
    lines = [f"muscle_ros demo  t = {elapsed:5.1f} s   {updates} updates",
             f"{'muscle':<22}{'length mm':>10}{'x rest':>8}{'elong min':>10}{'elong max':>10}"
             f"  level"]
    for name, r in rows.items():
        lines.append(f"{name:<22}{1000 * r['length']:>10.1f}{r['ratio']:>8.3f}"
                     f"{r['emin']:>10.3f}{r['emax']:>10.3f}  {r['level']}")
    return "\n".join(lines)


def _plot(series: dict, path: str, title: str) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(8, 4.5), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for name, (t, length) in series.items():
        ax.plot(t, 1000.0 * np.asarray(length), label=name)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("action-line length (mm)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if series:
        ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    fig.savefig(path)


def run_demo(duration: float = 10.0, out_dir: str = "out", scene_path: str | None = None,
             rate: float = MOTION_RATE_HZ, max_marker_rate: float = 30.0,
             record_marker_rate: float = 2.0, domain_id: int | None = None,
             live: bool | None = None, stream=None) -> dict:
    """Run the node on ``scene_path`` (default: the bundled arm scene) with the demo
    motion for ``duration`` s (Ctrl-C stops it early); write ``demo.mcap`` and
    ``muscle_lengths.png`` into ``out_dir``.

    rate : motion publication rate (Hz). max_marker_rate : the node's parameter.
    record_marker_rate : Markers written to the MCAP per muscle per second (the
        diagnostics, the input and the last latched array are all written).
    domain_id : ROS domain (default: ``ROS_DOMAIN_ID`` or 0).
    live : redraw the table ~2 Hz (default: when ``stream`` is a terminal); the
        final table is printed in any case.

    Returns a dict: ``duration``, ``published`` (joint states sent), ``updates``,
    ``update_rate`` (Hz), ``marker_batches``, ``mesh_updates``, ``recorded``
    (messages per topic), ``length_ratio_range`` ({muscle: (min, max)}),
    ``warn_fraction`` ({muscle: share of updates at WARN}), ``mcap``, ``plot``,
    ``mcap_bytes``.
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import (DurabilityPolicy, QoSProfile, ReliabilityPolicy,
                           qos_profile_sensor_data)
    from rclpy.serialization import deserialize_message
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import Marker, MarkerArray

    from ..io.bundled import bundled_scene_path
    from .node import ARRAY_DEPTH, DIAGNOSTICS_DEPTH, MARKER_DEPTH, MuscleNode

    stream = stream or sys.stdout
    live = stream.isatty() if live is None else live
    scene_path = scene_path or bundled_scene_path()
    os.makedirs(out_dir, exist_ok=True)
    mcap_path = os.path.join(out_dir, "demo.mcap")
    png_path = os.path.join(out_dir, "muscle_lengths.png")

    stream.write(f"loading {os.path.basename(scene_path)} (a first run also compiles the "
                 "numerical kernels once, cached afterwards)\n")
    stream.flush()
    from .middleware import use_bundled_profile
    use_bundled_profile()                # our Fast DDS profile unless the user set one
    ctx = Context()
    init_kw = {} if domain_id is None else {"domain_id": int(domain_id)}
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO, **init_kw)
    rec = McapRecorder(mcap_path)
    nodes, executor, thread = [], None, None
    series, rows, warn, upd = {}, {}, {}, [0]
    last_array = [None]
    try:
        muscle = MuscleNode(context=ctx, parameter_overrides=[
            Parameter("scene_file", value=os.fspath(scene_path)),
            Parameter("max_marker_rate", value=float(max_marker_rate)),
            Parameter("strain_colors", value=True)])
        nodes.append(muscle)
        scene = muscle.scene
        # one full update before the clock starts: on a first run it compiles the
        # numerical kernels (tens of seconds on 2 cores), which would otherwise eat the
        # demo's window; then back to rest
        scene.update(scene.joint_positions(), meshes=True)
        scene.reset()
        names = scene.joint_names
        limits = {j.name: (j.lower, j.upper) for j in scene.model.spec.skeleton.joints}
        motion = demo_motion(names, {k: (None if not math.isfinite(lo) else lo,
                                         None if not math.isfinite(hi) else hi)
                                     for k, (lo, hi) in limits.items()},
                             prismatic=[j.name for j in scene.model.spec.skeleton.joints
                                        if j.type == "prismatic"])

        mover = rclpy.create_node("demo_motion", context=ctx)
        nodes.append(mover)
        pub = mover.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
        t_start = [None]
        sent = [0]

        def tick():
            now = mover.get_clock().now()
            if t_start[0] is None:
                t_start[0] = now.nanoseconds
            t = (now.nanoseconds - t_start[0]) * 1e-9
            msg = JointState()
            msg.header.stamp = now.to_msg()
            msg.name = names
            msg.position = motion(t).tolist()
            pub.publish(msg)
            sent[0] += 1
        mover.create_timer(1.0 / rate, tick)

        recorder = rclpy.create_node("demo_recorder", context=ctx)
        nodes.append(recorder)
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        topics = [("/joint_states", JointState, "sensor_msgs/msg/JointState",
                   qos_profile_sensor_data),
                  ("/muscle_markers", Marker, "visualization_msgs/msg/Marker", reliable),
                  ("/muscle_markers_array", MarkerArray, "visualization_msgs/msg/MarkerArray",
                   latched),
                  ("/muscle_diagnostics", DiagnosticArray, "diagnostic_msgs/msg/DiagnosticArray",
                   reliable),
                  ("/diagnostics", DiagnosticArray, "diagnostic_msgs/msg/DiagnosticArray",
                   reliable)]
        from ..io.mcap_bag import qos as bag_qos
        offered = {"/joint_states": bag_qos(reliable=False, depth=5),       # sensor data
                   "/muscle_markers": bag_qos(depth=MARKER_DEPTH),
                   "/muscle_markers_array": bag_qos(transient_local=True, depth=ARRAY_DEPTH),
                   "/muscle_diagnostics": bag_qos(depth=DIAGNOSTICS_DEPTH),
                   "/diagnostics": bag_qos(depth=DIAGNOSTICS_DEPTH)}
        for topic, _, type_name, _ in topics:
            rec.channel(topic, type_name, offered[topic])
        marker_next = {}
        marker_period = 1.0 / record_marker_rate if record_marker_rate > 0 else 0.0

        def on(topic):
            def cb(data):
                now = time.time_ns()
                if topic == "/muscle_markers":
                    ns = _marker_ns(data)
                    if now < marker_next.get(ns, 0):
                        return
                    marker_next[ns] = now + int(marker_period * 1e9)
                elif topic == "/muscle_markers_array":
                    last_array[0] = (data, now)      # latched: keep the last, write at the end
                    return
                rec.write(topic, data, now)
                if topic == "/muscle_diagnostics":
                    _collect(deserialize_message(data, DiagnosticArray), muscle.get_name(),
                             series, rows, warn)
                    upd[0] += 1
            return cb
        for topic, msg_type, _, qos in topics:
            recorder.create_subscription(msg_type, topic, on(topic), qos, raw=True)

        executor = SingleThreadedExecutor(context=ctx)
        for n in nodes:
            executor.add_node(n)
        thread = threading.Thread(target=executor.spin, name="demo-spin", daemon=True)
        thread.start()

        t0 = time.monotonic()
        next_table = t0
        try:
            while True:
                elapsed = time.monotonic() - t0
                if elapsed >= duration:
                    break
                if live and time.monotonic() >= next_table:
                    stream.write("\x1b[H\x1b[2J" + _table(dict(rows), elapsed, upd[0]) + "\n")
                    stream.flush()
                    next_table += TABLE_PERIOD_SEC
                time.sleep(0.02)
        except KeyboardInterrupt:
            stream.write("\ninterrupted\n")
        elapsed = time.monotonic() - t0
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=5.0)
        if thread is not None:
            thread.join(timeout=10.0)
        if last_array[0] is not None:
            rec.write("/muscle_markers_array", *last_array[0])
        rec.close()
        stats = nodes[0].stats if nodes else None
        for n in nodes:
            n.destroy_node()
        ctx.try_shutdown()

    stream.write(_table(dict(rows), elapsed, upd[0]) + "\n")
    _plot({k: (np.asarray(t) - (series_t0(series)), v) for k, (t, v) in series.items()},
          png_path, f"muscle lengths, {os.path.basename(os.fspath(scene_path))}")
    summary = {
        "duration": elapsed,
        "published": sent[0],
        "updates": stats.updates if stats else 0,
        "update_rate": (stats.updates / elapsed) if stats and elapsed > 0 else 0.0,
        "marker_batches": stats.marker_batches if stats else 0,
        "mesh_updates": stats.mesh_updates if stats else 0,
        "recorded": dict(rec.count),
        "length_ratio_range": {k: (float(min(r["ratios"])), float(max(r["ratios"])))
                               for k, r in rows.items()},
        "warn_fraction": {k: warn.get(k, 0) / max(len(r["ratios"]), 1) for k, r in rows.items()},
        "mcap": mcap_path,
        "plot": png_path,
        "mcap_bytes": os.path.getsize(mcap_path),
    }
    stream.write(f"wrote {mcap_path} ({summary['mcap_bytes'] / 1e6:.1f} MB, "
                 f"{sum(rec.count.values())} messages) and {png_path}; "
                 f"{summary['updates']} updates ({summary['update_rate']:.0f}/s), "
                 f"{summary['marker_batches']} marker batches\n")
    stream.flush()
    return summary


def series_t0(series: dict) -> float:
    starts = [t[0] for t, _ in series.values() if len(t)]
    return min(starts) if starts else 0.0


def _marker_ns(data: bytes) -> str:
    """The ``ns`` of a serialized Marker (after the stamp and frame_id strings)."""
    import struct
    n = struct.unpack_from("<I", data, 12)[0]       # frame_id length, at body offset 8
    at = 16 + n
    at += (-(at - 4)) % 4
    m = struct.unpack_from("<I", data, at)[0]
    return bytes(data[at + 4:at + 3 + m]).decode("utf-8", "replace")


def _collect(arr, node_name: str, series: dict, rows: dict, warn: dict) -> None:
    t = arr.header.stamp.sec + arr.header.stamp.nanosec * 1e-9
    prefix = node_name + ": "
    for st in arr.status:
        name = st.name[len(prefix):] if st.name.startswith(prefix) else st.name
        kv = {v.key: v.value for v in st.values}
        try:
            length = float(kv["length"])
            ratio = float(kv["length_ratio"])
            emin, emax = float(kv["elongation_min"]), float(kv["elongation_max"])
        except (KeyError, ValueError):
            continue
        ts, ls = series.setdefault(name, ([], []))
        ts.append(t)
        ls.append(length)
        level = {b"\x00": "OK", b"\x01": "WARN", b"\x02": "ERROR"}.get(st.level, "?")
        r = rows.setdefault(name, {"ratios": []})
        r.update(length=length, ratio=ratio, emin=emin, emax=emax, level=level)
        r["ratios"].append(ratio)
        if level == "WARN":
            warn[name] = warn.get(name, 0) + 1


# ----------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    """The demo's options, for ``muscle-ros demo`` and ``python -m muscle_ros.ros.demo``."""
    p.add_argument("scene", nargs="?", default=None,
                   help="scene YAML file (default: the bundled arm scene)")
    p.add_argument("--duration", type=float, default=10.0,
                   help="seconds to run (default 10; Ctrl-C stops earlier)")
    p.add_argument("--out", default="out", help="folder for demo.mcap and muscle_lengths.png")
    p.add_argument("--rate", type=float, default=MOTION_RATE_HZ,
                   help="joint_states rate of the demo motion (Hz, default 100)")
    p.add_argument("--max-marker-rate", type=float, default=30.0,
                   help="the node's max_marker_rate (Hz, default 30)")
    p.add_argument("--record-marker-rate", type=float, default=2.0,
                   help="Markers per muscle per second written to the MCAP (default 2)")
    p.add_argument("--no-live", action="store_true", help="no live table, only the final one")


def demo_main(args) -> int:
    """Run the demo from parsed ``args`` (see :func:`add_arguments`)."""
    from ..model.errors import SceneError
    try:
        run_demo(duration=args.duration, out_dir=args.out, scene_path=args.scene,
                 rate=args.rate, max_marker_rate=args.max_marker_rate,
                 record_marker_rate=args.record_marker_rate,
                 live=False if args.no_live else None)
    except (SceneError, FileNotFoundError) as exc:
        print(f"muscle-ros demo: {exc}", file=sys.stderr)
        return 1
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="muscle-ros demo", description=__doc__.split("\n\n")[0])
    add_arguments(p)
    return demo_main(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
