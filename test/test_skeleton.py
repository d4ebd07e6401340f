"""Forward kinematics against hand-computed transforms and against the URDF import."""
import math
import os
import textwrap

import numpy as np
import pytest

from muscle_ros.io.urdf import skeleton_from_urdf
from muscle_ros.io.scene_file import load_scene_text
from muscle_ros.model.skeleton import Skeleton

HERE = os.path.dirname(os.path.abspath(__file__))


# independent reference rotations, written out by hand (not from muscle_ros)
def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def tf(R=np.eye(3), p=(0, 0, 0)):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


ARM = textwrap.dedent("""
    skeleton:
      bones: [torso, link1, link2, humerus, forearm, slider]
      joints:
        - {name: sh_flex, type: revolute, parent: torso, child: link1,
           origin: {xyz: [0.0, -0.2, 1.4]}, axis: [0, 1, 0]}
        - {name: sh_abd, type: revolute, parent: link1, child: link2, axis: [1, 0, 0]}
        - {name: sh_rot, type: revolute, parent: link2, child: humerus, axis: [0, 0, 1]}
        - {name: elbow, type: revolute, parent: humerus, child: forearm,
           origin: {xyz: [0.0, 0.0, -0.3]}, axis: [0, 1, 0]}
        - {name: slide, type: prismatic, parent: torso, child: slider,
           origin: {xyz: [0.1, 0.0, 0.0], rpy: [0.0, 0.0, 1.5707963267948966]},
           axis: [1, 0, 0], limit: {lower: -0.1, upper: 0.1}}
    muscles:
      - name: m
        nodes:
          - {position: [0, -0.2, 1.3], bone: humerus}
          - {position: [0, -0.2, 1.0], bone: forearm}
    """)


def arm_skeleton():
    return Skeleton(load_scene_text(ARM).skeleton)


def fk(sk, **q):
    values, _, _ = sk.apply_positions(sk.rest, q)
    T = sk.forward(values)
    return {b: T[i] for i, b in enumerate(sk.bone_names)}


def test_rest_posture_is_the_origin_chain():
    T = fk(arm_skeleton())
    np.testing.assert_allclose(T["torso"], np.eye(4), atol=1e-15)
    np.testing.assert_allclose(T["humerus"], tf(p=(0, -0.2, 1.4)), atol=1e-15)
    np.testing.assert_allclose(T["forearm"], tf(p=(0, -0.2, 1.1)), atol=1e-15)


def test_three_dof_shoulder_by_hand():
    # flexion pi/2 about y takes the hanging arm (-z) to point forward... along -x here:
    # Ry(pi/2) maps (0, 0, -0.3) to (-0.3, 0, 0)
    T = fk(arm_skeleton(), sh_flex=math.pi / 2)
    np.testing.assert_allclose(T["forearm"][:3, 3], [-0.3, -0.2, 1.4], atol=1e-12)
    # abduction pi/2 about x: Rx(pi/2) maps (0, 0, -0.3) to (0, 0.3, 0)
    T = fk(arm_skeleton(), sh_abd=math.pi / 2)
    np.testing.assert_allclose(T["forearm"][:3, 3], [0, 0.1, 1.4], atol=1e-12)
    # the three together, in the chain order flex -> abd -> rot
    a, b, c = 0.3, -0.7, 1.1
    T = fk(arm_skeleton(), sh_flex=a, sh_abd=b, sh_rot=c)
    R = ry(a) @ rx(b) @ rz(c)
    np.testing.assert_allclose(T["humerus"], tf(R, (0, -0.2, 1.4)), atol=1e-12)
    np.testing.assert_allclose(T["forearm"], tf(R, (0, -0.2, 1.4)) @ tf(p=(0, 0, -0.3)),
                               atol=1e-12)
    # rotation about the humerus long axis does not move the elbow
    T0 = fk(arm_skeleton(), sh_flex=a, sh_abd=b)
    np.testing.assert_allclose(T["forearm"][:3, 3], T0["forearm"][:3, 3], atol=1e-12)


def test_elbow_and_chain():
    T = fk(arm_skeleton(), sh_abd=0.4, elbow=1.2)
    expected = tf(p=(0, -0.2, 1.4)) @ tf(rx(0.4)) @ tf(p=(0, 0, -0.3)) @ tf(ry(1.2))
    np.testing.assert_allclose(T["forearm"], expected, atol=1e-12)


def test_prismatic_joint_with_rotated_origin():
    # origin yaw pi/2: the child x axis is the parent y axis, so sliding 0.05 along x
    # moves the slider by 0.05 along the torso's y
    T = fk(arm_skeleton(), slide=0.05)
    np.testing.assert_allclose(T["slider"][:3, 3], [0.1, 0.05, 0.0], atol=1e-12)
    np.testing.assert_allclose(T["slider"][:3, :3], rz(math.pi / 2), atol=1e-12)


