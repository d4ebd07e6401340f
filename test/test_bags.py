"""Bags in and out, without ROS: the rosbag2 writer (what rosbag2_storage_mcap writes),
the JointState reader and its errors, and the playback timing on a simulated clock.

Every bag here is written by the test itself, with rosbags' own Writer (sqlite3 and
MCAP storage, as Jazzy's ``ros2 bag record``) or with the package's writer.
"""
from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
import yaml

pytest.importorskip("rosbags")

from rosbags.interfaces import QosDurability, QosReliability  # noqa: E402
from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402

from muscle_ros.io.bags import BagError, JointStateBag  # noqa: E402
from muscle_ros.io.mcap_bag import (JOINT_STATE, MARKER_ARRAY, QOS_LATCHED,  # noqa: E402
                                    BagWriter, joint_state_cdr, qos, typestore,
                                    write_joint_states)
from muscle_ros.playback import Playback, window  # noqa: E402

NAMES = ["elbow_flexion", "shoulder_abduction"]
T0 = 1_700_000_000_000_000_000          # ns: a wall-clock-like start


def stream(n=20, period_ns=10_000_000):
    t = T0 + np.arange(n, dtype=np.int64) * period_ns
    q = np.stack([np.linspace(0.0, 1.0, n), np.linspace(0.2, -0.2, n)], axis=1)
    return t, q


