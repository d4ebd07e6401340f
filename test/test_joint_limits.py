"""Joint limits: the ``joint_limits`` policy of the core options.

``clamp`` (default): a value outside a joint's [lower, upper] is clamped to the
nearest limit before the update, the joint is named in
``UpdateResult.clamped_joints`` and keeps the clamped value. Continuous joints
and open limits are never clamped; prismatic limits are metres; a mimic joint
follows its clamped input joint and its own limits are not applied. ``free``
uses the values as given. Non-numeric and non-finite values are refused under
both policies.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from muscle_ros import Scene
from muscle_ros.model.options import JOINT_LIMIT_POLICIES, Options
from muscle_ros.scene import bundled_scene_path

# base (root) -> arm (hinge, revolute, z at x = 0.1, limits [-0.5, 1.0])
#             -> wheel on the arm (spin, continuous, about x, with a limit the policy ignores)
# base -> loose (open: revolute without limits, about z at y = 0.1)
# base -> slider (slide: prismatic along x, limits [0, 0.05] m)
# base -> twin (follow: mimics hinge, 2 x hinge, about z at y = -0.1; its own limits
#              [-0.1, 0.1] are not applied)
SCENE = {
    "skeleton": {
        "bones": ["base", "arm", "wheel", "loose", "slider", "twin"],
        "joints": [
            {"name": "hinge", "type": "revolute", "parent": "base", "child": "arm",
             "origin": {"xyz": [0.1, 0, 0]}, "axis": [0, 0, 1],
             "limit": {"lower": -0.5, "upper": 1.0}},
            {"name": "spin", "type": "continuous", "parent": "arm", "child": "wheel",
             "origin": {"xyz": [0.1, 0, 0]}, "axis": [1, 0, 0],
             "limit": {"lower": -0.1, "upper": 0.1}},
            {"name": "open", "type": "revolute", "parent": "base", "child": "loose",
             "origin": {"xyz": [0, 0.1, 0]}, "axis": [0, 0, 1]},
            {"name": "slide", "type": "prismatic", "parent": "base", "child": "slider",
             "axis": [1, 0, 0], "limit": {"lower": 0.0, "upper": 0.05}},
            {"name": "follow", "type": "revolute", "parent": "base", "child": "twin",
             "origin": {"xyz": [0, -0.1, 0]}, "axis": [0, 0, 1],
             "limit": {"lower": -0.1, "upper": 0.1},
             "mimic": {"joint": "hinge", "multiplier": 2.0}},
        ],
    },
    "muscles": [
        {"name": "flexor", "nodes": [
            {"position": [0.0, 0.02, 0.0], "bone": "base"},
            {"position": [0.1, 0.02, 0.0], "bones": {"base": 1, "arm": 1}},
            {"position": [0.2, 0.02, 0.0], "bone": "arm"}]},
        {"name": "twister", "nodes": [
            {"position": [0.1, 0.0, 0.02], "bone": "arm"},
            {"position": [0.15, 0.0, 0.02], "bones": {"arm": 1, "wheel": 1}},
            {"position": [0.25, 0.0, 0.02], "bone": "wheel"}]},
        {"name": "looser", "nodes": [
            {"position": [0.0, 0.0, 0.0], "bone": "base"},
            {"position": [0.05, 0.1, 0.0], "bones": {"base": 1, "loose": 1}},
            {"position": [0.1, 0.1, 0.0], "bone": "loose"}]},
        {"name": "slider_m", "nodes": [
            {"position": [-0.1, 0.0, -0.05], "bone": "base"},
            {"position": [0.0, 0.0, -0.05], "bones": {"base": 1, "slider": 1}},
            {"position": [0.1, 0.0, -0.05], "bone": "slider"}]},
        {"name": "twin_m", "nodes": [
            {"position": [0.0, -0.1, 0.0], "bone": "base"},
            {"position": [0.05, -0.1, 0.0], "bones": {"base": 1, "twin": 1}},
            {"position": [0.1, -0.1, 0.0], "bone": "twin"}]},
    ],
    "solver": {"tolerance": 1e-6, "max_iterations": 60},
}


def scene(**options) -> Scene:
    s = Scene.from_yaml(yaml.safe_dump(SCENE))
    if options:
        s.set_options(**options)
    return s


def nodes(result) -> dict:
    return {m.name: np.array(m.nodes) for m in result}


def bone_z_angle(result, bone: str) -> float:
    """Rotation about z of ``bone``'s transform (its axis is z)."""
    T = result.bones[result.bone_names.index(bone)]
    return math.atan2(T[1, 0], T[0, 0])


