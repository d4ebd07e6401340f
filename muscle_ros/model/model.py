"""The compiled scene: everything an update reads and never writes.

:func:`compile_model` turns a :class:`~.spec.SceneSpec` into a frozen
:class:`Model` once: the pruned skeleton, all action lines of all muscles as one
chain array, the fields, the frame and mesh bindings, and the relaxed rest line
they are bound to. What changes from one update to the next lives in
:class:`~.data.Data`.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import action_line as al
from . import frames as framemod
from . import kernels
from . import mesh as meshmod
from .errors import Problem, SceneError
from .options import Options
from .result import SceneArrays
from .skeleton import Skeleton
from .transforms import apply, invert

REST_TOLERANCE = 1e-10      # the rest line is relaxed far below any run-time tolerance
REST_ITERATIONS = 500


@dataclass(frozen=True)
class Layout:
    """Where each muscle sits in the scene-wide arrays (what a result slices).

    muscle_names (M,), muscle_index {name: m}, adr/num (M,) node ranges,
    rest_length (M,) m, vert_adr/vert_num (M,) vertex ranges, triangles (M,) of
    (T_m, 3) arrays indexing the muscle's own vertices, closed (M,) bool,
    rest_volume (M,) m^3.
    """

    muscle_names: tuple
    muscle_index: dict
    adr: tuple
    num: tuple
    rest_length: tuple
    vert_adr: tuple
    vert_num: tuple
    triangles: tuple
    closed: tuple
    rest_volume: tuple


@dataclass(frozen=True)
class Model:
    """A compiled scene (immutable; its arrays are read-only).

    spec : the SceneSpec it was compiled from (muscles filtered)
    frame_id : str                 the scene's root frame
    skeleton : Skeleton            pruned to the bones that carry a muscle or field
    lines : LineModel              all action lines as one chain (N nodes, M muscles)
    frames : FrameModel            frame bindings (paper section 3.2)
    meshes : MeshModel             vertex bindings (paper section 3.3; V vertices)
    rest_bones : (B, 4, 4)         bone transforms at the rest posture
    rest_nodes : (N, 3) m          the relaxed rest line
    rest_pred : (N, 3) m           the predefined positions at the rest posture
    rest_segment_length : (N-1,) m (1 across muscle boundaries)
    rest_length : (M,) m
    rest_iterations, rest_residual: how the rest relaxation ended
    rest : SceneArrays             the rest line as an update's arrays
    layout : Layout                what results slice
    vertex_range : ((V,), (V,))    each vertex's muscle's shortening and lengthening range
    options : Options              the scene file's defaults
    kernel_args : tuple            the model's arrays in :func:`.kernels.line_update` order
    reg : float                    the Newton system's initial regularisation (N/m)
    """

    spec: object
    frame_id: str
    skeleton: Skeleton
    lines: al.LineModel
    frames: framemod.FrameModel
    meshes: meshmod.MeshModel
    rest_bones: np.ndarray
    rest_nodes: np.ndarray
    rest_pred: np.ndarray
    rest_segment_length: np.ndarray
    rest_length: np.ndarray
    rest_iterations: int
    rest_residual: float
    rest: SceneArrays
    layout: Layout
    vertex_range: tuple
    options: Options
    kernel_args: tuple
    reg: float

    @property
    def joint_names(self) -> list:
        return list(self.skeleton.input_joints)

    @property
    def muscle_names(self) -> list:
        return list(self.lines.muscle_names)


def select_muscles(spec, muscles):
    """The spec with only the named muscles (and the fields that act on them)."""
    if muscles is None:
        return spec
    names = [m.name for m in spec.muscles]
    unknown = [m for m in muscles if m not in names]
    if unknown:
        raise KeyError(f"unknown muscles {unknown}; the scene has {names}")
    keep = set(muscles)
    fields = [replace(f, muscles=[m for m in f.muscles if m in keep])
              if f.muscles is not None else f for f in spec.fields]
    return replace(spec, muscles=[m for m in spec.muscles if m.name in keep],
                   fields=[f for f in fields if f.muscles is None or f.muscles])


def _kernel_args(skeleton, lines, rest_segment_length, rest_local):
    """rest_local (P, 3): the relaxed rest line, each (node, bone) pair's node in the
    bone's frame -- what the posture-only start carries."""
    fs = lines.fields
    return (skeleton.joint_origin, skeleton.joint_axis, skeleton.joint_kind,
            skeleton.joint_parent, skeleton.joint_child, skeleton._src, skeleton._mul,
            skeleton._off, skeleton.root_index,
            lines.pair_node, lines.pair_bone, lines.pair_weight, lines.pair_local, rest_local,
            lines.seg_k, lines.seg_ell, lines.seg_delta, lines.seg_c, lines.seg_real,
            rest_segment_length, lines.mass, lines.anchor, lines.drag,
            lines.gravity, lines.node_scale,
            lines.adr, lines.num, lines.node_muscle, fs.pair_num > 0,
            fs.bone, fs.local, fs.radii, fs.kernel_shape, fs.repel, fs.strength, fs.influence,
            fs.scale, fs.reach, fs.minor, fs.pair_field, fs.pair_seg)


