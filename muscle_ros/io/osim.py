"""OpenSim model (``.osim``) -> scene document (the YAML of ``doc/scene_format.md``).

:func:`import_osim` reads an OpenSim 4 model file and returns the scene as a plain
mapping (``yaml.safe_dump``-able); :func:`import_osim_text` does the same for XML text,
:func:`scene_yaml` writes the mapping as commented YAML. What becomes what
(``doc/osim.md`` has the details and the reasons):

- every ``Body`` (and ``ground``) -> a bone of the same name;
- ``WeldJoint`` -> a fixed joint; ``PinJoint`` (about the joint frame's z), ``SliderJoint``
  (along x), ``UniversalJoint`` (x, then the new y), ``GimbalJoint`` (body-fixed x-y-z) and
  ``CustomJoint`` (each ``TransformAxis`` a ``Constant``, a ``LinearFunction`` of one
  coordinate, or a ``MultiplierFunction`` of those) -> a chain of revolute and prismatic
  joints, one per moving axis, through zero-length intermediate bones. The joint of a
  coordinate's first axis with slope +-1 carries the coordinate's name and range (as its
  limit); any other axis the coordinate drives is a ``mimic`` of it. A locked coordinate
  is frozen at its default value. Anything else (``BallJoint``, ``FreeJoint``, spline
  functions, an axis driven by two coordinates, ...) is refused with a message naming the
  joint and the element;
- every muscle (any force with a ``GeometryPath``) -> a muscle of the same name: its
  ``PathPoint`` s become nodes **bound to their bodies** (predefined, ``dynamic: false``:
  they move with their body exactly as OpenSim's points do), and each span between two
  points over which one of its wrap objects can reach the straight line (sampled over the
  coordinates' ranges) gets dynamic nodes, placed along a taut string around the objects
  at rest, that the wrap fields then hold on the obstacle;
- ``WrapSphere`` and ``WrapEllipsoid`` -> repelling ``ellipsoid`` fields, ``WrapCylinder``
  -> a repelling ``capsule`` of the cylinder's radius reaching two radii past each end,
  each acting on the muscles that wrap over it. The field's margin is *compensated*: the
  field surface is shrunk so that the outer edge of its influence band lies on the
  OpenSim surface, where OpenSim's wrap points lie (``margin="outside"`` keeps the OpenSim
  surface as the field surface). A ``quadrant`` restriction decides on which side of the object the dynamic
  nodes start (a field repels on every side; the side then holds by continuity);
- the mesh belly radius from ``max_isometric_force``: cross-section ``A = F / sigma``
  with the specific tension :data:`SPECIFIC_TENSION`, radius ``sqrt(A / pi)``.

``ConditionalPathPoint``, ``MovingPathPoint``, ``WrapTorus`` and constraints have no
counterpart in the scene format: they are refused, or, with ``approximate=True``,
conditional and moving points become dynamic (free) nodes at their rest location, tori
are left out and constraints are ignored; every approximation is listed in the output's
``approximations`` and in the YAML header.

Frames: OpenSim's ground is y up; by default the scene frame is the ROS convention
(x forward, y left, z up): ``p_scene = (x, -z, y)`` of ground coordinates
(``axes="opensim"`` keeps ground coordinates). All positions are authored at the
coordinates' default values (the scene's ``rest``).

The XML is parsed with the standard library's ElementTree fed by expat (for line
numbers); a ``<!DOCTYPE>`` (and so any ``<!ENTITY>``) is refused before anything is
expanded, as :mod:`.urdf` does. Every problem raises :class:`OsimError` with the file and
line. The OpenSim package itself is never needed.
"""
from __future__ import annotations

import math
import os
import re
import textwrap
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np
import yaml

from ..model.errors import SceneError, suggest
from ..model.skeleton import Skeleton
from ..model.spec import JointSpec, SkeletonSpec
from ..model.transforms import axis_angle_matrix, homogeneous, invert
from .xml_document import parse_document

__all__ = ["OsimError", "import_osim", "import_osim_text", "scene_document", "scene_yaml",
           "write_scene",
           "SPECIFIC_TENSION", "ROS_FROM_OPENSIM"]

#: Specific tension sigma (Pa) turning max isometric force into a cross-section:
#: 61 N/cm^2, the value of Arnold, Ward, Lieber and Delp (2010), "A model of the lower
#: limb for analysis of human movement", Ann Biomed Eng 38:269-279 (from Lieber's
#: fibre-level measurements). Published values span about 20-100 N/cm^2.
SPECIFIC_TENSION = 61.0e4
#: Rotation from OpenSim ground coordinates (x forward, y up, z right) to the ROS scene
#: frame (x forward, y left, z up): p_ros = M p_osim.
ROS_FROM_OPENSIM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
#: Spring constant of one segment (N/m); the material stiffness EA written is this times
#: the muscle's mean segment length (as doc/arm_scene.md does). Tendon segments get the
#: same EA: the bound path points split a line into spans that are independent, so the
#: stiffness only sets how hard a stretched span presses on its wrap field, and a stiff
#: tendon span (150 x) pressed the arm26 triceps 4 mm into theirs. The tendon flag then
#: only shapes the mesh.
BELLY_SPRING = 200.0
TENDON_RATIO = 1.0
#: Influence band (m) of a wrap field: at most this, and at most half the object's
#: smallest radius.
WRAP_INFLUENCE = 0.004
#: Strength (N/m) of a wrap field (the scene format's default).
WRAP_STRENGTH = 3.0e4
#: A span gets dynamic nodes when its straight line comes this close (m) to a wrap
#: object's surface at some sampled posture.
WRAP_REACH = 0.005
#: Spacing of the dynamic nodes of a wrapping span where an object can reach it (a
#: fraction of the object's smallest radius: 0.3, about 17 degrees of arc per segment
#: over objects of 21.7 mm radius and more) and elsewhere on the span (radii); at most
#: MAX_WRAP_NODES per span, at least MIN_NEAR_NODES where an object can reach.
NODE_SPACING_NEAR, NODE_SPACING_FAR = 0.3, 3.0
#: ... but near nodes no closer than this (m), unless MIN_NEAR_NODES asks for more on a
#: short reach. A dense chain over a small object converges badly: arm26's TRIlong got
#: 45 dynamic nodes 0.9 mm apart over the 3 mm TRIlongglen cylinder, and 21 of the 151
#: shoulder-sweep updates stopped at the iteration cap (residual up to 1.86); 6.5 mm
#: apart (18 nodes in that span, about 124 degrees of that cylinder's arc per segment)
#: none do, and no worst error against OpenSim moves by more than 0.05 mm; 3 and 5 mm
#: left 13 and 2 unconverged (doc/osim.md). Tuned on arm26 alone: over another model's
#: small objects it may coarsen a wrap; check its errors with bench/osim_compare.
MIN_NODE_SPACING = 0.0065
MAX_WRAP_NODES = 40
MIN_NEAR_NODES = 6
#: Points per chord where the reach of a wrap object is sampled.
CHORD_SAMPLES = 129
#: The taut string that places a wrapping span's dynamic nodes: points and iterations.
STRING_SAMPLES, STRING_ITERATIONS = 65, 1500
#: Mesh radii bounds (m): tendon radius is a quarter of the belly radius within these.
TENDON_RADIUS_RANGE = (0.002, 0.006)
DEFAULT_BELLY_RADIUS = 0.008
MESH_RINGS, MESH_SIDES = 48, 24
#: Postures sampled to find the spans that can wrap: per coordinate, and at random.
SWEEP_STEPS, RANDOM_POSTURES = 9, 64

