"""Tests of muscle_ros.io.osim (OpenSim .osim -> scene) and ``muscle-ros import-osim``.

Small .osim documents written here cover each supported element (what it becomes, and
that the scene moves as OpenSim's kinematics says) and each refused one (a clear error
naming the element). arm26 (OpenSim's two-joint arm, found beside the repository in
shared/data/opensim) is imported, checked as ``muscle-ros check`` does, swept, and its
lengths compared with OpenSim 4.6's own (test/data/arm26_opensim_lengths.json, written
with the opensim package; OpenSim is not needed to run these tests).
"""
import json
import math
import pathlib

import numpy as np
import pytest
import yaml

from muscle_ros.cli import main as cli_main
from muscle_ros.io.osim import (SPECIFIC_TENSION, OsimError, import_osim, import_osim_text,
                                scene_document, scene_yaml)
from muscle_ros.io.scene_file import load_scene_text
from muscle_ros.model.scene import Scene
from muscle_ros.summary import rest_update_problems

HERE = pathlib.Path(__file__).resolve().parent
ARM26 = HERE.parents[1] / "shared" / "data" / "opensim" / "arm26.osim"
REFERENCE = HERE / "data" / "arm26_opensim_lengths.json"
needs_arm26 = pytest.mark.skipif(not ARM26.exists(),
                                 reason=f"arm26.osim not found at {ARM26} (OpenSim's example "
                                        "model, kept beside the repository)")


# ----------------------------------------------------------------------------
# Small documents
# ----------------------------------------------------------------------------
def offset(name, parent, xyz="0 0 0", rpy="0 0 0"):
    return (f"<PhysicalOffsetFrame name='{name}'><socket_parent>{parent}</socket_parent>"
            f"<translation>{xyz}</translation><orientation>{rpy}</orientation>"
            "</PhysicalOffsetFrame>")


def coordinate(name, lo=-2.0, hi=2.0, default=0.0, locked=False):
    return (f"<Coordinate name='{name}'><default_value>{default}</default_value>"
            f"<range>{lo} {hi}</range><locked>{'true' if locked else 'false'}</locked>"
            "</Coordinate>")


def pin(name="elbow", parent="/bodyset/upper", child="/bodyset/lower", xyz="0 -0.3 0",
        rpy="0 0 0", coord="elbow_flex", tag="PinJoint", coords=None):
    coords = coords if coords is not None else coordinate(coord)
    return (f"<{tag} name='{name}'><socket_parent_frame>{name}_p</socket_parent_frame>"
            f"<socket_child_frame>{name}_c</socket_child_frame>"
            f"<coordinates>{coords}</coordinates><frames>{offset(name + '_p', parent, xyz, rpy)}"
            f"{offset(name + '_c', child)}</frames></{tag}>")


def weld(name="base_weld", parent="/ground", child="/bodyset/upper", xyz="0 1 0"):
    return (f"<WeldJoint name='{name}'><socket_parent_frame>{name}_p</socket_parent_frame>"
            f"<socket_child_frame>{name}_c</socket_child_frame><frames>"
            f"{offset(name + '_p', parent, xyz)}{offset(name + '_c', child)}</frames>"
            "</WeldJoint>")


def axis(label, axis_xyz, coord="", fn="<Constant name='function'><value>0</value></Constant>"):
    return (f"<TransformAxis name='{label}'><coordinates>{coord}</coordinates>"
            f"<axis>{axis_xyz}</axis>{fn}</TransformAxis>")


def linear(a, b=0.0):
    return f"<LinearFunction name='function'><coefficients>{a} {b}</coefficients></LinearFunction>"


def custom(name="elbow", axes=None, coords=None, parent="/bodyset/upper", xyz="0 -0.3 0"):
    axes = axes if axes is not None else [
        axis("rotation1", "0 0 1", "elbow_flex", linear(1)), axis("rotation2", "0 1 0"),
        axis("rotation3", "1 0 0"), axis("translation1", "1 0 0"),
        axis("translation2", "0 1 0"), axis("translation3", "0 0 1")]
    coords = coords if coords is not None else coordinate("elbow_flex")
    return (f"<CustomJoint name='{name}'><socket_parent_frame>{name}_p</socket_parent_frame>"
            f"<socket_child_frame>{name}_c</socket_child_frame><coordinates>{coords}"
            f"</coordinates><frames>{offset(name + '_p', parent, xyz)}"
            f"{offset(name + '_c', '/bodyset/lower')}</frames>"
            f"<SpatialTransform>{''.join(axes)}</SpatialTransform></CustomJoint>")


def point(name, body, loc, tag="PathPoint", extra=""):
    return (f"<{tag} name='{name}'><socket_parent_frame>/bodyset/{body}</socket_parent_frame>"
            f"<location>{loc}</location>{extra}</{tag}>")


def muscle(name="flexor", points=None, wraps="", force=500.0, slack=0.05):
    points = points if points is not None else [point("P1", "upper", "0.02 -0.1 0"),
                                                point("P2", "lower", "0.02 -0.05 0")]
    return (f"<Thelen2003Muscle name='{name}'><GeometryPath name='geometrypath'>"
            f"<PathPointSet><objects>{''.join(points)}</objects></PathPointSet>"
            f"<PathWrapSet><objects>{wraps}</objects></PathWrapSet></GeometryPath>"
            f"<max_isometric_force>{force}</max_isometric_force>"
            f"<tendon_slack_length>{slack}</tendon_slack_length></Thelen2003Muscle>")


