"""The scene file: YAML document -> validated :class:`~muscle_ros.model.spec.SceneSpec`.

This is the adapter between scene documents and the core: it parses the YAML,
validates it, reads the files the document references (a URDF skeleton through
:mod:`.urdf`, muscle mesh files through :mod:`.mesh_files`) and returns plain
spec dataclasses with every array loaded, so that the core never opens a file.

Every problem is reported with its path in the document (``muscles[2].nodes[0].bone``),
what was expected and what was found; misspelt names get a close-match
suggestion; unknown keys are errors. All problems of a document are collected
and raised together as one :class:`SceneError`. The format is documented in
``doc/scene_format.md``.
"""
from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import yaml

from ..model.errors import Problem, SceneError, suggest
from ..model.spec import (FIELD_EFFECTS, FIELD_SHAPES, FIELD_SIDES, FIELD_WRAPS, JOINT_TYPES,
                          MESH_BINDINGS, MESH_ELONGATIONS, MESH_PROFILES, SOLVER_MODES,
                          FieldSpec, JointSpec, MeshSpec, MuscleSpec, NodeSpec, SceneSpec,
                          SegmentSpec, SkeletonSpec, SolverSpec, field_option_problems)
from .mesh_files import FORMATS as MESH_FORMATS
from .mesh_files import MeshFileError, load_mesh
from .urdf import UrdfError, skeleton_from_urdf

__all__ = ["load_scene_file", "load_scene_text", "read_scene"]

# ----------------------------------------------------------------------------
# Limits (doc/scene_format.md, "Limits")
# ----------------------------------------------------------------------------
#: Deepest nesting of lists and mappings in a document (the format needs 6).
MAX_DEPTH = 32
#: Most values that aliases may add to a document when expanded, all aliases together.
MAX_ALIAS_VALUES = 100_000
#: Largest coordinate (m) of a position, joint origin, field centre or mesh vertex.
MAX_COORDINATE = 1.0e3
#: Largest angle (rad) of an rpy orientation.
MAX_ANGLE = 1.0e3
#: Largest material stiffness EA (N) of a segment (a tendon's is about 1e5 N).
MAX_STIFFNESS = 1.0e9
#: Largest pretension (in units of the belly EA).
MAX_PRETENSION = 1.0e3
#: Largest drag (N s/m) on a dynamic node's velocity.
MAX_DRAG = 1.0e6
#: Largest component (m/s^2) of gravity.
MAX_GRAVITY = 1.0e3
#: Smallest length of an axis before normalisation.
MIN_AXIS_NORM = 1.0e-9
#: The dynamic mode's internal time step (s).
TIME_STEP_RANGE = (1.0e-5, 0.1)
#: Largest rings x sides of one generated muscle mesh.
MAX_MESH_VERTICES = 1 << 18
#: Longest text of a found value, key or name in a message.
SHOWN = 60


def render(value, limit: int = SHOWN) -> str:
    """``repr(value)`` cut to ``limit`` characters, built in O(limit) work whatever the
    value: at most ``limit`` characters of a string, a few levels of nested lists and
    mappings (aliases can make a small document hold a huge value), the digit count of
    a huge integer."""
    parts: list[str] = []
    used = 0

    def emit(text: str) -> bool:
        nonlocal used
        parts.append(text)
        used += len(text)
        return used > limit

    def walk(v, depth: int) -> bool:
        if isinstance(v, (dict, list)):
            if depth >= 4:
                return emit("...")
            opening, closing = ("{", "}") if isinstance(v, dict) else ("[", "]")
            if emit(opening):
                return True
            items = iter(v.items()) if isinstance(v, dict) else iter(v)
            for i, item in enumerate(items):
                if i and emit(", "):
                    return True
                if isinstance(v, dict):
                    if walk(item[0], depth + 1) or emit(": ") or walk(item[1], depth + 1):
                        return True
                elif walk(item, depth + 1):
                    return True
            return emit(closing)
        if isinstance(v, str):
            return emit(repr(v[:limit + 1])[:limit + 2])
        if isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > 256:
            return emit(f"<an integer of {len(str(abs(v))) if v.bit_length() < 14000 else 'over 4000'}"
                        " digits>")
        try:
            text = repr(v)
        except Exception:                      # noqa: BLE001 -- a value that cannot show itself
            text = f"<{type(v).__name__}>"
        return emit(text[:limit + 1])

    walk(value, 0)
    text = "".join(parts)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def shown(name) -> str:
    """A key or name as it appears inside a message, cut to ``SHOWN`` characters."""
    text = name if isinstance(name, str) else render(name)
    return text if len(text) <= SHOWN else text[:SHOWN - 3] + "..."


# ----------------------------------------------------------------------------
# A reader that collects problems with their document paths
# ----------------------------------------------------------------------------
_MISSING = object()


