"""Reading sensor_msgs/JointState from rosbag2 bags.

What it is for: ``muscle-ros replay`` and ``muscle-ros process`` read their
input here. A bag is what Jazzy's ``ros2 bag record`` writes -- a directory
with ``metadata.yaml`` and sqlite3 (``.db3``) or MCAP (``.mcap``) storage --
or a bare ``.mcap`` / ``.db3`` file; ``rosbags`` reads them all, without ROS.

Every problem with a bag is a :class:`BagError` whose text names the file and
what is wrong: no such file, not a bag, unreadable (truncated, corrupt), no
such topic (the message lists the topics there are), a topic of another type,
a message that does not decode. Nothing else escapes from here, so a command
prints one line and exits 1.

    with JointStateBag("run1", "joint_states") as bag:
        for t_ns, data in bag.messages():
            sec, nanosec, names, positions = bag.decode(data)
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["BagError", "JointStateBag", "JOINT_STATE", "bag_topics"]

JOINT_STATE = "sensor_msgs/msg/JointState"
_SUFFIXES = (".mcap", ".db3")


class BagError(Exception):
    """A bag that cannot be used: ``path`` and ``problem`` (str: "PATH: PROBLEM")."""

    def __init__(self, path, problem: str):
        self.path, self.problem = str(path), problem
        super().__init__(f"{self.path}: {problem}")


def _why(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _open_reader(path: Path):
    """An open ``rosbags.rosbag2.Reader`` on ``path``, or BagError."""
    from rosbags.rosbag2 import Reader
    if not path.exists():
        raise BagError(path, "no such file or directory")
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise BagError(path, "a directory without metadata.yaml: not a rosbag2 bag")
    elif path.suffix not in _SUFFIXES:
        raise BagError(path, "not a bag: expected a rosbag2 directory (with metadata.yaml) "
                             "or a .mcap or .db3 file")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:                 # noqa: BLE001 - any failure of a corrupt file
        raise BagError(path, f"cannot be read, truncated or corrupt? ({_why(exc)})") from None
    return reader


def bag_topics(reader) -> dict:
    """topic -> (type, message count) of an open reader."""
    return {name: (info.msgtype, info.msgcount) for name, info in reader.topics.items()}


def _match_topic(path: Path, reader, topic: str):
    """The connections of ``topic`` (``joint_states`` also matches ``/joint_states``)."""
    topics = reader.topics
    wanted = [topic] if topic.startswith("/") else [topic, "/" + topic]
    name = next((t for t in wanted if t in topics), None)
    if name is None:
        have = ", ".join(f"{t} ({info.msgtype}, {info.msgcount} messages)"
                         for t, info in sorted(topics.items())) or "none"
        raise BagError(path, f"no topic {topic!r} in the bag; its topics: {have}")
    info = topics[name]
    types = sorted({c.msgtype for c in info.connections})
    if types != [JOINT_STATE]:
        raise BagError(path, f"topic {name} holds {', '.join(types)}, not {JOINT_STATE}")
    return name, info


class JointStateBag:
    """The JointState messages of one topic of a bag.

    path : a rosbag2 directory, or a ``.mcap`` / ``.db3`` file.
    topic : the topic (``joint_states`` matches ``/joint_states`` as well).

    Attributes: ``topic`` (the bag's name of it), ``count`` (messages),
    ``start_ns`` / ``end_ns`` (receive times of the first and last message, ns;
    ``end_ns`` is 0 and ``start_ns`` is 0 for an empty topic), ``offered_qos``
    (the recorded publishers' ``rosbags.interfaces.Qos`` list), ``message_definition``.
    Raises :class:`BagError`.
    """

    def __init__(self, path, topic: str = "joint_states"):
        self.path = Path(path)
        self._reader = _open_reader(self.path)
        try:
            self.topic, info = _match_topic(self.path, self._reader, topic)
        except BaseException:
            self.close()
            raise
        self._connections = list(info.connections)
        self.count = int(info.msgcount)
        self.offered_qos = [q for c in self._connections
                            for q in getattr(c.ext, "offered_qos_profiles", [])]
        self.message_definition = info.msgdef.data
        self.start_ns, self.end_ns = self._time_range()
        from .mcap_bag import typestore
        self._ts = typestore()

    def _time_range(self) -> tuple[int, int]:
        if self.count == 0:
            return 0, 0
        # the bag's start/end cover every topic; this topic's own range is what plays
        first = last = None
        if len(self._reader.topics) == 1:
            r = self._reader
            return int(r.start_time), int(r.end_time) - 1
        for t, _ in self.messages():
            first = t if first is None else first
            last = t
        return first, last

    # -- messages -----------------------------------------------------------
    def messages(self, start_ns: int | None = None, stop_ns: int | None = None):
        """Yield ``(t_ns, data)``: the receive time (ns) and CDR bytes of each
        message with ``start_ns <= t_ns < stop_ns`` (None: unbounded), in bag order.
        A storage failure part-way (a corrupt chunk) raises BagError."""
        try:
            for _, t, data in self._reader.messages(self._connections, start=start_ns,
                                                   stop=stop_ns):
                yield int(t), data
        except BagError:
            raise
        except Exception as exc:             # noqa: BLE001 - a corrupt storage
            raise BagError(self.path, f"cannot be read past a point, truncated or corrupt? "
                                      f"({_why(exc)})") from None

    def decode(self, data) -> tuple[int, int, list, np.ndarray]:
        """``(sec, nanosec, names, positions)`` of one message's CDR bytes;
        ``positions`` float64 (may be shorter than ``names``: the caller checks)."""
        try:
            m = self._ts.deserialize_cdr(data, JOINT_STATE)
        except Exception as exc:             # noqa: BLE001 - bytes that are no JointState
            raise BagError(self.path, f"a message on {self.topic} is not a valid "
                                      f"{JOINT_STATE} ({_why(exc)})") from None
        return (int(m.header.stamp.sec), int(m.header.stamp.nanosec), list(m.name),
                np.asarray(m.position, dtype=np.float64))

    # -- lifetime -----------------------------------------------------------
    def close(self) -> None:
        if self._reader is not None:
            try:
                self._reader.close()
            except Exception:                # noqa: BLE001 - closing a broken file
                pass
            self._reader = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
