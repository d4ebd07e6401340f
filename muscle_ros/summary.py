"""Human-readable summary of a validated scene (what ``muscle-ros check`` prints), and
the check that it compiles and updates at rest."""
from __future__ import annotations

import numpy as np

from .model.errors import Problem
from .model.spec import SceneSpec


def scene_summary(spec: SceneSpec, path: str | None = None) -> str:
    """Bones, joints, muscles with node counts, and fields, as text."""
    sk = spec.skeleton
    lines = [f"scene {path or spec.source or ''}: OK", f"frame_id: {spec.frame_id}",
             f"solver: {spec.solver.mode}, tolerance {spec.solver.tolerance:g}, "
             f"max {spec.solver.max_iterations} iterations"]
    lines.append(f"bones ({len(sk.bones)}): {', '.join(sk.bones)}")
    lines.append(f"joints ({len(sk.joints)}):")
    for j in sk.joints:
        lim = "" if not np.isfinite([j.lower, j.upper]).all() else f" [{j.lower:g}, {j.upper:g}]"
        mim = f" mimic {j.mimic}*{j.multiplier:g}+{j.offset:g}" if j.mimic else ""
        axis = "" if j.type == "fixed" else f" axis {np.round(j.axis, 3).tolist()}"
        lines.append(f"  {j.name:24s} {j.type:10s} {j.parent} -> {j.child}{axis}{lim}{mim}")
    lines.append(f"muscles ({len(spec.muscles)}):")
    for m in spec.muscles:
        n = len(m.nodes)
        dyn = sum(nd.dynamic for nd in m.nodes)
        ten = sum(s.tendon for s in m.segments)
        p = np.array([nd.position for nd in m.nodes])
        length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
        mesh = m.mesh.profile if m.mesh.file is None else f"file {m.mesh.file}"
        lines.append(f"  {m.name:24s} {n:3d} nodes ({dyn} dynamic), {ten} tendon "
                     f"segment{'' if ten == 1 else 's'}, authored length {length:.3f} m, "
                     f"mesh {mesh}")
    lines.append(f"fields ({len(spec.fields)}):")
    for f in spec.fields:
        who = "all muscles" if f.muscles is None else ", ".join(f.muscles)
        lines.append(f"  {f.name:24s} {f.effect:7s} {f.shape:9s} on {f.bone}, acts on {who}")
    return "\n".join(lines)


def rest_update_problems(spec: SceneSpec):
    """Compile ``spec`` and run one update at the rest posture.

    Returns (problems, result, scene): the problems that make the scene unusable
    (a refused or unconverged rest posture, non-finite results), the update's result and the
    compiled scene. Raises :class:`~muscle_ros.model.errors.SceneError` when the
    scene does not compile.
    """
    from .model.errors import SceneError
    from .model.scene import Scene

    scene = Scene(spec)
    try:
        result = scene.update({}, t=0.0)
    except SceneError:
        raise
    except Exception as exc:  # noqa: BLE001 -- reported as a problem, never a traceback
        return [Problem("", f"the update at the rest posture failed: {type(exc).__name__}: "
                        f"{str(exc)[:300]}", "value")], None, scene
    problems = []
    if result.posture_rejected:
        problems.append(Problem("", "the update at the rest posture was refused (non-finite "
                                "or absurd results)", "value"))
    elif not result.converged:
        worst = float(np.max(result.arrays.residual, initial=0.0))
        problems.append(Problem("", f"the update at the rest posture did not converge (largest "
                                f"residual {worst:.3g}, tolerance {scene.options.tolerance:g}): "
                                "check stiffness, pretension, anchors and fields", "value"))
    arrays = result.arrays
    for name in ("nodes", "lengths", "residual", "vertices", "volumes"):
        value = getattr(arrays, name)
        if value is not None and not np.isfinite(value).all():
            problems.append(Problem("", f"the update at the rest posture gives non-finite "
                                    f"{name}", "value"))
    return problems, result, scene


def rest_update_summary(scene, result) -> str:
    """One line: what the update at rest computed."""
    arrays = result.arrays
    vertices = 0 if arrays.vertices is None else len(arrays.vertices)
    worst = float(np.max(arrays.residual, initial=0.0))
    state = "converged" if result.converged else "NOT converged"
    return (f"update at rest: {state} in {result.iterations} iterations, largest residual "
            f"{worst:.2g}; {len(arrays.nodes)} nodes, {vertices} mesh vertices")
