"""Stage ``two-process``: end to end with the node in its own process.

The ``node`` stage (:mod:`.node`) runs node and probe in one process, where they share the GIL;
this runs ``muscle_node`` as a child process (as in a deployment, where RViz or
a recorder is another process) and measures, from this process, JointState
published -> the diagnostics and every muscle's Marker received by a subscriber
with the reliability and durability of RViz's Marker display (reliable, volatile)
and keep last 100. (RViz's own depth, 5, is less than the ten Markers of one
update of the arm scene: a subscriber that takes them slower than they arrive
loses some in its own queue, whatever the transport; ``--marker-depth 5``
measures that.)

* **open loop** at a fixed input rate (10, 100, 1000 Hz): the share of inputs
  the node processed (their diagnostics arrived), the share that produced a
  complete marker set, the latency of the complete sets from the publication
  (median, 99th percentile, max), the longest gap between two complete sets,
  marker sets and bytes per second, the node's CPU;
* **closed loop**: the next posture is sent when the outputs of the last one
  are in (markers + diagnostics, and diagnostics only): updates/s, latency,
  the longest gap, and the postures that timed out.

Each configuration runs with the node on its shipped default Fast DDS profile
(``config/fastdds_profile.xml``, ``profile on``) and on Fast DDS's defaults
(``MUSCLE_ROS_DDS_PROFILE=off``, ``profile off``). This process (publisher and
subscriber, the "RViz" side) keeps whatever profile its own environment names:
none by default, like an RViz started without the variable.

    muscle-ros bench [SCENE] --stage two-process
    python -m muscle_ros.bench.two_process [SCENE] [--profile on|off|both] [--quick]

Prints; asserts nothing.
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import struct
import subprocess
import sys
import threading
import time

import numpy as np

#: RViz's default QoS of a Marker display: reliable, volatile, keep last 5
RVIZ_MARKER_DEPTH = 5
#: the default depth here: deep enough that no Marker of a set is overwritten in the
#: subscriber (what is measured is the transport, not the subscriber keeping up)
MARKER_DEPTH = 100


def _stamp_of(data: bytes) -> tuple[int, int]:
    return struct.unpack_from("<iI", data, 4)


def _node_env(profile: str) -> dict:
    """The child's environment: ``on`` = the node's default (the bundled profile),
    ``off`` = Fast DDS's defaults."""
    from ..ros.middleware import FASTDDS_ENV_VARS, PROFILE_ENV
    env = dict(os.environ)
    for var in FASTDDS_ENV_VARS:
        env.pop(var, None)
    env.pop(PROFILE_ENV, None)
    if profile == "off":
        env[PROFILE_ENV] = "off"
    elif os.path.isfile(profile):             # another profile file, for experiments
        env[PROFILE_ENV] = os.path.abspath(profile)
    elif profile != "on":
        raise ValueError(f"profile must be 'on', 'off' or a file, not {profile!r}")
    return env


def _cpu_seconds(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


class _Outputs:
    """Raw subscriptions to the node's outputs; per input stamp: when its diagnostics
    arrived, how many Markers, and when the set was complete."""

    def __init__(self, node, n_muscles: int, marker_depth: int = MARKER_DEPTH):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        self.node, self.n = node, n_muscles
        self.lock = threading.Condition()
        self.diag, self.count, self.complete = {}, {}, {}
        self.marker_bytes = 0
        self._marker_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=marker_depth,
                                      reliability=ReliabilityPolicy.RELIABLE,
                                      durability=DurabilityPolicy.VOLATILE)
        self._markers = None
        node.create_subscription(DiagnosticArray, "muscle_diagnostics", self._on_diag,
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
                                 raw=True)

    def subscribe_markers(self, on: bool) -> None:
        from visualization_msgs.msg import Marker
        if on and self._markers is None:
            self._markers = self.node.create_subscription(Marker, "muscle_markers",
                                                          self._on_marker, self._marker_qos,
                                                          raw=True)
        elif not on and self._markers is not None:
            self.node.destroy_subscription(self._markers)
            self._markers = None

    def _done(self, stamp, markers: bool) -> bool:
        return stamp in self.diag and (not markers or stamp in self.complete)

    def wait(self, stamp, markers: bool, timeout: float) -> bool:
        with self.lock:
            return self.lock.wait_for(lambda: self._done(stamp, markers), timeout=timeout)

    def _on_marker(self, data):
        t = time.perf_counter_ns()
        stamp = _stamp_of(data)
        with self.lock:
            self.marker_bytes += len(data)
            c = self.count[stamp] = self.count.get(stamp, 0) + 1
            if c == self.n:
                self.complete[stamp] = t
                self.lock.notify_all()

    def _on_diag(self, data):
        t = time.perf_counter_ns()
        with self.lock:
            self.diag.setdefault(_stamp_of(data), t)
            self.lock.notify_all()