class _Reader:
    #: Suggestions for at most this many misspelt names per document (each one
    #: compares the name with every candidate).
    SUGGESTIONS = 50

    def __init__(self):
        self.problems: list[Problem] = []
        self._suggestions = 0

    def suggest(self, name, choices) -> str:
        """A close match among ``choices``, for the first ``SUGGESTIONS`` names and
        only among at most 10,000 candidates (so that validation stays linear)."""
        if self._suggestions >= self.SUGGESTIONS or len(choices) > 10_000:
            return ""
        self._suggestions += 1
        return suggest(shown(name), choices)

    def add(self, path, message, kind):
        self.problems.append(Problem(path, message, kind))

    @staticmethod
    def found(value) -> str:
        return render(value)

    def mapping(self, value, path, allowed, required=()):
        """Check ``value`` is a mapping with only ``allowed`` keys, all ``required`` present."""
        if not isinstance(value, dict):
            self.add(path, f"expected a mapping, found {type(value).__name__} {self.found(value)}", "type")
            return None
        known = allowed if isinstance(allowed, (set, frozenset, dict)) else set(allowed)
        listed = ", ".join(map(shown, list(allowed)[:12])) + (", ..." if len(allowed) > 12 else "")
        for key in value:
            if key not in known:
                where = f"{path}.{shown(key)}" if path else shown(key)
                self.add(where, f"unknown key '{shown(key)}'{self.suggest(key, allowed)}"
                         f" (allowed: {listed})", "unknown_key")
        for key in required:
            if key not in value:
                where = f"{path}.{key}" if path else key
                self.add(where, f"missing required key '{key}'", "missing_key")
        return value

    def sequence(self, value, path, min_len=0):
        if not isinstance(value, list):
            self.add(path, f"expected a list, found {type(value).__name__} {self.found(value)}", "type")
            return None
        if len(value) < min_len:
            self.add(path, f"expected at least {min_len} entries, found {len(value)}", "length")
            return None
        return value

    def number(self, value, path, default=_MISSING, minimum=None, maximum=None,
               positive=False, integer=False):
        if value is _MISSING:
            return default
        ok_types = (int,) if integer else (int, float)
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 1e300:
            self.add(path, f"expected a finite number, found {render(value)}", "value")
            return default if default is not _MISSING else None
        if isinstance(value, bool) or not isinstance(value, ok_types):
            what = "an integer" if integer else "a number"
            hint = ""
            if isinstance(value, str) and len(value) < 100:
                try:
                    if math.isfinite(float(value)):
                        hint = (" (YAML reads this as text: write a number in exponent form "
                                "with a decimal point and a signed exponent, e.g. 1.0e+4, "
                                "or drop the quotes)")
                except ValueError:
                    pass
            self.add(path, f"expected {what}, found {type(value).__name__} "
                     f"{self.found(value)}{hint}", "type")
            return default if default is not _MISSING else None
        if not math.isfinite(value):
            self.add(path, f"expected a finite number, found {value}", "value")
            return default if default is not _MISSING else None
        if positive and value <= 0:
            self.add(path, f"expected a number > 0, found {value}", "value")
        if minimum is not None and value < minimum:
            self.add(path, f"expected a number >= {minimum}, found {value}", "value")
        if maximum is not None and value > maximum:
            self.add(path, f"expected a number <= {maximum}, found {value}", "value")
        return int(value) if integer else float(value)

    def vector(self, value, path, n=3, default=_MISSING, nonzero=False, bound=None,
               unit="m"):
        """``n`` finite numbers; with ``bound``, each within [-bound, bound]; with
        ``nonzero``, a direction: its length at least ``MIN_AXIS_NORM``."""
        if value is _MISSING:
            return None if default is _MISSING else np.array(default, dtype=float)
        if not isinstance(value, list):
            self.add(path, f"expected a list of {n} numbers, found {type(value).__name__} "
                     f"{self.found(value)}", "type")
            return None
        if len(value) != n:
            self.add(path, f"expected {n} numbers, found {len(value)}", "length")
            return None
        out = []
        for i, v in enumerate(value):
            x = self.number(v, f"{path}[{i}]")
            if x is None:
                return None
            out.append(x)
        arr = np.array(out, dtype=float)
        if nonzero and not np.any(arr):
            self.add(path, "expected a non-zero vector, found all zeros", "value")
            return None
        if bound is not None:
            for i, x in enumerate(out):
                if abs(x) > bound:
                    self.add(f"{path}[{i}]", f"expected a number within ±{bound:g} {unit}, "
                             f"found {x:g}", "value")
                    return None
        if nonzero:
            norm = math.hypot(*out)
            if not norm >= MIN_AXIS_NORM or not math.isfinite(norm):
                self.add(path, f"expected a direction of length >= {MIN_AXIS_NORM:g} (it is "
                         f"normalised), found length {norm:g}", "value")
                return None
        return arr

    def string(self, value, path, default=_MISSING, choices=None):
        if value is _MISSING:
            return None if default is _MISSING else default
        if not isinstance(value, str) or not value:
            self.add(path, f"expected a non-empty string, found {type(value).__name__} "
                     f"{self.found(value)}", "type")
            return None
        if choices is not None and value not in choices:
            self.add(path, f"unknown value '{shown(value)}'{self.suggest(value, choices)} "
                     f"(expected one of: {', '.join(choices)})", "value")
            return None
        return value

    def boolean(self, value, path, default):
        if value is _MISSING:
            return default
        if not isinstance(value, bool):
            self.add(path, f"expected true or false, found {self.found(value)}", "type")
            return default
        return value

    def reference(self, name, path, known, what):
        if name is None:
            return None
        if known is None:           # the list itself failed to load: do not pile on
            return name
        if name not in known:
            self.add(path, f"unknown {what} '{shown(name)}'{self.suggest(name, known)}",
                     "reference")
            return None
        return name


class _Names(list):
    """A list of names with a set beside it: ``in`` in O(1), order kept for messages.
    (Only ``append`` keeps the two in step; nothing else changes one.)"""

    def __init__(self, names=()):
        super().__init__(names)
        self.index = set(self)

    def append(self, name):
        super().append(name)
        self.index.add(name)

    def __contains__(self, name):
        try:
            return name in self.index
        except TypeError:                     # an unhashable value is no name
            return False


def _article(word: str) -> str:
    return ("an " if word[0] in "aeiou" else "a ") + word


def _any_none(*values) -> bool:
    return any(v is None for v in values)


def _get(d, key):
    return d.get(key, _MISSING) if isinstance(d, dict) else _MISSING


# ----------------------------------------------------------------------------
# Sections
# ----------------------------------------------------------------------------
JOINT_KEYS = ("name", "type", "parent", "child", "origin", "axis", "limit", "mimic")


