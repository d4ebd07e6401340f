"""A late subscriber gets the current scene only when it asks for transient-local durability.

Two processes, no launch: the node runs as its own process (on its shipped default
middleware profile) and this process publishes one JointState while nobody listens
to the markers. Then, late:

* a reliable, transient-local subscriber on ``muscle_markers_array`` receives the
  scene (DELETEALL, then every muscle's Marker, stamped with that JointState);
* a reliable, volatile subscriber created after the scene was sent receives
  nothing of the past, while a second transient-local one created with it
  receives the scene (which shows the array was there to be had).

Every wait polls a condition with a generous bound; no wall-clock assertion.
"""
from __future__ import annotations

import os
import random
import subprocess
import sys
import threading

import pytest

from conftest import TEST_SCENE, Recorder, to_stamp, wait_for

rclpy = pytest.importorskip("rclpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
START_TIMEOUT = 90.0           # s: a loaded machine may be slow to import and compile


class NodeProcess:
    def __init__(self, scene_path: str, env: dict):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "muscle_ros.ros.node", "--ros-args",
             "-p", f"scene_file:={scene_path}", "-p", "diagnostics_rate:=0.0"],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines = []
        self._reader = threading.Thread(target=lambda: self.lines.extend(self.proc.stdout),
                                        daemon=True)
        self._reader.start()

    def output(self) -> str:
        return "".join(self.lines)

    def stop(self) -> None:
        import signal
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._reader.join(timeout=5.0)


@pytest.fixture
def node_and_probe(tmp_path, monkeypatch):
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    domain_id = random.randint(1, 200)
    # LOCALHOST: the child and this process see each other, nothing beyond the machine
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    for var in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                "MUSCLE_ROS_DDS_PROFILE"):
        monkeypatch.delenv(var, raising=False)
    scene = tmp_path / "scene.yaml"
    scene.write_text(TEST_SCENE)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join([ROOT] + [p for p in os.environ.get(
                   "PYTHONPATH", "").split(os.pathsep) if p]))
    child = NodeProcess(str(scene), env)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    probe = rclpy.create_node("late_probe", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(probe)
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()
    try:
        yield child, probe
    finally:
        executor.shutdown(timeout_sec=5.0)
        spin.join(timeout=10.0)
        probe.destroy_node()
        ctx.try_shutdown()
        child.stop()
    assert not spin.is_alive()


def _array_stamps_and_namespaces(msg):
    return [((m.header.stamp.sec, m.header.stamp.nanosec), m.action, m.ns) for m in msg.markers]


def test_transient_local_late_subscriber_gets_the_scene_volatile_gets_no_past(node_and_probe):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import (DurabilityPolicy, QoSProfile, ReliabilityPolicy,
                           qos_profile_sensor_data)
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import Marker, MarkerArray

    child, probe = node_and_probe
    diags = Recorder()
    probe.create_subscription(DiagnosticArray, "muscle_diagnostics", diags,
                              QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    pub = probe.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
    assert wait_for(lambda: pub.get_subscription_count() > 0 or child.proc.poll() is not None,
                    START_TIMEOUT), "the node never subscribed to joint_states"
    assert child.proc.poll() is None, child.output()

    # one posture while nobody listens to the markers (best effort: repeat until its
    # diagnostics are back)
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = to_stamp(5.25)
    msg.name = ["elbow_flexion", "shoulder_abduction"]
    msg.position = [1.1, 0.3]
    stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
    seen = lambda: any((d.header.stamp.sec, d.header.stamp.nanosec) == stamp  # noqa: E731
                       for d in diags.snapshot())
    for _ in range(int(START_TIMEOUT / 0.5)):
        pub.publish(msg)
        if wait_for(seen, timeout=0.5):
            break
    assert seen(), f"no diagnostics for {stamp}\n{child.output()}"

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    volatile = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)

    # a late transient-local subscriber: the scene of that posture
    first = Recorder()
    probe.create_subscription(MarkerArray, "muscle_markers_array", first, latched)
    assert wait_for(lambda: len(first) > 0, START_TIMEOUT), "no scene for a late subscriber"
    items = _array_stamps_and_namespaces(first.snapshot()[0])
    assert items[0][1] == Marker.DELETEALL
    assert [ns for _, _, ns in items[1:]] == ["biceps", "triceps", "slider"]
    assert all(s == stamp and a == Marker.ADD for s, a, _ in items[1:])

    # later still, the stream idle: volatile gets nothing of the past, transient local does
    past = Recorder()
    again = Recorder()
    sub_volatile = probe.create_subscription(MarkerArray, "muscle_markers_array", past,
                                             volatile)
    probe.create_subscription(MarkerArray, "muscle_markers_array", again, latched)
    assert wait_for(lambda: sub_volatile.get_publisher_count() > 0, START_TIMEOUT)
    assert wait_for(lambda: len(again) > 0, START_TIMEOUT), "the array was not there to get"
    assert _array_stamps_and_namespaces(again.snapshot()[0]) == items
    wait_for(lambda: len(past) > 0, timeout=2.0)      # a grace period for a stray delivery
    assert len(past) == 0, "a volatile subscriber received the past array"
    assert child.proc.poll() is None, child.output()