_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\Z")
_QUADRANT = re.compile(r"(all|[+-]?[xyz])\Z")
_IDENTITY = np.eye(4)
#: Joint types and how they move, in the joint frame: (kind, axis, coordinate index).
_SIMPLE_JOINTS = {
    "WeldJoint": (),
    "PinJoint": (("rev", (0.0, 0.0, 1.0), 0),),
    "SliderJoint": (("pri", (1.0, 0.0, 0.0), 0),),
    "UniversalJoint": (("rev", (1.0, 0.0, 0.0), 0), ("rev", (0.0, 1.0, 0.0), 1)),
    "GimbalJoint": (("rev", (1.0, 0.0, 0.0), 0), ("rev", (0.0, 1.0, 0.0), 1),
                    ("rev", (0.0, 0.0, 1.0), 2)),
}
_REFUSED_JOINTS = {
    "BallJoint": "three rotations about a point (a quaternion mobiliser); model it as a "
                 "GimbalJoint or a CustomJoint",
    "FreeJoint": "six degrees of freedom; the scene's root is fixed",
    "EllipsoidJoint": "a coupled rotation and translation on an ellipsoid",
    "PlanarJoint": "a planar joint; model it as a CustomJoint",
    "ScapulothoracicJoint": "a coupled scapulothoracic surface joint",
}
_WRAP_TYPES = ("WrapSphere", "WrapEllipsoid", "WrapCylinder", "WrapTorus")
_POINT_TYPES = ("PathPoint", "ConditionalPathPoint", "MovingPathPoint")


class OsimError(ValueError):
    """A ``.osim`` document that cannot be imported.

    ``str(err)`` is ``file:line: detail``; ``detail``, ``line`` and ``source`` are kept.
    """

    def __init__(self, detail: str, line: int | None = None, source: str | None = None):
        self.detail, self.line, self.source = detail, line, source
        where = ":".join(str(x) for x in (source, line) if x)
        super().__init__(f"{where}: {detail}" if where else detail)


# ----------------------------------------------------------------------------
# Transforms
# ----------------------------------------------------------------------------
def _xyz_body_fixed(angles) -> np.ndarray:
    """OpenSim's orientation (body-fixed X-Y-Z): ``Rx(a) @ Ry(b) @ Rz(c)`` (3, 3)."""
    a, b, c = angles
    return (axis_angle_matrix((1.0, 0.0, 0.0), a) @ axis_angle_matrix((0.0, 1.0, 0.0), b)
            @ axis_angle_matrix((0.0, 0.0, 1.0), c))