def read_skeleton(r: _Reader, doc, path: str, base_dir: str) -> SkeletonSpec | None:
    sk = r.mapping(doc, path, ("bones", "joints", "rest", "urdf", "urdf_file"))
    if sk is None:
        return None
    sources = [k for k in ("bones", "urdf", "urdf_file") if k in sk]
    if len(sources) != 1:
        r.add(path, "expected exactly one of 'bones' (with 'joints'), 'urdf' or 'urdf_file', "
              f"found {sources or 'none'}", "structure")
        return None
    rest_doc = _get(sk, "rest")
    if "bones" in sk:
        spec = _read_bones_joints(r, sk, path)
    else:
        if "joints" in sk:
            r.add(f"{path}.joints", "'joints' cannot be given together with a URDF", "structure")
        try:
            if "urdf" in sk:
                text = r.string(sk["urdf"], f"{path}.urdf")
                spec = skeleton_from_urdf(text) if text else None
            else:
                name = r.string(sk["urdf_file"], f"{path}.urdf_file")
                if name is None:
                    return None
                file = name if os.path.isabs(name) else os.path.join(base_dir, name)
                if not os.path.isfile(file):
                    r.add(f"{path}.urdf_file", f"file not found: '{shown(name)}'", "file")
                    return None
                try:
                    with open(file, "rb") as fh:
                        data = fh.read()
                    text = data.decode("utf-8")
                except OSError as exc:
                    r.add(f"{path}.urdf_file", f"cannot read '{shown(name)}': {exc.strerror}",
                          "file")
                    return None
                except UnicodeDecodeError as exc:
                    r.add(f"{path}.urdf_file", f"cannot read '{shown(name)}': not UTF-8 text "
                          f"(byte {exc.start}: {exc.reason}); save the URDF as UTF-8", "file")
                    return None
                spec = skeleton_from_urdf(text, source=name)
        except UrdfError as exc:
            key = "urdf" if "urdf" in sk else "urdf_file"
            r.add(f"{path}.{key}", f"invalid URDF: {exc}", "value")
            return None
    if spec is None:
        return None
    if rest_doc is not _MISSING:
        joint_names = _Names(j.name for j in spec.joints)
        rest = r.mapping(rest_doc, f"{path}.rest", joint_names)
        if rest:
            for jname, v in rest.items():
                if jname in joint_names:
                    x = r.number(v, f"{path}.rest.{jname}", minimum=-MAX_COORDINATE,
                                 maximum=MAX_COORDINATE)
                    if x is not None:
                        spec.rest[jname] = x
    _check_tree(r, spec, path)
    return spec


def _read_bones_joints(r: _Reader, sk, path) -> SkeletonSpec | None:
    bones_doc = r.sequence(sk["bones"], f"{path}.bones", min_len=1)
    if bones_doc is None:
        return None
    bones = _Names()
    for i, b in enumerate(bones_doc):
        name = r.string(b, f"{path}.bones[{i}]")
        if name is None:
            continue
        if name in bones:
            r.add(f"{path}.bones[{i}]", f"duplicate bone name '{shown(name)}'", "duplicate")
            continue
        bones.append(name)
    joints: list[JointSpec] = []
    joints_doc = _get(sk, "joints")
    if joints_doc is _MISSING:
        joints_doc = []
    joints_doc = r.sequence(joints_doc, f"{path}.joints") or []
    names = _Names()
    for i, jd in enumerate(joints_doc):
        jp = f"{path}.joints[{i}]"
        j = r.mapping(jd, jp, JOINT_KEYS, required=("name", "type", "parent", "child"))
        if j is None:
            continue
        name = r.string(_get(j, "name"), f"{jp}.name")
        if name is not None and name in names:
            r.add(f"{jp}.name", f"duplicate joint name '{shown(name)}'", "duplicate")
        names.append(name)
        jtype = r.string(_get(j, "type"), f"{jp}.type", choices=JOINT_TYPES)
        parent = r.reference(r.string(_get(j, "parent"), f"{jp}.parent"), f"{jp}.parent", bones, "bone")
        child = r.reference(r.string(_get(j, "child"), f"{jp}.child"), f"{jp}.child", bones, "bone")
        xyz, rpy = np.zeros(3), np.zeros(3)
        origin = _get(j, "origin")
        if origin is not _MISSING:
            o = r.mapping(origin, f"{jp}.origin", ("xyz", "rpy"))
            if o is not None:
                xyz = r.vector(_get(o, "xyz"), f"{jp}.origin.xyz", default=[0, 0, 0],
                               bound=MAX_COORDINATE)
                rpy = r.vector(_get(o, "rpy"), f"{jp}.origin.rpy", default=[0, 0, 0],
                               bound=MAX_ANGLE, unit="rad")
        axis = r.vector(_get(j, "axis"), f"{jp}.axis", default=[1, 0, 0], nonzero=True)
        lower, upper = -math.inf, math.inf
        limit = _get(j, "limit")
        if limit is not _MISSING:
            lim = r.mapping(limit, f"{jp}.limit", ("lower", "upper"))
            if lim is not None:
                lower = r.number(_get(lim, "lower"), f"{jp}.limit.lower", default=-math.inf)
                upper = r.number(_get(lim, "upper"), f"{jp}.limit.upper", default=math.inf)
                if lower is not None and upper is not None and lower > upper:
                    r.add(f"{jp}.limit", f"expected lower <= upper, found {lower} > {upper}", "value")
        elif jtype in ("revolute", "prismatic"):
            pass  # URDF requires limits for these; a scene may leave them open
        mimic, mult, off = None, 1.0, 0.0
        mim = _get(j, "mimic")
        if mim is not _MISSING:
            m = r.mapping(mim, f"{jp}.mimic", ("joint", "multiplier", "offset"), required=("joint",))
            if m is not None:
                mimic = r.string(_get(m, "joint"), f"{jp}.mimic.joint")
                mult = r.number(_get(m, "multiplier"), f"{jp}.mimic.multiplier", default=1.0)
                off = r.number(_get(m, "offset"), f"{jp}.mimic.offset", default=0.0)
        if _any_none(name, jtype, parent, child, xyz, rpy, axis, lower, upper, mult, off):
            continue
        joints.append(JointSpec(name, jtype, parent, child, xyz, rpy, axis / math.hypot(*axis),
                                lower, upper, mimic, mult, off, index=i))
    # mimic references, once all names are known
    jnames = _Names(j.name for j in joints)
    for j in joints:
        i = j.index
        if j.mimic is not None:
            if j.mimic not in jnames:
                r.add(f"{path}.joints[{i}].mimic.joint",
                      f"unknown joint '{shown(j.mimic)}'{r.suggest(j.mimic, jnames)}",
                      "reference")
            elif j.mimic == j.name:
                r.add(f"{path}.joints[{i}].mimic.joint", "a joint cannot mimic itself", "value")
    return SkeletonSpec(list(bones), joints, complete=len(joints) == len(joints_doc))