def record_with_rosbags(path, storage, topic="/joint_states", msgtype=JOINT_STATE, n=20,
                        extra_topic=None):
    """A bag as ``ros2 bag record`` writes it (rosbags' Writer, metadata version 9)."""
    ts = typestore()
    t, q = stream(n)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conn = w.add_connection(topic, msgtype, typestore=ts,
                                offered_qos_profiles=[qos(reliable=False, depth=5)])
        other = w.add_connection(extra_topic, "std_msgs/msg/String", typestore=ts) \
            if extra_topic else None
        for i, (ti, row) in enumerate(zip(t.tolist(), q)):
            if msgtype == JOINT_STATE:
                data = joint_state_cdr(ti // 10**9, ti % 10**9, NAMES, row)
            else:
                data = bytes(ts.serialize_cdr(ts.types[msgtype](data=f"m{i}"), msgtype))
            w.write(conn, ti, data)
            if other is not None:
                w.write(other, ti + 1, bytes(ts.serialize_cdr(
                    ts.types["std_msgs/msg/String"](data="x"), "std_msgs/msg/String")))
    return t, q


# ----------------------------------------------------------------------------
# Reading what ros2 bag record writes
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_reads_rosbag2_directories_of_both_storages(tmp_path, storage):
    t, q = record_with_rosbags(tmp_path / "bag", storage, extra_topic="/chatter")
    with JointStateBag(tmp_path / "bag") as bag:      # "joint_states" matches "/joint_states"
        assert (bag.topic, bag.count) == ("/joint_states", len(t))
        assert (bag.start_ns, bag.end_ns) == (t[0], t[-1])
        assert bag.offered_qos[0].reliability == QosReliability.BEST_EFFORT
        got = [(ts_, bag.decode(d)) for ts_, d in bag.messages()]
    assert [g[0] for g in got] == t.tolist()
    for (ti, (sec, nsec, names, pos)), row in zip(got, q):
        assert (sec * 10**9 + nsec, names) == (ti, NAMES)
        np.testing.assert_array_equal(pos, row)


def test_reads_a_bare_mcap_file_and_a_window(tmp_path):
    record_with_rosbags(tmp_path / "bag", "mcap")
    bare = tmp_path / "clip.mcap"
    shutil.copy(tmp_path / "bag" / "bag.mcap", bare)
    with JointStateBag(bare, "/joint_states") as bag:
        assert bag.count == 20
        inside = [t for t, _ in bag.messages(T0 + 50_000_000, T0 + 100_000_000)]
    assert inside == [T0 + k * 10_000_000 for k in range(5, 10)]


# ----------------------------------------------------------------------------
# Bad input: one clear BagError naming the file
# ----------------------------------------------------------------------------
def test_bag_errors_name_the_file_and_the_problem(tmp_path):
    record_with_rosbags(tmp_path / "bag", "mcap", extra_topic="/chatter")
    data = (tmp_path / "bag" / "bag.mcap").read_bytes()
    cases = {}
    (tmp_path / "truncated.mcap").write_bytes(data[: len(data) // 2])
    cases["truncated.mcap"] = "truncated or corrupt"
    (tmp_path / "junk.mcap").write_bytes(b"not a bag at all " * 50)
    cases["junk.mcap"] = "truncated or corrupt"
    (tmp_path / "notes.txt").write_text("hello")
    cases["notes.txt"] = "not a bag"
    (tmp_path / "empty_dir").mkdir()
    cases["empty_dir"] = "without metadata.yaml"
    cases["missing.mcap"] = "no such file"
    for name, words in cases.items():
        with pytest.raises(BagError) as err:
            JointStateBag(tmp_path / name)
        assert str(err.value).startswith(str(tmp_path / name)) and words in str(err.value), \
            str(err.value)
    with pytest.raises(BagError, match=r"no topic 'js'.*/chatter \(std_msgs/msg/String"):
        JointStateBag(tmp_path / "bag", "js")
    with pytest.raises(BagError, match=r"/chatter holds std_msgs/msg/String, not "
                                       r"sensor_msgs/msg/JointState"):
        JointStateBag(tmp_path / "bag", "chatter")


def test_a_truncated_sqlite3_bag_is_a_bag_error(tmp_path):
    record_with_rosbags(tmp_path / "bag", "sqlite3")
    db = tmp_path / "bag" / "bag.db3"
    db.write_bytes(db.read_bytes()[:5000])
    with pytest.raises(BagError, match="truncated or corrupt"):
        with JointStateBag(tmp_path / "bag") as bag:
            for _, d in bag.messages():
                bag.decode(d)


def test_a_message_that_is_no_joint_state_is_a_bag_error(tmp_path):
    """A JointState topic whose bytes are something else (a mislabelled recording)."""
    ts = typestore()
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/joint_states", JOINT_STATE, typestore=ts)
        w.write(c, T0, b"\x00\x01\x00\x00\xff\xff\xff\x7f")
    with JointStateBag(tmp_path / "bag") as bag:
        (_, data), = list(bag.messages())
        with pytest.raises(BagError, match=r"bag: a message on /joint_states is not a valid "
                                           r"sensor_msgs/msg/JointState"):
            bag.decode(data)


# ----------------------------------------------------------------------------
# The writer: what rosbag2_storage_mcap writes
# ----------------------------------------------------------------------------
def test_written_mcap_has_what_rosbag2_writes(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    t, q = stream(12)
    path = write_joint_states(tmp_path / "js.mcap", t, NAMES, q)
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        (schema,) = summary.schemas.values()
        (channel,) = summary.channels.values()
        assert (schema.name, schema.encoding) == (JOINT_STATE, "ros2msg")
        assert b"\nMSG: std_msgs/Header\n" in schema.data
        assert channel.message_encoding == "cdr"
        offered = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert offered[0]["reliability"] == "best_effort" and offered[0]["depth"] == 5
        assert offered[0]["history"] == "keep_last"
        assert channel.metadata["topic_type_hash"] == typestore().hash_rihs01(JOINT_STATE)
        meta = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(meta) == 1
        info = yaml.safe_load(meta[0].metadata["serialized_metadata"])
        assert info["version"] == 9 and info["storage_identifier"] == "mcap"
        assert info["relative_file_paths"] == ["js.mcap"] and info["message_count"] == 12
        topic = info["topics_with_message_count"][0]
        assert topic["topic_metadata"]["name"] == "/joint_states"
        assert topic["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "volatile"
        decoded = [(m.log_time, list(d.position)) for _, _, m, d in
                   reader.iter_decoded_messages()]
    assert [d[0] for d in decoded] == t.tolist()
    np.testing.assert_array_equal([d[1] for d in decoded], q)
    with Reader(path) as r:                           # rosbags reads it back too
        assert r.message_count == 12 and r.connections[0].msgtype == JOINT_STATE


def test_writer_directory_and_sqlite3_and_latched_qos(tmp_path):
    ts = typestore()
    for storage in ("mcap", "sqlite3"):
        dest = tmp_path / f"bag_{storage}"
        with BagWriter(dest, storage=storage) as bag:
            bag.add_topic("/muscle_markers_array", MARKER_ARRAY, QOS_LATCHED)
            msg = ts.types[MARKER_ARRAY](markers=[])
            bag.write("/muscle_markers_array", T0, bag.serialize(msg, MARKER_ARRAY))
        assert (dest / "metadata.yaml").is_file()
        with Reader(dest) as r:
            (c,) = r.connections
            assert c.ext.offered_qos_profiles[0].durability == QosDurability.TRANSIENT_LOCAL
            assert r.message_count == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag_mcap", "bag_sqlite3"]


def test_writer_refuses_bad_input_and_leaves_nothing(tmp_path):
    t, q = stream(4)
    with pytest.raises(ValueError, match="non-finite"):
        write_joint_states(tmp_path / "a.mcap", t, NAMES, np.where(q > 0.5, math.nan, q))
    with pytest.raises(ValueError, match=r"positions must be \(4, 2\)"):
        write_joint_states(tmp_path / "a.mcap", t, NAMES, q[:, :1])
    write_joint_states(tmp_path / "a.mcap", t, NAMES, q)
    with pytest.raises(FileExistsError):
        write_joint_states(tmp_path / "a.mcap", t, NAMES, q)
    assert [p.name for p in tmp_path.iterdir()] == ["a.mcap"]


def test_a_failure_mid_write_leaves_no_file_and_no_temporary(tmp_path):
    t, q = stream(50)
    before = (tmp_path / "a.mcap")
    write_joint_states(before, t[:3], NAMES, q[:3])
    old = before.read_bytes()
    with pytest.raises(RuntimeError, match="boom"):
        with BagWriter(tmp_path / "a.mcap", overwrite=True) as bag:
            bag.add_topic("/joint_states", JOINT_STATE)
            for i, ti in enumerate(t.tolist()):
                if i == 25:
                    raise RuntimeError("boom")
                bag.write("/joint_states", ti, joint_state_cdr(0, 0, NAMES, q[i]))
    assert [p.name for p in tmp_path.iterdir()] == ["a.mcap"]
    assert before.read_bytes() == old                 # the complete old file is untouched
    with pytest.raises(RuntimeError):
        with BagWriter(tmp_path / "fresh.mcap"):
            raise RuntimeError("no bag")
    assert [p.name for p in tmp_path.iterdir()] == ["a.mcap"]


def test_writer_output_is_deterministic(tmp_path):
    t, q = stream(30)
    a = write_joint_states(tmp_path / "a.mcap", t, NAMES, q).read_bytes()
    b = write_joint_states(tmp_path / "b.mcap", t, NAMES, q).read_bytes()
    assert a.replace(b"b.mcap", b"a.mcap") == a == b.replace(b"b.mcap", b"a.mcap")


# ----------------------------------------------------------------------------
# Playback timing on a simulated clock
# ----------------------------------------------------------------------------
class SimClock:
    def __init__(self):
        self.t = 100.0

    def now(self):
        return self.t

    def sleep(self, dt):
        assert dt > 0
        self.t += dt


class ListBag:
    """The part of JointStateBag that Playback uses, over (t_ns, data) pairs."""

    def __init__(self, times):
        self.items = [(int(t), f"m{i}") for i, t in enumerate(times)]
        self.start_ns, self.end_ns = self.items[0][0], self.items[-1][0]

    def messages(self, start_ns=None, stop_ns=None):
        for t, d in self.items:
            if (start_ns is None or t >= start_ns) and (stop_ns is None or t < stop_ns):
                yield t, d


def play(times, **kw):
    clock = SimClock()
    out, ticks = [], []
    stop_after = kw.pop("stop_after", None)
    p = Playback(ListBag(times), now=clock.now, sleep=clock.sleep, **kw)
    stats = p.run(lambda d: out.append((clock.t - 100.0, d)),
                  lambda t: ticks.append((clock.t - 100.0, t)),
                  should_stop=(lambda: len(out) >= stop_after) if stop_after else
                  (lambda: False))
    return out, ticks, stats


def test_playback_keeps_the_recorded_timing_scaled_by_rate():
    times = [T0 + k for k in (0, 10_000_000, 30_000_000, 30_000_000, 100_000_000)]
    for rate in (1.0, 2.0, 0.5):
        out, _, stats = play(times, rate=rate)
        assert [d for _, d in out] == ["m0", "m1", "m2", "m3", "m4"]
        want = [(t - T0) * 1e-9 / rate for t in times]
        np.testing.assert_allclose([w for w, _ in out], want, atol=1e-9)
        assert (stats.published, stats.passes, stats.clock_ticks) == (5, 1, 0)


def test_playback_window_start_and_duration():
    times = [T0 + k * 100_000_000 for k in range(10)]          # 0.0 .. 0.9 s
    out, _, _ = play(times, start=0.25, duration=0.4)           # [0.25, 0.65)
    assert [d for _, d in out] == ["m3", "m4", "m5", "m6"]
    # the window's beginning is time zero of the playback
    np.testing.assert_allclose([w for w, _ in out], [0.05, 0.15, 0.25, 0.35], atol=1e-9)
    assert window(T0, T0 + 900_000_000, 0.0, None) == (T0, None)
    with pytest.raises(ValueError, match="past the end"):
        window(T0, T0 + 900_000_000, 2.0)
    for bad in ({"start": -1.0}, {"duration": 0.0}, {"duration": math.nan}):
        with pytest.raises(ValueError):
            window(T0, T0 + 1, **bad)
    with pytest.raises(ValueError, match="--rate"):
        Playback(ListBag(times), rate=0.0)


def test_playback_loops_from_the_window_start_until_stopped():
    times = [T0 + k * 100_000_000 for k in range(4)]
    out, _, stats = play(times, loop=True, stop_after=10)
    assert [d for _, d in out] == ["m0", "m1", "m2", "m3"] * 2 + ["m0", "m1"]
    assert stats.stopped and stats.passes == 2
    # the second pass starts when the first ended, with the same spacing
    gaps = np.diff([w for w, _ in out[:8]])
    np.testing.assert_allclose(gaps, [0.1, 0.1, 0.1, 0.0, 0.1, 0.1, 0.1], atol=1e-9)


def test_playback_clock_follows_bag_time():
    times = [T0 + k * 100_000_000 for k in range(6)]            # 0.5 s of bag time
    out, ticks, stats = play(times, rate=2.0, clock_rate=40.0)   # 0.25 s of wall time
    assert stats.clock_ticks == len(ticks) >= 10
    walls = np.array([w for w, _ in ticks])
    values = np.array([t for _, t in ticks])
    assert values[0] == T0 and np.all(np.diff(values) >= 0)
    assert np.all(np.diff(walls) >= 1 / 40 - 1e-9)              # at most 40 Hz of wall time
    # the clock is the playback time: bag time = start + rate * wall time
    np.testing.assert_allclose((values - T0) * 1e-9, np.minimum(2.0 * walls, 0.5), atol=1e-6)
    assert values.max() <= times[-1]
