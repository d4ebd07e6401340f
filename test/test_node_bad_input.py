"""Bad input never crashes the node and never reaches the outputs as a non-finite number.

Two levels: :mod:`muscle_ros.ros.joint_input` with hand-built lists (no rclpy),
and the node with real JointState messages (robot_state_publisher's rules).
"""
from __future__ import annotations

import array
import math
import random

import numpy as np
import pytest

from conftest import to_stamp, wait_for
from muscle_ros.ros.joint_input import JointInput, stamp_to_seconds

JOINTS = ["shoulder_abduction", "shoulder_flexion", "elbow_flexion", "forearm_pronation", "slide"]


# -- joint_input, no ROS -------------------------------------------------------------
def test_good_message_and_stamp():
    ji = JointInput(JOINTS)
    s = ji.convert(["elbow_flexion", "slide"], array.array("d", [1.0, 0.1]), (3, 500_000_000))
    assert s.accepted and s.positions == {"elbow_flexion": 1.0, "slide": 0.1}
    assert s.t == pytest.approx(3.5) and s.stamped and not s.time_reset
    assert stamp_to_seconds(0, 0) is None


def test_length_mismatch_and_missing_positions_are_dropped():
    ji = JointInput(JOINTS)
    s = ji.convert(["elbow_flexion", "slide"], [1.0], (1, 0))
    assert s.status == "mismatch" and not s.accepted and s.positions == {}
    s = ji.convert(["elbow_flexion"], [], (1, 0))
    assert s.status == "no_positions"
    s = ji.convert([], [1.0, 2.0], (1, 0))
    assert s.status == "mismatch"
    assert ji.last_t is None                       # rejected messages do not move time


def test_empty_message():
    s = JointInput(JOINTS).convert([], [], (1, 0))
    assert s.status == "empty" and not s.accepted


def test_unknown_joints_are_ignored_and_listed_on_demand():
    ji = JointInput(JOINTS)
    s = ji.convert(["wrist", "elbow_flexion", "finger"], [9.0, 0.5, float("nan")], (1, 0))
    assert s.accepted and s.positions == {"elbow_flexion": 0.5}
    assert s.non_finite == ()                      # NaN of an unknown joint is no concern
    assert s.unknown_count == 2 and s.unknown_names() == ["wrist", "finger"]


def test_non_finite_values_are_dropped_the_rest_kept():
    s = JointInput(JOINTS).convert(JOINTS, [0.1, float("nan"), 0.3, float("inf"), -math.inf],
                                   (1, 0))
    assert s.accepted and s.positions == {"shoulder_abduction": 0.1, "elbow_flexion": 0.3}
    assert set(s.non_finite) == {"shoulder_flexion", "forearm_pronation", "slide"}


def test_duplicate_name_last_value_wins():
    s = JointInput(JOINTS).convert(["elbow_flexion", "elbow_flexion"], [0.1, 0.2], (1, 0))
    assert s.positions == {"elbow_flexion": 0.2}


def test_not_numbers_are_invalid():
    s = JointInput(JOINTS).convert(["elbow_flexion"], ["abc"], (1, 0))
    assert s.status == "invalid"


def test_time_going_backwards_resets_once():
    ji = JointInput(JOINTS)
    for t in (10.0, 10.01, 10.02):
        assert not ji.convert(["slide"], [0.0], to_stamp(t)).time_reset
    s = ji.convert(["slide"], [0.0], to_stamp(1.0))     # the bag loops
    assert s.time_reset and s.time_jump == pytest.approx(9.02)
    assert not ji.convert(["slide"], [0.0], to_stamp(1.01)).time_reset
    assert not ji.convert(["slide"], [0.0], to_stamp(1.01)).time_reset  # equal is not back


def test_unstamped_messages_use_the_receive_time():
    ji = JointInput(JOINTS)
    s = ji.convert(["slide"], [0.0], (0, 0), now=42.0)
    assert s.t == 42.0 and not s.stamped
    s = ji.convert(["slide"], [0.0], (0, 0), now=None)
    assert s.t is None and s.accepted


