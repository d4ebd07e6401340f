"""The fold study (muscle_ros/bench/fold_study.py) runs, its numpy copy of the binding is
the update's own (it checks that on every posture), and on the first random postures
the flattened, elongation-scaled variant inverts biceps_long no more often than the
shipped binding while the others stay uninverted (doc/arm_scene.md, "The biceps_long
fold", has the 200-posture figures)."""
from muscle_ros.bench.fold_study import main, study


def test_the_study_counts_inversions_per_variant():
    r = study(postures=12, thin=(0.002,))
    v = r["variants"]
    j = r["muscles"].index("biceps_long")
    shipped, combined = v["shipped"]["inverted"], v["flatten + axial + guard"]["inverted"]
    assert 0 < shipped[j] <= 12
    assert combined[j] <= shipped[j]
    for name in ("shipped", "flatten", "flatten + axial + guard"):
        others = [n for i, n in enumerate(v[name]["inverted"]) if i != j]
        assert others == [0] * len(others), name
        for lo, hi in v[name]["volume_range"]:
            assert 0.9 <= lo <= hi <= 1.1
    assert 0 <= v["thin tendon 2 mm"]["biceps_long_inverted"] <= 12


def test_the_command_prints_a_table(capsys):
    assert main(["--postures", "3"]) == 0
    out = capsys.readouterr().out
    assert "shipped:" in out and "biceps_long" in out
