"""``muscle-ros replay``: a bag's JointState messages published by a child process, as
``ros2 bag play`` would, received by a subscriber in this process.

No launch: the replay runs as its own process (``python -m muscle_ros.cli replay``)
on an isolated domain (random id, discovery limited to this machine). The bags
are written here with rosbags' Writer (sqlite3 and MCAP storage). One test plays a
bag into the node and compares its muscle lengths with ``muscle-ros process`` of the
same bag. The timing itself
(--rate, --start, --duration, --loop, /clock values) is checked on a simulated
clock in test_bags.py; here every wait polls a condition with a generous bound and
no wall-clock figure is asserted.
"""
from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest

from conftest import Recorder, wait_for

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402

from muscle_ros.io.mcap_bag import JOINT_STATE, joint_state_cdr, qos, typestore  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
T0 = 1_700_000_000_000_000_000
PERIOD = 10_000_000                      # ns: 100 Hz
NAMES = ["elbow_flexion", "shoulder_abduction"]
RUN_TIMEOUT = 120.0                      # s: a loaded machine is slow to import rclpy


def record(path, n=30, storage="mcap"):
    """n JointStates at 100 Hz, offered reliable (depth 100): returns their CDR bytes."""
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    out = []
    with Writer(path, version=9, storage_plugin=plugin) as w:
        c = w.add_connection("/joint_states", JOINT_STATE, typestore=typestore(),
                             offered_qos_profiles=[qos(reliable=True, depth=100)])
        for i in range(n):
            t = T0 + i * PERIOD
            data = joint_state_cdr(t // 10**9, t % 10**9, NAMES, [0.01 * i, -0.02 * i])
            w.write(c, t, data)
            out.append(data)
    return out


class Probe:
    """A subscriber node in this process, spinning in a thread."""

    def __init__(self, domain_id):
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node("replay_probe", context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def listen(self, msg_type, topic, qos_profile, raw=False) -> Recorder:
        rec = Recorder()
        self.node.create_subscription(msg_type, topic, rec, qos_profile, raw=raw)
        return rec

    def close(self):
        self.executor.shutdown(timeout_sec=5.0)
        self.thread.join(timeout=10.0)
        self.node.destroy_node()
        self.ctx.try_shutdown()


@pytest.fixture
def probe(monkeypatch):
    domain_id = random.randint(1, 200)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    for var in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                "MUSCLE_ROS_DDS_PROFILE"):
        monkeypatch.delenv(var, raising=False)
    p = Probe(domain_id)
    p.env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED="1",
                 PYTHONPATH=os.pathsep.join([ROOT] + [x for x in os.environ.get(
                     "PYTHONPATH", "").split(os.pathsep) if x]))
    try:
        yield p
    finally:
        p.close()


def reliable(depth=1000):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def replay(probe, *args):
    return subprocess.Popen([sys.executable, "-m", "muscle_ros.cli", "replay", *map(str, args),
                             "--wait-for-subscriber"], env=probe.env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def finish(proc, timeout=RUN_TIMEOUT):
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"replay did not end: {out} {err}")
    return proc.returncode, out, err


@pytest.mark.parametrize("layout", ["sqlite3", "mcap", "bare-mcap"])
def test_replay_publishes_every_message_as_recorded(tmp_path, probe, layout):
    from sensor_msgs.msg import JointState
    sent = record(tmp_path / "bag", storage="sqlite3" if layout == "sqlite3" else "mcap")
    bag = tmp_path / "bag"
    if layout == "bare-mcap":
        bag = tmp_path / "clip.mcap"
        shutil.copy(tmp_path / "bag" / "bag.mcap", bag)
    rec = probe.listen(JointState, "/joint_states", reliable(), raw=True)
    code, out, err = finish(replay(probe, bag))
    assert code == 0, err
    assert wait_for(lambda: len(rec) >= len(sent), timeout=30), (len(rec), out, err)
    assert rec.snapshot() == sent                  # the recorded bytes, in order, once each
    assert f"replayed {len(sent)} messages" in out