class Session:
    """The node as a child process (``profile`` on or off), and in this process a
    JointState publisher and the output subscriptions, on a domain of their own."""

    def __init__(self, scene_file: str, profile: str = "on", domain_id: int | None = None,
                 marker_depth: int = MARKER_DEPTH, params=()):
        self.domain_id = domain_id or random.randint(100, 200)
        os.environ["ROS_DOMAIN_ID"] = str(self.domain_id)
        # two processes must discover each other: LOCALHOST unless SUBNET (or the system
        # default) was asked for; OFF (a test's in-process setting) would isolate them
        if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF") in ("OFF", ""):
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import JointState

        from ..ros.demo import demo_motion
        from ..scene import Scene

        self.profile = profile
        scene_file = os.path.abspath(scene_file)
        cmd = [sys.executable, "-m", "muscle_ros.ros.node", "--ros-args",
               "-p", f"scene_file:={scene_file}", "-p", "diagnostics_rate:=0.0"]
        for p in params:
            cmd += ["-p", p]
        env = _node_env(profile)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        self.child = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL)
        scene = Scene.from_file(scene_file)
        self.names, self.n_muscles = scene.joint_names, len(scene.muscle_names)
        self.motion = demo_motion(self.names)
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=self.domain_id)
        self.probe = rclpy.create_node("two_process_probe", context=self.ctx)
        self.pub = self.probe.create_publisher(JointState, "joint_states",
                                               qos_profile_sensor_data)
        self.out = _Outputs(self.probe, self.n_muscles, marker_depth)
        self._msg_type = JointState
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.probe)
        self.spin = threading.Thread(target=self.ex.spin, daemon=True)
        self.spin.start()
        self.k = 0                           # inputs sent so far
        self.t_msg = 1000.0                  # the last input's stamp (only increases)
        deadline = time.monotonic() + 60.0
        while self.pub.get_subscription_count() == 0:
            if time.monotonic() > deadline or self.child.poll() is not None:
                self.close()
                raise RuntimeError("the node process and the probe never matched")
            time.sleep(0.05)

    # -- inputs ----------------------------------------------------------------------
    def _send(self, dt: float):
        """Publish the next posture, stamped ``dt`` after the last; its stamp and the
        publication time (perf_counter_ns)."""
        self.k += 1
        self.t_msg += dt
        msg = self._msg_type()
        sec = int(self.t_msg)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, int(round((self.t_msg - sec) * 1e9))
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        msg.name = self.names
        q = self.motion(self.t_msg - 1000.0)
        q[0] += 1e-9 * (self.k % 1000)       # never an identical posture
        msg.position = q.tolist()
        t0 = time.perf_counter_ns()
        self.pub.publish(msg)
        return stamp, t0

    def markers(self, on: bool) -> None:
        """Subscribe to the Markers (the node then builds them) or not; wait until
        the node's marker publisher has matched, and a little more for the node to
        see it."""
        self.out.subscribe_markers(on)
        deadline = time.monotonic() + 30.0
        while on and self.probe.count_publishers("muscle_markers") == 0:
            if time.monotonic() > deadline:
                raise RuntimeError("the node's marker publisher never matched")
            time.sleep(0.05)
        time.sleep(2.0)

    def settle(self, markers: bool, n: int = 10) -> None:
        """A few closed-loop updates (kernels warm, connections up)."""
        for _ in range(n):
            stamp, _ = self._send(0.01)
            self.out.wait(stamp, markers, 10.0)

    # -- measurements ----------------------------------------------------------------
    def open_loop(self, rate: float, duration: float, markers: bool = True,
                  drain: float = 3.0) -> dict:
        dt = 1.0 / rate
        sent = []
        cpu0 = _cpu_seconds(self.child.pid)
        bytes0 = self.out.marker_bytes
        t_start = time.perf_counter()
        n = int(round(rate * duration))
        for i in range(n):
            wait = t_start + i * dt - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            sent.append(self._send(dt))
        t_sent = time.perf_counter()
        # drain: until every input is accounted for, or `drain` s without news
        last, last_count = time.monotonic(), -1
        while time.monotonic() - last < drain:
            with self.out.lock:
                c = sum(1 for s, _ in sent if self.out._done(s, markers))
            if c == len(sent):
                break
            if c != last_count:
                last, last_count = time.monotonic(), c
            time.sleep(0.05)
        cpu1 = _cpu_seconds(self.child.pid)
        elapsed = t_sent - t_start
        with self.out.lock:
            diag = {s for s, _ in sent if s in self.out.diag}
            done = [(t0, self.out.complete[s]) for s, t0 in sent
                    if markers and s in self.out.complete and s in diag]
            nbytes = self.out.marker_bytes - bytes0
        r = {"mode": f"open {rate:g} Hz", "markers": markers, "profile": self.profile,
             "sent": n, "processed": len(diag) / n, "node_cpu": None,
             "bytes_per_s": nbytes / elapsed}
        if cpu0 is not None and cpu1 is not None:
            r["node_cpu"] = (cpu1 - cpu0) / (time.perf_counter() - t_start)
        if markers:
            r["complete"] = len(done) / n
            r["sets_per_s"] = len(done) / elapsed
            lat = np.array([(t1 - t0) * 1e-6 for t0, t1 in done])
            arrivals = np.sort([t1 for _, t1 in done]) * 1e-6
            first_pub = sent[0][1] * 1e-6
            if len(done):
                gaps = np.diff(np.concatenate([[first_pub], arrivals]))
                r.update(median_ms=float(np.median(lat)), p99_ms=float(np.percentile(lat, 99)),
                         max_ms=float(lat.max()), longest_gap_ms=float(gaps.max()),
                         late_100ms=int(np.sum(lat > 100.0)))
            else:
                r.update(median_ms=float("nan"), p99_ms=float("nan"), max_ms=float("nan"),
                         longest_gap_ms=elapsed * 1e3, late_100ms=0)
        else:
            lat = np.array([(self.out.diag[s] - t0) * 1e-6 for s, t0 in sent if s in diag])
            if len(lat):
                r.update(median_ms=float(np.median(lat)), p99_ms=float(np.percentile(lat, 99)),
                         max_ms=float(lat.max()))
        return r

    def closed_loop(self, markers: bool, updates: int | None = None,
                    duration: float | None = None, warmup: int = 30,
                    timeout: float = 5.0) -> dict:
        """``updates`` postures, or as many as ``duration`` s allow, one at a time."""
        for _ in range(warmup):
            stamp, _ = self._send(0.01)
            self.out.wait(stamp, markers, timeout)
        lat, lost, no_diag = [], 0, 0
        cpu0 = _cpu_seconds(self.child.pid)
        bytes0 = self.out.marker_bytes
        t_begin = time.perf_counter()
        last_done = t_begin
        gap = 0.0
        i = 0
        while (updates is not None and i < updates) or (
                updates is None and time.perf_counter() - t_begin < duration):
            i += 1
            stamp, t0 = self._send(0.01)
            if not self.out.wait(stamp, markers, timeout):
                lost += 1
                with self.out.lock:
                    no_diag += stamp not in self.out.diag
                continue
            with self.out.lock:
                t1 = max(self.out.diag[stamp], self.out.complete.get(stamp, 0))
            lat.append((t1 - t0) * 1e-6)
            gap = max(gap, t1 * 1e-9 - last_done)
            last_done = t1 * 1e-9
        t_end = time.perf_counter()
        cpu1 = _cpu_seconds(self.child.pid)
        lat = np.array(lat) if lat else np.array([float("nan")])
        r = {"mode": "closed loop", "markers": markers, "profile": self.profile, "sent": i,
             "rate": (i - lost) / (t_end - t_begin), "median_ms": float(np.median(lat)),
             "p99_ms": float(np.percentile(lat, 99)), "max_ms": float(np.max(lat)),
             "longest_gap_ms": max(gap, t_end - last_done) * 1e3, "lost": lost,
             "lost_no_diagnostics": no_diag,
             "bytes_per_s": (self.out.marker_bytes - bytes0) / (t_end - t_begin),
             "node_cpu": None if cpu0 is None or cpu1 is None else
             (cpu1 - cpu0) / (t_end - t_begin)}
        return r

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=5.0)
        self.spin.join(timeout=10.0)
        self.probe.destroy_node()
        self.ctx.try_shutdown()
        if self.child.poll() is None:
            self.child.send_signal(signal.SIGINT)
        try:
            self.child.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            self.child.kill()
            self.child.wait()


