"""The bundled arm scene's MyoArm muscles against MuJoCo's MyoArm: lengths, moment arms, cost.

``python -m muscle_ros.bench.myoarm_compare`` loads MyoSuite's MyoArm (the composed
``myotorso_arm_r`` model of the ``myo-sim`` package: the arm on the torso, whose thorax
holds PECM2's origin; ``--model PATH`` reads an MJCF file instead), pairs the scene's
muscles with MuJoCo spatial tendons and the scene's joints with MoBL's coordinates
(``config/maps/myoarm.yaml``), sweeps the scene's joints (quasi-static, each posture
warm-started from the last, the sweep reached from rest in small steps) and prints per
muscle and sweep the worst length error and the worst moment-arm error, both signed
(scene - MuJoCo) at the posture where the magnitude is largest. The moment arm is
``-dL/dq`` by central differences of the same samples in both, ``q`` the scene's joint
(``--step-deg``, 1 deg by default).

MuJoCo's lengths are ``mjData.ten_length`` after ``mj_kinematics``, ``mj_comPos`` and
``mj_tendon``. Two MuJoCo references are measured: MyoArm as it is (its shoulder girdle
follows shoulder elevation through its equality polynomials) and MyoArm with the girdle
frozen at rest, the bundled scene's kinematics; their difference is what the scene's fixed
girdle costs. The cost of one posture of each (MuJoCo: write qpos, the three calls above,
read the lengths, on a copy of the model holding only the paired tendons; the scene: one
update with meshes, and its lines alone) is timed in alternating rounds in the same run and
printed as a ratio with the absolute figures labelled with the machine.

``mujoco`` and ``myo-sim`` (PyPI) are optional peers, never dependencies: without them this
script stops with a message.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings

import numpy as np

from .machine import machine
from .peer_compare import (converged_rows, cost_sentence, interleaved_costs, parse_sweeps,
                           scene_lengths, worst as worst_of, write_json)

#: the correspondence shipped with the package, found like the bundled scene (source
#: tree, colcon or pip install)
DEFAULT_MAP_NAME = "maps/myoarm.yaml"


def default_map() -> str:
    from ..io.bundled import bundled_scene_path
    return bundled_scene_path(DEFAULT_MAP_NAME)


def default_scene() -> str:
    from ..io.bundled import bundled_scene_path
    return bundled_scene_path()
#: The myo-sim model holding the arm on the torso (PECM2's origin is on the thorax).
MYO_SIM_MODEL = "myotorso_arm_r"


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:
        raise SystemExit("myoarm_compare needs the MuJoCo python package (pip install "
                         f"mujoco myo-sim), an optional peer of muscle_ros: {exc}") from None
    return mujoco


def _names(doc, key, path):
    m = doc.get(key)
    if not isinstance(m, dict) or not m or not all(
            isinstance(a, str) and isinstance(b, str) for a, b in m.items()):
        raise ValueError(f"{path}: {key}: expected a mapping of names to names")
    return dict(m)


def read_map(path: str) -> dict:
    """The correspondence file as a checked mapping: ``muscles`` (scene muscle -> MuJoCo
    tendon), ``joints`` (scene joint -> {joint, offset}), ``shoulder`` (scene joints, bones,
    bodies, MuJoCo joints, bounds (3, 2), axes (3, 3)), ``girdle`` ({driver}), ``sweeps``
    (list of (scene joint, from deg, to deg)). Raises ValueError naming the file and key."""
    import yaml

    with open(path, encoding="utf-8") as f:
        doc = yaml.safe_load(f)
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected a mapping at the top level")
    out = {"muscles": _names(doc, "muscles", path)}
    joints = doc.get("joints") or {}
    if not isinstance(joints, dict):
        raise ValueError(f"{path}: joints: expected a mapping")
    out["joints"] = {}
    for name, j in joints.items():
        if not isinstance(j, dict) or not isinstance(j.get("joint"), str):
            raise ValueError(f"{path}: joints.{name}: expected {{joint: NAME, offset: RAD}}")
        off = j.get("offset", 0.0)
        if isinstance(off, bool) or not isinstance(off, (int, float)) or not np.isfinite(off):
            raise ValueError(f"{path}: joints.{name}.offset: expected a finite number")
        out["joints"][name] = {"joint": j["joint"], "offset": float(off)}
    sh = doc.get("shoulder")
    if not isinstance(sh, dict):
        raise ValueError(f"{path}: shoulder: expected a mapping")
    for key in ("bone", "reference_bone", "body", "reference_body"):
        if not isinstance(sh.get(key), str):
            raise ValueError(f"{path}: shoulder.{key}: expected a name")
    for key in ("scene_joints", "joints"):
        v = sh.get(key)
        if not isinstance(v, list) or len(v) != 3 or not all(isinstance(n, str) for n in v):
            raise ValueError(f"{path}: shoulder.{key}: expected a list of three names")
    try:
        bounds = np.asarray(sh.get("bounds", [[-np.pi, np.pi]] * 3), dtype=float)
        axes = np.asarray(sh.get("axes", np.eye(3).tolist()), dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{path}: shoulder.bounds / axes: expected numbers") from None
    if bounds.shape != (3, 2) or not np.isfinite(bounds).all() or (bounds[:, 0] >= bounds[:, 1]).any():
        raise ValueError(f"{path}: shoulder.bounds: expected three [lower, upper] pairs")
    if axes.shape != (3, 3) or not np.allclose(axes @ axes.T, np.eye(3), atol=1e-9) \
            or np.linalg.det(axes) < 0:
        raise ValueError(f"{path}: shoulder.axes: expected a rotation matrix (3 x 3)")
    out["shoulder"] = {k: sh[k] for k in ("scene_joints", "bone", "reference_bone", "body",
                                          "reference_body", "joints")}
    out["shoulder"].update(bounds=bounds, axes=axes)
    girdle = doc.get("girdle") or {}
    if not isinstance(girdle, dict) or not isinstance(girdle.get("driver"), str):
        raise ValueError(f"{path}: girdle: expected {{driver: MUJOCO_JOINT}}")
    out["girdle"] = {"driver": girdle["driver"]}
    sweeps = doc.get("sweeps")
    if not isinstance(sweeps, list) or not sweeps:
        raise ValueError(f"{path}: sweeps: expected a list of {{joint, from, to}}")
    out["sweeps"] = []
    for i, s in enumerate(sweeps):
        try:
            out["sweeps"].append((str(s["joint"]), float(s["from"]), float(s["to"])))
        except (TypeError, KeyError, ValueError):
            raise ValueError(f"{path}: sweeps[{i}]: expected {{joint, from, to}} "
                             "(degrees)") from None
        if not out["sweeps"][-1][1] < out["sweeps"][-1][2]:
            raise ValueError(f"{path}: sweeps[{i}]: from must be below to")
    return out


def check_map(cmap: dict, spec, path: str = "correspondence") -> None:
    """Raise ValueError naming ``path`` when a scene muscle, joint or bone of the map is not
    in the scene ``spec``."""
    muscles = {m.name for m in spec.muscles}
    joints = {j.name for j in spec.skeleton.joints}
    bad = sorted(set(cmap["muscles"]) - muscles)
    if bad:
        raise ValueError(f"{path}: muscles {bad} are not in the scene")
    sweep_joints = [s[0] for s in cmap["sweeps"]]
    named = set(cmap["joints"]) | set(cmap["shoulder"]["scene_joints"]) | set(sweep_joints)
    bad = sorted(named - joints)
    if bad:
        raise ValueError(f"{path}: joints {bad} are not in the scene")
    for key in ("bone", "reference_bone"):
        if cmap["shoulder"][key] not in spec.skeleton.bones:
            raise ValueError(f"{path}: shoulder.{key}: {cmap['shoulder'][key]!r} is not a "
                             "bone of the scene")
    mapped = set(cmap["joints"]) | set(cmap["shoulder"]["scene_joints"])
    bad = [j for j in sweep_joints if j not in mapped]
    if bad:
        raise ValueError(f"{path}: sweeps over {bad}, which the map does not pair with MuJoCo")


class SceneShoulder:
    """The scene's humerus orientation relative to its thorax, from the scene's joints."""

    def __init__(self, spec, cmap: dict):
        from ..model.skeleton import Skeleton

        self.skeleton = Skeleton(spec.skeleton)
        self.bone = self.skeleton.bone_index[cmap["shoulder"]["bone"]]
        self.reference = self.skeleton.bone_index[cmap["shoulder"]["reference_bone"]]

    def rotation(self, q: dict) -> np.ndarray:
        """(3, 3) rotation of the bone in the reference bone's frame for scene joints ``q``
        (name -> rad; the others at zero)."""
        vec = np.zeros(len(self.skeleton.input_joints))
        for name, v in q.items():
            if name in self.skeleton.input_index:
                vec[self.skeleton.input_index[name]] = v
        t = self.skeleton.forward(vec)
        return t[self.reference, :3, :3].T @ t[self.bone, :3, :3]


class MyoArmPosture:
    """Scene joint values -> MuJoCo qpos of MyoArm (see ``config/maps/myoarm.yaml``).

    ``qpos(q, girdle)``: ``girdle`` "follow" sets every joint coupled by an equality
    polynomial from its driver (MyoArm as it is); "frozen" keeps the joints coupled to the
    girdle driver at rest (qpos0), the scene's fixed shoulder girdle."""

    def __init__(self, model, spec, cmap: dict):
        mujoco = _mujoco()
        self.mj, self.model = mujoco, model
        self.data = mujoco.MjData(model)
        self.cmap = cmap
        self.scene_shoulder = SceneShoulder(spec, cmap)
        sh = cmap["shoulder"]

        def jid(name):
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if i < 0:
                raise ValueError(f"MuJoCo model has no joint {name!r}")
            return i

        def bid(name):
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            if i < 0:
                raise ValueError(f"MuJoCo model has no body {name!r}")
            return i

        self.joint_adr = {s: (int(model.jnt_qposadr[jid(j["joint"])]), j["offset"])
                          for s, j in cmap["joints"].items()}
        self.shoulder_adr = np.array([model.jnt_qposadr[jid(n)] for n in sh["joints"]])
        self.body, self.reference = bid(sh["body"]), bid(sh["reference_body"])
        self.axes = sh["axes"]
        self.bounds = sh["bounds"]
        driver = jid(cmap["girdle"]["driver"])
        # joint equality polynomials: q1 - q1_0 = sum_k c_k (q2 - q2_0)^k (a constant when
        # there is no second joint), in the model's order
        self.couplings = []
        for e in range(model.neq):
            if model.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT or not model.eq_active0[e]:
                continue
            j1, j2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
            self.couplings.append((int(model.jnt_qposadr[j1]),
                                   int(model.jnt_qposadr[j2]) if j2 >= 0 else -1,
                                   model.eq_data[e, :5].copy(), j2 == driver))
        self.girdle_joints = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT,
                                                int(model.eq_obj1id[e]))
                              for e in range(model.neq)
                              if model.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT
                              and model.eq_obj2id[e] == driver]
        self._guess = None

    def _couple(self, qpos: np.ndarray, girdle: str) -> None:
        q0 = self.model.qpos0
        for _ in range(3):                           # chains of couplings settle in passes
            for a1, a2, c, is_girdle in self.couplings:
                if is_girdle and girdle == "frozen":
                    qpos[a1] = q0[a1]
                    continue
                x = qpos[a2] - q0[a2] if a2 >= 0 else 0.0
                qpos[a1] = q0[a1] + c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * c[4])))

    def _humerus(self, x: np.ndarray) -> np.ndarray:
        d = self.data
        d.qpos[:] = self.model.qpos0
        d.qpos[self.shoulder_adr] = x
        self._couple(d.qpos, "follow")
        return self._humerus_at(d.qpos)

    def _humerus_at(self, qpos: np.ndarray) -> np.ndarray:
        """The humerus orientation (3, 3) relative to the reference body at ``qpos``."""
        d = self.data
        d.qpos[:] = qpos
        self.mj.mj_kinematics(self.model, d)
        return (d.xmat[self.reference].reshape(3, 3).T @ d.xmat[self.body].reshape(3, 3))

    def _target(self, q: dict) -> np.ndarray:
        """The scene's humerus orientation at ``q`` in MuJoCo's axes (3, 3)."""
        return self.axes.T @ self.scene_shoulder.rotation(q) @ self.axes

    def solve_shoulder(self, q: dict) -> tuple[np.ndarray, float]:
        """The MuJoCo shoulder coordinates (3,) rad for scene joints ``q`` and the residual
        angle (rad) between the two humerus orientations."""
        from scipy.optimize import least_squares

        target = self._target(q)
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        seeds = [] if self._guess is None else [self._guess]
        # elevation = angle between the humeral long axes; the plane from where it points
        elev = float(np.arccos(np.clip(target[1, 1], -1.0, 1.0)))
        seeds += [np.array([p, elev, 0.0]) for p in (np.pi / 2, 0.0, -np.pi / 2, np.pi)]
        best = None
        for s in seeds:
            s = np.clip(s, lo + 1e-9, hi - 1e-9)
            r = least_squares(lambda x: (self._humerus(x) - target).ravel(), s,
                              bounds=(lo, hi), xtol=1e-13, ftol=1e-13, gtol=1e-13)
            if best is None or r.cost < best.cost:
                best = r
            if best.cost < 1e-20:
                break
        rel = self._humerus(best.x).T @ target
        residual = float(np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0)))
        self._guess = best.x.copy()
        return best.x, residual

    def qpos(self, q: dict, girdle: str = "follow") -> tuple[np.ndarray, float]:
        """MuJoCo qpos (nq,) for scene joints ``q`` (name -> rad, the others zero) and the
        shoulder's residual angle (rad): the angle between the humerus orientation at this
        qpos, girdle as asked, and the scene's. The shoulder coordinates are solved with
        the girdle following; with ``girdle="frozen"`` the residual checks that holding
        the girdle at rest leaves the humerus where the scene has it (MyoArm's girdle
        joints do not turn the humerus relative to the reference body: measured below
        1e-5 deg, the solve's own residual)."""
        out = self.model.qpos0.copy()
        for name, (adr, off) in self.joint_adr.items():
            out[adr] = q.get(name, 0.0) + off
        shoulder, residual = self.solve_shoulder(q)
        out[self.shoulder_adr] = shoulder
        self._couple(out, girdle)
        if girdle != "follow":
            rel = self._humerus_at(out).T @ self._target(q)
            residual = float(np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0)))
        return out, residual


