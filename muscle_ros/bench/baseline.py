"""Same-run baseline: the same postures timed with another revision of this code.

``muscle-ros bench --baseline REV`` exports REV (a git revision of this repository,
or the directory of another checkout) into a temporary directory, starts two fresh
worker processes -- one importing the baseline code, one this code -- and times the
same postures in both, in alternating rounds (one worker runs while the other
waits; the order alternates each round), after an untimed warm-up that includes any
numba compilation. It prints both medians and the ratio current / baseline.

The worker uses only what old and new code both have: ``Scene.from_file(path,
muscles=[...])`` and ``scene.update(dict, t=..., meshes=bool)``.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

#: the worker, run as ``python -c WORKER`` with PYTHONPATH pointing at one checkout;
#: reads one JSON job line, answers "ready", then one line of times per "run" command
WORKER = r'''
import json, sys, time
try:
    from muscle_ros import Scene
    Scene.from_file
except (ImportError, AttributeError):
    from muscle_ros.model import Scene
import muscle_ros
job = json.loads(sys.stdin.readline())
scene = Scene.from_file(job["scene"], muscles=job["muscles"])
postures, meshes = job["postures"], job["meshes"]
clock = time.perf_counter

def one_round():
    out = []
    for i, p in enumerate(postures):
        t0 = clock()
        scene.update(p, t=i / 100.0, meshes=meshes)
        out.append(clock() - t0)
    return out

for _ in range(job["warmup_rounds"]):
    one_round()
print(json.dumps({"ready": muscle_ros.__file__}), flush=True)
for line in sys.stdin:
    if line.strip() != "run":
        break
    print(json.dumps(one_round()), flush=True)
'''


def package_root() -> str:
    """The directory holding this ``muscle_ros`` package."""
    return os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _git(root, *args) -> str:
    return subprocess.run(["git", "-C", root, *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def describe_current() -> str:
    """``<short commit>`` of this checkout (``+ changes`` if it has uncommitted ones)."""
    root = package_root()
    try:
        rev = _git(root, "rev-parse", "--short", "HEAD")
        dirty = _git(root, "status", "--porcelain", "--untracked-files=no", "--", "muscle_ros")
    except (OSError, subprocess.CalledProcessError):
        return "this checkout"
    return rev + (" + uncommitted changes" if dirty else "")


@contextlib.contextmanager
def checkout(rev: str):
    """A directory holding the baseline code: ``rev`` itself if it is a directory with
    a ``muscle_ros`` package, else ``git archive rev`` of this repository unpacked into
    a temporary directory (removed afterwards). Yields (directory, label)."""
    if os.path.isdir(rev):
        if not os.path.isdir(os.path.join(rev, "muscle_ros")):
            raise ValueError(f"baseline directory '{rev}' has no muscle_ros package")
        yield os.path.abspath(rev), os.path.abspath(rev)
        return
    root = package_root()
    try:
        commit = _git(root, "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}")
    except subprocess.CalledProcessError:
        raise ValueError(f"'{rev}' is neither a directory nor a git revision of "
                         f"this repository") from None
    tmp = tempfile.mkdtemp(prefix="muscle_ros_baseline_")
    try:
        archive = subprocess.Popen(["git", "-C", root, "archive", "--format=tar", commit],
                                   stdout=subprocess.PIPE)
        subprocess.run(["tar", "-x", "-C", tmp], stdin=archive.stdout, check=True)
        archive.stdout.close()
        if archive.wait() != 0:
            raise ValueError(f"git archive {rev} failed")
        yield tmp, f"{rev} ({commit[:9]})"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


class Worker:
    """One timing process importing the code under ``root``."""

    def __init__(self, root: str, job: dict):
        env = dict(os.environ)
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH")
                                    else "")
        self.root = root
        self.proc = subprocess.Popen([sys.executable, "-c", WORKER], cwd=root, env=env,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()

    def _read(self):
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the timing process for {self.root} ended "
                               f"(exit {self.proc.wait()}); see its error output above")
        return json.loads(line)

    def wait_ready(self):
        where = os.path.realpath(self._read()["ready"])
        if not where.startswith(os.path.realpath(self.root) + os.sep):
            raise RuntimeError(f"the timing process for {self.root} imported muscle_ros "
                               f"from {where}")

    def run_round(self) -> list[float]:
        self.proc.stdin.write("run\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self):
        with contextlib.suppress(OSError):
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def own_copy(scene_path: str, root: str) -> str:
    """The baseline's own copy of ``scene_path`` when it is a file of this checkout that
    the baseline has too (the bundled scene: before and after include its edits, and the
    older code may not read the newer file), else ``scene_path``."""
    here = os.path.realpath(package_root())
    path = os.path.realpath(scene_path)
    if path.startswith(here + os.sep):
        other = os.path.join(root, os.path.relpath(path, here))
        if os.path.isfile(other):
            return other
    return scene_path


def compare(baseline_root: str, scene_path: str, postures: list[dict], muscles=None,
            meshes: bool = False, rounds: int = 5, warmup_rounds: int = 1) -> dict:
    """Times (s) per posture of the baseline and the current code, alternating rounds,
    each code on its own copy of the scene file (:func:`own_copy`); returns
    ``{"current": array, "baseline": array, "ratio": median ratio, "baseline_scene":
    path}``."""
    job = {"scene": os.path.abspath(scene_path), "muscles": list(muscles) if muscles else None,
           "postures": postures, "meshes": bool(meshes), "warmup_rounds": warmup_rounds}
    old_scene = own_copy(scene_path, baseline_root)
    workers = {}
    try:
        workers["baseline"] = Worker(baseline_root, dict(job, scene=os.path.abspath(old_scene)))
        workers["current"] = Worker(package_root(), job)
        for w in workers.values():       # both load and warm up at once; nothing timed yet
            w.wait_ready()
        times = {k: [] for k in workers}
        order = ["baseline", "current"]
        for r in range(rounds):
            for k in (order if r % 2 == 0 else order[::-1]):
                times[k] += workers[k].run_round()
    finally:
        for w in workers.values():
            w.close()
    out = {k: np.asarray(v) for k, v in times.items()}
    out["ratio"] = float(np.median(out["current"]) / np.median(out["baseline"]))
    out["baseline_scene"] = os.path.relpath(old_scene, baseline_root) \
        if old_scene != scene_path else None
    return out


def report(label: str, res: dict, baseline_label: str, n_postures: int, rounds: int,
           out=print):
    """Print both medians (p10, p90) and the ratio current / baseline."""
    def fig(a):
        a = a * 1e6
        return (f"median {np.median(a):8.1f} us   p10 {np.percentile(a, 10):8.1f}   "
                f"p90 {np.percentile(a, 90):8.1f}")
    out(f"\nsame-run baseline, {label}: {rounds} alternating rounds of {n_postures} postures, "
        "each code in a fresh process (warmed up first):")
    out(f"  current  ({describe_current()})  {fig(res['current'])}")
    own = f", on its own {res['baseline_scene']}" if res.get("baseline_scene") else ""
    out(f"  baseline ({baseline_label}{own})  {fig(res['baseline'])}")
    out(f"  ratio current / baseline (medians): {res['ratio']:.3f}")
