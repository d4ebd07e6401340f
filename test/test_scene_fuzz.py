"""Scene-file mutation fuzzing: every mutated scene gives a ``SceneError`` or loads and
updates at rest with finite results.

Mutated copies of the bundled arm scene (``config/arm.yaml``) and of a small scene
written here (which also references a URDF file and a mesh file, so that those files
are mutated too): random key deletions, type swaps (number, string, list, mapping,
null), huge, tiny, negative, NaN and infinite numbers, 400-digit integers, long
strings, deep nesting, YAML alias bombs and plain aliases, duplicated list items,
renamed references, mapping keys that are lists, and random byte flips of the text.

Deterministic: mutation ``i`` draws from ``random.Random(SEED + i)``. ``FUZZ_N``
mutations run (300 by default, split between the two scenes; set the environment
variable ``MUSCLE_ROS_FUZZ_N`` to run more). Run as a script
(``python test/test_scene_fuzz.py [N]``) it prints how many mutations ended in each
outcome.

Every case runs under a 60 s alarm so that a hang fails the test instead of stalling
the suite; nothing here asserts how long anything takes. The linear-validation test
counts operations (hash and equality calls on bone names), not seconds.
"""
from __future__ import annotations

import collections
import copy
import math
import os
import pathlib
import random
import signal
import sys
import time
from textwrap import dedent

import numpy as np
import pytest
import yaml

if __name__ == "__main__":                       # run as a script from the repository
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))

from muscle_ros.io.mesh_files import save_mesh
from muscle_ros.io.scene_file import load_scene_file, read_scene
from muscle_ros.model.errors import SceneError
from muscle_ros.model.scene import Scene

HERE = pathlib.Path(__file__).resolve().parent
ARM = HERE.parent / "config" / "arm.yaml"
SEED = 20240909
FUZZ_N = int(os.environ.get("MUSCLE_ROS_FUZZ_N", "300"))
HANG_GUARD_S = 60

URDF = dedent("""\
    <robot name="mini">
      <link name="torso"/><link name="humerus"/><link name="forearm"/>
      <joint name="shoulder" type="revolute">
        <parent link="torso"/><child link="humerus"/>
        <origin xyz="0 -0.2 0.4" rpy="0 0 0"/><axis xyz="0 1 0"/>
        <limit lower="-1.0" upper="3.0" effort="1" velocity="1"/>
      </joint>
      <joint name="elbow" type="continuous">
        <parent link="humerus"/><child link="forearm"/>
        <origin xyz="0 0 -0.3"/><axis xyz="0 1 0"/>
      </joint>
    </robot>
    """)

#: A small scene: a URDF skeleton from a file, a muscle with a mesh file, fields.
SMALL = dedent("""\
    frame_id: base_link
    skeleton:
      urdf_file: mini.urdf
      rest: {elbow: 0.3}
    solver: {mode: quasi_static, tolerance: 1.0e-4, max_iterations: 60, time_step: 0.002,
             max_gap: 0.1, gravity: [0.0, 0.0, -9.81]}
    muscles:
      - name: biceps
        node_mass: 0.01
        pretension: 1.0
        belly: {stiffness: 5.0, damping: 0.01}
        tendon: {stiffness: 5000.0, damping: 0.01}
        range: {shortening: 0.3, lengthening: 0.3}
        nodes:
          - {position: [0.0, -0.2, 0.40], bone: torso}
          - {position: [0.03, -0.2, 0.25], bone: humerus, anchor: 20.0}
          - {position: [0.03, -0.2, 0.12], bones: {humerus: 1, forearm: 1}}
          - {position: [0.01, -0.2, 0.05], bone: forearm}
        segments: [{tendon: true}, {}, {tendon: true, stiffness: 6000.0}]
        mesh: {profile: fusiform, belly_radius: 0.015, tendon_radius: 0.004, rings: 12, sides: 8}
      - name: triceps
        nodes:
          - {position: [-0.02, -0.2, 0.38], bone: humerus}
          - {position: [-0.03, -0.2, 0.22], bone: humerus, dynamic: true}
          - {position: [-0.02, -0.2, 0.08], bone: forearm}
        mesh: {file: triceps.obj}
    fields:
      - {name: humerus_shaft, shape: capsule, effect: repel, bone: humerus,
         centre: [0.0, -0.2, 0.25], rpy: [0.0, 0.0, 0.0], radius: 0.015, half_length: 0.12,
         strength: 1.0e+4, influence: 0.005}
      - {name: chest, shape: ellipsoid, effect: attract, bone: torso,
         centre: [0.0, 0.0, 0.3], radii: [0.12, 0.1, 0.2], muscles: [biceps]}
    """)

