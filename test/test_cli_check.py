"""Tests of ``muscle-ros check``: summary and exit 0, or every problem on stderr and exit 1.

In-process through ``muscle_ros.cli.main`` (with capsys) and once as a subprocess
(``python -m muscle_ros.cli``, so the test does not depend on the venv's script path).
Fixture scenes: test/data/scenes/small_arm.yaml and bad_misspelt_bone.yaml. The
lookup of the installed bundled scene runs against an install tree built in a
temporary folder (``setup.py install --prefix``, offline). No ROS needed.
"""
import os
import pathlib
import re
import shutil
import subprocess
import sys
from textwrap import dedent

import pytest

from muscle_ros.cli import main

HERE = pathlib.Path(__file__).resolve().parent
SCENES = HERE / "data" / "scenes"
REPO = HERE.parent
ARM = REPO / "config" / "arm.yaml"

VALID = dedent("""\
    frame_id: base_link
    skeleton:
      bones: [torso, humerus, forearm]
      joints:
        - name: shoulder
          type: revolute
          parent: torso
          child: humerus
          origin: {xyz: [0.0, -0.2, 0.4]}
          axis: [0, 1, 0]
          limit: {lower: -1.0, upper: 3.0}
        - {name: elbow, type: continuous, parent: humerus, child: forearm,
           origin: {xyz: [0.0, 0.0, -0.3]}, axis: [0, 1, 0]}
    muscles:
      - name: biceps
        nodes:
          - {position: [0.0, -0.2, 0.40], bone: torso}
          - {position: [0.03, -0.2, 0.25], bone: humerus}
          - {position: [0.03, -0.2, 0.12], bones: {humerus: 1, forearm: 1}}
          - {position: [0.01, -0.2, 0.05], bone: forearm}
        segments: [{tendon: true}, {}, {tendon: true}]
      - name: triceps
        nodes:
          - {position: [-0.02, -0.2, 0.38], bone: humerus}
          - {position: [-0.03, -0.2, 0.22], bone: humerus}
          - {position: [-0.02, -0.2, 0.08], bone: forearm}
    fields:
      - {name: humerus_shaft, shape: capsule, effect: repel, bone: humerus,
         centre: [0.0, -0.2, 0.25], radius: 0.015, half_length: 0.12}
      - {name: chest, shape: ellipsoid, effect: attract, bone: torso,
         centre: [0.0, 0.0, 0.3], radii: [0.12, 0.1, 0.2], muscles: [biceps]}
    """)

MISSPELT = VALID.replace("- {position: [0.03, -0.2, 0.25], bone: humerus}",
                         "- {position: [0.03, -0.2, 0.25], bone: humerous}")


def run_check(capsys, path):
    code = main(["check", str(path)])
    out, err = capsys.readouterr()
    return code, out, err


def section(out: str, title: str) -> list[str]:
    """The indented lines under ``title (n):`` in the summary."""
    lines = out.splitlines()
    (start,) = [i for i, line in enumerate(lines) if line.startswith(f"{title} (")]
    body = []
    for line in lines[start + 1:]:
        if not line.startswith("  "):
            break
        body.append(line.strip())
    return body


def count(out: str, title: str) -> int:
    m = re.search(rf"^{title} \((\d+)\):", out, re.M)
    assert m, f"no '{title} (n):' line in\n{out}"
    return int(m.group(1))


# ----------------------------------------------------------------------------
# (a) a valid scene: exit 0 and a summary
# ----------------------------------------------------------------------------
def test_check_valid_scene_prints_the_summary(tmp_path, capsys):
    path = tmp_path / "scene.yaml"
    path.write_text(VALID, encoding="utf-8")
    code, out, err = run_check(capsys, path)
    assert code == 0, err
    assert err == ""
    lines = out.splitlines()
    assert lines[0] == f"scene {path}: OK"
    assert "frame_id: base_link" in lines
    assert re.search(r"^solver: quasi_static, tolerance \S+, max 60 iterations$", out, re.M)
    assert "bones (3): torso, humerus, forearm" in lines
    # joints: name, type, parent -> child, limits when finite
    assert count(out, "joints") == 2
    shoulder, elbow = section(out, "joints")
    assert re.fullmatch(r"shoulder\s+revolute\s+torso -> humerus axis \[0\.0, 1\.0, 0\.0\] \[-1, 3\]",
                        shoulder), shoulder
    assert re.fullmatch(r"elbow\s+continuous\s+humerus -> forearm axis \[0\.0, 1\.0, 0\.0\]", elbow), elbow
    # muscles with node counts
    assert count(out, "muscles") == 2
    biceps, triceps = section(out, "muscles")
    assert re.match(r"biceps\s+4 nodes \(2 dynamic\), 2 tendon segments, authored length 0\.\d{3} m, "
                    r"mesh fusiform$", biceps), biceps
    assert re.match(r"triceps\s+3 nodes \(1 dynamic\), 0 tendon segments, ", triceps), triceps
    # fields
    assert count(out, "fields") == 2
    shaft, chest = section(out, "fields")
    assert re.fullmatch(r"humerus_shaft\s+repel\s+capsule\s+on humerus, acts on all muscles", shaft), shaft
    assert re.fullmatch(r"chest\s+attract\s+ellipsoid\s+on torso, acts on biceps", chest), chest