def pathwrap(obj, rng="-1 -1"):
    return (f"<PathWrap name='pw_{obj}'><wrap_object>{obj}</wrap_object>"
            f"<range>{rng}</range></PathWrap>")


def model(joints=None, muscles=None, upper_wraps="", lower_wraps="", extra="", version=40000):
    joints = joints if joints is not None else weld() + pin()
    muscles = muscles if muscles is not None else muscle()

    def body(name, wraps):
        return (f"<Body name='{name}'><WrapObjectSet name='w'><objects>{wraps}</objects>"
                "</WrapObjectSet></Body>")
    return (f"<?xml version='1.0' encoding='UTF-8'?><OpenSimDocument Version='{version}'>"
            "<Model name='two_link'><Ground name='ground'/><BodySet name='bodyset'><objects>"
            f"{body('upper', upper_wraps)}{body('lower', lower_wraps)}</objects></BodySet>"
            f"<JointSet name='jointset'><objects>{joints}</objects></JointSet>"
            f"<ForceSet name='forceset'><objects>{muscles}</objects></ForceSet>{extra}"
            "</Model></OpenSimDocument>")


def compiled(text, **options):
    """Import, write as YAML, read it back and compile: what a user gets."""
    scene = import_osim_text(text, "test.osim", **options)
    spec = load_scene_text(scene_yaml(scene), ".", source="test.yaml")
    return scene, spec, Scene(spec)


def node_positions(result, name):
    return np.asarray(result[name].nodes)


# ----------------------------------------------------------------------------
# Supported elements
# ----------------------------------------------------------------------------
def test_pin_and_weld_joints_become_a_revolute_named_after_the_coordinate_and_a_fixed_joint():
    scene, spec, sc = compiled(model())
    joints = {j["name"]: j for j in scene["skeleton"]["joints"]}
    assert scene["skeleton"]["bones"] == ["ground", "upper", "lower"]
    assert joints["base_weld"]["type"] == "fixed"
    assert joints["elbow_flex"]["type"] == "revolute"
    assert joints["elbow_flex"]["limit"] == {"lower": -2.0, "upper": 2.0}
    # the pin's z (OpenSim) is the scene's -y (ROS: p = (x, -z, y)); the child frame is the
    # joint frame, so its axis is the joint frame's z
    assert joints["elbow_flex"]["axis"] == [0.0, 0.0, 1.0]
    problems, result, _ = rest_update_problems(spec)
    assert problems == []


def test_a_pin_joint_moves_a_bound_point_as_opensim_kinematics_says():
    """A pin about z of a joint frame rotated 90 deg about x: a point of the child moves
    as p = o + Rx(90) Rz(q) p_local, in ground coordinates."""
    text = model(joints=weld() + pin(rpy=f"{math.pi / 2} 0 0"))
    _, _, sc = compiled(text, axes="opensim")
    q = 0.7
    res = sc.update({"elbow_flex": q})
    p_end = node_positions(res, "flexor")[-1]
    # OpenSim: lower body at ground + (0, 1, 0) + (0, -0.3, 0), rotated by Rx(90) Rz(q)
    rx = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
    rz = np.array([[math.cos(q), -math.sin(q), 0], [math.sin(q), math.cos(q), 0], [0, 0, 1]])
    expected = np.array([0, 0.7, 0]) + rx @ rz @ np.array([0.02, -0.05, 0.0])
    assert np.allclose(p_end, expected, atol=1e-9)


def test_ros_axes_rotate_ground_coordinates_to_z_up():
    _, spec_ros, _ = compiled(model(), axes="ros")
    _, spec_os, _ = compiled(model(), axes="opensim")
    p_ros = spec_ros.muscles[0].nodes[0].position
    p_os = spec_os.muscles[0].nodes[0].position
    assert np.allclose(p_ros, [p_os[0], -p_os[2], p_os[1]])
    assert p_ros[2] == pytest.approx(0.9)            # 1 m up, minus 0.1 m on the upper body


def test_custom_joint_with_intercept_negative_slope_and_constant_offsets():
    axes = [axis("rotation1", "0 0 2", "elbow_flex", linear(-1, 0.3)),
            axis("rotation2", "0 1 0"), axis("rotation3", "1 0 0"),
            axis("translation1", "1 0 0", "", "<Constant name='function'><value>0.01</value>"
                 "</Constant>"),
            axis("translation2", "0 1 0"), axis("translation3", "0 0 1")]
    scene, spec, sc = compiled(model(joints=weld() + custom(axes=axes)), axes="opensim")
    joints = {j["name"]: j for j in scene["skeleton"]["joints"]}
    assert joints["elbow_flex"]["axis"] == [0.0, 0.0, -1.0]      # normalised, slope -1
    for q in (0.0, 0.5, -1.2):
        res = sc.update({"elbow_flex": q})
        angle = -q + 0.3
        rz = np.array([[math.cos(angle), -math.sin(angle), 0],
                       [math.sin(angle), math.cos(angle), 0], [0, 0, 1]])
        expected = np.array([0.01, 0.7, 0]) + rz @ np.array([0.02, -0.05, 0])
        assert np.allclose(node_positions(res, "flexor")[-1], expected, atol=1e-9), q


