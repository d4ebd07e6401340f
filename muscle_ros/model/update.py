"""One update: a posture in, the scene's action lines (and meshes) out.

    result = update(model, data, {"elbow_flexion": 1.2}, t=0.5, options=options)

The path of a joint value through an update:

1. :meth:`.skeleton.Skeleton.apply_positions` -- ``{name: value}`` onto the joint
   vector (unknown names ignored, non-numeric or non-finite values refused), then
   (``joint_limits="clamp"``) :meth:`.skeleton.Skeleton.clamp_to_limits`;
2. the dynamic mode's clock (:func:`_clock`) -- how many internal steps of
   ``time_step`` the time ``t`` asks for, gaps clamped to ``max_gap`` and to
   ``max_steps`` steps, time going backwards a reset;
3. :func:`.kernels.line_update` -- one compiled call: forward kinematics, carried
   nodes, field poses, the Newton relaxation (or the dynamic steps), segment
   lengths, elongations, per-muscle lengths and residuals;
4. with meshes: :func:`.frames.node_frames`, :func:`.mesh.deform_meshes`,
   :func:`.mesh.volumes`, strain colours;
5. commit: the new arrays replace the old ones in ``data`` -- only if every number
   is finite; a refused posture leaves ``data`` exactly as it was.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from . import frames as framemod
from . import kernels
from . import mesh as meshmod
from .data import Data
from .model import Model, run_line_kernel
from .options import TIME_STEP_RANGE, Options
from .result import MuscleViews, SceneArrays, UpdateResult

# kernels.line_update start codes
POSTURE_START, FROM_LAST, DYNAMIC, WARM_START = (kernels.POSTURE_START, kernels.FROM_LAST,
                                                 kernels.DYNAMIC_STEPS, kernels.WARM_START)


def _finite_time(t):
    if t is None or isinstance(t, bool):
        return None
    try:
        t = float(t)
    except (TypeError, ValueError):
        return None
    return t if math.isfinite(t) else None


def _time_step(h) -> float:
    """The internal step: ``time_step`` itself when it is within
    :data:`.options.TIME_STEP_RANGE` (always, for validated options); otherwise (a
    solver section built in code, never validated) the nearest end of the range."""
    lo, hi = TIME_STEP_RANGE
    if lo <= h <= hi:
        return h
    return lo if h < lo else hi                 # NaN: hi


def _clock(data: Data, q, t, options: Options):
    """Dynamic mode: (start code, internal steps, t0, h, steps, reset, steps clamped)
    for time ``t``.

    The clock counts ``steps`` internal steps of ``h`` s since ``t0``; an update
    runs the steps between the last count and ``floor((t - t0) / h)``. Time going
    backwards, a gap longer than ``max_gap``, and a first timed update at a posture
    other than the state's (``q`` (J,), the new joint values) reset the dynamic
    state: the quasi-static equilibrium of the posture (POSTURE_START, the same
    lines a quasi-static update gives), at rest, the clock started at ``t``; a
    first timed update at the state's own posture starts the clock from the state
    as it is (0 steps). A gap that needs more than ``max_steps`` steps runs
    ``max_steps`` and re-bases the clock so that ``t`` is on it. Every path is
    plain float arithmetic compared before any conversion to an integer, so no
    time (huge, tiny, going backwards) raises.
    """
    h = _time_step(options.time_step)
    cap = options.max_steps
    t0, steps = data.t0, data.steps
    if data.h != h and data.t is not None:     # a new internal step: count from now
        t0, steps = data.t, 0
    if t is None:
        return DYNAMIC, 1, t0, h, steps + 1, False, False
    if data.t is None or t0 is None:            # the first timed update starts the clock:
        if q.tobytes() == data.q.tobytes():     # from the state as it is (a release) ...
            return DYNAMIC, 0, t, h, 0, False, False
        return POSTURE_START, 0, t, h, 0, True, False   # ... or the posture's equilibrium
    gap = t - data.t
    if gap < 0 or gap > options.max_gap:        # a bag loop, a pause or a jump: reset
        return POSTURE_START, 0, t, h, 0, True, False
    else:
        x = (t - t0) / h + 1e-9
        n = x - steps
        if n < cap + 1:                         # floor(n) <= cap
            target = math.floor(x)
            return DYNAMIC, max(target - steps, 0), t0, h, target, False, False
    # more steps than the cap (or not a number): run the cap, re-base the clock on t
    target = steps + cap
    return DYNAMIC, cap, t - target * h, h, target, False, True


def _readonly(*arrays):
    for a in arrays:
        if a is not None:
            a.flags.writeable = False


def update(model: Model, data: Data, positions=None, t=None, options: Options | None = None,
           meshes: bool = True) -> UpdateResult:
    """Advance ``data`` to a new posture and return what it gives.

    positions : {joint: rad or m}; joints left out keep their last value.
    t : s, time of the posture (dynamic mode; None: one internal step after the last).
    options : :class:`Options` (default: the model's). meshes=False: action lines only.
    """
    opt = model.options if options is None else options
    q, unknown, rejected = model.skeleton.apply_positions(data.q, positions or {})
    clamped = []
    if opt.joint_limits == "clamp":
        q, clamped = model.skeleton.clamp_to_limits(q)
    t = _finite_time(t)
    quasi = opt.mode == "quasi_static"
    last = data.last
    if quasi and last is not None and data.q_last is not None \
            and (data.last_options is opt or data.last_options == opt) \
            and last.residual <= opt.tolerance and (last.meshes or not meshes) \
            and q.tobytes() == data.q_last.tobytes():
        return replace(last, t=t, unknown_joints=unknown, rejected_joints=rejected,
                       clamped_joints=clamped, recomputed=False)
    if quasi:
        start, n_steps, t0, h, steps, reset, steps_clamped = \
            WARM_START if opt.warm_start else POSTURE_START, 0, data.t0, data.h, data.steps, \
            False, False
    else:
        start, n_steps, t0, h, steps, reset, steps_clamped = _clock(data, q, t, opt)
    v_prev = np.zeros_like(data.v) if reset else data.v
    lines = model.lines
    ok, iters, bones, x, v, pred, elong, lengths, res = run_line_kernel(
        model.kernel_args, lines.n_nodes, model.skeleton.n_bones, len(lines.adr), q, data.x,
        v_prev, data.pred, data.dynamic, start, n_steps, h if h is not None else 0.0,
        opt.tolerance, opt.max_iterations, model.reg)
    if not ok:
        return _refused(model, data, t, unknown, rejected, clamped)
    arrays = SceneArrays(x, elong, lengths, res, bones)
    with_meshes = meshes and model.meshes.n_vertices > 0
    if with_meshes:
        arrays = _meshes(model, arrays, q, opt)
        if arrays is None:
            return _refused(model, data, t, unknown, rejected, clamped)
    _readonly(q, x, v, pred, bones)           # the state: replaced, never written into
    worst = float(res.max()) if len(res) else 0.0
    result = UpdateResult(MuscleViews(model.layout, arrays, int(iters), opt.tolerance), t,
                          int(iters), worst, unknown, rejected, reset,
                          converged=worst <= opt.tolerance, bones=bones,
                          bone_names=model.skeleton.bone_names, arrays=arrays,
                          meshes=meshes, clamped_joints=clamped, steps=int(n_steps),
                          steps_clamped=steps_clamped)
    # commit
    data.q, data.x, data.v, data.pred, data.bones = q, x, v, pred, bones
    data.t = t if t is not None else data.t
    data.t0, data.h, data.steps = t0, h, steps
    data.q_last, data.last, data.last_options = q, result, opt
    return result


def _meshes(model: Model, arrays: SceneArrays, q, opt: Options):
    """The mesh stage (frames a function of the nodes, bones and joints ``q``: no
    state); None when it gives a non-finite number."""
    mm = model.meshes
    frames = framemod.posture_frames(model.frames, arrays.nodes, arrays.bones, q)
    verts = meshmod.deform_meshes(mm, arrays.nodes, frames, arrays.elongation, opt.volume_rule)
    vols = meshmod.volumes(mm, verts)
    if not (kernels.all_finite_within(verts, kernels.MAX_COORDINATE)
            and np.isfinite(vols).all() and np.isfinite(frames).all()):
        return None
    colors = None
    if opt.strain_colors:
        colors = meshmod.strain_colors(meshmod.vertex_elongation(mm, arrays.elongation),
                                       *model.vertex_range)
    return replace(arrays, frames=frames, vertices=verts, volumes=vols, colors=colors)


def _refused(model: Model, data: Data, t, unknown, rejected, clamped) -> UpdateResult:
    """The result of a posture whose numbers cannot be used: the last result (or the
    rest line), flagged; ``data`` is left as it was, and the next posture is
    recomputed."""
    data.q_last = None
    last = data.last
    if last is None:
        rest = model.rest
        last = UpdateResult(MuscleViews(model.layout, rest, 0, model.options.tolerance), None, 0,
                            0.0, bones=rest.bones, bone_names=model.skeleton.bone_names,
                            arrays=rest)
    return replace(last, t=t, unknown_joints=unknown, rejected_joints=rejected,
                   clamped_joints=clamped, recomputed=False, posture_rejected=True,
                   steps=0, steps_clamped=False)