def run_line_kernel(model_args, n_nodes, n_bones, n_muscles, q, x_prev, v_prev,
                    pred_prev, dynamic, start, n_steps, h, tol, max_iter, reg):
    """One call of :func:`.kernels.line_update` into fresh output arrays.

    Returns (ok, iterations, bones, x, v, pred, elongation, lengths, residual)."""
    bones = np.empty((n_bones, 4, 4))
    x, v, pred = np.empty((n_nodes, 3)), np.empty((n_nodes, 3)), np.empty((n_nodes, 3))
    seg, elong = np.empty(max(n_nodes - 1, 0)), np.empty(max(n_nodes - 1, 0))
    lengths, res = np.empty(n_muscles), np.empty(n_muscles)
    it, ok = kernels.line_update(*model_args, q, x_prev, v_prev, pred_prev, dynamic, start,
                                 n_steps, h, tol, max_iter, reg, bones, x, v, pred, seg, elong,
                                 lengths, res)
    return ok, it, bones, x, v, pred, elong, lengths, res


def _freeze(*arrays):
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.flags.writeable = False


def compile_model(spec, muscles=None) -> Model:
    """Compile a scene spec (optionally only the named ``muscles``) into a :class:`Model`:
    the skeleton pruned to what moves a muscle or field, the lines, their rest
    relaxation, and the frame and mesh bindings to the rest line. A spec that cannot
    be compiled raises :class:`SceneError`, whatever went wrong inside."""
    spec = select_muscles(spec, muscles)
    try:
        return _compile_model(spec)
    except SceneError:
        raise
    except Exception as exc:  # noqa: BLE001 -- a spec the core cannot compile is a scene problem
        raise SceneError([Problem("", f"cannot compile the scene: {type(exc).__name__}: "
                                  f"{str(exc)[:300]}", "value")],
                         getattr(spec, "source", None)) from exc


def _compile_model(spec) -> Model:
    used = {b for m in spec.muscles for n in m.nodes for b in n.bones}
    used |= {f.bone for f in spec.fields}
    skeleton = Skeleton(spec.skeleton, keep_bones=used)
    rest_bones = skeleton.forward(skeleton.rest)
    lines = al.compile_lines(spec.muscles, skeleton.bone_index, rest_bones,
                             spec.solver.gravity, spec.fields)
    n, m_count, b_count = lines.n_nodes, len(lines.adr), skeleton.n_bones
    # relax the rest posture from the authored line (elongations against 1 for now)
    args = _kernel_args(skeleton, lines, np.ones(max(n - 1, 0)), lines.pair_local)
    pred0 = al.predicted_positions(lines, rest_bones)
    ok, it, _, x, _, _, _, lengths, res = run_line_kernel(
        args, n, b_count, m_count, skeleton.rest, pred0, np.zeros((n, 3)), pred0,
        lines.dynamic0, kernels.FROM_LAST, 0, 0.0, REST_TOLERANCE, REST_ITERATIONS,
        al.regularisation(lines))
    if not ok:
        raise SceneError([Problem("", "the rest posture gives non-finite or absurd node "
                                  f"positions (beyond {kernels.MAX_COORDINATE:g} m): check the "
                                  "node positions, joint origins and axes", "value")],
                         spec.source)
    seg = np.linalg.norm(np.diff(x, axis=0), axis=1)
    rest_seg = np.where(lines.seg_real, np.maximum(seg, al.SEG_EPS), 1.0)
    frame_model = framemod.compile_frames(lines, x, rest_bones, skeleton=skeleton)
    mesh_model = meshmod.compile_meshes(lines, x, frame_model.rest_frames,
                                        [m.mesh for m in spec.muscles])
    mm = mesh_model
    layout = Layout(
        muscle_names=tuple(lines.muscle_names),
        muscle_index={name: i for i, name in enumerate(lines.muscle_names)},
        adr=tuple(int(a) for a in lines.adr), num=tuple(int(a) for a in lines.num),
        rest_length=tuple(float(v) for v in lengths),
        vert_adr=tuple(int(a) for a in mm.vert_adr), vert_num=tuple(int(a) for a in mm.vert_num),
        triangles=tuple(mm.muscle_triangles(i) for i in range(m_count)),
        closed=tuple(bool(c) for c in mm.closed),
        rest_volume=tuple(float(v) for v in mm.rest_volume))
    shortening = np.array([m.shortening for m in spec.muscles], dtype=np.float64)
    lengthening = np.array([m.lengthening for m in spec.muscles], dtype=np.float64)
    vertex_range = (shortening[mm.vert_muscle], lengthening[mm.vert_muscle])
    rest_elong = np.where(lines.seg_real, seg / rest_seg, 1.0)
    rest_local = apply(invert(rest_bones)[lines.pair_bone], x[lines.pair_node])
    rest = SceneArrays(x, rest_elong, lengths, np.zeros(m_count), rest_bones)
    _freeze(rest.residual)
    _freeze(*(getattr(frame_model, f) for f in frame_model.__dataclass_fields__),
            *(getattr(mesh_model, f) for f in mesh_model.__dataclass_fields__))
    _freeze(x, pred0, seg, rest_seg, rest_elong, lengths, rest_bones, rest_local, *vertex_range,
            *layout.triangles, *(getattr(lines, f) for f in lines.__dataclass_fields__),
            *(getattr(lines.fields, f) for f in lines.fields.__dataclass_fields__))
    return Model(spec=spec, frame_id=spec.frame_id, skeleton=skeleton, lines=lines,
                 frames=frame_model, meshes=mesh_model, rest_bones=rest_bones, rest_nodes=x, rest_pred=pred0,
                 rest_segment_length=rest_seg, rest_length=lengths, rest_iterations=int(it),
                 rest_residual=float(res.max(initial=0.0)), rest=rest, layout=layout,
                 vertex_range=vertex_range, options=Options.from_solver(spec.solver),
                 kernel_args=_kernel_args(skeleton, lines, rest_seg, rest_local),
                 reg=al.regularisation(lines))