def test_replay_offers_the_recorded_qos(tmp_path, probe):
    from sensor_msgs.msg import JointState
    record(tmp_path / "bag", n=400)                # 4 s: time to look at the publisher
    rec = probe.listen(JointState, "/joint_states", reliable(), raw=True)
    proc = replay(probe, tmp_path / "bag")
    try:
        assert wait_for(lambda: len(rec) > 0, timeout=RUN_TIMEOUT)

        def publishers():
            return probe.node.get_publishers_info_by_topic("/joint_states")
        # the publisher's node name arrives with the graph's discovery, which can come
        # after its first message on a loaded machine (until then: _NODE_NAME_UNKNOWN_)
        assert wait_for(lambda: [i.node_name for i in publishers()] == ["muscle_replay"],
                        timeout=RUN_TIMEOUT), [i.node_name for i in publishers()]
        (info,) = publishers()
        assert info.qos_profile.reliability.name == "RELIABLE"
        assert info.qos_profile.durability.name == "VOLATILE"
    finally:
        proc.send_signal(signal.SIGINT)
        code, _, err = finish(proc)
    assert code == 0, err


def test_replay_start_duration_and_clock(tmp_path, probe):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    sent = record(tmp_path / "bag", n=60)
    rec = probe.listen(JointState, "/joint_states", reliable(), raw=True)
    clocks = probe.listen(Clock, "/clock", QoSProfile(depth=1000,
                                                      reliability=ReliabilityPolicy.BEST_EFFORT))
    code, out, err = finish(replay(probe, tmp_path / "bag", "--start", "0.1", "--duration",
                                   "0.2", "--clock", "--rate", "0.5"))
    assert code == 0, err
    assert wait_for(lambda: len(rec) >= 20, timeout=30), (len(rec), err)
    assert rec.snapshot() == sent[10:30]          # bag time [0.1 s, 0.3 s)
    assert wait_for(lambda: len(clocks) > 0, timeout=30)
    ns = np.array([c.clock.sec * 10**9 + c.clock.nanosec for c in clocks.snapshot()])
    assert np.all(np.diff(ns) >= 0)
    assert ns.min() >= T0 + 10 * PERIOD and ns.max() <= T0 + 29 * PERIOD
    assert "/clock" in out


def test_replay_loops_until_interrupted(tmp_path, probe):
    from sensor_msgs.msg import JointState
    sent = record(tmp_path / "bag", n=10)
    rec = probe.listen(JointState, "/joint_states", reliable(), raw=True)
    proc = replay(probe, tmp_path / "bag", "--loop", "--rate", "4")
    try:
        assert wait_for(lambda: len(rec) >= 25, timeout=RUN_TIMEOUT), len(rec)
    finally:
        proc.send_signal(signal.SIGINT)
        code, out, err = finish(proc)
    assert code == 0 and "Traceback" not in err, err
    got = rec.snapshot()
    assert got[:25] == (sent * 3)[:25]
    assert "pass(es)" in out


def test_replay_of_a_bad_bag_is_one_line_and_exit_1(tmp_path):
    env = dict(os.environ, PYTHONPATH=ROOT)
    (tmp_path / "x.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\0" * 40)
    for args, words in ((["x.mcap"], "x.mcap: cannot be read"),
                        (["none.db3"], "none.db3: no such file")):
        res = subprocess.run([sys.executable, "-m", "muscle_ros.cli", "replay",
                              str(tmp_path / args[0]), *args[1:]], env=env,
                             capture_output=True, text=True, timeout=RUN_TIMEOUT)
        assert res.returncode == 1 and words in res.stderr, res.stderr
        assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_replay_rejects_bad_options(tmp_path):
    record(tmp_path / "bag", n=10)
    for args, words in ((["--start", "5"], "past the end of the bag"),
                        (["--rate", "0"], "--rate must be > 0"),
                        (["--duration", "-1"], "--duration must be > 0")):
        res = subprocess.run([sys.executable, "-m", "muscle_ros.cli", "replay",
                              str(tmp_path / "bag"), *args],
                             env=dict(os.environ, PYTHONPATH=ROOT), capture_output=True,
                             text=True, timeout=RUN_TIMEOUT)
        assert res.returncode == 1 and words in res.stderr, res.stderr
        assert str(tmp_path / "bag") in res.stderr and "Traceback" not in res.stderr


