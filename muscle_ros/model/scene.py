"""``Scene``: a compiled :class:`~.model.Model` and its :class:`~.data.Data`, paired.

    scene = Scene(spec)                       # or muscle_ros.Scene.from_file(path)
    result = scene.update({"elbow_flexion": 1.2}, t=0.5)
    result["biceps_long"].length, result["biceps_long"].elongation

The pair is a convenience over the functions it calls: :func:`.model.compile_model`
once, then :func:`.update.update` (model, data, positions, t, options) per posture.
``scene.model`` is immutable; ``scene.data`` is all the per-update state
(``scene.data.copy()`` is a snapshot); ``scene.options`` the run-time options.
"""
from __future__ import annotations

from dataclasses import replace

from .data import Data, make_data
from .model import Model, compile_model
from .options import Options
from .result import MuscleResult, UpdateResult  # noqa: F401  (re-exported)
from .spec import SceneSpec
from .update import update as _update


class Scene:
    """A compiled muscle scene with its state. Build from a :class:`SceneSpec`
    (``muscle_ros.Scene.from_file`` reads one from a scene file).

    muscles : optional list of muscle names to keep (the others are not compiled).
    """

    def __init__(self, spec: SceneSpec, muscles=None):
        self.model: Model = compile_model(spec, muscles)
        self.data: Data = make_data(self.model)
        self._options: Options = self.model.options

    # -- what the scene is ---------------------------------------------------
    @property
    def spec(self) -> SceneSpec:
        return self.model.spec

    @property
    def frame_id(self) -> str:
        return self.model.frame_id

    @property
    def joint_names(self) -> list[str]:
        """Joints that a joint stream drives (fixed and mimic joints excluded)."""
        return self.model.joint_names

    @property
    def muscle_names(self) -> list[str]:
        return self.model.muscle_names

    # -- options ---------------------------------------------------------------
    @property
    def options(self) -> Options:
        """The run-time options of updates (a frozen :class:`Options`)."""
        return self._options

    @options.setter
    def options(self, options: Options):
        self._options = options.validate()
        self.data.invalidate()

    def set_options(self, **changes) -> Options:
        """Change run-time options by name (see :class:`Options`); validated (raises
        ``ValueError`` with the reason), and the next posture is recomputed."""
        self.options = replace(self._options, **changes)
        return self._options

    @property
    def volume_rule(self) -> str:
        """Radial scaling of the meshes: ``volume`` (1/sqrt(e), default), ``paper``
        (sqrt(e), as the scanned text reads) or ``exact`` (rest volume kept exactly)."""
        return self._options.volume_rule

    @volume_rule.setter
    def volume_rule(self, rule: str):
        self.set_options(volume_rule=rule)

    @property
    def strain_colors(self) -> bool:
        """Per-vertex strain colours (V, 4) in the results."""
        return self._options.strain_colors

    @strain_colors.setter
    def strain_colors(self, on: bool):
        self.set_options(strain_colors=bool(on))

    # -- state -------------------------------------------------------------------
    def joint_positions(self) -> dict:
        """{joint: value} of every input joint, as the next update starts from."""
        return dict(zip(self.model.skeleton.input_joints, self.data.q.tolist()))

    def set_joints(self, positions: dict):
        """Set joint values without updating (e.g. carried over to a reloaded scene)."""
        q, _, _ = self.model.skeleton.apply_positions(self.data.q, positions)
        q.flags.writeable = False
        self.data.q = q
        self.data.invalidate()

    def reset(self):
        """Back to the relaxed rest line at the rest posture."""
        self.data = make_data(self.model)

    def set_dynamic(self, muscle: str, node: int, dynamic: bool):
        """Switch one node between simulated and predefined behaviour. A node switched
        to dynamic continues from where it is, with the velocity it had."""
        lm = self.model.lines
        m = lm.muscle_names.index(muscle)
        if not 0 <= node < lm.num[m]:
            raise IndexError(f"muscle '{muscle}' has {lm.num[m]} nodes, not {node + 1}")
        flags = self.data.dynamic.copy()
        flags[lm.adr[m] + node] = bool(dynamic)
        flags.flags.writeable = False
        self.data.dynamic = flags
        self.data.invalidate()

    # -- the update ----------------------------------------------------------
    def update(self, positions: dict | None = None, t: float | None = None,
               meshes: bool = True) -> UpdateResult:
        """Advance to a new posture. ``positions``: {joint: rad or m}; unknown names are
        ignored, non-numeric or non-finite values refused (the joint keeps its last
        value), missing joints keep their last value. ``t`` (s): time of the posture,
        used by the dynamic mode (``None``: one internal time step after the last
        update). ``meshes=False`` skips the surface meshes (action lines only)."""
        return _update(self.model, self.data, positions, t, self._options, meshes)
