"""JointState -> joint positions, with the checks robot_state_publisher makes.

What it is for: the node hands every incoming ``sensor_msgs/JointState`` to
:meth:`JointInput.convert` and gets back a :class:`JointSample`: the finite
positions of the joints the scene drives, the time of the sample, and what was
wrong with the message.  The node only logs (throttled) and counts; every
decision is made here, in plain Python + numpy, so it is unit-tested with
hand-built lists and no rclpy (nav2_simple_commander's habit).

Rules (robot_state_publisher's, plus what a muscle model needs):

* ``name`` and ``position`` of different lengths: the message is dropped
  (``status == "mismatch"``); a message with names but no positions at all
  (a velocity-only driver) is dropped as ``"no_positions"``.
* No names and no positions: ``"empty"``, nothing to do.
* Unknown joint names are ignored (``unknown_names()`` lists them on demand).
* Joints the message leaves out keep their last value (the core does that:
  they are simply absent from ``positions``).
* Non-finite values (NaN, +-Inf) are dropped, the other joints of the message
  are used; ``non_finite`` names them.
* A name given twice: the last value wins (as robot_state_publisher).
* Time: the header stamp in seconds; a zero stamp (an unstamped publisher)
  takes the caller's receive time.  A stamp older than the last accepted one
  (a bag loop, a jump back) sets ``time_reset`` once for that jump; the node
  warns and the dynamic state is reset.

Cost is linear in the number of names with a dict/set lookup per name; a
100,000-name message takes a few tens of milliseconds, and one whose names
are all unknown is rejected by one C-level set intersection.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import islice

import numpy as np

__all__ = ["JointInput", "JointSample", "LatestPosture", "stamp_to_seconds"]

OK = "ok"
EMPTY = "empty"
MISMATCH = "mismatch"
NO_POSITIONS = "no_positions"
INVALID = "invalid"

#: Messages with more names than this are first screened with one set
#: intersection (C speed) before the per-name loop.
_SCREEN_ABOVE = 256


def stamp_to_seconds(sec: int, nanosec: int) -> float | None:
    """``builtin_interfaces/Time`` as float seconds; ``None`` for the zero stamp."""
    if sec == 0 and nanosec == 0:
        return None
    return float(sec) + float(nanosec) * 1e-9


@dataclass
class JointSample:
    """One checked JointState.

    status : str            "ok", "empty", "mismatch", "no_positions" or "invalid"
    positions : dict        {joint: finite value} for joints the scene drives
    t : float | None        time of the sample (s): stamp, else the receive time
    stamped : bool          the message carried a non-zero stamp
    non_finite : tuple      known joints whose value was NaN/Inf (dropped)
    time_reset : bool       time went backwards against the last accepted sample
    time_jump : float       how far back (s), 0 when not a reset
    n_names, n_positions : int   sizes of the message's arrays
    """

    status: str
    positions: dict = field(default_factory=dict)
    t: float | None = None
    stamped: bool = False
    non_finite: tuple = ()
    time_reset: bool = False
    time_jump: float = 0.0
    n_names: int = 0
    n_positions: int = 0
    _names: object = None
    _known: frozenset = frozenset()

    @property
    def accepted(self) -> bool:
        """True when the message drives an update (status ``"ok"``)."""
        return self.status == OK

    @property
    def unknown_count(self) -> int:
        """Entries of ``name`` that the scene does not drive."""
        if self._names is None:
            return 0
        return self.n_names - sum(1 for _ in self._iter_known())

    def _iter_known(self):
        return (n for n in self._names if n in self._known)

    def unknown_names(self, limit: int = 5) -> list:
        """Up to ``limit`` names the scene does not drive (computed on demand)."""
        if self._names is None:
            return []
        return list(islice((n for n in self._names if n not in self._known), limit))


class JointInput:
    """Checks JointState contents against the joints a scene drives.

    joint_names : iterable of str   the scene's input joints (``scene.joint_names``)
    last_t : float | None           time of the last accepted sample (carry it over
                                    when the scene is reloaded)
    """

    def __init__(self, joint_names, last_t: float | None = None):
        self.known = frozenset(joint_names)
        self.last_t = last_t

    def reset_time(self) -> None:
        """Forget the last time (the next sample cannot be a jump back)."""
        self.last_t = None

    def convert(self, names, positions, stamp=(0, 0), now: float | None = None) -> JointSample:
        """Check one message.

        names : sequence of str             ``JointState.name``
        positions : sequence of float       ``JointState.position`` (array.array, list, ndarray)
        stamp : (sec, nanosec)              ``header.stamp``
        now : float | None                  receive time (s), used when the stamp is zero

        A rejected message (status other than "ok") does not change ``last_t``.
        """
        n_names, n_pos = len(names), len(positions)
        base = dict(n_names=n_names, n_positions=n_pos)
        if n_names == 0 and n_pos == 0:
            return JointSample(EMPTY, **base)
        if n_names != n_pos:
            return JointSample(NO_POSITIONS if n_pos == 0 else MISMATCH, **base)
        try:
            values = np.asarray(positions, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            return JointSample(INVALID, **base)
        known = self.known
        if n_names > _SCREEN_ABOVE and known.isdisjoint(names):
            index = {}
        else:
            index = {}
            for i, name in enumerate(names):
                if name in known:
                    index[name] = i         # the last occurrence wins
        if index:
            picked = values[np.fromiter(index.values(), dtype=np.intp, count=len(index))]
            finite = np.isfinite(picked)
            if finite.all():
                out = dict(zip(index.keys(), picked.tolist()))
                bad = ()
            else:
                keys = list(index.keys())
                ok = finite.tolist()
                out = {k: v for k, v, f in zip(keys, picked.tolist(), ok) if f}
                bad = tuple(k for k, f in zip(keys, ok) if not f)
        else:
            out, bad = {}, ()

        sec, nsec = stamp
        t = stamp_to_seconds(sec, nsec)
        stamped = t is not None
        if t is None:
            t = now if now is not None and math.isfinite(now) else None
        reset, jump = False, 0.0
        if t is not None and self.last_t is not None and t < self.last_t:
            reset, jump = True, self.last_t - t
        if t is not None:
            self.last_t = t
        return JointSample(OK, out, t, stamped, bad, reset, jump, _names=names, _known=known,
                           **base)


class LatestPosture:
    """Accepted samples the node has not yet run an update for: latest wins.

    When messages arrive faster than the model runs, the node takes every message
    that is waiting (cheap: a check each) and runs one update for all of them:
    :meth:`add` merges each sample's positions into the pending posture (a later
    value of a joint replaces an earlier one; a joint only an earlier message
    named keeps that message's value, as it would have had the node run every
    message), and the newest sample's time and stamp win. :meth:`take` returns the
    merged posture and how many samples it stands for; all but one of them are
    *skipped* (the node counts them). Nothing accumulates beyond one dict of the
    scene's joints.
    """

    __slots__ = ("positions", "t", "stamp", "count")

    def __init__(self):
        self.positions: dict = {}
        self.t: float | None = None
        self.stamp: tuple = (0, 0)
        self.count = 0

    def __len__(self) -> int:
        return self.count

    def add(self, sample: JointSample, stamp) -> None:
        """Merge one accepted ``sample`` whose message carried ``stamp`` (sec, nanosec)."""
        self.positions.update(sample.positions)
        self.t, self.stamp = sample.t, (int(stamp[0]), int(stamp[1]))
        self.count += 1

    def take(self) -> tuple[dict, float | None, tuple, int]:
        """``(positions, t, stamp, count)`` of the pending posture, and empty the slot;
        ``count`` is 0 when nothing was pending."""
        out = (self.positions, self.t, self.stamp, self.count)
        self.positions, self.t, self.stamp, self.count = {}, None, (0, 0), 0
        return out
