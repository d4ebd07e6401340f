"""Stage ``node``: end-to-end cost of the node, JointState received -> every Marker and
diagnostics out.

What it is for: the figure a user of the node sees, measured inside one
process on an isolated domain. A driver node publishes JointState and a probe
receives the node's outputs raw (no deserialisation on the probe side); the
node and the probe spin in separate executor threads.

Two measurements per configuration:

* **closed loop**: publish one posture, wait until its diagnostics and one
  Marker per muscle (same stamp) have arrived, repeat; gives the latency
  distribution (median, 99th percentile) and the serialized update rate.
* **flood**: publish postures at twice the closed-loop rate for a few
  seconds (the subscription is best effort, depth 5, so what the node cannot
  take is dropped); gives the sustained update rate of the node.

Configurations: with a marker subscriber (meshes and Markers built and
published) and without (action lines and diagnostics only).

    muscle-ros bench [SCENE] --stage node

Prints the ROS set-up and the figures; asserts nothing.
"""
from __future__ import annotations

import os
import platform
import random
import sys
import threading
import time

import numpy as np

from ..ros.marker_codec import header_stamp

__all__ = ["run_node_bench", "ros_description", "CompletionProbe", "run"]


def ros_description() -> str:
    """The ROS side of the machine label: OS kernel, rclpy version, RMW: one line."""
    try:
        from importlib.metadata import version
        rclpy_v = version("ros-jazzy-rclpy")
    except Exception:                               # noqa: BLE001 - colcon install
        rclpy_v = "?"
    try:
        from rclpy.utilities import get_rmw_implementation_identifier
        rmw = get_rmw_implementation_identifier()
    except Exception:                               # noqa: BLE001
        rmw = os.environ.get("RMW_IMPLEMENTATION", "?")
    return f"{platform.system()} {platform.release()}, rclpy {rclpy_v}, {rmw}"


class CompletionProbe:
    """Subscribes raw to the node's outputs and tells when the outputs of one input
    stamp are all in: every muscle's Marker (if ``markers``) and the diagnostics."""

    def __init__(self, probe_node, n_muscles: int, markers: bool):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from visualization_msgs.msg import Marker
        self.n_muscles, self.markers = n_muscles, markers
        self.lock = threading.Condition()
        self.pending = {}     # stamp -> [markers seen, diagnostics seen]
        self.done = {}        # stamp -> perf_counter_ns when complete
        self.counts = {"diag": 0, "markers": 0}
        reliable = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
        if markers:
            probe_node.create_subscription(Marker, "muscle_markers", self._on_marker, reliable,
                                           raw=True)
        probe_node.create_subscription(DiagnosticArray, "muscle_diagnostics", self._on_diag,
                                       reliable, raw=True)

    def expect(self, stamp) -> None:
        with self.lock:
            self.pending[stamp] = [0, False]

    def wait(self, stamp, timeout: float) -> bool:
        with self.lock:
            return self.lock.wait_for(lambda: stamp in self.done, timeout=timeout)

    def _complete(self, stamp):
        got = self.pending.get(stamp)
        if got and got[1] and (got[0] >= self.n_muscles or not self.markers):
            self.done[stamp] = time.perf_counter_ns()
            self.lock.notify_all()

    def _on_marker(self, data):
        stamp = header_stamp(data)
        with self.lock:
            self.counts["markers"] += 1
            if stamp in self.pending:
                self.pending[stamp][0] += 1
                self._complete(stamp)

    def _on_diag(self, data):
        stamp = header_stamp(data)
        with self.lock:
            self.counts["diag"] += 1
            if stamp in self.pending:
                self.pending[stamp][1] = True
                self._complete(stamp)


def stop_spinning(executors, threads, nodes, ctx) -> None:
    """Tear down an in-process ROS setup: shut the executors down, join the threads
    that spun them, destroy the nodes and shut the context down (in that order, so no
    callback runs on a destroyed node)."""
    for e in executors:
        e.shutdown(timeout_sec=5.0)
    for th in threads:
        th.join(timeout=10.0)
    for n in nodes:
        n.destroy_node()
    ctx.try_shutdown()


