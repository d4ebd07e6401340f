"""``muscle_node``: sensor_msgs/JointState in, muscle meshes and diagnostics out.

A thin adapter around the pure core (:mod:`muscle_ros.model`): one message ->
``dict`` of joint positions (:mod:`.joint_input`) -> ``scene.update`` -> numpy
arrays -> serialized Markers (:mod:`.markers`: mesh or fallback tube, strain
colours, level of detail; :mod:`.marker_codec`: no Python object per vertex)
and diagnostics (:mod:`.diagnostics`). This module holds the parameters, the
JointState callback and the publishing; it uses the core only through the
public ``Scene`` API (``update``, ``set_options``, ``set_joints``,
``joint_positions``, ``model.spec``).

Topics (relative names, so a namespace or remapping moves them):

=========================  ==============================  ==========================
``joint_states``  (sub)    sensor_msgs/JointState          best effort, keep last 100, overridable
``muscle_markers``         visualization_msgs/Marker       TRIANGLE_LIST per muscle, reliable
``muscle_markers_stream``  visualization_msgs/MarkerArray  one per update (``marker_array``)
``muscle_markers_array``   visualization_msgs/MarkerArray  latched (transient local)
``muscle_diagnostics``     diagnostic_msgs/DiagnosticArray one status per muscle per update
``/diagnostics``           diagnostic_msgs/DiagnosticArray aggregate, ``diagnostics_rate`` Hz
``~/reload``  (service)    std_srvs/Trigger                reload the scene, keep running
=========================  ==============================  ==========================

Parameters are documented in ``doc/node.md`` and ``config/muscle_node.yaml``.

Latest wins: the JointState callback takes every message waiting in the
subscription's queue, checks each (cheap) and runs them in order; one that has
waited longer than ``max_lag`` while a newer one waits gets no update of its own
(its joints are merged into the next) and is counted as ``skipped`` (``NodeStats``,
``/diagnostics``). Nothing queues beyond the subscription's keep-last depth, an
input waits about ``max_lag`` plus one update at most, and the newest message of a
burst is always run.

Work per update is only what is needed: a subset of muscles (``muscles``),
no recomputation of an identical posture (the core's ``recomputed`` flag) and
no republication of identical markers, meshes only while somebody subscribes
to a marker topic and only on the updates that are published
(``max_marker_rate``, default 30 Hz), only the muscles that moved
(``resend_tolerance``); action lines and diagnostics run on every update.

Ctrl-C (SIGINT) and SIGTERM only *request* a stop: :func:`main` leaves its spin
loop at the next wake-up (at most :data:`SPIN_PERIOD_SEC` later), destroys the
node and shuts the context down once, and returns 0. No exception is thrown
into a callback or into the executor's wait. Run as ``python -m
muscle_ros.ros.node`` the request is honoured from the first line of this
module on, before the slow imports.
"""
from __future__ import annotations

import signal


