"""Run-time options of an update: what a user may change between postures
without recompiling the scene."""
from __future__ import annotations

import math
from dataclasses import dataclass

from .spec import SOLVER_MODES

VOLUME_RULES = ("volume", "paper", "exact")


@dataclass(frozen=True)
class Options:
    """Run-time options of an update (frozen; change with :func:`dataclasses.replace`
    or ``Scene.set_options``).

    mode : ``quasi_static`` (equilibrium per posture) or ``dynamic`` (inertia carried)
    tolerance : float          largest net force / pretension at convergence (> 0)
    max_iterations : int       Newton iterations per solve (>= 1)
    time_step : float          s, internal step of the dynamic mode (> 0)
    max_gap : float            s, longest time gap integrated (longer: clamped)
    volume_rule : str          ``volume`` (1/sqrt e, default), ``paper`` (sqrt e) or ``exact``
    strain_colors : bool       per-vertex strain colours in the results
    """

    mode: str = "quasi_static"
    tolerance: float = 1e-4
    max_iterations: int = 60
    time_step: float = 0.002
    max_gap: float = 0.1
    volume_rule: str = "volume"
    strain_colors: bool = False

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
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, int) \
                or self.max_iterations < 1:
            raise ValueError(f"max_iterations must be an integer >= 1, got {self.max_iterations!r}")
        if self.volume_rule not in VOLUME_RULES:
            raise ValueError(f"volume_rule must be one of {VOLUME_RULES}, "
                             f"got {self.volume_rule!r}")
        if not isinstance(self.strain_colors, (bool,)):
            raise ValueError(f"strain_colors must be true or false, got {self.strain_colors!r}")
        return self
