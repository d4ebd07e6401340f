"""Ctrl-C ends the node's process with exit 0 and no traceback, whenever it comes.

The node runs as its own process (``python -m muscle_ros.ros.node``), as
``ros2 run`` starts it; SIGINT arrives at a random moment of one of three
phases: very early (the process has just installed its signal handlers and is
still importing, initialising or loading the scene), idle (spinning, no input)
and streaming (this process publishes JointState at 100 Hz and the node's
diagnostics are coming back). Every run must exit 0 with no "Traceback".

The loop is bounded (RUNS processes, one at a time) and every child is killed
on the way out.
"""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time

import pytest

from conftest import TEST_SCENE, wait_for

rclpy = pytest.importorskip("rclpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUNS = 12                      # 4 per phase
PHASES = ("early", "idle", "streaming")
STREAM_HZ = 100.0
START_TIMEOUT = 60.0           # s: a loaded CI machine may be slow to import and compile
EXIT_TIMEOUT = 30.0


def catches(pid: int, signum: int) -> bool:
    """The process ``pid`` has a handler for ``signum`` (Linux ``/proc``)."""
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("SigCgt:"):
                    return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    except OSError:
        pass
    return False


class Child:
    """One node process with its output collected by two reader threads."""

    def __init__(self, scene_path: str, env: dict):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "muscle_ros.ros.node", "--ros-args",
             "-p", f"scene_file:={scene_path}"],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.out, self.err = [], []
        self._readers = [threading.Thread(target=lambda s=s, d=d: d.extend(s), daemon=True)
                         for s, d in ((self.proc.stdout, self.out), (self.proc.stderr, self.err))]
        for r in self._readers:
            r.start()

    def spinning(self) -> bool:
        return any("listening on" in line for line in self.err + self.out)

    def ended(self) -> bool:
        return self.proc.poll() is not None

    def finish(self) -> tuple[int, str]:
        try:
            code = self.proc.wait(timeout=EXIT_TIMEOUT)
        finally:
            self.kill()
        for r in self._readers:
            r.join(timeout=5.0)
        return code, "".join(self.err) + "".join(self.out)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


class Streamer:
    """A JointState publisher (100 Hz while ``on``) and a diagnostics counter, in
    this process, on the children's domain."""

    def __init__(self, domain_id: int):
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState

        self._JointState = JointState
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("sigint_probe", context=self.context)
        self.pub = self.node.create_publisher(JointState, "joint_states",
                                              qos_profile_sensor_data)
        self.diagnostics = 0
        self.node.create_subscription(DiagnosticArray, "muscle_diagnostics",
                                      self._on_diag, 10)
        self.on = threading.Event()
        self._stop = threading.Event()
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._threads = [threading.Thread(target=self.executor.spin, daemon=True),
                         threading.Thread(target=self._stream, daemon=True)]
        for t in self._threads:
            t.start()

    def _on_diag(self, msg) -> None:
        self.diagnostics += 1

    def _stream(self) -> None:
        i = 0
        while not self._stop.wait(1.0 / STREAM_HZ):
            if not self.on.is_set():
                continue
            i += 1
            msg = self._JointState()
            msg.header.stamp = self.node.get_clock().now().to_msg()
            msg.name = ["elbow_flexion", "shoulder_abduction"]
            msg.position = [0.6 + 0.5 * ((i % 100) / 100.0), 0.1]
            self.pub.publish(msg)

    def close(self) -> None:
        self._stop.set()
        self.executor.shutdown(timeout_sec=5.0)
        for t in self._threads:
            t.join(timeout=10.0)
        self.node.destroy_node()
        self.context.try_shutdown()
        assert not any(t.is_alive() for t in self._threads), "probe threads did not stop"


@pytest.mark.skipif(not os.path.exists(f"/proc/{os.getpid()}/status"),
                    reason="needs /proc to see when the child's signal handlers are in place")
def test_sigint_at_random_moments_always_exits_0(tmp_path, monkeypatch):
    seed = random.randrange(1 << 30)
    rng = random.Random(seed)
    domain_id = rng.randint(1, 200)
    # LOCALHOST: the child and this process see each other, nothing beyond the machine
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    scene = tmp_path / "scene.yaml"
    scene.write_text(TEST_SCENE)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED="1",
               RCUTILS_LOGGING_BUFFERED_STREAM="1",
               PYTHONPATH=os.pathsep.join([ROOT] + [p for p in
                                                    os.environ.get("PYTHONPATH", "").split(
                                                        os.pathsep) if p]))
    phases = list(PHASES) * (RUNS // len(PHASES))
    rng.shuffle(phases)
    streamer = Streamer(domain_id)
    results = []
    try:
        for phase in phases:
            child = Child(str(scene), env)
            try:
                pid = child.proc.pid
                what = f"seed {seed}, run {len(results)} ({phase})"
                if phase == "early":
                    assert wait_for(lambda: catches(pid, signal.SIGTERM) or child.ended(),
                                    START_TIMEOUT, period=0.002), f"{what}: no handlers"
                    time.sleep(rng.uniform(0.0, 0.5))
                else:
                    assert wait_for(lambda: child.spinning() or child.ended(), START_TIMEOUT), \
                        f"{what}: never started"
                    assert not child.ended(), f"{what}: ended early: {''.join(child.err)}"
                    if phase == "streaming":
                        streamer.on.set()
                        before = streamer.diagnostics
                        assert wait_for(lambda: streamer.diagnostics >= before + 5,
                                        START_TIMEOUT), f"{what}: no diagnostics came back"
                    time.sleep(rng.uniform(0.0, 0.3))
                child.proc.send_signal(signal.SIGINT)
                code, output = child.finish()
            finally:
                streamer.on.clear()
                child.kill()
            results.append((phase, code, output))
            assert code == 0, f"{what}: exit {code}\n{output}"
            assert "Traceback" not in output, f"{what}:\n{output}"
    finally:
        streamer.close()
    assert [p for p, _, _ in results] == phases


def test_sigterm_is_a_clean_stop_too(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    scene = tmp_path / "scene.yaml"
    scene.write_text(TEST_SCENE)
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(1, 200)), PYTHONUNBUFFERED="1",
               RCUTILS_LOGGING_BUFFERED_STREAM="1", PYTHONPATH=ROOT)
    child = Child(str(scene), env)
    try:
        assert wait_for(lambda: child.spinning() or child.ended(), START_TIMEOUT)
        child.proc.send_signal(signal.SIGTERM)
        code, output = child.finish()
    finally:
        child.kill()
    assert code == 0 and "Traceback" not in output, output