class _StopRequest:
    """SIGINT / SIGTERM asked the process to stop. The handler only sets a plain
    attribute (no lock a handler could deadlock on, no exception raised wherever
    the main thread happens to be)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.requested = False
        self._previous = None

    def __call__(self, signum, frame) -> None:
        self.requested = True

    def install(self) -> None:
        """Handle SIGINT and SIGTERM (once; only the main thread may, elsewhere a no-op)."""
        import threading
        if self._previous is None and threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self) for s in self.SIGNALS}

    def restore(self) -> None:
        if self._previous is not None:
            for s, handler in self._previous.items():
                signal.signal(s, handler)
            self._previous = None
        self.requested = False


_STOP = _StopRequest()
if __name__ == "__main__":       # python -m muscle_ros.ros.node: before the slow imports
    _STOP.install()

import math
import threading
import time
from dataclasses import dataclass, field

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from ..model import SceneError
from ..model.options import JOINT_LIMIT_POLICIES, TIME_STEP_RANGE
from ..model.spec import SOLVER_MODES
from ..scene import Scene
from . import diagnostics as diag
from .joint_input import EMPTY, INVALID, MISMATCH, NO_POSITIONS, JointInput, LatestPosture
from .marker_codec import encode_marker_array
from . import robot_description
from .markers import MuscleMarkers
from .scene_loading import load_scene

__all__ = ["MuscleNode", "main", "load_scene", "NodeStats", "PARAMETERS", "VOLUME_RULES"]

NODE_NAME = "muscle_node"
#: Seconds between two logs of the same warning.
THROTTLE_SEC = 5.0
ARRAY_PERIOD = 1.0          # s: the latched MarkerArray is refreshed at most this often
#: Period of the housekeeping timer (late subscribers, trailing markers).
HOUSEKEEPING_SEC = 0.1
#: The stream counts as idle (trailing markers may go out) after this long without
#: input, or one marker period when that is longer.
IDLE_SEC = 0.05
#: s of message time: slack when comparing against a marker period (stamps are ns).
STAMP_SLACK_SEC = 1e-9
#: Longest wait of main()'s spin loop, so a stop request is seen this soon.
SPIN_PERIOD_SEC = 0.1
#: Queue depths: markers (reliable), latched array, streamed arrays, diagnostics.
MARKER_DEPTH, ARRAY_DEPTH, STREAM_DEPTH, DIAGNOSTICS_DEPTH = 20, 1, 5, 10
#: Keep-last depth of the joint_states subscription: the most messages one callback
#: takes (latest wins); more than that arrive only when an update takes longer than
#: 100 ms at 1 kHz, and the middleware then drops the oldest, uncounted.
INPUT_DEPTH = 100
#: Default ``max_marker_rate`` (Hz): RViz renders at most 30 frames a second by default
#: (Global Options -> Frame Rate), so more marker sets are never seen; fewer leave
#: time for the model at a fast input (a set costs a few ms, see doc/node.md).
DEFAULT_MARKER_RATE = 30.0
#: Default ``max_lag`` (s): the latency a 1 kHz stream may see (its target p99) and half
#: a 100 Hz period. Messages that arrive together (a burst) are all run while they are
#: this fresh; only a node that has fallen behind skips.
DEFAULT_MAX_LAG = 0.005
from ..model.mesh import RULES as VOLUME_RULES  # noqa: E402
DEFAULT_COLOR = [0.80, 0.25, 0.25, 1.0]


# ----------------------------------------------------------------------------
# Small helpers of the node
# ----------------------------------------------------------------------------
class _MarkerGate:
    """``max_marker_rate`` in stream time: an update is due when at least one
    period of message time has passed since the last published one (0 Hz:
    always). Time going backwards makes the next update due."""

    def __init__(self, rate: float = 0.0):
        self.rate = rate
        self.last: float | None = None

    @property
    def period(self) -> float:
        return 1.0 / self.rate if self.rate > 0 else 0.0

    def due(self, t: float | None) -> bool:
        if self.rate <= 0 or t is None or self.last is None or t < self.last:
            return True
        return t - self.last >= self.period - STAMP_SLACK_SEC

    def mark(self, t: float | None) -> None:
        # the next period counts from when this one was due, not from this update's
        # stamp: otherwise each publication loses up to one input interval and a
        # 30 Hz cap on a 100 Hz stream gives 25 sets/s
        if (self.rate > 0 and t is not None and self.last is not None
                and self.last <= t < self.last + 2.0 * self.period):
            self.last += self.period
        else:
            self.last = t

    def reset(self) -> None:
        self.last = None


class _Throttle:
    """Cheap per-kind gate in front of the logger: rclpy's ``throttle_duration_sec``
    inspects the caller's frame and source line on every call, suppressed or
    not (~0.2 ms); this check costs a dict lookup."""

    def __init__(self, period: float):
        self.period = period
        self._next: dict = {}

    def ready(self, kind: str) -> bool:
        now = time.monotonic()
        if now < self._next.get(kind, 0.0):
            return False
        self._next[kind] = now + self.period
        return True


@dataclass
class NodeStats:
    """Counters of what the node did (read by tests, shown in ``/diagnostics``)."""

    received: int = 0            # JointState messages
    updates: int = 0             # model updates driven by a message
    recomputed: int = 0          # of those, postures actually recomputed
    empty: int = 0               # empty messages ignored
    dropped: int = 0             # messages dropped (mismatch, no positions, invalid)
    skipped: int = 0             # accepted messages a newer one superseded before an update
    non_finite: int = 0          # messages with a non-finite value for a known joint
    time_resets: int = 0         # time went backwards
    bad_results: int = 0         # updates whose result was not finite (not published)
    errors: int = 0              # exceptions caught in an update
    not_converged: int = 0       # updates in which some muscle did not converge
    clamped: int = 0             # messages with a joint clamped to its limits
    steps_clamped: int = 0       # dynamic updates whose gap was clamped to max_steps
    mesh_updates: int = 0        # scene.update calls that asked for meshes
    line_updates: int = 0        # scene.update calls without meshes
    marker_batches: int = 0      # times the markers were published
    unchanged: int = 0           # muscle markers not re-sent (moved < resend_tolerance)
    diagnostics: int = 0         # per-update diagnostic arrays published
    warnings: dict = field(default_factory=dict)   # kind -> warnings logged

    def warned(self, kind: str) -> None:
        self.warnings[kind] = self.warnings.get(kind, 0) + 1


@dataclass
class _Loaded:
    """A scene and what the node derives from it."""

    scene: Scene
    label: str
    joint_input: JointInput
    markers: MuscleMarkers
    rest_joints: dict            # joint -> value at rest (where an update error returns)
    reports: diag.SceneReports   # the per-muscle diagnostics of an update
    unknown_reported: bool = False


def _descriptor(description, *, type_=None, read_only=False, frange=None, irange=None,
                constraints=""):
    d = ParameterDescriptor(description=description, read_only=read_only,
                            additional_constraints=constraints)
    if type_ is not None:
        d.type = type_
    if frange is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(frange[0]),
                                                     to_value=float(frange[1]), step=0.0)]
    if irange is not None:
        d.integer_range = [IntegerRange(from_value=int(irange[0]), to_value=int(irange[1]),
                                        step=0)]
    return d


_SA = ParameterType.PARAMETER_STRING_ARRAY
#: name -> (default, descriptor). "0 / empty = the scene's value" for solver settings.
PARAMETERS = {
    "scene_file": ("", _descriptor(
        "Scene YAML file. Empty: the bundled arm scene (unless scene_yaml is set). "
        "Changing it reloads the scene; ~/reload re-reads it.")),
    "scene_yaml": ("", _descriptor(
        "Scene YAML content, like robot_description; takes precedence over scene_file.")),
    "muscles": (Parameter.Type.STRING_ARRAY, _descriptor(
        "Muscles to model (a subset of the scene's); unset or empty: all.", type_=_SA)),
    "frame_id": ("", _descriptor("header.frame_id of the outputs; empty: the scene's frame_id.")),
    "lod": (1.0, _descriptor(
        "Level of detail: factor on every muscle mesh's rings and sides (needs a restart).",
        read_only=True, frange=(0.1, 4.0))),
    "mode": ("", _descriptor("Solver mode; empty: the scene's.",
                             constraints="'' or one of " + ", ".join(SOLVER_MODES))),
    "tolerance": (0.0, _descriptor("Newton residual tolerance; 0: the scene's.",
                                   frange=(0.0, 1.0))),
    "max_iterations": (0, _descriptor("Newton iterations per posture (per step when dynamic); "
                                      "0: the scene's.", irange=(0, 10000))),
    "time_step": (0.0, _descriptor(
        f"Internal step of the dynamic mode (s), {TIME_STEP_RANGE[0]:g} .. "
        f"{TIME_STEP_RANGE[1]:g}; 0: the scene's.", frange=(0.0, TIME_STEP_RANGE[1]),
        constraints=f"0 or within [{TIME_STEP_RANGE[0]:g}, {TIME_STEP_RANGE[1]:g}]")),
    "max_gap": (0.0, _descriptor("Longest time gap integrated in dynamic mode (s); "
                                 "0: the scene's.", frange=(0.0, 60.0))),
    "max_marker_rate": (DEFAULT_MARKER_RATE, _descriptor(
        "Most marker publications per second of message time; 0: every update. The "
        "default, 30, is RViz's default frame rate.", frange=(0.0, 1000.0))),
    "max_lag": (DEFAULT_MAX_LAG, _descriptor(
        "Latest wins: a JointState that waited longer than this (s) while a newer one "
        "waits gets no update of its own (its joints go into the newer one's; counted as "
        "skipped). 0: only ever the newest.", frange=(0.0, 10.0))),
    "marker_array": (False, _descriptor(
        "Publish one MarkerArray per update on muscle_markers_stream instead of a Marker "
        "per muscle on muscle_markers.")),
    "resend_tolerance": (0.0, _descriptor(
        "A muscle whose mesh moved less than this (m, largest vertex displacement) since "
        "its last Marker is not sent again; 0: every muscle on every marker update.",
        frange=(0.0, 1.0))),
    "strain_colors": (False, _descriptor(
        "Per-vertex colours from the strain (blue shortened, red lengthened).")),
    "color": (list(DEFAULT_COLOR), _descriptor(
        "Marker colour RGBA, each in [0, 1].", constraints="4 values in [0, 1]")),
    "volume_rule": ("volume", _descriptor(
        "Radial scaling rule of the meshes: 'volume' (1/sqrt(e), keeps volume), "
        "'paper' (sqrt(e)), 'exact' (volume rule plus an exact-volume factor).",
        constraints="one of " + ", ".join(VOLUME_RULES))),
    "joint_limits": ("clamp", _descriptor(
        "Joint values outside a joint's limits: 'clamp' (to the nearest limit, counted and "
        "warned about) or 'free' (used as given). Continuous joints and open limits are "
        "never clamped.", constraints="one of " + ", ".join(JOINT_LIMIT_POLICIES))),
    "diagnostics_rate": (1.0, _descriptor("Rate of the /diagnostics aggregate (Hz); 0: off.",
                                          frange=(0.0, 100.0))),
}
_RELOAD_KEYS = ("scene_file", "scene_yaml", "muscles")
#: Parameters that are core options (``scene.set_options``); the solver ones take
#: the scene file's value at 0 / "".
_SOLVER_KEYS = ("mode", "tolerance", "max_iterations", "time_step", "max_gap")
_OPTION_KEYS = _SOLVER_KEYS + ("volume_rule", "strain_colors", "joint_limits")
#: Parameters that change what the markers look like.
_MARKER_KEYS = ("frame_id", "color", "strain_colors", "volume_rule", "marker_array",
                "resend_tolerance")


def _validate(cfg: dict) -> str | None:
    """Reason why the node's own parameters in ``cfg`` are invalid, or None.
    Ranges are checked by rclpy, the core options by ``scene.set_options``."""
    c = cfg["color"]
    if len(c) != 4 or not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in c):
        return f"color must be 4 values (RGBA) in [0, 1], got {list(c)}"
    if len(set(cfg["muscles"])) != len(cfg["muscles"]):
        return f"muscles lists a name twice: {cfg['muscles']}"
    return None


def _options(cfg: dict, solver) -> dict:
    """The core options ``cfg`` asks for (``scene.set_options`` keywords); ``solver``
    is the scene file's solver section, used where a parameter is 0 / ""."""
    out = {k: cfg[k] or getattr(solver, k) for k in _SOLVER_KEYS}
    out["volume_rule"] = cfg["volume_rule"]
    out["strain_colors"] = bool(cfg["strain_colors"])
    out["joint_limits"] = cfg["joint_limits"]
    return out