def _frame(rotation=None, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    return homogeneous(np.eye(3) if rotation is None else rotation, np.asarray(translation, float))


def _elementary(kind: str, axis: np.ndarray, value: float) -> np.ndarray:
    """A rotation by ``value`` rad about ``axis`` or a translation by ``value`` m along it."""
    if kind == "rev":
        return _frame(axis_angle_matrix(axis, value))
    return _frame(None, axis * value)


def _rpy(rotation: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw of a rotation (inverse of ``rpy_matrix``), (3,) rad."""
    r = rotation
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[0, 0], r[1, 0]) < 1e-12:      # gimbal lock: put it all in yaw
        return np.array([0.0, pitch, math.atan2(-r[0, 1], r[1, 1])])
    return np.array([math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])])


# ----------------------------------------------------------------------------
# The document
# ----------------------------------------------------------------------------
class _Document:
    """The parsed XML with the line of every element, for located errors."""

    def __init__(self, text, source):
        self.source = source
        self.lines: dict[ET.Element, int] = {}
        self.root = self._parse(text)

    def error(self, detail: str, element: ET.Element | None = None, line=None) -> OsimError:
        if element is not None and line is None:
            line = self.lines.get(element)
        return OsimError(detail, line, self.source)

    def _parse(self, text) -> ET.Element:
        if not isinstance(text, (str, bytes, bytearray)):
            raise OsimError(f"expected .osim XML text, found {type(text).__name__}",
                            source=self.source)
        if not text.strip():
            raise OsimError("empty document; expected an <OpenSimDocument>", source=self.source)
        return parse_document(
            text, self.lines, lambda detail, line, column: self.error(detail, line=line),
            "an .osim file needs no DTD, and entity declarations (<!ENTITY>) are not expanded")

    # -- element helpers ------------------------------------------------------
    def name(self, el: ET.Element, what: str) -> str:
        name = (el.get("name") or "").strip()
        if not name:
            raise self.error(f"{what}: <{el.tag}> has no name attribute", el)
        return name

    def text(self, el: ET.Element, tag: str, what: str, default=None) -> str | None:
        child = el.find(tag)
        if child is None:
            if default is None:
                raise self.error(f"{what}: missing <{tag}>", el)
            return default
        return (child.text or "").strip()

    def numbers(self, el: ET.Element, tag: str, what: str, n: int, default=None) -> np.ndarray:
        raw = self.text(el, tag, what, default=None if default is None else "")
        if raw == "" and default is not None:
            return np.array(default, dtype=float)
        parts = raw.split()
        child = el.find(tag)
        for p in parts:
            if not _NUMBER.match(p):
                raise self.error(f"{what}: <{tag}> expected {n} number{'s' * (n > 1)}, found "
                                 f"'{p[:40]}'", child)
        if len(parts) != n:
            raise self.error(f"{what}: <{tag}> expected {n} number{'s' * (n > 1)}, found "
                             f"{len(parts)}", child)
        values = np.array([float(p) for p in parts])
        if not np.isfinite(values).all():
            raise self.error(f"{what}: <{tag}> expected finite numbers", child)
        return values

    def number(self, el, tag, what, default=None) -> float:
        return float(self.numbers(el, tag, what, 1, None if default is None else [default])[0])

    def boolean(self, el, tag, what, default: bool) -> bool:
        raw = self.text(el, tag, what, default="")
        if raw == "":
            return default
        if raw.lower() not in ("true", "false"):
            raise self.error(f"{what}: <{tag}> expected true or false, found '{raw[:40]}'",
                             el.find(tag))
        return raw.lower() == "true"

    def objects(self, el: ET.Element | None, set_tag: str) -> list[ET.Element]:
        """The children of ``<set_tag><objects>`` of ``el`` (none if absent)."""
        if el is None:
            return []
        s = el.find(set_tag)
        if s is None:
            return []
        objs = s.find("objects")
        return list(objs) if objs is not None else []


# ----------------------------------------------------------------------------
# Model pieces
# ----------------------------------------------------------------------------
@dataclass
class _Coordinate:
    name: str
    joint: str
    default: float
    lower: float
    upper: float
    locked: bool
    element: ET.Element


@dataclass
class _Axis:
    """One elementary motion of a joint, in the frame left by the motions before it."""
    kind: str                   # "rev" or "pri"
    axis: np.ndarray            # (3,) unit
    coordinate: str | None      # None: constant
    slope: float
    intercept: float            # rad or m
    label: str                  # e.g. "r_shoulder.rotation1"


@dataclass
class _Joint:
    name: str
    type: str
    parent: str                 # body
    child: str                  # body
    parent_offset: np.ndarray   # (4, 4) joint frame in the parent body
    child_offset: np.ndarray    # (4, 4) joint frame in the child body
    axes: list[_Axis]
    element: ET.Element


@dataclass
class _Wrap:
    name: str
    type: str
    body: str
    transform: np.ndarray       # (4, 4) in the body frame
    dims: np.ndarray            # ellipsoid radii (3,); cylinder (radius, radius, length)
    quadrant: str               # "all" or e.g. "-y"
    element: ET.Element


@dataclass
class _Point:
    name: str
    body: str
    location: np.ndarray        # (3,) in the body frame (at rest, for moving points)
    kind: str                   # element tag
    element: ET.Element


@dataclass
class _Muscle:
    name: str
    points: list[_Point]
    wraps: list[tuple[str, int, int]]   # (wrap object, first point, last point), 0-based
    max_force: float | None
    tendon_slack: float | None
    fibre_length: float | None
    element: ET.Element


@dataclass
class _Model:
    name: str
    bodies: list[str]
    joints: list[_Joint]
    coordinates: dict[str, _Coordinate]
    wraps: dict[str, _Wrap]
    muscles: list[_Muscle]
    credits: str
    approximations: list[str] = field(default_factory=list)


def _function(doc: _Document, fn: ET.Element | None, what: str, coords: list[str]):
    """(slope, intercept) of a TransformAxis function, or an OsimError naming it."""
    if fn is None:                       # OpenSim's default: identity in its coordinate
        return (1.0, 0.0) if coords else (0.0, 0.0)
    if fn.tag == "Constant":
        return 0.0, doc.number(fn, "value", what)
    if fn.tag == "LinearFunction":
        a, b = doc.numbers(fn, "coefficients", what, 2)
        return float(a), float(b)
    if fn.tag == "MultiplierFunction":
        holder = fn.find("function")
        inner = [] if holder is None else [c for c in holder if isinstance(c.tag, str)]
        if len(inner) != 1:
            raise doc.error(f"{what}: <MultiplierFunction> expected one function in <function>",
                            fn)
        a, b = _function(doc, inner[0], what, coords)
        scale = doc.number(fn, "scale", what, default=1.0)
        return a * scale, b * scale
    raise doc.error(f"{what}: <{fn.tag}> is not supported: a joint axis must be a Constant or "
                    "a LinearFunction of one coordinate (a MultiplierFunction of those); the "
                    "scene's joints move linearly with their coordinate", fn)


def _read(doc: _Document, approximate: bool) -> _Model:
    root = doc.root
    if root.tag != "OpenSimDocument":
        raise doc.error(f"expected an <OpenSimDocument> root element, found <{root.tag}>", root)
    version = (root.get("Version") or "").strip()
    if version.isdigit() and int(version) < 40000:
        raise doc.error(f"<OpenSimDocument Version=\"{version}\"> is the OpenSim 3 format; open "
                        "and save the model with OpenSim 4 to convert it", root)
    model = root.find("Model")
    if model is None:
        raise doc.error("no <Model> in the <OpenSimDocument>", root)
    mname = model.get("name") or "model"
    approx: list[str] = []
    units = (doc.text(model, "length_units", "model", default="") or "meters").lower()
    if units not in ("meters", "m", "meter"):
        raise doc.error(f"<length_units> '{units}' is not supported; the scene is in meters",
                        model.find("length_units"))

    bodies = ["ground"]
    body_elements: list[tuple[str, ET.Element]] = []
    ground = model.find("Ground")
    if ground is not None:
        gname = ground.get("name") or "ground"
        bodies = [gname]
        body_elements.append((gname, ground))
    for el in doc.objects(model, "BodySet"):
        name = doc.name(el, "<BodySet> body")
        if el.tag != "Body":
            raise doc.error(f"body '{name}': <{el.tag}> is not supported (expected <Body>)", el)
        if name in bodies:
            raise doc.error(f"duplicate body '{name}'", el)
        if el.find("Joint") is not None or el.find("joint") is not None:
            raise doc.error(f"body '{name}' holds its joint (the OpenSim 3 layout); save the "
                            "model with OpenSim 4 to convert it", el)
        bodies.append(name)
        body_elements.append((name, el))
    ground_name = bodies[0]

    # wrap objects
    wraps: dict[str, _Wrap] = {}
    for bname, bel in body_elements:
        for w in doc.objects(bel, "WrapObjectSet"):
            wname = doc.name(w, f"body '{bname}': wrap object")
            what = f"wrap object '{wname}' (<{w.tag}> on body '{bname}')"
            if w.tag not in _WRAP_TYPES:
                raise doc.error(f"{what}: not supported; the scene has ellipsoid and capsule "
                                "fields for WrapSphere, WrapEllipsoid and WrapCylinder", w)
            if wname in wraps:
                raise doc.error(f"{what}: a second wrap object of that name (the first is on "
                                f"body '{wraps[wname].body}')", w)
            if not doc.boolean(w, "active", what, True):
                continue
            rot = _xyz_body_fixed(doc.numbers(w, "xyz_body_rotation", what, 3, [0, 0, 0]))
            transform = _frame(rot, doc.numbers(w, "translation", what, 3, [0, 0, 0]))
            quadrant = (doc.text(w, "quadrant", what, default="") or "all").strip().lower()
            if not _QUADRANT.match(quadrant):
                raise doc.error(f"{what}: <quadrant> expected all, x, +x, -x, y, ..., found "
                                f"'{quadrant[:40]}'", w.find("quadrant"))
            if w.tag == "WrapSphere":
                r = doc.number(w, "radius", what)
                dims = np.array([r, r, r])
            elif w.tag == "WrapEllipsoid":
                dims = doc.numbers(w, "dimensions", what, 3)
            elif w.tag == "WrapCylinder":
                r = doc.number(w, "radius", what)
                dims = np.array([r, r, doc.number(w, "length", what)])
            else:
                dims = np.array([doc.number(w, "inner_radius", what, 0.0),
                                 doc.number(w, "outer_radius", what, 0.0), 0.0])
            if w.tag != "WrapTorus" and not (dims > 0).all():
                raise doc.error(f"{what}: expected positive dimensions, found "
                                f"{[float(x) for x in dims]}", w)
            wraps[wname] = _Wrap(wname, w.tag, bname, transform, dims, quadrant, w)

    joints, coordinates = _read_joints(doc, model, bodies, ground_name)
    muscles = _read_muscles(doc, model, bodies, ground_name, joints, coordinates, wraps,
                            approximate, approx)
    for wname in list(wraps):
        w = wraps[wname]
        if w.type == "WrapTorus":
            users = [m.name for m in muscles if any(x[0] == wname for x in m.wraps)]
            if not users:
                del wraps[wname]
                continue
            if not approximate:
                raise doc.error(f"wrap object '{wname}' (<WrapTorus> on body '{w.body}', used "
                                f"by {', '.join(users)}): the scene has no torus field; "
                                "import with --approximate to leave it out", w.element)
            approx.append(f"WrapTorus '{wname}' left out (muscles {', '.join(users)} "
                          "do not wrap over it)")
            del wraps[wname]
            for m in muscles:
                m.wraps = [x for x in m.wraps if x[0] != wname]
    cons = doc.objects(model, "ConstraintSet")
    if cons:
        names = ", ".join(f"{c.tag} '{c.get('name')}'" for c in cons[:5])
        if not approximate:
            raise doc.error(f"constraints are not supported ({names}): the scene's joints are "
                            "independent (or linear mimics); import with --approximate to "
                            "ignore them", cons[0])
        approx.append(f"constraints ignored: {names}")
    credits = doc.text(model, "credits", "model", default="") or ""
    return _Model(mname, bodies, joints, coordinates, wraps, muscles, credits, approx)


def _resolve_frame(doc, socket: str, frames: dict, bodies, ground_name, what, el,
                   depth: int = 0) -> tuple[str, np.ndarray]:
    """(body, frame in the body) of a socket path: a frame of the joint, a body, ground."""
    if depth > 16:
        raise doc.error(f"{what}: offset frames nest more than 16 deep (a cycle?)", el)
    path = socket.strip()
    last = path.rstrip("/").split("/")[-1] if path else ""
    if path in frames or (last in frames and not path.startswith("/bodyset/")):
        parent, transform, fel = frames[path if path in frames else last]
        body, base = _resolve_frame(doc, parent, {k: v for k, v in frames.items()
                                                  if k not in (path, last)},
                                    bodies, ground_name, what, fel, depth + 1)
        return body, base @ transform
    if last in bodies:
        return last, _IDENTITY
    if last == "ground" or path in ("/ground", "ground"):
        return ground_name, _IDENTITY
    raise doc.error(f"{what}: socket '{path[:60]}' names no frame of this joint and no body"
                    f"{suggest(last, list(bodies) + list(frames))}", el)


def _offset_frames(doc, jel, what) -> dict:
    frames = {}
    fs = jel.find("frames")
    for f in (list(fs) if fs is not None else []):
        if f.tag != "PhysicalOffsetFrame":
            raise doc.error(f"{what}: <{f.tag}> in <frames> is not supported (expected "
                            "PhysicalOffsetFrame)", f)
        fname = doc.name(f, what + " frame")
        rot = _xyz_body_fixed(doc.numbers(f, "orientation", what, 3, [0, 0, 0]))
        frames[fname] = (doc.text(f, "socket_parent", what), _frame(rot, doc.numbers(
            f, "translation", what, 3, [0, 0, 0])), f)
    return frames


def _read_joints(doc, model, bodies, ground_name):
    joints: list[_Joint] = []
    coordinates: dict[str, _Coordinate] = {}
    child_of: dict[str, str] = {}
    for jel in doc.objects(model, "JointSet"):
        jname = doc.name(jel, "<JointSet> joint")
        what = f"joint '{jname}' (<{jel.tag}>)"
        if jel.tag in _REFUSED_JOINTS:
            raise doc.error(f"{what}: not supported: {_REFUSED_JOINTS[jel.tag]}", jel)
        if jel.tag not in _SIMPLE_JOINTS and jel.tag != "CustomJoint":
            raise doc.error(f"{what}: not supported (supported: WeldJoint, PinJoint, "
                            "SliderJoint, UniversalJoint, GimbalJoint, CustomJoint)", jel)
        frames = _offset_frames(doc, jel, what)
        parent, p_off = _resolve_frame(doc, doc.text(jel, "socket_parent_frame", what), frames,
                                       bodies, ground_name, what, jel)
        child, c_off = _resolve_frame(doc, doc.text(jel, "socket_child_frame", what), frames,
                                      bodies, ground_name, what, jel)
        if child == ground_name:
            raise doc.error(f"{what}: ground is its child; reversed joints are not supported",
                            jel)
        if child in child_of:
            raise doc.error(f"{what}: body '{child}' is already the child of joint "
                            f"'{child_of[child]}' (closed loops are not supported)", jel)
        child_of[child] = jname
        coords: list[str] = []
        cset = jel.find("coordinates")
        for cel in (list(cset) if cset is not None else []):
            if cel.tag != "Coordinate":
                continue
            cname = doc.name(cel, what + " coordinate")
            cwhat = f"coordinate '{cname}' of {what}"
            if cname in coordinates:
                raise doc.error(f"{cwhat}: a second coordinate of that name", cel)
            rng = doc.numbers(cel, "range", cwhat, 2, [-math.inf, math.inf])
            lo, hi = float(min(rng)), float(max(rng))
            default = doc.number(cel, "default_value", cwhat, default=0.0)
            pf = cel.find("prescribed_function")
            if pf is not None and len(pf):
                raise doc.error(f"{cwhat}: a prescribed_function is not supported", pf)
            coordinates[cname] = _Coordinate(cname, jname, default, lo, hi,
                                             doc.boolean(cel, "locked", cwhat, False), cel)
            coords.append(cname)
        axes: list[_Axis] = []
        if jel.tag in _SIMPLE_JOINTS:
            spec = _SIMPLE_JOINTS[jel.tag]
            if len(coords) != len(spec):
                raise doc.error(f"{what}: expected {len(spec)} coordinate(s), found "
                                f"{len(coords)}", jel)
            for i, (kind, axis, ci) in enumerate(spec):
                axes.append(_Axis(kind, np.array(axis), coords[ci], 1.0, 0.0,
                                  f"{jname}.{'xyz'[int(np.argmax(axis))]}"))
        else:
            axes = _custom_axes(doc, jel, jname, what, coordinates)
        joints.append(_Joint(jname, jel.tag, parent, child, p_off, c_off, axes, jel))
    for b in bodies[1:]:
        if b not in child_of:
            raise doc.error(f"body '{b}' is not the child of any joint; every body needs a "
                            "joint to its parent", model)
    return joints, coordinates


def _custom_axes(doc, jel, jname, what, coordinates) -> list[_Axis]:
    st = jel.find("SpatialTransform")
    if st is None:
        raise doc.error(f"{what}: missing <SpatialTransform>", jel)
    by_name = {ta.get("name"): ta for ta in st.findall("TransformAxis")}
    axes_t, axes_r = [], []
    for label in ("rotation1", "rotation2", "rotation3", "translation1", "translation2",
                  "translation3"):
        ta = by_name.get(label)
        if ta is None:
            continue
        awhat = f"{what} axis {label}"
        coords = (doc.text(ta, "coordinates", awhat, default="") or "").split()
        if len(coords) > 1:
            raise doc.error(f"{awhat}: driven by {len(coords)} coordinates ({', '.join(coords)}); "
                            "an axis may follow one coordinate", ta)
        for c in coords:
            if c not in coordinates:
                raise doc.error(f"{awhat}: unknown coordinate '{c}'"
                                f"{suggest(c, list(coordinates))}", ta)
        axis = doc.numbers(ta, "axis", awhat, 3)
        norm = float(np.linalg.norm(axis))
        if norm < 1e-9:
            raise doc.error(f"{awhat}: <axis> has zero length", ta)
        fns = [c for c in ta if c.tag not in ("coordinates", "axis")]
        if len(fns) > 1:
            raise doc.error(f"{awhat}: expected one function, found {len(fns)}", ta)
        if fns and fns[0].get("name", "function") != "function":
            raise doc.error(f"{awhat}: <{fns[0].tag} name='{fns[0].get('name')}'> must be "
                            "named 'function' (OpenSim ignores it otherwise)", fns[0])
        slope, intercept = _function(doc, fns[0] if fns else None, awhat, coords)
        coord = coords[0] if coords and slope != 0.0 else None
        kind = "rev" if label.startswith("rotation") else "pri"
        item = _Axis(kind, axis / norm, coord, slope, intercept, f"{jname}.{label}")
        (axes_r if kind == "rev" else axes_t).append(item)
    # Simbody's function-based mobiliser: X_FM = [R1 R2 R3 (body-fixed), t in F]
    return axes_t + axes_r


def _point_location(doc, p, what, coordinates, approximate, approx, mname) -> np.ndarray:
    """Location (3,) of a path point; a moving one at the coordinates' defaults."""
    if p.tag == "MovingPathPoint":
        if not approximate:
            raise doc.error(f"{what}: a MovingPathPoint (its location is a function of a "
                            "coordinate) has no counterpart in the scene; import with "
                            "--approximate to make it a dynamic node at its rest location", p)
        loc = []
        for axis in ("x", "y", "z"):
            fel = p.find(f"{axis}_location")
            sock = doc.text(p, f"socket_{axis}_coordinate", what, default="")
            cname = sock.rstrip("/").split("/")[-1] if sock else ""
            q = coordinates[cname].default if cname in coordinates else 0.0
            loc.append(_evaluate_at(doc, fel, q, what))
        approx.append(f"muscle '{mname}': MovingPathPoint '{p.get('name')}' is a dynamic node "
                      "started at its rest location")
        return np.array(loc)
    if p.tag == "ConditionalPathPoint":
        if not approximate:
            raise doc.error(f"{what}: a ConditionalPathPoint (active only over a coordinate "
                            "range) has no counterpart in the scene; import with "
                            "--approximate to make it a dynamic node", p)
        approx.append(f"muscle '{mname}': ConditionalPathPoint '{p.get('name')}' is a dynamic "
                      "node (always present, free to slide)")
    return doc.numbers(p, "location", what, 3)


def _evaluate_at(doc, fel, q, what) -> float:
    """A moving point's coordinate function at ``q`` (splines linearly interpolated)."""
    if fel is None:
        return 0.0
    fns = [c for c in fel if isinstance(c.tag, str)]
    if not fns:
        return 0.0
    fn = fns[0]
    if fn.tag in ("Constant", "LinearFunction", "MultiplierFunction"):
        a, b = _function(doc, fn, what, ["q"])
        return a * q + b
    if fn.tag in ("SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction",
                  "PiecewiseConstantFunction", "GCVSpline"):
        xs = doc.text(fn, "x", what).split()
        ys = doc.text(fn, "y", what).split()
        if len(xs) != len(ys) or not xs:
            raise doc.error(f"{what}: <{fn.tag}> expected as many x as y values", fn)
        return float(np.interp(q, [float(x) for x in xs], [float(y) for y in ys]))
    raise doc.error(f"{what}: <{fn.tag}> cannot be evaluated", fn)


def _read_muscles(doc, model, bodies, ground_name, joints, coordinates, wraps, approximate,
                  approx) -> list[_Muscle]:
    muscles = []
    joint_frames = {}
    for j in joints:               # "/jointset/J/F" path-point sockets
        for fname, (parent, transform, fel) in _offset_frames(doc, j.element, j.name).items():
            joint_frames[f"/jointset/{j.name}/{fname}"] = (parent, transform, fel)
    for fel in doc.objects(model, "ForceSet"):
        gp = fel.find("GeometryPath")
        if gp is None:
            if fel.find("FunctionBasedPath") is not None:
                raise doc.error(f"force '{fel.get('name')}' (<{fel.tag}>): a FunctionBasedPath "
                                "is not supported (no path points to bind)", fel)
            continue
        mname = doc.name(fel, "<ForceSet> force")
        mwhat = f"muscle '{mname}' (<{fel.tag}>)"
        points = []
        for p in doc.objects(gp, "PathPointSet"):
            pname = doc.name(p, mwhat + " path point")
            what = f"{mwhat} path point '{pname}' (<{p.tag}>)"
            if p.tag not in _POINT_TYPES:
                raise doc.error(f"{what}: not supported (expected PathPoint, "
                                "ConditionalPathPoint or MovingPathPoint)", p)
            body, base = _resolve_frame(doc, doc.text(p, "socket_parent_frame", what),
                                        joint_frames, bodies, ground_name, what, p)
            loc = _point_location(doc, p, what, coordinates, approximate, approx, mname)
            points.append(_Point(pname, body, (base @ np.append(loc, 1.0))[:3], p.tag, p))
        if len(points) < 2:
            raise doc.error(f"{mwhat}: expected at least 2 path points, found {len(points)}", gp)
        for end in (points[0], points[-1]):
            if end.kind != "PathPoint":
                raise doc.error(f"{mwhat}: its end point '{end.name}' is a {end.kind}; an end "
                                "node is where the muscle attaches and must be a PathPoint",
                                end.element)
        mwraps = []
        for pw in doc.objects(gp, "PathWrapSet"):
            wname = doc.text(pw, "wrap_object", mwhat)
            if wname not in wraps:
                inactive = any(w.get("name") == wname for w in model.iter()
                               if w.tag in _WRAP_TYPES)
                if inactive:          # <active>false</active>: OpenSim skips it too
                    continue
                raise doc.error(f"{mwhat}: wraps over unknown object '{wname}'"
                                f"{suggest(wname, list(wraps))}", pw)
            rng = doc.numbers(pw, "range", mwhat, 2, [-1, -1]).astype(int)
            first, last = 0, len(points) - 1
            if rng[0] >= 1 and rng[1] >= 1:
                first, last = min(rng) - 1, min(max(rng) - 1, len(points) - 1)
            mwraps.append((wname, first, last))
        def opt(tag):
            return doc.number(fel, tag, mwhat) if fel.find(tag) is not None else None
        muscles.append(_Muscle(mname, points, mwraps, opt("max_isometric_force"),
                               opt("tendon_slack_length"), opt("optimal_fiber_length"), fel))
    return muscles


# ----------------------------------------------------------------------------
# Model -> scene
# ----------------------------------------------------------------------------
@dataclass
class _SceneJoint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray          # (4, 4)
    axis: np.ndarray
    lower: float = -math.inf
    upper: float = math.inf
    mimic: str | None = None
    multiplier: float = 1.0
    offset: float = 0.0


def _skeleton(doc, m: _Model, to_scene: np.ndarray):
    """Scene bones and joints, and for each body the map from body to bone frame (4, 4)."""
    primary: dict[str, _Axis] = {}
    for j in m.joints:
        for a in j.axes:
            c = m.coordinates.get(a.coordinate) if a.coordinate else None
            if c is None or c.locked:
                continue
            if a.coordinate not in primary and abs(abs(a.slope) - 1.0) < 1e-12:
                primary[a.coordinate] = a
    for j in m.joints:
        for a in j.axes:
            c = m.coordinates.get(a.coordinate) if a.coordinate else None
            if c is not None and not c.locked and a.coordinate not in primary:
                raise doc.error(f"joint '{j.name}' axis {a.label.split('.')[1]}: coordinate "
                                f"'{a.coordinate}' drives no axis with slope +-1 (found "
                                f"{a.slope:g}); the joint named after it needs one", j.element)
    bones = list(m.bodies)
    body_to_bone = {m.bodies[0]: to_scene}
    joints: list[_SceneJoint] = []
    names = set()

    def add(sj):
        if sj.name in names:
            raise doc.error(f"joint name '{sj.name}' would be used twice in the scene (a "
                            "coordinate and a joint of the same name?)", None)
        names.add(sj.name)
        joints.append(sj)

    for j in m.joints:
        body_to_bone[j.child] = invert(j.child_offset)
        acc = body_to_bone[j.parent] @ j.parent_offset
        moving = []
        for a in j.axes:
            c = m.coordinates.get(a.coordinate) if a.coordinate else None
            if c is None or c.locked:       # a constant (or a frozen coordinate)
                value = a.intercept + (a.slope * c.default if c is not None else 0.0)
                moving.append((a, value, False))
            else:
                moving.append((a, a.intercept, True))
        last = max((i for i, x in enumerate(moving) if x[2]), default=-1)
        trailing = _IDENTITY
        for a, value, _ in moving[last + 1:]:
            trailing = trailing @ _elementary(a.kind, a.axis, value)
        link = j.parent
        for i, (a, value, is_moving) in enumerate(moving[:last + 1]):
            acc = acc @ _elementary(a.kind, a.axis, value)
            if not is_moving:
                continue
            at_end = i == last and np.allclose(trailing, _IDENTITY, atol=1e-14)
            child = j.child if at_end else f"{j.name}_{a.label.split('.')[1]}"
            if not at_end:
                if child in bones:
                    raise doc.error(f"joint '{j.name}': intermediate bone '{child}' would "
                                    "have the name of a body", j.element)
                bones.insert(bones.index(j.child), child)
            c = m.coordinates[a.coordinate]
            jtype = "revolute" if a.kind == "rev" else "prismatic"
            if primary[a.coordinate] is a:
                add(_SceneJoint(c.name, jtype, link, child, acc, a.axis * math.copysign(
                    1.0, a.slope), c.lower, c.upper))
            else:
                # the named joint's value is the coordinate itself (its axis carries the
                # sign of its slope), so a mimic's multiplier is its own slope
                add(_SceneJoint(f"{j.name}_{a.label.split('.')[1]}", jtype, link, child, acc,
                                a.axis, mimic=c.name, multiplier=a.slope))
            link, acc = child, _IDENTITY
        if last < 0 or not np.allclose(trailing, _IDENTITY, atol=1e-14):
            add(_SceneJoint(j.name, "fixed", link, j.child, acc @ trailing, np.array([1.0, 0, 0])))
    return bones, joints, body_to_bone


def _skeleton_spec(bones, joints, rest) -> SkeletonSpec:
    js = [JointSpec(j.name, j.type, j.parent, j.child, j.origin[:3, 3], _rpy(j.origin[:3, :3]),
                    j.axis, j.lower, j.upper, j.mimic, j.multiplier, j.offset) for j in joints]
    return SkeletonSpec(bones, js, rest)


def _wrap_clearance(pa, pb, inv_wrap, w: _Wrap) -> np.ndarray:
    """Distance (m, < 0 inside) from a wrap surface whose inverse frames are ``inv_wrap``
    (P, 4, 4) of the chords pa-pb (P, 3), sampled at :data:`CHORD_SAMPLES` points: (P, S)."""
    t = np.linspace(0.0, 1.0, CHORD_SAMPLES)[None, :, None]
    x = pa[:, None, :] * (1 - t) + pb[:, None, :] * t                     # (P, 65, 3)
    local = np.einsum("pij,pkj->pki", inv_wrap[:, :3, :3], x) + inv_wrap[:, None, :3, 3]
    if w.type == "WrapCylinder":
        r, half = w.dims[0], _capsule_half_length(w)
        d = np.hypot(local[..., 0], local[..., 1]) - r
        d = np.where(np.abs(local[..., 2]) <= half, d, np.inf)
    else:
        rho = np.linalg.norm(local / w.dims, axis=-1)
        d = (rho - 1.0) * w.dims.min()
    return d


def _capsule_half_length(w: _Wrap) -> float:
    """Half-length (m) of the capsule standing in for a WrapCylinder: OpenSim wraps over
    the infinite cylinder unless both tangent points lie beyond its length, so the
    capsule reaches two radii past each end."""
    return 0.5 * float(w.dims[2]) + 2.0 * float(w.dims[0])


def _postures(skel: Skeleton, rest: np.ndarray, rng) -> np.ndarray:
    """Sampled input postures (N, n_inputs): rest, each joint swept, random ones."""
    lo = np.where(np.isfinite(skel.input_lower), skel.input_lower, -math.pi)
    hi = np.where(np.isfinite(skel.input_upper), skel.input_upper, math.pi)
    out = [rest]
    for i in range(len(rest)):
        for v in np.linspace(lo[i], hi[i], SWEEP_STEPS):
            q = rest.copy()
            q[i] = v
            out.append(q)
    if len(rest):
        out.extend(lo + (hi - lo) * rng.random((RANDOM_POSTURES, len(rest))))
    return np.array(out, dtype=float).reshape(len(out), len(rest))


def _push_out(x: np.ndarray, w_frame: np.ndarray, w: _Wrap, clearance: float) -> np.ndarray:
    """Points ``x`` (S, 3) moved out of a wrap object to its surface plus ``clearance``
    (radially; a point on the wrong side of a quadrant is mirrored to its side first, so
    the string starts on the side OpenSim wraps on); points outside are left alone."""
    inv = invert(w_frame)
    local = x @ inv[:3, :3].T + inv[:3, 3]
    if w.quadrant != "all":
        k = "xyz".index(w.quadrant[-1])
        sign = -1.0 if w.quadrant.startswith("-") else 1.0
        wrong = local[:, k] * sign < 0
        if w.type == "WrapCylinder":
            wrong &= (np.hypot(local[:, 0], local[:, 1]) < w.dims[0] + clearance) & (
                np.abs(local[:, 2]) <= _capsule_half_length(w))
        else:
            wrong &= np.linalg.norm(local / w.dims, axis=1) < 1.0 + clearance / w.dims.min()
        local[wrong, k] = -local[wrong, k]
    if w.type == "WrapCylinder":
        radial = np.hypot(local[:, 0], local[:, 1])
        target = w.dims[0] + clearance
        inside = (radial < target) & (np.abs(local[:, 2]) <= _capsule_half_length(w))
        centre = inside & (radial < 1e-9)
        local[centre, 0], radial[centre] = target, target
        local[inside, :2] *= (target / radial[inside])[:, None]
    else:
        rho = np.linalg.norm(local / w.dims, axis=1)
        target = 1.0 + clearance / w.dims.min()
        inside = rho < target
        centre = inside & (rho < 1e-9)
        local[centre] = np.eye(3)[int(np.argmin(w.dims))] * w.dims.min()
        rho[centre] = 1.0
        local[inside] *= (target / rho[inside])[:, None]
    return local @ w_frame[:3, :3].T + w_frame[:3, 3]


def _taut_string(a, b, obstacles, samples: int = STRING_SAMPLES,
                 iterations: int = STRING_ITERATIONS) -> np.ndarray:
    """A string (samples, 3) from ``a`` to ``b`` pulled taut around ``obstacles`` ((frame,
    wrap) pairs) at rest: the chord, then alternately pushed out of every object and
    smoothed (each inner point to the mean of its neighbours), which shortens it onto the
    obstacle the way a line under tension lies. The dynamic nodes are placed along it at
    even arc length, so that the relaxed line starts on the wrap and on its side."""
    t = np.linspace(0.0, 1.0, samples)[:, None]
    x = a * (1 - t) + b * t
    for k in range(iterations):
        for frame, w in obstacles:
            x = _push_out(x, frame, w, 0.25 * _influence(w))
        if k < iterations - 1:
            x[1:-1] = 0.5 * (x[:-2] + x[2:])
    return x


def _along(string: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Points at the given arc-length fractions (0..1) of a polyline (S, 3)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(string, axis=0), axis=1))])
    u = np.asarray(fractions) * s[-1]
    return np.stack([np.interp(u, s, string[:, i]) for i in range(3)], axis=1)


