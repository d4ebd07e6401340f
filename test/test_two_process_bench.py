"""The two-process stage's open and closed loops, reduced: figures present and sane
(no timing is asserted)."""
from __future__ import annotations

import math

import pytest

from conftest import TEST_SCENE


def test_open_and_closed_loop_report_their_figures(tmp_path, monkeypatch):
    pytest.importorskip("rclpy")
    from muscle_ros.bench.two_process import Session, _line, _node_env
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    assert _node_env("off")["MUSCLE_ROS_DDS_PROFILE"] == "off"
    assert "MUSCLE_ROS_DDS_PROFILE" not in _node_env("on")
    scene = tmp_path / "scene.yaml"
    scene.write_text(TEST_SCENE)
    s = Session(str(scene), "on")
    try:
        s.markers(True)
        s.settle(True, n=3)
        r = s.open_loop(20.0, 1.0, markers=True)
        closed = s.closed_loop(True, updates=5, warmup=2)
    finally:
        s.close()
    assert r["sent"] == 20 and 0 < r["processed"] <= 1 and 0 <= r["complete"] <= 1
    for k in ("median_ms", "p99_ms", "longest_gap_ms", "sets_per_s", "bytes_per_s"):
        assert math.isfinite(r[k]) and r[k] > 0, k
    assert closed["sent"] == 5 and closed["lost"] < 5 and closed["rate"] > 0
    r["muscles"] = closed["muscles"] = 3
    assert "open 20 Hz" in _line(r) and "closed loop" in _line(closed)
