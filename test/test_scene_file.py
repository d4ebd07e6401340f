"""Tests of muscle_ros.io.scene_file: scene YAML -> validated SceneSpec (muscle_ros.model.spec).

Every check in scene_file.py has a case below (grouped by the function that makes it:
load_scene_text, read_scene, read_skeleton, _read_bones_joints, _check_tree,
read_muscle, _read_node, _read_mesh, read_field, read_solver, load_scene_file).
Each case pins the document path of the problem, its kind, the key words of its
message (what was expected, what was found) and, for misspelt names, the
close-match suggestion. Where a problem currently drags further problems with it
(see the fixed-bug tests at the end), the case pins only its own problem (total=None).

No ROS needed.
"""
import math
import pathlib
import re
from textwrap import dedent, indent

import numpy as np
import pytest

from muscle_ros.io.mesh_files import save_mesh
from muscle_ros.io.scene_file import load_scene_file, load_scene_text, read_scene
from muscle_ros.model.errors import Problem, SceneError, suggest
from muscle_ros.model.spec import MeshSpec, SegmentSpec, SolverSpec

KINDS = {"unknown_key", "missing_key", "type", "value", "reference", "duplicate", "length",
         "syntax", "structure", "file"}

# ----------------------------------------------------------------------------
# Building blocks: a valid scene, and pieces to vary one thing at a time
# ----------------------------------------------------------------------------
SHOULDER = ("{name: shoulder, type: revolute, parent: torso, child: humerus, "
            "origin: {xyz: [0, -0.2, 0.4]}, axis: [0, 1, 0], limit: {lower: -1.0, upper: 3.0}}")
ELBOW = ("{name: elbow, type: revolute, parent: humerus, child: forearm, "
         "origin: {xyz: [0, 0, -0.3]}, axis: [0, 1, 0]}")

SKELETON = dedent(f"""\
    skeleton:
      bones: [torso, humerus, forearm]
      joints:
        - {SHOULDER}
        - {ELBOW}
    """)

BICEPS = dedent("""\
    name: biceps
    nodes:
      - {position: [0.0, -0.2, 0.40], bone: torso}
      - {position: [0.0, -0.2, 0.20], bone: humerus}
      - {position: [0.0, -0.2, 0.00], bones: {humerus: 1, forearm: 3}}
      - {position: [0.0, -0.2, -0.05], bone: forearm}
    """)
BRACHIALIS = dedent("""\
    name: brachialis
    nodes:
      - {position: [0.0, -0.2, 0.10], bone: humerus}
      - {position: [0.0, -0.2, -0.03], bone: forearm}
    """)


def muscles(*bodies: str) -> str:
    """A ``muscles:`` block with one list entry per YAML mapping body."""
    out = "muscles:\n"
    for body in bodies:
        body = dedent(body).strip("\n")
        out += "  - " + indent(body, "    ")[4:] + "\n"
    return out


MUSCLES = muscles(BICEPS, BRACHIALIS)


def skeleton(*joints: str, bones: str = "[torso, humerus, forearm]") -> str:
    """A ``skeleton:`` block with the given bones and joints (flow-style YAML, one a line)."""
    lines = ["skeleton:", f"  bones: {bones}", "  joints:"] + [f"    - {j}" for j in joints]
    return "\n".join(lines) + "\n"


def scene(skeleton: str = SKELETON, muscles: str = MUSCLES, *extra: str) -> str:
    """A whole document: skeleton, muscles and any extra top-level blocks."""
    return skeleton + muscles + "".join(dedent(e) for e in extra)


def node_scene(node: str) -> str:
    """The valid scene with muscle 0's node 1 replaced by ``node`` (flow-style YAML)."""
    body = BICEPS.replace("{position: [0.0, -0.2, 0.20], bone: humerus}", node)
    assert body != BICEPS
    return scene(SKELETON, muscles(body, BRACHIALIS))


#: A closed tetrahedron (outward triangles) near the biceps line, for mesh files.
TETRA_V = np.array([[0.0, -0.2, 0.4], [0.02, -0.2, 0.0], [-0.01, -0.18, 0.0], [-0.01, -0.22, 0.0]])
TETRA_T = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])


def write_mesh(path) -> None:
    """Write the tetrahedron to ``path`` (format from the extension)."""
    save_mesh(path, TETRA_V, TETRA_T)


def muscle_scene(extra: str, body: str = BICEPS) -> str:
    """The valid scene with ``extra`` keys (block YAML) added to muscle 0."""
    return scene(SKELETON, muscles(body + dedent(extra), BRACHIALIS))


def field_scene(*fields: str) -> str:
    """The valid scene with a ``fields:`` list of flow-style field mappings."""
    return scene(SKELETON, MUSCLES, "fields:\n" + "".join(f"  - {f}\n" for f in fields))


def solver_scene(solver: str) -> str:
    return scene(SKELETON, MUSCLES, f"solver: {solver}\n")


ELLIPSOID = "{name: ribs, shape: ellipsoid, effect: repel, bone: torso, centre: [0, 0, 0.3], radii: [0.1, 0.08, 0.2]}"
CAPSULE = "{name: bone_h, shape: capsule, effect: repel, bone: humerus, centre: [0, -0.2, 0.2], radius: 0.02, half_length: 0.12}"


def problems_of(text: str, base_dir: str = ".") -> list[Problem]:
    with pytest.raises(SceneError) as info:
        load_scene_text(text, base_dir=base_dir)
    probs = info.value.problems
    assert probs, "a SceneError must list at least one problem"
    for p in probs:
        assert isinstance(p, Problem) and p.kind in KINDS, p
    return probs


def listing(probs) -> str:
    return "\n".join(f"  [{p.kind}] {p}" for p in probs)


def expect(text, path, kind, *words, total=1, base_dir="."):
    """Load ``text``; exactly one problem of ``kind`` is at ``path``, with all ``words``.

    ``total``: the number of problems in the SceneError (None: not checked).
    """
    probs = problems_of(text, base_dir)
    hits = [p for p in probs if p.path == path and p.kind == kind]
    assert len(hits) == 1, f"expected one {kind!r} problem at {path!r}, got:\n{listing(probs)}"
    (p,) = hits
    for w in words:
        assert w in p.message, f"{w!r} not in {p.message!r}"
    if total is not None:
        assert len(probs) == total, f"expected {total} problem(s), got:\n{listing(probs)}"
    return p


def case(text, path, kind, *words, total=1, id):
    return pytest.param(text, path, kind, words, total, id=id)


def test_the_building_blocks_are_a_valid_scene():
    spec = load_scene_text(scene())
    assert spec.skeleton.bones == ["torso", "humerus", "forearm"]
    assert [m.name for m in spec.muscles] == ["biceps", "brachialis"]
    load_scene_text(field_scene(ELLIPSOID, CAPSULE))
    load_scene_text(solver_scene("{mode: dynamic}"))


# ----------------------------------------------------------------------------
# load_scene_text: YAML syntax, safe_load only
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("text, path, words", [
    pytest.param("skeleton: [torso, humerus\nmuscles: []\n", "line 2, column 8",
                 ("invalid YAML", "expected ',' or ']'", "':'"), id="unclosed-flow-list"),
    pytest.param("skeleton: [torso\n", "line 2, column 1",
                 ("invalid YAML", "'<stream end>'"), id="unclosed-at-end"),
    pytest.param("frame_id: world\n  skeleton: 1\n", "line 2, column 11",
                 ("invalid YAML", "mapping values are not allowed here"), id="bad-indent"),
    pytest.param("\tskeleton: 1\n", "line 1, column 1",
                 ("invalid YAML", "'\\t' that cannot start any token"), id="tab"),
])
def test_yaml_syntax_error_has_line_and_column(text, path, words):
    p = expect(text, path, "syntax", *words)
    assert re.fullmatch(r"line \d+, column \d+", p.path)


def test_syntax_error_str_names_the_source():
    with pytest.raises(SceneError) as info:
        load_scene_text("a: [1\n", source="scenes/bad.yaml")
    assert info.value.source == "scenes/bad.yaml"
    assert str(info.value).splitlines()[0] == "scenes/bad.yaml: 1 problem(s) in scene"
    assert str(info.value).splitlines()[1].startswith("  line 2, column 1: invalid YAML: ")


def test_python_object_tag_is_refused_and_not_executed(tmp_path):
    marker = tmp_path / "pwned"
    for text in ('frame_id: !!python/object/apply:os.system ["echo hi"]\n',
                 f'frame_id: !!python/object/apply:os.system ["touch {marker}"]\n'
                 + SKELETON + MUSCLES):
        p = expect(text, "line 1, column 11", "syntax", "invalid YAML",
                   "could not determine a constructor",
                   "tag:yaml.org,2002:python/object/apply:os.system")
        assert p.message.startswith("invalid YAML: ")
    assert not marker.exists(), "the python/object tag was executed"


@pytest.mark.parametrize("tag", ["!!python/name:os.system", "!!python/object:collections.OrderedDict {}",
                                 "!!python/tuple [1, 2]"])
def test_other_python_tags_are_refused(tag):
    expect(f"frame_id: {tag}\n", "line 1, column 11", "syntax", "could not determine a constructor")


# ----------------------------------------------------------------------------
# read_scene: top level, muscle and field lists, duplicate names
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("text, path, kind, words, total", [
    case("", "", "type", "expected a mapping", "found NoneType None", id="empty-document"),
    case("- skeleton\n- muscles\n", "", "type", "expected a mapping",
         "found list ['skeleton', 'muscles']", id="top-level-list"),
    case("hello\n", "", "type", "expected a mapping", "found str 'hello'", id="top-level-string"),
    case(SKELETON + MUSCLES.replace("muscles:", "muscle:"), "muscle", "unknown_key",
         "unknown key 'muscle'", "did you mean 'muscles'?",
         "(allowed: frame_id, skeleton, muscles, fields, solver)", total=2, id="unknown-top-key"),
    case(SKELETON + MUSCLES.replace("muscles:", "muscle:"), "muscles", "missing_key",
         "missing required key 'muscles'", total=2, id="unknown-top-key-so-muscles-missing"),
    case(scene(SKELETON, MUSCLES, "zzz: 1\n"), "zzz", "unknown_key", "unknown key 'zzz' (allowed:",
         id="unknown-top-key-without-suggestion"),
    case(MUSCLES, "skeleton", "missing_key", "missing required key 'skeleton'", id="missing-skeleton"),
    case(SKELETON, "muscles", "missing_key", "missing required key 'muscles'", id="missing-muscles"),
    case(SKELETON + "muscles: biceps\n", "muscles", "type", "expected a list", "found str 'biceps'",
         id="muscles-not-a-list"),
    case(SKELETON + "muscles: []\n", "muscles", "length", "expected at least 1 entries", "found 0",
         id="muscles-empty"),
    case(SKELETON + "muscles:\n  - biceps\n", "muscles[0]", "type", "expected a mapping",
         "found str 'biceps'", id="muscle-not-a-mapping"),
    case("frame_id: 3\n" + scene(), "frame_id", "type", "expected a non-empty string", "found int 3",
         id="frame-id-not-a-string"),
    case("frame_id: ''\n" + scene(), "frame_id", "type", "expected a non-empty string", "found str ''",
         id="frame-id-empty"),
    case(scene(SKELETON, muscles(BICEPS, BRACHIALIS, BICEPS)), "muscles[2].name", "duplicate",
         "duplicate muscle name 'biceps'", id="duplicate-muscle"),
    case(scene(SKELETON, MUSCLES, "fields: {ribs: 1}\n"), "fields", "type", "expected a list",
         "found dict", id="fields-not-a-list"),
    case(field_scene(ELLIPSOID, CAPSULE, ELLIPSOID.replace("[0, 0, 0.3]", "[0, 0, 0.1]")),
         "fields[2].name", "duplicate", "duplicate field name 'ribs'", id="duplicate-field"),
])
def test_read_scene_problems(text, path, kind, words, total):
    expect(text, path, kind, *words, total=total)