NUMBERS = [0, -1, -0.0, 1e-320, -1e-320, 1e-9, 1e15, -1e15, 1e308, -1e308, 2 ** 63,
           math.nan, math.inf, -math.inf, 0.5, 3, 10000]
TYPE_SWAPS = [7, 2.5, "text", "3.0", [], [1, 2, 3], {}, {"a": 1}, None, True, False,
              [[0.0, 0.0, 0.0]], {"position": [0, 0, 0]}]


def _mesh(folder: pathlib.Path) -> None:
    """A closed tetrahedron around the triceps line, in the scene frame at rest."""
    v = np.array([[-0.02, -0.2, 0.40], [-0.01, -0.2, 0.06], [-0.04, -0.185, 0.06],
                  [-0.04, -0.215, 0.06]])
    t = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    save_mesh(folder / "triceps.obj", v, t)


# ----------------------------------------------------------------------------
# Mutations of the parsed document (dumped back to YAML text)
# ----------------------------------------------------------------------------
def _places(doc):
    """Every (container, key) in ``doc`` down to 30 levels, depth first."""
    out, stack = [], [(doc, 0)]
    while stack:
        node, depth = stack.pop()
        if depth > 30:
            continue
        keys = list(node) if isinstance(node, dict) else \
            range(len(node)) if isinstance(node, list) else ()
        for k in reversed(list(keys)):
            out.append((node, k))
            stack.append((node[k], depth + 1))
    return out


def _strings(doc):
    return [c[k] for c, k in _places(doc) if isinstance(c[k], str)]


def _nest(depth: int):
    v = 0.0
    for _ in range(depth):
        v = [v]
    return v


def _tree_mutation(rng: random.Random, doc):
    """Change ``doc`` in place in one of several ways; returns a label."""
    places = _places(doc)
    box, key = rng.choice(places)
    value = box[key]
    kind = rng.choice(("delete", "swap", "number", "number", "string", "nest", "duplicate",
                       "rename", "rename"))
    if kind == "delete":
        del box[key]
    elif kind == "swap":
        box[key] = copy.deepcopy(rng.choice(TYPE_SWAPS))
    elif kind == "number":
        numbers = [(c, k) for c, k in places
                   if isinstance(c[k], (int, float)) and not isinstance(c[k], bool)]
        if numbers:
            box, key = rng.choice(numbers)
        box[key] = rng.choice(NUMBERS) * (rng.choice((1, -1)) if rng.random() < 0.3 else 1)
    elif kind == "string":
        box[key] = rng.choice(("x" * rng.choice((1000, 100_000)), "ü€\u2028𝄞" * 50, "", " ",
                               "name with spaces", "1.0e+4", "~", "null"))
    elif kind == "nest":
        box[key] = _nest(rng.choice((20, 60, 200, 1000)))
    elif kind == "duplicate":
        lists = [(c, k) for c, k in places if isinstance(c[k], list) and c[k]]
        if lists:
            box, key = rng.choice(lists)
            lst = box[key]
            i = rng.randrange(len(lst))
            lst.insert(rng.randrange(len(lst) + 1), copy.deepcopy(lst[i]))
    elif kind == "rename":
        strings = [(c, k) for c, k in places if isinstance(c[k], str)]
        if strings:
            box, key = rng.choice(strings)
            others = _strings(doc)
            old = box[key]
            box[key] = rng.choice((rng.choice(others), old[:-1] or "x", old + "_x",
                                   old.upper()))
    return kind


def bomb_text(levels: int, fan: int = 9) -> str:
    """An alias bomb as one flow node: anchors defined before each use."""
    node = "&a0 [" + ", ".join(["lol"] * fan) + "]"
    for i in range(1, levels + 1):
        node = f"&a{i} [" + ", ".join([node] + [f"*a{i - 1}"] * (fan - 1)) + "]"
    return node


