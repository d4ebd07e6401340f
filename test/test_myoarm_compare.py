"""Tests of muscle_ros.bench.myoarm_compare: the correspondence file, the scene's shoulder
orientation, the girdle couplings, the message when MuJoCo is missing (none of these need
MuJoCo), and one comparison run when mujoco and myo-sim are importable."""
import builtins
import importlib.util
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from muscle_ros.bench import myoarm_compare as mc
from muscle_ros.io.scene_file import load_scene_file

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "config" / "maps" / "myoarm.yaml"
SCENE = ROOT / "config" / "arm.yaml"


def _write(tmp_path, text):
    p = tmp_path / "map.yaml"
    p.write_text(text, encoding="utf-8")
    return str(p)


def test_the_bundled_map_pairs_the_five_myoarm_muscles_with_the_scene():
    cmap = mc.read_map(str(MAP))
    assert cmap["muscles"] == {"brachioradialis": "BRD_tendon",
                               "deltoid_anterior": "DELT1_tendon",
                               "deltoid_middle": "DELT2_tendon",
                               "deltoid_posterior": "DELT3_tendon",
                               "pectoralis_major": "PECM2_tendon"}
    # the scene's 0 is full supination, MoBL's pro_sup -90 deg
    assert cmap["joints"]["forearm_pronation"]["offset"] == pytest.approx(-math.pi / 2)
    assert cmap["shoulder"]["joints"] == ["elv_angle_r", "shoulder_elv_r", "shoulder_rot_r"]
    assert [s[0] for s in cmap["sweeps"]] == ["elbow_flexion", "shoulder_flexion",
                                              "shoulder_abduction"]
    mc.check_map(cmap, load_scene_file(str(SCENE)), str(MAP))      # raises if not


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("brachioradialis: BRD_tendon", "brachioradialis: [BRD]"),
     r"map.yaml: muscles: expected a mapping of names to names"),
    (lambda t: t.replace("[0, 0, -1], [0, 1, 0]]", "[0, 0, 1], [0, 1, 0]]"),
     r"map.yaml: shoulder.axes: expected a rotation matrix"),
    (lambda t: t.replace("from: 0.0, to: 130.0", "from: 130.0, to: 0.0"),
     r"map.yaml: sweeps\[0\]: from must be below to"),
    (lambda t: t.replace("offset: -1.5707963", "offset: .nan"),
     r"map.yaml: joints.forearm_pronation.offset: expected a finite number"),
    (lambda t: t.replace("  driver: shoulder_elv_r\n", ""),
     r"map.yaml: girdle: expected \{driver: MUJOCO_JOINT\}"),
])
def test_a_bad_map_is_refused_naming_the_file_and_the_key(tmp_path, edit, message):
    path = _write(tmp_path, edit(MAP.read_text(encoding="utf-8")))
    with pytest.raises(ValueError, match=message):
        mc.read_map(path)


def test_a_map_naming_what_the_scene_lacks_is_refused(tmp_path):
    spec = load_scene_file(str(SCENE))
    text = MAP.read_text(encoding="utf-8")
    cmap = mc.read_map(_write(tmp_path, text.replace("  brachioradialis: BRD_tendon",
                                                     "  supinator: SUP_tendon")))
    with pytest.raises(ValueError, match=r"muscles \['supinator'\] are not in the scene"):
        mc.check_map(cmap, spec, "map.yaml")
    cmap = mc.read_map(_write(tmp_path, text.replace("{joint: shoulder_abduction,",
                                                     "{joint: wrist_flexion,")))
    with pytest.raises(ValueError, match=r"joints \['wrist_flexion'\] are not in the scene"):
        mc.check_map(cmap, spec, "map.yaml")


def test_scene_shoulder_orientation_follows_the_scene_joints():
    spec = load_scene_file(str(SCENE))
    sh = mc.SceneShoulder(spec, mc.read_map(str(MAP)))
    down = np.array([0.0, 0.0, -1.0])                     # the hanging humerus, scene axes
    assert np.allclose(sh.rotation({}), np.eye(3))
    forward = sh.rotation({"shoulder_flexion": math.pi / 2}) @ down
    sideways = sh.rotation({"shoulder_abduction": math.pi / 2}) @ down
    assert forward[0] > 0.99                              # 3.4 deg off: arm26's axis
    assert sideways[1] < -0.999                           # away from the body (-y)
    r = sh.rotation({"shoulder_rotation": 0.7, "elbow_flexion": 1.0})   # elbow: not humerus
    assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    assert math.degrees(math.acos((np.trace(r) - 1) / 2)) == pytest.approx(math.degrees(0.7))