def _radius(w: _Wrap) -> float:
    """Smallest radius (m) of a wrap object."""
    return float(w.dims[:2].min() if w.type == "WrapCylinder" else w.dims.min())


def _node_parameters(near: np.ndarray, length: float, radius: float) -> np.ndarray:
    """Chord parameters (0 < t < 1) of a wrapping span's dynamic nodes: dense over the
    part a wrap object can reach (``near``, (S,) bool at the chord samples), sparse
    elsewhere."""
    ts = np.linspace(0.0, 1.0, len(near))
    idx = np.flatnonzero(near)
    if len(idx) == 0:
        t0, t1 = 0.0, 1.0
    else:
        t0, t1 = ts[max(idx[0] - 1, 0)], ts[min(idx[-1] + 1, len(ts) - 1)]
    near_spacing = max(NODE_SPACING_NEAR * radius, MIN_NODE_SPACING)
    n_near = max(MIN_NEAR_NODES, math.ceil((t1 - t0) * length / near_spacing))
    n_before = math.ceil(t0 * length / (NODE_SPACING_FAR * radius))
    n_after = math.ceil((1 - t1) * length / (NODE_SPACING_FAR * radius))
    total = n_near + n_before + n_after
    if total > MAX_WRAP_NODES:             # scale every part down, keep at least 3 near
        f = MAX_WRAP_NODES / total
        n_near = max(MIN_NEAR_NODES, int(n_near * f))
        n_before, n_after = int(n_before * f), int(n_after * f)
    parts = [np.linspace(0.0, t0, n_before + 1, endpoint=False)[1:] if n_before else [],
             np.linspace(t0, t1, n_near + 2)[1:-1] if t0 > 0 or t1 < 1 else
             np.linspace(0.0, 1.0, n_near + 2)[1:-1],
             np.linspace(t1, 1.0, n_after + 1, endpoint=False)[1:] if n_after else []]
    return np.concatenate([np.asarray(x, float) for x in parts])


