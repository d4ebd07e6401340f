"""What an update returns: read-only views of what it computed.

``UpdateResult`` holds the scene-wide arrays of one update (nodes, segment
elongations, lengths, residuals, bone transforms, node frames, vertices,
volumes, colours); ``result[name]`` gives one muscle's :class:`MuscleResult`,
built on first access from slices of those arrays. The arrays belong to the
result: later updates never write into them.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np


@dataclass
class MuscleResult:
    """One muscle after an update.

    nodes : (n, 3) float      action-line node positions (m, scene frame)
    length : float            action-line length (m)
    rest_length : float       length of the relaxed rest line (m)
    elongation : (n-1,) float per-segment length / relaxed rest length
    iterations : int          Newton iterations of this update (shared by all muscles)
    residual : float          final largest net force / pretension on a dynamic node
                              (dynamic mode: the worst over the internal steps)
    converged : bool          residual within the tolerance of the update (False: the
                              solve stopped at ``max_iterations`` or could not proceed;
                              the line is the last iterate, flagged)
    frames : (n, 3, 3)        node frames (columns X, Y, Z), when meshes were computed
    vertices : (V, 3) m, triangles : (T, 3) int (indices into ``vertices``), volume,
    rest_volume (m^3, closed meshes), colors (V, 4) float32 -- when meshes were computed
    """

    name: str
    nodes: np.ndarray
    length: float
    rest_length: float
    elongation: np.ndarray
    iterations: int
    residual: float
    converged: bool = True
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None
    volume: float | None = None
    rest_volume: float | None = None
    colors: np.ndarray | None = None
    frames: np.ndarray | None = None

    @property
    def length_ratio(self) -> float:
        return self.length / self.rest_length


@dataclass(slots=True)
class SceneArrays:
    """The scene-wide arrays of one update (N nodes, M muscles, V vertices, B bones).

    nodes (N, 3), elongation (N-1,), lengths (M,), residual (M,), bones (B, 4, 4);
    with meshes: frames (N, 3, 3), vertices (V, 3), volumes (M,), colors (V, 4) or None.
    """

    nodes: np.ndarray
    elongation: np.ndarray
    lengths: np.ndarray
    residual: np.ndarray
    bones: np.ndarray
    frames: np.ndarray | None = None
    vertices: np.ndarray | None = None
    volumes: np.ndarray | None = None
    colors: np.ndarray | None = None


class MuscleViews(Mapping):
    """``{muscle name: MuscleResult}`` built lazily from a :class:`SceneArrays`."""

    __slots__ = ("_layout", "_arrays", "_iterations", "_tolerance", "_cache")

    def __init__(self, layout, arrays: SceneArrays, iterations: int, tolerance: float):
        self._layout = layout
        self._arrays = arrays
        self._iterations = iterations
        self._tolerance = tolerance
        self._cache = {}

    def __getitem__(self, name) -> MuscleResult:
        r = self._cache.get(name)
        if r is None:
            r = self._cache[name] = self._build(name)
        return r

    def __iter__(self):
        return iter(self._layout.muscle_names)

    def __len__(self):
        return len(self._layout.muscle_names)

    def __contains__(self, name):
        return name in self._layout.muscle_index

    def _build(self, name) -> MuscleResult:
        lay, a = self._layout, self._arrays
        m = lay.muscle_index[name]           # KeyError for an unknown muscle
        s, n = lay.adr[m], lay.num[m]
        res = float(a.residual[m])
        r = MuscleResult(name, a.nodes[s:s + n], float(a.lengths[m]), lay.rest_length[m],
                         a.elongation[s:s + n - 1], self._iterations, res,
                         res <= self._tolerance)
        if a.frames is not None:
            r.frames = a.frames[s:s + n]
        if a.vertices is not None and lay.vert_num[m] > 0:
            v0 = lay.vert_adr[m]
            r.vertices = a.vertices[v0:v0 + lay.vert_num[m]]
            r.triangles = lay.triangles[m]
            if lay.closed[m]:
                r.volume, r.rest_volume = float(a.volumes[m]), lay.rest_volume[m]
            if a.colors is not None:
                r.colors = a.colors[v0:v0 + lay.vert_num[m]]
        return r


@dataclass(slots=True)
class UpdateResult:
    """All muscles after one update; ``result[name]`` gives a :class:`MuscleResult`.

    t : s or None; iterations : Newton iterations (all muscles, summed over internal
    steps); residual : the worst muscle's; converged : every muscle within tolerance.
    clamped_joints : input joints whose value was outside their limits and was clamped
    (``joint_limits="clamp"``). steps : internal steps run (dynamic mode);
    steps_clamped : the time gap asked for more than ``max_steps`` steps and was
    clamped (the internal clock re-based to ``t``).
    bones : (B, 4, 4) bone transforms of the posture (root frame), ``bone_names`` (B,).
    arrays : the scene-wide :class:`SceneArrays` the muscle views slice.
    """

    muscles: Mapping
    t: float | None
    iterations: int
    residual: float
    unknown_joints: list = field(default_factory=list)
    rejected_joints: list = field(default_factory=list)
    reset: bool = False          # dynamic state was reset (time went backwards)
    recomputed: bool = True      # False: identical posture, previous result returned
    posture_rejected: bool = False  # the posture gave non-finite or absurd numbers: the
                                    # state was rolled back and the last result returned
    converged: bool = True
    bones: np.ndarray | None = None
    bone_names: list = field(default_factory=list)
    arrays: SceneArrays | None = None
    meshes: bool = False         # meshes were computed for this result
    clamped_joints: list = field(default_factory=list)  # clamped to their limits
    steps: int = 0               # internal steps of the dynamic mode run by this update
    steps_clamped: bool = False  # the gap needed more than max_steps steps: clamped

    def __getitem__(self, name) -> MuscleResult:
        return self.muscles[name]

    def __iter__(self):
        return iter(self.muscles.values())

    def __len__(self):
        return len(self.muscles)
