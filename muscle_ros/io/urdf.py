"""URDF robot description -> :class:`~muscle_ros.model.spec.SkeletonSpec`.

A scene's ``skeleton`` may be a URDF (``urdf:`` text or ``urdf_file:``) instead of
``bones``/``joints``. This module reads the kinematic tree of a ROS URDF document
(https://wiki.ros.org/urdf/XML): every ``<link>`` becomes a bone (in document order),
every ``<joint>`` of type revolute, continuous, prismatic or fixed becomes a
:class:`~muscle_ros.model.spec.JointSpec` with its ``<origin>``, ``<axis>``,
``<limit>`` and ``<mimic>``. Everything else (visual, collision, inertial,
transmission, gazebo, material, ...) is ignored, and meshes are never opened.

We parse with the standard library's xml.etree.ElementTree (fed by expat directly,
for line numbers) rather than yourdfpy, because yourdfpy pulls in trimesh[easy] with
embree, manifold3d, networkx and more, and loads meshes we do not need.

Every problem raises :class:`UrdfError` with the file and line, the element, the
attribute, what was expected and what was found, e.g.
``arm.urdf:12: joint 'elbow': <axis xyz='1 0'> expected 3 numbers, found 2``.
The first problem found is reported. A document with a ``<!DOCTYPE>`` (and so any
``<!ENTITY>`` declaration) is rejected before anything is expanded, so entity
tricks (billion laughs, external entities) cannot run; URDF does not use them.
"""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np

from ..model.errors import suggest
from ..model.spec import JOINT_TYPES, JointSpec, SkeletonSpec
from .xml_document import parse_document

__all__ = ["UrdfError", "skeleton_from_urdf"]

#: Largest coordinate (m) of a joint origin, and largest rpy angle (rad).
MAX_COORDINATE = 1.0e3
MAX_ANGLE = 1.0e3
#: Smallest length of an axis before normalisation.
MIN_AXIS_NORM = 1.0e-9

#: URDF joint types that exist but have more than one degree of freedom.
UNSUPPORTED_JOINT_TYPES = ("floating", "planar")

# A decimal number as URDF writes them; stricter than float() (no 'nan', 'inf', '1_0').
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\Z")


class UrdfError(ValueError):
    """A URDF document that cannot be used as a skeleton.

    ``str(err)`` is the full message with its location; the parts are also kept:
    ``detail`` (the message without location), ``line`` and ``column`` (1-based,
    or None) and ``source`` (the file name given to :func:`skeleton_from_urdf`, or None).
    """

    def __init__(self, detail: str, line: int | None = None, column: int | None = None,
                 source: str | None = None):
        self.detail = detail
        self.line = line
        self.column = column
        self.source = source
        super().__init__(_locate(detail, line, column, source))


def _locate(detail, line, column, source) -> str:
    """Prefix ``detail`` with ``file:line:column:`` (or ``line L, column C:``)."""
    if source and line:
        return f"{source}:{line}{f':{column}' if column else ''}: {detail}"
    if line:
        return f"line {line}{f', column {column}' if column else ''}: {detail}"
    if source:
        return f"{source}: {detail}"
    return detail