def test_read_scene_takes_a_parsed_document():
    import yaml
    doc = yaml.safe_load(scene())
    spec = read_scene(doc, source="in-memory")
    assert spec.source == "in-memory"
    with pytest.raises(SceneError) as info:
        read_scene([doc])
    assert info.value.problems[0].path == ""


# ----------------------------------------------------------------------------
# read_skeleton: the source of the skeleton, rest posture
# ----------------------------------------------------------------------------
MINI_URDF = dedent("""\
    <robot name="arm">
      <link name="torso"/><link name="humerus"/><link name="forearm"/>
      <joint name="shoulder" type="revolute"><parent link="torso"/><child link="humerus"/>
        <axis xyz="0 1 0"/><limit lower="-1" upper="3" effort="1" velocity="1"/></joint>
      <joint name="elbow" type="continuous"><parent link="humerus"/><child link="forearm"/></joint>
    </robot>
    """)


def urdf_skeleton(extra: str = "", urdf: str = MINI_URDF) -> str:
    return "skeleton:\n" + extra + "  urdf: |\n" + indent(urdf, "    ")


@pytest.mark.parametrize("text, path, kind, words, total", [
    case(scene("skeleton: [torso, humerus]\n"), "skeleton", "type", "expected a mapping",
         "found list ['torso', 'humerus']", id="not-a-mapping"),
    case(scene("skeleton: {rest: {elbow: 0.1}}\n"), "skeleton", "structure",
         "expected exactly one of 'bones' (with 'joints'), 'urdf' or 'urdf_file'", "found none",
         id="no-source"),
    case(scene("skeleton:\n  bone: [torso]\n"), "skeleton.bone", "unknown_key",
         "unknown key 'bone'", "did you mean 'bones'?", total=2, id="unknown-key"),
    case(scene(SKELETON + "  urdf: <robot/>\n"), "skeleton", "structure",
         "expected exactly one of", "found ['bones', 'urdf']", id="bones-and-urdf"),
    case(scene(urdf_skeleton("  joints: []\n")), "skeleton.joints", "structure",
         "'joints' cannot be given together with a URDF", id="joints-with-urdf"),
    case(scene("skeleton:\n  urdf_file: robots/nope.urdf\n"), "skeleton.urdf_file", "file",
         "file not found: 'robots/nope.urdf'", id="urdf-file-not-found"),
    case(scene("skeleton:\n  urdf_file: 7\n"), "skeleton.urdf_file", "type",
         "expected a non-empty string", "found int 7", id="urdf-file-not-a-string"),
    case(scene(urdf_skeleton(urdf=MINI_URDF.replace('type="continuous"', 'type="continous"'))),
         "skeleton.urdf", "value", "invalid URDF", "continous", id="invalid-urdf"),
    case(scene(SKELETON + "  rest: {elbw: 0.5}\n"), "skeleton.rest.elbw", "unknown_key",
         "unknown key 'elbw'", "did you mean 'elbow'?", "(allowed: shoulder, elbow)",
         id="rest-unknown-joint"),
    case(scene(SKELETON + "  rest: {elbow: bent}\n"), "skeleton.rest.elbow", "type",
         "expected a number", "found str 'bent'", id="rest-not-a-number"),
    case(scene(SKELETON + "  rest: [0.5]\n"), "skeleton.rest", "type", "expected a mapping",
         "found list [0.5]", id="rest-not-a-mapping"),
])
def test_read_skeleton_problems(text, path, kind, words, total):
    expect(text, path, kind, *words, total=total)


def test_skeleton_rest_and_urdf_source(tmp_path):
    spec = load_scene_text(scene(SKELETON + "  rest: {elbow: 0.5, shoulder: -1}\n"))
    assert spec.skeleton.rest == {"elbow": 0.5, "shoulder": -1.0}
    assert spec.skeleton.source == "scene"
    spec = load_scene_text(scene(urdf_skeleton()))
    assert spec.skeleton.source == "urdf"
    assert [j.name for j in spec.skeleton.joints] == ["shoulder", "elbow"]
    (tmp_path / "arm.urdf").write_text(MINI_URDF, encoding="utf-8")
    spec = load_scene_text(scene("skeleton:\n  urdf_file: arm.urdf\n"), base_dir=str(tmp_path))
    assert spec.skeleton.source == "arm.urdf"
    spec = load_scene_text(scene(f"skeleton:\n  urdf_file: {tmp_path / 'arm.urdf'}\n"))
    assert spec.skeleton.bones == ["torso", "humerus", "forearm"]


# ----------------------------------------------------------------------------
# _read_bones_joints: bones, joints, numbers and vectors, limits, mimic
# ----------------------------------------------------------------------------
def elbow(**changes) -> str:
    """ELBOW (joints[1]) with keys replaced/added, flow-style; value None removes the key."""
    keys = {"name": "elbow", "type": "revolute", "parent": "humerus", "child": "forearm",
            "origin": "{xyz: [0, 0, -0.3]}", "axis": "[0, 1, 0]"}
    keys.update(changes)
    return "{" + ", ".join(f"{k}: {v}" for k, v in keys.items() if v is not None) + "}"


def joint_scene(*joints, bones="[torso, humerus, forearm]"):
    return scene(skeleton(*joints, bones=bones))


J1 = "skeleton.joints[1]"


@pytest.mark.parametrize("text, path, kind, words, total", [
    # bones
    case(scene("skeleton:\n  bones: torso\n"), "skeleton.bones", "type", "expected a list",
         "found str 'torso'", id="bones-not-a-list"),
    case(scene("skeleton:\n  bones: []\n"), "skeleton.bones", "length", "expected at least 1 entries",
         "found 0", id="bones-empty"),
    case(joint_scene(SHOULDER, ELBOW, bones="[torso, humerus, forearm, 3]"), "skeleton.bones[3]",
         "type", "expected a non-empty string", "found int 3", id="bone-not-a-string"),
    case(joint_scene(SHOULDER, ELBOW, bones="[torso, humerus, forearm, humerus]"),
         "skeleton.bones[3]", "duplicate", "duplicate bone name 'humerus'", id="duplicate-bone"),
    # joints list and entries
    case(scene("skeleton:\n  bones: [torso, humerus, forearm]\n  joints: {shoulder: 1}\n"),
         "skeleton.joints", "type", "expected a list", "found dict", total=None, id="joints-not-a-list"),
    case(joint_scene(SHOULDER, "elbow"), J1, "type", "expected a mapping", "found str 'elbow'",
         total=None, id="joint-not-a-mapping"),
    case(joint_scene(SHOULDER, elbow(child=None)), f"{J1}.child", "missing_key",
         "missing required key 'child'", total=None, id="joint-missing-child"),
    case(joint_scene(SHOULDER, elbow(type=None)), f"{J1}.type", "missing_key",
         "missing required key 'type'", total=None, id="joint-missing-type"),
    case(joint_scene(SHOULDER, elbow(axes="[0, 1, 0]")), f"{J1}.axes", "unknown_key",
         "unknown key 'axes'", "did you mean 'axis'?",
         "(allowed: name, type, parent, child, origin, axis, limit, mimic)", id="joint-unknown-key"),
    case(joint_scene(SHOULDER, elbow(name="shoulder")), f"{J1}.name", "duplicate",
         "duplicate joint name 'shoulder'", id="duplicate-joint"),
    case(joint_scene(SHOULDER, elbow(name="[elbow]")), f"{J1}.name", "type",
         "expected a non-empty string", "found list ['elbow']", total=None, id="joint-name-not-a-string"),
    case(joint_scene(SHOULDER, elbow(type="revolut")), f"{J1}.type", "value",
         "unknown value 'revolut'", "did you mean 'revolute'?",
         "(expected one of: revolute, continuous, prismatic, fixed)", total=None, id="unknown-joint-type"),
    case(joint_scene(SHOULDER, elbow(type="ball")), f"{J1}.type", "value", "unknown value 'ball' (expected",
         total=None, id="unknown-joint-type-without-suggestion"),
    case(joint_scene(SHOULDER, elbow(parent="humerous")), f"{J1}.parent", "reference",
         "unknown bone 'humerous'", "did you mean 'humerus'?", total=None, id="unknown-parent"),
    case(joint_scene(SHOULDER, elbow(child="forarm")), f"{J1}.child", "reference",
         "unknown bone 'forarm'", "did you mean 'forearm'?", total=None, id="unknown-child"),
    # origin, vectors, numbers
    case(joint_scene(SHOULDER, elbow(origin="[0, 0, -0.3]")), f"{J1}.origin", "type",
         "expected a mapping", "found list", id="origin-not-a-mapping"),
    case(joint_scene(SHOULDER, elbow(origin="{xzy: [0, 0, 1]}")), f"{J1}.origin.xzy", "unknown_key",
         "unknown key 'xzy'", "did you mean 'xyz'?", id="origin-unknown-key"),
    case(joint_scene(SHOULDER, elbow(origin="{xyz: [0, -0.3]}")), f"{J1}.origin.xyz", "length",
         "expected 3 numbers, found 2", total=None, id="xyz-two-numbers"),
    case(joint_scene(SHOULDER, elbow(origin="{xyz: [0, 0, -0.3, 1]}")), f"{J1}.origin.xyz", "length",
         "expected 3 numbers, found 4", total=None, id="xyz-four-numbers"),
    case(joint_scene(SHOULDER, elbow(origin="{xyz: -0.3}")), f"{J1}.origin.xyz", "type",
         "expected a list of 3 numbers", "found float -0.3", total=None, id="xyz-not-a-list"),
    case(joint_scene(SHOULDER, elbow(origin="{xyz: [0, down, -0.3]}")), f"{J1}.origin.xyz[1]", "type",
         "expected a number", "found str 'down'", total=None, id="xyz-non-numeric"),
    case(joint_scene(SHOULDER, elbow(origin="{xyz: [0, 0, 1e-3]}")), f"{J1}.origin.xyz[2]", "type",
         "expected a number", "found str '1e-3'", "(YAML reads this as text:", total=None,
         id="xyz-yaml11-exponent-is-a-string"),
    case(joint_scene(SHOULDER, elbow(origin="{rpy: [0, .inf, 0]}")), f"{J1}.origin.rpy[1]", "value",
         "expected a finite number, found inf", total=None, id="rpy-infinite"),
    case(joint_scene(SHOULDER, elbow(origin="{rpy: [.nan, 0, 0]}")), f"{J1}.origin.rpy[0]", "value",
         "expected a finite number, found nan", total=None, id="rpy-nan"),
    case(joint_scene(SHOULDER, elbow(origin="{rpy: [0, 0, -.inf]}")), f"{J1}.origin.rpy[2]", "value",
         "expected a finite number, found -inf", total=None, id="rpy-minus-infinite"),
    case(joint_scene(SHOULDER, elbow(axis="[true, 0, 0]")), f"{J1}.axis[0]", "type",
         "expected a number", "found bool True", total=None, id="axis-boolean"),
    case(joint_scene(SHOULDER, elbow(axis="[0, 0, 0]")), f"{J1}.axis", "value",
         "expected a non-zero vector, found all zeros", total=None, id="zero-axis"),
    case(joint_scene(SHOULDER, elbow(axis="[0.0, -0.0, 0]")), f"{J1}.axis", "value",
         "non-zero vector", total=None, id="zero-axis-floats"),
    # limits
    case(joint_scene(SHOULDER, elbow(limit="[0, 2]")), f"{J1}.limit", "type", "expected a mapping",
         "found list [0, 2]", id="limit-not-a-mapping"),
    case(joint_scene(SHOULDER, elbow(limit="{lower: 2.5, upper: -0.5}")), f"{J1}.limit", "value",
         "expected lower <= upper, found 2.5 > -0.5", id="lower-above-upper"),
    case(joint_scene(SHOULDER, elbow(limit="{lower: 1, upper: 1}")), None, None,
         id="lower-equals-upper-is-valid"),
    case(joint_scene(SHOULDER, elbow(limit="{lower: low, upper: 2}")), f"{J1}.limit.lower", "type",
         "expected a number", "found str 'low'", id="lower-not-a-number"),
    case(joint_scene(SHOULDER, elbow(limit="{lower: 0, upper: false}")), f"{J1}.limit.upper", "type",
         "expected a number", "found bool False", id="upper-boolean"),
    case(joint_scene(SHOULDER, elbow(limit="{lower: 0, uper: 2}")), f"{J1}.limit.uper", "unknown_key",
         "unknown key 'uper'", "did you mean 'upper'?", id="limit-unknown-key"),
    # mimic
    case(joint_scene(SHOULDER, elbow(mimic="shoulder")), f"{J1}.mimic", "type", "expected a mapping",
         "found str 'shoulder'", id="mimic-not-a-mapping"),
    case(joint_scene(SHOULDER, elbow(mimic="{multiplier: 2}")), f"{J1}.mimic.joint", "missing_key",
         "missing required key 'joint'", id="mimic-without-joint"),
    case(joint_scene(SHOULDER, elbow(mimic="{joint: shouldr}")), f"{J1}.mimic.joint", "reference",
         "unknown joint 'shouldr'", "did you mean 'shoulder'?", id="mimic-unknown-joint"),
    case(joint_scene(SHOULDER, elbow(mimic="{joint: elbow}")), f"{J1}.mimic.joint", "value",
         "a joint cannot mimic itself", total=None, id="mimic-itself"),
    case(joint_scene(SHOULDER, elbow(mimic="{joint: shoulder, multiplier: twice}")),
         f"{J1}.mimic.multiplier", "type", "expected a number", "found str 'twice'", id="mimic-multiplier-not-a-number"),
    case(joint_scene(SHOULDER, elbow(mimic="{joint: shoulder, offset: .nan}")),
         f"{J1}.mimic.offset", "value", "expected a finite number, found nan", id="mimic-offset-nan"),
])
def test_joint_problems(text, path, kind, words, total):
    if path is None:
        load_scene_text(text)
        return
    expect(text, path, kind, *words, total=total)


