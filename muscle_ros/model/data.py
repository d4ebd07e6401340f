"""Per-update state: everything an update reads from the last one and writes for
the next, apart from the compiled :class:`~.model.Model`.

The arrays of a :class:`Data` are *replaced*, never written into, by an update
(and are read-only), so :meth:`Data.copy` is cheap and complete: a copy taken
before an update restores the state exactly.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .options import Options


@dataclass
class Data:
    """The state of a scene between updates (N nodes, J input joints, B bones).

    q : (J,)            joint values (rad or m); joints an update leaves out keep theirs
    x, v : (N, 3)       node positions (m) and velocities (m/s)
    pred : (N, 3)       predefined positions of the last update (m)
    dynamic : (N,) bool run-time dynamic flags
    bones : (B, 4, 4)   bone transforms of the last update
    t : s or None       time of the last update
    t0, h, steps        dynamic mode's internal clock: ``steps`` steps of ``h`` s since ``t0``
    q_last : (J,)       joint values of the last result (None: recompute the next posture)
    last : UpdateResult the last result; last_options: the options it was computed with
    """

    q: np.ndarray
    x: np.ndarray
    v: np.ndarray
    pred: np.ndarray
    dynamic: np.ndarray
    bones: np.ndarray
    t: float | None = None
    t0: float | None = None
    h: float | None = None
    steps: int = 0
    q_last: np.ndarray | None = None
    last: object = None
    last_options: Options | None = None

    def copy(self) -> "Data":
        """A snapshot: later updates of either leave the other as it is."""
        return replace(self)

    def restore(self, snapshot: "Data") -> None:
        """Make this state equal to ``snapshot`` (from :meth:`copy`)."""
        for name in self.__dataclass_fields__:
            setattr(self, name, getattr(snapshot, name))

    def invalidate(self) -> None:
        """Recompute the next posture even if it equals the last one."""
        self.q_last = None


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def make_data(model) -> Data:
    """The state at the model's rest posture: the relaxed rest line, at rest."""
    x = model.rest_nodes
    return Data(q=_readonly(model.skeleton.rest.copy()), x=x, v=_readonly(np.zeros_like(x)),
                pred=model.rest_pred, dynamic=_readonly(model.lines.dynamic0.copy()), bones=model.rest_bones)
