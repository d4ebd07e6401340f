"""Keeping up with a fast stream: latest wins, the skip counter, sending less.

* latest wins, in one process: the node's updates are slowed down (its core update
  wrapped with a sleep), a flood of JointState arrives, and the node runs the
  newest, counts the others as skipped, builds no backlog (once the flood stops the
  last posture is the one published, and nothing older comes after it);
* latest wins with the node in its own process (as deployed): a flood with markers
  on every update, the skip counter read from ``/diagnostics``;
* unchanged-muscle suppression (``resend_tolerance``), the MarkerArray stream
  (``marker_array``) decoded with ``deserialize_message``, the colour alpha;
* the pieces without ROS: the merged pending posture, the vectorised diagnostics
  and their serialization, the array stamps.

Waits poll a condition with a generous bound; no wall-clock time is asserted.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

from conftest import TEST_SCENE, to_stamp, wait_for

FLEX = {"elbow_flexion": 1.2, "shoulder_abduction": 0.0}


# -- without ROS ---------------------------------------------------------------------
def test_latest_posture_merges_joints_and_keeps_the_newest_time():
    from muscle_ros.ros.joint_input import JointInput, LatestPosture
    ji = JointInput(["a", "b", "c"])
    slot = LatestPosture()
    assert slot.take() == ({}, None, (0, 0), 0)
    slot.add(ji.convert(["a", "b"], [1.0, 2.0], (1, 0)), (1, 0))
    slot.add(ji.convert(["b"], [5.0], (2, 0)), (2, 0))
    slot.add(ji.convert(["c", "a"], [7.0, 8.0], (3, 500)), (3, 500))
    assert len(slot) == 3
    positions, t, stamp, count = slot.take()
    # a later value of a joint wins; a joint only an earlier message named keeps it
    assert positions == {"a": 8.0, "b": 5.0, "c": 7.0}
    assert t == pytest.approx(3.0000005) and stamp == (3, 500) and count == 3
    assert len(slot) == 0 and slot.take()[3] == 0


def test_scene_reports_match_the_per_muscle_report():
    from muscle_ros.ros import diagnostics as diag
    from muscle_ros.ros.markers import MuscleMarkers
    from muscle_ros.scene import Scene
    scene = Scene.from_yaml(TEST_SCENE)
    ranges = MuscleMarkers(scene.model.spec.muscles, scene.muscle_names, "f", [1, 1, 1, 1]).ranges
    reports = diag.SceneReports(ranges)
    vr = diag.VolumeRatios()
    for q, meshes in ((0.0, False), (1.2, True), (2.5, True)):
        r = scene.update({"elbow_flexion": q, "slide": 0.3 * q}, q, meshes=meshes)
        vr.record(r, (int(q), 7))
        fast = reports(r, vr)
        ref = [diag.muscle_report(m, *ranges[m.name], vr.get(m.name)) for m in r]
        assert [(x.muscle, x.level, x.message, x.values) for x in fast] == \
            [(x.muscle, x.level, x.message, x.values) for x in ref]
    assert {x.level for x in fast} >= {diag.WARN}      # the flexed biceps is out of range


def test_diagnostic_array_bytes_are_what_rclpy_reads():
    pytest.importorskip("rclpy")
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message, serialize_message

    from muscle_ros.ros import diagnostics as diag
    cases = [
        [],
        [diag.MuscleReport("b", diag.OK, "", [])],
        [diag.MuscleReport("biceps", diag.WARN, "lengthened to 1.500 x rest length",
                           [("length", "0.3"), ("k", "1")]),
         diag.MuscleReport("tri", diag.ERROR, "non-finite residual", []),
         diag.MuscleReport("x" * 7, diag.STALE, "ü", [("a" * 5, "12345678")])],
    ]
    for reports in cases:
        for frame in ("", "world", "abc"):
            raw = diag.encode_diagnostic_array(reports, "node", "hw", 70, 100, frame)
            ref = diag.diagnostic_array([diag.report_status(r, "node", "hw") for r in reports],
                                        70, 100, frame)
            assert deserialize_message(raw, DiagnosticArray) == ref
            assert len(raw) == len(serialize_message(ref))     # same layout, padding aside
    with pytest.raises(ValueError):
        diag.encode_diagnostic_array([diag.MuscleReport("a\0", diag.OK, "", [])], "n", "", 0, 0)


def test_marker_array_stamps_without_the_vertices():
    from muscle_ros.ros.marker_codec import (TriangleListEncoder, decode_marker_array_stamps,
                                             encode_delete_all, encode_marker_array)
    enc = TriangleListEncoder("m", 0, "f")
    tri = np.zeros((3, 3))
    data = encode_marker_array([encode_delete_all(4, 5, "f"), enc.encode(4, 5, tri),
                                enc.encode(6, 7, np.zeros((0, 3)))])
    assert decode_marker_array_stamps(data) == [(4, 5), (4, 5), (6, 7)]
    with pytest.raises(ValueError):
        decode_marker_array_stamps(data[:40])


def test_resend_tolerance_leaves_out_muscles_that_did_not_move():
    from muscle_ros.ros.markers import MuscleMarkers
    from muscle_ros.scene import Scene
    scene = Scene.from_yaml(TEST_SCENE)
    mk = MuscleMarkers(scene.model.spec.muscles, scene.muscle_names, "f", [1, 1, 1, 1])
    r0 = scene.update({"elbow_flexion": 0.5}, 0.0)
    blobs, unchanged = mk.encode_changed(r0, 1, 0, 0.001)
    assert len(blobs) == 3 and unchanged == 0          # never sent: everything goes
    r1 = scene.update({"elbow_flexion": 0.5 + 1e-5}, 0.1)   # moves the arm < 1 mm
    assert mk.encode_changed(r1, 2, 0, 0.001) == ([], 3)
    r2 = scene.update({"elbow_flexion": 1.0}, 0.2)          # the slider does not move
    blobs, unchanged = mk.encode_changed(r2, 3, 0, 0.001)
    assert len(blobs) == 2 and unchanged == 1
    # the last Marker sent of every muscle: two of the new posture, the slider's first
    assert [b[4:12] for b in mk.sent] == [b for b in (blobs[0][4:12], blobs[1][4:12],
                                                      mk.sent[2][4:12])]
    assert mk.sent[2] == mk.encode(r0, 1, 0)[2]
    # tolerance 0: every muscle, always; forget(): everything again
    assert len(mk.encode_changed(r2, 4, 0, 0.0)[0]) == 3
    mk.forget()
    assert mk.sent == [] and len(mk.encode_changed(r2, 5, 0, 0.001)[0]) == 3


# -- one process ------------------------------------------------------------------------
def started(ros, markers=True, **params):
    node = ros.start_muscle_node(**params)
    mrec = ros.listen_markers() if markers else None
    drec = ros.listen_diagnostics()
    ros.wait_connected(node, markers=markers)
    return node, mrec, drec


def stamps_of(drec) -> list:
    return [(a.header.stamp.sec, a.header.stamp.nanosec) for a in drec.snapshot()]


def test_latest_wins_under_a_flood_and_leaves_no_backlog(ros):
    from diagnostic_msgs.msg import DiagnosticArray
    node, _, drec = started(ros, markers=False, diagnostics_rate=20.0)
    agg = ros.listen(DiagnosticArray, "/diagnostics")
    ros.send(drec, {"elbow_flexion": 0.1}, 1.0)
    core_update = node.scene.update

    def slow_update(positions=None, t=None, meshes=True):   # a model slower than the input
        time.sleep(0.02)
        return core_update(positions, t, meshes=meshes)
    node.scene.update = slow_update
    before = (node.stats.received, node.stats.updates, node.stats.skipped)
    drec.clear()
    n = 200
    last_t = 2.0 + 0.001 * (n - 1)
    for i in range(n):                       # 1 kHz of message time, as fast as possible
        ros.publish(ros.joint_state({"elbow_flexion": 0.2 + 0.004 * i}, 2.0 + 0.001 * i))
    last = to_stamp(last_t)
    assert wait_for(lambda: last in stamps_of(drec)), "the newest posture never came out"
    received = node.stats.received - before[0]
    updates = node.stats.updates - before[1]
    skipped = node.stats.skipped - before[2]
    # most messages were taken but not run; every one taken was either run or skipped
    assert skipped > 0 and updates < received and updates + skipped == received
    assert node.scene.joint_positions()["elbow_flexion"] == pytest.approx(0.2 + 0.004 * (n - 1))
    # no backlog: nothing older comes out after the newest, stamps only go forward
    time.sleep(0.3)
    out = stamps_of(drec)
    assert out[-1] == last and out == sorted(out) and len(out) == updates
    # the counter is in /diagnostics
    def aggregate_skipped():
        for arr in reversed(agg.snapshot()):
            for st in arr.status:
                if st.name.endswith(": model"):
                    return int({kv.key: kv.value for kv in st.values}["skipped"])
        return None
    assert wait_for(lambda: aggregate_skipped() == node.stats.skipped)


def test_a_burst_that_is_fresh_is_run_message_by_message(ros):
    """max_lag large: every waiting message gets its own update (nothing skipped)."""
    node, _, drec = started(ros, markers=False, max_lag=10.0)
    ros.send(drec, {"elbow_flexion": 0.1}, 1.0)
    drec.clear()
    before = node.stats.updates
    for i in range(20):
        ros.publish(ros.joint_state({"elbow_flexion": 0.2 + 0.01 * i}, 2.0 + 0.01 * i))
    last = to_stamp(2.0 + 0.01 * 19)
    assert wait_for(lambda: last in stamps_of(drec))
    assert node.stats.skipped == 0
    got = stamps_of(drec)
    assert got == sorted(got) and node.stats.updates - before == len(got)


def test_unchanged_muscles_are_not_sent_again(ros):
    from visualization_msgs.msg import Marker, MarkerArray
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    node, mrec, drec = started(ros, resend_tolerance=0.001)

    def names_at(stamp):
        out = set()
        for raw in mrec.snapshot():
            m = deserialize_message(raw, Marker)
            if (m.header.stamp.sec, m.header.stamp.nanosec) == stamp and m.action == Marker.ADD:
                out.add(m.ns)
        return out
    ros.send(drec, {"elbow_flexion": 0.3}, 10.0)
    assert wait_for(lambda: names_at(to_stamp(10.0)) == {"biceps", "triceps", "slider"})
    ros.send(drec, {"elbow_flexion": 1.3}, 11.0)     # the slider does not move
    assert wait_for(lambda: names_at(to_stamp(11.0)) == {"biceps", "triceps"})
    assert node.stats.unchanged >= 1
    ros.send(drec, {"elbow_flexion": 1.3 + 1e-6}, 12.0)   # nothing moves by a millimetre
    time.sleep(0.3)
    assert names_at(to_stamp(12.0)) == set()
    # the latched array still holds the whole scene, each muscle as last sent
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    late = ros.listen(MarkerArray, "muscle_markers_array", raw=True, qos=latched)
    want = {"biceps": to_stamp(11.0), "triceps": to_stamp(11.0), "slider": to_stamp(10.0)}

    def latched_scene():                # refreshed at most once a second
        if not len(late):
            return None
        arr = deserialize_message(late.snapshot()[-1], MarkerArray)
        return {m.ns: (m.header.stamp.sec, m.header.stamp.nanosec) for m in arr.markers[1:]}
    assert wait_for(lambda: latched_scene() == want), latched_scene()
    # a new subscriber gets every muscle again
    fresh = ros.listen_markers()
    assert wait_for(lambda: node._marker_pub.get_subscription_count() >= 2)
    ros.send(drec, {"elbow_flexion": 1.5}, 13.0)

    def fresh_names():
        return {deserialize_message(r, Marker).ns for r in fresh.snapshot()
                if deserialize_message(r, Marker).action == Marker.ADD}
    assert wait_for(lambda: fresh_names() == {"biceps", "triceps", "slider"})


def test_marker_array_mode_sends_one_message_per_update(ros):
    from visualization_msgs.msg import Marker, MarkerArray
    from rclpy.serialization import deserialize_message

    from muscle_ros.ros.marker_codec import decode_marker_array_points
    node = ros.start_muscle_node(marker_array=True, strain_colors=True,
                                 color=[0.2, 0.4, 0.6, 0.5])
    stream = ros.listen(MarkerArray, "muscle_markers_stream", raw=True)
    single = ros.listen_markers()
    drec = ros.listen_diagnostics()
    ros.wait_connected(node, markers=False)
    assert wait_for(lambda: node._stream_pub.get_subscription_count() > 0)
    ros.send(drec, FLEX, 20.0)
    ros.send(drec, {"elbow_flexion": 0.4}, 21.0)
    assert wait_for(lambda: len(stream) >= 2)
    first, second = (deserialize_message(r, MarkerArray) for r in stream.snapshot()[:2])
    assert first.markers[0].action == Marker.DELETEALL        # once, after the start
    assert [m.ns for m in first.markers[1:]] == ["biceps", "triceps", "slider"]
    assert [m.ns for m in second.markers] == ["biceps", "triceps", "slider"]
    for m in second.markers:
        assert m.type == Marker.TRIANGLE_LIST and len(m.points) % 3 == 0 and len(m.points)
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == to_stamp(21.0)
        # the alpha once: in the vertices, Marker.color.a 1 (RViz multiplies the two)
        assert m.color.a == 1.0 and [m.color.r, m.color.g] == pytest.approx([0.2, 0.4])
        assert len(m.colors) == len(m.points)
        assert {round(c.a, 6) for c in m.colors} == {0.5}
    pts = decode_marker_array_points(stream.snapshot()[1])
    np.testing.assert_allclose(pts[0][0], [[p.x, p.y, p.z] for p in second.markers[0].points])
    assert len(single) == 0                                    # nothing on muscle_markers
    assert node.stats.marker_batches >= 2


def test_without_strain_colours_the_marker_colour_carries_the_alpha(ros):
    from visualization_msgs.msg import Marker
    from rclpy.serialization import deserialize_message
    node, mrec, drec = started(ros, color=[0.2, 0.4, 0.6, 0.5])
    ros.send(drec, FLEX, 30.0)
    assert wait_for(lambda: any(deserialize_message(r, Marker).ns == "biceps"
                                for r in mrec.snapshot()))
    m = next(deserialize_message(r, Marker) for r in mrec.snapshot()
             if deserialize_message(r, Marker).ns == "biceps")
    assert len(m.colors) == 0 and m.color.a == 0.5


# -- the node in its own process --------------------------------------------------------
def test_latest_wins_across_processes(tmp_path, monkeypatch):
    """A flood from another process with markers on every update: the node skips,
    says so in /diagnostics, and the last posture is the last one published."""
    pytest.importorskip("rclpy")
    from muscle_ros.bench.two_process import Session
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    scene = tmp_path / "scene.yaml"
    scene.write_text(TEST_SCENE)
    s = Session(str(scene), "on", params=("max_marker_rate:=0.0",))
    try:
        s.markers(True)
        s.settle(True, n=3)
        c0 = s.out.fresh_counters(timeout=10.0)
        sent = [s._send(1e-4)[0] for _ in range(3000)]     # as fast as this process can
        last = sent[-1]
        assert s.out.wait(last, True, 60.0), "the newest posture's outputs never came"
        time.sleep(1.0)
        with s.out.lock:
            after = [st for st in sent if st in s.out.diag]
            order = sorted(s.out.diag, key=s.out.diag.get)
        c1 = s.out.fresh_counters(timeout=10.0)
    finally:
        s.close()
    assert c0 and c1, "no /diagnostics aggregate from the node"
    skipped = int(c1["skipped"]) - int(c0["skipped"])
    received = int(c1["received"]) - int(c0["received"])
    assert skipped > 0 and received <= len(sent)
    assert len(after) < len(sent)
    # the diagnostics came out in input order, the newest last: no backlog behind it
    assert order[-1] == last and order == sorted(order)


@pytest.mark.parametrize("rate, input_hz", [(30.0, 100.0), (10.0, 30.0), (30.0, 1000.0),
                                            (25.0, 50.0)])
def test_the_marker_cap_keeps_its_rate_on_a_faster_stream(rate, input_hz):
    """max_marker_rate in message time: on a stream faster than the cap, the sets come
    at the cap's rate (periods counted from when they were due, not from the stamp of
    the update that took them, which lost up to one input interval a set: 30 Hz on
    100 Hz gave 25 sets/s), never faster; epoch-sized stamps included."""
    from muscle_ros.ros.node import _MarkerGate
    gate = _MarkerGate(rate)
    t0, seconds = 1.7e9, 10.0
    sent = 0
    for k in range(int(seconds * input_hz)):
        t = t0 + k / input_hz
        if gate.due(t):
            gate.mark(t)
            sent += 1
    assert abs(sent - rate * seconds) <= 1, sent
    # a pause longer than two periods restarts the cadence from the next stamp
    t = t0 + seconds + 5.0
    assert gate.due(t)
    gate.mark(t)
    assert gate.last == t and not gate.due(t + 0.5 / rate)
