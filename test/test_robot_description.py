"""The node's skeleton from ``robot_description`` (muscle_ros.ros.robot_description):
a transient-local publisher as robot_state_publisher has, the node in the test; the
scene is compiled again when the description changes, frame_id follows the URDF root
link, and a bad description keeps the old scene with a warning naming the reason.
Also the urdf export as robot_state_publisher would publish it, and the play-bvh
publisher."""

import numpy as np
import pytest

from conftest import TEST_SCENE, wait_for

pytest.importorskip("rclpy")


def _urdf_scene():
    """TEST_SCENE with its skeleton given as URDF (the exported one) and no frame_id."""
    import yaml
    from muscle_ros.io.scene_file import load_scene_text
    from muscle_ros.io.urdf_export import skeleton_urdf
    spec = load_scene_text(TEST_SCENE)
    urdf = skeleton_urdf(spec.skeleton, "test_arm")
    doc = yaml.safe_load(TEST_SCENE)
    del doc["frame_id"]
    doc["skeleton"] = {"urdf": urdf}
    return yaml.safe_dump(doc, sort_keys=False), urdf


def _description_publisher(ros):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = ros.probe.create_publisher(String, "robot_description", qos)

    def send(text):
        pub.publish(String(data=text))
    return send


def _lengths(diags, stamp):
    for arr in diags.snapshot():
        if (arr.header.stamp.sec, arr.header.stamp.nanosec) == stamp:
            return {s.name.split(": ")[-1]: float({kv.key: kv.value for kv in s.values}["length"])
                    for s in arr.status}, arr.header.frame_id
    return None, None


def test_scene_file_urdf_skeleton_defaults_frame_to_root_link():
    from muscle_ros.io.scene_file import load_scene_text
    text, _ = _urdf_scene()
    assert load_scene_text(text).frame_id == "torso"


def test_node_takes_the_skeleton_from_robot_description(ros):
    from muscle_ros.io.scene_file import load_scene_text
    from muscle_ros.scene import Scene
    scene_yaml, urdf = _urdf_scene()
    send = _description_publisher(ros)
    # published before the node exists: transient local delivers it late
    longer = urdf.replace('<origin xyz="0 0 -0.3" rpy="0 0 0"/>',
                          '<origin xyz="0 0 -0.35" rpy="0 0 0"/>')
    assert longer != urdf
    send(longer)
    node = ros.start_muscle_node(scene_yaml=scene_yaml, use_robot_description=True)
    rd = node._robot_description
    assert rd.enabled
    assert wait_for(lambda: rd.accepted == 1), "robot_description never arrived"
    elbow = next(j for j in node.scene.model.spec.skeleton.joints if j.name == "elbow_flexion")
    assert elbow.xyz[2] == pytest.approx(-0.35)
    assert node.frame_id == "torso"

    # the muscles follow the new skeleton: the same lengths as a scene compiled from it
    diags = ros.listen_diagnostics()
    ros.wait_connected(node, markers=False)
    ros.send(diags, {"elbow_flexion": 1.0}, t=1.0)
    lengths, frame = _lengths(diags, (1, 0))
    assert frame == "torso"
    ref = load_scene_text(scene_yaml)
    from muscle_ros.ros.robot_description import with_skeleton
    from muscle_ros.io.urdf import skeleton_from_urdf
    expect = Scene(with_skeleton(ref, skeleton_from_urdf(longer))).update(
        {"elbow_flexion": 1.0}, t=1.0, meshes=False)
    for m in expect:
        assert lengths[m.name] == pytest.approx(m.length, abs=1e-9)

    # a new root link: re-compiled again, frame_id follows the root link
    rooted = longer.replace('<link name="torso"',
                            '<link name="base_link"/>\n  <joint name="base_to_torso" '
                            'type="fixed"><parent link="base_link"/><child link="torso"/>'
                            '</joint>\n  <link name="torso"', 1)
    send(rooted)
    assert wait_for(lambda: rd.accepted == 2)
    assert node.frame_id == "base_link"
    assert node.scene.joint_names == ["shoulder_abduction", "shoulder_flexion", "elbow_flexion",
                                      "forearm_pronation", "slide"]

    # bad descriptions: the scene stays, the warning says why
    before = node.scene
    send("<robot name='x'><link name='a'>")                      # cut XML
    assert wait_for(lambda: rd.refused == 1)
    assert "malformed XML" in rd.last_problem and node.scene is before
    send(rooted.replace('name="forearm"', 'name="lower_arm"').replace(
        'link="forearm"', 'link="lower_arm"'))                 # a link the muscles use
    assert wait_for(lambda: rd.refused == 2)
    assert "no link 'forearm' (used by muscle 'biceps', muscle 'triceps')" in rd.last_problem
    assert node.scene is before and node.frame_id == "base_link"
    # still running on the scene it kept
    ros.send(diags, {"elbow_flexion": 0.5}, t=2.0)
    assert _lengths(diags, (2, 0))[0] is not None