def measure(scene_file: str, markers: bool, updates: int = 300, warmup: int = 30,
            domain_id: int | None = None, timeout: float = 5.0, profile: str = "on") -> dict:
    """One closed-loop configuration; returns its figures (rate in updates/s, latencies
    in ms, ``lost`` = postures whose outputs did not all arrive within ``timeout``)."""
    s = Session(scene_file, profile, domain_id)
    try:
        s.markers(markers)
        r = s.closed_loop(markers, updates=updates, warmup=warmup, timeout=timeout)
        r["muscles"] = s.n_muscles
        return r
    finally:
        s.close()


def run_profile(scene_path: str, profile: str, quick: bool = False,
                rates=(10.0, 100.0, 1000.0), closed_sec: float | None = None,
                marker_depth: int = MARKER_DEPTH) -> list[dict]:
    """Every measurement of the stage with one node process on ``profile``."""
    open_sec = 3.0 if quick else 10.0
    closed_sec = closed_sec or (10.0 if quick else 60.0)
    res = []
    s = Session(scene_path, profile, marker_depth=marker_depth)
    try:
        s.markers(True)
        s.settle(True)
        for rate in rates:
            dur = min(open_sec, 5.0) if rate >= 1000 else open_sec
            res.append(s.open_loop(rate, dur, markers=True))
        res.append(s.closed_loop(True, duration=closed_sec))
        s.markers(False)
        s.settle(False)
        res.append(s.closed_loop(False, updates=100 if quick else 1000))
        for r in res:
            r["muscles"] = s.n_muscles
    finally:
        s.close()
    return res


