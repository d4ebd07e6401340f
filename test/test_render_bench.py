"""`muscle-ros render` draws a PNG; `muscle-ros bench` runs and prints its figures."""
import struct

import numpy as np
import pytest

from muscle_ros.bench import run_bench
from muscle_ros.cli import main
from muscle_ros.render import parse_pose
from muscle_ros.synthetic import line_scene_yaml


@pytest.fixture
def scene_file(tmp_path):
    p = tmp_path / "scene.yaml"
    p.write_text(line_scene_yaml(3, nodes=6))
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


def test_bench_lines_reports_the_update_cost_and_its_scaling(scene_file):
    lines = []
    res = run_bench(str(scene_file), postures=30, quick=True, out=lines.append,
                    stages=("lines",))
    text = "\n".join(lines)
    assert text.startswith("machine: ") and "cores" in text and "numpy" in text
    for words in ("Scene.update, meshes=False", "per posture median", "p10", "p90",
                  "Newton iterations per posture", "scaling"):
        assert words in text
    assert "OpenSim" not in text and "MuJoCo" not in text      # never quoted, only measured
    u = res["lines"]["seconds"]
    assert u.shape == (30,) and np.isfinite(u).all() and (u > 0).all()
    assert [n for n, _, _ in res["lines"]["scaling"]] == [1, 5]