@pytest.mark.parametrize("text", ["down", "1.0.0", ""])
def test_no_yaml_number_hint_for_text_that_is_no_number(text):
    p = expect(joint_scene(SHOULDER, elbow(origin=f"{{xyz: [0, '{text}', -0.3]}}")),
               f"{J1}.origin.xyz[1]", "type", "expected a number", f"found str '{text}'", total=None)
    assert "YAML reads" not in p.message


def test_joint_values_are_read():
    text = joint_scene(SHOULDER, elbow(axis="[0, 0, -2]", origin="{xyz: [0, 0.1, -0.3], rpy: [0.1, 0, 0.2]}",
                                       limit="{lower: 0, upper: 2.6}",
                                       mimic="{joint: shoulder, multiplier: 0.5, offset: 0.1}"))
    shoulder, elb = load_scene_text(text).skeleton.joints
    np.testing.assert_allclose(elb.axis, [0, 0, -1])          # normalised
    np.testing.assert_allclose(elb.xyz, [0, 0.1, -0.3])
    np.testing.assert_allclose(elb.rpy, [0.1, 0, 0.2])
    assert (elb.lower, elb.upper) == (0.0, 2.6)
    assert (elb.mimic, elb.multiplier, elb.offset) == ("shoulder", 0.5, 0.1)
    assert (shoulder.type, shoulder.parent, shoulder.child) == ("revolute", "torso", "humerus")
    assert isinstance(elb.lower, float) and isinstance(elb.multiplier, float)


def test_a_limit_may_be_half_open():
    (_, elb) = load_scene_text(joint_scene(SHOULDER, elbow(limit="{upper: 2}"))).skeleton.joints
    assert (elb.lower, elb.upper) == (-math.inf, 2.0)


# ----------------------------------------------------------------------------
# _check_tree: one root, no cycle, one parent per bone, no chained mimic
# ----------------------------------------------------------------------------
HAND_JOINT = "{name: wrist, type: revolute, parent: forearm, child: hand}"
FOUR_BONES = "[torso, humerus, forearm, hand]"


@pytest.mark.parametrize("text, path, kind, words, total", [
    case(joint_scene(SHOULDER, ELBOW, bones="[torso, humerus, forearm, pelvis]"), "skeleton",
         "structure", "expected one root bone (a bone that is no joint's child)",
         "found 2: ['torso', 'pelvis']", id="two-roots"),
    case(scene("skeleton:\n  bones: [torso, humerus, forearm]\n"), "skeleton", "structure",
         "found 3: ['torso', 'humerus', 'forearm']", id="no-joints-three-roots"),
    case(joint_scene(SHOULDER, "{name: a, type: fixed, parent: forearm, child: hand}",
                     "{name: b, type: fixed, parent: hand, child: forearm}", bones=FOUR_BONES),
         "skeleton", "structure", "the joints form a cycle through bone 'forearm'",
         id="cycle-beside-the-root"),
    case(joint_scene(SHOULDER, ELBOW, "{name: again, type: revolute, parent: torso, child: humerus}"),
         "skeleton.joints[2].child", "structure",
         "bone 'humerus' is already the child of another joint", id="bone-child-of-two-joints"),
    case(joint_scene(SHOULDER, elbow(mimic="{joint: shoulder}"),
                     HAND_JOINT[:-1] + ", mimic: {joint: elbow}}", bones=FOUR_BONES),
         "skeleton.joints[2].mimic.joint", "structure", "joint 'elbow' is itself a mimic",
         "chained mimics are not supported", id="chained-mimic"),
])
def test_tree_problems(text, path, kind, words, total):
    expect(text, path, kind, *words, total=total)


def test_cycle_through_every_bone_reports_no_root_and_the_cycle():
    text = joint_scene("{name: a, type: fixed, parent: torso, child: humerus}",
                       "{name: b, type: fixed, parent: humerus, child: torso}", bones="[torso, humerus]")
    probs = [p for p in problems_of(text) if p.path.startswith("skeleton")]
    assert [(p.path, p.kind) for p in probs] == [("skeleton", "structure")] * 2, listing(probs)
    assert "found 0: []" in probs[0].message
    assert "cycle through bone 'torso'" in probs[1].message


def test_a_bone_child_of_two_joints_when_the_second_breaks_the_tree():
    text = joint_scene(SHOULDER, "{name: elbow, type: revolute, parent: forearm, child: humerus}")
    probs = problems_of(text)
    assert [p.path for p in probs] == ["skeleton.joints[1].child", "skeleton"], listing(probs)
    assert "already the child of another joint" in probs[0].message
    assert "found 2: ['torso', 'forearm']" in probs[1].message


def test_mimic_of_a_mimic_of_a_plain_joint_is_fine_when_not_chained():
    text = joint_scene(SHOULDER, elbow(mimic="{joint: shoulder}"),
                       HAND_JOINT[:-1] + ", mimic: {joint: shoulder}}", bones=FOUR_BONES)
    joints = load_scene_text(text).skeleton.joints
    assert [j.mimic for j in joints] == [None, "shoulder", "shoulder"]


# ----------------------------------------------------------------------------
# read_muscle: keys, segments, springs, mass, pretension, range, coincident nodes
# ----------------------------------------------------------------------------
M0 = "muscles[0]"
BICEPS_SEGMENTS_3 = "segments: [{tendon: true}, {}, {tendon: true}]\n"


