"""Run-time options of an update: what a user may change between postures
without recompiling the scene."""
from __future__ import annotations

import math
from dataclasses import dataclass

from .spec import SOLVER_MODES

VOLUME_RULES = ("volume", "paper", "exact")
#: Policies for joint values outside a joint's [lower, upper].
JOINT_LIMIT_POLICIES = ("clamp", "free")
#: s, the range of the dynamic mode's internal step ``time_step`` (inclusive).
TIME_STEP_RANGE = (1e-5, 0.1)
#: Default cap on the internal steps of one dynamic update (``max_steps``).
MAX_STEPS_PER_UPDATE = 1000
#: Largest ``max_steps`` accepted: one update never does more work than this many steps.
MAX_STEPS_LIMIT = 100_000


@dataclass(frozen=True)
class Options:
    """Run-time options of an update (frozen; change with :func:`dataclasses.replace`
    or ``Scene.set_options``).

    mode : ``quasi_static`` (equilibrium per posture) or ``dynamic`` (inertia carried)
    tolerance : float          largest net force / pretension at convergence (> 0)
    max_iterations : int       Newton iterations per solve (>= 1)
    time_step : float          s, internal step of the dynamic mode, within
                               :data:`TIME_STEP_RANGE` [1e-5, 0.1]
    max_gap : float            s, longest time gap integrated (longer: a reset)
    max_steps : int            internal steps of one dynamic update, at most (1 ..
                               100000, default :data:`MAX_STEPS_PER_UPDATE` 1000)
    volume_rule : str          ``volume`` (1/sqrt e, default), ``paper`` (sqrt e) or ``exact``
    strain_colors : bool       per-vertex strain colours in the results
    joint_limits : str         ``clamp`` (default) or ``free``
    warm_start : bool          quasi-static mode: start each solve of a muscle a field
                               acts on from the last equilibrium (moved by the bones)
                               instead of from the posture alone -- fewer iterations on
                               smooth motion, but the result depends on the history
                               where the muscle has several equilibria (default False)

    Policies:

    * Convergence: every solve stops when the largest net force / pretension on a
      dynamic node is at most ``tolerance`` or after ``max_iterations`` Newton
      iterations. ``MuscleResult.converged`` / ``.residual`` and
      ``UpdateResult.converged`` / ``.residual`` say which; a result that did not
      converge is still returned (and used), flagged. In dynamic mode the residual
      is the worst over the update's internal steps.
    * A function of the posture: in quasi-static mode (``warm_start`` False) the
      result of a posture does not depend on the postures before it -- each muscle
      a field acts on starts from its relaxed rest line carried by the bones, every
      other muscle has a convex energy and so a single equilibrium. In dynamic
      mode time going backwards and a gap longer than ``max_gap`` reset the
      dynamic state to that same quasi-static equilibrium, at rest.
    * Joint limits: with ``clamp`` a joint value outside the joint's
      ``[lower, upper]`` (rad, or m for a prismatic joint) is clamped to the
      nearest limit before the update, and the joint's name is listed in
      ``UpdateResult.clamped_joints``; the clamped value is what the joint keeps.
      Continuous joints and open limits (+-inf) are never clamped. A mimic joint
      follows its (clamped) input joint; its own limits are not applied. With
      ``free`` the values are used as given. Non-numeric and non-finite values are
      refused in both cases (``UpdateResult.rejected_joints``).
    * Dynamic bounds: ``time_step`` must lie within [1e-5, 0.1] s. An update
      integrates the time since the last one in steps of ``time_step``; a gap
      that would need more than ``max_steps`` steps is clamped to ``max_steps``
      steps -- the internal clock is re-based to the new time,
      ``UpdateResult.steps_clamped`` is True, and ``UpdateResult.steps`` says how
      many steps ran. Time going backwards, a gap longer than ``max_gap`` and a
      first timed update at a posture other than the state's reset the dynamic
      state to the posture's quasi-static equilibrium, at rest
      (``UpdateResult.reset``, 0 steps); a first timed update at the state's own
      posture starts the clock from the state as it is; a missing or non-finite
      time is one internal step after the last update.
    """

    mode: str = "quasi_static"
    tolerance: float = 1e-4
    max_iterations: int = 60
    time_step: float = 0.002
    max_gap: float = 0.1
    volume_rule: str = "volume"
    strain_colors: bool = False
    joint_limits: str = "clamp"
    max_steps: int = MAX_STEPS_PER_UPDATE
    warm_start: bool = False

    @classmethod
    def from_solver(cls, solver, **changes) -> "Options":
        """The options a scene file's ``solver`` section gives (a SolverSpec-like)."""
        base = dict(mode=solver.mode, tolerance=solver.tolerance,
                    max_iterations=solver.max_iterations, time_step=solver.time_step,
                    max_gap=solver.max_gap)
        base.update(changes)
        return cls(**base)

    def validate(self) -> "Options":
        """Return self, or raise ``ValueError`` naming the first option out of range."""
        if self.mode not in SOLVER_MODES:
            raise ValueError(f"mode must be one of {SOLVER_MODES}, got {self.mode!r}")
        for name in ("tolerance", "time_step", "max_gap"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        lo, hi = TIME_STEP_RANGE
        if not lo <= self.time_step <= hi:
            raise ValueError(f"time_step must be within [{lo:g}, {hi:g}] s, "
                             f"got {self.time_step!r}")
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int) \
                or not 1 <= self.max_steps <= MAX_STEPS_LIMIT:
            raise ValueError(f"max_steps must be an integer within [1, {MAX_STEPS_LIMIT}], "
                             f"got {self.max_steps!r}")
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, int) \
                or self.max_iterations < 1:
            raise ValueError(f"max_iterations must be an integer >= 1, got {self.max_iterations!r}")
        if self.volume_rule not in VOLUME_RULES:
            raise ValueError(f"volume_rule must be one of {VOLUME_RULES}, "
                             f"got {self.volume_rule!r}")
        if self.joint_limits not in JOINT_LIMIT_POLICIES:
            raise ValueError(f"joint_limits must be one of {JOINT_LIMIT_POLICIES}, "
                             f"got {self.joint_limits!r}")
        if not isinstance(self.warm_start, bool):
            raise ValueError(f"warm_start must be true or false, got {self.warm_start!r}")
        if not isinstance(self.strain_colors, (bool,)):
            raise ValueError(f"strain_colors must be true or false, got {self.strain_colors!r}")
        return self