def test_without_the_parameter_the_node_ignores_robot_description(ros):
    scene_yaml, urdf = _urdf_scene()
    node = ros.start_muscle_node(scene_yaml=scene_yaml)
    assert not node._robot_description.enabled and node._robot_description.subscription is None
    assert node.frame_id == "torso"


def test_play_bvh_publishes_the_clip_frames(ros, tmp_path):
    from sensor_msgs.msg import JointState

    from mocap_helpers import MIXAMO_MAP, smooth_arm_angles, write_arm_clip
    from muscle_ros.io.mocap import clip_joint_states
    from muscle_ros.ros.bvh_player import BvhPlayer
    n = 20
    clip = write_arm_clip(tmp_path / "c.bvh", smooth_arm_angles(n), n, frame_time=0.02)
    mapped = clip_joint_states(clip, MIXAMO_MAP)
    got = ros.listen(JointState, "joint_states")
    player = BvhPlayer(mapped, 0.02, rate=2.0, loop=False, context=ros.context)
    # start only once the probe hears it, so no frame is lost to discovery
    player._timer.cancel()
    assert wait_for(lambda: player._pub.get_subscription_count() > 0)
    player._timer.reset()
    ros.add(player)
    assert wait_for(lambda: player.done)
    assert wait_for(lambda: len(got) == n)
    msgs = got.snapshot()
    assert [list(m.name) for m in msgs] == [mapped.names] * n
    assert np.array_equal(np.array([m.position for m in msgs]), mapped.positions)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs]
    assert all(b >= a for a, b in zip(stamps, stamps[1:]))


def test_play_bvh_command_loops_until_ctrl_c(tmp_path, monkeypatch):
    """`muscle-ros play-bvh --loop` in its own process: the frames arrive in clip order,
    again and again, and Ctrl-C (SIGINT) ends it with exit code 0."""
    import os
    import random
    import signal
    import subprocess
    import sys
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from conftest import Recorder
    from mocap_helpers import MIXAMO_MAP, REPO, smooth_arm_angles, write_arm_clip
    from muscle_ros.io.mocap import clip_joint_states

    n = 12
    clip = write_arm_clip(tmp_path / "c.bvh", smooth_arm_angles(n), n, frame_time=0.02)
    rows = clip_joint_states(clip, MIXAMO_MAP).positions
    domain = random.randint(1, 200)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    executor = SingleThreadedExecutor(context=ctx)
    node = rclpy.create_node("listener", context=ctx)
    got = Recorder()
    node.create_subscription(JointState, "joint_states", got, 100)
    executor.add_node(node)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "muscle_ros.cli", "play-bvh", str(clip),
                             "--map", str(MIXAMO_MAP), "--loop"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 60.0
        while time.monotonic() < end and proc.poll() is None and len(got) < 2 * n + 3:
            executor.spin_once(timeout_sec=0.05)
        assert len(got) >= 2 * n + 3, f"only {len(got)} messages (exit {proc.poll()})"
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
        assert "publishing 12 frames" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        executor.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
    pos = np.array([m.position for m in got.snapshot()])
    # each message is the clip frame after the previous one's, wrapping at the end
    index = [int(np.flatnonzero((rows == p).all(axis=1))[0]) for p in pos]
    assert all(b == (a + 1) % n for a, b in zip(index, index[1:])), index