def _text_mutation(rng: random.Random, text: str):
    """Mutations that a parsed document cannot express; returns (text, label)."""
    kind = rng.choice(("bomb", "alias", "bigint", "listkey", "flip", "deep_text"))
    lines = text.splitlines(keepends=True)
    if kind == "bomb":
        marker = "__FUZZ__"
        doc = yaml.safe_load(text)
        box, key = rng.choice(_places(doc))
        box[key] = marker
        out = yaml.safe_dump(doc, sort_keys=False, width=10_000)
        return out.replace(marker, bomb_text(rng.choice((3, 5, 7, 9, 12))), 1), kind
    if kind == "alias":                          # reuse a mapping or list by alias
        doc = _share(rng, yaml.safe_load(text))
        try:
            return yaml.dump(doc, Dumper=_AliasDumper, sort_keys=False, width=10_000), kind
        except RecursionError:                 # a recursive structure: no dumper for it
            return text, "none"
    if kind == "bigint":
        i = rng.randrange(len(lines))
        digits = "9" * rng.choice((400, 4400))
        lines[i] = lines[i].replace("0.", digits + ".", 1) if rng.random() < 0.5 else \
            lines[i].replace("0", digits, 1)
        return "".join(lines), kind
    if kind == "listkey":
        i = rng.randrange(len(lines))
        indent = len(lines[i]) - len(lines[i].lstrip(" "))
        lines.insert(i, " " * indent + "? [a, b]\n" + " " * indent + ": 1\n")
        return "".join(lines), kind
    if kind == "deep_text":
        i = rng.randrange(len(lines))
        depth = rng.choice((100, 1000, 100_000))
        lines[i] = lines[i].replace("[", "[" * depth, 1).replace("]", "]" * depth, 1)
        return "".join(lines), kind
    data = bytearray(text.encode("utf-8"))
    for _ in range(rng.randint(1, 8)):
        data[rng.randrange(len(data))] = rng.randrange(256)
    return bytes(data), kind


class _AliasDumper(yaml.SafeDumper):
    """Dumps shared objects as anchors and aliases (the document reuses its mappings)."""


def _share(rng: random.Random, doc):
    """Make some mappings and lists of ``doc`` the same object (dumped as aliases)."""
    places = [(c, k) for c, k in _places(doc) if isinstance(c[k], (dict, list))]
    for _ in range(3):
        (c1, k1), (c2, k2) = rng.sample(places, 2)
        if c2 is not c1[k1] and c1 is not c2[k2]:
            try:
                c2[k2] = c1[k1]
            except TypeError:
                pass
    return doc


def mutation(i: int, base: str):
    """Mutation ``i`` of the YAML text ``base``: (text or bytes, label)."""
    rng = random.Random(SEED + i)
    if rng.random() < 0.35:
        return _text_mutation(rng, base)
    doc = yaml.safe_load(base)
    try:
        labels = [_tree_mutation(rng, doc) for _ in range(rng.choice((1, 1, 2, 3)))]
    except RecursionError:                     # copying a deep nest made before
        return base, "none"
    if rng.random() < 0.1:
        _share(rng, doc)
        try:
            return yaml.dump(doc, Dumper=_AliasDumper, sort_keys=False, width=10_000), \
                "+".join(labels + ["alias"])
        except RecursionError:                 # a recursive structure: dump plainly
            pass
    try:
        return yaml.safe_dump(doc, sort_keys=False, width=10_000), "+".join(labels)
    except (RecursionError, yaml.YAMLError):
        return base, "none"