def _check_tree(r: _Reader, spec: SkeletonSpec, path: str):
    """One root, each bone the child of at most one joint, no cycles, no chained mimics."""
    parent_of: dict[str, str] = {}
    for i, j in ((j.index if j.index >= 0 else k, j) for k, j in enumerate(spec.joints)):
        if j.child in parent_of:
            r.add(f"{path}.joints[{i}].child",
                  f"bone '{j.child}' is already the child of another joint", "structure")
        parent_of[j.child] = j.parent
    if not spec.complete:          # a joint that failed to load would make a false root
        return
    roots = [b for b in spec.bones if b not in parent_of]
    if len(roots) != 1:
        r.add(path, f"expected one root bone (a bone that is no joint's child), found "
              f"{len(roots)}: {[shown(b) for b in roots[:5]]}", "structure")
    done: set[str] = set()          # bones known to lead to a root: each bone walked once
    for b in spec.bones:
        walked, seen, cur = [], set(), b
        while cur in parent_of and cur not in done:
            if cur in seen:
                r.add(path, f"the joints form a cycle through bone '{shown(b)}'", "structure")
                return
            seen.add(cur)
            walked.append(cur)
            cur = parent_of[cur]
        done.update(walked)
    by_name = {j.name: j for j in spec.joints}
    for i, j in ((j.index if j.index >= 0 else k, j) for k, j in enumerate(spec.joints)):
        if j.mimic and j.mimic != j.name and j.mimic in by_name and by_name[j.mimic].mimic:
            r.add(f"{path}.joints[{i}].mimic.joint",
                  f"joint '{j.mimic}' is itself a mimic; chained mimics are not supported", "structure")


MUSCLE_KEYS = ("name", "nodes", "segments", "node_mass", "pretension", "drag", "belly",
               "tendon", "mesh", "range")
NODE_KEYS = ("position", "bone", "bones", "dynamic", "anchor")
SEGMENT_KEYS = ("stiffness", "damping", "tendon")
MESH_KEYS = ("profile", "file", "belly_radius", "tendon_radius", "rings", "sides",
             "elongation", "binding")


def _spring(r, doc, path, default):
    if doc is _MISSING:
        return default
    d = r.mapping(doc, path, ("stiffness", "damping"))
    if d is None:
        return default
    k = r.number(_get(d, "stiffness"), f"{path}.stiffness", default=default[0], positive=True,
                 maximum=MAX_STIFFNESS)
    c = r.number(_get(d, "damping"), f"{path}.damping", default=default[1], minimum=0.0)
    return (k if k is not None else default[0], c if c is not None else default[1])


def read_muscle(r: _Reader, doc, path, bones, base_dir) -> MuscleSpec | None:
    m = r.mapping(doc, path, MUSCLE_KEYS, required=("name", "nodes"))
    if m is None:
        return None
    name = r.string(_get(m, "name"), f"{path}.name")
    belly = _spring(r, _get(m, "belly"), f"{path}.belly", (5.0, 0.01))
    tendon = _spring(r, _get(m, "tendon"), f"{path}.tendon", (5.0e3, 0.01))
    nodes_doc = r.sequence(_get(m, "nodes"), f"{path}.nodes", min_len=2) if "nodes" in m else None
    nodes: list[NodeSpec] = []
    if nodes_doc is not None:
        last = len(nodes_doc) - 1
        for i, nd in enumerate(nodes_doc):
            node = _read_node(r, nd, f"{path}.nodes[{i}]", bones, end=(i in (0, last)))
            if node is not None:
                nodes.append(node)
    segs: list[SegmentSpec] = []
    n_seg = max(len(nodes_doc or []) - 1, 0)
    seg_doc = _get(m, "segments")
    if seg_doc is _MISSING:
        segs = [SegmentSpec(belly[0], belly[1], False) for _ in range(n_seg)]
    else:
        seg_list = r.sequence(seg_doc, f"{path}.segments")
        if seg_list is not None and len(seg_list) != n_seg:
            r.add(f"{path}.segments", f"expected one entry per segment ({n_seg} for "
                  f"{n_seg + 1} nodes), found {len(seg_list)}", "length")
        for i, sd in enumerate(seg_list or []):
            sp = f"{path}.segments[{i}]"
            s = r.mapping(sd, sp, SEGMENT_KEYS)
            if s is None:
                continue
            is_tendon = r.boolean(_get(s, "tendon"), f"{sp}.tendon", False)
            base = tendon if is_tendon else belly
            k = r.number(_get(s, "stiffness"), f"{sp}.stiffness", default=base[0], positive=True,
                         maximum=MAX_STIFFNESS)
            c = r.number(_get(s, "damping"), f"{sp}.damping", default=base[1], minimum=0.0)
            segs.append(SegmentSpec(k if k is not None else base[0],
                                    c if c is not None else base[1], is_tendon))
    mass = r.number(_get(m, "node_mass"), f"{path}.node_mass", default=0.01, positive=True)
    drag = r.number(_get(m, "drag"), f"{path}.drag", default=0.0, minimum=0.0,
                    maximum=MAX_DRAG)
    pre = r.number(_get(m, "pretension"), f"{path}.pretension", default=1.0, minimum=0.0,
                   maximum=MAX_PRETENSION)
    mesh = _read_mesh(r, _get(m, "mesh"), f"{path}.mesh", base_dir)
    short, longer = 0.3, 0.3
    rng = _get(m, "range")
    if rng is not _MISSING:
        rd = r.mapping(rng, f"{path}.range", ("shortening", "lengthening"))
        if rd is not None:
            short = r.number(_get(rd, "shortening"), f"{path}.range.shortening", default=0.3,
                             minimum=0.0, maximum=1.0)
            longer = r.number(_get(rd, "lengthening"), f"{path}.range.lengthening", default=0.3,
                              minimum=0.0)
    if nodes and len(nodes) == len(nodes_doc or []):
        seg_len = np.linalg.norm(np.diff([n.position for n in nodes], axis=0), axis=1)
        for i in np.flatnonzero(seg_len < 1e-9):
            r.add(f"{path}.nodes[{i + 1}].position", f"coincides with nodes[{i}] at rest; "
                  "a segment needs a non-zero rest length", "value")
        if not any(n.dynamic for n in nodes) and len(nodes) > 2:
            pass  # a fully kinematic line is allowed (it is then only measured)
    if _any_none(name, mass, pre, mesh, short, longer, drag) or nodes_doc is None:
        return None
    if len(nodes) != len(nodes_doc) or len(segs) != n_seg:
        return None
    return MuscleSpec(name, nodes, segs, mass, pre, mesh, short, longer, drag)


