"""``muscles[i].drag``: a viscous force -drag (v - v_pred) on each dynamic node's velocity
relative to its bone-carried motion, in the dynamic mode (doc/scene_format.md). Checked against the backward-Euler recurrence of a
damped oscillator written out here, for being exactly nothing at 0, and for the reader's
errors."""
import numpy as np
import pytest
import yaml

from muscle_ros import Scene
from muscle_ros.bench.drag_study import main as drag_study_main
from muscle_ros.model.errors import SceneError

M, K, H = 0.01, 100.0, 1e-3          # kg, N/m (the anchor), s


def oscillator_doc(drag, gravity=None):
    """One dynamic node held by an anchor spring to a bone that slides along y; the two
    segments to the bound end nodes are 1 m long and 1e-6 N stiff, so the anchor is all
    that acts (their forces are 1e-8 of it)."""
    doc = {"skeleton": {"bones": ["base", "slider"], "joints": [
        {"name": "y", "type": "prismatic", "parent": "base", "child": "slider",
         "axis": [0, 1, 0], "limit": {"lower": -1.0, "upper": 1.0}}]},
        "solver": {"mode": "dynamic", "time_step": H, "tolerance": 1e-10,
                   "max_iterations": 50},
        "muscles": [{"name": "m", "node_mass": M, "drag": drag, "pretension": 1.0,
                     "belly": {"stiffness": 1e-6, "damping": 0.0},
                     "nodes": [{"position": [-1.0, 0, 0], "bone": "base"},
                               {"position": [0.0, 0, 0], "bone": "slider", "dynamic": True,
                                "anchor": K},
                               {"position": [1.0, 0, 0], "bone": "base"}]}]}
    if gravity is not None:
        doc["solver"]["gravity"] = gravity
    return yaml.safe_dump(doc)


def recurrence(drag, targets, steps_per_update, g=0.0):
    """y of the node after each update: backward Euler on m y'' = -K (y - p) - drag (y' -
    p') + m g, p interpolated linearly over each update's steps (as the kernel does)."""
    y = v = 0.0
    p_prev, out = targets[0], []
    y = p_prev + M * g / K                   # the first update: the equilibrium
    out.append(y)
    p_step = p_prev                          # the predefined position of the last step
    for p_new in targets[1:]:
        for k in range(1, steps_per_update + 1):
            p = p_prev + (p_new - p_prev) * k / steps_per_update
            y_new = ((M / H**2) * (y + H * v) + (drag / H) * (y + p - p_step) + K * p
                     + M * g) / (M / H**2 + drag / H + K)
            v, y, p_step = (y_new - y) / H, y_new, p
        out.append(y)
        p_prev = p_new
    return np.array(out)


@pytest.mark.parametrize("drag", [0.0, 0.3, 2.0])
def test_a_released_node_follows_the_backward_euler_recurrence(drag):
    targets = [0.0, 0.01, 0.01, 0.01, 0.01, -0.005, -0.005, 0.0]
    scene = Scene.from_yaml(oscillator_doc(drag))
    got = np.array([scene.update({"y": p}, t=0.01 * i, meshes=False)["m"].nodes[1, 1]
                    for i, p in enumerate(targets)])
    np.testing.assert_allclose(got, recurrence(drag, targets, 10), rtol=0, atol=1e-9)


def test_drag_damps_the_ringing_and_gravity_still_pulls():
    targets = [0.0] + [0.01] * 12
    ring = {}
    for drag in (0.0, 2.0):
        scene = Scene.from_yaml(oscillator_doc(drag, gravity=[0.0, -9.81, 0.0]))
        y = np.array([scene.update({"y": p}, t=0.01 * i, meshes=False)["m"].nodes[1, 1]
                      for i, p in enumerate(targets)])
        np.testing.assert_allclose(y, recurrence(drag, targets, 10, g=-9.81), rtol=0,
                                   atol=1e-9)
        ring[drag] = np.abs(y[6:] - (0.01 - M * 9.81 / K)).max()
    assert ring[2.0] < 0.2 * ring[0.0]


def test_drag_on_one_muscle_leaves_the_others_bit_identical():
    """Two lines in one scene, gravity on: drag on the first changes nothing, to the bit,
    in the second (each node's own arithmetic; the muscles are solved apart)."""
    def doc(drag_first):
        d = yaml.safe_load(oscillator_doc(drag_first, gravity=[0.0, 0.0, -9.81]))
        second = yaml.safe_load(yaml.safe_dump(d["muscles"][0]))
        second.update(name="n", drag=0.0)
        for node in second["nodes"]:
            node["position"][2] = 0.5
        d["muscles"].append(second)
        return yaml.safe_dump(d)
    a, b = Scene.from_yaml(doc(0.0)), Scene.from_yaml(doc(2.0))
    for i, p in enumerate([0.0, 0.02, -0.01, 0.0, 0.01]):
        ra, rb = a.update({"y": p}, t=0.01 * i), b.update({"y": p}, t=0.01 * i)
        assert ra["n"].nodes.tobytes() == rb["n"].nodes.tobytes()
        if i > 0:
            assert not np.array_equal(ra["m"].nodes, rb["m"].nodes)


def test_a_spec_built_in_a_program_with_a_bad_drag_is_refused():
    from dataclasses import replace
    from muscle_ros.io.scene_file import load_scene_text
    spec = load_scene_text(oscillator_doc(0.0), ".")
    bad = replace(spec, muscles=[replace(spec.muscles[0], drag=float("nan"))])
    with pytest.raises(SceneError, match="drag must be a finite number >= 0"):
        Scene(bad)


@pytest.mark.parametrize("value, message", [(-1.0, "expected a number >= 0"),
                                            ("a lot", "expected a number"),
                                            (1e7, "expected a number <= 1000000")])
def test_a_bad_drag_names_its_path(value, message):
    doc = yaml.safe_load(oscillator_doc(0.0))
    doc["muscles"][0]["drag"] = value
    with pytest.raises(SceneError) as err:
        Scene.from_yaml(yaml.safe_dump(doc))
    assert "muscles[0].drag" in str(err.value) and message in str(err.value)


def test_the_drag_study_prints_each_drag(capsys):
    assert drag_study_main(["--drag", "0", "2", "--postures", "6"]) == 0
    out = capsys.readouterr().out
    assert "drag 0 N s/m" in out and "drag 2 N s/m" in out