@pytest.mark.parametrize("text, path, kind, words, total", [
    case(scene(SKELETON, muscles(BICEPS.replace("name: biceps\n", ""), BRACHIALIS)), f"{M0}.name",
         "missing_key", "missing required key 'name'", id="muscle-missing-name"),
    case(scene(SKELETON, muscles("name: biceps\n", BRACHIALIS)), f"{M0}.nodes", "missing_key",
         "missing required key 'nodes'", id="muscle-missing-nodes"),
    case(scene(SKELETON, muscles(BICEPS.replace("nodes:", "node:"), BRACHIALIS)), f"{M0}.node",
         "unknown_key", "unknown key 'node'", "did you mean 'nodes'?",
         "(allowed: name, nodes, segments, node_mass, pretension, drag, belly, tendon, mesh, range)",
         total=2, id="muscle-unknown-key"),
    case(scene(SKELETON, muscles(BICEPS, "name: 7\nnodes: []\n")), "muscles[1].name", "type",
         "expected a non-empty string", "found int 7", total=2, id="muscle-name-not-a-string"),
    case(scene(SKELETON, muscles(BICEPS, "name: m\nnodes: []\n")), "muscles[1].nodes", "length",
         "expected at least 2 entries, found 0", id="no-nodes"),
    case(scene(SKELETON, muscles(BICEPS, "name: m\nnodes:\n  - {position: [0, 0, 0], bone: torso}\n")),
         "muscles[1].nodes", "length", "expected at least 2 entries, found 1", id="one-node"),
    case(scene(SKELETON, muscles(BICEPS, "name: m\nnodes: {a: 1}\n")), "muscles[1].nodes", "type",
         "expected a list", "found dict", id="nodes-not-a-list"),
    # segments
    case(muscle_scene("segments: [{}, {}]\n"), f"{M0}.segments", "length",
         "expected one entry per segment (3 for 4 nodes), found 2", id="segments-too-few"),
    case(muscle_scene("segments: [{}, {}, {}, {}]\n"), f"{M0}.segments", "length",
         "expected one entry per segment (3 for 4 nodes), found 4", id="segments-too-many"),
    case(muscle_scene("segments: {tendon: true}\n"), f"{M0}.segments", "type", "expected a list",
         "found dict", id="segments-not-a-list"),
    case(muscle_scene("segments: [{}, tendon, {}]\n"), f"{M0}.segments[1]", "type",
         "expected a mapping", "found str 'tendon'", id="segment-not-a-mapping"),
    case(muscle_scene("segments: [{}, {stifness: 10}, {}]\n"), f"{M0}.segments[1].stifness",
         "unknown_key", "unknown key 'stifness'", "did you mean 'stiffness'?",
         "(allowed: stiffness, damping, tendon)", id="segment-unknown-key"),
    case(muscle_scene("segments: [{damping: -0.1}, {}, {}]\n"), f"{M0}.segments[0].damping", "value",
         "expected a number >= 0.0, found -0.1", id="segment-negative-damping"),
    case(muscle_scene("segments: [{}, {}, {stiffness: 0}]\n"), f"{M0}.segments[2].stiffness", "value",
         "expected a number > 0, found 0", id="segment-zero-stiffness"),
    case(muscle_scene("segments: [{}, {}, {stiffness: stiff}]\n"), f"{M0}.segments[2].stiffness",
         "type", "expected a number", "found str 'stiff'", id="segment-stiffness-not-a-number"),
    case(muscle_scene("segments: [{tendon: 1}, {}, {}]\n"), f"{M0}.segments[0].tendon", "type",
         "expected true or false, found 1", id="segment-tendon-not-a-boolean"),
    # belly and tendon springs
    case(muscle_scene("belly: {stiffness: 5, damping: -1}\n"), f"{M0}.belly.damping", "value",
         "expected a number >= 0.0, found -1", id="belly-negative-damping"),
    case(muscle_scene("belly: {stiffness: -5}\n"), f"{M0}.belly.stiffness", "value",
         "expected a number > 0, found -5", id="belly-negative-stiffness"),
    case(muscle_scene("tendon: {damping: -0.5}\n"), f"{M0}.tendon.damping", "value",
         "expected a number >= 0.0, found -0.5", id="tendon-negative-damping"),
    case(muscle_scene("tendon: {stiffness: .inf}\n"), f"{M0}.tendon.stiffness", "value",
         "expected a finite number, found inf", id="tendon-infinite-stiffness"),
    case(muscle_scene("tendon: 5000\n"), f"{M0}.tendon", "type", "expected a mapping", "found int 5000",
         id="tendon-not-a-mapping"),
    case(muscle_scene("belly: {stiffnes: 5}\n"), f"{M0}.belly.stiffnes", "unknown_key",
         "did you mean 'stiffness'?", "(allowed: stiffness, damping)", id="belly-unknown-key"),
    # scalars
    case(muscle_scene("node_mass: 0\n"), f"{M0}.node_mass", "value", "expected a number > 0, found 0",
         id="zero-node-mass"),
    case(muscle_scene("node_mass: true\n"), f"{M0}.node_mass", "type", "expected a number",
         "found bool True", id="node-mass-boolean"),
    case(muscle_scene("pretension: -0.5\n"), f"{M0}.pretension", "value",
         "expected a number >= 0.0, found -0.5", id="negative-pretension"),
    case(muscle_scene("pretension: '1.0'\n"), f"{M0}.pretension", "type", "expected a number",
         "found str '1.0'", "(YAML reads this as text:", "or drop the quotes)", id="pretension-quoted"),
    # range
    case(muscle_scene("range: {shortening: 1.5}\n"), f"{M0}.range.shortening", "value",
         "expected a number <= 1.0, found 1.5", id="shortening-above-1"),
    case(muscle_scene("range: {lengthening: -0.1}\n"), f"{M0}.range.lengthening", "value",
         "expected a number >= 0.0, found -0.1", id="negative-lengthening"),
    case(muscle_scene("range: {shorten: 0.2}\n"), f"{M0}.range.shorten", "unknown_key",
         "did you mean 'shortening'?", id="range-unknown-key"),
    case(muscle_scene("range: 0.3\n"), f"{M0}.range", "type", "expected a mapping", "found float 0.3",
         id="range-not-a-mapping"),
    # coincident consecutive nodes
    case(scene(SKELETON, muscles(BICEPS.replace("[0.0, -0.2, 0.00]", "[0.0, -0.2, 0.20]"), BRACHIALIS)),
         f"{M0}.nodes[2].position", "value", "coincides with nodes[1] at rest",
         "a segment needs a non-zero rest length", id="coincident-nodes"),
    case(scene(SKELETON, muscles(BICEPS, BRACHIALIS.replace("[0.0, -0.2, -0.03]", "[0.0, -0.2, 0.10]"))),
         "muscles[1].nodes[1].position", "value", "coincides with nodes[0] at rest",
         id="coincident-two-node-muscle"),
])
def test_muscle_problems(text, path, kind, words, total):
    expect(text, path, kind, *words, total=total)


def test_non_consecutive_nodes_may_coincide():
    body = BICEPS.replace("[0.0, -0.2, -0.05]", "[0.0, -0.2, 0.20]")   # node 3 == node 1
    (m, _) = load_scene_text(scene(SKELETON, muscles(body, BRACHIALIS))).muscles
    np.testing.assert_allclose(m.nodes[3].position, m.nodes[1].position)


# ----------------------------------------------------------------------------
# _read_node: position, bone / bones, weights, dynamic, anchor
# ----------------------------------------------------------------------------
N1 = "muscles[0].nodes[1]"


@pytest.mark.parametrize("text, path, kind, words, total", [
    case(node_scene("humerus"), N1, "type", "expected a mapping", "found str 'humerus'", id="not-a-mapping"),
    case(node_scene("{bone: humerus}"), f"{N1}.position", "missing_key", "missing required key 'position'",
         id="missing-position"),
    case(node_scene("{position: [0, 0.2], bone: humerus}"), f"{N1}.position", "length",
         "expected 3 numbers, found 2", id="position-two-numbers"),
    case(node_scene("{position: [0, .nan, 0.2], bone: humerus}"), f"{N1}.position[1]", "value",
         "expected a finite number, found nan", id="position-nan"),
    case(node_scene("{position: [0, -0.2, 0.2], bone: humerus, dinamic: true}"), f"{N1}.dinamic",
         "unknown_key", "unknown key 'dinamic'", "did you mean 'dynamic'?",
         "(allowed: position, bone, bones, dynamic, anchor)", id="unknown-key"),
    case(node_scene("{position: [0, -0.2, 0.2], bone: humerus, bones: {humerus: 1}}"), N1, "structure",
         "expected exactly one of 'bone' (one bone) or 'bones' (bone: weight mapping)",
         id="both-bone-and-bones"),
    case(node_scene("{position: [0, -0.2, 0.2]}"), N1, "structure",
         "expected exactly one of 'bone' (one bone) or 'bones'", id="neither-bone-nor-bones"),
    case(node_scene("{position: [0, -0.2, 0.2], bone: humerous}"), f"{N1}.bone", "reference",
         "unknown bone 'humerous'", "did you mean 'humerus'?", id="misspelt-bone"),
    case(node_scene("{position: [0, -0.2, 0.2], bone: scapula}"), f"{N1}.bone", "reference",
         "unknown bone 'scapula'", id="unknown-bone-without-suggestion"),
    case(node_scene("{position: [0, -0.2, 0.2], bone: [humerus]}"), f"{N1}.bone", "type",
         "expected a non-empty string", "found list ['humerus']", id="bone-not-a-string"),
    case(node_scene("{position: [0, -0.2, 0.2], bones: humerus}"), f"{N1}.bones", "type",
         "expected a mapping", "found str 'humerus'", id="bones-not-a-mapping"),
    case(node_scene("{position: [0, -0.2, 0.2], bones: {}}"), f"{N1}.bones", "length",
         "expected at least one bone: weight entry", id="bones-empty"),
    case(node_scene("{position: [0, -0.2, 0.2], bones: {humerus: 0, forearm: 0}}"), f"{N1}.bones",
         "value", "expected weights with a positive sum, found 0.0", id="weights-zero-sum"),
    case(node_scene("{position: [0, -0.2, 0.2], bones: {humerus: -1, forearm: 2}}"),
         f"{N1}.bones.humerus", "value", "expected a number >= 0.0, found -1", id="negative-weight"),
    case(node_scene("{position: [0, -0.2, 0.2], bones: {humerus: half, forearm: 1}}"),
         f"{N1}.bones.humerus", "type", "expected a number", "found str 'half'", id="weight-not-a-number"),
    case(node_scene("{position: [0, -0.2, 0.2], bones: {humerous: 1, forearm: 1}}"),
         f"{N1}.bones.humerous", "reference", "unknown bone 'humerous'", "did you mean 'humerus'?",
         id="misspelt-bone-in-weights"),
    case(node_scene("{position: [0, -0.2, 0.2], bone: humerus, dynamic: 1}"), f"{N1}.dynamic", "type",
         "expected true or false, found 1", id="dynamic-not-a-boolean"),
    case(node_scene("{position: [0, -0.2, 0.2], bone: humerus, anchor: -10}"), f"{N1}.anchor", "value",
         "expected a number >= 0.0, found -10", id="negative-anchor"),
])
def test_node_problems(text, path, kind, words, total):
    expect(text, path, kind, *words, total=total)


def test_node_values_are_read():
    text = node_scene("{position: [0, -0.2, 0.2], bones: {humerus: 2, forearm: 0, torso: 2},"
                      " dynamic: false, anchor: 50}")
    node = load_scene_text(text).muscles[0].nodes[1]
    assert node.bones == {"humerus": 0.5, "torso": 0.5}   # zero weights dropped, sum 1
    assert node.dynamic is False and node.anchor == 50.0
    inner = load_scene_text(scene(SKELETON, muscles(BICEPS, BRACHIALIS))).muscles[0].nodes[1]
    assert inner.dynamic is True                  # inner nodes are dynamic by default


# ----------------------------------------------------------------------------
# _read_mesh
# ----------------------------------------------------------------------------
MESH = f"{M0}.mesh"


