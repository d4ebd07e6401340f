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
import subprocess
import sys
import threading
import time

import numpy as np

from ..ros.marker_codec import header_stamp

#: RViz's default QoS of a Marker display: reliable, volatile, keep last 5
RVIZ_MARKER_DEPTH = 5
#: the default depth here: deep enough that no Marker of a set is overwritten in the
#: subscriber (what is measured is the transport, not the subscriber keeping up)
MARKER_DEPTH = 100


#: Rate of the node's /diagnostics aggregate during a run: its counters (received,
#: skipped, updates) are read from it
AGGREGATE_HZ = 2.0


def _counter_deltas(c0: dict, c1: dict) -> dict:
    """What the node counted between two aggregates: messages received, skipped
    (latest wins) and updates run; None where an aggregate was missing."""
    out = {}
    for key in ("received", "skipped", "updates", "markers_unchanged"):
        try:
            out[f"node_{key}"] = int(c1[key]) - int(c0[key])
        except (KeyError, ValueError):
            out[f"node_{key}"] = None
    return out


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
        self._stream = None
        self.counters, self.counters_seq = {}, 0     # the node's "model" status values
        node.create_subscription(DiagnosticArray, "muscle_diagnostics", self._on_diag,
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
                                 raw=True)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_aggregate,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    def _on_aggregate(self, msg):
        for st in msg.status:
            if st.name.endswith(": model"):
                with self.lock:
                    self.counters = {kv.key: kv.value for kv in st.values}
                    self.counters_seq += 1
                    self.lock.notify_all()

    def fresh_counters(self, timeout: float = 5.0) -> dict:
        """The node's counters from an aggregate that arrives after this call ({} if none)."""
        with self.lock:
            seq = self.counters_seq
            self.lock.wait_for(lambda: self.counters_seq > seq, timeout=timeout)
            return dict(self.counters) if self.counters_seq > seq else {}

    def subscribe_stream(self, on: bool) -> None:
        """The MarkerArray stream (``marker_array`` on): one message per marker update."""
        from visualization_msgs.msg import MarkerArray
        if on and self._stream is None:
            self._stream = self.node.create_subscription(MarkerArray, "muscle_markers_stream",
                                                         self._on_stream, self._marker_qos,
                                                         raw=True)
        elif not on and self._stream is not None:
            self.node.destroy_subscription(self._stream)
            self._stream = None

    def _on_stream(self, data):
        t = time.perf_counter_ns()
        from ..ros.marker_codec import decode_marker_array_stamps
        stamps = decode_marker_array_stamps(data)
        with self.lock:
            self.marker_bytes += len(data)
            for stamp in set(stamps):
                self.complete.setdefault(stamp, t)
            self.lock.notify_all()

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
        stamp = header_stamp(data)
        with self.lock:
            self.marker_bytes += len(data)
            c = self.count[stamp] = self.count.get(stamp, 0) + 1
            if c == self.n:
                self.complete[stamp] = t
                self.lock.notify_all()

    def _on_diag(self, data):
        t = time.perf_counter_ns()
        with self.lock:
            self.diag.setdefault(header_stamp(data), t)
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
               "-p", f"scene_file:={scene_file}", "-p", f"diagnostics_rate:={AGGREGATE_HZ}"]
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

    def markers(self, on: bool, array: bool = False) -> None:
        """Subscribe to the Markers (``array``: to the MarkerArray stream; the node then
        builds them) or not; wait until the node's publisher has matched, and a little
        more for the node to see it."""
        self.out.subscribe_markers(on and not array)
        self.out.subscribe_stream(on and array)
        topic = "muscle_markers_stream" if array else "muscle_markers"
        deadline = time.monotonic() + 30.0
        while on and self.probe.count_publishers(topic) == 0:
            if time.monotonic() > deadline:
                raise RuntimeError(f"the node's {topic} publisher never matched")
            time.sleep(0.05)
        time.sleep(2.0)

    def set_params(self, **values) -> None:
        """Set the node's parameters (its ``set_parameters`` service)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        client = self.probe.create_client(SetParameters, "/muscle_node/set_parameters")
        try:
            if not client.wait_for_service(timeout_sec=30.0):
                raise RuntimeError("the node's set_parameters service is not there")
            req = SetParameters.Request()
            req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
            future = client.call_async(req)
            end = time.monotonic() + 30.0
            while not future.done():
                if time.monotonic() > end:
                    raise RuntimeError("set_parameters did not answer")
                time.sleep(0.01)
            bad = [r.reason for r in future.result().results if not r.successful]
            if bad:
                raise RuntimeError(f"parameters {values} refused: {bad}")
        finally:
            self.probe.destroy_client(client)
        self.params = {**getattr(self, "params", {}), **values}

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
        c0 = self.out.fresh_counters()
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
        c1 = self.out.fresh_counters()
        with self.out.lock:
            diag = {s for s, _ in sent if s in self.out.diag}
            done = [(t0, self.out.complete[s]) for s, t0 in sent
                    if markers and s in self.out.complete and s in diag]
            nbytes = self.out.marker_bytes - bytes0
        r = {"mode": f"open {rate:g} Hz", "markers": markers, "profile": self.profile,
             "sent": n, "processed": len(diag) / n, "node_cpu": None,
             "bytes_per_s": nbytes / elapsed, "params": dict(getattr(self, "params", {}))}
        r.update(_counter_deltas(c0, c1))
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
             (cpu1 - cpu0) / (t_end - t_begin), "params": dict(getattr(self, "params", {}))}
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
    """Every measurement of the stage with one node process on ``profile``:

    * the shipped defaults (``max_marker_rate`` 30): open loop at ``rates``, with a
      marker subscriber, and at the fastest rate without one (diagnostics only);
    * markers on every update (``max_marker_rate`` 0): open loop at 100 Hz and the
      closed loop, as a Marker per muscle and as one MarkerArray per update
      (``marker_array``), the latter also with ``resend_tolerance`` 1 mm;
    * the closed loop without markers.
    """
    open_sec = 3.0 if quick else 10.0
    closed_sec = closed_sec or (10.0 if quick else 60.0)
    fast = max(rates)
    res = []

    def keep(r, config):
        r["config"] = config
        res.append(r)

    s = Session(scene_path, profile, marker_depth=marker_depth)
    try:
        s.markers(True)
        s.settle(True)
        for rate in rates:
            dur = min(open_sec, 5.0) if rate >= 1000 else open_sec
            keep(s.open_loop(rate, dur, markers=True), "defaults")
        s.set_params(max_marker_rate=0.0)
        keep(s.open_loop(100.0, open_sec, markers=True), "max_marker_rate 0")
        keep(s.closed_loop(True, duration=closed_sec), "max_marker_rate 0")
        s.set_params(marker_array=True)
        s.markers(True, array=True)
        s.settle(True)
        keep(s.open_loop(100.0, open_sec, markers=True), "max_marker_rate 0, marker_array")
        keep(s.closed_loop(True, duration=closed_sec), "max_marker_rate 0, marker_array")
        s.set_params(resend_tolerance=0.001)
        keep(s.open_loop(100.0, open_sec, markers=True),
             "max_marker_rate 0, marker_array, resend_tolerance 1 mm")
        s.set_params(marker_array=False, resend_tolerance=0.0, max_marker_rate=30.0)
        s.markers(False)
        s.settle(False)
        keep(s.open_loop(fast, min(open_sec, 5.0), markers=False), "defaults")
        keep(s.closed_loop(False, updates=100 if quick else 1000), "defaults")
        for r in res:
            r["muscles"] = s.n_muscles
    finally:
        s.close()
    return res


def _rss_kb(pid: int) -> int | None:
    """Resident set size of process ``pid`` (kB), from /proc; None where unreadable."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


