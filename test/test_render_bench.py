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


ARM_YAML = """
skeleton:
  bones: [upper, fore]
  joints:
    - {name: elbow, type: revolute, parent: upper, child: fore, axis: [0, -1, 0]}
muscles:
  - name: flexor
    nodes:
      - {position: [0.02, 0, 0.20], bone: upper}
      - {position: [0.03, 0, 0.05], bone: upper}
      - {position: [0.03, 0, -0.02], bones: {upper: 0.5, fore: 0.5}}
      - {position: [0.02, 0, -0.12], bone: fore}
    mesh: {belly_radius: 0.015, rings: 24, sides: 12}
    range: {shortening: 0.15, lengthening: 0.15}
  - name: extensor
    nodes:
      - {position: [-0.02, 0, 0.20], bone: upper}
      - {position: [-0.025, 0, 0.11], bone: upper}
      - {position: [-0.02, 0, 0.03], bone: fore}     # behind the elbow, above its axis
    mesh: {belly_radius: 0.012, rings: 24, sides: 12}
    range: {shortening: 0.15, lengthening: 0.15}
"""


def _render_pixels(tmp_path, name, pose, strain):
    import matplotlib.image
    from muscle_ros import Scene
    from muscle_ros.render import render
    scene = Scene.from_yaml(ARM_YAML)
    out = tmp_path / f"{name}.png"
    result = render(scene, pose, str(out), view="side", lines=False, strain=strain,
                    size=(4.0, 5.0), dpi=80)
    return matplotlib.image.imread(out)[..., :3], result, scene


def _tinted(img, channel):
    """Pixels where ``channel`` (0 red, 2 blue) clearly exceeds the other two."""
    others = np.delete(img, channel, axis=-1).max(axis=-1)
    return int(np.count_nonzero(img[..., channel] - others > 0.08))


def test_render_strain_colours_the_meshes_where_the_strain_differs(tmp_path):
    """At a flexed elbow the flexor is shortened (blue) and the extensor lengthened
    (red); at rest neither is, and the plain render is not the strain render."""
    flexed = {"elbow": 1.4}
    strain, res, scene = _render_pixels(tmp_path, "strain", flexed, strain=True)
    plain, _, _ = _render_pixels(tmp_path, "plain", flexed, strain=False)
    rest, _, _ = _render_pixels(tmp_path, "rest", {}, strain=True)
    assert res["flexor"].elongation.min() < 0.95 and res["extensor"].elongation.max() > 1.05
    assert res["flexor"].colors is not None
    assert strain.shape == plain.shape
    assert np.count_nonzero(np.abs(strain - plain).max(axis=-1) > 0.1) > 500
    # the colour bar is in both strain pictures; only the flexed muscles add tint
    assert _tinted(strain, 2) > _tinted(rest, 2) + 200            # shortened flexor
    assert _tinted(strain, 0) > _tinted(rest, 0) + 200            # lengthened extensor
    # render leaves the scene's own option as it was
    assert scene.options.strain_colors is False


def test_render_draws_bones_from_the_update_not_a_second_kinematics_pass(tmp_path,
                                                                         monkeypatch):
    from muscle_ros import Scene
    from muscle_ros.render import render
    scene = Scene.from_yaml(ARM_YAML)
    calls = []
    forward = type(scene.model.skeleton).forward

    def counted(self, q):
        calls.append(1)
        return forward(self, q)

    monkeypatch.setattr(type(scene.model.skeleton), "forward", counted)
    res = render(scene, {"elbow": 0.8}, str(tmp_path / "b.png"), fields=True)
    assert res.bones is not None and res.bone_names == ["upper", "fore"]
    assert len(calls) <= 1          # at most the update's own kinematics
