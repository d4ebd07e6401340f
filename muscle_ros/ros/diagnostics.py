"""Per-muscle diagnostics and strain colours: model results -> reports -> messages.

What it is for: :func:`muscle_report` turns one :class:`~muscle_ros.model.MuscleResult`
into a level, a message and numeric key/values (plain Python, unit-testable);
:func:`to_status` / :func:`diagnostic_array` wrap reports in
``diagnostic_msgs`` messages (message classes only, no rclpy node).
:class:`VolumeRatios` remembers each muscle's newest mesh volume ratio and the
stamp of the update that computed it. :func:`result_is_finite` is the node's
one check that every number it would publish is finite.

Conventions (PlotJuggler and rqt_runtime_monitor read them):

* one ``DiagnosticStatus`` per muscle named ``"<node name>: <muscle>"``, with a
  non-empty ``hardware_id``;
* every value a number written as a string (``'%.9g'``), never ``nan``/``inf``
  (a key whose value is not finite is left out and the status becomes ERROR);
* ``level`` set from the byte constants ``DiagnosticStatus.OK``/``WARN``/...:
  the field is a ``byte``, and a Python int assigned to it is not what goes on
  the wire.
* WARN when ``length / rest_length`` leaves ``[1 - shortening, 1 + lengthening]``
  (the muscle's ``range`` in the scene file), and WARN when the muscle's solve did
  not converge (key ``converged`` 0; 1 when it did).
"""
from __future__ import annotations

import functools
import math
import struct
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "OK", "WARN", "ERROR", "STALE",
    "MuscleReport", "muscle_report", "SceneReports", "encode_diagnostic_array",
    "result_is_finite", "VolumeRatios", "stamp_text",
    "to_status", "diagnostic_array", "level_byte",
]

OK, WARN, ERROR, STALE = "ok", "warn", "error", "stale"
_SEVERITY = {OK: 0, WARN: 1, ERROR: 2, STALE: 3}



def fmt(value) -> str:
    """A finite number as a compact numeric string (``'%.9g'``; ints as ints)."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    return "%.9g" % float(value)


@dataclass
class MuscleReport:
    """What the diagnostics say about one muscle after one update.

    level : "ok" | "warn" | "error"
    values : list of (key, numeric string), in a fixed order
    """

    muscle: str
    level: str
    message: str
    values: list = field(default_factory=list)
    length_ratio: float = float("nan")

    @property
    def severity(self) -> int:
        return _SEVERITY[self.level]


def _finite(a) -> bool:
    """Every value of the array ``a`` is finite (min/max propagate NaN and see Inf)."""
    a = np.asarray(a)
    return a.size == 0 or bool(np.isfinite(a.min()) and np.isfinite(a.max()))


def _volumes_finite(m) -> bool:
    """A muscle result's mesh volumes, where it has them, are finite."""
    for name in ("volume", "rest_volume"):
        v = getattr(m, name, None)
        if v is not None and not math.isfinite(v):
            return False
    return True


def result_is_finite(result) -> bool:
    """True when every number the node would publish for ``result`` (an
    ``UpdateResult``) is finite: per muscle the nodes, length, rest length,
    elongations, residual and, when present, the mesh vertices, colours and
    volumes. The node runs this once per update, before it publishes anything.

    With the scene-wide arrays of the result (``result.arrays``) the per-node and
    per-vertex arrays are checked whole, a few reductions per update instead of a
    few per muscle; the elongations per muscle (the scene's array also holds the
    gaps between muscles, which are not published)."""
    arrays = getattr(result, "arrays", None)
    if arrays is not None:
        for name in ("nodes", "lengths", "residual", "frames", "vertices", "colors"):
            v = getattr(arrays, name, None)
            if v is not None and not _finite(v):
                return False
        # the whole elongation array finite: so is every muscle's slice of it
        whole = _finite(arrays.elongation)
        for m in result:
            if not (math.isfinite(m.rest_length) and (whole or _finite(m.elongation))
                    and _volumes_finite(m)):
                return False
        return True
    for m in result:
        if not (math.isfinite(m.length) and math.isfinite(m.rest_length)
                and math.isfinite(m.residual)):
            return False
        if not (_finite(m.nodes) and _finite(m.elongation)):
            return False
        for name in ("vertices", "colors", "frames"):
            v = getattr(m, name, None)
            if v is not None and not _finite(v):
                return False
        if not _volumes_finite(m):
            return False
    return True


