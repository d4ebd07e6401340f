"""Per-muscle diagnostics and strain colours: model results -> reports -> messages.

What it is for: :func:`muscle_report` turns one :class:`~muscle_ros.model.MuscleResult`
into a level, a message and numeric key/values (plain Python, unit-testable);
:func:`to_status` / :func:`diagnostic_array` wrap reports in
``diagnostic_msgs`` messages (message classes only, no rclpy node).
:func:`strain_rgba` maps length ratios to colours for the markers.

Conventions (PlotJuggler and rqt_runtime_monitor read them):

* one ``DiagnosticStatus`` per muscle named ``"<node name>: <muscle>"``, with a
  non-empty ``hardware_id``;
* every value a number written as a string (``'%.9g'``), never ``nan``/``inf``
  (a key whose value is not finite is left out and the status becomes ERROR);
* ``level`` set from the byte constants ``DiagnosticStatus.OK``/``WARN``/...:
  the field is a ``byte``, and a Python int assigned to it is not what goes on
  the wire.
* WARN when ``length / rest_length`` leaves ``[1 - shortening, 1 + lengthening]``
  (the muscle's ``range`` in the scene file).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "OK", "WARN", "ERROR", "STALE",
    "MuscleReport", "muscle_report", "result_is_finite", "strain_rgba",
    "to_status", "diagnostic_array", "level_byte",
]

OK, WARN, ERROR, STALE = "ok", "warn", "error", "stale"
_SEVERITY = {OK: 0, WARN: 1, ERROR: 2, STALE: 3}

# Diverging strain map (the ends of matplotlib's "coolwarm"): shortened muscles
# turn blue, lengthened ones red, at the limits of their physiological range.
_SHORT_RGB = np.array([0.230, 0.299, 0.754])
_REST_RGB = np.array([0.865, 0.865, 0.865])
_LONG_RGB = np.array([0.706, 0.016, 0.150])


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


def result_is_finite(result) -> bool:
    """True when every number the node would publish for ``result`` (an
    ``UpdateResult``) is finite: nodes, lengths, elongations, residual, and the
    mesh vertices when present."""
    for m in result:
        if not (math.isfinite(m.length) and math.isfinite(m.rest_length)
                and math.isfinite(m.residual)):
            return False
        if not np.isfinite(m.nodes).all() or not np.isfinite(m.elongation).all():
            return False
        v = getattr(m, "vertices", None)
        if v is not None and not np.isfinite(v).all():
            return False
    return True


def muscle_report(m, shortening: float, lengthening: float,
                  last_volume_ratio: float | None = None) -> MuscleReport:
    """Report for one muscle result ``m`` (a ``MuscleResult``).

    shortening, lengthening : float
        The physiological range: OK while ``1 - shortening <= length / rest_length
        <= 1 + lengthening``, WARN outside.

    Values (in this order): length, rest_length, length_ratio, elongation_min,
    elongation_max, elongation_mean, volume_ratio (of this update's mesh, else
    ``last_volume_ratio``, the last one computed, so the keys stay the same while
    meshes are skipped; absent before any mesh), iterations, residual.
    """
    length, rest = float(m.length), float(m.rest_length)
    ratio = length / rest if rest > 0 else float("nan")
    e = np.asarray(m.elongation, dtype=np.float64)
    if e.size:
        e_min, e_max, e_mean = float(e.min()), float(e.max()), float(e.mean())
    else:
        e_min = e_max = e_mean = ratio
    vol, rvol = getattr(m, "volume", None), getattr(m, "rest_volume", None)
    vratio = float(vol) / float(rvol) if vol is not None and rvol else last_volume_ratio
    raw = [("length", length), ("rest_length", rest), ("length_ratio", ratio),
           ("elongation_min", e_min), ("elongation_max", e_max), ("elongation_mean", e_mean)]
    if vratio is not None:
        raw.append(("volume_ratio", vratio))
    raw += [("iterations", int(m.iterations)), ("residual", float(m.residual))]
    values, bad = [], []
    for key, val in raw:
        if isinstance(val, int) or math.isfinite(val):
            values.append((key, fmt(val)))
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
    return MuscleReport(m.name, level, msg, values, ratio)


def strain_rgba(ratio, shortening: float, lengthening: float, alpha: float = 1.0) -> np.ndarray:
    """Colours for length ratios (current / rest): grey at 1, blue at
    ``1 - shortening`` and below, red at ``1 + lengthening`` and above.

    ratio : array_like (...,) float; NaN maps to the rest colour.
    Returns (..., 4) float32 in [0, 1].
    """
    r = np.asarray(ratio, dtype=np.float64)
    r = np.where(np.isfinite(r), r, 1.0)
    s = np.clip((1.0 - r) / max(shortening, 1e-9), 0.0, 1.0)[..., None]
    g = np.clip((r - 1.0) / max(lengthening, 1e-9), 0.0, 1.0)[..., None]
    rgb = _REST_RGB + s * (_SHORT_RGB - _REST_RGB) + g * (_LONG_RGB - _REST_RGB)
    out = np.empty(r.shape + (4,), dtype=np.float32)
    out[..., :3] = np.clip(rgb, 0.0, 1.0)
    out[..., 3] = min(max(float(alpha), 0.0), 1.0)
    return out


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
