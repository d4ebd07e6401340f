"""Synthetic scenes and motions for tests and benchmarks, in one place.

Scenes come as YAML text (what a user would write; ``Scene.from_yaml`` compiles it),
motions as lists of ``{joint: value}`` postures. Nothing here times or asserts.

- :func:`line_scene_yaml`: ``n`` parallel elbow muscles round one repulsive capsule
  (action lines; how the line cost scales with the node count);
- :func:`mesh_scene_yaml`: an arm of ``n`` 8-node muscles with tube meshes
  (10 x 64 x 32 gives 20,500 vertices; the mesh benchmarks and tests);
- :func:`obstacle_scene_yaml`: one muscle wrapping round one obstacle, nodes given
  (the accuracy study builds its wrap scenes with it);
- :func:`straight_muscle_yaml`: one straight hinged muscle (mesh-layer studies);
- :func:`smooth_motion` and :func:`elbow_sweep`: postures for a scene.

Units: metres, radians.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["line_scene_yaml", "mesh_scene_yaml", "obstacle_scene_yaml", "straight_muscle_yaml",
           "smooth_motion",
           "elbow_sweep", "elbow_joint", "yaml_float", "yaml_vector"]


def yaml_float(x) -> str:
    """A float in a form YAML 1.1 reads as a number (full precision; '1e-05' would be
    read as text: the mantissa needs a dot)."""
    text = repr(float(x))
    if "e" in text and "." not in text:
        mant, exp = text.split("e")
        text = f"{mant}.0e{exp}"
    return text


def yaml_vector(x) -> str:
    return "[" + ", ".join(yaml_float(c) for c in x) + "]"


# ----------------------------------------------------------------------------
# Scenes
# ----------------------------------------------------------------------------
def line_scene_yaml(n_muscles: int, nodes: int = 8, with_field: bool = True) -> str:
    """A scene of ``n_muscles`` parallel elbow muscles (``nodes`` nodes each, tendons at
    both ends) around one repulsive capsule; joint ``elbow`` (0 .. 2.4 rad)."""
    lines = ["skeleton:", "  bones: [upper, fore]", "  joints:",
             "    - {name: elbow, type: revolute, parent: upper, child: fore, axis: [0, -1, 0],",
             "       limit: {lower: 0.0, upper: 2.4}}", "muscles:"]
    for m in range(n_muscles):
        y = 0.004 * (m - n_muscles / 2)
        z = np.linspace(0.25, -0.10, nodes)
        lines.append(f"  - name: m{m}")
        lines.append("    nodes:")
        for zi in z:
            bone = "upper" if zi > 0.02 else ("fore" if zi < -0.02 else None)
            b = f"bone: {bone}" if bone else "bones: {upper: 0.5, fore: 0.5}"
            lines.append(f"      - {{position: [0.03, {y:.4f}, {zi:.4f}], {b}}}")
        lines.append("    segments: [" + ", ".join(
            "{tendon: true}" if i in (0, nodes - 2) else "{}" for i in range(nodes - 1)) + "]")
    if with_field:
        lines += ["fields:", "  - {name: elbow, shape: capsule, effect: repel, bone: upper,",
                  "     centre: [0.0, 0.0, 0.0], rpy: [1.5707963, 0, 0], radius: 0.02,",
                  "     half_length: 1.0, strength: 1.0e+5, influence: 0.002}"]
    return "\n".join(lines) + "\n"


_MESH_HEAD = """
skeleton:
  bones: [humerus, forearm]
  joints:
    - {name: elbow, type: revolute, parent: humerus, child: forearm,
       origin: {xyz: [0, 0, -0.3]}, axis: [0, 1, 0]}