class _Document:
    """A parsed URDF tree with the line of every element, for located errors."""

    def __init__(self, text: str | bytes, source: str | None):
        self.source = source
        self.lines: dict[ET.Element, int] = {}
        self.link_set: set[str] = set()
        self.root = self._parse(text)

    # -- errors -------------------------------------------------------------
    def error(self, detail: str, element: ET.Element | None = None,
              line: int | None = None, column: int | None = None) -> UrdfError:
        """Build (not raise) an error located at ``element`` or at ``line``."""
        if element is not None and line is None:
            line = self.lines.get(element)
        return UrdfError(detail, line, column, self.source)

    # -- XML ----------------------------------------------------------------
    def _parse(self, text) -> ET.Element:
        """Parse with expat into an ElementTree, recording lines, refusing DOCTYPE."""
        if isinstance(text, (bytes, bytearray)):
            empty = not bytes(text).strip()
        elif isinstance(text, str):
            empty = not text.strip()
        else:
            raise UrdfError(f"expected URDF text (str), found {type(text).__name__}",
                            source=self.source)
        if empty:
            raise UrdfError("empty document; expected a <robot> element", source=self.source)
        return parse_document(
            text, self.lines,
            lambda detail, line, column: self.error(detail, line=line, column=column),
            "a URDF needs no DTD, and entity declarations (<!ENTITY>) are not expanded; "
            "remove the DOCTYPE")

    # -- element helpers ----------------------------------------------------
    def single(self, element: ET.Element, tag: str, what: str) -> ET.Element | None:
        """The one ``<tag>`` child of ``element``, None if absent; two are an error."""
        found = element.findall(tag)
        if len(found) > 1:
            lines = ", ".join(str(self.lines.get(e)) for e in found)
            raise self.error(f"{what}: more than one <{tag}> element (lines {lines}); "
                             "expected at most one", found[1])
        return found[0] if found else None

    def name(self, element: ET.Element, what: str) -> str:
        """The required, non-empty ``name`` attribute of ``element``."""
        name = element.get("name")
        if name is None:
            raise self.error(f"{what}: missing attribute 'name'", element)
        if not name.strip():
            raise self.error(f"{what}: attribute 'name' is empty", element)
        return name

    def number(self, element: ET.Element, attr: str, what: str, default: float) -> float:
        """A finite number attribute, ``default`` if absent."""
        raw = element.get(attr)
        if raw is None:
            return default
        if not _NUMBER.match(raw.strip()):
            raise self.error(f"{what}: <{element.tag} {attr}={_quote(raw)}> expected a number, "
                             f"found {_quote(raw)}{_xacro_hint(raw)}", element)
        value = float(raw)
        if not math.isfinite(value):
            raise self.error(f"{what}: <{element.tag} {attr}={_quote(raw)}> expected a finite "
                             "number, found one beyond the range of a double", element)
        return value

    def numbers(self, element: ET.Element, attr: str, what: str, n: int,
                default, bound: float = math.inf, unit: str = "") -> np.ndarray:
        """A list of ``n`` space-separated finite numbers within ``±bound``, ``default``
        if absent."""
        raw = element.get(attr)
        if raw is None:
            return np.array(default, dtype=float)
        parts = raw.split()
        where = f"{what}: <{element.tag} {attr}={_quote(raw)}>"
        for p in parts:
            if not _NUMBER.match(p):
                raise self.error(f"{where} expected {n} numbers, found {_quote(p)}, which is "
                                 f"not a number{_xacro_hint(raw)}", element)
        if len(parts) != n:
            raise self.error(f"{where} expected {n} numbers, found {len(parts)}", element)
        values = np.array([float(p) for p in parts], dtype=float)
        if not np.isfinite(values).all():
            raise self.error(f"{where} expected finite numbers, found one beyond the range of "
                             "a double", element)
        if np.abs(values).max() > bound:
            raise self.error(f"{where} expected numbers within ±{bound:g}{unit}", element)
        return values


def _quote(value: str) -> str:
    text = value if len(value) <= 40 else value[:37] + "..."
    return f'"{text}"' if "'" in text else f"'{text}'"


def _xacro_hint(value: str) -> str:
    if "${" in value or "$(" in value:
        return "; this looks like an unexpanded xacro expression: run xacro on the file first"
    return ""


def _read_links(doc: _Document, robot: ET.Element, rname: str) -> list[str]:
    """Link names in document order; each named once."""
    links: list[str] = []
    first_line: dict[str, int | None] = {}
    for i, el in enumerate(robot.findall("link")):
        name = doc.name(el, f"<link> #{i + 1}")
        if name in first_line:
            raise doc.error(f"duplicate link '{name}' (first defined at line "
                            f"{first_line[name]}); link names must be unique", el)
        first_line[name] = doc.lines.get(el)
        links.append(name)
    if not links:
        raise doc.error(f"<robot name='{rname}'> has no <link> elements; a skeleton needs "
                        "at least one", robot)
    return links


def _link_ref(doc: _Document, joint: ET.Element, tag: str, what: str, links) -> str:
    """The link named by the joint's ``<parent link>`` or ``<child link>``."""
    el = doc.single(joint, tag, what)
    if el is None:
        raise doc.error(f"{what}: missing <{tag} link='...'> element", joint)
    link = el.get("link")
    if link is None:
        raise doc.error(f"{what}: <{tag}> missing attribute 'link'", el)
    if link not in doc.link_set:
        raise doc.error(f"{what}: <{tag} link={_quote(link)}> names an unknown link"
                        f"{suggest(link, links)}", el)
    return link