def stamp_text(sec: int, nanosec: int) -> str:
    """A ``builtin_interfaces/Time`` as a numeric string of seconds, exact to the
    nanosecond (``'70.100000000'``): ``'%.9g'`` of a float would round a wall-clock
    stamp to the second."""
    return f"{int(sec)}.{int(nanosec):09d}"


class VolumeRatios:
    """Each muscle's newest mesh volume / rest volume, with the stamp of the update
    that computed it (meshes are built only on some updates; see the node).

    :meth:`record` takes an update's result and its stamp: muscles with a closed
    mesh in the result get a new ratio, stamped, unless the result repeats the
    previous one (``recomputed`` False, an identical posture), which keeps the
    stamp of the update that did compute it.
    """

    def __init__(self):
        self._last: dict = {}

    def record(self, result, stamp) -> None:
        recomputed = getattr(result, "recomputed", True)
        for m in result:
            vol, rest = getattr(m, "volume", None), getattr(m, "rest_volume", None)
            if vol is not None and rest and (recomputed or m.name not in self._last):
                self._last[m.name] = (float(vol) / float(rest), (int(stamp[0]), int(stamp[1])))

    def get(self, name: str):
        """``(ratio, (sec, nanosec))`` of ``name``, or None before its first mesh."""
        return self._last.get(name)

    def clear(self) -> None:
        self._last.clear()


def muscle_report(m, shortening: float, lengthening: float, volume=None) -> MuscleReport:
    """Report for one muscle result ``m`` (a ``MuscleResult``).

    shortening, lengthening : float
        The physiological range: OK while ``1 - shortening <= length / rest_length
        <= 1 + lengthening``, WARN outside.
    volume : ``(ratio, (sec, nanosec))`` or None
        The muscle's newest mesh volume ratio and the stamp of the update that
        computed it (:meth:`VolumeRatios.get`).

    Values (in this order): length, rest_length, length_ratio, elongation_min,
    elongation_max, elongation_mean, volume_ratio and volume_ratio_stamp (both
    from the first mesh on, so the keys stay the same while meshes are skipped;
    the stamp says which update the ratio belongs to), iterations, residual,
    converged (1 or 0: the residual within the solver's tolerance).

    Level: ERROR when a value is not finite; else WARN when the solve did not
    converge (the message says so first) or the length ratio is out of range.
    """
    length, rest = float(m.length), float(m.rest_length)
    ratio = length / rest if rest > 0 else float("nan")
    e = np.asarray(m.elongation, dtype=np.float64)
    if e.size:
        e_min, e_max, e_mean = float(e.min()), float(e.max()), float(e.mean())
    else:
        e_min = e_max = e_mean = ratio
    return _report(m.name, length, rest, ratio, e_min, e_max, e_mean, volume,
                   int(m.iterations), float(m.residual), bool(getattr(m, "converged", True)),
                   shortening, lengthening)


