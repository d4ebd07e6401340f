"""ROS fixtures for the launch-free node tests (test_node*.py).

``ros`` gives each test its own rclpy ``Context`` on a random domain id with
``ROS_AUTOMATIC_DISCOVERY_RANGE=OFF`` (no traffic to or from the rest of the
machine), a probe node, and one executor spinning in a thread that the
fixture joins on teardown (a process exiting with that thread alive aborts).
Nothing here is autouse: tests that do not ask for ``ros`` never touch ROS.

Waits poll a condition with a generous timeout; no test asserts a wall-clock
time.
"""
from __future__ import annotations

import os
import random
import threading
import time

import pytest

#: A small arm for node tests: a shoulder (abduction, flexion), an elbow, a
#: forearm twist and a prismatic slider; biceps (torso -> forearm, narrow
#: shortening range so a flexed elbow WARNs), triceps, and a muscle on the
#: slider for out-of-range inputs.
TEST_SCENE = """
frame_id: test_base
skeleton:
  bones: [torso, shoulder_link, humerus, forearm, hand, slider_link]
  joints:
    - {name: shoulder_abduction, type: revolute, parent: torso, child: shoulder_link,
       origin: {xyz: [0.0, -0.2, 0.4]}, axis: [1, 0, 0], limit: {lower: -0.5, upper: 2.5}}
    - {name: shoulder_flexion, type: revolute, parent: shoulder_link, child: humerus,
       axis: [0, -1, 0], limit: {lower: -1.0, upper: 3.0}}
    - {name: elbow_flexion, type: revolute, parent: humerus, child: forearm,
       origin: {xyz: [0.0, 0.0, -0.3]}, axis: [0, -1, 0], limit: {lower: 0.0, upper: 2.6}}
    - {name: forearm_pronation, type: revolute, parent: forearm, child: hand,
       origin: {xyz: [0.0, 0.0, -0.25]}, axis: [0, 0, 1]}
    - {name: slide, type: prismatic, parent: torso, child: slider_link, axis: [0, 0, 1]}
muscles:
  - name: biceps
    range: {shortening: 0.05, lengthening: 0.3}
    nodes:
      - {position: [0.0, -0.2, 0.40], bone: torso}
      - {position: [0.03, -0.2, 0.25], bone: humerus}
      - {position: [0.03, -0.2, 0.12], bones: {humerus: 1, forearm: 1}}
      - {position: [0.01, -0.2, 0.05], bone: forearm}
    segments: [{tendon: true}, {}, {tendon: true}]
    mesh: {belly_radius: 0.015, tendon_radius: 0.004, rings: 12, sides: 8}
  - name: triceps
    nodes:
      - {position: [-0.02, -0.2, 0.38], bone: humerus}
      - {position: [-0.03, -0.2, 0.22], bone: humerus}
      - {position: [-0.02, -0.2, 0.08], bone: forearm}
    mesh: {belly_radius: 0.015, tendon_radius: 0.004, rings: 12, sides: 8}
  - name: slider
    nodes:
      - {position: [0.1, 0.0, 0.0], bone: torso}
      - {position: [0.1, 0.0, 0.1], bone: torso}
      - {position: [0.1, 0.0, 0.2], bone: slider_link}
    mesh: {belly_radius: 0.01, tendon_radius: 0.003, rings: 8, sides: 6}
solver: {mode: quasi_static, tolerance: 1.0e-6, max_iterations: 40}
"""

WAIT_SEC = 20.0


def wait_for(condition, timeout: float = WAIT_SEC, period: float = 0.01) -> bool:
    """Poll ``condition()`` until it is true (returns True) or ``timeout`` s pass (False)."""
    end = time.monotonic() + timeout
    while True:
        if condition():
            return True
        if time.monotonic() > end:
            return False
        time.sleep(period)