def test_custom_joint_coordinate_driving_two_axes_gives_a_mimic_and_translations_come_first():
    axes = [axis("rotation1", "0 0 1", "knee", linear(1)), axis("rotation2", "0 1 0"),
            axis("rotation3", "1 0 0"), axis("translation1", "1 0 0", "knee", linear(0.02)),
            axis("translation2", "0 1 0"), axis("translation3", "0 0 1")]
    text = model(joints=weld() + custom(axes=axes, coords=coordinate("knee", -1, 1)))
    scene, spec, sc = compiled(text, axes="opensim")
    joints = {j["name"]: j for j in scene["skeleton"]["joints"]}
    assert joints["elbow_translation1"]["type"] == "prismatic"
    assert joints["elbow_translation1"]["mimic"] == {"joint": "knee", "multiplier": 0.02,
                                                     "offset": 0.0}
    assert "elbow_translation1" in scene["skeleton"]["bones"]     # the intermediate bone
    q = 0.8
    res = sc.update({"knee": q})
    rz = np.array([[math.cos(q), -math.sin(q), 0], [math.sin(q), math.cos(q), 0], [0, 0, 1]])
    # X = translate(0.02 q along the parent's x) then rotate
    expected = np.array([0.02 * q, 0.7, 0]) + rz @ np.array([0.02, -0.05, 0])
    assert np.allclose(node_positions(res, "flexor")[-1], expected, atol=1e-9)


def test_a_mimic_of_a_coordinate_whose_named_axis_has_slope_minus_one():
    """The named joint's value is the coordinate (its axis flipped); the mimic follows the
    coordinate with its own slope, not the flipped one."""
    axes = [axis("rotation1", "0 0 1"), axis("rotation2", "0 1 0", "b", linear(-1)),
            axis("rotation3", "1 0 0"), axis("translation1", "1 0 0"),
            axis("translation2", "0 1 0"), axis("translation3", "0 0 1", "b", linear(0.03))]
    text = model(joints=weld() + custom(axes=axes, coords=coordinate("b")))
    scene, _, sc = compiled(text, axes="opensim")
    mimic = {j["name"]: j for j in scene["skeleton"]["joints"]}["elbow_translation3"]["mimic"]
    assert mimic["multiplier"] == 0.03
    for b in (-0.9, 0.4, 1.3):
        ry = np.array([[math.cos(-b), 0, math.sin(-b)], [0, 1, 0],
                       [-math.sin(-b), 0, math.cos(-b)]])
        expected = np.array([0.0, 0.7, 0.03 * b]) + ry @ np.array([0.02, -0.05, 0.0])
        assert np.allclose(node_positions(sc.update({"b": b}), "flexor")[-1], expected,
                           atol=1e-9), b


def test_joint_kinematics_match_opensim_when_it_is_installed(tmp_path):
    """Pin, Gimbal, Universal and a three-coordinate CustomJoint (non-orthogonal axes,
    intercepts, coordinate-driven and constant translations) against OpenSim's own
    PathPoint.getLocationInGround at random postures. OpenSim is an optional peer."""
    osim = pytest.importorskip("opensim", reason="the opensim package (an optional peer, "
                                                 "pip install opensim==4.6) is not installed")
    cases = [
        weld() + pin(rpy="0.3 -0.5 1.1", coord="a"),
        weld() + pin(tag="GimbalJoint", rpy="0.3 0.2 0.1",
                     coords=coordinate("a") + coordinate("b") + coordinate("c")),
        weld() + pin(tag="UniversalJoint", rpy="0.3 0.2 0.1",
                     coords=coordinate("a") + coordinate("b")),
        weld() + custom(axes=[
            axis("rotation1", "0.2 0 1", "a", linear(1, 0.1)),
            axis("rotation2", "0 1 0.3", "b", linear(-1)), axis("rotation3", "1 0 0", "c",
                                                                 linear(1)),
            axis("translation1", "1 0 0", "a", linear(0.05)),
            axis("translation2", "0 1 0", "", "<Constant name='function'><value>0.02"
                 "</value></Constant>"),
            axis("translation3", "0 0 1", "b", linear(0.03))],
            coords=coordinate("a") + coordinate("b") + coordinate("c"))]
    pts = [point("O", "upper", "0.02 -0.1 0.01"), point("I", "lower", "0.03 -0.05 0.02")]
    rng = np.random.default_rng(3)
    for joints in cases:
        text = model(joints=joints, muscles=muscle(points=pts)).replace(
            "</WrapObjectSet></Body>", "</WrapObjectSet><mass>1</mass>"
            "<inertia>0.01 0.01 0.01 0 0 0</inertia></Body>")     # OpenSim needs masses
        path = tmp_path / "fk.osim"
        path.write_text(text)
        m = osim.Model(str(path))
        state = m.initSystem()
        names = [m.getCoordinateSet().get(i).getName()
                 for i in range(m.getCoordinateSet().getSize())]
        _, _, sc = compiled(text, axes="opensim")
        end = m.getMuscles().get(0).getGeometryPath().getPathPointSet().get(1)
        for _ in range(10):
            q = {n: float(rng.uniform(-1.5, 1.5)) for n in names}
            for n, v in q.items():
                m.getCoordinateSet().get(n).setValue(state, v, False)
            m.realizePosition(state)
            g = osim.PathPoint.safeDownCast(end).getLocationInGround(state)
            ours = node_positions(sc.update(q), "flexor")[-1]
            assert np.allclose(ours, [g.get(0), g.get(1), g.get(2)], atol=1e-6)