def test_check_fixture_scene(capsys):
    code, out, err = run_check(capsys, SCENES / "small_arm.yaml")
    assert code == 0, err
    assert "bones (3): torso, humerus, forearm" in out
    assert [line.split()[0] for line in section(out, "joints")] == ["shoulder", "elbow"]
    assert [(line.split()[0], int(line.split()[1])) for line in section(out, "muscles")] == [
        ("biceps", 4), ("triceps", 3)]
    assert [line.split()[0] for line in section(out, "fields")] == ["humerus_shaft", "chest"]


def test_check_scene_without_fields(tmp_path, capsys):
    path = tmp_path / "scene.yaml"
    path.write_text(VALID.split("fields:")[0], encoding="utf-8")
    code, out, _ = run_check(capsys, path)
    assert code == 0
    assert count(out, "fields") == 0 and section(out, "fields") == []


# ----------------------------------------------------------------------------
# (b) a scene with problems: exit 1, every problem on stderr
# ----------------------------------------------------------------------------
def test_check_misspelt_bone(tmp_path, capsys):
    path = tmp_path / "scene.yaml"
    path.write_text(MISSPELT, encoding="utf-8")
    code, out, err = run_check(capsys, path)
    assert code == 1
    assert out == ""
    assert err.splitlines() == [
        f"{path}: 1 problem(s) in scene",
        "  muscles[0].nodes[1].bone: unknown bone 'humerous'; did you mean 'humerus'?",
    ]


def test_check_misspelt_bone_fixture(capsys):
    code, out, err = run_check(capsys, SCENES / "bad_misspelt_bone.yaml")
    assert code == 1 and out == ""
    assert "muscles[0].nodes[1].bone: unknown bone 'humerous'; did you mean 'humerus'?" in err


def test_check_lists_every_problem(tmp_path, capsys):
    path = tmp_path / "scene.yaml"
    path.write_text(MISSPELT.replace("type: continuous", "type: continous")
                    .replace("shape: capsule", "shpe: capsule"), encoding="utf-8")
    code, out, err = run_check(capsys, path)
    assert code == 1 and out == ""
    assert "joints[1].type: unknown value 'continous'; did you mean 'continuous'?" in err
    assert "muscles[0].nodes[1].bone: unknown bone 'humerous'; did you mean 'humerus'?" in err
    assert "fields[0].shpe: unknown key 'shpe'; did you mean 'shape'?" in err
    assert "fields[0].shape: missing required key 'shape'" in err
    n = int(re.match(rf"{re.escape(str(path))}: (\d+) problem\(s\) in scene", err).group(1))
    assert n == len(err.strip().splitlines()) - 1 >= 4


def test_check_yaml_syntax_error(tmp_path, capsys):
    path = tmp_path / "scene.yaml"
    path.write_text("skeleton: [torso, humerus\nmuscles: []\n", encoding="utf-8")
    code, out, err = run_check(capsys, path)
    assert code == 1 and out == ""
    assert "  line 2, column 8: invalid YAML: " in err


def test_check_missing_file(tmp_path, capsys):
    path = tmp_path / "nope.yaml"
    code, out, err = run_check(capsys, path)
    assert code == 1 and out == ""
    assert err.strip().splitlines() == [f"{path}: 1 problem(s) in scene",
                                        "  cannot read scene file: No such file or directory"]


# ----------------------------------------------------------------------------
# (b2) check compiles the scene, opens its files and updates it at rest
# ----------------------------------------------------------------------------
def test_check_reports_the_update_at_rest(tmp_path, capsys):
    path = tmp_path / "scene.yaml"
    path.write_text(VALID, encoding="utf-8")
    code, out, err = run_check(capsys, path)
    assert code == 0, err
    assert re.search(r"^update at rest: converged in \d+ iterations, largest residual \S+; "
                     r"7 nodes, \d+ mesh vertices$", out.splitlines()[-1]), out