@pytest.mark.parametrize("text, path, kind, words, total", [
    case(muscle_scene("mesh: fusiform\n"), MESH, "type", "expected a mapping", "found str 'fusiform'",
         id="not-a-mapping"),
    case(muscle_scene("mesh: {ring: 8}\n"), f"{MESH}.ring", "unknown_key", "unknown key 'ring'",
         "did you mean 'rings'?", id="unknown-key"),
    case(muscle_scene("mesh: {profile: fusiform, file: biceps.obj}\n"), MESH, "structure",
         "expected one of 'profile' or 'file', found both", id="profile-and-file"),
    case(muscle_scene("mesh: {file: meshes/biceps.obj}\n"), f"{MESH}.file", "file",
         "file not found: 'meshes/biceps.obj'", id="file-not-found"),
    case(muscle_scene("mesh: {file: ''}\n"), f"{MESH}.file", "type", "expected a non-empty string",
         id="file-empty-name"),
    case(muscle_scene("mesh: {profile: fusifrom}\n"), f"{MESH}.profile", "value",
         "unknown value 'fusifrom'", "did you mean 'fusiform'?", "(expected one of: fusiform, cylinder)",
         id="unknown-profile"),
    case(muscle_scene("mesh: {rings: 1}\n"), f"{MESH}.rings", "value", "expected a number >= 2, found 1",
         id="rings-below-minimum"),
    case(muscle_scene("mesh: {rings: 5000}\n"), f"{MESH}.rings", "value",
         "expected a number <= 4096, found 5000", id="rings-above-maximum"),
    case(muscle_scene("mesh: {rings: 12.5}\n"), f"{MESH}.rings", "type", "expected an integer",
         "found float 12.5", id="rings-not-an-integer"),
    case(muscle_scene("mesh: {sides: 2}\n"), f"{MESH}.sides", "value", "expected a number >= 3, found 2",
         id="sides-below-minimum"),
    case(muscle_scene("mesh: {belly_radius: 0}\n"), f"{MESH}.belly_radius", "value",
         "expected a number > 0, found 0", id="zero-belly-radius"),
    case(muscle_scene("mesh: {tendon_radius: -0.001}\n"), f"{MESH}.tendon_radius", "value",
         "expected a number > 0, found -0.001", id="negative-tendon-radius"),
])
def test_mesh_problems(text, path, kind, words, total):
    expect(text, path, kind, *words, total=total)


@pytest.mark.parametrize("name", ["biceps.txt", "biceps.dae", "biceps"])
def test_mesh_file_with_wrong_extension(tmp_path, name):
    (tmp_path / name).write_text("not a mesh\n")
    ext = pathlib.Path(name).suffix
    expect(muscle_scene(f"mesh: {{file: {name}}}\n"), f"{MESH}.file", "value",
           "expected an .obj, .stl or .ply file", f"found '{ext}'", base_dir=str(tmp_path))


@pytest.mark.parametrize("name", ["biceps.obj", "meshes/biceps.STL", "biceps.ply"])
def test_mesh_file_is_resolved_against_base_dir(tmp_path, name):
    (tmp_path / "meshes").mkdir()
    write_mesh(tmp_path / name)
    mesh = load_scene_text(muscle_scene(f"mesh: {{file: {name}, rings: 8}}\n"),
                           base_dir=str(tmp_path)).muscles[0].mesh
    assert mesh.profile is None
    assert mesh.file == str(tmp_path / name) and pathlib.Path(mesh.file).is_absolute()
    assert (mesh.rings, mesh.sides) == (8, 16)


def test_mesh_file_arrays_are_loaded_by_the_reader(tmp_path):
    """The reader fills the spec with the mesh's arrays; the core compiles them without
    opening the file again (it is gone when the scene is built)."""
    from muscle_ros.model.scene import Scene as CoreScene
    write_mesh(tmp_path / "biceps.stl")
    spec = load_scene_text(muscle_scene("mesh: {file: biceps.stl}\n"), base_dir=str(tmp_path))
    mesh = spec.muscles[0].mesh
    assert mesh.vertices.shape == (4, 3) and mesh.vertices.dtype == np.float64
    assert mesh.triangles.shape == (4, 3) and mesh.triangles.dtype.kind == "i"
    np.testing.assert_allclose(np.sort(mesh.vertices, axis=0), np.sort(TETRA_V, axis=0))
    assert not mesh.vertices.flags.writeable
    (tmp_path / "biceps.stl").unlink()
    scene = CoreScene(spec)
    assert scene.model.meshes.vert_num[0] == 4 and scene.model.meshes.closed[0]


@pytest.mark.parametrize("name, content, words", [
    ("biceps.stl", "not a mesh\n", "cannot use mesh file 'biceps.stl'"),
    ("biceps.obj", "# a comment and no faces\n", "no triangles"),
    ("biceps.obj", "v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n", "non-finite"),
])
def test_unusable_mesh_file_is_a_problem_at_its_path(tmp_path, name, content, words):
    (tmp_path / name).write_text(content)
    expect(muscle_scene(f"mesh: {{file: {name}}}\n"), f"{MESH}.file", "file",
           "cannot use mesh file", words, base_dir=str(tmp_path))


def test_core_refuses_a_mesh_file_spec_without_arrays():
    """A MeshSpec naming a file but carrying no arrays (not read through io) is refused
    with the reason, not opened by the core."""
    spec = load_scene_text(scene())
    spec.muscles[0].mesh = MeshSpec(None, file="/nowhere/biceps.obj")
    from muscle_ros.model.scene import Scene as CoreScene
    with pytest.raises(ValueError, match="was not loaded"):
        CoreScene(spec)


def test_mesh_values_are_read():
    mesh = load_scene_text(muscle_scene("mesh: {profile: cylinder, belly_radius: 0.02, "
                                        "tendon_radius: 0.004, rings: 2, sides: 3}\n")).muscles[0].mesh
    assert mesh == MeshSpec("cylinder", None, 0.02, 0.004, 2, 3)


# ----------------------------------------------------------------------------
# read_field
# ----------------------------------------------------------------------------
def field(base=ELLIPSOID, **changes):
    """``base`` field (flow style) with keys replaced/added; value None removes the key."""
    import yaml
    d = yaml.safe_load(base)
    for k, v in changes.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = yaml.safe_load(v)
    return yaml.safe_dump(d, default_flow_style=True, sort_keys=False).strip()


F0 = "fields[0]"


@pytest.mark.parametrize("text, path, kind, words, total", [
    case(field_scene("ribs"), F0, "type", "expected a mapping", "found str 'ribs'", id="not-a-mapping"),
    case(field_scene(field(centre=None)), f"{F0}.centre", "missing_key", "missing required key 'centre'",
         id="missing-centre"),
    case(field_scene(field(bone=None)), f"{F0}.bone", "missing_key", "missing required key 'bone'",
         id="missing-bone"),
    case(field_scene(field(radious="0.1")), f"{F0}.radious", "unknown_key", "unknown key 'radious'",
         "did you mean 'radius'?", id="unknown-key"),
    case(field_scene(field(shape="elipsoid")), f"{F0}.shape", "value", "unknown value 'elipsoid'",
         "did you mean 'ellipsoid'?", "(expected one of: ellipsoid, metaball, capsule)", id="unknown-shape"),
    case(field_scene(field(effect="repell")), f"{F0}.effect", "value", "unknown value 'repell'",
         "did you mean 'repel'?", "(expected one of: repel, attract)", id="unknown-effect"),
    case(field_scene(field(bone="humerous")), f"{F0}.bone", "reference", "unknown bone 'humerous'",
         "did you mean 'humerus'?", id="unknown-bone"),
    case(field_scene(field(centre="[0, 0]")), f"{F0}.centre", "length", "expected 3 numbers, found 2",
         id="centre-two-numbers"),
    case(field_scene(field(rpy="[0, 0, .inf]")), f"{F0}.rpy[2]", "value",
         "expected a finite number, found inf", id="rpy-infinite"),
    # capsule
    case(field_scene(field(CAPSULE, radius=None, half_length=None, radii="[0.02, 0.02, 0.1]")),
         f"{F0}.radii", "structure", "a capsule takes 'radius' and 'half_length', not 'radii'",
         total=3, id="capsule-with-radii"),
    case(field_scene(field(CAPSULE, radius=None, half_length=None, radii="[0.02, 0.02, 0.1]")),
         f"{F0}.radius", "missing_key", "missing required key 'radius' for a capsule",
         total=3, id="capsule-with-radii-so-radius-missing"),
    case(field_scene(field(CAPSULE, radius=None, half_length=None, radii="[0.02, 0.02, 0.1]")),
         f"{F0}.half_length", "missing_key", "missing required key 'half_length' for a capsule",
         total=3, id="capsule-with-radii-so-half-length-missing"),
    case(field_scene(field(CAPSULE, half_length=None)), f"{F0}.half_length", "missing_key",
         "missing required key 'half_length' for a capsule", id="capsule-missing-half-length"),
    case(field_scene(field(CAPSULE, radius="0")), f"{F0}.radius", "value", "expected a number > 0, found 0",
         id="capsule-zero-radius"),
    case(field_scene(field(CAPSULE, half_length="-0.1")), f"{F0}.half_length", "value",
         "expected a number >= 0.0, found -0.1", id="capsule-negative-half-length"),
    # ellipsoid, metaball
    case(field_scene(field(radii=None)), f"{F0}.radii", "missing_key",
         "missing required key 'radii' for an ellipsoid", id="ellipsoid-missing-radii"),
    case(field_scene(field(radius="0.1")), f"{F0}.radius", "structure",
         "an ellipsoid takes 'radii', not 'radius'", id="ellipsoid-with-radius"),
    case(field_scene(field(shape="metaball", half_length="0.1")), f"{F0}.half_length", "structure",
         "takes 'radii', not 'half_length'", id="metaball-with-half-length"),
    case(field_scene(field(radii="[0.1, 0, 0.2]")), f"{F0}.radii", "value",
         "expected three radii > 0, found [0.1, 0.0, 0.2]", id="zero-radius"),
    case(field_scene(field(radii="[0.1, 0.1, -0.2]")), f"{F0}.radii", "value",
         "expected three radii > 0, found [0.1, 0.1, -0.2]", id="negative-radius"),
    case(field_scene(field(radii="[0.1, 0.1]")), f"{F0}.radii", "length", "expected 3 numbers, found 2",
         id="radii-two-numbers"),
    # strength, influence, muscles
    case(field_scene(field(strength="0")), f"{F0}.strength", "value", "expected a number > 0, found 0",
         id="zero-strength"),
    case(field_scene(field(influence="-0.01")), f"{F0}.influence", "value",
         "expected a number > 0, found -0.01", id="negative-influence"),
    case(field_scene(field(muscles="[brachialis, bicep]")), f"{F0}.muscles[1]", "reference",
         "unknown muscle 'bicep'", "did you mean 'biceps'?", id="unknown-muscle"),
    case(field_scene(field(muscles="[]")), f"{F0}.muscles", "length", "expected at least 1 entries, found 0",
         id="muscles-empty"),
    case(field_scene(field(muscles="biceps")), f"{F0}.muscles", "type", "expected a list",
         "found str 'biceps'", id="muscles-not-a-list"),
    case(field_scene(field(muscles="[3]")), f"{F0}.muscles[0]", "type", "expected a non-empty string",
         "found int 3", id="muscle-name-not-a-string"),
])
def test_field_problems(text, path, kind, words, total):
    expect(text, path, kind, *words, total=total)