def load_model(path: str | None, tendons):
    """(full MjModel, MjModel holding only ``tendons``, source label). The default is
    myo-sim's composed ``myotorso_arm_r``; ``path`` an MJCF file."""
    mujoco = _mujoco()
    # myo-sim's composition makes MuJoCo warn about an empty prefix; MuJoCo's default
    # handler prints it and appends it to MUJOCO_LOG.TXT in the working directory. That
    # one is dropped, any other goes to stderr
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: None if "empty prefix" in message else
                                print(f"MuJoCo: {message}", file=sys.stderr))
    try:
        return _load_model(mujoco, path, tendons)
    finally:
        mujoco.set_mju_user_warning(previous)


def _load_model(mujoco, path, tendons):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if path is None:
            try:
                import myo_sim
            except ImportError as exc:
                raise SystemExit("myoarm_compare needs MyoSuite's model package (pip install "
                                 f"myo-sim), an optional peer of muscle_ros: {exc}") from None
            make = lambda: myo_sim.load_spec(MYO_SIM_MODEL)         # noqa: E731
            label = f"myo-sim {myo_sim.__version__} {MYO_SIM_MODEL}"
        else:
            make = lambda: mujoco.MjSpec.from_file(path)            # noqa: E731
            label = os.path.basename(path)
        full = make().compile()
        missing = [t for t in tendons
                   if mujoco.mj_name2id(full, mujoco.mjtObj.mjOBJ_TENDON, t) < 0]
        if missing:
            raise ValueError(f"{label}: no tendons {missing}")
        spec = make()
        keep = set(tendons)
        for a in list(spec.actuators):
            if a.target not in keep:
                spec.delete(a)
        for s in list(spec.sensors):
            spec.delete(s)
        for t in list(spec.tendons):
            if t.name not in keep:
                spec.delete(t)
        reduced = spec.compile()
    return full, reduced, f"{label}, MuJoCo {mujoco.__version__}"