muscles:
"""
_MESH_MUSCLE = """
  - name: m{i}
    nodes:
      - {{position: [{x:.4f}, {y:.4f}, -0.05], bone: humerus}}
      - {{position: [{x:.4f}, {y:.4f}, -0.12], bone: humerus}}
      - {{position: [{x:.4f}, {y:.4f}, -0.20], bone: humerus}}
      - {{position: [{x:.4f}, {y:.4f}, -0.27], bones: {{humerus: 0.7, forearm: 0.3}}}}
      - {{position: [{x:.4f}, {y:.4f}, -0.33], bones: {{humerus: 0.3, forearm: 0.7}}}}
      - {{position: [{x:.4f}, {y:.4f}, -0.40], bone: forearm}}
      - {{position: [{x:.4f}, {y:.4f}, -0.48], bone: forearm}}
      - {{position: [{x:.4f}, {y:.4f}, -0.55], bone: forearm}}
    segments: [{{tendon: true}}, {{}}, {{}}, {{}}, {{}}, {{}}, {{tendon: true}}]
    mesh: {{profile: {profile}, belly_radius: 0.012, tendon_radius: 0.003, rings: {rings},
            sides: {sides}}}
"""


def mesh_scene_yaml(n_muscles: int = 10, rings: int = 64, sides: int = 32,
                    profiles=("fusiform",)) -> str:
    """Two bones, an elbow (joint ``elbow`` at z = -0.3 m), ``n_muscles`` 8-node muscles
    round the arm (tendons at both ends, mesh profiles taken in turn from ``profiles``),
    each with ``rings * sides + 2`` vertices (10 x 64 x 32 gives 20,500)."""
    text = _MESH_HEAD
    for i in range(n_muscles):
        a = 2 * math.pi * i / n_muscles
        text += _MESH_MUSCLE.format(i=i, x=0.04 * math.cos(a), y=0.04 * math.sin(a),
                                    rings=rings, sides=sides, profile=profiles[i % len(profiles)])
    return text


def obstacle_scene_yaml(shape: str, centre, radii, nodes, *, strength: float = 1e6,
                        influence: float = 2e-5, tolerance: float | None = None,
                        max_iterations: int | None = None, joint: str = "sweep",
                        wrap: str = "band") -> str:
    """YAML text of a one-muscle scene ``wrap`` round one repulsive obstacle.

    Bones ``base`` (root: the obstacle, every node but the last) and ``end``, turned by
    the revolute joint ``joint`` about the z axis through ``centre``, holding the last
    node. ``nodes`` (n, 3) m are the authored node positions (n >= 3; the inner ones
    dynamic). shape : ``sphere`` or ``ellipsoid`` (an ellipsoid field of ``radii`` (3,)
    m) or ``cylinder`` (a capsule of radius ``radii[0]`` and half length ``radii[2]``).
    strength (N/m), influence (m), wrap (``band`` or ``surface``): the field;
    tolerance, max_iterations: solver settings written into the scene (None: the
    defaults).
    """
    x = np.asarray(nodes, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or len(x) < 3:
        raise ValueError(f"expected (n >= 3, 3) node positions, found shape {x.shape}")
    lines = ["frame_id: world", "skeleton:", "  bones: [base, end]", "  joints:",
             f"    - name: {joint}", "      type: revolute", "      parent: base",
             "      child: end", f"      origin: {{xyz: {yaml_vector(centre)}}}",
             "      axis: [0, 0, 1]", "muscles:", "  - name: wrap", "    nodes:"]
    for i, p in enumerate(x):
        bone = "end" if i == len(x) - 1 else "base"
        lines.append(f"      - {{position: {yaml_vector(p)}, bone: {bone}}}")
    lines += ["fields:", f"  - name: {shape}", "    effect: repel", "    bone: base",
              f"    centre: {yaml_vector(centre)}"]
    if shape == "cylinder":
        lines += ["    shape: capsule", f"    radius: {yaml_float(radii[0])}",
                  f"    half_length: {yaml_float(radii[2])}"]
    elif shape in ("sphere", "ellipsoid"):
        lines += ["    shape: ellipsoid", f"    radii: {yaml_vector(radii)}"]
    else:
        raise ValueError(f"unknown shape '{shape}' (expected sphere, cylinder or ellipsoid)")
    lines += [f"    strength: {yaml_float(strength)}", f"    influence: {yaml_float(influence)}",
              f"    wrap: {wrap}"]
    solver = []
    if tolerance is not None:
        solver.append(f"  tolerance: {yaml_float(tolerance)}")
    if max_iterations is not None:
        solver.append(f"  max_iterations: {int(max_iterations)}")
    if solver:
        lines += ["solver:"] + solver
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------
# Motions
# ----------------------------------------------------------------------------
def _limits(scene, name, cap=1.5):
    sk = scene.model.skeleton
    lo, hi = -1.0, 1.0
    if name in sk.joint_names:
        j = sk.joint_names.index(name)
        lo = max(sk.lower[j], -cap) if np.isfinite(sk.lower[j]) else -1.0
        hi = min(sk.upper[j], cap) if np.isfinite(sk.upper[j]) else 1.0
    return float(lo), float(hi)


def smooth_motion(scene, n: int, seed: int = 0, rate: float = 100.0) -> list[dict]:
    """``n`` postures at ``rate`` Hz moving every driven joint of ``scene``: per joint a
    sum of two slow sines (0.1 .. 0.4 Hz) within its limits (capped at +-1.5)."""
    rng = np.random.default_rng(seed)
    sk = scene.model.skeleton
    names = [j for j in scene.joint_names if j in sk.moving_inputs]
    t = np.arange(n) / rate
    out = [dict() for _ in range(n)]
    for name in names:
        lo, hi = _limits(scene, name)
        mid, amp = (lo + hi) / 2, (hi - lo) / 2 * 0.9
        f1, f2 = rng.uniform(0.1, 0.4, size=2)
        p1, p2 = rng.uniform(0, 2 * math.pi, size=2)
        q = mid + amp * (0.7 * np.sin(2 * math.pi * f1 * t + p1)
                         + 0.3 * np.sin(2 * math.pi * f2 * t + p2))
        for i in range(n):
            out[i][name] = float(q[i])
    return out


def elbow_joint(scene) -> str:
    """The scene's elbow: the first input joint whose name contains 'elbow'."""
    for name in scene.joint_names:
        if "elbow" in name:
            return name
    raise ValueError(f"the scene has no elbow joint (joints: {', '.join(scene.joint_names)})")