def _line(r: dict) -> str:
    what = "markers + diagnostics" if r["markers"] else "diagnostics only"
    cpu = "" if r.get("node_cpu") is None else f", node CPU {100 * r['node_cpu']:.0f} %"
    mb = f", {r['bytes_per_s'] / 1e6:.1f} MB/s" if r["markers"] else ""
    if r["mode"] == "closed loop":
        return (f"  profile {r['profile']:3} {r['mode']:12} {what}: {r['rate']:.0f} updates/s, "
                f"latency median {r['median_ms']:.1f} ms, p99 {r['p99_ms']:.1f} ms "
                f"(max {r['max_ms']:.0f}), longest gap {r['longest_gap_ms']:.0f} ms, "
                f"{r['lost']} of {r['sent']} timed out{mb}{cpu}")
    head = (f"  profile {r['profile']:3} {r['mode']:12} {what}: processed "
            f"{100 * r['processed']:.1f} % of {r['sent']}")
    if not r["markers"]:
        return head + cpu
    return (head + f", complete marker sets {100 * r['complete']:.1f} % "
            f"({r['sets_per_s']:.0f}/s), latency median {r['median_ms']:.1f} ms, "
            f"p99 {r['p99_ms']:.1f} ms (max {r['max_ms']:.0f}), longest gap "
            f"{r['longest_gap_ms']:.0f} ms, {r['late_100ms']} later than 100 ms{mb}{cpu}")


def run(scene_path: str, quick: bool = False, out=print, profiles=("on", "off"),
        marker_depth: int = MARKER_DEPTH) -> list[dict]:
    """Print the stage's figures through ``out``; return them."""
    from .node import ros_description
    out(f"\nend to end, node in its own process (ros: {ros_description()}; Marker "
        f"subscriber reliable, volatile, keep last {marker_depth}):")
    res = []
    for profile in profiles:
        for r in run_profile(scene_path, profile, quick, marker_depth=marker_depth):
            res.append(r)
            out(_line(r))
    return res


def main(argv=None) -> int:
    from ..io.bundled import bundled_scene_path
    p = argparse.ArgumentParser(prog="python -m muscle_ros.bench.two_process",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("scene", nargs="?", default=None)
    p.add_argument("--profile", choices=("on", "off", "both"), default="both",
                   help="the node on its bundled Fast DDS profile, on Fast DDS's defaults, "
                        "or both (default)")
    p.add_argument("--marker-depth", type=int, default=MARKER_DEPTH,
                   help=f"keep-last depth of the Marker subscriber (RViz: {RVIZ_MARKER_DEPTH})")
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    profiles = ("on", "off") if args.profile == "both" else (args.profile,)
    run(args.scene or bundled_scene_path(), args.quick, profiles=profiles,
        marker_depth=args.marker_depth)
    return 0


if __name__ == "__main__":
    sys.exit(main())