# -- the default policy: clamp ------------------------------------------------------
def test_default_policy_is_clamp():
    assert Options().joint_limits == "clamp"
    assert scene().options.joint_limits == "clamp"
    assert JOINT_LIMIT_POLICIES == ("clamp", "free")


@pytest.mark.parametrize("value, limit", [(2.0, 1.0), (-3.0, -0.5), (1.7e308, 1.0),
                                          (-1.7e308, -0.5)])
def test_revolute_value_outside_is_clamped_and_reported(value, limit):
    s = scene()
    r = s.update({"hinge": value})
    assert r.clamped_joints == ["hinge"]
    assert not r.posture_rejected and r.converged
    assert s.joint_positions()["hinge"] == limit            # the joint keeps the limit
    ref = scene().update({"hinge": limit})                  # the same as asking for the limit
    assert ref.clamped_joints == []
    for name, x in nodes(ref).items():
        np.testing.assert_array_equal(nodes(r)[name], x)
    assert bone_z_angle(r, "arm") == pytest.approx(limit)


@pytest.mark.parametrize("value", [-0.5, 0.0, 0.3, 1.0])
def test_values_within_or_at_the_limits_are_not_clamped(value):
    s = scene()
    r = s.update({"hinge": value, "slide": 0.05})
    assert r.clamped_joints == []
    assert s.joint_positions()["hinge"] == value
    assert bone_z_angle(r, "arm") == pytest.approx(value)


def test_prismatic_limits_are_metres():
    s = scene()
    r = s.update({"slide": 0.2})
    assert r.clamped_joints == ["slide"] and s.joint_positions()["slide"] == 0.05
    T = r.bones[r.bone_names.index("slider")]
    assert T[0, 3] == pytest.approx(0.05)
    np.testing.assert_allclose(r["slider_m"].nodes[-1], [0.15, 0.0, -0.05], atol=1e-12)
    r = s.update({"slide": -1.0})
    assert r.clamped_joints == ["slide"] and s.joint_positions()["slide"] == 0.0


def test_continuous_and_open_joints_are_never_clamped():
    s = scene()
    r = s.update({"spin": 10.0, "open": 1000.0})
    assert r.clamped_joints == []
    q = s.joint_positions()
    assert q["spin"] == 10.0 and q["open"] == 1000.0       # the continuous joint's limit ignored
    assert bone_z_angle(r, "loose") == pytest.approx(math.remainder(1000.0, 2 * math.pi))
    sk = s.model.skeleton
    i = sk.input_joints.index("spin")
    assert sk.input_lower[i] == -math.inf and sk.input_upper[i] == math.inf


def test_mimic_follows_the_clamped_input_joint_without_its_own_limits():
    s = scene()
    r = s.update({"hinge": 5.0})
    assert r.clamped_joints == ["hinge"]
    # follow = 2 x hinge = 2 x 1.0, beyond follow's own [-0.1, 0.1]: not applied
    assert bone_z_angle(r, "twin") == pytest.approx(2.0)
    # a mimic joint is not an input: a value for it is ignored, not clamped
    r = s.update({"follow": 3.0})
    assert r.unknown_joints == ["follow"] and r.clamped_joints == []


def test_several_joints_clamped_are_all_named_in_input_order():
    r = scene().update({"slide": 9.0, "hinge": -9.0, "spin": 9.0})
    assert r.clamped_joints == ["hinge", "slide"]


