"""The ROS 2 node end to end, without launch: JointState in, Markers and diagnostics out.

Each test gets an isolated context (``ros`` fixture in conftest.py), runs the
node on the small inline scene ``TEST_SCENE`` and talks to it through a probe
node: markers are received raw and read with the codec.
"""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import TEST_SCENE, WAIT_SEC, to_stamp, wait_for

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from muscle_ros.ros import diagnostics as diag  # noqa: E402
from muscle_ros.ros.marker_codec import (decode_marker_array_points,  # noqa: E402
                                         decode_triangle_list_points)
from muscle_ros.ros.node import load_scene  # noqa: E402

FLEX = {"elbow_flexion": 1.2, "shoulder_abduction": 0.0}
REST = {"elbow_flexion": 0.0, "shoulder_abduction": 0.0}
# Nearly straight: not the rest posture, whose markers the node may already have
# published (to a subscriber that arrived before any input) and then rightly does
# not republish when the first message repeats it.
STRAIGHT = {"elbow_flexion": 0.05, "shoulder_abduction": 0.0}


# -- helpers -------------------------------------------------------------------
def decode(raw: bytes) -> SimpleNamespace:
    """Header fields through rclpy, vertex data through the codec."""
    msg = deserialize_message(raw, Marker)
    points, colors = decode_triangle_list_points(raw)
    return SimpleNamespace(ns=msg.ns, frame_id=msg.header.frame_id, action=msg.action,
                           type=msg.type, stamp=(msg.header.stamp.sec, msg.header.stamp.nanosec),
                           points=np.array(points), colors=np.array(colors))


def latest_markers(rec, stamp=None) -> dict:
    """ns -> the last TRIANGLE_LIST marker received (with ``stamp``, if given)."""
    out = {}
    for raw in rec.snapshot():
        m = decode(raw)
        if m.action == Marker.DELETEALL:
            continue
        if stamp is None or m.stamp == stamp:
            out[m.ns] = m
    return out


def wait_markers(rec, stamp, names, timeout=WAIT_SEC) -> dict:
    assert wait_for(lambda: set(names) <= set(latest_markers(rec, stamp)), timeout), \
        f"markers {names} with stamp {stamp} not received; got {list(latest_markers(rec))}"
    return latest_markers(rec, stamp)


def diag_for(rec, stamp) -> dict:
    """Status name -> DiagnosticStatus of the array stamped ``stamp``."""
    for arr in reversed(rec.snapshot()):
        if (arr.header.stamp.sec, arr.header.stamp.nanosec) == stamp:
            return {s.name: s for s in arr.status}
    raise AssertionError(f"no diagnostics stamped {stamp}")


def values(status) -> dict:
    return {kv.key: kv.value for kv in status.values}


def started(ros, markers=True, **params):
    node = ros.start_muscle_node(**params)
    mrec = ros.listen_markers() if markers else None
    drec = ros.listen_diagnostics()
    ros.wait_connected(node, markers=markers)
    return node, mrec, drec


# -- pure helpers (no ROS graph) ---------------------------------------------------
def test_muscle_report_levels_and_values():
    m = SimpleNamespace(name="b", length=0.9, rest_length=1.0, elongation=np.array([1.0, 0.8]),
                        iterations=3, residual=1e-9, volume=None, rest_volume=None)
    r = diag.muscle_report(m, 0.05, 0.3)
    assert r.level == diag.WARN and "shortened" in r.message
    keys = [k for k, _ in r.values]
    assert keys == ["length", "rest_length", "length_ratio", "elongation_min", "elongation_max",
                    "elongation_mean", "iterations", "residual", "converged"]
    assert dict(r.values)["converged"] == "1"
    assert all(np.isfinite(float(v)) for _, v in r.values)
    assert diag.muscle_report(m, 0.2, 0.3).level == diag.OK
    m.length = 1.5
    r = diag.muscle_report(m, 0.2, 0.3, volume=(0.8, (70, 100_000_000)))
    assert r.level == diag.WARN and "lengthened" in r.message
    assert dict(r.values)["volume_ratio"] == "0.8"
    assert dict(r.values)["volume_ratio_stamp"] == "70.100000000"
    assert [k for k, _ in r.values][6:8] == ["volume_ratio", "volume_ratio_stamp"]
    m.residual = float("nan")
    r = diag.muscle_report(m, 0.2, 0.3)
    assert r.level == diag.ERROR and "residual" not in dict(r.values)
    assert diag.level_byte(diag.WARN) == DiagnosticStatus.WARN == b"\x01"