def _read_node(r, doc, path, bones, end) -> NodeSpec | None:
    n = r.mapping(doc, path, NODE_KEYS, required=("position",))
    if n is None:
        return None
    pos = r.vector(_get(n, "position"), f"{path}.position", bound=MAX_COORDINATE)
    weights: dict[str, float] = {}
    if ("bone" in n) == ("bones" in n):
        r.add(path, "expected exactly one of 'bone' (one bone) or 'bones' (bone: weight mapping)",
              "structure")
    elif "bone" in n:
        b = r.reference(r.string(n["bone"], f"{path}.bone"), f"{path}.bone", bones, "bone")
        if b is not None:
            weights = {b: 1.0}
    else:
        bw = n["bones"]
        if not isinstance(bw, dict):
            r.add(f"{path}.bones", f"expected a mapping of bone: weight, found "
                  f"{type(bw).__name__} {r.found(bw)}", "type")
            bw = None
        if bw is not None:
            if not bw:
                r.add(f"{path}.bones", "expected at least one bone: weight entry", "length")
            unknown = False
            for b, w in bw.items():
                b = b if isinstance(b, str) else render(b)
                if r.reference(b, f"{path}.bones.{shown(b)}", bones, "bone") is None:
                    unknown = True
                    continue
                x = r.number(w, f"{path}.bones.{shown(b)}", minimum=0.0)
                if x is None:
                    unknown = True
                else:
                    weights[b] = x
            # normalised through the largest weight first, so that no sum overflows
            largest = max(weights.values(), default=0.0)
            if unknown:
                weights = {}
            elif bw and largest <= 0:
                r.add(f"{path}.bones", "expected weights with a positive sum, found 0.0",
                      "value")
                weights = {}
            else:
                scaled = {b: w / largest for b, w in weights.items()}
                total = sum(scaled.values())
                weights = {b: w / total for b, w in scaled.items() if w / total > 0}
    dynamic = r.boolean(_get(n, "dynamic"), f"{path}.dynamic", not end)
    if end and dynamic:
        r.add(f"{path}.dynamic", "an end node (the first or last of a muscle) cannot be "
              "dynamic: it is where the muscle attaches to its bone", "value")
        dynamic = None
    anchor = r.number(_get(n, "anchor"), f"{path}.anchor", default=0.0, minimum=0.0)
    if pos is None or not weights or anchor is None or dynamic is None:
        return None
    return NodeSpec(pos, weights, dynamic, anchor)