def test_a_repeated_out_of_range_posture_is_not_recomputed_but_still_reported():
    s = scene()
    first = s.update({"hinge": 3.0})
    again = s.update({"hinge": 3.0})
    assert first.recomputed and not again.recomputed
    assert again.clamped_joints == ["hinge"]
    later = s.update({"slide": 0.01})                       # hinge left out: already in range
    assert later.clamped_joints == []


def test_dynamic_mode_clamps_too():
    s = scene(mode="dynamic")
    s.update({}, t=0.0)
    r = s.update({"hinge": 4.0}, t=0.02)
    assert r.clamped_joints == ["hinge"] and s.joint_positions()["hinge"] == 1.0


# -- the other policy: free -------------------------------------------------------
def test_free_leaves_values_as_given():
    s = scene(joint_limits="free")
    r = s.update({"hinge": 2.0, "slide": 0.2})
    assert r.clamped_joints == []
    q = s.joint_positions()
    assert q["hinge"] == 2.0 and q["slide"] == 0.2
    assert bone_z_angle(r, "arm") == pytest.approx(2.0)
    clamped = scene().update({"hinge": 2.0, "slide": 0.2})
    assert not np.allclose(nodes(r)["flexor"], nodes(clamped)["flexor"])


def test_switching_free_to_clamp_clamps_the_kept_value():
    s = scene(joint_limits="free")
    s.update({"hinge": 2.0})
    s.set_options(joint_limits="clamp")
    r = s.update({})
    assert r.clamped_joints == ["hinge"] and s.joint_positions()["hinge"] == 1.0


@pytest.mark.parametrize("bad", ["wrap", "", None, True, "CLAMP"])
def test_unknown_policy_is_refused(bad):
    s = scene()
    with pytest.raises(ValueError, match="joint_limits"):
        s.set_options(joint_limits=bad)
    assert s.options.joint_limits == "clamp"


@pytest.mark.parametrize("policy", JOINT_LIMIT_POLICIES)
@pytest.mark.parametrize("bad", ["1.0", b"1", True, np.bool_(False), None, math.nan, math.inf,
                                 [1.0]])
def test_non_numeric_positions_are_refused_under_both_policies(policy, bad):
    s = scene(joint_limits=policy)
    s.update({"hinge": 0.3})
    r = s.update({"hinge": bad, "slide": 0.01})
    assert r.rejected_joints == ["hinge"] and r.clamped_joints == []
    q = s.joint_positions()
    assert q["hinge"] == 0.3 and q["slide"] == 0.01


# -- the helpers stay pure ------------------------------------------------------------
def test_apply_positions_does_not_clamp_and_clamp_does_not_write_its_input():
    sk = scene().model.skeleton
    q0 = np.zeros(len(sk.input_joints))
    q, unknown, bad = sk.apply_positions(q0, {"hinge": 2.0})
    assert q[sk.input_index["hinge"]] == 2.0 and not unknown and not bad
    assert not q0.any()                                   # a new vector
    before = q.copy()
    out, names = sk.clamp_to_limits(q)
    np.testing.assert_array_equal(q, before)              # input untouched
    assert names == ["hinge"] and out[sk.input_index["hinge"]] == 1.0
    assert out is not q
    same, none = sk.clamp_to_limits(out)
    assert none == [] and np.array_equal(same, out)


# -- the bundled arm -------------------------------------------------------------------
def test_bundled_arm_clamps_an_absurd_angle_instead_of_using_it():
    s = Scene.from_file(bundled_scene_path())
    sk = s.model.skeleton
    r = s.update({"elbow_flexion": 1.7e308, "shoulder_rotation": -5.0})
    assert r.clamped_joints == ["shoulder_rotation", "elbow_flexion"]
    assert not r.posture_rejected
    q = s.joint_positions()
    assert q["elbow_flexion"] == sk.input_upper[sk.input_index["elbow_flexion"]]
    assert q["shoulder_rotation"] == sk.input_lower[sk.input_index["shoulder_rotation"]]
    for m in r:
        assert np.isfinite(m.nodes).all() and math.isfinite(m.length)