def elbow_sweep(scene, n: int, low_deg: float = 0.0, high_deg: float = 130.0) -> list[dict]:
    """``n`` postures flexing the elbow from ``low_deg`` to ``high_deg`` and back in equal
    small steps (2000 postures: 0.13 deg apart), the other joints left at rest; a
    motion that can be repeated without a jump."""
    joint = elbow_joint(scene)
    a = np.radians(np.linspace(low_deg, high_deg, max((n + 3) // 2, 2)))
    q = np.concatenate([a, a[::-1][1:-1]])[:n]
    return [{joint: float(v)} for v in q]


def straight_muscle_yaml(profile: str = "cylinder", n_nodes: int = 9, length: float = 0.2,
                         tendon_ends: bool = False, belly_radius: float = 0.015,
                         tendon_radius: float = 0.004, rings: int = 97, sides: int = 32,
                         all_tendon: bool = False, binding: str = "planes") -> str:
    """One straight muscle ``m`` along z from 0 to ``length`` (``n_nodes`` nodes), the
    first half on bone ``a``, the rest on bone ``b``, hinged (joint ``hinge``, about y)
    at the middle node; tendons on the end segments if ``tendon_ends``, on every segment
    if ``all_tendon``; the mesh bound by ``binding``. For studies of the mesh layer with
    prescribed node positions."""
    z = np.linspace(0.0, length, n_nodes)
    mid = n_nodes // 2
    lines = ["skeleton:", "  bones: [a, b]", "  joints:",
             "    - {name: hinge, type: revolute, parent: a, child: b,",
             f"       origin: {{xyz: [0, 0, {yaml_float(z[mid])}]}}, axis: [0, 1, 0]}}",
             "muscles:", "  - name: m", "    nodes:"]
    for i, zi in enumerate(z):
        lines.append(f"      - {{position: [0, 0, {yaml_float(zi)}], "
                     f"bone: {'a' if i <= mid else 'b'}}}")
    if tendon_ends or all_tendon:
        lines.append("    segments: [" + ", ".join(
            "{tendon: true}" if all_tendon or i in (0, n_nodes - 2) else "{}"
            for i in range(n_nodes - 1)) + "]")
    lines.append(f"    mesh: {{profile: {profile}, belly_radius: {yaml_float(belly_radius)}, "
                 f"tendon_radius: {yaml_float(tendon_radius)}, rings: {rings}, sides: {sides}, "
                 f"binding: {binding}}}")
    return "\n".join(lines) + "\n"