def test_check_fails_on_a_scene_that_validates_but_does_not_update_at_rest(tmp_path, capsys):
    """Every value is within its documented range, the file reads, and the scene
    compiles, but its rest line cannot be relaxed (a near-rigid tendon pulling a belly of
    no stiffness at full pretension): check exits 1 with the reason, no traceback."""
    text = VALID.replace("segments: [{tendon: true}, {}, {tendon: true}]",
                         "pretension: 1000.0\n    segments: [{tendon: true, stiffness: 1.0e+9}, "
                         "{stiffness: 1.0e-300}, {tendon: true, stiffness: 1.0e+9}]")
    assert text != VALID
    path = tmp_path / "scene.yaml"
    path.write_text(text, encoding="utf-8")
    from muscle_ros.io.scene_file import load_scene_file
    load_scene_file(path)                                    # it validates
    code, out, err = run_check(capsys, path)
    assert code == 1 and out == ""
    assert err.splitlines()[0] == f"{path}: 1 problem(s) in scene"
    assert "the update at the rest posture did not converge" in err
    assert "Traceback" not in err


def test_check_fails_on_a_dynamic_end_node_with_its_path(tmp_path, capsys):
    """A dynamic end node used to pass check and fail when the scene was compiled."""
    path = tmp_path / "scene.yaml"
    path.write_text(VALID.replace("- {position: [0.0, -0.2, 0.40], bone: torso}",
                                  "- {position: [0.0, -0.2, 0.40], bone: torso, dynamic: true}"),
                    encoding="utf-8")
    code, out, err = run_check(capsys, path)
    assert code == 1 and out == ""
    assert "  muscles[0].nodes[0].dynamic: an end node (the first or last of a muscle) cannot " \
           "be dynamic" in err


def test_check_opens_the_mesh_files(tmp_path, capsys):
    (tmp_path / "triceps.stl").write_bytes(b"\x00" * 200)
    path = tmp_path / "scene.yaml"
    path.write_text(VALID.replace("      - {position: [-0.02, -0.2, 0.08], bone: forearm}\n",
                                  "      - {position: [-0.02, -0.2, 0.08], bone: forearm}\n"
                                  "    mesh: {file: triceps.stl}\n"), encoding="utf-8")
    code, out, err = run_check(capsys, path)
    assert code == 1 and out == ""
    assert "  muscles[1].mesh.file: cannot use mesh file 'triceps.stl': not a valid STL file" in err
    assert "charset" not in err and "Traceback" not in err


# ----------------------------------------------------------------------------
# (c) as a subprocess: the exit status
# ----------------------------------------------------------------------------
def _cli(*args):
    return subprocess.run([sys.executable, "-m", "muscle_ros.cli", *args], capture_output=True,
                          text=True, timeout=120, cwd=REPO)


def test_check_subprocess_exit_status(tmp_path):
    good, bad = tmp_path / "good.yaml", tmp_path / "bad.yaml"
    good.write_text(VALID, encoding="utf-8")
    bad.write_text(MISSPELT, encoding="utf-8")
    ok = _cli("check", str(good))
    assert ok.returncode == 0, ok.stderr
    assert "muscles (2):" in ok.stdout and ok.stderr == ""
    fail = _cli("check", str(bad))
    assert fail.returncode == 1
    assert fail.stdout == ""
    assert "muscles[0].nodes[1].bone: unknown bone 'humerous'; did you mean 'humerus'?" in fail.stderr
    assert "Traceback" not in fail.stderr


def test_check_subprocess_usage_error():
    res = _cli("check", "a.yaml", "b.yaml")
    assert res.returncode == 2                      # argparse
    assert "unrecognized arguments: b.yaml" in res.stderr


# ----------------------------------------------------------------------------
# The bundled arm scene (config/arm.yaml) in the source tree
# ----------------------------------------------------------------------------
def test_check_bundled_arm_scene(capsys):
    code, out, err = run_check(capsys, ARM)
    assert code == 0, err
    assert count(out, "muscles") == 10
    muscles = section(out, "muscles")
    assert len(muscles) == 10
    for line in muscles:
        assert re.match(r"\S+\s+\d+ nodes \(\d+ dynamic\)", line), line
    assert len({line.split()[0] for line in muscles}) == 10
    # with no argument, check uses the bundled scene
    assert main(["check"]) == 0
    default_out, _ = capsys.readouterr()
    assert section(default_out, "muscles") == muscles


# ----------------------------------------------------------------------------
# The installed bundled scene: an install tree built here, run as a subprocess
# ----------------------------------------------------------------------------
INSTALL_INPUTS = ("setup.py", "setup.cfg", "package.xml", "LICENSE", "README.md", "resource", "config",
                  "launch", "rviz", "muscle_ros")