def test_muscle_report_warns_when_the_solve_did_not_converge():
    m = SimpleNamespace(name="b", length=1.0, rest_length=1.0, elongation=np.array([1.0, 1.0]),
                        iterations=30, residual=0.053, converged=False, volume=None,
                        rest_volume=None)
    r = diag.muscle_report(m, 0.2, 0.3)
    assert r.level == diag.WARN
    assert r.message.startswith("did not converge (residual 0.053 after 30 iterations)")
    assert dict(r.values)["converged"] == "0" and dict(r.values)["residual"] == "0.053"
    m.length = 2.0                                    # out of range too: both said
    r = diag.muscle_report(m, 0.2, 0.3)
    assert r.level == diag.WARN and "did not converge" in r.message and "lengthened" in r.message
    m.converged, m.length = True, 1.0
    assert diag.muscle_report(m, 0.2, 0.3).level == diag.OK
    m.converged, m.residual = False, float("nan")     # non-finite stays ERROR
    r = diag.muscle_report(m, 0.2, 0.3)
    assert r.level == diag.ERROR and dict(r.values)["converged"] == "0"


def test_volume_ratios_keep_the_stamp_of_the_update_that_computed_them():
    def result(volume, recomputed=True):
        m = SimpleNamespace(name="b", volume=volume, rest_volume=None if volume is None else 2.0)
        return _Result([m], recomputed)
    vr = diag.VolumeRatios()
    assert vr.get("b") is None
    vr.record(result(None), (1, 0))                  # no mesh yet: nothing to remember
    assert vr.get("b") is None
    vr.record(result(1.0), (2, 5))
    assert vr.get("b") == (0.5, (2, 5))
    vr.record(result(1.0, recomputed=False), (3, 0))  # the same posture again: same stamp
    assert vr.get("b") == (0.5, (2, 5))
    vr.record(result(3.0), (4, 0))
    assert vr.get("b") == (1.5, (4, 0))
    vr.clear()
    assert vr.get("b") is None


class _Result(list):
    """Iterates over muscle results, as an UpdateResult does."""

    def __init__(self, muscles, recomputed):
        super().__init__(muscles)
        self.recomputed = recomputed