def _read_mesh(r, doc, path, base_dir) -> MeshSpec | None:
    if doc is _MISSING:
        return MeshSpec()
    m = r.mapping(doc, path, MESH_KEYS)
    if m is None:
        return None
    if "profile" in m and "file" in m:
        r.add(path, "expected one of 'profile' or 'file', found both", "structure")
        return None
    spec = MeshSpec()
    if "file" in m:
        name = r.string(m["file"], f"{path}.file")
        if name is None:
            return None
        file = name if os.path.isabs(name) else os.path.join(base_dir, name)
        if not os.path.isfile(file):
            r.add(f"{path}.file", f"file not found: '{name}'", "file")
            return None
        ext = os.path.splitext(file)[1].lower()
        if ext not in MESH_FORMATS:
            r.add(f"{path}.file", f"expected an .obj, .stl or .ply file, found '{ext}'", "value")
            return None
        try:
            vertices, triangles = load_mesh(file)
        except MeshFileError as exc:
            r.add(f"{path}.file", f"cannot use mesh file '{shown(name)}': {exc.detail}", "file")
            return None
        far = np.abs(vertices).max(initial=0.0)
        if far > MAX_COORDINATE:
            r.add(f"{path}.file", f"cannot use mesh file '{shown(name)}': a vertex coordinate "
                  f"is {far:g} m; expected coordinates within ±{MAX_COORDINATE:g} m (the scene "
                  "frame at rest)", "file")
            return None
        spec.profile, spec.file = None, file
        vertices.flags.writeable = triangles.flags.writeable = False
        spec.vertices, spec.triangles = vertices, triangles
    else:
        spec.profile = r.string(_get(m, "profile"), f"{path}.profile", default="fusiform",
                                choices=MESH_PROFILES)
    spec.belly_radius = r.number(_get(m, "belly_radius"), f"{path}.belly_radius",
                                 default=spec.belly_radius, positive=True,
                                 maximum=MAX_COORDINATE)
    spec.tendon_radius = r.number(_get(m, "tendon_radius"), f"{path}.tendon_radius",
                                  default=spec.tendon_radius, positive=True,
                                  maximum=MAX_COORDINATE)
    spec.rings = r.number(_get(m, "rings"), f"{path}.rings", default=spec.rings, integer=True,
                          minimum=2, maximum=4096)
    spec.sides = r.number(_get(m, "sides"), f"{path}.sides", default=spec.sides, integer=True,
                          minimum=3, maximum=4096)
    spec.elongation = r.string(_get(m, "elongation"), f"{path}.elongation",
                               default=spec.elongation, choices=MESH_ELONGATIONS)
    spec.binding = r.string(_get(m, "binding"), f"{path}.binding", default=spec.binding,
                            choices=MESH_BINDINGS)
    if _any_none(spec.belly_radius, spec.tendon_radius, spec.rings, spec.sides,
                 spec.elongation, spec.binding):
        return None
    if spec.binding == "rings" and spec.file is not None:
        r.add(f"{path}.binding", "expected 'planes' for a mesh file: 'rings' places the "
              "rings of a generated profile", "value")
        return None
    if spec.file is None and spec.rings * spec.sides > MAX_MESH_VERTICES:
        r.add(path, f"expected rings x sides <= {MAX_MESH_VERTICES} vertices, found "
              f"{spec.rings} x {spec.sides} = {spec.rings * spec.sides}", "value")
        return None
    return spec


FIELD_KEYS = ("name", "shape", "effect", "bone", "centre", "radii", "radius", "half_length",
              "rpy", "strength", "influence", "muscles", "wrap", "side")


def read_field(r: _Reader, doc, path, bones, muscles) -> FieldSpec | None:
    f = r.mapping(doc, path, FIELD_KEYS, required=("name", "shape", "effect", "bone", "centre"))
    if f is None:
        return None
    name = r.string(_get(f, "name"), f"{path}.name")
    shape = r.string(_get(f, "shape"), f"{path}.shape", choices=FIELD_SHAPES)
    effect = r.string(_get(f, "effect"), f"{path}.effect", choices=FIELD_EFFECTS)
    bone = r.reference(r.string(_get(f, "bone"), f"{path}.bone"), f"{path}.bone", bones, "bone")
    centre = r.vector(_get(f, "centre"), f"{path}.centre", bound=MAX_COORDINATE)
    rpy = r.vector(_get(f, "rpy"), f"{path}.rpy", default=[0, 0, 0], bound=MAX_ANGLE,
                   unit="rad")
    radii = None
    if shape == "capsule":
        for bad in ("radii",):
            if bad in f:
                r.add(f"{path}.{bad}", "a capsule takes 'radius' and 'half_length', not 'radii'",
                      "structure")
        rad = r.number(_get(f, "radius"), f"{path}.radius", positive=True,
                       maximum=MAX_COORDINATE)
        half = r.number(_get(f, "half_length"), f"{path}.half_length", minimum=0.0,
                        maximum=MAX_COORDINATE)
        if "radius" not in f:
            r.add(f"{path}.radius", "missing required key 'radius' for a capsule", "missing_key")
        if "half_length" not in f:
            r.add(f"{path}.half_length", "missing required key 'half_length' for a capsule",
                  "missing_key")
        if rad is not None and half is not None:
            radii = np.array([rad, rad, half])
    elif shape is not None:
        for bad in ("radius", "half_length"):
            if bad in f:
                r.add(f"{path}.{bad}", f"{_article(shape)} takes 'radii', not '{bad}'",
                      "structure")
        if "radii" not in f:
            r.add(f"{path}.radii", f"missing required key 'radii' for {_article(shape)}",
                  "missing_key")
        else:
            radii = r.vector(f["radii"], f"{path}.radii", bound=MAX_COORDINATE)
            if radii is not None and np.any(radii <= 0):
                r.add(f"{path}.radii", f"expected three radii > 0, found {radii.tolist()}", "value")
                radii = None
    strength = r.number(_get(f, "strength"), f"{path}.strength", default=1.0e4, positive=True)
    influence = r.number(_get(f, "influence"), f"{path}.influence", default=0.005, positive=True,
                         maximum=MAX_COORDINATE)
    wrap = r.string(_get(f, "wrap"), f"{path}.wrap", default="band", choices=FIELD_WRAPS)
    side = r.string(_get(f, "side"), f"{path}.side", default="all", choices=FIELD_SIDES)
    for key, msg in field_option_problems(shape, effect, wrap, side, radii, influence):
        r.add(f"{path}.{key}", msg, "value")
        wrap, influence, side = (None if key == "wrap" else wrap,
                                 None if key == "influence" else influence,
                                 None if key == "side" else side)
    targets = None
    if "muscles" in f:
        lst = r.sequence(f["muscles"], f"{path}.muscles", min_len=1)
        if lst is not None:
            targets = []
            first: dict[str, int] = {}
            for i, mn in enumerate(lst):
                ref = r.reference(r.string(mn, f"{path}.muscles[{i}]"), f"{path}.muscles[{i}]",
                                  muscles, "muscle")
                if ref is not None and ref in first:
                    r.add(f"{path}.muscles[{i}]", f"duplicate muscle '{shown(ref)}' (already "
                          f"{path}.muscles[{first[ref]}]); a field acts once on each muscle",
                          "duplicate")
                elif ref is not None:
                    first[ref] = i
                    targets.append(ref)
    if _any_none(name, shape, effect, bone, centre, rpy, radii, strength, influence, wrap, side):
        return None
    return FieldSpec(name, shape, effect, bone, centre, rpy, radii, strength, influence, targets,
                     wrap, side)