def _tendon_ids(model, tendons):
    mujoco = _mujoco()
    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, t) for t in tendons])


def mujoco_posture(model, qpos: np.ndarray, tendons):
    """A callable ``posture(i)``: write row ``i`` of ``qpos`` (P, nq), run MuJoCo's
    kinematics, com positions and tendons, and return the ``tendons``' lengths (m) --
    one posture of MuJoCo."""
    mujoco = _mujoco()
    data = mujoco.MjData(model)
    ids = _tendon_ids(model, tendons)

    def posture(i):
        data.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_tendon(model, data)
        return data.ten_length[ids].copy()
    return posture


def mujoco_lengths(model, qpos: np.ndarray, tendons) -> np.ndarray:
    """MuJoCo's tendon lengths (P, len(tendons)) m at each row of ``qpos`` (P, nq)."""
    posture = mujoco_posture(model, qpos, tendons)
    return np.array([posture(i) for i in range(len(qpos))]).reshape(len(qpos), len(tendons))


def compare(model_path: str | None = None, scene_path: str | None = None,
            map_path: str | None = None, sweeps=None, step_deg: float = 1.0,
            rounds: int = 7) -> dict:
    """Every figure of the comparison as a mapping (lengths in m, angles in deg), keyed by
    the scene's muscle names (scene_path, map_path None: the bundled ones)."""
    from ..io.scene_file import load_scene_file
    from ..model.scene import Scene

    scene_path = scene_path or default_scene()
    map_path = map_path or default_map()
    cmap = read_map(map_path)
    if sweeps is not None:
        cmap["sweeps"] = list(sweeps)
    spec = load_scene_file(scene_path)
    check_map(cmap, spec, map_path)
    pairs = cmap["muscles"]
    muscles, tendons = list(pairs), list(pairs.values())
    full, reduced, label = load_model(model_path, tendons)
    posture = MyoArmPosture(full, spec, cmap)
    # only the compared muscles (and the fields acting on them), so that both sides of the
    # cost ratio compute the same paths
    scene = Scene(spec, muscles=muscles)
    report = {"model": label, "scene": os.path.relpath(scene_path), "step_deg": step_deg,
              "machine": machine(), "muscles": pairs,
              "girdle_joints_following_" + cmap["girdle"]["driver"]: posture.girdle_joints,
              "sweeps": {}}
    for joint, lo, hi in cmap["sweeps"]:
        deg = np.arange(lo, hi + 1e-9, step_deg)
        q = np.radians(deg)
        posture._guess = None
        follow, frozen, residual, residual_frozen = [], [], 0.0, 0.0
        for v in q:
            a, res = posture.qpos({joint: float(v)}, "follow")
            b, res_frozen = posture.qpos({joint: float(v)}, "frozen")
            follow.append(a)
            frozen.append(b)
            residual = max(residual, res)
            residual_frozen = max(residual_frozen, res_frozen)
        follow, frozen = np.array(follow), np.array(frozen)
        ref = mujoco_lengths(full, follow, tendons)
        ref_frozen = mujoco_lengths(full, frozen, tendons)
        ours, _, unconverged, nonfinite = scene_lengths(scene, joint, q, muscles)
        ok_l = converged_rows(unconverged)[:, None]
        ok_m = converged_rows(unconverged, moment_arm=True)[:, None]

        def ma(L):
            return -np.gradient(L, q, axis=0)

        def worst(err, ok):                # converged updates only (see osim_compare)
            return dict(zip(muscles, worst_of(np.where(ok, err, 0.0)).tolist()))
        report["sweeps"][joint] = {
            "range_deg": [lo, hi], "postures": len(q),
            "worst_length_error_m": worst(ours - ref, ok_l),
            "worst_moment_arm_error_m": worst(ma(ours) - ma(ref), ok_m),
            "worst_length_error_girdle_frozen_m": worst(ours - ref_frozen, ok_l),
            "worst_moment_arm_error_girdle_frozen_m": worst(ma(ours) - ma(ref_frozen), ok_m),
            "girdle_cost_length_m": dict(zip(muscles, worst_of(ref_frozen - ref).tolist())),
            "mujoco_length_range_m": {m: [float(ref[:, i].min()), float(ref[:, i].max())]
                                      for i, m in enumerate(muscles)},
            "shoulder_residual_deg": float(np.degrees(residual)),
            "shoulder_residual_girdle_frozen_deg": float(np.degrees(residual_frozen)),
            "unconverged_updates": int(unconverged.sum()), "nonfinite_updates": nonfinite,
            "seconds_per_posture": interleaved_costs(
                "mujoco", mujoco_posture(reduced, follow, tendons), scene, joint, q, rounds),
        }
    return report


