"""Human-readable summary of a validated scene (what ``muscle-ros check`` prints)."""
from __future__ import annotations

import numpy as np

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