def test_rpy_is_fixed_axis_roll_pitch_yaw():
    spec = load_scene_text(textwrap.dedent("""
        skeleton:
          bones: [a, b]
          joints:
            - {name: j, type: fixed, parent: a, child: b, origin: {xyz: [1, 2, 3], rpy: [0.1, 0.2, 0.3]}}
        muscles:
          - {name: m, nodes: [{position: [0, 0, 0], bone: a}, {position: [0, 0, 1], bone: b}]}
        """))
    sk = Skeleton(spec.skeleton)
    T = sk.forward(np.zeros(0))
    np.testing.assert_allclose(T[1], tf(rz(0.3) @ ry(0.2) @ rx(0.1), (1, 2, 3)), atol=1e-12)
    assert sk.input_joints == []


def test_missing_joints_keep_their_last_value_and_unknown_are_ignored():
    sk = arm_skeleton()
    q0 = sk.rest.copy()
    q, unknown, bad = sk.apply_positions(q0, {"elbow": 1.0})
    assert (unknown, bad) == ([], [])
    q, unknown, bad = sk.apply_positions(q, {"sh_flex": 0.5, "nonsense": 3.0})
    assert unknown == ["nonsense"] and bad == []
    q, unknown, bad = sk.apply_positions(q, {"elbow": float("nan"), "sh_abd": float("inf")})
    assert bad == ["elbow", "sh_abd"]
    values = dict(zip(sk.input_joints, q))
    assert values["elbow"] == 1.0 and values["sh_flex"] == 0.5 and values["sh_abd"] == 0.0
    np.testing.assert_array_equal(q0, sk.rest)          # the input vector is not modified


@pytest.mark.parametrize("value", ["1.0", b"1.0", True, None, [1.0], {"a": 1}, complex(1, 1)])
def test_non_numeric_joint_values_are_refused(value):
    sk = arm_skeleton()
    q, unknown, bad = sk.apply_positions(sk.rest, {"elbow": value})
    assert bad == ["elbow"] and unknown == []
    assert q[sk.input_index["elbow"]] == sk.rest[sk.input_index["elbow"]]


def test_rest_posture_from_the_scene():
    text = ARM.replace("muscles:", "  rest: {elbow: 0.5}\nmuscles:", 1)
    sk = Skeleton(load_scene_text(text).skeleton)
    T = fk(sk)
    np.testing.assert_allclose(T["forearm"][:3, :3], ry(0.5), atol=1e-12)


def test_mimic_joint():
    spec = load_scene_text(textwrap.dedent("""
        skeleton:
          bones: [a, b, c]
          joints:
            - {name: lead, type: revolute, parent: a, child: b, axis: [0, 0, 1]}
            - {name: follow, type: revolute, parent: a, child: c, axis: [0, 0, 1],
               mimic: {joint: lead, multiplier: -2.0, offset: 0.1}}
        muscles:
          - {name: m, nodes: [{position: [0, 0, 0], bone: b}, {position: [0, 0, 1], bone: c}]}
        """))
    sk = Skeleton(spec.skeleton)
    assert sk.input_joints == ["lead"]
    T = sk.forward(np.array([0.4]))
    np.testing.assert_allclose(T[2][:3, :3], rz(-2.0 * 0.4 + 0.1), atol=1e-12)


def test_pruning_keeps_only_bones_that_matter():
    spec = load_scene_text(ARM).skeleton
    full = Skeleton(spec)
    pruned = Skeleton(spec, keep_bones={"humerus"})
    assert "forearm" not in pruned.bone_names and "slider" not in pruned.bone_names
    assert pruned.joint_names == ["sh_flex", "sh_abd", "sh_rot"]
    q = np.array([0.2, 0.3, 0.4, 0.5, 0.01])
    Tf = full.forward(q)
    Tp = pruned.forward(q)
    np.testing.assert_allclose(Tp[pruned.bone_index["humerus"]], Tf[full.bone_index["humerus"]],
                               atol=1e-15)


# -- the URDF import of the same chain ------------------------------------------

def reference_fk(urdf_joints, q):
    """Plain per-joint loop with hand-written matrices: the reference."""
    out = {}
    root = "torso"
    out[root] = np.eye(4)
    pending = list(urdf_joints)
    while pending:
        for j in list(pending):
            if j["parent"] in out:
                r, p, y = j["rpy"]
                origin = tf(rz(y) @ ry(p) @ rx(r), j["xyz"])
                v = q.get(j["mimic"] or j["name"], 0.0)
                if j["mimic"]:
                    v = j["mult"] * v + j["off"]
                ax = np.asarray(j["axis"], float) / np.linalg.norm(j["axis"])
                if j["type"] in ("revolute", "continuous"):
                    K = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
                    R = np.eye(3) + math.sin(v) * K + (1 - math.cos(v)) * K @ K
                    motion = tf(R)
                elif j["type"] == "prismatic":
                    motion = tf(p=ax * v)
                else:
                    motion = np.eye(4)
                out[j["child"]] = out[j["parent"]] @ origin @ motion
                pending.remove(j)
    return out


