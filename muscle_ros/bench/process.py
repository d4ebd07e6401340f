"""Stage ``process``: offline throughput of ``muscle-ros process`` against the live node.

What it is for: the figure of the offline path (bag in, rosbag2 MCAP and per-frame
meshes out, no ROS graph) and its ratio to the live node's rate measured in the
same run. A bag of the demo motion at 100 Hz is written to a temporary folder,
then processed twice: with ``--export-meshes`` (meshes computed and written as
PLY for every message, markers at the default 10 Hz of bag time) and without
(meshes only for the marker sets). The live node, with a marker subscriber
(meshes and Markers for every update, as ``process --export-meshes`` has meshes
for every message), is measured in the same run: its
sustained rate when it is given the postures at once (:func:`live_node_rate`).

    muscle-ros bench [SCENE] --stage process

Prints the figures; asserts nothing.
"""
from __future__ import annotations

import math
import os
import random
import tempfile
import threading
import time

import numpy as np

__all__ = ["run"]


def _motion_bag(scene, path, n: int) -> None:
    from ..io.mcap_bag import write_joint_states
    from ..ros.demo import demo_motion
    joints = scene.model.spec.skeleton.joints
    limits = {j.name: (j.lower if math.isfinite(j.lower) else None,
                       j.upper if math.isfinite(j.upper) else None) for j in joints}
    motion = demo_motion(scene.joint_names, limits,
                         prismatic=[j.name for j in joints if j.type == "prismatic"])
    q = np.array([motion(0.01 * i) for i in range(n)])
    stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 10_000_000
    write_joint_states(path, stamps, scene.joint_names, q)


def live_node_rate(scene_path: str, n: int) -> float:
    """Updates per second of wall time of a :class:`~muscle_ros.ros.node.MuscleNode`
    given ``n`` distinct postures at once, with a marker subscriber (so it builds
    meshes and publishes Markers on every update, ``max_marker_rate`` 0), in this
    process on an isolated domain. The stream is reliable with queues deeper than
    ``n`` on both sides, so the node takes every posture; the figure is its
    sustained rate. (The ``node`` stage's closed loop waits for every Marker of a
    posture, which on a loaded machine can wait for ever for one held back.)"""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from diagnostic_msgs.msg import DiagnosticArray
    from visualization_msgs.msg import Marker

    from ..ros.demo import demo_motion
    from ..ros.middleware import use_bundled_profile
    from ..ros.node import MuscleNode
    from .node import stop_spinning

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    use_bundled_profile()
    ctx = Context()
    rclpy.init(context=ctx, domain_id=random.randint(1, 200),
               signal_handler_options=SignalHandlerOptions.NO)
    deep = QoSProfile(depth=max(1000, 2 * n), reliability=ReliabilityPolicy.RELIABLE)
    node = MuscleNode(context=ctx, parameter_overrides=[
        Parameter("scene_file", value=os.fspath(scene_path)),
        Parameter("diagnostics_rate", value=0.0),
        # every message run, in order, with its markers: the sustained rate, not what
        # latest-wins would skip of a burst given at once, nor the marker-rate cap
        Parameter("max_lag", value=10.0),
        Parameter("max_marker_rate", value=0.0),
        Parameter("qos_overrides./joint_states.subscription.reliability", value="reliable"),
        Parameter("qos_overrides./joint_states.subscription.depth", value=deep.depth)])
    probe = rclpy.create_node("bench_process_probe", context=ctx)
    probe.create_subscription(Marker, "muscle_markers", lambda m: None, deep, raw=True)
    probe.create_subscription(DiagnosticArray, "muscle_diagnostics", lambda m: None, deep,
                              raw=True)
    pub = probe.create_publisher(JointState, "joint_states", deep)
    executors = [SingleThreadedExecutor(context=ctx) for _ in range(2)]
    executors[0].add_node(node)
    executors[1].add_node(probe)
    threads = [threading.Thread(target=e.spin, daemon=True) for e in executors]
    for th in threads:
        th.start()
    names = node.scene.joint_names
    motion = demo_motion(names)

    def send(i0, count):
        for i in range(i0, i0 + count):
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = 1000 + i // 100, (i % 100) * 10_000_000
            m.name = names
            m.position = motion(0.01 * i).tolist()
            pub.publish(m)

    def wait_updates(count, timeout):
        end = time.monotonic() + timeout
        while node.stats.updates < count:
            if time.monotonic() > end:
                raise RuntimeError(f"the node made {node.stats.updates} of {count} updates "
                                   f"in {timeout:.0f} s")
            time.sleep(0.002)
    try:
        end = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 or node.count_subscribers("muscle_markers") == 0:
            if time.monotonic() > end:
                raise RuntimeError("the node and the probe never matched")
            time.sleep(0.01)
        warm = 20
        send(0, warm)
        wait_updates(warm, 120.0)
        t0 = time.perf_counter()
        send(warm, n)
        wait_updates(warm + n, 600.0)
        return n / (time.perf_counter() - t0)
    finally:
        stop_spinning(executors, threads, (node, probe), ctx)


def run(scene_path: str, quick: bool = False, out=print) -> dict:
    """Print the stage's figures through ``out``; return them."""
    from ..process import process_bag
    from ..scene import Scene
    n = 200 if quick else 1500
    res = {"messages": n}
    with tempfile.TemporaryDirectory(prefix="muscle_ros_bench_") as tmp:
        bag = os.path.join(tmp, "motion.mcap")
        _motion_bag(Scene.from_file(scene_path), bag, n)
        # a short first run: kernels loaded, caches warm
        warm = os.path.join(tmp, "warm.mcap")
        _motion_bag(Scene.from_file(scene_path), warm, 20)
        process_bag(warm, os.path.join(tmp, "w.mcap"), scene_path, progress=False,
                    export_meshes=os.path.join(tmp, "w_meshes"))
        st = process_bag(bag, os.path.join(tmp, "meshes.mcap"), scene_path, progress=False,
                         export_meshes=os.path.join(tmp, "meshes"))
        res["meshes_rate"] = st.rate
        res["meshes_cpu_rate"] = st.cpu_rate
        res["mesh_files"] = st.mesh_files
        res["meshes_bytes"] = sum(os.path.getsize(os.path.join(d, f))
                                  for d, _, fs in os.walk(os.path.join(tmp, "meshes"))
                                  for f in fs)
        st2 = process_bag(bag, os.path.join(tmp, "plain.mcap"), scene_path, progress=False)
        res["plain_rate"] = st2.rate
        res["plain_cpu_rate"] = st2.cpu_rate
        res["mcap_bytes"] = st2.out_bytes
    live = live_node_rate(scene_path, 60 if quick else 300)
    res["node_rate"] = live
    out(f"\noffline processing (muscle-ros process), {n} JointState messages of the demo "
        f"motion at 100 Hz, against the live node in the same run:")
    out(f"  process --export-meshes: {res['meshes_rate']:7.0f} messages/s "
        f"({res['meshes_cpu_rate']:.0f} per s of CPU; {res['mesh_files']} PLY files, "
        f"{res['meshes_bytes'] / 1e6:.0f} MB; markers at 10 Hz of bag time)")
    out(f"  process, no mesh export: {res['plain_rate']:7.0f} messages/s "
        f"({res['plain_cpu_rate']:.0f} per s of CPU)")
    out(f"  live node, a marker subscriber (meshes and markers every update): "
        f"{res['node_rate']:.0f} updates/s")
    out(f"  ratio process --export-meshes / live node: "
        f"{res['meshes_rate'] / res['node_rate']:.2f}")
    return res