# ----------------------------------------------------------------------------
# The node
# ----------------------------------------------------------------------------
class MuscleNode(Node):
    """The muscle node. ``kwargs`` go to :class:`rclpy.node.Node` (``context``,
    ``parameter_overrides``, ``namespace``...). Raises on a scene that cannot be
    loaded or an invalid parameter override."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        self._lock = threading.RLock()
        self.stats = NodeStats()
        self._throttle = _Throttle(THROTTLE_SEC)
        self._cfg = {}
        for name, (default, desc) in PARAMETERS.items():
            self._cfg[name] = self._value(self.declare_parameter(name, default, desc))
        reason = _validate(self._cfg)
        if reason:
            raise ValueError(f"invalid parameter: {reason}")
        self._m = self._build(self._cfg)
        self._gate = _MarkerGate(self._cfg["max_marker_rate"])
        self._markers_current = False
        self._delete_pending = True       # clear what a previous run left in RViz
        self._array_blobs = None          # the newest scene for the latched array
        self._pending = LatestPosture()   # accepted input not yet updated for
        self._subscribers_seen = 0        # marker subscribers at the last look
        self._volumes = diag.VolumeRatios()
        self._array_sent = -math.inf      # monotonic time of the last array
        self._last_stamp = (0, 0)
        self._last_t: float | None = None
        self._last_input_mono = -math.inf
        self._reports: list = []
        self._agg_prev = (time.monotonic(), 0, 0, 0)

        reliable = QoSProfile(depth=MARKER_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                              history=HistoryPolicy.KEEP_LAST)
        latched = QoSProfile(depth=ARRAY_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             history=HistoryPolicy.KEEP_LAST)
        overridable = QoSOverridingOptions.with_default_policies()
        self._marker_pub = self.create_publisher(Marker, "muscle_markers", reliable,
                                                 qos_overriding_options=overridable)
        self._array_pub = self.create_publisher(MarkerArray, "muscle_markers_array", latched,
                                                qos_overriding_options=overridable)
        self._stream_pub = self.create_publisher(MarkerArray, "muscle_markers_stream",
                                                 QoSProfile(depth=STREAM_DEPTH,
                                                            reliability=ReliabilityPolicy.RELIABLE,
                                                            history=HistoryPolicy.KEEP_LAST),
                                                 qos_overriding_options=overridable)
        self._diag_pub = self.create_publisher(DiagnosticArray, "muscle_diagnostics",
                                               DIAGNOSTICS_DEPTH)
        self._agg_pub = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_DEPTH)
        # best effort, keep last INPUT_DEPTH: the callback takes whatever waits (latest
        # wins), so the depth only bounds what can be counted as skipped
        self._sub = self.create_subscription(
            JointState, "joint_states", self._on_joint_state,
            QoSProfile(depth=INPUT_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST),
            qos_overriding_options=QoSOverridingOptions.with_default_policies())
        self._reload_srv = self.create_service(Trigger, "~/reload", self._on_reload)
        self._robot_description = robot_description.attach(self)
        self._housekeeping = self.create_timer(HOUSEKEEPING_SEC, self._on_housekeeping)
        self._agg_timer = None
        self._set_agg_timer(self._cfg["diagnostics_rate"])
        self.add_on_set_parameters_callback(self._on_set_parameters)
        sc = self._m.scene
        self.get_logger().info(
            f"scene {self._m.label}: {len(sc.muscle_names)} muscles {sc.muscle_names}, "
            f"joints {sc.joint_names}, frame '{self.frame_id}'; listening on "
            f"{self._sub.topic_name}")

    # -- configuration ------------------------------------------------------
    @staticmethod
    def _value(param):
        v = param.value
        if param.name == "muscles":
            return [str(s) for s in v] if v else []
        if param.name == "color":
            return [float(c) for c in v] if v is not None else []
        return v

    @property
    def scene(self) -> Scene:
        """The scene currently running."""
        return self._m.scene

    @property
    def frame_id(self) -> str:
        return self._frame_id(self._cfg, self._m.scene)

    @staticmethod
    def _frame_id(cfg: dict, scene: Scene) -> str:
        return cfg["frame_id"] or scene.model.spec.frame_id

    def _build(self, cfg: dict) -> _Loaded:
        """A scene for ``cfg`` with its options applied; raises on a bad scene
        (SceneError, OSError, KeyError) or option (ValueError)."""
        rd = getattr(self, "_robot_description", None)    # the skeleton from the topic
        scene, label = (rd.load_scene if rd else load_scene)(
            cfg["scene_file"], cfg["scene_yaml"], cfg["muscles"], cfg["lod"])
        spec = scene.model.spec
        scene.set_options(**_options(cfg, spec.solver))
        markers = MuscleMarkers(spec.muscles, scene.muscle_names, self._frame_id(cfg, scene),
                                cfg["color"], cfg["strain_colors"])
        last_t = self._m.joint_input.last_t if hasattr(self, "_m") else None
        return _Loaded(scene, label, JointInput(scene.joint_names, last_t), markers,
                       scene.joint_positions(), diag.SceneReports(markers.ranges))

    def _install(self, new: _Loaded) -> None:
        """Swap in a new scene, keeping the joint positions the old one had."""
        new.scene.set_joints(self._m.scene.joint_positions())
        self._m = new
        self._volumes.clear()             # a new scene has new rest volumes
        self._reports = []
        self._markers_current = False
        self._delete_pending = True

    def _set_agg_timer(self, rate: float) -> None:
        if self._agg_timer is not None:
            self.destroy_timer(self._agg_timer)
            self._agg_timer = None
        if rate > 0:
            self._agg_timer = self.create_timer(1.0 / rate, self._on_aggregate)

    def _on_set_parameters(self, params) -> SetParametersResult:
        ours = {p.name: p for p in params if p.name in PARAMETERS}
        if not ours:
            return SetParametersResult(successful=True)
        with self._lock:
            cfg = dict(self._cfg)
            for name, p in ours.items():
                cfg[name] = self._value(p)
            reason = _validate(cfg)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            changed = {k for k in ours if cfg[k] != self._cfg[k]}
            new = None
            try:
                if changed & set(_RELOAD_KEYS):
                    new = self._build(cfg)
                elif changed & set(_OPTION_KEYS):
                    # validated by the core; on ValueError nothing has changed
                    self._m.scene.set_options(**_options(cfg, self._m.scene.model.spec.solver))
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=_one_line(exc))
            except (SceneError, OSError, KeyError) as exc:
                return SetParametersResult(successful=False,
                                           reason=f"scene not changed: {_one_line(exc)}")
            self._cfg = cfg
            if new is not None:
                self._install(new)
                self.get_logger().info(f"scene {new.label}: muscles {new.scene.muscle_names}")
            if "max_marker_rate" in changed:
                self._gate.rate = cfg["max_marker_rate"]
            markers = self._m.markers
            markers.frame_id, markers.color = self.frame_id, cfg["color"]
            markers.strain = bool(cfg["strain_colors"])
            if "diagnostics_rate" in changed:
                self._set_agg_timer(cfg["diagnostics_rate"])
            if changed & set(_MARKER_KEYS):
                self._markers_current = False
                markers.forget()
        return SetParametersResult(successful=True)

    # -- input --------------------------------------------------------------
    def _on_joint_state(self, msg: JointState, info: dict) -> None:
        """Take this message and every one already waiting behind it, and run them in
        order; one that waited longer than ``max_lag`` while a newer one waits is only
        checked and merged into the next update (latest wins, counted as skipped).
        ``info`` is rclpy's message info (two parameters: rclpy passes it).
        """
        with self._lock:
            try:
                batch = [(msg, info)]
                batch.extend(self._waiting())
                last = len(batch) - 1
                lag = self._cfg["max_lag"]
                for i, (m, mi) in enumerate(batch):
                    self._intake(m, self.get_clock().now().nanoseconds * 1e-9)
                    if i == last or _waited(mi) <= lag:
                        self._run_pending()
            except Exception as exc:        # noqa: BLE001 - input never kills the node
                self._pending.take()
                self.stats.errors += 1
                if self._throttle.ready("error"):
                    self.stats.warned("error")
                    self.get_logger().error(f"update failed ({_one_line(exc)}); joints back "
                                            "to their rest values",
                                            throttle_duration_sec=THROTTLE_SEC)
                try:
                    self._m.scene.set_joints(self._m.rest_joints)
                except Exception:           # noqa: BLE001
                    pass

    def _waiting(self):
        """``(message, info)`` of the JointState messages already in the subscription's
        queue, oldest first, at most :data:`INPUT_DEPTH` (taken as the executor takes
        them; rclpy has no public call for it, and without one the node takes one
        message per callback and the middleware's keep-last depth bounds the queue)."""
        handle = getattr(self._sub, "handle", None)
        take = getattr(handle, "take_message", None)
        if take is None:
            return
        for _ in range(INPUT_DEPTH):
            with handle:
                taken = take(JointState, False)
            if taken is None:
                return
            yield taken

    def _intake(self, msg: JointState, now: float) -> None:
        """Check one message, count and warn (throttled) about what is wrong with it,
        and merge an accepted one into the pending posture."""
        st, m = self.stats, self._m
        st.received += 1
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        sample = m.joint_input.convert(msg.name, msg.position, stamp, now)
        if sample.status == EMPTY:
            st.empty += 1
            return
        log = self.get_logger()
        if sample.status != "ok":
            st.dropped += 1
            if self._throttle.ready(sample.status):
                st.warned(sample.status)
                if sample.status == MISMATCH:
                    log.warning(f"dropped a JointState with {sample.n_names} names and "
                                f"{sample.n_positions} positions (they must match)",
                                throttle_duration_sec=THROTTLE_SEC)
                elif sample.status == NO_POSITIONS:
                    log.warning(f"ignored a JointState about {sample.n_names} joint(s) whose "
                                "position member was empty", throttle_duration_sec=THROTTLE_SEC)
                elif sample.status == INVALID:
                    log.warning("dropped a JointState whose positions are not numbers",
                                throttle_duration_sec=THROTTLE_SEC)
            return
        if sample.non_finite:
            st.non_finite += 1
            if self._throttle.ready("non_finite"):
                st.warned("non_finite")
                log.warning(f"ignored non-finite position(s) of {list(sample.non_finite)}; "
                            "they keep their last value", throttle_duration_sec=THROTTLE_SEC)
        if not m.unknown_reported and len(sample.positions) + len(sample.non_finite) \
                < sample.n_names:
            names = sample.unknown_names(5)
            if names:
                m.unknown_reported = True
                log.info(f"ignoring joints the scene does not drive, e.g. {names} "
                         "(logged once)")
        if sample.time_reset:
            st.time_resets += 1
            self._gate.reset()
            if self._throttle.ready("time_reset"):
                st.warned("time_reset")
                log.warning(f"time went backwards by {sample.time_jump:.3f} s (a bag loop?): "
                            "dynamic state reset", throttle_duration_sec=THROTTLE_SEC)
        self._pending.add(sample, stamp)

    def _run_pending(self) -> None:
        """One update for the pending posture (if any): action lines and diagnostics
        always, meshes and markers when due (``max_marker_rate``) and wanted."""
        positions, t, stamp, count = self._pending.take()
        if count == 0:
            return
        st = self.stats
        st.skipped += count - 1
        want = self._gate.due(t) and self._marker_subscribers() > 0
        st.updates += 1
        self._last_input_mono = time.monotonic()
        result = self._update(positions, t, want, stamp)
        if result is None:
            return
        self._last_stamp, self._last_t = stamp, t
        self._flag(result)
        if result.recomputed:
            st.recomputed += 1
            self._markers_current = False
        self._publish_diagnostics(result, stamp)
        if want and not self._markers_current:
            self._publish_markers(result, stamp)
            self._gate.mark(t)

    def _flag(self, result) -> None:
        """Count and warn (throttled) about what an update had to flag: muscles that
        did not converge, joints clamped to their limits, a gap clamped to the cap
        on internal steps."""
        st, log = self.stats, self.get_logger()
        if not result.converged:
            st.not_converged += 1
            if self._throttle.ready("not_converged"):
                st.warned("not_converged")
                names = [m.name for m in result if not m.converged]
                opt = self._m.scene.options
                log.warning(f"{len(names)} muscle(s) did not converge: {names[:5]} (worst "
                            f"residual {result.residual:.3g} > tolerance {opt.tolerance:g} "
                            f"after {result.iterations} iterations; max_iterations "
                            f"{opt.max_iterations}); published flagged",
                            throttle_duration_sec=THROTTLE_SEC)
        if result.clamped_joints:
            st.clamped += 1
            if self._throttle.ready("clamped"):
                st.warned("clamped")
                log.warning(f"joint value(s) outside the limits clamped: "
                            f"{list(result.clamped_joints)[:5]} (joint_limits: clamp)",
                            throttle_duration_sec=THROTTLE_SEC)
        if result.steps_clamped:
            st.steps_clamped += 1
            if self._throttle.ready("steps_clamped"):
                st.warned("steps_clamped")
                opt = self._m.scene.options
                log.warning(f"a time gap needed more than max_steps ({opt.max_steps}) internal "
                            f"steps of {opt.time_step:g} s: clamped",
                            throttle_duration_sec=THROTTLE_SEC)

    def _marker_subscribers(self) -> int:
        """Subscribers of the marker topics. One more on the live ones than last time:
        the next markers send every muscle (a new subscriber has seen none of them;
        the latched array always holds every muscle)."""
        live = self._marker_pub.get_subscription_count() + \
            self._stream_pub.get_subscription_count()
        if live > self._subscribers_seen:
            self._m.markers.forget()
            self._markers_current = False
        self._subscribers_seen = live
        return live + self._array_pub.get_subscription_count()

    def _update(self, positions: dict, t, meshes: bool, stamp):
        """One core update; the result, or None when it must not be published.

        This is the node's one finiteness check: a result the core rejected, or
        with any number that is not finite, is counted, warned about (throttled)
        and not published; the core has kept its last state.
        """
        if meshes:
            self.stats.mesh_updates += 1
        else:
            self.stats.line_updates += 1
        result = self._m.scene.update(positions, t, meshes=meshes)
        if result.posture_rejected or not diag.result_is_finite(result):
            self.stats.bad_results += 1
            if self._throttle.ready("bad_result"):
                self.stats.warned("bad_result")
                self.get_logger().warning(
                    "the model could not use this posture (non-finite or absurd numbers: a "
                    "joint far out of range?); it kept the last state, nothing published",
                    throttle_duration_sec=THROTTLE_SEC)
            return None
        if meshes:
            self._volumes.record(result, stamp)
        return result

    # -- output -------------------------------------------------------------
    def _publish_diagnostics(self, result, stamp) -> None:
        m = self._m
        self._reports = m.reports(result, self._volumes)
        self._diag_pub.publish(diag.encode_diagnostic_array(
            self._reports, self.get_name(), m.label, *stamp, self.frame_id))
        self.stats.diagnostics += 1

    def _publish_markers(self, result, stamp) -> None:
        """The markers of ``result``: a Marker per muscle on ``muscle_markers``, or one
        MarkerArray on ``muscle_markers_stream`` (``marker_array``); with
        ``resend_tolerance`` only the muscles that moved more than it."""
        markers, cfg, st = self._m.markers, self._cfg, self.stats
        sec, nsec = stamp
        blobs, unchanged = markers.encode_changed(result, sec, nsec, cfg["resend_tolerance"])
        st.unchanged += unchanged
        if self._delete_pending:        # clear what a previous run or scene left in RViz
            blobs.insert(0, markers.delete_all(sec, nsec))
            self._delete_pending = False
        if cfg["marker_array"]:
            if blobs:
                self._stream_pub.publish(encode_marker_array(blobs))
        else:
            for data in blobs:
                self._marker_pub.publish(data)
        # the latched array is the whole scene (DELETEALL first, then every muscle's last
        # Marker) for late subscribers: refreshed at most every ARRAY_PERIOD s of wall
        # time, the housekeeping timer sends the newest one when a refresh was held back
        self._array_blobs = [markers.delete_all(sec, nsec)] + markers.sent
        if time.monotonic() - self._array_sent >= ARRAY_PERIOD:
            self._publish_array()
        self._markers_current = True
        st.marker_batches += 1

    def _publish_array(self) -> None:
        if self._array_blobs is not None:
            self._array_pub.publish(encode_marker_array(self._array_blobs))
            self._array_blobs = None
            self._array_sent = time.monotonic()

    # -- timers and services ------------------------------------------------
    def _on_housekeeping(self) -> None:
        """Publish markers that are owed: to a subscriber that arrived while the
        stream was idle, or the last posture held back by ``max_marker_rate``."""
        with self._lock:
            if self._array_blobs is not None and \
                    time.monotonic() - self._array_sent >= ARRAY_PERIOD:
                self._publish_array()
            if self._markers_current or self._marker_subscribers() == 0:
                return
            if time.monotonic() - self._last_input_mono < max(self._gate.period, IDLE_SEC):
                return                      # still streaming: the next due update publishes
            try:
                result = self._update({}, self._last_t, True, self._last_stamp)
                if result is None:
                    return
                if not self._reports:
                    self._reports = self._m.reports(result, self._volumes)
                self._publish_markers(result, self._last_stamp)
            except Exception as exc:        # noqa: BLE001
                self.stats.errors += 1
                if self._throttle.ready("error"):
                    self.stats.warned("error")
                    self.get_logger().error(f"update failed ({_one_line(exc)})",
                                            throttle_duration_sec=THROTTLE_SEC)
                return
            self._gate.mark(self._last_t)

    def _on_aggregate(self) -> None:
        with self._lock:
            st, name, m = self.stats, self.get_name(), self._m
            now_mono = time.monotonic()
            t0, updates0, bad0, unconv0 = self._agg_prev
            dt = now_mono - t0
            bad = st.dropped + st.non_finite + st.bad_results + st.errors
            self._agg_prev = (now_mono, st.updates, bad, st.not_converged)
            rate = (st.updates - updates0) / dt if dt > 0 else 0.0
            if bad > bad0:
                level, msg = diag.WARN, f"{bad - bad0} bad input message(s) since the last report"
            elif st.not_converged > unconv0:
                level, msg = diag.WARN, (f"{st.not_converged - unconv0} update(s) did not "
                                         "converge since the last report")
            elif st.updates == 0:
                level, msg = diag.OK, "waiting for joint_states"
            else:
                level, msg = diag.OK, f"{rate:.1f} updates/s"
            values = [("scene", m.label), ("muscles", " ".join(m.scene.muscle_names)),
                      ("update_rate", diag.fmt(rate)), ("received", diag.fmt(st.received)),
                      ("updates", diag.fmt(st.updates)), ("recomputed", diag.fmt(st.recomputed)),
                      ("skipped", diag.fmt(st.skipped)),
                      ("dropped", diag.fmt(st.dropped)), ("non_finite", diag.fmt(st.non_finite)),
                      ("time_resets", diag.fmt(st.time_resets)),
                      ("not_converged", diag.fmt(st.not_converged)),
                      ("clamped", diag.fmt(st.clamped)),
                      ("steps_clamped", diag.fmt(st.steps_clamped)),
                      ("marker_batches", diag.fmt(st.marker_batches)),
                      ("mesh_updates", diag.fmt(st.mesh_updates)),
                      ("markers_unchanged", diag.fmt(st.unchanged)),
                      ("marker_subscribers", diag.fmt(self._marker_subscribers()))]
            statuses = [diag.to_status(f"{name}: model", level, msg, m.label, values)]
            statuses += [diag.report_status(r, name, m.label) for r in self._reports]
            stamp = self.get_clock().now().to_msg()
            self._agg_pub.publish(diag.diagnostic_array(statuses, stamp.sec, stamp.nanosec))

    def _on_reload(self, request, response):
        with self._lock:
            try:
                new = self._build(self._cfg)
            except (SceneError, OSError, KeyError, ValueError) as exc:
                response.success = False
                response.message = (f"reload failed, still running the previous scene "
                                    f"({self._m.label}): {_message(exc)}")
                self.get_logger().error(response.message)
                return response
            self._install(new)
            sc = new.scene
            response.success = True
            response.message = (f"reloaded {new.label}: {len(sc.muscle_names)} muscles "
                                f"{sc.muscle_names}")
            self.get_logger().info(response.message)
        return response


def _waited(info) -> float:
    """Seconds since the middleware received the message ``info`` describes (rclpy's
    message info, ``received_timestamp`` in ns of the system clock); 0 when unknown."""
    received = info.get("received_timestamp") if info else None
    if not received:
        return 0.0
    return max(0.0, (time.time_ns() - received) * 1e-9)


def _one_line(exc: BaseException) -> str:
    return _message(exc).replace("\n", "; ")


def _message(exc: BaseException) -> str:
    """What went wrong, for a person (KeyError without its quotes, a hint for the
    YAML integer given to a double parameter)."""
    text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
    if isinstance(exc, ParameterException) and "expecting type 'DOUBLE'" in text:
        text += " (write doubles with a decimal point: 2.0, not 2)"
    return text.strip() or type(exc).__name__


def _spin(node: Node) -> None:
    """Spin ``node`` until a stop is requested (SIGINT, SIGTERM) or the context
    is shut down by somebody else."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not _STOP.requested and node.context.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD_SEC)
    except ExternalShutdownException:
        pass
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=SPIN_PERIOD_SEC)


def main(args=None) -> int:
    """Entry point of ``muscle_node``: init, spin until Ctrl-C, clean up; 0 on a
    requested stop, 1 when the scene or a parameter is unusable (the reason is
    logged).

    SIGINT and SIGTERM are handled here, not by rclpy: rclpy's handler shuts the
    context down from under a running wait or callback, which then fails with a
    traceback. Ours only requests the stop; the loop ends, the node is destroyed
    and the context shut down, once.
    """
    _STOP.install()
    code = 0
    node = None
    try:
        if _STOP.requested:              # Ctrl-C while the modules were still loading
            return 0
        from .middleware import use_bundled_profile
        use_bundled_profile()            # our Fast DDS profile unless the user set one
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        try:
            if not _STOP.requested:
                node = MuscleNode()
            if node is not None and not _STOP.requested:
                _spin(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except (SceneError, OSError, KeyError, ValueError, ParameterException) as exc:
            # a scene that cannot be loaded or a bad parameter: say why, exit 1
            rclpy.logging.get_logger(NODE_NAME).fatal(f"cannot start: {_message(exc)}")
            code = 1
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    finally:
        _STOP.restore()
    return code


if __name__ == "__main__":
    import sys
    sys.exit(main())
