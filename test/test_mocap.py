"""``muscle-ros bvh2bag``: a BVH clip -> a rosbag2 bag of JointState messages (MCAP and
sqlite3 storage), read back with rosbags; the angles survive the round trip, the
muscles come out as if the angles were sent live, and bad input leaves no bag."""
import math

import numpy as np
import pytest

from mocap_helpers import (BUNDLED, MIXAMO_MAP, SAMPLE_CLIP, smooth_arm_angles,
                           write_arm_clip)
from muscle_ros.cli import main as cli
from muscle_ros.io.mocap import (bvh_to_bag, clip_joint_states, read_joint_states,
                                 write_joint_states)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip_angles_bvh_bag_angles(tmp_path, storage):
    n = 150
    ang = smooth_arm_angles(n, phase=1.1)
    clip = write_arm_clip(tmp_path / "clip.bvh", ang, n, frame_time=0.01)
    bag = tmp_path / "bag"
    assert cli(["bvh2bag", str(clip), "--map", str(MIXAMO_MAP), "--out", str(bag),
                "--storage", storage]) == 0
    meta = (bag / "metadata.yaml").read_text()
    assert f"storage_identifier: {storage}" in meta and "offered_qos_profiles" in meta
    stamps, names, pos = read_joint_states(bag)
    assert len(stamps) == n
    assert np.array_equal(stamps, np.round((1.0 + np.arange(n) * 0.01) * 1e9).astype(np.int64))
    err = max(np.abs(pos[:, names.index(k)] - v).max() for k, v in ang.items())
    assert err < 1e-6, err


def test_bag_from_a_clip_gives_the_muscle_lengths_of_the_same_angles_live(tmp_path):
    """The end-to-end target: clip -> bvh2bag -> every message of the bag through a scene
    gives the lengths that the same clip's angles sent to a scene live (what play-bvh
    sends) give, to 1e-9 m; and, against the angles the clip was written from (which
    come back to within 1e-14 rad), lengths within the solver's tolerance: a quasi-static
    solve stops once its residual is below the tolerance, so inputs 1e-14 rad apart may
    stop an iteration apart, a few micrometres."""
    from muscle_ros.scene import Scene
    n = 60
    ang = smooth_arm_angles(n, phase=0.4)
    clip = write_arm_clip(tmp_path / "clip.bvh", ang, n, frame_time=1 / 30)
    bag = tmp_path / "bag"
    bvh_to_bag(clip, MIXAMO_MAP, bag)
    stamps, names, pos = read_joint_states(bag)
    sent = clip_joint_states(clip, MIXAMO_MAP)
    from_bag, live, written = (Scene.from_file(BUNDLED) for _ in range(3))
    worst = worst_written = 0.0
    for k in range(n):
        a = from_bag.update(dict(zip(names, pos[k])), t=stamps[k] * 1e-9, meshes=False)
        b = live.update(dict(zip(sent.names, sent.positions[k])), t=sent.times[k],
                        meshes=False)
        c = written.update({j: v[k] for j, v in ang.items()}, t=k / 30, meshes=False)
        la, lb, lc = (np.array([m.length for m in r]) for r in (a, b, c))
        assert np.isfinite(la).all()
        worst = max(worst, float(np.abs(la - lb).max()))
        worst_written = max(worst_written, float(np.abs(la - lc).max()))
    assert worst < 1e-9, worst
    assert worst_written < 2e-5, worst_written


@pytest.mark.skipif(not SAMPLE_CLIP.is_file(), reason=f"sample clip not found at {SAMPLE_CLIP}")
def test_the_sample_clip_converts(tmp_path, capsys):
    bag = tmp_path / "sample"
    assert cli(["bvh2bag", str(SAMPLE_CLIP), "--map", str(MIXAMO_MAP), "--out", str(bag)]) == 0
    assert "wrote" in capsys.readouterr().out
    stamps, names, pos = read_joint_states(bag)
    assert pos.shape == (69, 5) and np.isfinite(pos).all()
    assert np.array_equal(pos, clip_joint_states(SAMPLE_CLIP, MIXAMO_MAP).positions)


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir())