def _influence(w: _Wrap) -> float:
    return min(WRAP_INFLUENCE, 0.5 * float(w.dims[:2].min() if w.type == "WrapCylinder"
                                           else w.dims.min()))


def _build(doc, m: _Model, axes: str, margin: str, quadrants: str) -> dict:
    to_scene = _frame(ROS_FROM_OPENSIM) if axes == "ros" else _IDENTITY
    bones, sjoints, body_to_bone = _skeleton(doc, m, to_scene)
    rest = {}
    for c in m.coordinates.values():
        if not c.locked and any(j.name == c.name for j in sjoints):
            v = min(max(c.default, c.lower), c.upper)
            if v != 0.0:
                rest[c.name] = v
    spec = _skeleton_spec(bones, sjoints, rest)
    skel = Skeleton(spec)
    q_rest = skel.rest.copy()
    bone_rest = skel.forward(q_rest)
    bidx = skel.bone_index

    def to_rest(body, local):         # body-frame point -> scene frame at rest
        t = bone_rest[bidx[body]] @ body_to_bone[body]
        return t[:3, :3] @ local + t[:3, 3]

    def wrap_frame(w, bone_tf):       # (..., 4, 4) wrap frame in the scene
        return bone_tf @ body_to_bone[w.body] @ w.transform

    postures = _postures(skel, q_rest, np.random.default_rng(0))
    bone_tfs = np.array([skel.forward(q) for q in postures])            # (N, B, 4, 4)

    muscles_doc, used_by = [], {}
    for mu in m.muscles:
        pts_local = [np.append(p.location, 1.0) for p in mu.points]
        # points in the scene at every sampled posture: (N, n_points, 3)
        world = np.stack([np.einsum("nij,j->ni", bone_tfs[:, bidx[p.body]] @
                                    body_to_bone[p.body], pl)[:, :3]
                          for p, pl in zip(mu.points, pts_local)], axis=1)
        nodes, seg_wrap = [], []
        for i, p in enumerate(mu.points):
            pos = to_rest(p.body, p.location)
            free = p.kind != "PathPoint"
            nodes.append({"position": pos, "bones": {p.body: 1.0}, "dynamic": free,
                          "comment": f"{p.name}" + (f" ({p.kind})" if free else "")})
            if i == len(mu.points) - 1:
                break
            wrapping, near = [], np.zeros(CHORD_SAMPLES, bool)
            for wname, first, last in mu.wraps:
                if not first <= i < last:
                    continue
                w = m.wraps[wname]
                inv = invert(wrap_frame(w, bone_tfs[:, bidx[w.body]]))
                d = _wrap_clearance(world[:, i], world[:, i + 1], inv, w)
                if d.min() < WRAP_REACH:
                    wrapping.append(w)
                    near |= (d < _radius(w)).any(axis=0)
            if not wrapping:
                continue
            q = mu.points[i + 1]
            a, b = pos, to_rest(q.body, q.location)
            ts = _node_parameters(near, float(np.linalg.norm(b - a)),
                                  min(_radius(w) for w in wrapping))
            string = _taut_string(a, b, [(wrap_frame(w, bone_rest[bidx[w.body]]), w)
                                         for w in wrapping])
            for t, x in zip(ts, _along(string, ts)):
                weights = {p.body: 1.0} if p.body == q.body else {p.body: 1.0 - t, q.body: t}
                nodes.append({"position": x, "bones": weights, "dynamic": True,
                              "comment": f"wraps {', '.join(w.name for w in wrapping)}"})
            for w in wrapping:
                used_by.setdefault(w.name, [])
                if mu.name not in used_by[w.name]:
                    used_by[w.name].append(mu.name)
        muscles_doc.append(_muscle_doc(mu, nodes))
    fields_doc = []
    for wname, w in m.wraps.items():
        if wname not in used_by:
            continue
        if quadrants == "side" and w.type == "WrapCylinder" and w.quadrant.endswith("z"):
            # the capsule's distance does not depend on z: no side along the axis
            raise doc.error(f"WrapCylinder '{w.name}': quadrant {w.quadrant} runs along the "
                            "cylinder's axis, which a one-sided field cannot cut (sides "
                            "+x, -x, +y, -y); import with --quadrants start", w.element)
        fields_doc.append(_field_doc(w, wrap_frame(w, bone_rest[bidx[w.body]]), used_by[wname],
                                     margin, quadrants))
    skeleton = {"bones": bones, "joints": [_joint_doc(j) for j in sjoints]}
    if rest:
        skeleton["rest"] = {k: float(v) for k, v in rest.items()}
    return {"frame_id": "world", "skeleton": skeleton,
            "muscles": muscles_doc, "fields": fields_doc}


