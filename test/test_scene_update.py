"""Scene.update as a whole: rollback of unusable postures, meshes on demand, caching."""
import textwrap

import numpy as np

from muscle_ros import Scene

SCENE = textwrap.dedent("""
    skeleton:
      bones: [base, arm]
      joints:
        - {name: slide, type: prismatic, parent: base, child: arm, axis: [1, 0, 0]}
    muscles:
      - name: m
        nodes:
          - {position: [0.0, 0, 0], bone: base}
          - {position: [0.05, 0, 0], bone: base}
          - {position: [0.10, 0, 0], bone: base}
          - {position: [0.15, 0, 0], bone: arm}
        mesh: {rings: 12, sides: 8}
    """)


def test_an_absurd_posture_is_rolled_back_and_nothing_non_finite_escapes():
    scene = Scene.from_yaml(SCENE)
    good = scene.update({"slide": 0.01})
    before = scene.data.x.copy()
    bad = scene.update({"slide": 1e300})
    assert bad.posture_rejected and not bad.recomputed
    np.testing.assert_array_equal(scene.data.x, before)
    np.testing.assert_array_equal(bad["m"].nodes, good["m"].nodes)
    assert np.isfinite(bad["m"].vertices).all()
    assert scene.data.q[0] == 0.01                  # the joint kept its last value
    again = scene.update({"slide": -0.02})
    assert not again.posture_rejected
    assert again["m"].length < good["m"].length


def test_meshes_only_when_asked_and_a_cached_posture_gets_them_later():
    scene = Scene.from_yaml(SCENE)
    lines = scene.update({"slide": 0.02}, meshes=False)
    assert lines["m"].vertices is None
    full = scene.update({"slide": 0.02})                    # same posture, now with meshes
    assert full["m"].vertices is not None and full["m"].triangles is not None
    assert full["m"].volume > 0 and full["m"].rest_volume > 0
    cached = scene.update({"slide": 0.02})
    assert not cached.recomputed and cached["m"].vertices is not None


def test_volume_rules_and_strain_colours():
    scene = Scene.from_yaml(SCENE)
    scene.volume_rule = "exact"
    r = scene.update({"slide": -0.04})                      # a third shorter
    assert abs(r["m"].volume / r["m"].rest_volume - 1) < 1e-3
    scene.strain_colors = True
    scene.volume_rule = "paper"
    scene.data.invalidate()
    r = scene.update({"slide": -0.04})
    assert r["m"].colors.shape == (len(r["m"].vertices), 4)
    assert r["m"].volume / r["m"].rest_volume < 0.7         # the scanned sqrt(e) rule loses it


def test_changing_the_internal_step_counts_steps_from_now():
    """A live change of time_step must not re-integrate the whole run at the new step."""
    scene = Scene.from_yaml(SCENE)
    scene.set_options(mode="dynamic")
    t = 0.0
    for i in range(150):                                    # 3 s at 50 Hz
        t = 0.02 * i
        scene.update({"slide": 0.01 * np.sin(t)}, t=t)
    scene.set_options(time_step=1e-4)
    scene.update({"slide": 0.0}, t=t + 0.02)
    assert scene.data.steps <= round(0.02 / 1e-4) + 1
    assert np.isfinite(scene.data.x).all()


def test_volume_rule_is_checked_and_clears_the_cache():
    scene = Scene.from_yaml(SCENE)
    a = scene.update({"slide": -0.04})
    scene.volume_rule = "paper"
    b = scene.update({"slide": -0.04})
    assert b.recomputed and b["m"].volume < a["m"].volume
    import pytest
    with pytest.raises(ValueError, match="volume_rule"):
        scene.volume_rule = "constant"


def test_a_refused_posture_right_after_a_time_step_change_leaves_the_whole_state():
    """The rollback covers every part of the state (the dynamic clock included): a
    posture refused right after a time_step change leaves data exactly as it was,
    and the scene then goes on as one that never saw the refused posture."""
    def dynamic_scene():
        s = Scene.from_yaml(SCENE)
        s.set_options(mode="dynamic")
        for i in range(5):
            s.update({"slide": 0.004 * i}, t=0.01 * i)
        s.set_options(time_step=0.001)
        return s
    scene, clean = dynamic_scene(), dynamic_scene()
    snapshot = scene.data.copy()
    bad = scene.update({"slide": 1e300}, t=0.05)
    assert bad.posture_rejected
    for name in ("t", "t0", "h", "steps"):
        assert getattr(scene.data, name) == getattr(snapshot, name), name
    for name in ("q", "x", "v", "pred", "bones"):
        np.testing.assert_array_equal(getattr(scene.data, name), getattr(snapshot, name))
    for i, t in enumerate((0.06, 0.07, 0.085)):
        a = scene.update({"slide": 0.01 + 0.002 * i}, t=t)
        b = clean.update({"slide": 0.01 + 0.002 * i}, t=t)
        assert not a.posture_rejected
        np.testing.assert_array_equal(a["m"].nodes, b["m"].nodes)
    assert scene.data.steps == clean.data.steps