def test_default_values_are_the_rest_posture_and_a_multiplier_function_scales():
    axes = [axis("rotation1", "0 0 1", "elbow_flex",
                 "<MultiplierFunction name='function'><function>" + linear(-2, 0.0)
                 .replace("name='function'", "name='f'") + "</function><scale>0.5</scale>"
                 "</MultiplierFunction>"),
            axis("rotation2", "0 1 0"), axis("rotation3", "1 0 0"), axis("translation1", "1 0 0"),
            axis("translation2", "0 1 0"), axis("translation3", "0 0 1")]
    text = model(joints=weld() + custom(axes=axes, coords=coordinate("elbow_flex",
                                                                     default=0.5)))
    scene, spec, sc = compiled(text, axes="opensim")
    assert spec.skeleton.rest == {"elbow_flex": 0.5}
    assert {j["name"]: j for j in scene["skeleton"]["joints"]}["elbow_flex"]["axis"] == [
        0.0, 0.0, -1.0]                                   # slope -2 x 0.5 = -1
    # positions are authored at the rest posture (q = 0.5: a rotation by -0.5 about z)
    c, s_ = math.cos(-0.5), math.sin(-0.5)
    expected = np.array([0, 0.7, 0]) + np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]]) @ [
        0.02, -0.05, 0.0]
    assert np.allclose(spec.muscles[0].nodes[-1].position, expected, atol=1e-7)
    assert np.allclose(node_positions(sc.update({}), "flexor")[-1], expected, atol=1e-7)


def test_slider_universal_gimbal_and_locked_coordinates():
    slider = pin(name="slide", tag="SliderJoint", coord="s")
    scene, _, sc = compiled(model(joints=weld() + slider), axes="opensim")
    j = {j["name"]: j for j in scene["skeleton"]["joints"]}["s"]
    assert j["type"] == "prismatic" and j["axis"] == [1.0, 0.0, 0.0]
    res = sc.update({"s": 0.1})
    assert np.allclose(node_positions(res, "flexor")[-1], [0.12, 0.65, 0.0], atol=1e-9)

    uni = pin(tag="UniversalJoint", coords=coordinate("a") + coordinate("b"))
    scene, _, _ = compiled(model(joints=weld() + uni))
    names = [j["name"] for j in scene["skeleton"]["joints"]]
    assert names == ["base_weld", "a", "b"]
    gim = pin(tag="GimbalJoint", coords=coordinate("a") + coordinate("b", locked=True,
                                                                        default=0.4)
              + coordinate("c"))
    scene, _, _ = compiled(model(joints=weld() + gim))
    names = [j["name"] for j in scene["skeleton"]["joints"]]
    assert "b" not in names and {"a", "c"} <= set(names)       # b is frozen at 0.4


def test_via_points_are_bound_to_their_bodies_and_the_belly_radius_comes_from_the_force():
    pts = [point("O", "upper", "0.02 -0.05 0"), point("V", "upper", "0.03 -0.2 0"),
           point("I", "lower", "0.02 -0.05 0")]
    scene, spec, sc = compiled(model(muscles=muscle(points=pts, force=800.0)))
    m = spec.muscles[0]
    assert [n.dynamic for n in m.nodes] == [False, False, False]
    assert [list(n.bones) for n in m.nodes] == [["upper"], ["upper"], ["lower"]]
    r = math.sqrt(800.0 / SPECIFIC_TENSION / math.pi)
    assert m.mesh.belly_radius == pytest.approx(r, abs=1e-5)
    assert 0.019 < r < 0.021                     # 800 N at 61 N/cm^2: 13 cm^2, r 20 mm


@pytest.mark.parametrize("shape, xml, field_shape", [
    ("sphere", "<WrapSphere name='obj'><translation>0 -0.3 0</translation>"
               "<radius>0.02</radius></WrapSphere>", "ellipsoid"),
    ("ellipsoid", "<WrapEllipsoid name='obj'><translation>0 -0.3 0</translation>"
                  "<dimensions>0.03 0.02 0.02</dimensions></WrapEllipsoid>", "ellipsoid"),
    ("cylinder", "<WrapCylinder name='obj'><translation>0 -0.3 0</translation>"
                 "<radius>0.02</radius><length>0.04</length></WrapCylinder>", "capsule"),
])
def test_wrap_objects_become_fields_with_dynamic_nodes_that_stay_outside(shape, xml, field_shape):
    # a flexor over the front of the joint; the object sits on the joint axis
    pts = [point("O", "upper", "0.03 -0.1 0"), point("I", "lower", "0.03 -0.08 0")]
    text = model(muscles=muscle(points=pts, wraps=pathwrap("obj")), upper_wraps=xml)
    scene, spec, sc = compiled(text, axes="opensim")
    (f,) = spec.fields
    assert f.shape == field_shape and f.muscles == ["flexor"] and f.effect == "repel"
    assert f.bone == "upper"
    nodes = spec.muscles[0].nodes
    assert nodes[0].dynamic is False and nodes[-1].dynamic is False
    assert sum(n.dynamic for n in nodes) >= 6
    # the OpenSim surface as it is, a surface wrap: the core puts the band inside it, so
    # that the band's outer edge is the OpenSim surface (0.02 m)
    assert f.wrap == "surface" and f.side == "all"
    opensim = [0.03, 0.02, 0.02] if shape == "ellipsoid" else [0.02] * 3
    assert list(f.radii[:2]) == pytest.approx(opensim[:2])
    fs = sc.model.lines.fields
    radius = fs.radii[0, 0]
    if field_shape == "ellipsoid":   # band edge at scaled radius 1 + h / (smallest radius)
        edge = fs.radii[0] * (1.0 + f.influence / min(fs.radii[0]))
        assert edge == pytest.approx(opensim)
    else:
        assert radius + f.influence == pytest.approx(0.02)
    centre = np.array([0.0, 0.7, 0.0])
    # flexing the joint by 100 deg presses the line onto the object: every node stays
    # outside the field surface and the update converges with finite numbers
    for q in np.linspace(0.0, 1.75, 15):
        res = sc.update({"elbow_flex": float(q)})
        assert res.converged
        p = node_positions(res, "flexor")
        assert np.isfinite(p).all()
    d = np.linalg.norm((p - centre)[:, :2], axis=1)
    assert d.min() > radius


