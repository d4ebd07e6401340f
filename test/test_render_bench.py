"""`muscle-ros render` draws a PNG; `muscle-ros bench` runs and prints its figures."""
import struct

import pytest

from muscle_ros.bench import run_bench, synthetic_scene_yaml
from muscle_ros.cli import main
from muscle_ros.render import parse_pose


@pytest.fixture
def scene_file(tmp_path):
    p = tmp_path / "scene.yaml"
    p.write_text(synthetic_scene_yaml(3, nodes=6))
    return p


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def test_render_writes_a_png_of_the_posture(scene_file, tmp_path, capsys):
    out = tmp_path / "r.png"
    assert main(["render", str(scene_file), "--pose", "elbow=45deg", "--out", str(out),
                 "--view", "side", "--lines", "--fields"]) == 0
    w, h = png_size(out)
    assert w > 100 and h > 100


@pytest.mark.parametrize("pose, words", [("elbw=1", "unknown joints ['elbw']"),
                                         ("elbow=abc", "is not a number"),
                                         ("elbow", "expected name=value")])
def test_render_refuses_bad_poses_with_a_reason(scene_file, tmp_path, capsys, pose, words):
    assert main(["render", str(scene_file), "--pose", pose, "--out",
                 str(tmp_path / "x.png")]) == 1
    assert words in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_parse_pose_degrees_and_radians():
    assert parse_pose("a=90deg, b=0.5") == pytest.approx({"a": 1.5707963267948966, "b": 0.5})


def test_bench_runs_and_reports_every_stage_of_the_action_line(scene_file):
    lines = []
    run_bench(str(scene_file), postures=30, quick=True, out=lines.append, stages=("lines",))
    text = "\n".join(lines)
    for stage in ("kinematics", "behaviours", "fields", "solve", "total", "machine:"):
        assert stage in text
    assert "scaling" in text