def test_girdle_couplings_follow_their_polynomial_or_stay_frozen():
    # q1 - q1_0 = c0 + c1 x + c2 x^2 with x = q2 - q2_0; a locked joint has no second joint;
    # the third is driven by the first (a chain settles in passes)
    posture = mc.MyoArmPosture.__new__(mc.MyoArmPosture)
    posture.model = SimpleNamespace(qpos0=np.array([0.0, 0.1, 0.0, 0.0, 0.2]))
    posture.couplings = [(3, 0, np.array([0.0, 0.5, 0.0, 0.0, 0.0]), False),
                         (1, 2, np.array([0.01, -0.25, 2.0, 0.0, 0.0]), True),
                         (4, -1, np.array([0.05, 0.0, 0.0, 0.0, 0.0]), False),
                         (2, 3, np.array([0.0, 1.0, 0.0, 0.0, 0.0]), False)]
    q = np.array([0.6, 0.0, 0.0, 0.0, 0.0])
    posture._couple(q, "follow")
    x = 0.3                                                # q[2] = q[3] = 0.5 * 0.6
    assert q.tolist() == pytest.approx([0.6, 0.1 + 0.01 - 0.25 * x + 2 * x * x, x, x, 0.25])
    q = np.array([0.6, 0.0, 0.0, 0.0, 0.0])
    posture._couple(q, "frozen")                           # the girdle one stays at rest
    assert q.tolist() == pytest.approx([0.6, 0.1, 0.3, 0.3, 0.25])


def test_without_mujoco_the_comparison_stops_with_a_message(monkeypatch):
    real_import = builtins.__import__

    def no_mujoco(name, *args, **kwargs):
        if name == "mujoco":
            raise ImportError("No module named 'mujoco'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_mujoco)
    with pytest.raises(SystemExit, match=r"needs the MuJoCo python package \(pip install "
                                         r"mujoco myo-sim\), an optional peer"):
        mc.load_model(None, ["BRD_tendon"])


@pytest.mark.skipif(importlib.util.find_spec("mujoco") is None
                    or importlib.util.find_spec("myo_sim") is None,
                    reason="mujoco and myo-sim (optional peers, PyPI) are not installed")
def test_the_comparison_runs_against_myoarm():
    report = mc.compare(scene_path=str(SCENE), map_path=str(MAP), step_deg=10.0, rounds=1,
                        sweeps=[("elbow_flexion", 0.0, 130.0),
                                ("shoulder_abduction", 0.0, 90.0)])
    elbow, abd = report["sweeps"]["elbow_flexion"], report["sweeps"]["shoulder_abduction"]
    assert "sternoclavicular_r2_r" in report["girdle_joints_following_shoulder_elv_r"]
    for s in (elbow, abd):
        assert s["shoulder_residual_deg"] < 1e-3           # orientations matched
        assert s["shoulder_residual_girdle_frozen_deg"] < 1e-3   # and so with the girdle at rest
        assert s["nonfinite_updates"] == 0
        for key in ("worst_length_error_m", "worst_moment_arm_error_m",
                    "worst_length_error_girdle_frozen_m", "seconds_per_posture"):
            assert all(np.isfinite(v) for v in s[key].values())
    # the elbow does not drive the girdle; the deltoids do not cross the elbow (both sides)
    assert abs(elbow["girdle_cost_length_m"]["brachioradialis"]) < 1e-12
    for m in ("deltoid_anterior", "deltoid_middle", "deltoid_posterior"):
        assert abs(elbow["worst_moment_arm_error_m"][m]) < 1e-6
    # MyoArm's brachioradialis shortens with flexion; the girdle moves the deltoid origins
    lo, hi = elbow["mujoco_length_range_m"]["brachioradialis"]
    assert 0.05 < hi - lo < 0.15
    assert abs(abd["girdle_cost_length_m"]["deltoid_middle"]) > 1e-3
    # what doc/arm_scene.md claims: with the girdle held at rest, the three rebuilt
    # muscles follow MyoArm within 0.1 mm (length) and 0.5 mm (moment arm, 10 deg steps)
    for s in (elbow, abd):
        for m in ("brachioradialis", "deltoid_anterior", "pectoralis_major"):
            assert abs(s["worst_length_error_girdle_frozen_m"][m]) < 1e-4, (m, s)
            assert abs(s["worst_moment_arm_error_girdle_frozen_m"][m]) < 5e-4, (m, s)