def _measure(scene_file, scene_yaml, markers: bool, updates: int, warmup: int,
             flood_sec: float, domain_id: int) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    from ..ros.demo import demo_motion
    from ..ros.node import MuscleNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    overrides = [Parameter("diagnostics_rate", value=0.0)]
    if scene_yaml:
        overrides.append(Parameter("scene_yaml", value=scene_yaml))
    if scene_file:
        overrides.append(Parameter("scene_file", value=os.fspath(scene_file)))
    node = MuscleNode(context=ctx, parameter_overrides=overrides)
    probe = rclpy.create_node("bench_probe", context=ctx)
    names = node.scene.joint_names
    n_muscles = len(node.scene.muscle_names)
    motion = demo_motion(names)
    pub = probe.create_publisher(JointState, "joint_states", qos_profile_sensor_data)

    watch = CompletionProbe(probe, n_muscles, markers)

    ex_node, ex_probe = SingleThreadedExecutor(context=ctx), SingleThreadedExecutor(context=ctx)
    ex_node.add_node(node)
    ex_probe.add_node(probe)
    threads = [threading.Thread(target=e.spin, daemon=True) for e in (ex_node, ex_probe)]
    for th in threads:
        th.start()
    out = {"markers": markers, "muscles": n_muscles, "joints": len(names)}
    try:
        deadline = time.monotonic() + 20.0
        while pub.get_subscription_count() == 0 or (
                markers and node.count_subscribers("muscle_markers") == 0):
            if time.monotonic() > deadline:
                raise RuntimeError("the node and the probe never matched")
            time.sleep(0.01)

        def msg_at(i, retry=0):
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = 1000 + i, 0
            m.name = names
            q = motion(0.01 * i)
            # never an identical posture (the node does not recompute one), a resend
            # included: its posture moves by another 1e-12 rad
            q[0] += 1e-9 * i + 1e-12 * retry
            m.position = q.tolist()
            return m

        lat = []
        total = warmup + updates
        t_begin = None
        for i in range(total):
            msg = msg_at(i)
            stamp = (1000 + i, 0)
            watch.expect(stamp)
            if i == warmup:
                t_begin = time.perf_counter_ns()
            t0 = time.perf_counter_ns()
            pub.publish(msg)
            ok = watch.wait(stamp, 2.0)
            retry, give_up = 0, time.monotonic() + 60.0
            while not ok:                 # best effort: a message lost in discovery
                if time.monotonic() > give_up:
                    raise RuntimeError(f"update {i}: no complete answer within 60 s of "
                                       f"resending")
                retry += 1
                pub.publish(msg_at(i, retry))
                ok = watch.wait(stamp, 2.0)
            if i >= warmup:
                lat.append((watch.done[stamp] - t0) * 1e-6)
        t_end = time.perf_counter_ns()
        lat = np.array(lat)
        out.update(closed_loop_rate=updates / ((t_end - t_begin) * 1e-9),
                   latency_median_ms=float(np.median(lat)),
                   latency_p99_ms=float(np.percentile(lat, 99)),
                   latency_max_ms=float(lat.max()))

        # flood: twice the closed-loop rate for flood_sec, paced (an unpaced loop in
        # this process would take the GIL from the node it measures)
        rate = 2.0 * out["closed_loop_rate"]
        u0, s0 = node.stats.updates, node.stats.skipped
        sent = 0
        t0 = time.monotonic()
        base = total + 10
        while time.monotonic() - t0 < flood_sec:
            pub.publish(msg_at(base + sent))
            sent += 1
            wait = t0 + sent / rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        elapsed = time.monotonic() - t0
        time.sleep(0.5)
        out.update(flood_sent=sent, flood_sent_rate=sent / elapsed,
                   flood_update_rate=(node.stats.updates - u0) / elapsed,
                   flood_skipped=node.stats.skipped - s0)
    finally:
        stop_spinning((ex_node, ex_probe), threads, (node, probe), ctx)
    return out


def run_node_bench(scene_file: str | None = None, scene_yaml: str | None = None,
                   updates: int = 500, warmup: int = 50, flood_sec: float = 3.0,
                   domain_id: int | None = None, stream=None) -> list[dict]:
    """Measure and print both configurations; returns their figure dicts."""
    stream = stream or sys.stdout
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    if domain_id is None:
        domain_id = random.randint(1, 200)
    if not scene_file and not scene_yaml:
        from ..io.bundled import bundled_scene_path
        scene_file = bundled_scene_path()
    label = os.path.basename(scene_file) if scene_file and not scene_yaml else "scene_yaml"
    stream.write(f"ros: {ros_description()}\n")
    stream.write(f"scene: {label}; {updates} closed-loop updates after {warmup} warm-up, "
                 f"{flood_sec:.0f} s flood\n")
    results = []
    for markers in (True, False):
        r = _measure(scene_file, scene_yaml, markers, updates, warmup, flood_sec, domain_id)
        results.append(r)
        what = "markers + diagnostics" if markers else "diagnostics only    "
        stream.write(
            f"  {what}: {r['muscles']} muscles, closed loop {r['closed_loop_rate']:7.0f} "
            f"updates/s, latency median {r['latency_median_ms']:.2f} ms, "
            f"p99 {r['latency_p99_ms']:.2f} ms (max {r['latency_max_ms']:.1f}); "
            f"flood: {r['flood_update_rate']:.0f} updates/s processed of "
            f"{r['flood_sent_rate']:.0f}/s sent, {r['flood_skipped']} skipped (latest wins)\n")
    stream.flush()
    return results


def run(scene_path: str, quick: bool = False, out=print) -> list[dict]:
    """Print the stage's figures through ``out`` (indented); return them."""
    import io
    buf = io.StringIO()
    res = run_node_bench(scene_path, updates=60 if quick else 500, warmup=10 if quick else 50,
                         flood_sec=1.0 if quick else 3.0, stream=buf)
    out("\nend to end, node and probe in one process (JointState in -> all Markers and "
        "diagnostics out):")
    for line in buf.getvalue().splitlines():
        out("  " + line)
    return res