def test_field_values_are_read():
    ribs, bone = load_scene_text(field_scene(
        ELLIPSOID, field(CAPSULE, effect="attract", muscles="[biceps]", strength="200",
                         influence="0.01", rpy="[0, 0.5, 0]"))).fields
    assert (ribs.name, ribs.shape, ribs.effect, ribs.bone) == ("ribs", "ellipsoid", "repel", "torso")
    np.testing.assert_allclose(ribs.radii, [0.1, 0.08, 0.2])
    np.testing.assert_allclose(ribs.centre, [0, 0, 0.3])
    np.testing.assert_allclose(ribs.rpy, [0, 0, 0])
    assert (ribs.strength, ribs.influence, ribs.muscles) == (1.0e4, 0.005, None)   # defaults
    np.testing.assert_allclose(bone.radii, [0.02, 0.02, 0.12])                      # (r, r, half)
    assert (bone.shape, bone.effect, bone.strength, bone.influence) == ("capsule", "attract", 200.0, 0.01)
    assert bone.muscles == ["biceps"]
    np.testing.assert_allclose(bone.rpy, [0, 0.5, 0])


def test_a_field_may_name_a_muscle_that_has_problems_of_its_own():
    # The field's reference is checked against every muscle name in the document.
    body = BICEPS + "node_mass: 0\n"
    probs = problems_of(scene(SKELETON, muscles(body, BRACHIALIS),
                              "fields:\n  - " + field(muscles="[biceps]") + "\n"))
    assert [p.path for p in probs] == ["muscles[0].node_mass"], listing(probs)


# ----------------------------------------------------------------------------
# read_solver
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("text, path, kind, words, total", [
    case(solver_scene("dynamic"), "solver", "type", "expected a mapping", "found str 'dynamic'",
         id="not-a-mapping"),
    case(solver_scene("{tolerence: 1.0e-6}"), "solver.tolerence", "unknown_key", "unknown key 'tolerence'",
         "did you mean 'tolerance'?", "(allowed: mode, tolerance, max_iterations, time_step, max_gap, gravity)",
         id="unknown-key"),
    case(solver_scene("{mode: dynamc}"), "solver.mode", "value", "unknown value 'dynamc'",
         "did you mean 'dynamic'?", "(expected one of: quasi_static, dynamic)", id="unknown-mode"),
    case(solver_scene("{mode: quasistatic}"), "solver.mode", "value", "did you mean 'quasi_static'?",
         id="unknown-mode-quasistatic"),
    case(solver_scene("{time_step: 1.5}"), "solver.time_step", "value",
         "expected a time step in [1e-05, 0.1] s, found 1.5", id="time-step-above-range"),
    case(solver_scene("{time_step: 0}"), "solver.time_step", "value",
         "expected a time step in [1e-05, 0.1] s, found 0", id="zero-time-step"),
    case(solver_scene("{time_step: 1.0e-300}"), "solver.time_step", "value",
         "expected a time step in [1e-05, 0.1] s, found 1e-300", id="tiny-time-step"),
    case(solver_scene("{time_step: 1.0e-7}"), "solver.time_step", "value",
         "expected a time step in [1e-05, 0.1] s, found 1e-07", id="time-step-below-range"),
    case(solver_scene("{tolerance: 0.0}"), "solver.tolerance", "value", "expected a number > 0, found 0.0",
         id="zero-tolerance"),
    case(solver_scene("{tolerance: 1e-6}"), "solver.tolerance", "type", "expected a number",
         "found str '1e-6'", "(YAML reads this as text:", id="tolerance-yaml11-exponent-is-a-string"),
    case(solver_scene("{max_iterations: 0}"), "solver.max_iterations", "value",
         "expected a number >= 1, found 0", id="zero-iterations"),
    case(solver_scene("{max_iterations: 20000}"), "solver.max_iterations", "value",
         "expected a number <= 10000, found 20000", id="too-many-iterations"),
    case(solver_scene("{max_iterations: 30.0}"), "solver.max_iterations", "type", "expected an integer",
         "found float 30.0", id="iterations-float"),
    case(solver_scene("{max_iterations: true}"), "solver.max_iterations", "type", "expected an integer",
         "found bool True", id="iterations-boolean"),
    case(solver_scene("{max_gap: -1}"), "solver.max_gap", "value", "expected a number > 0, found -1",
         id="negative-max-gap"),
    case(solver_scene("{gravity: [0, -9.81]}"), "solver.gravity", "length", "expected 3 numbers, found 2",
         id="gravity-two-numbers"),
    case(solver_scene("{gravity: -9.81}"), "solver.gravity", "type", "expected a list of 3 numbers",
         "found float -9.81", id="gravity-not-a-list"),
    case(solver_scene("{gravity: [0, 0, .nan]}"), "solver.gravity[2]", "value",
         "expected a finite number, found nan", id="gravity-nan"),
])
def test_solver_problems(text, path, kind, words, total):
    expect(text, path, kind, *words, total=total)


def test_solver_values_are_read():
    s = load_scene_text(solver_scene("{mode: dynamic, tolerance: 1.0e-8, max_iterations: 100, "
                                     "time_step: 0.1, max_gap: 0.05, gravity: [0, 0, -9.81]}")).solver
    assert (s.mode, s.tolerance, s.max_iterations, s.time_step, s.max_gap) == (
        "dynamic", 1.0e-8, 100, 0.1, 0.05)
    for text, step in (("1.0e-5", 1.0e-5), ("0.002", 0.002), ("0.1", 0.1)):   # ends included
        assert load_scene_text(solver_scene(f"{{time_step: {text}}}")).solver.time_step == step
    assert isinstance(s.max_iterations, int)
    np.testing.assert_allclose(s.gravity, [0, 0, -9.81])
    assert load_scene_text(solver_scene("{gravity: null}")).solver.gravity is None
    assert load_scene_text(solver_scene("{}")).solver == SolverSpec()


# ----------------------------------------------------------------------------
# Several problems together in one SceneError
# ----------------------------------------------------------------------------
def test_every_problem_of_a_document_is_reported_together():
    text = dedent("""\
        frame_id: world
        skeleton:
          bones: [torso, humerus, forearm, torso]
          joints:
            - {name: shoulder, type: revolute, parent: torso, child: humerus}
            - {name: elbow, type: revolute, parent: humerus, child: forearm,
               limit: {lower: 2, upper: 1}, mimic: {joint: shouldr}}
          rest: {elbw: 0.5}
        muscles:
          - name: biceps
            nodes:
              - {position: [0, 0, 0.4], bone: torso}
              - {position: [0, 0, 0.2], bone: humerous}
              - {position: [0, 0, 0.0], bone: forearm, anchor: -1}
            segments: [{}, {damping: -1}]
          - name: biceps
            nodes:
              - {position: [0, 0, 0.1], bone: humerus}
              - {position: [0, 0, 0.1], bone: forearm}
        fields:
          - {name: ribs, shape: capsule, effect: repel, bone: torso, centre: [0, 0, 0.3], radii: [1, 1, 1]}
        solver: {mode: dynamc, time_step: 2}
        colour: red
        """)
    with pytest.raises(SceneError) as info:
        load_scene_text(text, source="many.yaml")
    got = [(p.path, p.kind) for p in info.value.problems]
    assert got == [
        ("colour", "unknown_key"),
        ("skeleton.bones[3]", "duplicate"),
        ("skeleton.joints[1].limit", "value"),
        ("skeleton.joints[1].mimic.joint", "reference"),
        ("skeleton.rest.elbw", "unknown_key"),
        ("muscles[0].nodes[1].bone", "reference"),
        ("muscles[0].nodes[2].anchor", "value"),
        ("muscles[0].segments[1].damping", "value"),
        ("muscles[1].nodes[1].position", "value"),
        ("muscles[1].name", "duplicate"),
        ("fields[0].radii", "structure"),
        ("fields[0].radius", "missing_key"),
        ("fields[0].half_length", "missing_key"),
        ("solver.mode", "value"),
        ("solver.time_step", "value"),
    ], listing(info.value.problems)
    err = info.value
    assert len(err.problems) == 15
    lines = str(err).splitlines()
    assert lines[0] == "many.yaml: 15 problem(s) in scene"
    assert len(lines) == 16
    assert lines[6] == "  muscles[0].nodes[1].bone: unknown bone 'humerous'; did you mean 'humerus'?"
    assert lines[4] == "  skeleton.joints[1].mimic.joint: unknown joint 'shouldr'; did you mean 'shoulder'?"
    assert all(line.startswith("  ") for line in lines[1:])


# ----------------------------------------------------------------------------
# Valid defaults
# ----------------------------------------------------------------------------
MINIMAL = dedent("""\
    skeleton:
      bones: [torso, humerus]
      joints:
        - {name: shoulder, type: revolute, parent: torso, child: humerus}
    muscles:
      - name: deltoid
        nodes:
          - {position: [0, 0, 0.4], bone: torso}
          - {position: [0, 0.05, 0.3], bones: {torso: 1, humerus: 3}}
          - {position: [0, 0.05, 0.2], bones: {humerus: 0.2}}
          - {position: [0, 0, 0.1], bone: humerus}
    """)


def test_minimal_scene_defaults():
    spec = load_scene_text(MINIMAL)
    assert spec.frame_id == "world"
    assert spec.source is None
    assert spec.fields == []
    assert spec.solver == SolverSpec()
    assert (spec.solver.mode, spec.solver.tolerance, spec.solver.max_iterations,
            spec.solver.time_step, spec.solver.max_gap, spec.solver.gravity) == (
        "quasi_static", 1e-4, 60, 0.002, 0.1, None)
    sk = spec.skeleton
    assert (sk.bones, sk.rest, sk.source) == (["torso", "humerus"], {}, "scene")
    (j,) = sk.joints
    np.testing.assert_array_equal(j.xyz, [0, 0, 0])
    np.testing.assert_array_equal(j.rpy, [0, 0, 0])
    np.testing.assert_array_equal(j.axis, [1, 0, 0])
    assert (j.lower, j.upper, j.mimic, j.multiplier, j.offset) == (-math.inf, math.inf, None, 1.0, 0.0)
    (m,) = spec.muscles
    assert m.name == "deltoid"
    assert [n.dynamic for n in m.nodes] == [False, True, True, False]   # inner dynamic, ends not
    assert [n.anchor for n in m.nodes] == [0.0] * 4
    assert [n.bones for n in m.nodes] == [{"torso": 1.0}, {"torso": 0.25, "humerus": 0.75},
                                          {"humerus": 1.0}, {"humerus": 1.0}]
    for n in m.nodes:
        assert math.isclose(sum(n.bones.values()), 1.0)
        assert n.position.shape == (3,) and n.position.dtype == float
    assert m.segments == [SegmentSpec(5.0, 0.01, False)] * 3          # belly defaults
    assert (m.node_mass, m.pretension, m.shortening, m.lengthening) == (0.01, 1.0, 0.3, 0.3)
    assert m.mesh == MeshSpec()
    assert (m.mesh.profile, m.mesh.file, m.mesh.belly_radius, m.mesh.tendon_radius,
            m.mesh.rings, m.mesh.sides) == ("fusiform", None, 0.01, 0.003, 24, 16)