def test_outside_margin_keeps_the_opensim_surface_as_field_surface():
    xml = ("<WrapSphere name='obj'><translation>0 -0.3 0</translation>"
           "<radius>0.02</radius></WrapSphere>")
    pts = [point("O", "upper", "0.03 -0.1 0"), point("I", "lower", "0.03 -0.08 0")]
    text = model(muscles=muscle(points=pts, wraps=pathwrap("obj")), upper_wraps=xml)
    _, spec, sc = compiled(text, margin="outside")
    assert np.allclose(spec.fields[0].radii, 0.02) and spec.fields[0].wrap == "band"
    assert np.allclose(sc.model.lines.fields.radii, 0.02)


def test_a_quadrant_puts_the_dynamic_nodes_on_its_side():
    # the straight line runs through the sphere's centre plane; +x / -x quadrants decide
    pts = [point("O", "upper", "0.005 -0.2 0"), point("I", "lower", "0.005 -0.1 0")]
    sides = {}
    for q in ("+x", "-x"):
        xml = (f"<WrapSphere name='obj'><translation>0 -0.3 0</translation>"
               f"<quadrant>{q}</quadrant><radius>0.02</radius></WrapSphere>")
        text = model(muscles=muscle(points=pts, wraps=pathwrap("obj")), upper_wraps=xml)
        _, spec, _ = compiled(text, axes="opensim")
        xs = [n.position[0] for n in spec.muscles[0].nodes if n.dynamic]
        sides[q] = (min(xs), max(xs))
    assert sides["+x"][0] > -1e-9 and sides["+x"][1] > 0.015
    assert sides["-x"][1] < 1e-9 and sides["-x"][0] < -0.015


@pytest.mark.parametrize("quadrant, side", [("x", "+x"), ("+x", "+x"), ("-y", "-y"),
                                            ("z", "+z"), ("all", "all")])
def test_a_quadrant_becomes_the_fields_side(quadrant, side):
    pts = [point("O", "upper", "0.03 -0.1 0"), point("I", "lower", "0.03 -0.08 0")]
    xml = (f"<WrapSphere name='obj'><translation>0 -0.3 0</translation>"
           f"<quadrant>{quadrant}</quadrant><radius>0.02</radius></WrapSphere>")
    text = model(muscles=muscle(points=pts, wraps=pathwrap("obj")), upper_wraps=xml)
    assert compiled(text, axes="opensim")[1].fields[0].side == "all"     # the default
    _, spec, sc = compiled(text, axes="opensim", quadrants="side")
    assert spec.fields[0].side == side
    for q in np.linspace(0.0, 1.75, 8):                # converges, finite, either way
        res = sc.update({"elbow_flex": float(q)})
        assert res.converged and np.isfinite(node_positions(res, "flexor")).all()



@pytest.mark.parametrize("quadrant", ["z", "-z"])
def test_a_cylinder_quadrant_along_its_axis_is_refused_as_a_side_at_import(quadrant):
    """A capsule cannot be cut across z (its distance does not depend on z): with
    ``quadrants="side"`` the import refuses, naming the wrap object and its line, rather
    than writing a scene that fails at load; the default keeps the quadrant as a start."""
    pts = [point("O", "upper", "0.03 -0.1 0"), point("I", "lower", "0.03 -0.08 0")]
    xml = (f"<WrapCylinder name='pin'><translation>0 -0.3 0</translation>"
           f"<quadrant>{quadrant}</quadrant><radius>0.02</radius><length>0.04</length>"
           "</WrapCylinder>")
    text = model(muscles=muscle(points=pts, wraps=pathwrap("pin")), upper_wraps=xml)
    with pytest.raises(OsimError, match=r"WrapCylinder 'pin': quadrant -?z runs along") as err:
        import_osim_text(text, axes="opensim", quadrants="side")
    assert err.value.line is not None
    assert compiled(text, axes="opensim")[1].fields[0].side == "all"

def test_a_wrap_range_limits_dynamic_nodes_to_its_spans():
    xml = ("<WrapSphere name='obj'><translation>0 -0.3 0</translation>"
           "<radius>0.02</radius></WrapSphere>")
    pts = [point("O", "upper", "0.03 -0.1 0"), point("V", "upper", "0.03 -0.2 0"),
           point("I", "lower", "0.03 -0.08 0")]
    text = model(muscles=muscle(points=pts, wraps=pathwrap("obj", "1 2")), upper_wraps=xml)
    _, spec, _ = compiled(text, axes="opensim")
    dyn = [n.dynamic for n in spec.muscles[0].nodes]
    # span O-V may get nodes only if the sphere can reach it; span V-I never
    last_fixed = max(i for i, d in enumerate(dyn[:-1]) if not d)
    assert not any(dyn[last_fixed + 1:])