URDF_CHAIN = [  # as documented in test/data/arm_3dof.urdf
    dict(name="shoulder_flexion", type="revolute", parent="torso", child="shoulder_flexion_link",
         xyz=(0.02, -0.18, 0.45), rpy=(0, 0, -0.2), axis=(0, 1, 0), mimic=None),
    dict(name="shoulder_abduction", type="revolute", parent="shoulder_flexion_link",
         child="shoulder_abduction_link", xyz=(0, 0, 0), rpy=(0, 0, 0), axis=(1, 0, 0), mimic=None),
    dict(name="shoulder_rotation", type="revolute", parent="shoulder_abduction_link",
         child="upper_arm", xyz=(0, 0, 0), rpy=(0, 0, 0), axis=(0, 0, 1), mimic=None),
    dict(name="elbow", type="revolute", parent="upper_arm", child="forearm",
         xyz=(0, 0.005, -0.302), rpy=(0.21, 0, 0), axis=(0, 1, 0), mimic=None),
    dict(name="forearm_pronation", type="revolute", parent="forearm", child="wrist_link",
         xyz=(0.012, 0, -0.255), rpy=(0, 0, 0), axis=(0.1, 0, -1), mimic=None),
    dict(name="hand_mount", type="fixed", parent="wrist_link", child="hand",
         xyz=(0, 0, -0.045), rpy=(math.pi / 2, 0, 0.3), axis=(1, 0, 0), mimic=None),
    dict(name="index_finger", type="revolute", parent="hand", child="index_link",
         xyz=(0, 0.025, -0.08), rpy=(0, 0, 0), axis=(0, 1, 0), mimic=None),
    dict(name="middle_finger", type="revolute", parent="hand", child="middle_link",
         xyz=(0, 0, -0.085), rpy=(0, 0, 0), axis=(0, 1, 0), mimic="index_finger",
         mult=0.9, off=0.05),
    dict(name="slider", type="prismatic", parent="torso", child="slider_link",
         xyz=(0.1, 0.05, 0.2), rpy=(0, -0.3, 0), axis=(0, 0, 1), mimic=None),
    dict(name="slider_spin", type="continuous", parent="slider_link", child="spinner_link",
         xyz=(0, 0, 0.03), rpy=(0, 0, 0), axis=(0, 0, 1), mimic=None),
]


@pytest.fixture(scope="module")
def urdf_skeleton():
    with open(os.path.join(HERE, "data", "arm_3dof.urdf"), encoding="utf-8") as fh:
        return Skeleton(skeleton_from_urdf(fh.read()))


def test_urdf_chain_matches_the_reference(urdf_skeleton):
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = {n: float(rng.uniform(-1.5, 1.5)) for n in urdf_skeleton.input_joints}
        q["slider"] = float(rng.uniform(-0.05, 0.05))
        got = fk(urdf_skeleton, **q)
        ref = reference_fk(URDF_CHAIN, q)
        for bone, T in ref.items():
            np.testing.assert_allclose(got[bone], T, atol=1e-12, err_msg=bone)


def test_urdf_and_scene_file_agree(urdf_skeleton):
    """The same chain written in the scene format gives the same transforms."""
    joints = []
    for j in URDF_CHAIN:
        d = {"name": j["name"], "type": j["type"], "parent": j["parent"], "child": j["child"],
             "origin": {"xyz": list(j["xyz"]), "rpy": list(j["rpy"])}, "axis": list(j["axis"])}
        if j["mimic"]:
            d["mimic"] = {"joint": j["mimic"], "multiplier": j["mult"], "offset": j["off"]}
        joints.append(d)
    import yaml
    doc = {"skeleton": {"bones": urdf_skeleton.bone_names, "joints": joints},
           "muscles": [{"name": "m", "nodes": [{"position": [0, 0, 0], "bone": "torso"},
                                               {"position": [0, 0, -0.5], "bone": "hand"}]}]}
    scene_sk = Skeleton(load_scene_text(yaml.safe_dump(doc)).skeleton)
    assert scene_sk.input_joints == urdf_skeleton.input_joints
    q = {"shoulder_flexion": 0.4, "shoulder_abduction": 0.9, "shoulder_rotation": -0.3,
         "elbow": 1.4, "forearm_pronation": 0.7, "index_finger": 0.5, "slider": 0.02,
         "slider_spin": 2.0}
    a, b = fk(scene_sk, **q), fk(urdf_skeleton, **q)
    for bone in urdf_skeleton.bone_names:
        np.testing.assert_allclose(a[bone], b[bone], atol=1e-14, err_msg=bone)