def test_two_node_muscle_has_no_dynamic_node():
    spec = load_scene_text(scene())
    assert [n.dynamic for n in spec.muscles[1].nodes] == [False, False]


def test_frame_id_is_read():
    assert load_scene_text("frame_id: base_link\n" + MINIMAL).frame_id == "base_link"


def test_tendon_segments_get_the_tendon_stiffness():
    spec = load_scene_text(MINIMAL.replace("name: deltoid\n", "name: deltoid\n    "
                                           "segments: [{tendon: true}, {}, {tendon: true, stiffness: 800}]\n"))
    assert spec.muscles[0].segments == [SegmentSpec(5.0e3, 0.01, True), SegmentSpec(5.0, 0.01, False),
                                        SegmentSpec(800.0, 0.01, True)]
    text = MINIMAL.replace("name: deltoid\n", dedent("""\
        name: deltoid
            belly: {stiffness: 12, damping: 0.2}
            tendon: {stiffness: 2000, damping: 0.5}
            segments: [{tendon: true}, {damping: 0.3}, {tendon: false}]
        """))
    segs = load_scene_text(text).muscles[0].segments
    assert segs == [SegmentSpec(2000.0, 0.5, True), SegmentSpec(12.0, 0.3, False),
                    SegmentSpec(12.0, 0.2, False)]
    # without 'segments' every segment is belly, with the belly spring
    text = MINIMAL.replace("name: deltoid\n", "name: deltoid\n    belly: {stiffness: 7}\n")
    assert load_scene_text(text).muscles[0].segments == [SegmentSpec(7.0, 0.01, False)] * 3


def test_muscle_values_are_read():
    text = MINIMAL.replace("name: deltoid\n", "name: deltoid\n    node_mass: 0.02\n    pretension: 0\n"
                                              "    range: {shortening: 1, lengthening: 2}\n")
    m = load_scene_text(text).muscles[0]
    assert (m.node_mass, m.pretension, m.shortening, m.lengthening) == (0.02, 0.0, 1.0, 2.0)


# ----------------------------------------------------------------------------
# load_scene_file
# ----------------------------------------------------------------------------
def test_load_scene_file_missing(tmp_path):
    path = tmp_path / "nope.yaml"
    with pytest.raises(SceneError) as info:
        load_scene_file(path)
    (p,) = info.value.problems
    assert (p.path, p.kind) == ("", "file")
    assert p.message == "cannot read scene file: No such file or directory"
    assert info.value.source == str(path)
    assert str(info.value) == f"{path}: 1 problem(s) in scene\n  cannot read scene file: No such file or directory"


def test_load_scene_file_directory(tmp_path):
    with pytest.raises(SceneError) as info:
        load_scene_file(tmp_path)
    (p,) = info.value.problems
    assert (p.path, p.kind) == ("", "file")
    assert "cannot read scene file" in p.message and "directory" in p.message


def test_load_scene_file_resolves_relative_paths_against_its_folder(tmp_path, monkeypatch):
    (tmp_path / "scenes" / "meshes").mkdir(parents=True)
    write_mesh(tmp_path / "scenes" / "meshes" / "biceps.obj")
    (tmp_path / "scenes" / "arm.yaml").write_text(
        muscle_scene("mesh: {file: meshes/biceps.obj}\n"), encoding="utf-8")
    monkeypatch.chdir(tmp_path)               # the scene's folder, not the cwd, is the base
    spec = load_scene_file("scenes/arm.yaml")
    assert spec.source == "scenes/arm.yaml"
    assert spec.muscles[0].mesh.file == str(tmp_path / "scenes" / "meshes" / "biceps.obj")
    spec = load_scene_file(pathlib.Path("scenes/arm.yaml"))
    assert spec.muscles[0].mesh.file == str(tmp_path / "scenes" / "meshes" / "biceps.obj")


def test_load_scene_file_errors_name_the_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(node_scene("{position: [0, -0.2, 0.2], bone: humerous}"), encoding="utf-8")
    with pytest.raises(SceneError) as info:
        load_scene_file(path)
    assert info.value.source == str(path)
    assert str(info.value).startswith(f"{path}: 1 problem(s) in scene\n"
                                      "  muscles[0].nodes[1].bone: unknown bone 'humerous'")


def test_scene_files_in_test_data_are_valid():
    """Fixture scenes under test/data/scenes (also used by test_cli_check.py) load."""
    folder = pathlib.Path(__file__).resolve().parent / "data" / "scenes"
    files = sorted(folder.glob("*.yaml"))
    assert files, folder
    for f in files:
        if f.name.startswith("bad_"):
            with pytest.raises(SceneError):
                load_scene_file(f)
        else:
            load_scene_file(f)


# ----------------------------------------------------------------------------
# errors.py
# ----------------------------------------------------------------------------
def test_problem_str_and_suggest():
    assert str(Problem("a.b", "msg", "value")) == "a.b: msg"
    assert str(Problem("", "msg", "file")) == "msg"
    assert suggest("humerous", ["torso", "humerus"]) == "; did you mean 'humerus'?"
    assert suggest("zzz", ["torso", "humerus"]) == ""
    err = SceneError([Problem("x", "m", "value")])
    assert isinstance(err, ValueError)
    assert str(err) == "1 problem(s) in scene\n  x: m"


# ----------------------------------------------------------------------------
# Bugs found by these tests, now fixed: each pins the fix
# ----------------------------------------------------------------------------
def test_mimic_path_after_a_broken_joint_names_the_document_index():
    text = joint_scene(elbow(name="broken", type="revolut", parent="torso", child="humerus"),
                       "{name: shoulder, type: revolute, parent: torso, child: humerus}",
                       elbow(mimic="{joint: shouldr}"))
    probs = problems_of(text)
    assert "skeleton.joints[2].mimic.joint" in [p.path for p in probs], listing(probs)


def test_child_of_two_joints_path_after_a_broken_joint_names_the_document_index():
    text = joint_scene(elbow(name="broken", type="revolut"), SHOULDER,
                       "{name: again, type: revolute, parent: torso, child: humerus}")
    probs = problems_of(text)
    assert "skeleton.joints[2].child" in [p.path for p in probs], listing(probs)


def test_a_misspelt_joint_type_is_the_only_problem():
    probs = problems_of(joint_scene(SHOULDER, elbow(type="revolut")))
    assert [p.path for p in probs] == [f"{J1}.type"], listing(probs)


def test_two_nameless_joints_are_not_duplicates():
    probs = problems_of(joint_scene(elbow(name=None, parent="torso", child="humerus"), elbow(name=None)))
    assert not [p for p in probs if p.kind == "duplicate"], listing(probs)


def test_self_mimic_is_reported_once():
    probs = problems_of(joint_scene(SHOULDER, elbow(mimic="{joint: elbow}")))
    assert [(p.path, p.kind) for p in probs] == [(f"{J1}.mimic.joint", "value")], listing(probs)


def test_a_misspelt_weighted_bone_is_one_problem():
    probs = problems_of(node_scene("{position: [0, -0.2, 0.2], bones: {humerous: 1}}"))
    assert len(probs) == 1, listing(probs)


