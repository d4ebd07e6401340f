"""The core's public entry point: a compiled scene and its per-update state.

    from muscle_ros.model import Scene
    scene = Scene.from_file("config/arm.yaml")
    result = scene.update({"elbow_flexion": 1.2}, t=0.5)
    result["biceps_long"].length, result["biceps_long"].elongation

``Scene`` holds the compiled, immutable model (skeleton, action lines, fields)
and a separate mutable state (joint positions, node positions and velocities);
``update`` runs kinematics -> predefined behaviours -> relaxation for all
muscles at once and returns per-muscle views of the state arrays.
"""
from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field, replace

import numpy as np

from . import action_line as al
from . import fields as fieldmod
from . import kernels
from . import frames as framemod
from . import mesh as meshmod
from .spec import SceneSpec
from .skeleton import JointPositions, Skeleton

REST_TOLERANCE = 1e-10
MAX_COORDINATE = 1e6        # m: a posture that puts a node farther away is rejected


SOLVER_MODES = ("quasi_static", "dynamic")


@dataclass(frozen=True)
class Options:
    """Run-time options of an update.

    mode : ``quasi_static`` (equilibrium per posture) or ``dynamic`` (inertia carried)
    tolerance : float          largest net force / pretension at convergence (> 0)
    max_iterations : int       Newton iterations per solve (>= 1)
    time_step : float          s, internal step of the dynamic mode (> 0)
    max_gap : float            s, longest time gap integrated (longer: clamped)
    volume_rule : str          ``volume`` (1/sqrt e), ``paper`` (sqrt e) or ``exact``
    strain_colors : bool       per-vertex strain colours in the results
    """

    mode: str = "quasi_static"
    tolerance: float = 1e-4
    max_iterations: int = 60
    time_step: float = 0.002
    max_gap: float = 0.1
    volume_rule: str = "volume"
    strain_colors: bool = False

    def validate(self):
        """Raise ``ValueError`` naming the first option out of range."""
        if self.mode not in SOLVER_MODES:
            raise ValueError(f"mode must be one of {SOLVER_MODES}, got {self.mode!r}")
        for name in ("tolerance", "time_step", "max_gap"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise ValueError(f"max_iterations must be an integer >= 1, got {self.max_iterations!r}")
        if self.volume_rule not in meshmod.RULES:
            raise ValueError(f"volume_rule must be one of {meshmod.RULES}, "
                             f"got {self.volume_rule!r}")


@dataclass
class MuscleResult:
    """One muscle after an update.

    nodes : (n, 3) float      action-line node positions (m, scene frame)
    length : float            action-line length (m)
    rest_length : float       length of the relaxed rest line (m)
    elongation : (n-1,) float per-segment length / relaxed rest length
    iterations : int          Newton iterations of this update (shared by all muscles)
    residual : float          final largest net force / pretension on a dynamic node
    """

    name: str
    nodes: np.ndarray
    length: float
    rest_length: float
    elongation: np.ndarray
    iterations: int
    residual: float
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None
    volume: float | None = None
    rest_volume: float | None = None
    colors: np.ndarray | None = None
    frames: np.ndarray | None = None     # (n, 3, 3) node frames (columns X, Y, Z), with meshes

    @property
    def length_ratio(self) -> float:
        return self.length / self.rest_length


@dataclass
class UpdateResult:
    """All muscles after one update; ``result[name]`` gives a :class:`MuscleResult`."""

    muscles: dict
    t: float | None
    iterations: int
    residual: float
    unknown_joints: list = field(default_factory=list)
    rejected_joints: list = field(default_factory=list)
    reset: bool = False          # dynamic state was reset (time went backwards)
    recomputed: bool = True      # False: identical posture, previous result returned
    posture_rejected: bool = False  # the posture gave non-finite or absurd numbers: the
                                    # state was rolled back and the last result returned
    bones: np.ndarray | None = None  # (B, 4, 4) bone transforms of this posture (root frame)
    bone_names: list = field(default_factory=list)

    def __getitem__(self, name) -> MuscleResult:
        return self.muscles[name]

    def __iter__(self):
        return iter(self.muscles.values())

    def __len__(self):
        return len(self.muscles)


@dataclass
class LineState:
    """What changes per update (the compiled model never does).

    x, v : (N, 3)       node positions (m) and velocities (m/s)
    pred : (N, 3)       predefined positions at the last update
    dynamic : (N,) bool run-time dynamic flags
    t : float | None    time of the last update (s)
    steps : int         internal steps done since ``t0`` (dynamic mode)
    """

    x: np.ndarray
    v: np.ndarray
    pred: np.ndarray
    dynamic: np.ndarray
    t: float | None = None
    t0: float | None = None
    h: float | None = None      # internal step the step count refers to
    steps: int = 0
    q_last: np.ndarray | None = None
    last: UpdateResult | None = None
    last_lines_only: bool = False
    frames: framemod.FrameState = field(default_factory=framemod.FrameState)


class Scene:
    """A compiled muscle scene with its state. Build with :meth:`from_file`,
    :meth:`from_yaml` or from a :class:`SceneSpec`.

    muscles : optional list of muscle names to keep (the others are not compiled).
    """

    def __init__(self, spec: SceneSpec, muscles=None):
        if muscles is not None:
            unknown = [m for m in muscles if m not in {s.name for s in spec.muscles}]
            if unknown:
                raise KeyError(f"unknown muscles {unknown}; the scene has "
                               f"{[s.name for s in spec.muscles]}")
            keep = set(muscles)
            spec = replace(spec, muscles=[m for m in spec.muscles if m.name in keep],
                           fields=[replace(f, muscles=[m for m in f.muscles if m in keep])
                                   if f.muscles is not None else f for f in spec.fields])
            spec.fields = [f for f in spec.fields if f.muscles is None or f.muscles]
        self.spec = spec
        self.frame_id = spec.frame_id
        self.solver = replace(spec.solver)
        used = {b for m in spec.muscles for n in m.nodes for b in n.bones}
        used |= {f.bone for f in spec.fields}
        self.full_skeleton = Skeleton(spec.skeleton)
        self.skeleton = Skeleton(spec.skeleton, keep_bones=used)
        self.joints = JointPositions(self.skeleton)
        bone_rest = self.skeleton.forward(self.skeleton.rest)
        self.lines = al.compile_lines(spec.muscles, self.skeleton.bone_index, bone_rest,
                                      self.solver.gravity, spec.fields)
        self._rest_bones = bone_rest
        self._bones = bone_rest
        self._relax_rest()
        self._volume_rule = "volume"
        self._strain_colors = False
        self.frame_model = framemod.compile_frames(self.lines, self.rest_nodes, bone_rest)
        self.mesh_model = meshmod.compile_meshes(self.lines, self.rest_nodes,
                                                 self.frame_model.rest_frames,
                                                 [m.mesh for m in spec.muscles])
        mm = self.mesh_model
        self._muscle_triangles = [mm.muscle_triangles(m) for m in range(len(mm.vert_adr))]
        self._vertex_range = (np.array([m.shortening for m in spec.muscles])[mm.vert_muscle],
                              np.array([m.lengthening for m in spec.muscles])[mm.vert_muscle])

    # -- mesh options (changing one recomputes the next posture) ---------------
    @property
    def volume_rule(self) -> str:
        """Radial scaling of the meshes: ``volume`` (1/sqrt(e), default), ``paper``
        (sqrt(e), as the scanned text reads) or ``exact`` (rest volume kept exactly)."""
        return self._volume_rule

    @volume_rule.setter
    def volume_rule(self, rule: str):
        if rule not in meshmod.RULES:
            raise ValueError(f"volume_rule must be one of {meshmod.RULES}, got {rule!r}")
        self._volume_rule = rule
        self.state.q_last = None

    @property
    def strain_colors(self) -> bool:
        """Per-vertex strain colours (V, 4) in the results."""
        return self._strain_colors

    @strain_colors.setter
    def strain_colors(self, on: bool):
        self._strain_colors = bool(on)
        self.state.q_last = None

    # -- construction -------------------------------------------------------
    @property
    def joint_names(self) -> list[str]:
        """Joints that a joint stream drives (fixed and mimic joints excluded)."""
        return list(self.skeleton.input_joints)

    @property
    def muscle_names(self) -> list[str]:
        return list(self.lines.muscle_names)

    def _relax_rest(self):
        lm = self.lines
        pred = al.predicted_positions(lm, self._rest_bones)
        pose = fieldmod.pose_fields(lm.fields, self._rest_bones)
        x, it, res = al.minimise(lm, pred.copy(), lm.dynamic0, pred, pose, REST_TOLERANCE, 500)
        self.rest_nodes = x
        seg = np.linalg.norm(np.diff(x, axis=0), axis=1)
        self.rest_segment_length = np.where(lm.seg_real, np.maximum(seg, al.SEG_EPS), 1.0)
        self._adr, self._num = lm.adr.tolist(), lm.num.tolist()
        self._rest_length_list = None         # set below, with rest_length
        self.rest_iterations = it
        self.rest_residual = float(res.max(initial=0.0))
        self.rest_length = np.add.reduceat(np.where(lm.seg_real, seg, 0.0), lm.adr) \
            if lm.n_nodes > 1 else np.zeros(len(lm.adr))
        self._rest_length_list = [float(v) for v in self.rest_length]
        self.state = LineState(x=x.copy(), v=np.zeros_like(x), pred=pred,
                               dynamic=lm.dynamic0.copy(), q_last=None)

    def reset(self):
        """Back to the relaxed rest line at the rest posture."""
        self.joints = JointPositions(self.skeleton)
        self._relax_rest()

    @property
    def model(self):
        """The compiled, immutable pieces: ``skeleton``, ``lines``, ``frames``, ``meshes``,
        ``rest_bones`` (B, 4, 4), ``rest_nodes`` (N, 3), ``spec``."""
        from types import SimpleNamespace
        return SimpleNamespace(skeleton=self.skeleton, lines=self.lines, frames=self.frame_model,
                               meshes=self.mesh_model, rest_bones=self._rest_bones,
                               rest_nodes=self.rest_nodes, spec=self.spec)

    # -- options and joints (the public way to change what an update does) ------
    @property
    def options(self) -> "Options":
        """The run-time options of updates (a frozen :class:`Options`)."""
        sv = self.solver
        return Options(sv.mode, sv.tolerance, sv.max_iterations, sv.time_step, sv.max_gap,
                       self._volume_rule, self._strain_colors)

    def set_options(self, **changes) -> "Options":
        """Change run-time options by name (see :class:`Options`); validated, and the
        next posture is recomputed with them. Raises ``ValueError`` with the reason."""
        new = replace(self.options, **changes)
        new.validate()
        sv = self.solver
        sv.mode, sv.tolerance, sv.max_iterations = new.mode, new.tolerance, new.max_iterations
        sv.time_step, sv.max_gap = new.time_step, new.max_gap
        self._volume_rule, self._strain_colors = new.volume_rule, new.strain_colors
        self.state.q_last = None
        return new

    def joint_positions(self) -> dict:
        """{joint: value} of every input joint, as the next update starts from."""
        return dict(zip(self.joints.names, self.joints.values.tolist()))

    def set_joints(self, positions: dict):
        """Set joint values without updating (e.g. carried over to a reloaded scene)."""
        self.joints.set(positions)
        self.state.q_last = None

    # -- run-time switches ---------------------------------------------------
    def set_dynamic(self, muscle: str, node: int, dynamic: bool):
        """Switch one node between simulated and predefined behaviour. A node switched
        to dynamic continues from where it is, with the velocity it had."""
        m = self.lines.muscle_names.index(muscle)
        if not 0 <= node < self.lines.num[m]:
            raise IndexError(f"muscle '{muscle}' has {self.lines.num[m]} nodes, not {node + 1}")
        self.state.dynamic[self.lines.adr[m] + node] = bool(dynamic)
        self.state.q_last = None

    # -- the update ----------------------------------------------------------
    def update(self, positions: dict | None = None, t: float | None = None,
               meshes: bool = True) -> UpdateResult:
        """Advance to a new posture. ``positions``: {joint: rad or m}; unknown names are
        ignored, non-finite values rejected (the joint keeps its last value), missing
        joints keep their last value. ``t`` (s): time of the posture, used by the
        dynamic mode (``None``: one internal time step after the last update).
        ``meshes=False`` skips the surface meshes (action lines only)."""
        st = self.state
        # the state's arrays are replaced, never written into, by an update: keeping
        # references is enough to roll back
        snapshot = (self.joints.values.copy(), st.x, st.v, st.pred, st.t, st.t0, st.steps,
                    replace(st.frames))
        unknown, rejected = self.joints.set(positions or {})
        if t is not None and not math.isfinite(t):
            t = None
        q = self.joints.values
        quasi = self.solver.mode == "quasi_static"
        if quasi and st.q_last is not None and np.array_equal(q, st.q_last) and st.last \
                and st.last.residual <= self.solver.tolerance and not (meshes and st.last_lines_only):
            return replace(st.last, t=t, unknown_joints=unknown, rejected_joints=rejected,
                           recomputed=False)
        bones = self.skeleton.forward(q)
        self._bones = bones
        pred = al.predicted_positions(self.lines, bones)
        if not (np.isfinite(pred).all() and np.abs(pred).max(initial=0.0) < MAX_COORDINATE):
            return self._roll_back(snapshot, t, unknown, rejected)
        pose = fieldmod.pose_fields(self.lines.fields, bones)
        reset = False
        if quasi:
            iters, res = self._relax(pred, pose)
        else:
            iters, res, reset = self._advance(pred, pose, t)
        st.q_last = q.copy()
        st.t = t if t is not None else st.t
        if reset:
            st.frames = framemod.FrameState()
        result = self._results(iters, res, t, unknown, rejected, reset,
                               bones if meshes else None)
        if not self._finite:
            return self._roll_back(snapshot, t, unknown, rejected)
        st.last_lines_only = not meshes
        st.last = result
        return result

    def _volumes(self, verts) -> np.ndarray:
        """Per-muscle mesh volume (M,) m^3 (compiled kernel when there is one)."""
        mm = self.mesh_model
        if not kernels.AVAILABLE:
            return meshmod.volumes(mm, verts)
        origin = np.zeros((len(mm.vert_adr), 3))
        has = mm.vert_num > 0
        origin[has] = verts[mm.vert_adr[has]]
        return kernels.mesh_volumes(verts, mm.triangles, mm.tri_muscle, origin,
                                    np.zeros(len(mm.vert_adr)))

    def _roll_back(self, snapshot, t, unknown, rejected) -> UpdateResult:
        """Undo an update whose numbers cannot be used; nothing non-finite stays."""
        st = self.state
        (self.joints.values[:], st.x, st.v, st.pred, st.t, st.t0, st.steps,
         st.frames) = snapshot
        st.q_last = None
        last = st.last if st.last is not None else self._results(
            0, np.zeros(len(self.lines.adr)), t, [], [], False, None)
        return replace(last, t=t, unknown_joints=unknown, rejected_joints=rejected,
                       recomputed=False, posture_rejected=True)

    def _relax(self, pred, pose):
        st, lm = self.state, self.lines
        # warm start: carry last equilibrium by the motion of the predefined positions
        x0 = np.where(st.dynamic[:, None], st.x + (pred - st.pred), pred)
        x, it, res = al.minimise(lm, x0, st.dynamic, pred, pose, self.solver.tolerance,
                                 self.solver.max_iterations)
        st.v = np.zeros_like(x)
        st.x, st.pred = x, pred
        return it, res

    def _advance(self, pred, pose, t):
        """Dynamic mode: fixed internal steps of ``time_step`` up to ``t``; the
        predefined positions are interpolated linearly over the gap."""
        st, lm, sv = self.state, self.lines, self.solver
        h = sv.time_step
        reset = False
        if st.h != h:                           # a new internal step: count from now
            st.h = h
            if st.t is not None:
                st.t0, st.steps = st.t, 0
        if t is None:
            n_steps = 1
        elif st.t is None or st.t0 is None:
            st.t0, st.steps = t, 0
            n_steps = 0
        else:
            gap = t - st.t
            if gap < 0:                         # time went backwards (bag loop): reset
                reset = True
                st.t0, st.steps = t, 0
                st.v = np.zeros_like(st.v)
                n_steps = 0
                x, it, res = al.minimise(lm, np.where(st.dynamic[:, None], st.x, pred),
                                         st.dynamic, pred, pose, sv.tolerance, sv.max_iterations)
                st.x, st.pred = x, pred
                return it, res, reset
            if gap > sv.max_gap:                # a pause or a jump: do not integrate it
                st.t0 = t - sv.max_gap - st.steps * h
            target = int(math.floor((t - st.t0) / h + 1e-9))
            n_steps = max(target - st.steps, 0)
            st.steps = target
        total_it, res = 0, np.zeros(len(lm.adr))
        pred0 = p_before = st.pred
        for k in range(1, n_steps + 1):
            p = pred0 + (pred - pred0) * (k / n_steps)
            x_prev = st.x
            # non-dynamic nodes follow their behaviour; their velocity is kept so a
            # node switched to dynamic carries on smoothly
            vfix = (p - p_before) / h
            d = x_prev[1:] - x_prev[:-1]
            ln = np.sqrt(np.einsum("ij,ij->i", d, d) + al.SEG_EPS ** 2)
            inertia = al.Inertia(h, x_prev + h * st.v, x_prev, d / ln[:, None])
            x0 = np.where(st.dynamic[:, None], x_prev + h * st.v, p)
            x, it, res = al.minimise(lm, x0, st.dynamic, p, pose, sv.tolerance,
                                     sv.max_iterations, inertia)
            st.v = np.where(st.dynamic[:, None], (x - x_prev) / h, vfix)
            st.x = x
            total_it += it
            p_before = p
        if n_steps == 0:
            st.x = np.where(st.dynamic[:, None], st.x, pred)
        st.pred = pred
        return total_it, res, reset

    def _results(self, iters, res, t, unknown, rejected, reset, bones=None) -> UpdateResult:
        """Per-muscle views of the state; sets ``self._finite`` (every number finite)."""
        lm, x = self.lines, self.state.x
        d = np.diff(x, axis=0)
        seg = np.sqrt(np.einsum("ij,ij->i", d, d))
        elong = seg / self.rest_segment_length
        finite = bool(np.isfinite(elong).all() and np.isfinite(x).all()
                      and np.isfinite(res).all())
        lengths = np.add.reduceat(np.where(lm.seg_real, seg, 0.0), lm.adr) if lm.n_nodes > 1 \
            else np.zeros(len(lm.adr))
        out = {}
        iters = int(iters)
        for name, a, n, length, rest, r in zip(lm.muscle_names, self._adr, self._num,
                                                lengths.tolist(), self._rest_length_list,
                                                res.tolist()):
            out[name] = MuscleResult(name, x[a:a + n], length, rest, elong[a:a + n - 1],
                                     iters, r)
        mm = self.mesh_model
        if bones is not None and mm.n_vertices:
            frames = framemod.node_frames(self.frame_model, x, bones, state=self.state.frames)
            verts = meshmod.deform_meshes(mm, x, frames, elong, self.volume_rule)
            vols = self._volumes(verts)
            finite = finite and bool(np.isfinite(verts).all() and np.isfinite(vols).all())
            cols = (meshmod.strain_colors(meshmod.vertex_elongation(mm, elong),
                                          *self._vertex_range)
                    if self.strain_colors else None)
            for m, name in enumerate(lm.muscle_names):
                if mm.vert_num[m] == 0:
                    continue
                r, sl = out[name], mm.vertex_slice(m)
                r.vertices = verts[sl]
                r.triangles = self._muscle_triangles[m]
                if mm.closed[m]:
                    r.volume, r.rest_volume = float(vols[m]), float(mm.rest_volume[m])
                r.colors = None if cols is None else cols[sl]
            for name, a, n in zip(lm.muscle_names, self._adr, self._num):
                out[name].frames = frames[a:a + n]
        self._finite = finite
        return UpdateResult(out, t, int(iters), float(res.max(initial=0.0)), unknown, rejected,
                            reset, bones=self._bones, bone_names=list(self.skeleton.bone_names))