#: Input rate of the soak (Hz): as fast as the node can take every message on this
#: 2-core machine (at 5 kHz its keep-last queue overflowed: 39 % of the messages taken)
SOAK_RATE = 2000.0


def soak(scene_path: str, messages: int = 1_000_000, rate: float = SOAK_RATE,
         profile: str = "on", out=print, samples: int = 20, markers: bool = True) -> dict:
    """The node's memory over ``messages`` JointState messages sent at ``rate`` (Hz of
    wall time, as fast as the machine allows when it cannot), with a marker subscriber
    (shipped defaults: markers at most 30 a second of message time; the messages are
    stamped 0.1 ms apart, so about one marker set per 333 messages) and diagnostics on
    every update (``markers`` False: no marker subscriber, diagnostics only). RSS is
    read from /proc ``samples`` times; the growth is the last
    reading minus the one after the first tenth of the messages (allocators and
    middleware buffers warm up there)."""
    s = Session(scene_path, profile)
    try:
        s.markers(markers)
        s.settle(markers)
        pid = s.child.pid
        c0 = s.out.fresh_counters()
        step = max(1, messages // samples)
        readings = [(0, _rss_kb(pid))]
        t0 = time.perf_counter()
        for i in range(messages):
            if i % 500 == 0:
                wait = t0 + i / rate - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                with s.out.lock:                 # this process keeps no record of them
                    s.out.diag.clear()
                    s.out.count.clear()
                    s.out.complete.clear()
            if i and i % step == 0:
                readings.append((i, _rss_kb(pid)))
            s._send(1e-4)
        elapsed = time.perf_counter() - t0
        time.sleep(2.0)
        readings.append((messages, _rss_kb(pid)))
        c1 = s.out.fresh_counters()
        alive = s.child.poll() is None
    finally:
        s.close()
    base = next((kb for i, kb in readings if i >= messages // 10 and kb is not None), None)
    end = readings[-1][1]
    r = {"messages": messages, "seconds": elapsed, "rate": messages / elapsed,
         "rss_kb": readings, "rss_start_kb": readings[0][1], "rss_base_kb": base,
         "rss_end_kb": end, "growth_kb": None if base is None or end is None else end - base,
         "max_kb": max((kb for _, kb in readings if kb is not None), default=None),
         "node_alive": alive, **_counter_deltas(c0, c1)}
    out(f"\nmemory soak, node in its own process (profile {profile}): {messages} JointState "
        f"in {elapsed:.0f} s ({r['rate']:.0f}/s), "
        f"{'marker subscriber' if markers else 'no marker subscriber'}, defaults")
    out(f"  node received {r['node_received']}, ran {r['node_updates']} updates, skipped "
        f"{r['node_skipped']}; still running: {alive}")
    out("  RSS (MB) after " + ", ".join(f"{i // 1000}k: {kb / 1024:.1f}" for i, kb in readings
                                        if kb is not None))
    if r["growth_kb"] is not None:
        out(f"  growth from {base / 1024:.1f} MB (after {messages // 10} messages) to the end: "
            f"{r['growth_kb'] / 1024:+.2f} MB (start {readings[0][1] / 1024:.1f} MB, max "
            f"{r['max_kb'] / 1024:.1f} MB)")
    return r


def _skips(r: dict) -> str:
    rec, skipped = r.get("node_received"), r.get("node_skipped")
    if rec is None or skipped is None:
        return ""
    share = f" ({100 * skipped / rec:.1f} %)" if rec else ""
    return f"; node received {rec}, skipped {skipped}{share}"


def _line(r: dict) -> str:
    what = "markers + diagnostics" if r["markers"] else "diagnostics only"
    if r.get("config"):
        what += f" [{r['config']}]"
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
        lat = (f", latency median {r['median_ms']:.1f} ms, p99 {r['p99_ms']:.1f} ms "
               f"(max {r['max_ms']:.0f})") if "median_ms" in r else ""
        return head + lat + _skips(r) + cpu
    return (head + f", complete marker sets {100 * r['complete']:.1f} % "
            f"({r['sets_per_s']:.0f}/s), latency median {r['median_ms']:.1f} ms, "
            f"p99 {r['p99_ms']:.1f} ms (max {r['max_ms']:.0f}), longest gap "
            f"{r['longest_gap_ms']:.0f} ms, {r['late_100ms']} later than 100 ms{mb}"
            f"{_skips(r)}{cpu}")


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
    p.add_argument("--soak", type=int, default=0, metavar="N",
                   help="instead: the memory soak over N messages")
    p.add_argument("--rate", type=float, default=SOAK_RATE,
                   help=f"input rate of the soak (Hz, default {SOAK_RATE:g})")
    p.add_argument("--no-markers", action="store_true",
                   help="the soak without a marker subscriber (diagnostics only)")
    args = p.parse_args(argv)
    if args.soak:
        soak(args.scene or bundled_scene_path(), args.soak, args.rate,
             markers=not args.no_markers)
        return 0
    profiles = ("on", "off") if args.profile == "both" else (args.profile,)
    run(args.scene or bundled_scene_path(), args.quick, profiles=profiles,
        marker_depth=args.marker_depth)
    return 0


if __name__ == "__main__":
    sys.exit(main())