def test_replayed_into_the_node_gives_the_lengths_of_process(tmp_path, probe):
    """The bag played live into the node and the same bag processed offline: the same
    muscle lengths, message for message, to 1e-9 m."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter

    from conftest import TEST_SCENE
    from muscle_ros.process import process_bag
    from muscle_ros.ros.node import MuscleNode

    names = ["shoulder_abduction", "elbow_flexion", "forearm_pronation"]
    n = 25
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/joint_states", JOINT_STATE, typestore=typestore(),
                             offered_qos_profiles=[qos(reliable=True, depth=100)])
        for i in range(n):
            t = T0 + i * PERIOD
            w.write(c, t, joint_state_cdr(t // 10**9, t % 10**9, names,
                                          [0.03 * i, 0.08 * i, -0.05 * i]))
    scene = tmp_path / "scene.yaml"
    scene.write_text(TEST_SCENE)
    process_bag(tmp_path / "bag", tmp_path / "out.mcap", scene_path=scene, progress=False)
    offline = {}
    ts = typestore()
    with Reader(tmp_path / "out.mcap") as r:
        conns = [x for x in r.connections if x.topic == "/muscle_diagnostics"]
        for _, _, data in r.messages(conns):
            arr = ts.deserialize_cdr(data, "diagnostic_msgs/msg/DiagnosticArray")
            offline[(arr.header.stamp.sec, arr.header.stamp.nanosec)] = {
                s.name: float({kv.key: kv.value for kv in s.values}["length"])
                for s in arr.status}
    assert len(offline) == n

    # the node takes the stream reliably here and runs every message however late (no
    # latest-wins skipping on a busy machine), so that it sees every posture
    node = MuscleNode(context=probe.ctx, parameter_overrides=[
        Parameter("scene_file", value=str(scene)), Parameter("diagnostics_rate", value=0.0),
        Parameter("max_lag", value=10.0),
        Parameter("qos_overrides./joint_states.subscription.reliability", value="reliable"),
        Parameter("qos_overrides./joint_states.subscription.depth", value=100)])
    probe.executor.add_node(node)
    try:
        diags = probe.listen(DiagnosticArray, "muscle_diagnostics", reliable())
        code, _, err = finish(replay(probe, tmp_path / "bag"))
        assert code == 0, err
        assert wait_for(lambda: len(diags) >= n, timeout=60), (len(diags), node.stats)
        assert node.stats.received == n and node.stats.dropped == 0
        for arr in diags.snapshot():
            want = offline[(arr.header.stamp.sec, arr.header.stamp.nanosec)]
            for s in arr.status:
                live = float({kv.key: kv.value for kv in s.values}["length"])
                assert abs(live - want[s.name]) <= 1e-9, (s.name, live, want[s.name])
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()


def test_the_demo_recording_is_a_rosbag2_mcap_with_the_qos(tmp_path, monkeypatch):
    """The demo's out/demo.mcap goes through the same writer: rosbag2 metadata record,
    each channel's offered QoS (the latched array transient local), readable by rosbags."""
    import yaml
    from mcap.reader import make_reader

    from conftest import TEST_SCENE
    from muscle_ros.ros.demo import run_demo
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    scene = tmp_path / "scene.yaml"
    scene.write_text(TEST_SCENE)
    summary = run_demo(duration=1.5, out_dir=str(tmp_path / "out"), scene_path=str(scene),
                       domain_id=random.randint(1, 200), live=False)
    assert sorted(os.listdir(tmp_path / "out")) == ["demo.mcap", "muscle_lengths.png"]
    with open(summary["mcap"], "rb") as fh:
        reader = make_reader(fh)
        (meta,) = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        info = yaml.safe_load(meta.metadata["serialized_metadata"])
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
    assert info["message_count"] == sum(summary["recorded"].values()) > 0
    offered = {t: yaml.safe_load(c.metadata["offered_qos_profiles"])[0]
               for t, c in channels.items()}
    assert offered["/muscle_markers_array"]["durability"] == "transient_local"
    assert offered["/joint_states"]["reliability"] == "best_effort"
    assert offered["/muscle_markers"]["depth"] == 20
    with Reader(summary["mcap"]) as r:
        assert r.message_count == info["message_count"]


def test_replay_topic_remapped_with_ros_args(tmp_path, probe):
    from sensor_msgs.msg import JointState
    sent = record(tmp_path / "bag", n=10)
    rec = probe.listen(JointState, "/arm/joint_states", reliable(), raw=True)
    proc = subprocess.Popen([sys.executable, "-m", "muscle_ros.cli", "replay",
                             str(tmp_path / "bag"), "--wait-for-subscriber", "--ros-args", "-r",
                             "/joint_states:=/arm/joint_states"], env=probe.env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    code, _, err = finish(proc)
    assert code == 0, err
    assert wait_for(lambda: len(rec) >= len(sent), timeout=30), len(rec)
    assert rec.snapshot() == sent