def _round(x, digits=7):
    return [round(float(v), digits) + 0.0 for v in np.asarray(x).ravel()]


def _joint_doc(j: _SceneJoint) -> dict:
    d = {"name": j.name, "type": j.type, "parent": j.parent, "child": j.child,
         "origin": {"xyz": _round(j.origin[:3, 3]), "rpy": _round(_rpy(j.origin[:3, :3]), 9)}}
    if j.type != "fixed":
        d["axis"] = _round(j.axis, 9)
    if j.mimic is not None:
        d["mimic"] = {"joint": j.mimic, "multiplier": float(j.multiplier), "offset": 0.0}
    elif j.type != "fixed" and (math.isfinite(j.lower) or math.isfinite(j.upper)):
        d["limit"] = {k: float(v) for k, v in (("lower", j.lower), ("upper", j.upper))
                      if math.isfinite(v)}
    return d


def _muscle_doc(mu: _Muscle, nodes: list[dict]) -> dict:
    pos = np.array([n["position"] for n in nodes])
    seg = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    total = float(seg.sum())
    # tendon: the ends of the line, half the tendon slack length each (OpenSim does not
    # say how the tendon splits); at least one belly segment stays
    mid = np.cumsum(seg) - 0.5 * seg
    half = 0.5 * (mu.tendon_slack or 0.0)
    tendon = (mid < half) | (mid > total - half)
    if tendon.all():
        tendon[int(np.argmin(np.abs(mid - 0.5 * total)))] = False
    mean_belly = float(seg[~tendon].mean())
    mean_tendon = float(seg[tendon].mean()) if tendon.any() else mean_belly
    belly_ea = BELLY_SPRING * mean_belly
    tendon_ea = TENDON_RATIO * BELLY_SPRING * mean_tendon
    if mu.max_force and mu.max_force > 0:
        belly_r = math.sqrt(mu.max_force / SPECIFIC_TENSION / math.pi)
    else:
        belly_r = DEFAULT_BELLY_RADIUS
    tendon_r = float(np.clip(0.25 * belly_r, *TENDON_RADIUS_RANGE))
    out_nodes = []
    for n in nodes:
        d = {"position": _round(n["position"])}
        if len(n["bones"]) == 1:
            d["bone"] = next(iter(n["bones"]))
        else:
            d["bones"] = {b: round(float(w), 4) for b, w in n["bones"].items()}
        d["dynamic"] = bool(n["dynamic"])
        out_nodes.append(d)
    return {"name": mu.name,
            "belly": {"stiffness": round(belly_ea, 4), "damping": 0.01},
            "tendon": {"stiffness": round(tendon_ea, 3), "damping": 0.05},
            "pretension": 1.0,
            "mesh": {"profile": "fusiform", "belly_radius": round(belly_r, 5),
                     "tendon_radius": round(tendon_r, 5), "rings": MESH_RINGS,
                     "sides": MESH_SIDES},
            "nodes": out_nodes,
            "segments": [{"tendon": bool(t)} for t in tendon],
            "_comments": [n["comment"] for n in nodes],
            "_source": {"max_isometric_force": mu.max_force, "tendon_slack_length":
                        mu.tendon_slack, "length_at_rest": total}}