@pytest.fixture
def installed(tmp_path):
    """``setup.py install --prefix`` (what colcon runs for an ament_python package) of a
    copy of this source tree into ``tmp_path/install``; returns (prefix, site-packages)."""
    src = tmp_path / "src"
    src.mkdir()
    for name in INSTALL_INPUTS:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(REPO / name, src / name)
    prefix = tmp_path / "install"
    res = subprocess.run([sys.executable, "setup.py", "-q", "install", "--prefix", str(prefix),
                          "--single-version-externally-managed",
                          "--record", str(tmp_path / "record.txt")],
                         cwd=src, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    (site,) = prefix.glob("lib/python*/site-packages")
    assert (prefix / "share" / "muscle_ros" / "config" / "arm.yaml").is_file()
    return prefix, site


def _installed_check(site, cwd, ament=None, sys_prefix=None):
    """``muscle-ros check`` (no scene argument) from the installed copy only; the first
    stdout line is the file the package was imported from."""
    env = {k: v for k, v in os.environ.items() if k not in ("AMENT_PREFIX_PATH", "PYTHONPATH")}
    env["PYTHONPATH"] = str(site)
    if ament is not None:
        env["AMENT_PREFIX_PATH"] = os.pathsep.join(str(p) for p in ament)
    code = ("import sys\n"
            + (f"sys.prefix = {str(sys_prefix)!r}\n" if sys_prefix else "")
            + "import muscle_ros.cli\nprint(muscle_ros.cli.__file__)\n"
              "sys.exit(muscle_ros.cli.main(['check']))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=cwd, env=env)
    imported, _, out = res.stdout.partition("\n")
    assert pathlib.Path(imported).is_relative_to(site), imported   # not the source tree
    return res.returncode, out, res.stderr


def main_check_text(path) -> str:
    """What ``check`` prints for ``path`` in this process."""
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["check", str(path)]) == 0
    return buf.getvalue()


def test_check_without_argument_uses_the_installed_scene(installed, tmp_path):
    prefix, site = installed
    code, out, err = _installed_check(site, cwd=tmp_path)
    assert code == 0, err
    arm = prefix / "share" / "muscle_ros" / "config" / "arm.yaml"
    assert out.splitlines()[0] == f"scene {arm}: OK"
    assert count(out, "muscles") == 10
    assert out.split("\n", 1)[1] == main_check_text(ARM).split("\n", 1)[1]


def test_check_without_argument_finds_the_scene_through_the_ament_prefix_path(installed, tmp_path):
    """A colcon workspace keeps the share folder under another prefix on AMENT_PREFIX_PATH."""
    prefix, site = installed
    shutil.rmtree(prefix / "share" / "muscle_ros")
    other = tmp_path / "ws" / "install" / "muscle_ros"
    share = other / "share" / "muscle_ros" / "config"
    share.mkdir(parents=True)
    (share / "arm.yaml").write_text(VALID, encoding="utf-8")
    code, out, err = _installed_check(site, cwd=tmp_path, ament=[tmp_path / "nothing", other])
    assert code == 0, err
    assert out.splitlines()[0] == f"scene {share / 'arm.yaml'}: OK"
    assert [line.split()[0] for line in section(out, "muscles")] == ["biceps", "triceps"]


def test_check_without_argument_and_without_bundled_scene_is_an_error_message(installed,
                                                                              tmp_path):
    prefix, site = installed
    shutil.rmtree(prefix / "share" / "muscle_ros")
    code, out, err = _installed_check(site, cwd=tmp_path, ament=[tmp_path / "nothing"],
                                      sys_prefix=tmp_path / "env")
    assert code == 1 and out == ""
    assert err.startswith("muscle-ros check: bundled scene 'arm.yaml' not found (looked in ")
    assert str(prefix / "share" / "muscle_ros" / "config" / "arm.yaml") in err
    assert str(tmp_path / "nothing" / "share" / "muscle_ros" / "config" / "arm.yaml") in err
    assert "Traceback" not in err


def test_install_tree_has_the_launch_file_rviz_config_and_layout(installed):
    """What a colcon install of this package puts under share/muscle_ros."""
    prefix, _ = installed
    share = prefix / "share" / "muscle_ros"
    expected = {"package.xml", "LICENSE", "README.md", "launch/muscle_node.launch.py",
                "rviz/muscle_ros.rviz", "config/muscle_node.yaml", "config/arm.yaml",
                "config/foxglove_layout.json"}
    for pattern in ("config/*.yaml", "config/*.xml", "config/*.json", "launch/*.py", "rviz/*.rviz"):
        expected |= {str(p.relative_to(REPO)) for p in REPO.glob(pattern)}
    present = {str(p.relative_to(share)) for p in share.rglob("*") if p.is_file()}
    assert expected <= present, sorted(expected - present)
    for rel in expected:
        assert (share / rel).read_bytes() == (REPO / rel).read_bytes(), rel
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "muscle_ros").is_file()
    assert (prefix / "lib" / "muscle_ros" / "muscle_node").is_file()