def test_bad_clip_is_an_error_and_leaves_no_bag(tmp_path, capsys):
    n = 5
    clip = write_arm_clip(tmp_path / "clip.bvh", smooth_arm_angles(n), n, extra={7: "nan"})
    out = tmp_path / "out"
    assert cli(["bvh2bag", str(clip), "--map", str(MIXAMO_MAP), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"{clip}:" in err and "frame 0" in err and "not a finite number" in err
    assert _leftovers(tmp_path) == ["clip.bvh"]


def test_map_naming_unknown_joints_is_an_error(tmp_path, capsys):
    n = 5
    clip = write_arm_clip(tmp_path / "clip.bvh", smooth_arm_angles(n), n)
    bad = tmp_path / "map.yaml"
    bad.write_text(MIXAMO_MAP.read_text().replace("segment: RightForeArm",
                                                  "segment: RightLowerArm"))
    assert cli(["bvh2bag", str(clip), "--map", str(bad), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert f"{bad}: groups[1].segment: 'RightLowerArm' is no joint of the BVH clip" in err
    assert _leftovers(tmp_path) == ["clip.bvh", "map.yaml"]


def test_existing_output_is_not_overwritten(tmp_path, capsys):
    n = 5
    clip = write_arm_clip(tmp_path / "clip.bvh", smooth_arm_angles(n), n)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert cli(["bvh2bag", str(clip), "--map", str(MIXAMO_MAP), "--out", str(out)]) == 1
    assert "exists already" in capsys.readouterr().err
    assert _leftovers(out) == ["keep.txt"]


def test_writer_stages_the_bag_and_renames_it(tmp_path, monkeypatch):
    """A failure while writing leaves nothing under the final name nor a staging folder."""
    from rosbags.rosbag2 import Writer
    calls = []
    real = Writer.write

    def failing(self, conn, ts, data):
        calls.append(self.path)
        if len(calls) == 3:
            raise OSError("disk full")
        return real(self, conn, ts, data)

    monkeypatch.setattr(Writer, "write", failing)
    with pytest.raises(OSError, match="disk full"):
        write_joint_states(tmp_path / "bag", np.arange(5), ["a"], np.zeros((5, 1)))
    assert calls[0].name == "bag" and calls[0].parent != tmp_path     # staged elsewhere
    assert _leftovers(tmp_path) == []


def test_writer_refuses_non_finite_positions(tmp_path):
    with pytest.raises(ValueError, match="non-finite"):
        write_joint_states(tmp_path / "bag", np.arange(2), ["a"], np.array([[0.0], [math.nan]]))
    assert _leftovers(tmp_path) == []


def test_play_bvh_bad_input_is_an_error_before_any_ros(tmp_path, capsys):
    n = 4
    clip = write_arm_clip(tmp_path / "clip.bvh", smooth_arm_angles(n), n, extra={9: "inf"})
    assert cli(["play-bvh", str(clip), "--map", str(MIXAMO_MAP)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("muscle-ros play-bvh: ") and "not a finite number" in err
    assert "frame 0" in err and str(clip) in err


def test_bag_messages_sent_to_the_live_node_give_the_lengths_of_the_angles(ros, tmp_path):
    """The end-to-end target through ROS: clip -> bvh2bag -> the bag's messages published
    to a running muscle node -> its diagnostics' lengths (9 significant digits) equal the
    lengths a Scene gives for the bag's angles, to 1e-9 m (the original angles come
    back within 1e-14 rad, which a quasi-static solve may stop an iteration apart on:
    see the test above)."""
    from muscle_ros.scene import Scene
    n = 12
    ang = smooth_arm_angles(n, phase=2.0)
    clip = write_arm_clip(tmp_path / "clip.bvh", ang, n, frame_time=0.05)
    bag = tmp_path / "bag"
    bvh_to_bag(clip, MIXAMO_MAP, bag)
    stamps, names, pos = read_joint_states(bag)
    offline = Scene.from_file(BUNDLED)
    offline.update({j: v[0] for j, v in ang.items()}, 0.0, meshes=False)   # numba compile
    node = ros.start_muscle_node(scene_yaml=None, scene_file=str(BUNDLED))
    diags = ros.listen_diagnostics()
    ros.wait_connected(node, markers=False)
    offline = Scene.from_file(BUNDLED)
    worst = 0.0
    for k in range(n):
        msg = ros.joint_state(dict(zip(names, pos[k])), t=stamps[k] * 1e-9)
        ros.send(diags, msg=msg)
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        (arr, *_) = [a for a in diags.snapshot()
                     if (a.header.stamp.sec, a.header.stamp.nanosec) == stamp]
        live = {s.name.split(": ")[-1]: float({kv.key: kv.value for kv in s.values}["length"])
                for s in arr.status}
        expect = offline.update(dict(zip(names, pos[k])), t=stamps[k] * 1e-9, meshes=False)
        for m in expect:
            worst = max(worst, abs(live[m.name] - m.length))
    assert worst < 1e-9, worst
