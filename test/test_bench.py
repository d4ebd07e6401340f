"""The benchmark stages run at reduced size and report finite figures; the same-run
baseline times both revisions; the synthetic motions are what they say.

Nothing here asserts a time: only the structure of the report and finiteness.
"""
import math
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from muscle_ros import Scene
from muscle_ros.bench import STAGES, machine, run_bench
from muscle_ros.bench import baseline as bl
from muscle_ros.bench.mesh import Setup
from muscle_ros.cli import main
from muscle_ros.synthetic import (elbow_sweep, line_scene_yaml, mesh_scene_yaml,
                                  smooth_motion)


@pytest.fixture
def line_scene(tmp_path):
    p = tmp_path / "lines.yaml"
    p.write_text(line_scene_yaml(3, nodes=6))
    return str(p)


@pytest.fixture
def mesh_scene(tmp_path):
    p = tmp_path / "mesh.yaml"
    p.write_text(mesh_scene_yaml(2, rings=8, sides=6))
    return str(p)


def _in_git_checkout():
    if shutil.which("git") is None:
        return False
    r = subprocess.run(["git", "-C", bl.package_root(), "rev-parse", "HEAD"],
                       capture_output=True)
    return r.returncode == 0


needs_git = pytest.mark.skipif(not _in_git_checkout(), reason="not a git checkout")


# ----------------------------------------------------------------------------
# motions and labels
# ----------------------------------------------------------------------------
def test_elbow_sweep_goes_up_to_130_deg_and_back_in_small_steps(line_scene):
    sc = Scene.from_file(line_scene)
    mot = elbow_sweep(sc, 2000)
    assert len(mot) == 2000 and all(list(p) == ["elbow"] for p in mot)
    q = np.degrees([p["elbow"] for p in mot])
    top = int(np.argmax(q))
    assert q[0] == 0.0 and q[top] == pytest.approx(130.0)
    assert np.all(np.diff(q[:top + 1]) > 0) and np.all(np.diff(q[top:]) < 0)
    assert np.abs(np.diff(q)).max() < 0.2                       # fine steps
    assert abs(q[-1] - q[0]) < 0.2                              # repeats without a jump


def test_smooth_motion_moves_every_driven_joint_within_its_limits():
    sc = Scene.from_yaml(line_scene_yaml(1))
    mot = smooth_motion(sc, 300, seed=2)
    q = np.array([p["elbow"] for p in mot])
    assert 0.0 <= q.min() < q.max() <= 2.4 and np.abs(np.diff(q)).max() < 0.05


def test_machine_label_names_cpu_cores_and_versions():
    label = machine()
    assert "cores" in label and "Python" in label and "numpy" in label and "numba" in label


# ----------------------------------------------------------------------------
# one smoke run per stage
# ----------------------------------------------------------------------------
def test_stages_are_the_seven_of_the_cli():
    assert STAGES == ("lines", "mesh", "markers", "node", "two-process", "accuracy", "process",
                      "volumes")
    with pytest.raises(ValueError, match="unknown stages"):
        run_bench("x.yaml", stages=("line",), out=lambda s: None)


def test_lines_stage_with_a_muscle_subset_and_the_elbow_sweep(line_scene, capsys):
    assert main(["bench", line_scene, "--stage", "lines", "--quick", "--postures", "20",
                 "--muscles", "m0,m2", "--motion", "elbow-sweep"]) == 0
    out = capsys.readouterr().out
    assert "2 muscles" in out and "(muscles m0, m2)" in out
    assert "20 postures of the elbow-sweep motion" in out
    med = float(re.search(r"per posture median\s+([0-9.]+) us", out).group(1))
    assert math.isfinite(med) and med > 0


def test_lines_stage_refuses_an_unknown_muscle(line_scene, capsys):
    assert main(["bench", line_scene, "--stage", "lines", "--quick",
                 "--muscles", "m0,biceps"]) == 1
    assert "biceps" in capsys.readouterr().err


def test_mesh_stage_times_updates_and_lbs_and_reports_volumes(mesh_scene):
    lines = []
    res = run_bench(mesh_scene, postures=24, quick=True, out=lines.append, stages=("mesh",))
    text = "\n".join(lines)
    for words in ("with meshes", "action lines only", "volume / rest volume", "LBS sparse",
                  "LBS einsum", "cost versus vertex count", "helix"):
        assert words in text
    m = res["mesh"]
    assert np.isfinite(m["full"]).all() and np.isfinite(m["lines_only"]).all()
    assert all(math.isfinite(r) and r > 0 for r in m["synthetic"]["ratio"].values())
    lo, hi = m["volumes"]["rest", "exact"]
    assert lo == pytest.approx(1.0, abs=1e-6) and hi == pytest.approx(1.0, abs=1e-6)
    hx = m["synthetic"]["helix"]
    for method in ("projection", "rotation", "reflection"):       # finer sampling, closer
        assert hx[method, 8] > hx[method, 16] > hx[method, 32] >= 0.0


def test_mesh_setup_deforms_what_the_update_returns():
    """The mesh stage times the public pieces; they must give the update's own vertices."""
    s = Setup(3, 8, 6)
    r = s.posture({"elbow": 1.1})
    ours = s.ours("volume")
    want = np.concatenate([m.vertices for m in r])
    np.testing.assert_allclose(ours, want, atol=1e-12)
    assert s.lbs_sparse().shape == want.shape
    np.testing.assert_allclose(s.lbs_sparse(), s.lbs_einsum(), atol=1e-12)