def test_the_yaml_is_commented_and_reads_back_to_the_same_scene():
    text = scene_yaml(import_osim_text(model(), "m.osim"))
    assert text.startswith("# Scene imported from the OpenSim model 'two_link'")
    assert "# P1" in text and "sigma = 61 N/cm^2" in text
    assert yaml.safe_load(text) == scene_document(import_osim_text(model(), "m.osim"))


# ----------------------------------------------------------------------------
# Refused elements (and the approximations that replace them on request)
# ----------------------------------------------------------------------------
REFUSED = {
    "BallJoint": (weld() + pin(tag="BallJoint", coords=coordinate("a") + coordinate("b")
                               + coordinate("c")), "joint 'elbow' (<BallJoint>)"),
    "FreeJoint": (weld() + pin(tag="FreeJoint"), "joint 'elbow' (<FreeJoint>)"),
    "SimmSpline": (weld() + custom(axes=[axis("rotation1", "0 0 1", "elbow_flex",
                                              "<SimmSpline name='function'><x>0 1</x>"
                                              "<y>0 1</y></SimmSpline>")]),
                   "joint 'elbow' (<CustomJoint>) axis rotation1: <SimmSpline>"),
    "two coordinates": (weld() + custom(axes=[axis("rotation1", "0 0 1", "elbow_flex b",
                                                   linear(1))],
                                        coords=coordinate("elbow_flex") + coordinate("b")),
                        "axis rotation1: driven by 2 coordinates"),
    "misnamed function": (weld() + custom(axes=[axis("rotation1", "0 0 1", "elbow_flex",
                                                     linear(1).replace("'function'", "'f'"))]),
                          "<LinearFunction name='f'> must be named 'function'"),
    "slope 2 only": (weld() + custom(axes=[axis("rotation1", "0 0 1", "elbow_flex",
                                                linear(2))]),
                     "coordinate 'elbow_flex' drives no axis with slope +-1"),
    "unknown socket": (weld() + pin(parent="/bodyset/uper"),
                       "socket '/bodyset/uper' names no frame of this joint and no body"),
}


@pytest.mark.parametrize("what", sorted(REFUSED))
def test_refused_joints_name_the_joint_and_the_element(what):
    joints, message = REFUSED[what]
    with pytest.raises(OsimError) as err:
        import_osim_text(model(joints=joints), "bad.osim")
    assert message in str(err.value)
    assert str(err.value).startswith("bad.osim:")          # file and line


def test_unconnected_body_is_refused():
    with pytest.raises(OsimError, match="body 'lower' is not the child of any joint"):
        import_osim_text(model(joints=weld()), "bad.osim")


CONDITIONAL = point("C", "upper", "0.03 -0.25 0", "ConditionalPathPoint",
                    "<socket_coordinate>/jointset/elbow/elbow_flex</socket_coordinate>"
                    "<range>0 1</range>")
MOVING = ("<MovingPathPoint name='M'><socket_parent_frame>/bodyset/upper</socket_parent_frame>"
          "<x_location><SimmSpline name='f'><x>-1 0 1</x><y>0.01 0.02 0.03</y></SimmSpline>"
          "</x_location><socket_x_coordinate>/jointset/elbow/elbow_flex</socket_x_coordinate>"
          "<y_location><Constant name='f'><value>-0.25</value></Constant></y_location>"
          "<z_location><Constant name='f'><value>0</value></Constant></z_location>"
          "</MovingPathPoint>")


@pytest.mark.parametrize("tag, xml", [("ConditionalPathPoint", CONDITIONAL),
                                      ("MovingPathPoint", MOVING)])
def test_conditional_and_moving_points_are_refused_or_made_dynamic(tag, xml):
    pts = [point("O", "upper", "0.02 -0.1 0"), xml, point("I", "lower", "0.02 -0.05 0")]
    text = model(muscles=muscle(points=pts))
    with pytest.raises(OsimError) as err:
        import_osim_text(text, "bad.osim")
    assert f"path point '{'C' if tag.startswith('C') else 'M'}' (<{tag}>)" in str(err.value)
    assert "--approximate" in str(err.value)
    scene, spec, sc = compiled(text, approximate=True, axes="opensim")
    node = spec.muscles[0].nodes[1]
    assert node.dynamic and list(node.bones) == ["upper"]
    assert np.allclose(node.position, [0.02 if tag.startswith("M") else 0.03, 0.75, 0.0])
    assert any(tag in a for a in scene["_header"]["approximations"])
    assert "# APPROXIMATED:" in scene_yaml(scene)
    assert sc.update({"elbow_flex": 0.5}).converged


def test_an_end_point_must_be_a_plain_path_point():
    pts = [CONDITIONAL, point("I", "lower", "0.02 -0.05 0")]
    with pytest.raises(OsimError, match="end point 'C' is a ConditionalPathPoint"):
        import_osim_text(model(muscles=muscle(points=pts)), "bad.osim", approximate=True)


def test_a_torus_is_refused_or_left_out():
    xml = ("<WrapTorus name='ring'><translation>0 -0.3 0</translation>"
           "<inner_radius>0.01</inner_radius><outer_radius>0.03</outer_radius></WrapTorus>")
    text = model(muscles=muscle(wraps=pathwrap("ring")), upper_wraps=xml)
    with pytest.raises(OsimError, match=r"wrap object 'ring' \(<WrapTorus> on body 'upper'"):
        import_osim_text(text, "bad.osim")
    scene, spec, _ = compiled(text, approximate=True)
    assert spec.fields == [] and any("WrapTorus 'ring'" in a
                                     for a in scene["_header"]["approximations"])


