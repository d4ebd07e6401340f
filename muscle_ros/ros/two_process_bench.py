"""End to end with the node in its own process: ``python -m muscle_ros.ros.two_process_bench``.

:mod:`.node_bench` runs node and probe in one process, where they share the GIL;
this runs ``muscle_node`` as a child process (as in a deployment, where RViz or
a recorder is another process) and measures, from a probe in this process,
JointState published -> all Markers (optionally) and the diagnostics received:
closed-loop updates/s and latency median / 99th percentile. Prints; asserts nothing.
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import threading
import time

import numpy as np


def measure(scene_file: str, markers: bool, updates: int = 300, warmup: int = 30,
            domain_id: int | None = None, timeout: float = 5.0) -> dict:
    """One configuration; returns its figures (rate in updates/s, latencies in ms)."""
    domain_id = domain_id or random.randint(100, 200)
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from ..scene import Scene
    from .demo import demo_motion
    from .node_bench import CompletionProbe

    scene_file = os.path.abspath(scene_file)
    child = subprocess.Popen([sys.executable, "-m", "muscle_ros.ros.node", "--ros-args",
                              "-p", f"scene_file:={scene_file}", "-p", "diagnostics_rate:=0.0"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    scene = Scene.from_file(scene_file)
    names, n_muscles = scene.joint_names, len(scene.muscle_names)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    probe = rclpy.create_node("two_process_probe", context=ctx)
    pub = probe.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
    watch = CompletionProbe(probe, n_muscles, markers)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(probe)
    spin = threading.Thread(target=ex.spin, daemon=True)
    spin.start()
    out = {"markers": markers, "muscles": n_muscles}
    try:
        deadline = time.monotonic() + 60.0
        while pub.get_subscription_count() == 0 or (
                markers and probe.count_publishers("muscle_markers") == 0):
            if time.monotonic() > deadline:
                raise RuntimeError("the node process and the probe never matched")
            time.sleep(0.05)
        time.sleep(2.0)                      # the node sees the probe's subscriptions too
        motion = demo_motion(names)
        lat, lost, t_begin = [], 0, None
        for i in range(warmup + updates):
            msg = JointState()
            msg.header.stamp.sec = 1000 + i
            msg.name = names
            q = motion(0.01 * i)
            q[0] += 1e-9 * i                  # never an identical posture
            msg.position = q.tolist()
            stamp = (1000 + i, 0)
            watch.expect(stamp)
            if i == warmup:
                t_begin = time.perf_counter()
            t0 = time.perf_counter_ns()
            pub.publish(msg)
            ok = watch.wait(stamp, timeout)
            if not ok:
                lost += 1
                continue
            if i >= warmup:
                lat.append((watch.done[stamp] - t0) * 1e-6)
        t_end = time.perf_counter()
        lat = np.array(lat)
        out.update(rate=len(lat) / (t_end - t_begin), median_ms=float(np.median(lat)),
                   p99_ms=float(np.percentile(lat, 99)), max_ms=float(lat.max()), lost=lost)
    finally:
        ex.shutdown(timeout_sec=5.0)
        spin.join(timeout=10.0)
        probe.destroy_node()
        ctx.try_shutdown()
        child.send_signal(signal.SIGINT)
        try:
            child.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            child.kill()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m muscle_ros.ros.two_process_bench",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("scene", nargs="?", default=None, help="scene (default: the bundled arm)")
    p.add_argument("--updates", type=int, default=300)
    args = p.parse_args(argv)
    from ..bench import machine
    from ..io.bundled import bundled_scene_path
    scene = args.scene or bundled_scene_path()
    print(f"machine: {machine()}")
    for markers in (True, False):
        r = measure(scene, markers, updates=args.updates)
        what = "markers + diagnostics" if markers else "diagnostics only"
        print(f"  {what}, node in its own process: {r['muscles']} muscles, closed loop "
              f"{r['rate']:.0f} updates/s, latency median {r['median_ms']:.2f} ms, p99 "
              f"{r['p99_ms']:.2f} ms (max {r['max_ms']:.0f}), {r['lost']} timed out")
    return 0


if __name__ == "__main__":
    sys.exit(main())