def file_mutation(i: int, folder: pathlib.Path):
    """Damage the small scene's URDF or mesh file (the scene text stays valid)."""
    rng = random.Random(SEED + 7919 * i)
    which = rng.choice(("urdf", "mesh_obj", "mesh_stl", "mesh_ply"))
    if which == "urdf":
        data = bytearray(URDF.encode())
        choice = rng.choice(("flip", "latin1", "number", "truncate"))
        if choice == "flip":
            for _ in range(rng.randint(1, 6)):
                data[rng.randrange(len(data))] = rng.randrange(256)
        elif choice == "latin1":
            data = bytearray(URDF.replace('name="mini"', 'name="m\xe9n\xee"').encode("latin-1"))
        elif choice == "number":
            data = bytearray(URDF.replace("-0.3", rng.choice(("1e400", "1e15", "nan", "-1e-320",
                                                              "9" * 400))).encode())
            if rng.random() < 0.5:
                data = bytearray(URDF.replace('xyz="0 1 0"', 'xyz="-1e-320 0 0"').encode())
        else:
            data = data[:rng.randrange(len(data))]
        (folder / "mini.urdf").write_bytes(bytes(data))
        return folder / "scene.yaml", f"urdf_{choice}"
    ext = {"mesh_obj": ".obj", "mesh_stl": ".stl", "mesh_ply": ".ply"}[which]
    good = folder / f"good{ext}"
    if not good.exists():
        _mesh_to(good)
    data = bytearray(good.read_bytes())
    choice = rng.choice(("flip", "truncate", "garbage", "empty", "far"))
    if choice == "flip":
        for _ in range(rng.randint(1, 10)):
            data[rng.randrange(len(data))] = rng.randrange(256)
    elif choice == "truncate":
        data = data[:rng.randrange(len(data))]
    elif choice == "garbage":
        data = bytearray(rng.randbytes(rng.choice((10, 84, 300, 5000))))
    elif choice == "empty":
        data = bytearray()
    else:
        v = np.array([[0, 0, 0], [1e15, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
        save_mesh(folder / f"far{ext}", v, np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]))
        data = bytearray((folder / f"far{ext}").read_bytes())
    (folder / f"triceps{ext}").write_bytes(bytes(data))
    text = (folder / "scene.yaml").read_text(encoding="utf-8").replace("triceps.obj",
                                                                        f"triceps{ext}")
    path = folder / f"scene_{which}.yaml"
    path.write_text(text, encoding="utf-8")
    return path, f"{which}_{choice}"


def _mesh_to(path: pathlib.Path) -> None:
    v = np.array([[-0.02, -0.2, 0.40], [-0.01, -0.2, 0.06], [-0.04, -0.185, 0.06],
                  [-0.04, -0.215, 0.06]])
    save_mesh(path, v, np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]))


# ----------------------------------------------------------------------------
# One case: SceneError, or load, compile and update at rest with finite results
# ----------------------------------------------------------------------------
class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang(f"no answer within {HANG_GUARD_S} s")


def outcome(path: pathlib.Path) -> str:
    """'refused' (SceneError while reading), 'refused at compile', 'updated', or raise."""
    try:
        spec = load_scene_file(path)
    except SceneError as exc:
        assert exc.problems, "a SceneError lists its problems"
        assert len(str(exc)) < 200_000, "error messages stay bounded"
        return "refused"
    try:
        scene = Scene(spec)
    except SceneError as exc:
        assert exc.problems
        return "refused at compile"
    result = scene.update({}, t=0.0)
    assert not result.posture_rejected, "the rest posture is refused"
    arrays = result.arrays
    for name in ("nodes", "elongation", "lengths", "residual", "bones", "vertices", "volumes"):
        value = getattr(arrays, name)
        if value is not None:
            assert np.isfinite(value).all(), f"non-finite {name} at rest"
    return "updated"