def test_unknown_wrap_types_and_constraints_are_refused():
    xml = "<WrapSphereObst name='obst'><radius>0.02</radius></WrapSphereObst>"
    with pytest.raises(OsimError, match=r"wrap object 'obst' \(<WrapSphereObst>"):
        import_osim_text(model(upper_wraps=xml), "bad.osim")
    cons = ("<ConstraintSet name='c'><objects><CoordinateCouplerConstraint name='couple'/>"
            "</objects></ConstraintSet>")
    with pytest.raises(OsimError, match="CoordinateCouplerConstraint 'couple'"):
        import_osim_text(model(extra=cons), "bad.osim")
    scene = import_osim_text(model(extra=cons), "bad.osim", approximate=True)
    assert any("constraints ignored" in a for a in scene["_header"]["approximations"])


@pytest.mark.parametrize("text, message", [
    ("<?xml version='1.0'?><!DOCTYPE x [<!ENTITY a 'aaaa'>]><OpenSimDocument/>",
     "<!DOCTYPE x> is not allowed"),
    ("<OpenSimDocument><Model>", "malformed XML"),
    ("", "empty document"),
    ("<robot name='r'/>", "expected an <OpenSimDocument> root element, found <robot>"),
    (model(version=30000), "OpenSim 3 format"),
    (model().replace("<location>0.02 -0.1 0</location>", "<location>0.02 nan 0</location>"),
     "path point 'P1' (<PathPoint>): <location> expected 3 numbers, found 'nan'"),
])
def test_bad_documents_are_refused_with_a_located_message(text, message):
    with pytest.raises(OsimError) as err:
        import_osim_text(text, "bad.osim")
    assert message in str(err.value)


def test_mutated_documents_give_an_osim_error_or_a_working_scene():
    """Each of 150 random mutations of a small model with a wrap sphere (an element's text
    replaced by junk, an element removed or renamed) either is refused with an OsimError
    (or a SceneError naming the scene path) or imports into a scene that compiles and
    updates at rest with finite numbers: never another exception."""
    import random
    import xml.etree.ElementTree as ET
    from muscle_ros.model.errors import SceneError
    xml = ("<WrapSphere name='obj'><translation>0 -0.3 0</translation><quadrant>-x</quadrant>"
           "<radius>0.02</radius></WrapSphere>")
    pts = [point("O", "upper", "0.03 -0.1 0"), point("V", "upper", "0.03 -0.2 0"),
           point("I", "lower", "0.03 -0.08 0")]
    base = model(joints=weld() + custom(), muscles=muscle(points=pts, wraps=pathwrap("obj")),
                 upper_wraps=xml)
    rng = random.Random(7)
    junk = ["", "nan", "1e999", "abc", "-1", "0", "1 2", "0 0 0", "1e-12", "1e5 0 0",
            "/bodyset/nope", "true", "+w", "2 1", "1e-12 1e-12 1e-12"]
    outcomes = {"refused": 0, "imported": 0}
    for _ in range(150):
        root = ET.fromstring(base)
        parents = {c: p for p in root.iter() for c in p}
        e = rng.choice(list(parents))
        r = rng.random()
        if r < 0.5:
            e.text = rng.choice(junk)
        elif r < 0.8:
            parents[e].remove(e)
        else:
            e.tag = rng.choice(["Foo", "BallJoint", "WrapTorus", "MovingPathPoint", "Constant"])
        try:
            scene = import_osim_text(ET.tostring(root, encoding="unicode"), "m.osim")
            spec = load_scene_text(scene_yaml(scene), ".", source="m.yaml")
            problems, result, _ = rest_update_problems(spec)
        except (OsimError, SceneError) as exc:
            assert str(exc).strip()
            outcomes["refused"] += 1
            continue
        outcomes["imported"] += 1
        if not problems:
            assert np.isfinite(result.arrays.nodes).all()
    assert outcomes["refused"] > 20 and outcomes["imported"] > 20     # both paths exercised