def _report(name, length, rest, ratio, e_min, e_max, e_mean, volume, iterations, residual,
            converged, shortening, lengthening) -> MuscleReport:
    """:func:`muscle_report` from its numbers (the one place levels and texts are made)."""
    raw = [("length", length), ("rest_length", rest), ("length_ratio", ratio),
           ("elongation_min", e_min), ("elongation_max", e_max), ("elongation_mean", e_mean)]
    stamp = None
    if volume is not None:
        raw.append(("volume_ratio", float(volume[0])))
        stamp = stamp_text(*volume[1])
    raw += [("iterations", iterations), ("residual", residual), ("converged", int(converged))]
    values, bad = [], []
    isfinite = math.isfinite
    for key, val in raw:
        if type(val) is int:
            values.append((key, str(val)))
        elif isfinite(val):
            values.append((key, "%.9g" % val))        # fmt() of a float
            if key == "volume_ratio":
                values.append(("volume_ratio_stamp", stamp))
        else:
            bad.append(key)
    lo, hi = 1.0 - shortening, 1.0 + lengthening
    if bad:
        level, msg = ERROR, f"non-finite {', '.join(bad)}"
    elif ratio < lo:
        level = WARN
        msg = (f"shortened to {ratio:.3f} x rest length, beyond its physiological "
               f"range (>= {lo:.3f})")
    elif ratio > hi:
        level = WARN
        msg = (f"lengthened to {ratio:.3f} x rest length, beyond its physiological "
               f"range (<= {hi:.3f})")
    else:
        level, msg = OK, f"{ratio:.3f} x rest length"
    if not converged and level != ERROR:
        level = WARN
        msg = (f"did not converge (residual {residual:.3g} after "
               f"{iterations} iterations); {msg}")
    return MuscleReport(name, level, msg, values, ratio)