def test_a_non_utf8_scene_file_is_a_scene_error(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(("frame_id: caf\u00e9\n" + scene()).encode("latin-1"))
    with pytest.raises(SceneError) as info:
        load_scene_file(path)
    assert info.value.problems[0].kind in ("file", "syntax")


def test_the_yaml_number_hint_fits_the_text():
    p = expect(solver_scene("{tolerance: 1e-6}"), "solver.tolerance", "type", "(YAML reads this as text")
    assert "with a sign" not in p.message         # 1e-6 already has one
    assert "1.0e-6" in p.message or "decimal point" in p.message


# ----------------------------------------------------------------------------
# Hostile documents: each gives a SceneError at its document path, with a short
# message (the causes found by mutating the bundled scene; test_scene_fuzz.py
# generates more of them)
# ----------------------------------------------------------------------------
M0N0 = "muscles[0].nodes[0]"


def bomb(levels: int, fan: int = 9) -> str:
    """One flow node that aliases expand to ``fan ** (levels + 1)`` scalars."""
    node = "&a0 [" + ", ".join(["lol"] * fan) + "]"
    for i in range(1, levels + 1):
        node = f"&a{i} [" + ", ".join([node] + [f"*a{i - 1}"] * (fan - 1)) + "]"
    return node


def test_a_400_digit_integer_is_not_a_finite_number():
    text = scene().replace("[0.0, -0.2, 0.40]", "[1" + "0" * 400 + ", -0.2, 0.40]", 1)
    expect(text, f"{M0N0}.position[0]", "value", "expected a finite number",
           "<an integer of 401 digits>")


def test_an_integer_python_cannot_build_is_a_syntax_problem_at_its_line():
    text = scene().replace("[0.0, -0.2, 0.40]", "[1" + "0" * 5000 + ", -0.2, 0.40]", 1)
    (p,) = problems_of(text)
    assert p.kind == "syntax" and re.fullmatch(r"line \d+, column \d+", p.path), p
    assert "cannot read this value" in p.message and len(p.message) < 200


@pytest.mark.parametrize("where, text, path", [
    ("top", "? [a, b]\n: 1\n" + scene(), "(top level)"),
    ("muscle", scene().replace("  - name: biceps\n", "  - name: biceps\n    ? {a: 1}\n    : 1\n", 1),
     "muscles[0]"),
], ids=["top", "muscle"])
def test_a_mapping_key_that_is_a_list_or_mapping_is_refused_at_its_path(where, text, path):
    (p,) = problems_of(text)
    assert (p.path, p.kind) == (path, "type"), p
    assert "a mapping key must be a name or a number, found a" in p.message


def test_nesting_1000_deep_is_refused_at_its_path():
    (p,) = problems_of("frame_id: " + "[" * 1000 + "]" * 1000 + "\n" + scene())
    assert p.kind == "structure" and p.path.startswith("frame_id[0][0]"), p
    assert "nested deeper than 32 levels" in p.message


@pytest.mark.parametrize("key, text", [
    ("frame_id", None),
    ("skeleton.bones", SKELETON.replace("[torso, humerus, forearm]", "BOMB")),
    ("solver.mode", "solver: {mode: BOMB}\n"),
    ("fields[0].muscles", "fields:\n  - {name: f, shape: ellipsoid, effect: repel, bone: torso, "
                          "centre: [0, 0, 0], radii: [1, 1, 1], muscles: BOMB}\n"),
])
def test_an_alias_bomb_is_refused_at_its_path_with_a_short_message(key, text):
    big = bomb(9)                                           # 9**10 values in 600 bytes
    if key == "frame_id":
        doc = f"frame_id: {big}\n" + scene()
    elif key == "skeleton.bones":
        doc = scene(text.replace("BOMB", big))
    else:
        doc = scene(SKELETON, MUSCLES, text.replace("BOMB", big))
    with pytest.raises(SceneError) as info:
        load_scene_text(doc)
    (p,) = info.value.problems
    assert p.kind == "structure" and p.path.startswith(key), p
    assert "aliases expand the document to more than 100000 values" in p.message
    assert len(str(info.value)) < 500


@pytest.mark.parametrize("key, text, path", [
    ("skeleton.bones", None, "skeleton.bones[0]"),
    ("solver.mode", "solver: {mode: BOMB}\n", "solver.mode"),
    ("fields[0].muscles", "fields:\n  - {name: f, shape: ellipsoid, effect: repel, bone: torso, "
                          "centre: [0, 0, 0], radii: [1, 1, 1], muscles: BOMB}\n",
     "fields[0].muscles[0]"),
])
def test_a_value_aliases_make_large_is_shown_in_a_few_characters(key, text, path):
    """Below the alias limit (9**5 values) the document is read, and each problem
    shows at most 60 characters of what it found."""
    small = bomb(4)
    doc = scene(SKELETON.replace("[torso, humerus, forearm]", small)) if text is None else \
        scene(SKELETON, MUSCLES, text.replace("BOMB", small))
    probs = problems_of(doc)
    hits = [p for p in probs if p.path == path]
    assert hits and "found list [[[" in hits[0].message, listing(probs)
    assert max(len(p.message) for p in probs) < 200


def test_a_value_that_contains_itself_is_refused():
    (p,) = problems_of("frame_id: &x [1, *x]\n" + scene())
    assert (p.path, p.kind) == ("frame_id[1]", "structure"), p
    assert "inside the collection &x it names" in p.message


def test_plain_aliases_still_work():
    text = scene().replace("{position: [0.0, -0.2, 0.40], bone: torso}",
                           "&origin {position: [0.0, -0.2, 0.40], bone: torso}")
    text += "fields:\n  - {name: f, shape: ellipsoid, effect: repel, bone: torso, centre: [0, 0, 0]," \
            " radii: &r [0.01, 0.01, 0.01]}\n  - {name: g, shape: metaball, effect: repel," \
            " bone: torso, centre: [0, 0, 0], radii: *r}\n"
    spec = load_scene_text(text)
    np.testing.assert_array_equal(spec.fields[0].radii, spec.fields[1].radii)


def test_a_non_utf8_urdf_file_is_a_problem_at_urdf_file(tmp_path):
    (tmp_path / "r.urdf").write_bytes(b"<!-- caf\xe9 -->\n" + MINI_URDF.encode())
    text = scene("skeleton:\n  urdf_file: r.urdf\n")
    p = expect(text, "skeleton.urdf_file", "file", "cannot read 'r.urdf': not UTF-8 text",
               base_dir=str(tmp_path), total=None)
    assert "byte" in p.message


def test_an_end_node_cannot_be_dynamic():
    for i, node in ((0, "{position: [0.0, -0.2, 0.40], bone: torso}"),
                    (3, "{position: [0.0, -0.2, -0.05], bone: forearm}")):
        text = scene(SKELETON, muscles(BICEPS.replace(node, node[:-1] + ", dynamic: true}"),
                                       BRACHIALIS))
        expect(text, f"muscles[0].nodes[{i}].dynamic", "value", "an end node",
               "cannot be dynamic")


@pytest.mark.parametrize("text, path, words", [
    (node_scene("{position: [1.0e+15, -0.2, 0.2], bone: humerus}"), f"{N1}.position[0]",
     "expected a number within ±1000 m, found 1e+15"),
    (joint_scene(SHOULDER, elbow(origin="{xyz: [0, 0, -1.0e+4]}")), f"{J1}.origin.xyz[2]",
     "expected a number within ±1000 m, found -10000"),
    (joint_scene(SHOULDER, elbow(origin="{rpy: [0, 0, 1.0e+300]}")), f"{J1}.origin.rpy[2]",
     "within ±1000 rad"),
    (field_scene(ELLIPSOID.replace("centre: [0, 0, 0.3]", "centre: [0, 0, 2.0e+3]")),
     "fields[0].centre[2]", "within ±1000 m"),
    (field_scene(ELLIPSOID.replace("radii: [0.1, 0.08, 0.2]", "radii: [0.1, 0.08, 1.0e+9]")),
     "fields[0].radii[2]", "within ±1000 m"),
    (solver_scene("{gravity: [0, 0, -1.0e+5]}"), "solver.gravity[2]", "within ±1000 m/s^2"),
], ids=["node", "joint-origin", "joint-rpy", "field-centre", "field-radii", "gravity"])
def test_coordinates_are_bounded(text, path, words):
    expect(text, path, "value", words)


@pytest.mark.parametrize("axis", ["[-1.0e-320, 0, 0]", "[1.0e-10, 0, 0]", "[0, 1.0e-200, 1.0e-200]"])
def test_an_axis_too_short_to_normalise_is_refused(axis):
    expect(joint_scene(SHOULDER, elbow(axis=axis)), f"{J1}.axis", "value",
           "expected a direction of length >= 1e-09")


def test_a_short_axis_above_the_limit_is_normalised():
    spec = load_scene_text(joint_scene(SHOULDER, elbow(axis="[0, 3.0e-9, 4.0e-9]")))
    np.testing.assert_allclose(spec.skeleton.joints[1].axis, [0, 0.6, 0.8])


def test_a_muscle_named_twice_in_a_field_is_refused():
    f = ELLIPSOID[:-1] + ", muscles: [biceps, brachialis, biceps]}"
    expect(field_scene(f), "fields[0].muscles[2]", "duplicate", "duplicate muscle 'biceps'",
           "already fields[0].muscles[0]")


def test_huge_bone_weights_are_normalised_without_overflow():
    text = node_scene("{position: [0, -0.2, 0.2], bones: {humerus: 1.0e+308, forearm: 1.0e+308}}")
    node = load_scene_text(text).muscles[0].nodes[1]
    assert node.bones == {"humerus": 0.5, "forearm": 0.5}
    text = node_scene("{position: [0, -0.2, 0.2], bones: {humerus: 1.0e+308, forearm: 1.0e-320}}")
    assert load_scene_text(text).muscles[0].nodes[1].bones == {"humerus": 1.0}


def test_a_bone_weight_key_that_is_a_number_names_the_bone_by_its_text():
    text = scene().replace("forearm", "'7'").replace("{humerus: 1, '7': 3}", "{humerus: 1, 7: 3}")
    assert "{humerus: 1, 7: 3}" in text
    spec = load_scene_text(text)
    assert spec.muscles[0].nodes[2].bones == {"humerus": 0.25, "7": 0.75}
    from muscle_ros.model.scene import Scene
    assert np.isfinite(Scene(spec).update({}, t=0.0)["biceps"].length)


def test_a_generated_mesh_is_bounded_in_size():
    expect(muscle_scene("mesh: {rings: 4096, sides: 4096}\n"), MESH, "value",
           "expected rings x sides <= 262144 vertices, found 4096 x 4096")


@pytest.mark.parametrize("ext, data, words", [
    (".stl", b"\x00" * 84 + b"\x01" * 17, "not a valid STL file: as binary STL its header declares 0 "
     "triangles, which take 84 bytes, but the file has 101"),
    (".stl", b"garbage", "not a valid STL file: 7 bytes is shorter than a binary STL header"),
    (".stl", b"solid x\n facet \xff\n", "not a valid ASCII STL file: byte 15 is not ASCII"),
    (".obj", b"v 0 0 0\nv 1 0 \xe9\n", "not a valid OBJ file: not UTF-8 text"),
    (".obj", b"v 0 0 0\nf 1 2 3\n", "cannot read it"),
    (".ply", b"not a ply\n", "not a valid PLY file: it must start with the line 'ply'"),
    (".obj", b"", "the file is empty"),
], ids=["stl-size", "stl-short", "stl-ascii", "obj-latin1", "obj-bad-index", "ply-header", "empty"])
def test_a_broken_mesh_file_is_a_problem_at_mesh_file_with_a_reason(tmp_path, ext, data, words):
    (tmp_path / f"m{ext}").write_bytes(data)
    p = expect(muscle_scene(f"mesh: {{file: m{ext}}}\n"), f"{MESH}.file", "file",
               f"cannot use mesh file 'm{ext}': ", base_dir=str(tmp_path))
    assert words in p.message or (words == "cannot read it" and (
        "no triangles" in p.message or "out of range" in p.message)), p.message
    assert "charset" not in p.message


def test_a_mesh_file_far_from_the_scene_is_refused(tmp_path):
    save_mesh(tmp_path / "far.obj", TETRA_V + [[0, 0, 0], [0, 0, 0], [0, 0, 0], [1e15, 0, 0]],
              TETRA_T)
    expect(muscle_scene("mesh: {file: far.obj}\n"), f"{MESH}.file", "file",
           "a vertex coordinate is 1e+15 m; expected coordinates within ±1000 m",
           base_dir=str(tmp_path))


def test_compile_model_reports_what_it_cannot_compile_as_a_scene_error():
    from dataclasses import replace

    from muscle_ros.model.model import compile_model
    spec = load_scene_text(scene())
    node = replace(spec.muscles[0].nodes[1], bones={"no_such_bone": 1.0})
    spec.muscles[0].nodes[1] = node                       # a spec built past the reader
    with pytest.raises(SceneError) as info:
        compile_model(spec)
    (p,) = info.value.problems
    assert p.message.startswith("cannot compile the scene: KeyError: "), p


def test_a_long_key_or_name_is_shown_cut():
    long = "x" * 100_000
    probs = problems_of(f"{long}: 1\n" + scene())
    assert max(len(str(p)) for p in probs) < 400
    probs = problems_of(node_scene(f"{{position: [0, -0.2, 0.2], bone: {long}}}"))
    assert max(len(str(p)) for p in probs) < 400


def test_many_problems_are_all_listed_and_suggestions_stay_few():
    n = 2000
    nodes = "".join(f"      - {{position: [0.0, 0.0, {i}.0], bone: humeros}}\n" for i in range(n))
    text = scene(SKELETON, "muscles:\n  - name: m\n    nodes:\n" + nodes)
    probs = problems_of(text)
    refs = [p for p in probs if p.kind == "reference"]
    assert len(refs) == n
    assert sum("did you mean 'humerus'?" in p.message for p in refs) == 50