def _read_joint(doc: _Document, el: ET.Element, index: int, links) -> JointSpec:
    """One ``<joint>`` element as a JointSpec (axis normalised, limits per joint type)."""
    name = doc.name(el, f"<joint> #{index + 1}")
    what = f"joint '{name}'"
    jtype = el.get("type")
    supported = ", ".join(JOINT_TYPES)
    if jtype is None:
        raise doc.error(f"{what}: missing attribute 'type' (expected one of: {supported})", el)
    if jtype in UNSUPPORTED_JOINT_TYPES:
        raise doc.error(f"{what}: joint type '{jtype}' is not supported (supported: "
                        f"{supported}); model it as a chain of one-axis joints", el)
    if jtype not in JOINT_TYPES:
        raise doc.error(f"{what}: unknown joint type '{jtype}'"
                        f"{suggest(jtype, JOINT_TYPES + UNSUPPORTED_JOINT_TYPES)} "
                        f"(expected one of: {supported})", el)
    parent = _link_ref(doc, el, "parent", what, links)
    child = _link_ref(doc, el, "child", what, links)
    if parent == child:
        raise doc.error(f"{what}: link '{parent}' is both its parent and its child", el)

    xyz, rpy = np.zeros(3), np.zeros(3)
    origin = doc.single(el, "origin", what)
    if origin is not None:
        xyz = doc.numbers(origin, "xyz", what, 3, (0.0, 0.0, 0.0), MAX_COORDINATE, " m")
        rpy = doc.numbers(origin, "rpy", what, 3, (0.0, 0.0, 0.0), MAX_ANGLE, " rad")

    axis = np.array([1.0, 0.0, 0.0])
    if jtype != "fixed":  # URDF: a fixed joint has no axis (any <axis> is ignored)
        axis_el = doc.single(el, "axis", what)
        if axis_el is not None:
            axis = doc.numbers(axis_el, "xyz", what, 3, (1.0, 0.0, 0.0))
            norm = math.hypot(*axis)
            if not norm >= MIN_AXIS_NORM:
                raise doc.error(f"{what}: <axis xyz={_quote(axis_el.get('xyz', ''))}> is a zero "
                                f"vector (length {norm:g} < {MIN_AXIS_NORM:g}); expected a "
                                "non-zero direction", axis_el)
            axis = axis / norm

    lower, upper = -math.inf, math.inf
    if jtype in ("revolute", "prismatic"):
        limit = doc.single(el, "limit", what)
        if limit is None:
            hint = ("; use type 'continuous' for a revolute joint without limits"
                    if jtype == "revolute" else "")
            raise doc.error(f"{what}: a {jtype} joint needs a <limit lower='...' upper='...'> "
                            f"element (URDF requires one){hint}", el)
        lower = doc.number(limit, "lower", what, 0.0)
        upper = doc.number(limit, "upper", what, 0.0)
        if lower > upper:
            raise doc.error(f"{what}: <limit lower='{limit.get('lower', '0')}' "
                            f"upper='{limit.get('upper', '0')}'> expected lower <= upper", limit)

    mimic, multiplier, offset = None, 1.0, 0.0
    mimic_el = doc.single(el, "mimic", what)
    if mimic_el is not None:
        mimic = mimic_el.get("joint")
        if mimic is None or not mimic.strip():
            raise doc.error(f"{what}: <mimic> missing attribute 'joint'", mimic_el)
        multiplier = doc.number(mimic_el, "multiplier", what, 1.0)
        offset = doc.number(mimic_el, "offset", what, 0.0)
    return JointSpec(name, jtype, parent, child, xyz, rpy, axis, lower, upper,
                     mimic, multiplier, offset)


