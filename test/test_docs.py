"""The documented examples work as documented."""
import os
import re

from muscle_ros import Scene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_scene_format_example_loads_and_moves():
    with open(os.path.join(ROOT, "doc", "scene_format.md"), encoding="utf-8") as fh:
        text = fh.read()
    example = re.search(r"```yaml\n(.*?)```", text, re.S).group(1)
    scene = Scene.from_yaml(example)
    assert scene.muscle_names == ["brachialis"]
    assert scene.joint_names == ["shoulder_flexion", "shoulder_abduction",
                                 "shoulder_rotation", "elbow_flexion"]
    rest = scene.update({})["brachialis"].length
    flexed = scene.update({"elbow_flexion": 1.0})
    assert flexed.residual <= scene.options.tolerance
    assert flexed["brachialis"].length < rest      # brachialis shortens in flexion


def test_scene_format_program_example_runs(capsys, monkeypatch):
    """The "From a program" snippet: read with io, compile with the core."""
    with open(os.path.join(ROOT, "doc", "scene_format.md"), encoding="utf-8") as fh:
        text = fh.read()
    code = re.search(r"## From a program.*?```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(ROOT)
    exec(compile(code, "scene_format.md", "exec"), {})
    names, length = capsys.readouterr().out.splitlines()
    assert "brachialis" in eval(names)
    assert 0.0 < float(length) < 1.0


def test_readme_core_example_runs(monkeypatch):
    """The README's "The core in Python" block runs as written, and what it shows is
    what it says: a flexed elbow shortens the biceps, results carry the bones, the
    options are validated and the state can be copied."""
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        text = fh.read()
    code = re.search(r"## The core in Python\n\n```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(ROOT)
    names = {}
    exec(compile(code, "README.md", "exec"), names)
    scene, result, biceps = names["scene"], names["result"], names["biceps"]
    assert biceps.length < biceps.rest_length                 # elbow flexion shortens it
    assert result.bones.shape == (len(result.bone_names), 4, 4)
    assert scene.options.mode == "dynamic" and scene.options.time_step == 0.001
    assert names["snapshot"] is not scene.data