def test_load_scene_precedence_subset_and_lod(tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text(TEST_SCENE.replace("name: slider", "name: other_slider"))
    scene, label = load_scene(str(other), TEST_SCENE)
    assert label == "scene_yaml" and "slider" in scene.muscle_names
    scene, label = load_scene(str(other))
    assert label == "other.yaml" and "other_slider" in scene.muscle_names
    scene, _ = load_scene("", TEST_SCENE, ["triceps"], lod=0.5)
    assert scene.muscle_names == ["triceps"]
    mesh = scene.model.spec.muscles[0].mesh
    assert (mesh.rings, mesh.sides) == (6, 4)


# -- the node ----------------------------------------------------------------------
def test_markers_and_diagnostics_follow_elbow_flexion(ros):
    node, mrec, drec = started(ros)
    rest_stamp, flex_stamp = to_stamp(100.0), to_stamp(100.5)
    ros.send(drec, STRAIGHT, 100.0)
    rest = wait_markers(mrec, rest_stamp, ["biceps", "triceps", "slider"])
    ros.send(drec, FLEX, 100.5)
    flex = wait_markers(mrec, flex_stamp, ["biceps", "triceps", "slider"])

    for m in list(rest.values()) + list(flex.values()):
        assert m.frame_id == "test_base" and m.type == Marker.TRIANGLE_LIST
        assert len(m.points) > 0 and len(m.points) % 3 == 0
        assert np.isfinite(m.points).all()
    # the same triangles, moved: the distal (forearm-bound) end moves, the origin stays
    b0, b1 = rest["biceps"].points, flex["biceps"].points
    assert b0.shape == b1.shape
    disp = np.linalg.norm(b1 - b0, axis=1)
    z = b0[:, 2]
    top, bottom = z >= np.quantile(z, 0.9), z <= np.quantile(z, 0.1)
    assert np.median(disp[bottom]) > 0.02
    assert np.median(disp[top]) < 0.2 * np.median(disp[bottom])
    # flexion brings the insertion forward (+x)
    assert b1[bottom, 0].mean() > b0[bottom, 0].mean() + 0.02
    # the slider does not care about the elbow
    np.testing.assert_allclose(rest["slider"].points, flex["slider"].points, atol=1e-9)

    d0, d1 = diag_for(drec, rest_stamp), diag_for(drec, flex_stamp)
    assert set(d0) == {"muscle_node: biceps", "muscle_node: triceps", "muscle_node: slider"}
    v0, v1 = values(d0["muscle_node: biceps"]), values(d1["muscle_node: biceps"])
    assert float(v1["length"]) < float(v0["length"]) - 0.01          # biceps shortens
    assert float(values(d1["muscle_node: triceps"])["length"]) > \
        float(values(d0["muscle_node: triceps"])["length"])           # triceps lengthens
    assert float(v0["rest_length"]) == pytest.approx(float(v1["rest_length"]))
    for st in list(d0.values()) + list(d1.values()):
        assert st.hardware_id
        for kv in st.values:
            assert np.isfinite(float(kv.value)), (st.name, kv.key, kv.value)
        assert {"length", "rest_length", "elongation_min", "elongation_max", "elongation_mean",
                "iterations", "residual"} <= set(values(st))
    # out of the physiological range: WARN (level is the byte constant on the wire)
    assert d0["muscle_node: biceps"].level == DiagnosticStatus.OK
    assert d1["muscle_node: biceps"].level == DiagnosticStatus.WARN
    assert d1["muscle_node: triceps"].level == DiagnosticStatus.OK
    arr = [a for a in drec.snapshot() if (a.header.stamp.sec, a.header.stamp.nanosec) == flex_stamp]
    assert arr[-1].header.frame_id == "test_base"


def test_shoulder_abduction_and_forearm_twist(ros):
    node, mrec, drec = started(ros)
    ros.send(drec, STRAIGHT, 1.0)
    rest = wait_markers(mrec, to_stamp(1.0), ["triceps"])
    ros.send(drec, {"shoulder_abduction": 0.8}, 2.0)
    abd = wait_markers(mrec, to_stamp(2.0), ["triceps"])
    # abduction about x swings the humerus sideways (y)
    assert np.abs(abd["triceps"].points[:, 1] - rest["triceps"].points[:, 1]).max() > 0.05
    # the forearm twist moves no muscle of this scene: the triceps stays where it was
    ros.send(drec, {"shoulder_abduction": 0.8, "forearm_pronation": 1.0}, 3.0)
    assert node.scene.joint_positions()["forearm_pronation"] == 1.0
    twist = wait_markers(mrec, to_stamp(3.0), ["triceps"])
    np.testing.assert_allclose(twist["triceps"].points, abd["triceps"].points, atol=1e-9)


def test_frame_id_parameter_overrides_the_scene(ros):
    node, mrec, drec = started(ros, frame_id="world_override")
    ros.send(drec, FLEX, 5.0)
    ms = wait_markers(mrec, to_stamp(5.0), ["biceps"])
    assert ms["biceps"].frame_id == "world_override"
    assert drec.snapshot()[-1].header.frame_id == "world_override"
    assert node.set_parameters([Parameter("frame_id", value="")])[0].successful
    ros.send(drec, REST, 6.0)
    ms = wait_markers(mrec, to_stamp(6.0), ["biceps"])
    assert ms["biceps"].frame_id == "test_base"


def test_muscle_subset(ros):
    node, mrec, drec = started(ros, muscles=["biceps"])
    assert node.scene.muscle_names == ["biceps"]
    ros.send(drec, FLEX, 7.0)
    wait_markers(mrec, to_stamp(7.0), ["biceps"])
    assert set(latest_markers(mrec)) == {"biceps"}
    assert set(diag_for(drec, to_stamp(7.0))) == {"muscle_node: biceps"}
    # live change to another subset, and an unknown name rejected with a reason
    ok = node.set_parameters([Parameter("muscles", value=["triceps", "slider"])])[0]
    assert ok.successful, ok.reason
    assert node.scene.muscle_names == ["triceps", "slider"]
    bad = node.set_parameters([Parameter("muscles", value=["bicep"])])[0]
    assert not bad.successful and "bicep" in bad.reason
    assert node.scene.muscle_names == ["triceps", "slider"]
    ros.send(drec, REST, 8.0)
    assert set(diag_for(drec, to_stamp(8.0))) == {"muscle_node: triceps", "muscle_node: slider"}
    # the joint values survived the rebuild
    everything = node.set_parameters([Parameter("muscles", Parameter.Type.STRING_ARRAY, [])])[0]
    assert everything.successful and len(node.scene.muscle_names) == 3


def test_identical_postures_are_not_recomputed_or_republished(ros):
    node, mrec, drec = started(ros)
    ros.send(drec, FLEX, 10.0)
    wait_markers(mrec, to_stamp(10.0), ["biceps", "triceps", "slider"])
    recomputed, batches, n_markers = node.stats.recomputed, node.stats.marker_batches, len(mrec)
    ros.send(drec, FLEX, 10.1)
    ros.send(drec, FLEX, 10.2)
    assert node.stats.recomputed == recomputed
    time.sleep(0.3)                      # room for a (wrong) trailing publication
    assert node.stats.marker_batches == batches and len(mrec) == n_markers
    # but diagnostics go out per update, stamped with each input
    diag_for(drec, to_stamp(10.1))
    diag_for(drec, to_stamp(10.2))
    ros.send(drec, REST, 10.3)
    wait_markers(mrec, to_stamp(10.3), ["biceps"])


def test_max_marker_rate_decouples_markers_from_a_fast_stream(ros):
    node, mrec, drec = started(ros, max_marker_rate=10.0)
    n, sent = 20, 0
    for i in range(n):                   # 50 Hz of message time, each posture different
        sent += ros.send(drec, {"elbow_flexion": 0.05 * (i + 1)}, 200.0 + 0.02 * i)
    during = node.stats.marker_batches
    # a repeated copy is an identical posture: an update, but not recomputed
    assert n <= node.stats.updates <= sent and node.stats.recomputed == n
    assert 4 <= during <= 8, during      # 0.4 s at 10 Hz (+ a trailing one if the loop stalled)
    # meshes were asked for only on the published updates
    assert node.stats.mesh_updates <= during + 1
    # the last posture is not lost: it goes out once the stream is idle
    last = to_stamp(200.0 + 0.02 * (n - 1))
    wait_markers(mrec, last, ["biceps", "triceps", "slider"])
    # a live change to 0 publishes every update
    assert node.set_parameters([Parameter("max_marker_rate", value=0.0)])[0].successful
    before = node.stats.marker_batches
    for i in range(5):
        ros.send(drec, {"elbow_flexion": 0.3 + 0.05 * i}, 300.0 + 0.001 * i)
    assert node.stats.marker_batches - before >= 5


def test_meshes_only_while_someone_subscribes(ros):
    node, _, drec = started(ros, markers=False)
    # what the core is asked for: scene.update(positions, t, meshes=...)
    calls, core_update = [], node.scene.update

    def update(positions=None, t=None, meshes=True):
        r = core_update(positions, t, meshes=meshes)
        calls.append((meshes, all(m.vertices is None for m in r)))
        return r
    node.scene.update = update
    sent = sum(ros.send(drec, {"elbow_flexion": 0.2 * i}, 20.0 + i) for i in range(3))
    # asked for no meshes, and the core built none (once per message that arrived)
    assert 3 <= len(calls) <= sent and calls == [(False, True)] * len(calls)
    assert node.stats.updates == len(calls)
    assert node.stats.mesh_updates == 0 and node.stats.line_updates == len(calls)
    assert node.stats.marker_batches == 0
    # action lines and diagnostics still ran
    assert float(values(diag_for(drec, to_stamp(22.0))["muscle_node: biceps"])["length"]) < \
        float(values(diag_for(drec, to_stamp(20.0))["muscle_node: biceps"])["length"])
    mrec = ros.listen_markers()
    ros.wait_connected(node)
    ros.send(drec, {"elbow_flexion": 1.0}, 30.0)
    wait_markers(mrec, to_stamp(30.0), ["biceps", "triceps", "slider"])
    assert node.stats.mesh_updates >= 1 and calls[-1] == (True, False)


def test_latched_array_reaches_late_subscribers(ros):
    node, _, drec = started(ros, markers=False)
    ros.send(drec, FLEX, 40.0)
    assert node.stats.marker_batches == 0
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    late = ros.listen(MarkerArray, "muscle_markers_array", raw=True, qos=latched)
    # the stream is idle: the node publishes the current scene for the newcomer
    assert wait_for(lambda: len(late) > 0), "late subscriber got no MarkerArray"
    arr = deserialize_message(late.snapshot()[-1], MarkerArray)
    assert arr.markers[0].action == Marker.DELETEALL
    assert {m.ns for m in arr.markers[1:]} == {"biceps", "triceps", "slider"}
    assert all((m.header.stamp.sec, m.header.stamp.nanosec) == to_stamp(40.0)
               for m in arr.markers)
    pts = decode_marker_array_points(late.snapshot()[-1])
    assert len(pts) == 4 and all(np.isfinite(p).all() and len(p) % 3 == 0 for p, _ in pts[1:])
    batches = node.stats.marker_batches
    # a second late subscriber gets the stored message without a new publication
    later = ros.listen(MarkerArray, "muscle_markers_array", raw=True, qos=latched)
    assert wait_for(lambda: len(later) > 0)
    assert later.snapshot()[-1] == late.snapshot()[-1]
    assert node.stats.marker_batches == batches


def test_strain_colors_and_colour_parameter(ros):
    node, mrec, drec = started(ros, color=[0.1, 0.2, 0.3, 0.9])
    ros.send(drec, FLEX, 50.0)
    ms = wait_markers(mrec, to_stamp(50.0), ["biceps"])
    assert len(ms["biceps"].colors) == 0
    raw = [r for r in mrec.snapshot() if decode(r).ns == "biceps"][-1]
    c = deserialize_message(raw, Marker).color
    np.testing.assert_allclose([c.r, c.g, c.b, c.a], [0.1, 0.2, 0.3, 0.9], atol=1e-6)
    assert node.set_parameters([Parameter("strain_colors", value=True)])[0].successful
    ros.send(drec, {"elbow_flexion": 1.3}, 51.0)
    ms = wait_markers(mrec, to_stamp(51.0), ["biceps", "triceps"])
    col = ms["biceps"].colors
    assert col.shape == (len(ms["biceps"].points), 4)
    assert ((col >= 0) & (col <= 1)).all()
    np.testing.assert_allclose(col[:, 3], 0.9, atol=1e-6)
    # a shortened biceps has blue in it, a lengthened triceps red
    assert (col[:, 2] > col[:, 0] + 0.05).any()
    tcol = ms["triceps"].colors
    assert (tcol[:, 0] > tcol[:, 2] + 0.01).any()


def test_parameter_validation(ros):
    node, mrec, drec = started(ros)
    rejected = {
        "tolerance": -1.0, "max_iterations": -3, "time_step": 5.0, "max_marker_rate": -1.0,
        "mode": "fast", "color": [1.5, 0.0, 0.0, 1.0], "volume_rule": "bogus",
        "diagnostics_rate": 1000.0, "joint_limits": "bounce",
    }
    for name, value in rejected.items():
        res = node.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful and res.reason, name
    assert not node.set_parameters([Parameter("color", value=[1.0, 0.0, 0.0])])[0].successful
    assert not node.set_parameters([Parameter("tolerance", value=1)])[0].successful  # int
    assert "mode" in node.set_parameters([Parameter("mode", value="fast")])[0].reason
    assert not node.set_parameters([Parameter("lod", value=2.0)])[0].successful      # read-only
    sv = node.scene.options
    assert (sv.mode, sv.tolerance, sv.max_iterations) == ("quasi_static", 1e-6, 40)

    # valid changes apply without a restart
    for name, value in [("mode", "dynamic"), ("tolerance", 1e-3), ("max_iterations", 7),
                        ("time_step", 0.005), ("max_gap", 0.5), ("diagnostics_rate", 5.0),
                        ("volume_rule", "paper"), ("color", [0.0, 1.0, 0.0, 1.0])]:
        res = node.set_parameters([Parameter(name, value=value)])[0]
        assert res.successful, (name, res.reason)
    sv = node.scene.options
    assert (sv.mode, sv.tolerance, sv.max_iterations, sv.time_step, sv.max_gap) == \
        ("dynamic", 1e-3, 7, 0.005, 0.5)
    ros.send(drec, FLEX, 60.0)
    ros.send(drec, FLEX, 60.1)
    # 0 / empty goes back to the scene file's values
    for name, value in [("mode", ""), ("tolerance", 0.0), ("max_iterations", 0)]:
        assert node.set_parameters([Parameter(name, value=value)])[0].successful
    sv = node.scene.options
    assert (sv.mode, sv.tolerance, sv.max_iterations) == ("quasi_static", 1e-6, 40)

    # through the parameter service, as `ros2 param set` would
    req = SetParameters.Request()
    req.parameters = [Parameter("mode", value="warp").to_parameter_msg()]
    res = ros.call_service(SetParameters, "/muscle_node/set_parameters", req)
    assert not res.results[0].successful and "mode" in res.results[0].reason
    req.parameters = [Parameter("max_marker_rate", value=30.0).to_parameter_msg()]
    res = ros.call_service(SetParameters, "/muscle_node/set_parameters", req)
    assert res.results[0].successful and node._gate.rate == 30.0


def test_not_converged_is_flagged_warned_and_counted(ros):
    """One Newton iteration cannot relax the flexed arm: every result says so, the
    muscles' diagnostics go WARN with converged 0, the node counts the updates and
    warns once (throttled)."""
    node, mrec, drec = started(ros, markers=False, max_iterations=1, diagnostics_rate=20.0)
    agg = ros.listen(DiagnosticArray, "/diagnostics")
    assert node.scene.options.max_iterations == 1
    ros.send(drec, FLEX, 20.0)
    st = diag_for(drec, to_stamp(20.0))
    biceps = st["muscle_node: biceps"]
    assert biceps.level == DiagnosticStatus.WARN
    assert "did not converge" in biceps.message
    assert values(biceps)["converged"] == "0"
    assert float(values(biceps)["residual"]) > node.scene.options.tolerance
    assert values(st["muscle_node: slider"])["converged"] == "1"    # nothing moved it
    first = node.stats.not_converged
    assert first >= 1 and node.stats.warnings["not_converged"] == 1
    sent = ros.send(drec, {"elbow_flexion": 2.0, "shoulder_abduction": 0.3}, 21.0)
    assert first + 1 <= node.stats.not_converged <= first + sent
    assert node.stats.warnings["not_converged"] == 1               # throttled

    def aggregate_warns():
        for arr in agg.snapshot():
            for status in arr.status:
                if status.name == "muscle_node: model" and status.level == DiagnosticStatus.WARN \
                        and "did not converge" in status.message \
                        and int(values(status)["not_converged"]) >= 1:
                    return True
        return False
    assert wait_for(aggregate_warns)
    # with the scene's 40 iterations the same posture converges: OK, nothing counted
    assert node.set_parameters([Parameter("max_iterations", value=0)])[0].successful
    count = node.stats.not_converged
    ros.send(drec, FLEX, 22.0)
    biceps = diag_for(drec, to_stamp(22.0))["muscle_node: biceps"]
    assert values(biceps)["converged"] == "1" and "did not converge" not in biceps.message
    assert node.stats.not_converged == count


def test_joint_limits_clamp_by_default_and_free_on_request(ros):
    node, mrec, drec = started(ros, markers=False)
    assert node.scene.options.joint_limits == "clamp"
    ros.send(drec, {"elbow_flexion": 5.0, "shoulder_abduction": 0.0}, 30.0)   # limit 2.6
    assert node.scene.joint_positions()["elbow_flexion"] == 2.6
    assert node.stats.clamped >= 1 and node.stats.warnings["clamped"] == 1
    clamped = diag_for(drec, to_stamp(30.0))["muscle_node: biceps"]
    ros.send(drec, {"elbow_flexion": 2.6, "shoulder_abduction": 0.0}, 31.0)
    at_limit = diag_for(drec, to_stamp(31.0))["muscle_node: biceps"]
    assert values(clamped)["length"] == values(at_limit)["length"]
    count = node.stats.clamped
    ros.send(drec, {"elbow_flexion": 1.0, "shoulder_abduction": 0.0}, 32.0)
    assert node.stats.clamped == count                               # within limits
    # the parameter: validated, applied live
    res = node.set_parameters([Parameter("joint_limits", value="wrap")])[0]
    assert not res.successful and "joint_limits" in res.reason
    assert node.set_parameters([Parameter("joint_limits", value="free")])[0].successful
    assert node.scene.options.joint_limits == "free"
    ros.send(drec, {"elbow_flexion": 3.0, "shoulder_abduction": 0.0}, 33.0)
    assert node.scene.joint_positions()["elbow_flexion"] == 3.0
    assert node.stats.clamped == count
    free = diag_for(drec, to_stamp(33.0))["muscle_node: biceps"]
    assert values(free)["length"] != values(at_limit)["length"]


def test_dynamic_time_step_range_and_step_cap(ros):
    node, mrec, drec = started(ros, markers=False, mode="dynamic", time_step=1e-5,
                               max_gap=60.0)
    for bad in (1e-7, 1e-300):                      # within rclpy's range, below ours
        res = node.set_parameters([Parameter("time_step", value=bad)])[0]
        assert not res.successful and "[1e-05, 0.1]" in res.reason, bad
    assert not node.set_parameters([Parameter("time_step", value=0.2)])[0].successful
    assert node.scene.options.time_step == 1e-5
    ros.send(drec, REST, 100.0)
    before = node.stats.steps_clamped
    ros.send(drec, FLEX, 110.0)                     # 10 s of 1e-5 s steps: clamped to 1000
    assert node.stats.steps_clamped >= before + 1
    assert node.stats.warnings["steps_clamped"] == 1
    assert node.scene.data.t0 + node.scene.data.steps * 1e-5 == pytest.approx(110.0, abs=1e-4)
    biceps = diag_for(drec, to_stamp(110.0))["muscle_node: biceps"]
    assert all(np.isfinite(float(v)) for _, v in values(biceps).items())


def test_lod_scales_the_geometry(ros):
    counts = {}
    for lod in (1.0, 0.5):
        node = ros.start_muscle_node(lod=lod)
        mrec, drec = ros.listen_markers(), ros.listen_diagnostics()
        ros.wait_connected(node)
        t = 70.0 + lod
        ros.send(drec, FLEX, t)
        counts[lod] = len(wait_markers(mrec, to_stamp(t), ["biceps"])["biceps"].points)
        mesh = node.scene.model.spec.muscles[0].mesh
        assert (mesh.rings, mesh.sides) == ((12, 8) if lod == 1.0 else (6, 4))
        assert not node.set_parameters([Parameter("lod", value=2.0)])[0].successful
        ros.remove(node)
    assert counts[0.5] < counts[1.0]


def test_reload_service_good_and_broken_file(ros, tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text(TEST_SCENE)
    node, mrec, drec = started(ros, scene_yaml=None, scene_file=str(path))
    ros.send(drec, FLEX, 80.0)
    assert node.scene.muscle_names == ["biceps", "triceps", "slider"]
    res = ros.call_service(Trigger, "/muscle_node/reload")
    assert res.success, res.message

    path.write_text(TEST_SCENE.replace("name: slider", "name: glider"))
    res = ros.call_service(Trigger, "/muscle_node/reload")
    assert res.success and "glider" in res.message
    assert node.scene.muscle_names == ["biceps", "triceps", "glider"]
    # joint positions carried over; the new muscle shows up
    assert node.scene.joint_positions()["elbow_flexion"] == pytest.approx(1.2)
    wait_markers(mrec, to_stamp(80.0), ["glider"])

    path.write_text(TEST_SCENE.replace("bone: torso}", "bone: torsoo}", 1))
    res = ros.call_service(Trigger, "/muscle_node/reload")
    assert not res.success
    assert "muscles[0].nodes[0].bone" in res.message and "torso" in res.message
    assert node.scene.muscle_names == ["biceps", "triceps", "glider"]   # old scene runs on
    ros.send(drec, REST, 81.0)
    assert "muscle_node: glider" in diag_for(drec, to_stamp(81.0))
    # changing scene_file to a broken file is rejected the same way
    bad = tmp_path / "missing.yaml"
    res = node.set_parameters([Parameter("scene_file", value=str(bad))])[0]
    assert not res.successful and "missing.yaml" in res.reason


def test_aggregate_on_slash_diagnostics(ros):
    node, mrec, drec = started(ros, diagnostics_rate=10.0)
    agg = ros.listen(DiagnosticArray, "/diagnostics")
    ros.send(drec, FLEX, 90.0)

    def has_muscles():
        for arr in agg.snapshot():
            names = {s.name for s in arr.status}
            if {"muscle_node: model", "muscle_node: biceps"} <= names:
                return True
        return False
    assert wait_for(has_muscles)
    arr = [a for a in agg.snapshot() if len(a.status) > 1][-1]
    model = next(s for s in arr.status if s.name == "muscle_node: model")
    assert model.hardware_id and int(values(model)["updates"]) >= 1
    for key in ("not_converged", "clamped", "steps_clamped"):
        assert values(model)[key] == "0", key
    biceps = next(s for s in arr.status if s.name == "muscle_node: biceps")
    assert biceps.level == DiagnosticStatus.WARN


def test_scene_yaml_takes_precedence_and_bundled_default(ros, tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text(TEST_SCENE.replace("name: slider", "name: other_slider"))
    node = ros.start_muscle_node(scene_file=str(other))
    assert "slider" in node.scene.muscle_names
    ros.remove(node)
    from muscle_ros.io.bundled import bundled_scene_path
    try:
        bundled_scene_path()
    except FileNotFoundError:
        pytest.skip("the bundled arm scene (config/arm.yaml) is not there yet")
    node = ros.start_muscle_node(scene_yaml=None)
    assert len(node.scene.muscle_names) > 0


# -- main(), as `ros2 run muscle_ros muscle_node` runs it --------------------------
def _run_main(tmp_path, scene_text):
    path = tmp_path / "scene.yaml"
    path.write_text(scene_text)
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(1, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE="OFF", RCUTILS_LOGGING_BUFFERED_STREAM="1",
               PYTHONUNBUFFERED="1")
    config = os.path.join(os.path.dirname(__file__), "..", "config", "muscle_node.yaml")
    return subprocess.Popen([sys.executable, "-m", "muscle_ros.ros.node", "--ros-args",
                             "--params-file", config,
                             "-p", f"scene_file:={path}", "-p", "max_marker_rate:=30.0"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_main_starts_and_stops_cleanly_on_sigint(tmp_path):
    proc = _run_main(tmp_path, TEST_SCENE)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        up = lambda: any("listening on" in ln for ln in lines)  # noqa: E731
        assert wait_for(lambda: up() or proc.poll() is not None, timeout=60.0), "did not start"
        assert proc.poll() is None, "".join(lines)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0, "".join(lines)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=5)
    assert "Traceback" not in "".join(lines)


def test_main_reports_a_broken_scene_and_exits_1(tmp_path):
    proc = _run_main(tmp_path, TEST_SCENE.replace("bone: torso}", "bone: torsoo}", 1))
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 1, out
    assert "muscles[0].nodes[0].bone" in out and "Traceback" not in out


# -- the demo --------------------------------------------------------------------------
def test_demo_writes_mcap_and_plot(tmp_path, capsys):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from muscle_ros.ros.demo import run_demo
    scene = tmp_path / "scene.yaml"
    scene.write_text(TEST_SCENE)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
    summary = run_demo(duration=1.5, out_dir=str(tmp_path / "out"), scene_path=str(scene),
                       domain_id=random.randint(1, 200), live=False)
    assert summary["updates"] > 10
    assert os.path.getsize(summary["mcap"]) > 0 and os.path.getsize(summary["plot"]) > 0
    assert set(summary["length_ratio_range"]) == {"biceps", "triceps", "slider"}
    lo, hi = summary["length_ratio_range"]["biceps"]
    # the elbow flexed the biceps, from about rest (latest wins may skip the very first
    # posture when the machine is busy, so the longest is near, not exactly, 1)
    assert lo < 0.97 and 0.999 < hi <= 1.0 + 1e-9
    topics = {}
    with open(summary["mcap"], "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, _, msg in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if channel.topic == "/muscle_markers" and topics[channel.topic] == 2:
                assert msg.type == Marker.TRIANGLE_LIST and len(msg.points) % 3 == 0
            if channel.topic == "/muscle_diagnostics":
                assert msg.status[0].name.startswith("muscle_node: ")
    assert {"/joint_states", "/muscle_markers", "/muscle_diagnostics",
            "/muscle_markers_array"} <= set(topics)
    assert "biceps" in capsys.readouterr().out


def test_msgdef_from_introspection_decodes_like_the_msg_files():
    """The schema fallback for installs without .msg files: same decoded fields."""
    from mcap_ros2._dynamic import generate_dynamic
    from rclpy.serialization import serialize_message

    from muscle_ros.ros.demo import ros2_msgdef
    m = Marker()
    m.ns, m.type, m.header.frame_id = "biceps", Marker.TRIANGLE_LIST, "f"
    m.points = [m.pose.position] * 3
    m.colors = [m.color] * 3
    data = serialize_message(m)
    for introspection in (False, True):
        text = ros2_msgdef("visualization_msgs/msg/Marker", introspection=introspection)
        dec = generate_dynamic("visualization_msgs/msg/Marker", text)
        out = dec["visualization_msgs/msg/Marker"](data)
        assert (out.ns, out.type, out.header.frame_id, len(out.points)) == \
            ("biceps", Marker.TRIANGLE_LIST, "f", 3)


def test_published_markers_are_the_core_meshes_field_by_field(ros):
    """Every published field decoded with rclpy equals what the core computed."""
    from muscle_ros import Scene
    node, mrec, drec = started(ros)
    pose = {"elbow_flexion": 0.9, "shoulder_abduction": 0.4}
    ros.send(drec, pose, 60.5)
    wait_markers(mrec, to_stamp(60.5), ["biceps", "triceps", "slider"])
    twin = Scene.from_yaml(TEST_SCENE)                    # the same model, outside ROS
    res = twin.update(pose, t=60.5)
    seen = set()
    for raw in mrec.snapshot():
        msg = deserialize_message(raw, Marker)
        if msg.type != Marker.TRIANGLE_LIST or (msg.header.stamp.sec, msg.header.stamp.nanosec) \
                != to_stamp(60.5):
            continue
        core = res[msg.ns]
        soup = core.vertices[core.triangles].reshape(-1, 3)
        pts = np.array([[p.x, p.y, p.z] for p in msg.points])
        np.testing.assert_allclose(pts, soup, rtol=0, atol=1e-12)
        assert msg.header.frame_id == node.frame_id and msg.action == Marker.ADD
        assert msg.id == 0 and len(msg.colors) == 0
        assert (msg.pose.orientation.w, msg.pose.position.x) == (1.0, 0.0)
        assert (msg.scale.x, msg.scale.y, msg.scale.z) == (1.0, 1.0, 1.0)
        assert msg.text == "" and msg.mesh_resource == "" and len(msg.uv_coordinates) == 0
        seen.add(msg.ns)
    assert seen == {"biceps", "triceps", "slider"}


def test_volume_ratio_says_which_update_computed_it(ros):
    """While meshes are skipped the last volume ratio stays (the keys do not change),
    and ``volume_ratio_stamp`` names the update whose mesh it comes from."""
    node, mrec, drec = started(ros)
    ros.send(drec, FLEX, 70.0)                          # with a marker subscriber: meshes
    first = values(diag_for(drec, to_stamp(70.0))["muscle_node: biceps"])
    assert first["volume_ratio_stamp"] == "70.000000000"
    assert 0.5 < float(first["volume_ratio"]) < 2.0
    # 0.01 Hz: the next marker update is due 100 s of message time later, and the
    # held-back posture goes out only after 100 s without input: no mesh in this test
    assert node.set_parameters([Parameter("max_marker_rate", value=0.01)])[0].successful
    meshes_before, lines_before = node.stats.mesh_updates, node.stats.line_updates
    sent = ros.send(drec, {"elbow_flexion": 1.25}, 70.1)
    assert node.stats.mesh_updates == meshes_before
    assert lines_before + 1 <= node.stats.line_updates <= lines_before + sent
    arr = [a for a in drec.snapshot() if (a.header.stamp.sec, a.header.stamp.nanosec)
           == to_stamp(70.1)][-1]
    second = values({s.name: s for s in arr.status}["muscle_node: biceps"])
    assert list(second) == list(first)                  # the same keys, in the same order
    assert second["volume_ratio"] == first["volume_ratio"]
    assert second["volume_ratio_stamp"] == "70.000000000"   # older than the array's stamp
    assert (arr.header.stamp.sec, arr.header.stamp.nanosec) == (70, 100_000_000)
    assert second["length"] != first["length"]
    # the next mesh brings a fresh ratio with its own stamp
    assert node.set_parameters([Parameter("max_marker_rate", value=0.0)])[0].successful
    ros.send(drec, {"elbow_flexion": 1.3}, 70.2)
    third = values(diag_for(drec, to_stamp(70.2))["muscle_node: biceps"])
    assert third["volume_ratio_stamp"] == "70.200000000"
    assert third["volume_ratio"] != first["volume_ratio"]
