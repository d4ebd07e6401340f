"""``muscle-ros process``: the model over a bag offline, its rosbag2 MCAP output, the
per-frame meshes, determinism, and every bad input as one clear line with nothing
half-written left behind.

The bags are written here with rosbags' Writer (sqlite3 and MCAP storage, as
``ros2 bag record``); the scene is the small test arm of conftest.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import yaml

pytest.importorskip("rosbags")

from conftest import TEST_SCENE, wait_for  # noqa: E402
from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402

from muscle_ros import Scene  # noqa: E402
from muscle_ros.io.bags import BagError  # noqa: E402
from muscle_ros.io.mcap_bag import (DIAGNOSTIC_ARRAY, JOINT_STATE, joint_state_cdr,  # noqa: E402
                                    qos, typestore, write_joint_states)
from muscle_ros.process import diagnostic_array_cdr, process_bag  # noqa: E402
from muscle_ros.ros.diagnostics import MuscleReport  # noqa: E402
from muscle_ros.ros.marker_codec import decode_triangle_list_points  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
JOINTS = ["shoulder_abduction", "shoulder_flexion", "elbow_flexion", "forearm_pronation",
          "slide"]
T0 = 1_700_000_000_000_000_000
PERIOD = 10_000_000                       # ns: 100 Hz


def motion(n):
    s = np.linspace(0.0, 1.0, n)[:, None]
    return np.hstack([0.6 * s, 0.3 * np.sin(3 * s), 2.0 * s, 0.5 * np.cos(2 * s), 0.02 * s])


def record(path, n=40, storage="mcap", bad_at=(), corrupt_at=None):
    """A JointState bag; messages in ``bad_at`` have one position too few (the node
    drops them); the message at ``corrupt_at`` is bytes that are no JointState."""
    q = motion(n)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        c = w.add_connection("/joint_states", JOINT_STATE, typestore=typestore(),
                             offered_qos_profiles=[qos(reliable=False, depth=5)])
        for i in range(n):
            t = T0 + i * PERIOD
            row = q[i][:-1] if i in bad_at else q[i]
            data = joint_state_cdr(t // 10**9, t % 10**9, JOINTS, row)
            if i == corrupt_at:
                data = data[:4] + b"\xff\xff\xff\x7f" + data[8:12]
            w.write(c, t, data)
    return q


@pytest.fixture
def scene_file(tmp_path):
    p = tmp_path / "scene.yaml"
    p.write_text(TEST_SCENE)
    return p


def read_out(path):
    """topic -> [(log time, CDR bytes)] of an output bag, read with rosbags."""
    out = {}
    with Reader(path) as r:
        qos_of = {c.topic: c.ext.offered_qos_profiles for c in r.connections}
        for c, t, data in r.messages():
            out.setdefault(c.topic, []).append((t, bytes(data)))
    return out, qos_of


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_process_writes_inputs_diagnostics_markers_and_meshes(tmp_path, scene_file, storage):
    trimesh = pytest.importorskip("trimesh")
    q = record(tmp_path / "bag", n=40, storage=storage, bad_at={7})
    out = tmp_path / "out.mcap"
    st = process_bag(tmp_path / "bag", out, scene_path=scene_file, marker_rate=25.0,
                     export_meshes=tmp_path / "meshes", progress=False)
    assert (st.messages, st.updates, st.dropped, st.bad_results) == (40, 39, 1, 0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "meshes", "out.mcap",
                                                           "scene.yaml"]
    msgs, offered = read_out(out)
    assert len(msgs["/joint_states"]) == 40 and len(msgs["/muscle_diagnostics"]) == 39
    # 25 Hz of bag time over 0.39 s at 100 Hz: every 4th update, DELETEALL once first
    assert st.marker_sets == 10
    assert len(msgs["/muscle_markers"]) == 1 + 3 * 10 and len(msgs["/muscle_markers_array"]) == 1
    assert offered["/muscle_markers_array"][0].durability.name == "TRANSIENT_LOCAL"
    assert offered["/joint_states"][0].reliability.name == "BEST_EFFORT"
    assert offered["/muscle_diagnostics"][0].reliability.name == "RELIABLE"

    # the same postures through a Scene of our own: lengths to 1e-9 m, meshes, markers
    twin = Scene.from_yaml(TEST_SCENE)
    ts = typestore()
    diags = iter(msgs["/muscle_diagnostics"])
    markers = {}
    for t, data in msgs["/muscle_markers"][1:]:
        m = ts.deserialize_cdr(data, "visualization_msgs/msg/Marker")
        markers.setdefault(t, {})[m.ns] = data
    frame = 0
    for i in range(40):
        if i == 7:
            continue
        t_ns = T0 + i * PERIOD
        res = twin.update(dict(zip(JOINTS, q[i])), t_ns * 1e-9, meshes=True)
        t_log, data = next(diags)
        assert t_log == t_ns
        arr = ts.deserialize_cdr(data, DIAGNOSTIC_ARRAY)
        assert bytes(ts.serialize_cdr(arr, DIAGNOSTIC_ARRAY)) == data   # valid CDR, exactly
        assert (arr.header.stamp.sec, arr.header.stamp.nanosec) == divmod(t_ns, 10**9)
        for s in arr.status:
            muscle = s.name.removeprefix("muscle_node: ")
            length = float({kv.key: kv.value for kv in s.values}["length"])
            assert abs(length - res[muscle].length) <= 1e-9, (i, muscle)
            assert s.hardware_id == "scene.yaml"
        for name in twin.muscle_names:
            mesh = trimesh.load(tmp_path / "meshes" / name / f"{name}_{frame:06d}.ply",
                                process=False)
            np.testing.assert_allclose(mesh.vertices, res[name].vertices, atol=1e-6)
            np.testing.assert_array_equal(mesh.faces, res[name].triangles)
            if t_ns in markers:
                pts, _ = decode_triangle_list_points(markers[t_ns][name])
                soup = res[name].vertices[res[name].triangles].reshape(-1, 3)
                np.testing.assert_array_equal(pts, soup)
        frame += 1
    assert len(os.listdir(tmp_path / "meshes" / "biceps")) == 39


def test_output_is_rosbag2_mcap_that_mcap_ros2_decodes(tmp_path, scene_file):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    record(tmp_path / "bag", n=12)
    out = tmp_path / "out.mcap"
    process_bag(tmp_path / "bag", out, scene_path=scene_file, progress=False)
    seen = {}
    with open(out, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for ch in reader.get_summary().channels.values():
            assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["history"] == \
                "keep_last"
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
        (meta,) = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        info = yaml.safe_load(meta.metadata["serialized_metadata"])
        assert info["relative_file_paths"] == ["out.mcap"]
        assert {t["topic_metadata"]["name"] for t in info["topics_with_message_count"]} == {
            "/joint_states", "/muscle_diagnostics", "/muscle_markers", "/muscle_markers_array"}
        for schema, channel, _, msg in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg"
            seen[channel.topic] = msg
    assert seen["/muscle_markers"].ns in {"biceps", "triceps", "slider"}
    assert seen["/muscle_diagnostics"].status[0].name.startswith("muscle_node: ")
    assert len(seen["/muscle_markers_array"].markers) == 4      # DELETEALL + 3 muscles


def test_two_runs_give_identical_bytes(tmp_path, scene_file):
    record(tmp_path / "bag", n=30)
    outs = []
    for run in ("a", "b"):
        (tmp_path / run).mkdir()
        outs.append(tmp_path / run / "out.mcap")
        process_bag(tmp_path / "bag", outs[-1], scene_path=scene_file, marker_rate=0.0,
                    export_meshes=tmp_path / run / "meshes", progress=False)
    assert outs[0].read_bytes() == outs[1].read_bytes()
    for name in ("biceps", "slider"):
        for f in sorted(os.listdir(tmp_path / "a" / "meshes" / name)):
            assert (tmp_path / "a" / "meshes" / name / f).read_bytes() == \
                (tmp_path / "b" / "meshes" / name / f).read_bytes()


def test_diagnostic_array_cdr_matches_the_rosbags_serializer():
    ts = typestore()
    reports = [MuscleReport("biceps", "warn", "lengthened to 1.3 x rest length, ü",
                            [("length", "0.31"), ("converged", "1")]),
               MuscleReport("a", "ok", "", []), MuscleReport("bc", "error", "x", [("k", "")])]
    for frame in ("", "w", "world", "base_link_"):
        data = diagnostic_array_cdr(reports, 12, 345, frame, "arm.yaml")
        msg = ts.deserialize_cdr(data, DIAGNOSTIC_ARRAY)
        assert bytes(ts.serialize_cdr(msg, DIAGNOSTIC_ARRAY)) == data
        assert [s.level for s in msg.status] == [1, 0, 2]
        assert msg.status[0].values[0].value == "0.31" and msg.header.frame_id == frame


# ----------------------------------------------------------------------------
# Bad input: exit 1, one line naming the file, nothing written
# ----------------------------------------------------------------------------
def run_cli(*args, timeout=300):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [ROOT] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    return subprocess.run([sys.executable, "-m", "muscle_ros.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env)


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_bad_bags_are_one_line_and_exit_1(tmp_path, scene_file):
    record(tmp_path / "bag", n=10)
    data = (tmp_path / "bag" / "bag.mcap").read_bytes()
    (tmp_path / "truncated.mcap").write_bytes(data[: len(data) // 3])
    ts = typestore()
    with Writer(tmp_path / "strings", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/joint_states", "std_msgs/msg/String", typestore=ts)
        w.write(c, T0, bytes(ts.serialize_cdr(ts.types["std_msgs/msg/String"](data="x"),
                                              "std_msgs/msg/String")))
    cases = [(["truncated.mcap"], "truncated.mcap: cannot be read, truncated or corrupt"),
             (["bag", "--topic", "arm_states"], "bag: no topic 'arm_states' in the bag; its "
                                                "topics: /joint_states"),
             (["strings"], "strings: topic /joint_states holds std_msgs/msg/String, not "
                           "sensor_msgs/msg/JointState"),
             (["nothing_here"], "nothing_here: no such file or directory")]
    for args, words in cases:
        res = run_cli("process", tmp_path / args[0], *args[1:], "--out", tmp_path / "o.mcap",
                      "--scene", scene_file, "--quiet")
        assert res.returncode == 1, res.stderr
        assert words in res.stderr and "Traceback" not in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1, res.stderr
        assert not (tmp_path / "o.mcap").exists() and leftovers(tmp_path) == []


def test_a_corrupt_message_mid_run_leaves_the_old_output_and_no_temporary(tmp_path,
                                                                          scene_file):
    record(tmp_path / "good", n=10)
    record(tmp_path / "bad", n=30, corrupt_at=20)
    out = tmp_path / "o.mcap"
    process_bag(tmp_path / "good", out, scene_path=scene_file, progress=False)
    old = out.read_bytes()
    with pytest.raises(BagError, match="bad: a message on /joint_states is not a valid"):
        process_bag(tmp_path / "bad", out, scene_path=scene_file, progress=False,
                    export_meshes=tmp_path / "meshes")
    assert out.read_bytes() == old
    assert not (tmp_path / "meshes").exists() and leftovers(tmp_path) == []
    res = run_cli("process", tmp_path / "bad", "--out", tmp_path / "new.mcap", "--scene",
                  scene_file, "--quiet")
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    assert "is not a valid sensor_msgs/msg/JointState" in res.stderr
    assert not (tmp_path / "new.mcap").exists() and leftovers(tmp_path) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_leaves_no_output(tmp_path, scene_file, sig):
    n = 3000
    q = motion(n)
    write_joint_states(tmp_path / "long.mcap", T0 + np.arange(n) * PERIOD, JOINTS, q)
    env = dict(os.environ, PYTHONPATH=ROOT)
    proc = subprocess.Popen([sys.executable, "-m", "muscle_ros.cli", "process",
                             str(tmp_path / "long.mcap"), "--out", str(tmp_path / "o.mcap"),
                             "--scene", str(scene_file), "--marker-rate", "0",
                             "--export-meshes", str(tmp_path / "meshes")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        # under way: its temporary mesh frames are being written
        def started():
            for d in tmp_path.iterdir():
                if d.name.startswith(".meshes.") and (d / "biceps").is_dir() \
                        and len(os.listdir(d / "biceps")) > 20:
                    return True
            return False
        assert wait_for(lambda: started() or proc.poll() is not None, timeout=120)
        assert proc.poll() is None, "finished before it could be interrupted"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not (tmp_path / "o.mcap").exists() and not (tmp_path / "meshes").exists()
    assert leftovers(tmp_path) == []


def test_ply_files_read_back_with_trimesh(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    from muscle_ros.io.mesh_export import PlySequence, write_ply
    box = trimesh.creation.box()
    colors = np.tile([0.0, 0.5, 1.0, 1.0], (len(box.vertices), 1))
    write_ply(tmp_path / "box.ply", box.vertices, box.faces, colors)
    back = trimesh.load(tmp_path / "box.ply", process=False)
    np.testing.assert_allclose(back.vertices, box.vertices, atol=1e-6)
    np.testing.assert_array_equal(back.faces, box.faces)
    np.testing.assert_array_equal(back.visual.vertex_colors[0], [0, 128, 255, 255])
    # beyond 16-bit indices: 32-bit ones
    big = np.random.default_rng(0).random((70000, 3))
    tri = np.array([[0, 69999, 35000], [1, 2, 3]])
    write_ply(tmp_path / "big.ply", big, tri)
    np.testing.assert_array_equal(trimesh.load(tmp_path / "big.ply", process=False).faces, tri)
    # a frame sequence: faces cached while the triangles stay, rebuilt when they change
    (tmp_path / "m").mkdir()
    seq = PlySequence(tmp_path, "m")
    seq.write(0, box.vertices, box.faces)
    seq.write(1, box.vertices + 1.0, box.faces)
    seq.write(2, box.vertices, box.faces[::-1].copy())
    for frame, (v, f) in enumerate([(box.vertices, box.faces), (box.vertices + 1.0, box.faces),
                                    (box.vertices, box.faces[::-1])]):
        m = trimesh.load(tmp_path / "m" / f"m_{frame:06d}.ply", process=False)
        np.testing.assert_allclose(m.vertices, v, atol=1e-6)
        np.testing.assert_array_equal(m.faces, f)
    with pytest.raises(ValueError, match="non-finite"):
        seq.write(3, np.full((8, 3), np.nan), box.faces)
    with pytest.raises(ValueError, match="outside"):
        write_ply(tmp_path / "bad.ply", box.vertices, box.faces + 100)
    assert not (tmp_path / "m" / "m_000003.ply").exists() and not (tmp_path / "bad.ply").exists()


def test_the_background_ply_writer_writes_the_same_bytes_and_reports_its_errors(tmp_path):
    from muscle_ros.io.mesh_export import PlySequence, PlyWriter
    rng = np.random.default_rng(1)
    v = rng.random((50, 3))
    tri = rng.integers(0, 50, (80, 3))
    for d in ("a", "b"):
        (tmp_path / d / "m").mkdir(parents=True)
    direct, queued = PlySequence(tmp_path / "a", "m"), PlySequence(tmp_path / "b", "m")
    with PlyWriter(depth=2) as writer:
        for frame in range(6):
            # the caller's array changes after the frame is queued: the file must not
            vf = np.asarray(v + frame, dtype=np.float32)
            direct.write(frame, vf, tri)
            writer.submit([queued.encode(frame, vf, tri)])
            vf += 100.0
    assert writer.files == 6
    for frame in range(6):
        name = f"m/m_{frame:06d}.ply"
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    # a folder that is not there: the thread's OSError comes back to the caller
    missing = PlySequence(tmp_path / "nowhere", "m")
    writer = PlyWriter()
    writer.submit([missing.encode(0, v, tri)])
    with pytest.raises(OSError):
        writer.close()
    # aborted: the thread is gone, nothing more can be queued
    writer = PlyWriter()
    writer.abort()
    with pytest.raises(RuntimeError, match="closed"):
        writer.submit([queued.encode(9, v, tri)])
    assert not (tmp_path / "b" / "m" / "m_000009.ply").exists()


def test_a_bag_naming_none_of_the_scene_joints_is_warned_about(tmp_path, scene_file):
    t = T0 + np.arange(5) * PERIOD
    write_joint_states(tmp_path / "other.mcap", t, ["wrist_x", "wrist_y"], np.zeros((5, 2)))
    res = run_cli("process", tmp_path / "other.mcap", "--out", tmp_path / "o.mcap", "--scene",
                  scene_file, "--quiet")
    assert res.returncode == 0, res.stderr
    assert "5 of 5 JointState messages name none of the scene's joints (the bag has " \
           "wrist_x, wrist_y; the scene drives shoulder_abduction" in res.stderr
    assert "processed 5 JointState messages" in res.stdout


def test_an_interrupt_inside_compiled_code_still_exits_130(monkeypatch, capsys):
    """A Ctrl-C (or SIGTERM) that lands while numba-compiled code calls back into Python
    comes out as a SystemError caused by the KeyboardInterrupt: still an interrupt (exit
    130, the output not written); a SystemError of any other cause is not swallowed."""
    import types

    from muscle_ros import process as P

    def interrupted(*a, **k):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("returned a result with an exception set") from exc

    args = types.SimpleNamespace(bag="in.mcap", out="out.mcap", scene=None, topic=None,
                                 marker_rate=0.0, strain_colors=False, export_meshes=None,
                                 frame_id=None, quiet=True)
    monkeypatch.setattr(P, "process_bag", interrupted)
    assert P.process_main(args) == 130
    assert "interrupted; out.mcap not written" in capsys.readouterr().err

    def broken(*a, **k):
        raise SystemError("something else")
    monkeypatch.setattr(P, "process_bag", broken)
    with pytest.raises(SystemError, match="something else"):
        P.process_main(args)