def test_cli_writes_a_scene_that_passes_check_and_refuses_with_exit_1(tmp_path, capsys):
    src = tmp_path / "m.osim"
    src.write_text(model())
    out = tmp_path / "m.yaml"
    assert cli_main(["import-osim", str(src), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    assert cli_main(["check", str(out)]) == 0
    bad = tmp_path / "bad.osim"
    bad.write_text(model(joints=weld() + pin(tag="BallJoint")))
    assert cli_main(["import-osim", str(bad), "--out", str(tmp_path / "x.yaml")]) == 1
    assert "<BallJoint>" in capsys.readouterr().err
    assert not (tmp_path / "x.yaml").exists()
    far = tmp_path / "far.osim"                     # imports, but the scene cannot hold it
    far.write_text(model().replace("<location>0.02 -0.1 0</location>",
                                   "<location>2000 -0.1 0</location>"))
    assert cli_main(["import-osim", str(far), "--out", str(tmp_path / "far.yaml")]) == 1
    err = capsys.readouterr().err
    assert "the imported scene cannot be used" in err and "muscles[0].nodes[0].position" in err
    assert not (tmp_path / "far.yaml").exists()


# ----------------------------------------------------------------------------
# arm26
# ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def arm26():
    scene = import_osim(ARM26)
    spec = load_scene_text(scene_yaml(scene), ".", source="arm26.yaml")
    return scene, spec


@needs_arm26
def test_arm26_imports_and_passes_check(arm26):
    scene, spec = arm26
    assert spec.skeleton.bones == ["ground", "base", "r_humerus", "r_ulna_radius_hand"]
    joints = {j.name: j for j in spec.skeleton.joints}
    assert set(joints) == {"offset", "r_shoulder_elev", "r_elbow_flex"}
    assert (joints["r_elbow_flex"].lower, joints["r_elbow_flex"].upper) == pytest.approx(
        (0.0, 2.26892803))
    assert [m.name for m in spec.muscles] == ["TRIlong", "TRIlat", "TRImed", "BIClong",
                                              "BICshort", "BRA"]
    assert sorted(f.name for f in spec.fields) == ["BIClonghh", "TRI", "TRIlongglen",
                                                   "TRIlonghh"]
    # BICshort has no wrap: all six path points, all bound, no dynamic node
    bic = next(m for m in spec.muscles if m.name == "BICshort")
    assert len(bic.nodes) == 6 and not any(n.dynamic for n in bic.nodes)
    problems, result, _ = rest_update_problems(spec)
    assert problems == [] and result.converged


@needs_arm26
def test_arm26_elbow_sweep_converges_with_finite_numbers(arm26):
    _, spec = arm26
    sc = Scene(spec)
    lengths = []
    for q in np.radians(np.arange(0.0, 130.1, 2.5)):
        res = sc.update({"r_elbow_flex": float(q)})
        assert res.converged, q
        for name in ("nodes", "lengths", "vertices"):
            assert np.isfinite(getattr(res.arrays, name)).all(), (q, name)
        lengths.append([res[m.name].length for m in spec.muscles])
    lengths = np.array(lengths)
    names = [m.name for m in spec.muscles]
    # flexion lengthens the triceps and shortens the flexors
    assert (np.diff(lengths[:, names.index("TRIlat")]) >= -1e-6).all()
    assert (np.diff(lengths[:, names.index("BRA")]) <= 1e-6).all()



@needs_arm26
def test_arm26_shoulder_sweep_and_random_postures_converge_at_default_settings(arm26):
    """The near dynamic nodes of a wrapping span are at least MIN_NODE_SPACING apart
    (where MIN_NEAR_NODES allows): with
    0.9 mm over TRIlongglen (45 nodes in TRIlong's shoulder span) 21 of these 151
    shoulder postures and 682 of 2,000 random ones stopped at the iteration cap. With
    the spacing and without the solver's damping of cut steps (kernels.DAMP_BELOW),
    24 of 2,000 still did (5 of these 300: TRIlong beyond -67 deg of shoulder
    extension, line-search steps of 1/128 for some 580 iterations); with it, none.
    Each posture is reached from a reset, so each solve stands alone."""
    _, spec = arm26
    sc = Scene(spec)
    for deg in range(-60, 91):
        sc.reset()
        res = sc.update({"r_shoulder_elev": math.radians(deg)}, meshes=False)
        assert res.converged, (deg, {m.name: res[m.name].residual for m in spec.muscles})
    from muscle_ros.bench.volumes import random_postures
    postures = random_postures(sc, 300, seed=7)
    stuck = 0
    for q in postures:
        sc.reset()
        stuck += not sc.update(dict(zip(sc.joint_names, q)), meshes=False).converged
    assert stuck == 0, stuck

def _reach(sc, target, steps=40):
    sc.update({k: 0.0 for k in target})
    for f in np.linspace(0.0, 1.0, steps):
        res = sc.update({k: f * v for k, v in target.items()})
    return res


@needs_arm26
def test_arm26_lengths_against_opensim(arm26):
    """Within 1 mm of OpenSim 4.6 at every elbow posture 0-130 deg and at the shoulder
    postures where the scene's fields can follow OpenSim's wraps; BICshort (no wrap)
    to 1e-6 m everywhere, which checks the kinematics. Known gaps (doc/osim.md): TRIlong
    over TRIlonghh/TRIlongglen (quadrant-constrained wraps) at shoulder 60-90 deg (up to
    6.3 mm), BIClong over BIClonghh at 45-60 deg (up to 1.9 mm)."""
    _, spec = arm26
    sc = Scene(spec)
    ref = json.loads(REFERENCE.read_text())
    for p in ref["postures"]:
        target = {"r_elbow_flex": math.radians(p["r_elbow_flex_deg"]),
                  "r_shoulder_elev": math.radians(p["r_shoulder_elev_deg"])}
        res = _reach(sc, target)
        for name, length in p["lengths_m"].items():
            err = res[name].length - length
            known_gap = (p["r_shoulder_elev_deg"] >= 45 and name in ("TRIlong", "BIClong"))
            bound = 1e-6 if name == "BICshort" else (7e-3 if known_gap else 1e-3)
            assert abs(err) <= bound, (p, name, err)


@needs_arm26
def test_the_doc_example_runs(capsys):
    """doc/osim.md's Python block, with arm26's path put in."""
    import re
    text = (HERE.parent / "doc" / "osim.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    exec(compile(code.replace('"arm26.osim"', repr(str(ARM26))), "osim.md", "exec"), {})
    length = float(capsys.readouterr().out.strip())
    assert 0.05 < length < 0.2                       # BRA, elbow flexed 1.2 rad