SOLVER_KEYS = ("mode", "tolerance", "max_iterations", "time_step", "max_gap", "gravity")


def read_solver(r: _Reader, doc, path) -> SolverSpec | None:
    s = SolverSpec()
    if doc is _MISSING:
        return s
    d = r.mapping(doc, path, SOLVER_KEYS)
    if d is None:
        return None
    s.mode = r.string(_get(d, "mode"), f"{path}.mode", default=s.mode, choices=SOLVER_MODES)
    s.tolerance = r.number(_get(d, "tolerance"), f"{path}.tolerance", default=s.tolerance,
                           positive=True)
    s.max_iterations = r.number(_get(d, "max_iterations"), f"{path}.max_iterations",
                                default=s.max_iterations, integer=True, minimum=1, maximum=10000)
    s.time_step = r.number(_get(d, "time_step"), f"{path}.time_step", default=s.time_step)
    low, high = TIME_STEP_RANGE
    if s.time_step is not None and not low <= s.time_step <= high:
        r.add(f"{path}.time_step", f"expected a time step in [{low:g}, {high:g}] s, found "
              f"{s.time_step:g}", "value")
        s.time_step = None
    s.max_gap = r.number(_get(d, "max_gap"), f"{path}.max_gap", default=s.max_gap, positive=True)
    g = _get(d, "gravity")
    s.gravity = None if g is None or g is _MISSING else r.vector(
        g, f"{path}.gravity", bound=MAX_GRAVITY, unit="m/s^2")
    if _any_none(s.mode, s.tolerance, s.max_iterations, s.time_step, s.max_gap):
        return None
    return s


TOP_KEYS = ("frame_id", "skeleton", "muscles", "fields", "solver")


def read_scene(doc: Any, base_dir: str = ".", source: str | None = None) -> SceneSpec:
    """Validate a parsed scene document and return its typed description.

    Raises :class:`SceneError` listing every problem found.
    """
    r = _Reader()
    top = r.mapping(doc, "", TOP_KEYS, required=("skeleton", "muscles"))
    if top is None:
        raise SceneError(r.problems, source)
    frame_id = r.string(_get(top, "frame_id"), "frame_id", default="world")
    skeleton = read_skeleton(r, top["skeleton"], "skeleton", base_dir) if "skeleton" in top else None
    if "frame_id" not in top and skeleton is not None and skeleton.source != "scene":
        # a URDF skeleton: its root link, the frame robot_state_publisher's TF starts from
        frame_id = next((b for b in skeleton.bones
                         if b not in {j.child for j in skeleton.joints}), frame_id)
    bones = _Names(skeleton.bones) if skeleton else None
    muscles: list[MuscleSpec] = []
    mdoc = r.sequence(_get(top, "muscles"), "muscles", min_len=1) if "muscles" in top else None
    names = _Names()
    for i, md in enumerate(mdoc or []):
        m = read_muscle(r, md, f"muscles[{i}]", bones, base_dir)
        mname = md.get("name") if isinstance(md, dict) else None
        if isinstance(mname, str):
            if mname in names:
                r.add(f"muscles[{i}].name", f"duplicate muscle name '{shown(mname)}'",
                      "duplicate")
            names.append(mname)
        if m is not None:
            muscles.append(m)
    fields: list[FieldSpec] = []
    fdoc = _get(top, "fields")
    fnames = _Names()
    if fdoc is None:
        fdoc = []                  # `fields:` left empty
    for i, fd in enumerate(r.sequence(fdoc, "fields") or [] if fdoc is not _MISSING else []):
        f = read_field(r, fd, f"fields[{i}]", bones, names)
        if f is not None:
            if f.name in fnames:
                r.add(f"fields[{i}].name", f"duplicate field name '{shown(f.name)}'",
                      "duplicate")
            fnames.append(f.name)
            fields.append(f)
    solver = read_solver(r, _get(top, "solver"), "solver")
    if r.problems:
        raise SceneError(r.problems, source)
    return SceneSpec(frame_id, skeleton, muscles, fields, solver, source)


class _UniqueKeys:
    """A constructor that refuses a key given twice in one mapping (YAML would silently
    keep the last one), and reports values Python cannot build (a date that does not
    exist, an integer of more than 4300 digits) at their line like any YAML error."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, str) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key '{shown(key)}' appears twice in one mapping",
                    key_node.start_mark)
            if isinstance(key, str):
                seen.add(key)
        return super().construct_mapping(node, deep)

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep)
        except yaml.YAMLError:
            raise
        except (ValueError, OverflowError, TypeError) as exc:
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read this value: {shown(str(exc))}", node.start_mark) from None


class _UniqueKeyLoader(_UniqueKeys, yaml.SafeLoader):
    """The pure-Python safe loader (its messages are the ones documented and tested)."""


_FAST = getattr(yaml, "CSafeLoader", None)
if _FAST is not None:
    class _FastUniqueKeyLoader(_UniqueKeys, _FAST):
        """libyaml's parser with the same safe constructor (about 10x faster)."""
else:                                           # pragma: no cover -- PyYAML without libyaml
    _FastUniqueKeyLoader = _UniqueKeyLoader