def print_report(report: dict) -> None:
    sweeps = report["sweeps"]
    names = list(report["muscles"])
    print(f"{report['scene']} against {report['model']}; worst error (scene - MuJoCo) in mm "
          f"over each sweep, {report['step_deg']:g} deg steps; L = length, MA = moment arm "
          "-dL/dq; 'frozen' = against MyoArm with its shoulder girdle held at rest")
    cols = []
    for c, s in sweeps.items():
        tag = f"{c} {s['range_deg'][0]:g}..{s['range_deg'][1]:g}"
        cols.append((tag, [("L", s["worst_length_error_m"]),
                           ("MA", s["worst_moment_arm_error_m"]),
                           ("L frozen", s["worst_length_error_girdle_frozen_m"]),
                           ("MA frozen", s["worst_moment_arm_error_girdle_frozen_m"])]))
    for tag, group in cols:
        print(f"\n{tag}")
        print(f"{'muscle':<36}" + "".join(f"{h:>11}" for h, _ in group))
        for n in names:
            label = f"{n} ({report['muscles'][n]})"
            print(f"{label:<36}" + "".join(f"{v[n] * 1e3:>+11.2f}" for _, v in group))
    print()
    for c, s in sweeps.items():
        print(f"{c} {s['range_deg'][0]:g}..{s['range_deg'][1]:g} deg: {s['postures']} "
              f"postures, {s['unconverged_updates']} unconverged, {s['nonfinite_updates']} "
              f"non-finite, shoulder orientation residual {s['shoulder_residual_deg']:.1e} deg "
              f"({s['shoulder_residual_girdle_frozen_deg']:.1e} with the girdle frozen); "
              + cost_sentence("MuJoCo", "mujoco", s["seconds_per_posture"]))
    print(f"machine: {report['machine']} (timings on a shared, loaded machine)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m muscle_ros.bench.myoarm_compare",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--model", default=None, metavar="PATH",
                   help=f"an MJCF file (default: myo-sim's {MYO_SIM_MODEL})")
    p.add_argument("--scene", default=None, help="the scene YAML (default: the "
                   "bundled arm scene)")
    p.add_argument("--correspondence", default=None, metavar="MAP.yaml",
                   help="scene muscle -> MuJoCo tendon and scene joint -> MuJoCo joints "
                        "(default: config/maps/myoarm.yaml)")
    p.add_argument("--step-deg", type=float, default=1.0)
    p.add_argument("--sweep", action="append", default=None, metavar="JOINT:FROM:TO",
                   help="a scene joint sweep in degrees (default: the map's)")
    p.add_argument("--rounds", type=int, default=7, help="alternating timing rounds")
    p.add_argument("--json", default=None, help="also write every figure to this JSON file")
    args = p.parse_args(argv)
    report = compare(args.model, args.scene, args.correspondence,
                     parse_sweeps(args.sweep, None), args.step_deg, args.rounds)
    print_report(report)
    write_json(report, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
