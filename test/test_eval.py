"""`muscle-ros eval`: a motion CSV through the model, one row per posture and muscle."""
import csv
import textwrap

import numpy as np
import pytest

from muscle_ros.cli import main
from muscle_ros import Scene

SCENE = textwrap.dedent("""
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
          - {position: [0.02, 0, -0.08], bone: fore}
      - name: extensor
        nodes:
          - {position: [-0.02, 0, 0.20], bone: upper}
          - {position: [-0.025, 0, 0.0], bones: {upper: 0.5, fore: 0.5}}
          - {position: [-0.02, 0, -0.05], bone: fore}
    """)


@pytest.fixture
def files(tmp_path):
    scene = tmp_path / "scene.yaml"
    scene.write_text(SCENE)
    motion = tmp_path / "motion.csv"
    q = np.linspace(0.0, 1.5, 7)
    motion.write_text("t,elbow\n" + "".join(f"{i * 0.1:.1f},{v:.6f}\n" for i, v in enumerate(q)))
    return scene, motion, q


def read(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_eval_writes_one_row_per_posture_and_muscle(files, tmp_path):
    scene, motion, q = files
    out = tmp_path / "out.csv"
    assert main(["eval", str(scene), "--motion", str(motion), "--out", str(out), "--quiet"]) == 0
    rows = read(out)
    assert list(rows[0]) == ["t", "muscle", "length", "elongation_min", "elongation_max",
                             "volume_ratio"]
    assert len(rows) == 2 * len(q)
    assert [r["muscle"] for r in rows[:2]] == ["flexor", "extensor"]
    # the same numbers as the core gives for the same postures
    sc = Scene.from_yaml(SCENE)
    for i, v in enumerate(q):
        res = sc.update({"elbow": v}, t=i * 0.1)
        for m in ("flexor", "extensor"):
            row = next(r for r in rows if r["muscle"] == m and float(r["t"]) == pytest.approx(i * 0.1))
            assert float(row["length"]) == pytest.approx(res[m].length, abs=1e-6)
            assert float(row["elongation_min"]) == pytest.approx(res[m].elongation.min(), abs=1e-6)
    flex = [float(r["length"]) for r in rows if r["muscle"] == "flexor"]
    assert np.all(np.diff(flex) < 0)                      # flexion shortens the flexor


def test_eval_without_t_uses_the_rate(files, tmp_path):
    scene, _, _ = files
    motion = tmp_path / "m.csv"
    motion.write_text("elbow\n0.0\n0.5\n1.0\n")
    out = tmp_path / "out.csv"
    assert main(["eval", str(scene), "--motion", str(motion), "--out", str(out), "--quiet",
                 "--rate", "10"]) == 0
    ts = sorted({float(r["t"]) for r in read(out)})
    assert ts == pytest.approx([0.0, 0.1, 0.2])


@pytest.mark.parametrize("content, words", [
    ("t,elbw\n0,0\n", "not joints of the scene"),
    ("t,elbow\n0,abc\n", "row 2, column 'elbow'"),
    ("t,elbow\n0\n", "row 2 has 1 cells"),
])
def test_eval_bad_motion_files_name_the_problem(files, tmp_path, capsys, content, words):
    scene, _, _ = files
    motion = tmp_path / "bad.csv"
    motion.write_text(content)
    assert main(["eval", str(scene), "--motion", str(motion), "--out",
                 str(tmp_path / "o.csv"), "--quiet"]) == 1
    assert words in capsys.readouterr().err


def test_eval_cells_take_the_units_of_render_pose(files, tmp_path):
    """A '90deg' cell is 90 degrees, as in ``render --pose``; plain cells are radians."""
    from muscle_ros.render import parse_pose
    scene, _, _ = files
    motion = tmp_path / "deg.csv"
    motion.write_text("t,elbow\n0.0,0\n0.1,45deg\n0.2,1.0\n0.3, 90 DEG\n")
    out = tmp_path / "out.csv"
    assert main(["eval", str(scene), "--motion", str(motion), "--out", str(out), "--quiet"]) == 0
    got = [float(r["length"]) for r in read(out) if r["muscle"] == "flexor"]
    sc = Scene.from_yaml(SCENE)
    q = [0.0, np.pi / 4, 1.0, np.pi / 2]
    assert q[1] == pytest.approx(parse_pose("elbow=45deg")["elbow"])
    want = [sc.update({"elbow": v}, t=0.1 * i)["flexor"].length for i, v in enumerate(q)]
    assert got == pytest.approx(want, abs=1e-6)


@pytest.mark.parametrize("content, words", [
    ("t,elbow\n0,0\n0.2,0.1\n0.1,0.2\n", "row 4, column 't': time goes backwards (0.1 s after 0.2 s)"),
    ("t,elbow\n0,0\nnan,0.1\n", "row 3, column 't': 'nan' is not a finite number"),
    ("t,elbow\n0,0\ninf,0.1\n", "row 3, column 't': 'inf' is not a finite number"),
    ("t,elbow\n0,0\n1deg,0.1\n", "row 3, column 't': '1deg' is not a number"),
    ("t,elbow\n0,90rad\n", "row 2, column 'elbow': '90rad' is not a number (rad or m; '90deg'"),
    ("t,elbow\n0,nandeg\n", "row 2, column 'elbow': 'nandeg' is not a finite number"),
])
def test_eval_refuses_bad_times_and_values_with_their_row(files, tmp_path, capsys, content, words):
    scene, _, _ = files
    motion = tmp_path / "bad.csv"
    motion.write_text(content)
    out = tmp_path / "o.csv"
    assert main(["eval", str(scene), "--motion", str(motion), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
    assert not out.exists()


def test_eval_accepts_a_repeated_time(files, tmp_path):
    scene, _, _ = files
    motion = tmp_path / "same.csv"
    motion.write_text("t,elbow\n0,0\n0.1,0.1\n0.1,0.2\n")
    assert main(["eval", str(scene), "--motion", str(motion), "--out", str(tmp_path / "o.csv"),
                 "--quiet"]) == 0


def test_one_joint_value_parser_for_render_and_eval():
    from muscle_ros.io.units import parse_joint_value
    from muscle_ros.render import parse_pose
    for text in ("90deg", "-12.5 deg", "0.25", "1e-3", "3DEG"):
        assert parse_pose(f"j={text}")["j"] == parse_joint_value(text)
    assert parse_joint_value("180deg") == pytest.approx(np.pi)
    for bad in ("abc", "deg", "nan", "-inf", "1e400deg", ""):
        with pytest.raises(ValueError):
            parse_joint_value(bad)
        with pytest.raises(ValueError):
            parse_pose(f"j={bad}")