def _field_doc(w: _Wrap, frame: np.ndarray, muscles: list[str], margin: str,
               quadrants: str) -> dict:
    h = _influence(w)
    d = {"name": w.name, "effect": "repel", "bone": w.body, "centre": _round(frame[:3, 3]),
         "rpy": _round(_rpy(frame[:3, :3]), 9)}
    # the OpenSim dimensions as they are; with margin "surface" the core puts the
    # influence band inside them (wrap: surface), with "outside" outside (wrap: band)
    if w.type == "WrapCylinder":
        d.update(shape="capsule", radius=round(float(w.dims[0]), 7),
                 half_length=round(_capsule_half_length(w), 7))
    else:
        d.update(shape="ellipsoid", radii=_round(w.dims))
    d.update(strength=WRAP_STRENGTH, influence=round(h, 6), muscles=list(muscles),
             wrap="surface" if margin == "surface" else "band")
    if quadrants == "side" and w.quadrant != "all":      # OpenSim's "x" is "+x"
        d["side"] = w.quadrant if w.quadrant[0] in "+-" else "+" + w.quadrant
    d["_comment"] = (f"{w.type} '{w.name}' on {w.body}, " + (
        f"r {w.dims[0] * 1e3:.3g} mm, length {w.dims[2] * 1e3:.3g} mm" if w.type == "WrapCylinder"
        else f"radii {', '.join(f'{x * 1e3:.3g}' for x in w.dims)} mm") +
        f", quadrant {w.quadrant}")
    return d


# ----------------------------------------------------------------------------
# Public API
# ----------------------------------------------------------------------------
def import_osim_text(text, source: str | None = None, *, approximate: bool = False,
                     axes: str = "ros", margin: str = "surface",
                     quadrants: str = "start") -> dict:
    """The scene document (a mapping) of an OpenSim model given as XML text.

    ``approximate``: turn conditional and moving path points into dynamic nodes, leave out
    tori and ignore constraints, instead of refusing them. ``axes``: ``"ros"`` (scene z up,
    the default) or ``"opensim"`` (ground coordinates). ``margin``: ``"surface"`` (the
    outer edge of a wrap field's influence band on the OpenSim surface, the default) or
    ``"outside"`` (the field surface on it, the line riding a band width above).
    ``quadrants``: ``"start"`` (a wrap object's quadrant decides the side the dynamic
    nodes start on, the field acts on every side; the default) or ``"side"`` (also a
    one-sided field, ``side:``, acting on the quadrant's half only; doc/osim.md has the
    measured trade-off).
    The mapping holds keys starting with ``_`` (comments and source figures) that
    :func:`scene_yaml` writes as comments; :func:`scene_document` drops them.
    Raises :class:`OsimError`.
    """
    if axes not in ("ros", "opensim"):
        raise ValueError(f"axes must be 'ros' or 'opensim', found {axes!r}")
    if margin not in ("surface", "outside"):
        raise ValueError(f"margin must be 'surface' or 'outside', found {margin!r}")
    if quadrants not in ("start", "side"):
        raise ValueError(f"quadrants must be 'start' or 'side', found {quadrants!r}")
    doc = _Document(text, source)
    model = _read(doc, approximate)
    scene = _build(doc, model, axes, margin, quadrants)
    scene["_header"] = {"model": model.name, "source": os.path.basename(source or "") or None,
                        "credits": model.credits, "approximations": model.approximations,
                        "axes": axes, "margin": margin, "quadrants": quadrants}
    return scene


