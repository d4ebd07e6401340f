"""The scene as plain data: what the adapters (``muscle_ros.io``) produce and the
core compiles.

Every class here is a plain dataclass of numbers, strings and numpy arrays; nothing
reads a file. The scene YAML reader and validator (:mod:`muscle_ros.io.scene_file`)
and the URDF reader (:mod:`muscle_ros.io.urdf`) build them; a program can also
build them directly. The vocabulary (joint types, field shapes and effects, mesh
profiles, solver modes) is defined here once, for the readers and the core alike.
The document format is described in ``doc/scene_format.md``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["JOINT_TYPES", "FIELD_SHAPES", "FIELD_EFFECTS", "FIELD_WRAPS", "FIELD_SIDES",
           "MESH_PROFILES", "MESH_ELONGATIONS", "MESH_BINDINGS", "SOLVER_MODES",
           "JointSpec", "SkeletonSpec", "NodeSpec", "SegmentSpec", "MeshSpec", "MuscleSpec",
           "FieldSpec", "SolverSpec", "SceneSpec", "field_option_problems"]

#: Joint types of a skeleton (URDF's one-degree-of-freedom types and ``fixed``).
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
#: Shapes of a force field.
FIELD_SHAPES = ("ellipsoid", "metaball", "capsule")
#: What a force field does to the action lines near it.
FIELD_EFFECTS = ("repel", "attract")
#: Where a repelling field's geometry lies relative to its influence band: ``band`` (the
#: geometry is the inner edge of the band, so a line rests about ``influence`` outside it)
#: or ``surface`` (the geometry is the anatomical surface the line lies on: the band is
#: placed inside it; see :mod:`.fields`).
FIELD_WRAPS = ("band", "surface")
#: The half of a field's local frame in which it acts (OpenSim's wrap ``quadrant``):
#: ``all``, or the half-space where that local coordinate has that sign.
FIELD_SIDES = ("all", "+x", "-x", "+y", "-y", "+z", "-z")
#: Generated muscle surface profiles (a muscle may bring a mesh file instead).
MESH_PROFILES = ("fusiform", "cylinder")
#: Where a mesh takes its line's length change: each segment its own (the paper's), or the
#: belly as one (for lines whose path points are bound to bones).
MESH_ELONGATIONS = ("segment", "belly")
#: How a generated mesh follows its line: bound to the delimiting planes of its nodes (the
#: paper's), or as rings placed on the line every posture, with a ring at every node and
#: the tube pinched through folds of its tendons (for lines that fold back on themselves).
MESH_BINDINGS = ("planes", "rings")
#: How the action lines are solved.
SOLVER_MODES = ("quasi_static", "dynamic")


# ----------------------------------------------------------------------------
# Typed description
# ----------------------------------------------------------------------------
@dataclass
class JointSpec:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray            # (3,) m, child frame origin in the parent frame at q = 0
    rpy: np.ndarray            # (3,) rad, fixed-axis roll-pitch-yaw of the child frame
    axis: np.ndarray           # (3,) unit, in the child frame (URDF convention)
    lower: float = -math.inf   # rad or m
    upper: float = math.inf
    mimic: str | None = None
    multiplier: float = 1.0
    offset: float = 0.0
    index: int = -1            # position in the document's joint list (for error paths)


@dataclass
class SkeletonSpec:
    bones: list[str]
    joints: list[JointSpec]
    rest: dict[str, float] = field(default_factory=dict)
    source: str = "scene"      # "scene", or the URDF file it came from
    complete: bool = True      # False when some joint failed to load (tree checks skipped)


@dataclass
class NodeSpec:
    position: np.ndarray       # (3,) m, scene frame at the rest posture
    bones: dict[str, float]    # bone -> weight, normalised to sum 1
    dynamic: bool
    anchor: float = 0.0        # N/m, spring to the predefined position (0: none)


@dataclass
class SegmentSpec:
    stiffness: float           # N: material stiffness EA (force per unit strain)
    damping: float             # N s: force per unit strain rate
    tendon: bool


@dataclass
class MeshSpec:
    """A muscle's surface: a generated ``profile``, or a mesh an adapter loaded.

    For a mesh file, ``profile`` is None, ``file`` names where it came from (an
    absolute path) and ``vertices`` (V, 3) float (m, scene frame at rest) and
    ``triangles`` (T, 3) int hold what was loaded; the core compiles these arrays
    and never opens the file. They take no part in comparisons (``==``).
    """
    profile: str | None = "fusiform"
    file: str | None = None    # absolute path of the mesh file the arrays came from
    belly_radius: float = 0.01
    tendon_radius: float = 0.003
    rings: int = 24
    sides: int = 16
    elongation: str = "segment"   # MESH_ELONGATIONS
    binding: str = "planes"       # MESH_BINDINGS (rings: a generated profile only)
    vertices: np.ndarray | None = field(default=None, compare=False, repr=False)
    triangles: np.ndarray | None = field(default=None, compare=False, repr=False)


@dataclass
class MuscleSpec:
    name: str
    nodes: list[NodeSpec]
    segments: list[SegmentSpec]
    node_mass: float = 0.01
    pretension: float = 1.0
    mesh: MeshSpec = field(default_factory=MeshSpec)
    shortening: float = 0.3    # WARN below 1 - shortening of the rest length
    lengthening: float = 0.3   # WARN above 1 + lengthening
    drag: float = 0.0          # N s/m, on a dynamic node's velocity relative to its bones'


@dataclass
class FieldSpec:
    name: str
    shape: str
    effect: str
    bone: str
    centre: np.ndarray          # (3,) m, scene frame at rest
    rpy: np.ndarray             # (3,) rad, orientation at rest in the scene frame
    radii: np.ndarray           # (3,) m; capsule: (radius, radius, half_length)
    strength: float             # N/m
    influence: float            # m
    muscles: list[str] | None   # None: every muscle
    wrap: str = "band"          # FIELD_WRAPS: "surface" -- the geometry is the surface
    side: str = "all"           # FIELD_SIDES: where the field acts (local frame half)


@dataclass
class SolverSpec:
    mode: str = "quasi_static"
    tolerance: float = 1e-4
    max_iterations: int = 60
    time_step: float = 0.002
    max_gap: float = 0.1
    gravity: np.ndarray | None = None


@dataclass
class SceneSpec:
    frame_id: str
    skeleton: SkeletonSpec
    muscles: list[MuscleSpec]
    fields: list[FieldSpec]
    solver: SolverSpec
    source: str | None = None


def field_option_problems(shape, effect, wrap, side, radii, influence) -> list:
    """What is wrong with one field's ``wrap`` and ``side`` given its shape (``ellipsoid``,
    ``metaball``, ``capsule``), effect, radii ((3,) m; a capsule (r, r, half_length))
    and influence (m): ``[(key, message)]``, key ``wrap``, ``influence`` or ``side``.
    A value of None (already refused by the reader) skips the checks that need it. One
    set of rules for the scene-file reader (which names the document path) and the
    compiler (for specs built in a program)."""
    out = []
    if wrap == "surface" and effect is not None and shape is not None and (
            effect != "repel" or shape == "metaball"):
        out.append(("wrap", f"'surface' applies to a repelling ellipsoid or capsule, found "
                            f"{effect} {shape}"))
    elif wrap == "surface" and radii is not None and influence is not None:
        smallest = float(radii[0] if shape == "capsule" else np.min(radii))
        if not influence < smallest:
            out.append(("influence", f"a surface wrap puts the band inside the surface: "
                                     f"expected influence < the smallest radius {smallest:g} m, "
                                     f"found {influence:g} m"))
    if shape == "metaball" and side not in (None, "all"):
        out.append(("side", f"a metaball acts on every side (side: all), found '{side}'"))
    if shape == "capsule" and side in ("+z", "-z"):     # its distance does not depend on z
        out.append(("side", f"a capsule acts on a side across its axis (+x, -x, +y, -y), "
                            f"found '{side}'"))
    return out