def _check_tree(doc: _Document, joints: list[JointSpec], elements, links: list[str],
                robot: ET.Element, rname: str) -> None:
    """Each link the child of at most one joint, no cycle, exactly one root link."""
    parent_joint: dict[str, int] = {}          # link -> index of the joint it is child of
    for i, j in enumerate(joints):
        if j.child in parent_joint:
            k = parent_joint[j.child]
            raise doc.error(f"joint '{j.name}': link '{j.child}' is already the child of joint "
                            f"'{joints[k].name}' (line {doc.lines.get(elements[k])}); a link "
                            "can have only one parent joint", elements[i])
        parent_joint[j.child] = i
    done: set[str] = set()                      # links known to lead to a root
    for start in links:
        path: list[str] = []                    # links walked from start towards the root
        on_path: set[str] = set()
        cur = start
        while cur in parent_joint and cur not in done:
            if cur in on_path:
                _raise_cycle(doc, joints, elements, parent_joint, path[path.index(cur):])
            path.append(cur)
            on_path.add(cur)
            cur = joints[parent_joint[cur]].parent
        done.update(path)
    roots = [b for b in links if b not in parent_joint]
    if len(roots) != 1:  # zero roots would have been a cycle above
        shown = ", ".join(f"'{b}'" for b in roots[:6]) + (", ..." if len(roots) > 6 else "")
        raise doc.error(f"<robot name='{rname}'> has {len(roots)} root links ({shown}); "
                        "expected exactly one: every other link must be the child of a joint "
                        "(is a joint missing?)", robot)


def _raise_cycle(doc, joints, elements, parent_joint, loop: list[str]):
    """Report the links of ``loop`` (child -> parent order) as a cycle of joints."""
    # joint indices around the loop in parent -> child order, starting at the first written
    cycle = [parent_joint[b] for b in reversed(loop)]
    start = cycle.index(min(cycle))
    cycle = cycle[start:] + cycle[:start]
    steps = f"'{joints[cycle[0]].parent}'" + "".join(
        f" -({joints[k].name})-> '{joints[k].child}'" for k in cycle)
    names = ", ".join(f"'{joints[k].name}'" for k in cycle)
    raise doc.error(f"joints {names} form a cycle: {steps}; a URDF must be a tree",
                    elements[cycle[0]])


def _check_mimics(doc: _Document, joints: list[JointSpec], elements) -> None:
    """Every ``<mimic joint>`` names another joint of the document."""
    names = {j.name for j in joints}
    for j, el in zip(joints, elements):
        if j.mimic is None:
            continue
        mel = el.find("mimic")
        if j.mimic == j.name:
            raise doc.error(f"joint '{j.name}': <mimic joint='{j.mimic}'> a joint cannot mimic "
                            "itself", mel)
        if j.mimic not in names:
            raise doc.error(f"joint '{j.name}': <mimic joint={_quote(j.mimic)}> names an unknown "
                            f"joint{suggest(j.mimic, [k.name for k in joints])}", mel)


def skeleton_from_urdf(text: str, source: str | None = None) -> SkeletonSpec:
    """Read a URDF document into a :class:`SkeletonSpec`.

    ``text`` is the XML text; ``source`` (e.g. the file name) prefixes error
    messages and becomes ``SkeletonSpec.source`` (``"urdf"`` if not given).
    Bones are the links in document order, joints the joints in document order;
    ``rest`` is empty (URDF has no rest posture). Axes are unit vectors; revolute
    and prismatic limits default to 0 as URDF says, continuous and fixed joints
    have (-inf, inf). Raises :class:`UrdfError` on the first problem found.
    """
    doc = _Document(text, source)
    robot = doc.root
    if robot.tag != "robot":
        raise doc.error(f"expected a <robot> root element, found <{robot.tag}>", robot)
    rname = doc.name(robot, "<robot>")
    for el in robot.iter():
        if isinstance(el.tag, str) and el.tag.startswith("xacro:"):
            raise doc.error(f"<{el.tag}> is a xacro macro element: this is an unexpanded xacro "
                            "file; run `xacro file.urdf.xacro > file.urdf` first", el)
    links = _read_links(doc, robot, rname)
    doc.link_set = set(links)
    elements = robot.findall("joint")  # direct children only: <transmission> has <joint> too
    joints: list[JointSpec] = []
    first_line: dict[str, int | None] = {}
    for i, el in enumerate(elements):
        joint = _read_joint(doc, el, i, links)
        if joint.name in first_line:
            raise doc.error(f"duplicate joint '{joint.name}' (first defined at line "
                            f"{first_line[joint.name]}); joint names must be unique", el)
        first_line[joint.name] = doc.lines.get(el)
        joints.append(joint)
    _check_mimics(doc, joints, elements)
    _check_tree(doc, joints, elements, links, robot, rname)
    return SkeletonSpec(bones=links, joints=joints, rest={}, source=source or "urdf")