def import_osim(path, **options) -> dict:
    """:func:`import_osim_text` of the file at ``path`` (options as there)."""
    path = os.fspath(path)
    with open(path, "rb") as f:
        data = f.read()
    return import_osim_text(data, source=path, **options)


def scene_document(scene: dict) -> dict:
    """The scene mapping without the importer's ``_`` keys (what ``load_scene_text`` reads)."""
    if isinstance(scene, dict):
        return {k: scene_document(v) for k, v in scene.items() if not str(k).startswith("_")}
    if isinstance(scene, list):
        return [scene_document(v) for v in scene]
    return scene


class _Flow(list):
    pass


class _FlowMap(dict):
    pass


class _Dumper(yaml.SafeDumper):
    pass


_Dumper.add_representer(_Flow, lambda d, v: d.represent_sequence(
    "tag:yaml.org,2002:seq", v, flow_style=True))
_Dumper.add_representer(_FlowMap, lambda d, v: d.represent_mapping(
    "tag:yaml.org,2002:map", v.items(), flow_style=True))


def _flowed(value, top: bool = False):
    """Number lists and small mappings in flow style, so a node is one line."""
    if isinstance(value, dict):
        inner = {k: _flowed(v) for k, v in value.items()}
        if all(not isinstance(v, (dict, list)) or isinstance(v, (_Flow, _FlowMap))
               for v in inner.values()) and len(value) <= 6 and not top:
            return _FlowMap(inner)
        return inner
    if isinstance(value, list):
        if all(isinstance(v, (int, float)) for v in value):
            return _Flow(value)
        return [_flowed(v) for v in value]
    return value


def _dump(value, indent: str = "") -> str:
    text = yaml.dump(_flowed(value, top=isinstance(value, dict)), Dumper=_Dumper,
                     sort_keys=False, width=100, default_flow_style=False)
    return "".join(indent + line + "\n" for line in text.splitlines())


def _inline(value) -> str:
    """One value as flow-style YAML on one line."""
    return yaml.dump(value, Dumper=_Dumper, default_flow_style=True, width=1 << 16,
                     sort_keys=False).strip().removesuffix("...").strip()


def scene_yaml(scene: dict) -> str:
    """The scene as commented YAML text: a header naming the model, the constants used and
    every approximation; one line per node with the path point it comes from."""
    h = scene.get("_header", {})
    lines = [f"# Scene imported from the OpenSim model '{h.get('model')}'"
             + (f" ({h['source']})" if h.get("source") else "") + " by muscle-ros import-osim.",
             "# Format: doc/scene_format.md; what the importer does: doc/osim.md.",
             "# Frame: " + ("ROS (x forward, y left, z up) = (x, -z, y) of OpenSim ground"
                            if h.get("axes") == "ros" else "OpenSim ground (y up)") +
             "; positions at the coordinates' default values.",
             "# Path points are nodes bound to their bodies (dynamic: false); dynamic nodes lie "
             "only on spans that can wrap.",
             f"# Mesh belly radius = sqrt(max_isometric_force / sigma / pi), sigma = "
             f"{SPECIFIC_TENSION / 1e4:g} N/cm^2 (Arnold et al. 2010).",
             "# Wrap fields: " + ("the OpenSim surfaces (wrap: surface, the influence band "
                                  "inside them)" if h.get("margin") == "surface" else
                                  "the influence band outside the OpenSim surfaces (wrap: "
                                  "band)") + "."]
    if h.get("credits"):
        lines += textwrap.wrap(" ".join(h["credits"].split()), 92, initial_indent="# Credits: ",
                               subsequent_indent="#   ")
    for a in h.get("approximations") or []:
        lines.append(f"# APPROXIMATED: {a}")
    out = "\n".join(lines) + "\n\n"
    doc = scene_document(scene)
    out += f"frame_id: {_inline(doc['frame_id'])}\n"
    out += "\nskeleton:\n" + _dump(doc["skeleton"], "  ")
    out += "\nmuscles:\n"
    for m_full, m in zip(scene["muscles"], doc["muscles"]):
        src = m_full.get("_source", {})
        out += (f"  # {m['name']}: {len(m['nodes'])} nodes "
                f"({sum(n['dynamic'] for n in m['nodes'])} dynamic), "
                f"{src.get('length_at_rest', 0.0):.4f} m at rest; max isometric force "
                f"{src.get('max_isometric_force')} N, tendon slack length "
                f"{src.get('tendon_slack_length')} m\n")
        out += f"  - name: {_inline(m['name'])}\n"
        for k, v in m.items():
            if k not in ("name", "nodes", "segments"):
                out += f"    {k}: {_inline(v)}\n"
        out += "    nodes:\n"
        for node, comment in zip(m["nodes"], m_full["_comments"]):
            out += f"      - {_inline(node)}   # {comment}\n"
        out += "    segments:\n"
        for s in m["segments"]:
            out += f"      - {_inline(s)}\n"
    out += "\nfields:" + (" []\n" if not doc["fields"] else "\n")
    for f_full, f in zip(scene["fields"], doc["fields"]):
        out += f"  # {f_full.get('_comment', '')}\n" + _dump([f], "  ")
    return out


def write_scene(model_path, out_path, **options) -> dict:
    """Import ``model_path`` and write the scene YAML to ``out_path``; returns the scene.

    The text is read back with the scene reader first, so a model whose values the scene
    cannot hold (a coordinate beyond 1000 m, ...) raises that reader's ``SceneError``
    and writes nothing."""
    from .scene_file import load_scene_text
    scene = import_osim(model_path, **options)
    text = scene_yaml(scene)
    load_scene_text(text, os.path.dirname(os.path.abspath(out_path)), source=str(out_path))
    with open(out_path, "w", encoding="utf-8") as f:
        f.write(text)
    return scene


# ----------------------------------------------------------------------------
# Command line (muscle-ros import-osim)
# ----------------------------------------------------------------------------
def add_arguments(p) -> None:
    """The ``muscle-ros import-osim`` arguments."""
    p.description = ("Convert an OpenSim 4 model into a scene YAML: bodies become bones, "
                     "joints become joints named after the OpenSim coordinates, path points "
                     "become nodes bound to their bodies, wrap objects become fields "
                     "(doc/osim.md). Check the result with `muscle-ros check SCENE`.")
    p.add_argument("model", help="the .osim file")
    p.add_argument("--out", required=True, help="the scene YAML to write")
    p.add_argument("--approximate", action="store_true",
                   help="make conditional and moving path points dynamic nodes, leave out "
                        "tori and ignore constraints, instead of refusing the model")
    p.add_argument("--axes", choices=("ros", "opensim"), default="ros",
                   help="scene frame: ros (z up, default) or opensim (ground, y up)")
    p.add_argument("--margin", choices=("surface", "outside"), default="surface",
                   help="wrap fields: the OpenSim surface as a surface wrap, its influence "
                        "band inside (default), or the band outside it")
    p.add_argument("--quadrants", choices=("start", "side"), default="start",
                   help="a wrap quadrant: the side the dynamic nodes start on (default), or "
                        "also a one-sided field")


def import_osim_main(args) -> int:
    """``muscle-ros import-osim``: 0 when the scene was written, 1 on a refused model."""
    import sys
    try:
        scene = write_scene(args.model, args.out, approximate=args.approximate,
                            axes=args.axes, margin=args.margin, quadrants=args.quadrants)
    except (OsimError, OSError) as exc:
        print(f"muscle-ros import-osim: {exc}", file=sys.stderr)
        return 1
    except SceneError as exc:
        print(f"muscle-ros import-osim: the imported scene cannot be used:\n{exc}",
              file=sys.stderr)
        return 1
    n_dyn = sum(n["dynamic"] for m in scene["muscles"] for n in m["nodes"])
    print(f"wrote {args.out}: {len(scene['skeleton']['bones'])} bones, "
          f"{len(scene['skeleton']['joints'])} joints, {len(scene['muscles'])} muscles "
          f"({n_dyn} dynamic nodes), {len(scene['fields'])} fields")
    for a in scene["_header"]["approximations"]:
        print(f"  approximated: {a}")
    return 0