def test_a_hundred_thousand_names():
    rng = np.random.default_rng(0)
    names = [f"j{i}" for i in range(100_000)]
    values = rng.normal(size=100_000)
    values[::7] = np.nan                                   # garbage in unknown joints
    names[54_321] = "elbow_flexion"
    values[54_321] = 0.75
    ji = JointInput(JOINTS)
    s = ji.convert(names, array.array("d", values), (1, 0))
    assert s.accepted and s.positions == {"elbow_flexion": 0.75}
    # none known: rejected by one set intersection
    names[54_321] = "nothing"
    s = ji.convert(names, values, (2, 0))
    assert s.accepted and s.positions == {}


# -- the node --------------------------------------------------------------------------
def started(ros, **params):
    node = ros.start_muscle_node(**params)
    mrec, drec = ros.listen_markers(), ros.listen_diagnostics()
    ros.wait_connected(node)
    ros.send(drec, {"elbow_flexion": 0.0}, 1.0)            # discovery settled
    return node, mrec, drec


def stamps(rec) -> set:
    return {(a.header.stamp.sec, a.header.stamp.nanosec) for a in rec.snapshot()}


def joint(node, name) -> float:
    return float(node.scene.joint_positions()[name])


def biceps_length(drec, t) -> float:
    for arr in reversed(drec.snapshot()):
        if (arr.header.stamp.sec, arr.header.stamp.nanosec) == to_stamp(t):
            st = next(s for s in arr.status if s.name.endswith(": biceps"))
            return float({kv.key: kv.value for kv in st.values}["length"])
    raise AssertionError(f"no diagnostics at {t}")


def assert_outputs_finite(mrec, drec):
    from muscle_ros.ros.marker_codec import decode_triangle_list_points
    for raw in mrec.snapshot():
        pts, cols = decode_triangle_list_points(raw)
        assert np.isfinite(pts).all() and np.isfinite(cols).all()
    for arr in drec.snapshot():
        for st in arr.status:
            for kv in st.values:
                assert math.isfinite(float(kv.value)), (st.name, kv.key, kv.value)


def test_mismatched_message_is_dropped_with_a_throttled_warning(ros, capfd):
    node, mrec, drec = started(ros)
    for i in range(10):
        ros.send_counted(node, ros.joint_state(names=["elbow_flexion", "slide"], values=[1.0],
                                               t=5.0 + i))
    ros.send(drec, {"elbow_flexion": 0.5}, 20.0)
    assert node.stats.dropped == 10
    assert not any(s[0] in range(5, 15) for s in stamps(drec))   # nothing came out of them
    assert 1 <= node.stats.warnings["mismatch"] <= 2           # throttled (5 s)
    out = capfd.readouterr()
    logged = (out.out + out.err).count("names and 1 positions")
    assert 1 <= logged <= 2, out.err
    assert joint(node, "elbow_flexion") == 0.5


def test_names_without_positions_are_dropped(ros):
    node, mrec, drec = started(ros)
    ros.send_counted(node, ros.joint_state(names=["elbow_flexion"], values=[], t=5.0))
    assert node.stats.dropped == 1 and node.stats.warnings["no_positions"] == 1
    assert to_stamp(5.0) not in stamps(drec)


def test_empty_message_is_ignored(ros):
    node, mrec, drec = started(ros)
    ros.send_counted(node, ros.joint_state(t=5.0))
    assert node.stats.empty == 1 and to_stamp(5.0) not in stamps(drec)
    ros.send(drec, {"elbow_flexion": 0.4}, 6.0)


def test_unknown_joints_are_ignored(ros):
    node, mrec, drec = started(ros)
    ros.send(drec, {"elbow_flexion": 0.6}, 5.0)
    ros.send(drec, {"elbow_flexion": 0.9}, 6.0)
    ros.send(drec, {"wrist": 3.0, "elbow_flexion": 0.6, "finger": float("nan")}, 7.0)
    assert biceps_length(drec, 7.0) == pytest.approx(biceps_length(drec, 5.0), abs=1e-9)
    assert node.stats.non_finite == 0 and node.stats.dropped == 0