def test_accuracy_stage_prints_the_error_table():
    lines = []
    res = run_bench("unused.yaml", quick=True, out=lines.append, stages=("accuracy",))
    text = "\n".join(lines)
    assert "Relative length error" in text and "Solver tolerance sweep" in text
    for sw in res["accuracy"]["nodes"]:
        assert np.isfinite(sw.error).all() and (sw.error > 0).all()


def test_markers_stage_compares_the_codec_with_rclpy():
    pytest.importorskip("rclpy")
    from muscle_ros.bench import markers
    lines = []
    r = markers.run(n_points=300, repeats=2, out=lines.append)
    assert "ratio rclpy / codec" in lines[-1]
    assert math.isfinite(r["ratio"]) and r["ratio"] > 0 and r["bytes"] > 300 * 12


def test_node_stage_reduced(line_scene):
    pytest.importorskip("rclpy")
    from muscle_ros.bench.node import run_node_bench
    import io
    buf = io.StringIO()
    res = run_node_bench(line_scene, updates=15, warmup=3, flood_sec=0.3, stream=buf)
    assert [r["markers"] for r in res] == [True, False]
    for r in res:
        assert r["muscles"] == 3
        for k in ("closed_loop_rate", "latency_median_ms", "latency_p99_ms",
                  "flood_update_rate"):
            assert math.isfinite(r[k]) and r[k] > 0
    assert "ros: " in buf.getvalue() and "closed loop" in buf.getvalue()


def test_two_process_stage_reduced(line_scene):
    pytest.importorskip("rclpy")
    from muscle_ros.bench.two_process import measure
    r = measure(line_scene, markers=False, updates=15, warmup=3)
    assert r["muscles"] == 3 and r["lost"] < 15
    for k in ("rate", "median_ms", "p99_ms"):
        assert math.isfinite(r[k]) and r[k] > 0


# ----------------------------------------------------------------------------
# same-run baseline
# ----------------------------------------------------------------------------
@needs_git
def test_baseline_checkout_exports_a_revision_and_removes_it():
    with bl.checkout("HEAD") as (root, label):
        assert os.path.isfile(os.path.join(root, "muscle_ros", "__init__.py"))
        assert label.startswith("HEAD (")
    assert not os.path.exists(root)
    with pytest.raises(ValueError, match="neither a directory nor a git revision"):
        with bl.checkout("no-such-revision-xyz"):
            pass


@needs_git
def test_baseline_head_prints_both_medians_and_a_finite_ratio(line_scene, capsys):
    assert main(["bench", line_scene, "--stage", "lines", "--quick", "--postures", "12",
                 "--motion", "elbow-sweep", "--baseline", "HEAD", "--rounds", "2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("machine: ")
    block = out[out.index("same-run baseline"):]
    assert "2 alternating rounds of 12 postures" in block
    cur = re.search(r"current +\(.*\) +median +([0-9.]+) us", block)
    base = re.search(r"baseline \(HEAD \(\w+\)\) +median +([0-9.]+) us", block)
    ratio = re.search(r"ratio current / baseline \(medians\): ([0-9.]+)", block)
    assert cur and base and ratio
    c, b, q = float(cur.group(1)), float(base.group(1)), float(ratio.group(1))
    assert all(math.isfinite(v) and v > 0 for v in (c, b, q))
    assert q == pytest.approx(c / b, rel=0.02)


def test_baseline_directory_times_both_with_and_without_meshes(mesh_scene):
    sc = Scene.from_file(mesh_scene)
    mot = elbow_sweep(sc, 6)
    for meshes in (False, True):
        r = bl.compare(bl.package_root(), mesh_scene, mot, meshes=meshes, rounds=2)
        assert r["current"].shape == r["baseline"].shape == (12,)
        assert np.isfinite(r["current"]).all() and np.isfinite(r["baseline"]).all()
        assert math.isfinite(r["ratio"]) and r["ratio"] > 0


def test_baseline_refuses_a_directory_without_the_package(tmp_path, line_scene, capsys):
    assert main(["bench", line_scene, "--stage", "lines", "--quick", "--postures", "5",
                 "--baseline", str(tmp_path)]) == 1
    assert "has no muscle_ros package" in capsys.readouterr().err


def test_process_stage_reports_both_rates_and_their_ratio(tmp_path):
    """The offline stage on the small test arm: process with and without mesh export,
    the live node, the ratio (quick sizes)."""
    pytest.importorskip("rclpy")
    pytest.importorskip("rosbags")
    from conftest import TEST_SCENE

    from muscle_ros.bench import process as stage
    scene = tmp_path / "scene.yaml"
    scene.write_text(TEST_SCENE)
    lines = []
    res = stage.run(str(scene), quick=True, out=lines.append)
    assert res["messages"] == 200 and res["mesh_files"] == 200 * 3
    for key in ("meshes_rate", "plain_rate", "node_rate"):
        assert math.isfinite(res[key]) and res[key] > 0, key
    text = "\n".join(lines)
    assert "process --export-meshes:" in text and "ratio process --export-meshes / live node" \
        in text


def test_volumes_stage_quick(capsys):
    from muscle_ros.io.bundled import bundled_scene_path
    assert main(["bench", bundled_scene_path(), "--stage", "volumes", "--quick"]) == 0
    out = capsys.readouterr().out
    assert "stage volumes: 30 random postures within the joint limits" in out
    for name in ("deltoid_posterior", "twist margin", "history: 10 random postures"):
        assert name in out
    assert re.search(r"frames 0, volume ratio 0$", out, re.M)