def run_cases(n: int, folder: pathlib.Path, report=None):
    """Run ``n`` mutations split between the arm scene and the small scene (and the
    small scene's files); returns a Counter of outcomes and the failures."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "mini.urdf").write_text(URDF, encoding="utf-8")
    _mesh(folder)
    (folder / "scene.yaml").write_text(SMALL, encoding="utf-8")
    arm = ARM.read_text(encoding="utf-8") if ARM.is_file() else None
    counts: collections.Counter = collections.Counter()
    failures = []
    previous = signal.signal(signal.SIGALRM, _alarm)
    try:
        for i in range(n):
            (folder / "mini.urdf").write_text(URDF, encoding="utf-8")
            pick = i % 5
            if pick == 4:
                path, label = file_mutation(i, folder)
                source = "files"
            else:
                base, source = (arm, "arm") if arm is not None and pick < 2 else (SMALL, "small")
                data, label = mutation(i, base)
                path = folder / f"case_{source}.yaml"
                if isinstance(data, bytes):
                    path.write_bytes(data)
                else:
                    path.write_text(data, encoding="utf-8")
            start = time.perf_counter()
            signal.alarm(HANG_GUARD_S)
            try:
                result = outcome(path)
            except Exception as exc:       # noqa: BLE001 -- the failure is the finding
                result = "FAILED"
                failures.append((i, source, label, f"{type(exc).__name__}: {str(exc)[:300]}"))
            finally:
                signal.alarm(0)
            counts[result] += 1
            if report is not None:
                report(i, source, label, result, time.perf_counter() - start)
    finally:
        signal.signal(signal.SIGALRM, previous)
    return counts, failures


def test_mutated_scenes_give_a_scene_error_or_load_and_update(tmp_path):
    counts, failures = run_cases(FUZZ_N, tmp_path)
    assert not failures, "\n".join(map(str, failures))
    assert sum(counts.values()) == FUZZ_N
    # the mutations reach every outcome (a fuzzer that only ever fails to parse tests little)
    assert counts["refused"] > 0 and counts["updated"] > 0, counts


def test_the_unmutated_scenes_load_and_update(tmp_path):
    (tmp_path / "mini.urdf").write_text(URDF, encoding="utf-8")
    _mesh(tmp_path)
    (tmp_path / "scene.yaml").write_text(SMALL, encoding="utf-8")
    assert outcome(tmp_path / "scene.yaml") == "updated"
    if ARM.is_file():
        assert outcome(ARM) == "updated"


def test_mutations_are_deterministic():
    base = SMALL
    assert [mutation(i, base) for i in range(20)] == [mutation(i, base) for i in range(20)]
    assert len({str(mutation(i, base)[0]) for i in range(20)}) > 15


# ----------------------------------------------------------------------------
# Validation is linear in the document size: counted, not timed
# ----------------------------------------------------------------------------
class CountingName(str):
    """A bone name that counts how often it is hashed or compared."""

    calls = 0

    def __hash__(self):
        CountingName.calls += 1
        return str.__hash__(self)

    def __eq__(self, other):
        CountingName.calls += 1
        return str.__eq__(self, other)

    def __ne__(self, other):
        CountingName.calls += 1
        return str.__ne__(self, other)


def chain_document(n: int) -> dict:
    """``n`` bones in one chain of ``n - 1`` joints, a muscle along it every 10 bones,
    and a field on every 100th bone."""
    bones = [CountingName(f"b{i}") for i in range(n)]
    joints = [{"name": f"j{i}", "type": "revolute", "parent": bones[i - 1], "child": bones[i],
               "origin": {"xyz": [0.0, 0.0, 0.01]}, "axis": [0, 1, 0]} for i in range(1, n)]
    muscles = [{"name": f"m{i}",
                "nodes": [{"position": [0.01, 0.0, 0.01 * i], "bone": bones[i]},
                          {"position": [0.01, 0.0, 0.01 * i + 0.05], "bone": bones[i + 5]}]}
               for i in range(0, n - 5, 10)]
    fields = [{"name": f"f{i}", "shape": "ellipsoid", "effect": "repel", "bone": bones[i],
               "centre": [0.0, 0.0, 0.01 * i], "radii": [0.01, 0.01, 0.01],
               "muscles": [f"m{i}"]} for i in range(0, n - 5, 100)]
    return {"skeleton": {"bones": bones, "joints": joints}, "muscles": muscles,
            "fields": fields}


def name_operations(n: int) -> int:
    doc = chain_document(n)
    CountingName.calls = 0
    spec = read_scene(doc)
    assert len(spec.skeleton.bones) == n
    return CountingName.calls


def test_validation_is_linear_in_the_number_of_bones():
    """4x the bones must cost about 4x the name operations; a check quadratic in the
    bones (a list lookup per bone, a walk to the root from every bone of the chain)
    would cost 16x."""
    small, large = name_operations(2_000), name_operations(8_000)
    assert small > 2_000
    assert large / small < 5.0, (small, large)


def test_an_alias_bomb_is_refused_with_a_short_message():
    text = f"frame_id: {bomb_text(9)}\n" + SMALL.split("\n", 1)[1]
    with pytest.raises(SceneError) as info:
        read = __import__("muscle_ros.io.scene_file", fromlist=["load_scene_text"])
        read.load_scene_text(text)
    message = str(info.value)
    assert "frame_id" in message and "alias" in message
    assert len(message) < 2_000


def main(argv) -> int:
    import tempfile
    n = int(argv[1]) if len(argv) > 1 else FUZZ_N
    slow = []

    def report(i, source, label, result, seconds):
        if seconds > 2.0:
            slow.append((round(seconds, 2), i, source, label, result))

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        counts, failures = run_cases(n, pathlib.Path(tmp), report)
        total = time.perf_counter() - start
    print(f"{n} mutations in {total:.1f} s: " + ", ".join(f"{k} {v}" for k, v in
                                                          sorted(counts.items())))
    for f in failures:
        print("FAILED", *f)
    for s in sorted(slow, reverse=True)[:20]:
        print("slow", *s)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