class SceneReports:
    """:func:`muscle_report` for every muscle of an update at once: the numbers of all
    muscles come from a few numpy operations on arrays of the whole scene (one
    ``reduceat`` per statistic over the concatenated elongations) instead of a handful
    of small-array reductions per muscle; levels and texts are :func:`muscle_report`'s.

    ranges : muscle -> (shortening, lengthening).
    """

    def __init__(self, ranges: dict):
        self.ranges = dict(ranges)
        self._shape = None           # (muscle names, reduceat starts, counts)

    def __call__(self, result, volumes: "VolumeRatios | None" = None) -> list:
        """The reports of ``result`` (an ``UpdateResult``), in its muscle order."""
        ms = list(result)
        parts = [m.elongation for m in ms]
        names = tuple(m.name for m in ms)
        if self._shape is None or self._shape[0] != names or \
                any(len(p) != c for p, c in zip(parts, self._shape[2])):
            counts = np.array([len(p) for p in parts], dtype=np.intp)
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
            self._shape = (names, starts, counts)
        _, starts, counts = self._shape
        length = np.array([m.length for m in ms], dtype=np.float64)
        rest = np.array([m.rest_length for m in ms], dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(rest > 0, length / np.where(rest > 0, rest, 1.0), np.nan)
        e_min, e_max, e_mean = ratio.copy(), ratio.copy(), ratio.copy()
        has = counts > 0
        if has.any():
            e = np.concatenate(parts).astype(np.float64, copy=False)
            at = starts[has]
            e_min[has] = np.minimum.reduceat(e, at)
            e_max[has] = np.maximum.reduceat(e, at)
            e_mean[has] = np.add.reduceat(e, at) / counts[has]
        out = []
        for i, m in enumerate(ms):
            lo, hi = self.ranges[m.name]
            out.append(_report(m.name, float(length[i]), float(rest[i]), float(ratio[i]),
                               float(e_min[i]), float(e_max[i]), float(e_mean[i]),
                               volumes.get(m.name) if volumes is not None else None,
                               int(m.iterations), float(m.residual),
                               bool(getattr(m, "converged", True)), lo, hi))
        return out


# -- serialized DiagnosticArray ---------------------------------------------------
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_LEVEL = {k: bytes((v,)) for k, v in _SEVERITY.items()}


def _cdr_string(text: str) -> bytes:
    """The CDR string ``text`` (uint32 length with the NUL, UTF-8, NUL), padded at its
    end to a multiple of 4 bytes: every string of a DiagnosticArray starts 4-aligned
    (after a uint32, a padded string, or an octet and its 3 padding bytes)."""
    raw = text.encode("utf-8")
    if b"\x00" in raw:
        raise ValueError(f"string {text!r} contains a NUL character")
    n = len(raw) + 1
    return _U32.pack(n) + raw + _NUL_PAD[n & 3]


#: the NUL ending a string of n bytes (NUL included) and the padding to 4: by n % 4
_NUL_PAD = tuple(b"\x00" * (1 + (-k) % 4) for k in range(4))


#: the padded CDR of names, keys and hardware ids (the same on every update)
_cdr_constant = functools.lru_cache(maxsize=4096)(_cdr_string)


def encode_diagnostic_array(reports, node_name: str, hardware_id: str, sec: int,
                            nanosec: int, frame_id: str = "") -> bytes:
    """The serialized ``diagnostic_msgs/DiagnosticArray`` (little-endian CDR, what
    ``Publisher.publish`` takes as bytes) of ``reports`` (:class:`MuscleReport`),
    each a status named ``"<node_name>: <muscle>"``: the message
    :func:`report_status` / :func:`diagnostic_array` build, without a Python object
    per key/value (an update of a 10-muscle scene has 120 of them)."""
    const, text = _cdr_constant, _cdr_string
    hw = const(hardware_id or "muscle_ros")
    parts = [_STAMP.pack(int(sec), int(nanosec)), const(frame_id), _U32.pack(len(reports))]
    size = sum(map(len, parts))            # body bytes so far (alignment counts from 0)
    ends_in_string = False                 # parts[-1] is a string (a value), padded
    for r in reports:
        # level is one octet, unaligned: it follows the previous string's last byte, and
        # the 4-aligned name follows it after padding
        if ends_in_string:
            size -= _unpad(parts)
        parts.append(_LEVEL[r.level] + b"\x00" * ((-(size + 1)) % 4))
        size += len(parts[-1])
        status = [const(f"{node_name}: {r.muscle}"), text(r.message), hw,
                  _U32.pack(len(r.values))]
        for key, value in r.values:
            status += (const(key), text(value))
        parts += status
        size += sum(map(len, status))
        ends_in_string = bool(r.values)
    if ends_in_string:
        _unpad(parts)                      # no padding after the message's last string
    return b"\x00\x01\x00\x00" + b"".join(parts)


def _unpad(parts: list) -> int:
    """Drop the padding after the string ``parts[-1]``; returns how many bytes."""
    last = parts[-1]
    pad = len(last) - 4 - _U32.unpack_from(last)[0]
    if pad:
        parts[-1] = last[:len(last) - pad]
    return pad


def level_byte(level: str) -> bytes:
    """The ``DiagnosticStatus`` byte constant for a level name."""
    from diagnostic_msgs.msg import DiagnosticStatus
    return {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN,
            ERROR: DiagnosticStatus.ERROR, STALE: DiagnosticStatus.STALE}[level]


def to_status(name: str, level: str, message: str, hardware_id: str, values):
    """A ``diagnostic_msgs/DiagnosticStatus``; ``values``: (key, str) pairs."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    st = DiagnosticStatus()
    st.level = level_byte(level)
    st.name = name
    st.message = message
    st.hardware_id = hardware_id or "muscle_ros"
    st.values = [KeyValue(key=k, value=v) for k, v in values]
    return st


def report_status(report: MuscleReport, node_name: str, hardware_id: str):
    """The status of one muscle, named ``"<node name>: <muscle>"``."""
    return to_status(f"{node_name}: {report.muscle}", report.level, report.message,
                     hardware_id, report.values)


def diagnostic_array(statuses, sec: int, nanosec: int, frame_id: str = ""):
    """A ``diagnostic_msgs/DiagnosticArray`` stamped ``sec``/``nanosec``."""
    from diagnostic_msgs.msg import DiagnosticArray
    arr = DiagnosticArray()
    arr.header.stamp.sec = int(sec)
    arr.header.stamp.nanosec = int(nanosec)
    arr.header.frame_id = frame_id
    arr.status = list(statuses)
    return arr