def _syntax_problem(exc: yaml.YAMLError) -> Problem:
    mark = getattr(exc, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    problem = getattr(exc, "problem", None) or str(exc)
    return Problem(where, f"invalid YAML: {shown(problem) if len(problem) > 200 else problem}",
                   "syntax")


def _event_path(stack, at_key: bool = False) -> str:
    """The document path of the node being read, from the scan's stack (``at_key``:
    the node is a key of the innermost mapping: the path of that mapping); long paths
    keep their first and last parts."""
    parts = []
    for depth, frame in enumerate(stack):
        if at_key and depth == len(stack) - 1:
            break
        if frame[0] == "seq":
            parts.append(f"[{frame[1] - 1}]")
        elif frame[2] is not None:
            parts.append(("." if parts else "") + frame[2])
    if len(parts) > 12:
        parts = parts[:8] + ["..."] + parts[-3:]
    return "".join(parts)


def _scan(text: str, loader) -> Problem | None:
    """Read the YAML events once, without building anything, and return the first
    problem that building would run into: nesting deeper than ``MAX_DEPTH``, aliases
    that expand to more than ``MAX_ALIAS_VALUES`` values, an alias inside the very
    collection it names (a recursive value), or a mapping key that is a list or a
    mapping. Linear in the text; nothing recursive (a deep document cannot overflow
    the stack). Raises yaml.YAMLError for a syntax error."""
    stack: list[list] = []          # per open collection: [kind, count, key, size, height, anchor, key_next]
    anchors: dict[str, tuple[int, int]] = {}     # anchor -> (values, height) once closed
    open_anchors: set[str] = set()
    added = 0                       # values that aliases add

    def node(size: int, height: int, is_collection: bool, what: str):
        """A node (scalar, alias or collection start) in the current container."""
        if not stack:
            return None
        top = stack[-1]
        if top[0] == "map":
            if top[6]:                              # a key
                if is_collection:
                    return Problem(_event_path(stack, at_key=True) or "(top level)",
                                   f"a mapping key must be a name or a number, found {what}",
                                   "type")
                top[6] = False
                return "key"
            top[6] = True
        else:
            top[1] += 1
        return None

    for event in yaml.parse(text, Loader=loader):
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            is_map = isinstance(event, yaml.MappingStartEvent)
            problem = node(0, 0, True, "a mapping" if is_map else "a list")
            if isinstance(problem, Problem):
                return problem
            if len(stack) >= MAX_DEPTH:
                return Problem(_event_path(stack), f"nested deeper than {MAX_DEPTH} levels of "
                               "lists and mappings; a scene needs about 6", "structure")
            stack.append(["map" if is_map else "seq", 0, None, 1, 1, event.anchor, True])
            if event.anchor:
                open_anchors.add(event.anchor)
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            frame = stack.pop()
            if frame[5]:
                anchors[frame[5]] = (frame[3], frame[4])
                open_anchors.discard(frame[5])
            if stack:
                stack[-1][3] += frame[3]
                stack[-1][4] = max(stack[-1][4], frame[4] + 1)
        elif isinstance(event, yaml.ScalarEvent):
            role = node(1, 0, False, "")
            if role == "key" and stack:
                stack[-1][2] = shown(event.value)
            if event.anchor:
                anchors[event.anchor] = (1, 0)
            if stack:
                stack[-1][3] += 1
        elif isinstance(event, yaml.AliasEvent):
            name = event.anchor
            size, height = anchors.get(name, (1, 0))   # an unknown alias: the loader says so
            top_is_key = bool(stack) and stack[-1][0] == "map" and stack[-1][6]
            problem = node(size, height, height > 0, "an alias of a list or mapping")
            if isinstance(problem, Problem):
                return problem
            if name in open_anchors:
                return Problem(_event_path(stack), f"the alias *{shown(name)} is inside the "
                               f"collection &{shown(name)} it names (a value that contains "
                               "itself)", "structure")
            if top_is_key and stack:
                stack[-1][2] = "*" + shown(name)
            if len(stack) + height > MAX_DEPTH:
                return Problem(_event_path(stack), f"the alias *{shown(name)} nests the "
                               f"document deeper than {MAX_DEPTH} levels", "structure")
            added += size
            if added > MAX_ALIAS_VALUES:
                return Problem(_event_path(stack), f"aliases expand the document to more "
                               f"than {MAX_ALIAS_VALUES} values (an alias bomb?); write the "
                               "values out, or alias less", "structure")
            if stack:
                stack[-1][3] += size
                stack[-1][4] = max(stack[-1][4], height + 1)
    return None


def load_scene_text(text: str, base_dir: str = ".", source: str | None = None) -> SceneSpec:
    """Parse YAML text (safe loading only: no tags that build Python objects) and
    validate it. The text is scanned first (depth, aliases, keys; see :func:`_scan`),
    so that what is built stays in proportion to the text."""
    try:
        problem = _scan(text, _FastUniqueKeyLoader)
        if problem is not None:
            raise SceneError([problem], source)
        doc = yaml.load(text, Loader=_FastUniqueKeyLoader)
    except yaml.YAMLError as exc:
        # libyaml words its errors differently: report the pure-Python parser's words
        # (the same scan: nothing is built, and it stops at the depth limit too)
        if _FastUniqueKeyLoader is not _UniqueKeyLoader and not isinstance(
                exc, yaml.constructor.ConstructorError):
            try:
                problem = _scan(text, _UniqueKeyLoader)
                if problem is not None:
                    raise SceneError([problem], source) from None
            except yaml.YAMLError as slow:
                exc = slow
        raise SceneError([_syntax_problem(exc)], source) from None
    return read_scene(doc, base_dir, source)


def load_scene_file(path: str | os.PathLike) -> SceneSpec:
    """Read and validate a scene file; relative paths inside resolve against its folder."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as exc:
        raise SceneError([Problem("", f"cannot read scene file: {exc.strerror}", "file")],
                         path) from None
    except UnicodeDecodeError as exc:
        raise SceneError([Problem("", f"cannot read scene file: not UTF-8 text (byte "
                                  f"{exc.start}: {exc.reason})", "file")], path) from None
    return load_scene_text(text, os.path.dirname(os.path.abspath(path)), path)