def to_stamp(t: float) -> tuple[int, int]:
    sec = int(t // 1)
    return sec, int(round((t - sec) * 1e9))


class Recorder:
    """Messages of one topic, in arrival order (thread-safe append)."""

    def __init__(self):
        self.items = []
        self._lock = threading.Lock()

    def __call__(self, msg):
        with self._lock:
            self.items.append(msg)

    def __len__(self):
        with self._lock:
            return len(self.items)

    def snapshot(self) -> list:
        with self._lock:
            return list(self.items)

    def clear(self) -> None:
        with self._lock:
            self.items.clear()


class RosHarness:
    """One context, one executor thread, a probe node, and the nodes under test."""

    def __init__(self):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
        self.domain_id = random.randint(1, 200)
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []
        self.probe = self.add(rclpy.create_node("probe", context=self.context))
        self._thread = threading.Thread(target=self.executor.spin, name="ros-spin", daemon=True)
        self._thread.start()
        self._js_pub = None

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def remove(self, node):
        self.executor.remove_node(node)
        self.nodes.remove(node)
        node.destroy_node()

    # -- the node under test --------------------------------------------------
    def start_muscle_node(self, scene_yaml: str | None = TEST_SCENE, name: str = "muscle_node",
                          **params):
        """A MuscleNode with ``params`` as parameter overrides (scene_yaml by default)."""
        from rclpy.parameter import Parameter

        from muscle_ros.ros.node import MuscleNode

        overrides = []
        if scene_yaml is not None:
            overrides.append(Parameter("scene_yaml", value=scene_yaml))
        for key, value in params.items():
            if key == "muscles":
                overrides.append(Parameter(key, Parameter.Type.STRING_ARRAY, list(value)))
            else:
                overrides.append(Parameter(key, value=value))
        node = MuscleNode(name, context=self.context, parameter_overrides=overrides)
        return self.add(node)

    # -- probe side -------------------------------------------------------------
    def listen(self, msg_type, topic: str, raw: bool = False, qos=None) -> Recorder:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        rec = Recorder()
        if qos is None:
            qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.probe.create_subscription(msg_type, topic, rec, qos, raw=raw)
        return rec

    def listen_markers(self) -> Recorder:
        from visualization_msgs.msg import Marker
        return self.listen(Marker, "muscle_markers", raw=True)

    def listen_diagnostics(self) -> Recorder:
        from diagnostic_msgs.msg import DiagnosticArray
        return self.listen(DiagnosticArray, "muscle_diagnostics")

    @property
    def joint_pub(self):
        if self._js_pub is None:
            from rclpy.qos import qos_profile_sensor_data
            from sensor_msgs.msg import JointState
            self._js_pub = self.probe.create_publisher(JointState, "joint_states",
                                                       qos_profile_sensor_data)
        return self._js_pub

    def joint_state(self, positions: dict | None = None, t: float = 0.0, names=None,
                    values=None):
        from sensor_msgs.msg import JointState
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = to_stamp(t)
        if positions is not None:
            msg.name = list(positions)
            msg.position = [float(v) for v in positions.values()]
        if names is not None:
            msg.name = list(names)
        if values is not None:
            msg.position = [float(v) for v in values]
        return msg

    def publish(self, msg) -> None:
        self.joint_pub.publish(msg)

    def wait_connected(self, node, markers: bool = True) -> None:
        """Until the joint_states publisher and ``node`` see each other and, with
        ``markers``, ``node``'s marker publisher sees a subscriber."""
        pub = self.joint_pub
        assert wait_for(lambda: pub.get_subscription_count() > 0
                        and node._sub.get_publisher_count() > 0), "joint_states never matched"
        if markers:
            assert wait_for(lambda: node._marker_pub.get_subscription_count() > 0), \
                "muscle_markers never matched"

    def send_counted(self, node, msg, timeout: float = WAIT_SEC) -> None:
        """Publish ``msg`` and wait until ``node`` has received one more message
        (for messages that produce no output)."""
        before = node.stats.received
        self.publish(msg)
        assert wait_for(lambda: node.stats.received > before, timeout), "message not received"

    def send(self, diags: Recorder, positions: dict | None = None, t: float = 0.0,
             msg=None, timeout: float = WAIT_SEC) -> int:
        """Publish one JointState and wait until its diagnostics (same stamp) arrive.

        Best-effort delivery may lose a message while discovery settles, so the
        same message is repeated every 0.5 s until its diagnostics are seen.
        Returns how many copies were published: under load a copy can arrive
        after the diagnostics were seen, so a test counting the node's updates
        compares with this number (``updates_before + 1 <= updates <= updates_before
        + sent``), never with ``+ 1``.
        """
        if msg is None:
            msg = self.joint_state(positions, t)
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        seen = lambda: any((d.header.stamp.sec, d.header.stamp.nanosec) == stamp  # noqa: E731
                           for d in diags.snapshot())
        end = time.monotonic() + timeout
        sent = 0
        while True:
            self.publish(msg)
            sent += 1
            if wait_for(seen, timeout=0.5):
                return sent
            assert time.monotonic() < end, f"no diagnostics for stamp {stamp}"

    def call_service(self, srv_type, name: str, request=None, timeout: float = WAIT_SEC):
        client = self.probe.create_client(srv_type, name)
        try:
            assert client.wait_for_service(timeout_sec=timeout), f"service {name} not there"
            future = client.call_async(request if request is not None else srv_type.Request())
            assert wait_for(future.done, timeout), f"service {name} did not answer"
            return future.result()
        finally:
            self.probe.destroy_client(client)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=5.0)
        self._thread.join(timeout=10.0)
        for node in reversed(self.nodes):
            node.destroy_node()
        self.nodes.clear()
        self.context.try_shutdown()
        assert not self._thread.is_alive(), "executor thread did not stop"


@pytest.fixture
def ros():
    """A fresh isolated ROS context with a probe node and a spinning executor."""
    pytest.importorskip("rclpy")
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()