def test_missing_joints_keep_their_last_value(ros):
    node, mrec, drec = started(ros)
    ros.send(drec, {"elbow_flexion": 1.0, "shoulder_abduction": 0.3}, 5.0)
    ros.send(drec, {"shoulder_abduction": 0.3}, 6.0)
    assert joint(node, "elbow_flexion") == 1.0
    assert biceps_length(drec, 6.0) == pytest.approx(biceps_length(drec, 5.0), abs=1e-9)
    assert biceps_length(drec, 6.0) < biceps_length(drec, 1.0) - 0.01


def test_non_finite_values_are_dropped_with_a_warning(ros):
    node, mrec, drec = started(ros)
    ros.send(drec, {"elbow_flexion": 1.0, "shoulder_abduction": 0.0}, 5.0)
    sent = ros.send(drec, {"elbow_flexion": float("nan"), "shoulder_abduction": 0.4}, 6.0)
    sent += ros.send(drec, {"elbow_flexion": float("inf")}, 7.0)
    assert joint(node, "elbow_flexion") == 1.0 and joint(node, "shoulder_abduction") == 0.4
    assert 2 <= node.stats.non_finite <= sent and node.stats.warnings["non_finite"] == 1
    assert wait_for(lambda: node.stats.marker_batches > 0)
    assert_outputs_finite(mrec, drec)


def test_time_going_backwards_resets_the_dynamic_state_once(ros):
    node, mrec, drec = started(ros, mode="dynamic")
    for i in range(5):
        ros.send(drec, {"elbow_flexion": 0.2 * i}, 10.0 + 0.01 * i)
    ros.send(drec, {"elbow_flexion": 0.0}, 1.0)            # the bag loops
    for i in range(1, 5):
        ros.send(drec, {"elbow_flexion": 0.2 * i}, 1.0 + 0.01 * i)
    assert node.stats.time_resets == 1 and node.stats.warnings["time_reset"] == 1
    assert node.stats.errors == 0
    assert_outputs_finite(mrec, drec)


def test_a_hundred_thousand_names_do_not_stall_the_node(ros):
    node, mrec, drec = started(ros)
    names = [f"joint_{i}" for i in range(100_000)]
    values = [float(i % 97) for i in range(100_000)]
    names[77_777], values[77_777] = "elbow_flexion", 0.8
    msg = ros.joint_state(names=names, values=values, t=5.0)
    ros.send(drec, msg=msg)
    assert joint(node, "elbow_flexion") == 0.8
    ros.send(drec, {"elbow_flexion": 0.1}, 6.0)             # and it keeps going


def test_a_joint_far_out_of_range_publishes_nothing_non_finite(ros):
    node, mrec, drec = started(ros)
    ros.send_counted(node, ros.joint_state({"slide": 1e300}, t=5.0))
    assert node.stats.bad_results == 1
    assert to_stamp(5.0) not in stamps(drec)
    ros.send(drec, {"slide": 0.05}, 6.0)                    # back in range: published
    assert_outputs_finite(mrec, drec)
    assert node.stats.errors == 0


def test_random_garbage_never_crashes_or_leaks_non_finite(ros):
    node, mrec, drec = started(ros, strain_colors=True)
    rng = random.Random(1234)
    specials = [float("nan"), float("inf"), -float("inf"), 1e300, -1e300, 1e6, 0.0]
    t = 10.0
    for _ in range(40):
        t += rng.choice([0.01, 0.02, -3.0, 0.0])
        names = rng.sample(JOINTS + ["junk", "elbow_flexion"], k=rng.randint(0, 5))
        vals = [rng.choice(specials) if rng.random() < 0.4 else rng.uniform(-2, 2)
                for _ in names]
        if rng.random() < 0.15 and vals:
            vals.pop()                                       # length mismatch
        ros.send_counted(node, ros.joint_state(names=names, values=vals, t=max(t, 0.5)))
    ros.send(drec, {"elbow_flexion": 0.3, "slide": 0.0, "shoulder_abduction": 0.0,
                    "shoulder_flexion": 0.0}, 1000.0)
    assert node.stats.errors == 0
    assert_outputs_finite(mrec, drec)
    assert node.stats.received >= 41
