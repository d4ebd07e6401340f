"""Surface wraps (``wrap: surface``): the field's geometry is the surface the line lies on.

A repelling wall ``k/2 (h - d)^2`` holds a line under tension where the wall force
balances it, a depth ``F/k`` into the band. With ``wrap: band`` (the default) the band
lies outside the geometry, so the line rests about ``h`` outside it and its length
error grows with the influence ``h``. With ``wrap: surface`` the compiler puts the band
inside the geometry (its outer edge, the wall's zero, on the surface), so the line
rests ``F/k`` inside the surface whatever ``h`` is: a wide band keeps the robustness of
a thick margin at the accuracy of a thin one.

Checked here against exact geodesics (sphere and cylinder analytic, the ellipsoid in
its symmetry plane from a dense convex hull) for influences 0.5-8 mm, on the hard
cases (a field jumping onto the line, random posture jumps, fast motion in dynamic
mode), and that a band field compiles exactly as before.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from scipy.optimize import brentq

from muscle_ros import Scene
from muscle_ros.bench import accuracy as A
from muscle_ros.model.errors import SceneError
from muscle_ros.synthetic import obstacle_scene_yaml

INFLUENCES = (5e-4, 2e-3, 4e-3, 8e-3)      # m
WRAPS_DEG = (30.0, 50.0, 70.0, 90.0)
STRENGTH = 1e5                             # N/m
NODES = 24


def wide_case(shape: str) -> A.WrapCase:
    """A wrap geometry whose end points stay 12 mm or more outside the obstacle (outside
    an 8 mm band), the rest posture turning 10 deg: sphere r 50 mm; a cylinder r 50 mm
    (a capsule of half length 0.3 m, the path within |z| <= 30 mm); an ellipsoid of radii
    (60, 45, 100) mm turning round its sharp end in the plane z = 0."""
    if shape == "sphere":
        r = 0.05
        radii, origin, b_r, z_b = np.array([r, r, r]), np.array([1.25 * r, 0, 0]), 1.25 * r, 0.0
    elif shape == "cylinder":
        r = 0.05
        radii, origin, b_r, z_b = np.array([r, r, 0.3]), np.array([1.25 * r, 0, -0.03]), \
            1.25 * r, 0.03
    else:
        radii = np.array([0.06, 0.045, 0.1])
        ang = math.radians(-80.0)
        origin = 1.3 * np.array([radii[0] * math.cos(ang), radii[1] * math.sin(ang), 0.0])
        b_r, z_b = 1.25 * radii[0], 0.0
    case = A.WrapCase(shape, np.zeros(3), radii, origin, origin.copy())
    start = math.atan2(origin[1], origin[0])

    def turn(phi):
        case.b0 = np.array([b_r * math.cos(phi), b_r * math.sin(phi), z_b])
        return case.wrap_angle(0.0, 20_000) - math.radians(10.0)

    lo = start + 0.01
    while turn(lo) > 0:
        lo -= 0.05
    hi = lo
    while turn(hi) < 0:
        hi += 0.05
    turn(brentq(turn, hi - 0.05, hi, xtol=1e-13))
    case._cache.clear()
    return case


CASES = {s: wide_case(s) for s in A.SHAPES}


def wrap_yaml(case, influence, wrap, nodes=NODES, strength=STRENGTH, mode=None):
    # the inner nodes start just outside the outer edge of the band
    x = A._initial_nodes(case, nodes, influence if wrap == "band" else 1e-4)
    text = obstacle_scene_yaml(case.shape, case.centre, case.radii, x, strength=strength,
                               influence=influence)
    doc = yaml.safe_load(text)
    doc["fields"][0]["wrap"] = wrap
    if mode:
        doc["solver"] = {"mode": mode}
    return yaml.safe_dump(doc)


def max_tension(scene, x) -> float:
    """Largest segment tension (N) of the scene's only muscle with nodes x."""
    lines = scene.model.lines
    return float(np.max(lines.seg_k * (np.linalg.norm(np.diff(x, axis=0), axis=1)
                                       - lines.seg_ell)))


def largest_turn(x) -> float:
    """Largest turning angle (rad) between consecutive segments of the polyline x."""
    u = np.diff(x, axis=0)
    u /= np.linalg.norm(u, axis=1)[:, None]
    return float(np.arccos(np.clip(np.sum(u[:-1] * u[1:], axis=1), -1, 1)).max())


def sweep(shape, influence, wrap, wraps=WRAPS_DEG):
    """(length error m, turning angle per segment rad (largest), converged, smallest
    scaled radius on the given surface) per wrap angle."""
    case = CASES[shape]
    scene = Scene.from_yaml(wrap_yaml(case, influence, wrap))
    out = []
    for w in wraps:
        q = case.q_for_wrap(w)
        m = scene.update({case.joint: q})["wrap"]
        out.append((m.length - case.exact_length(q), largest_turn(m.nodes), m.converged,
                    case.clearance(m.nodes),
                    case.exact_length(q)))
    return out


_SWEEPS: dict = {}


def cached_sweep(shape, influence, wrap):
    key = (shape, influence, wrap)
    if key not in _SWEEPS:
        _SWEEPS[key] = sweep(shape, influence, wrap)
    return _SWEEPS[key]


@pytest.mark.parametrize("influence", INFLUENCES)
@pytest.mark.parametrize("shape", A.SHAPES)
def test_surface_wrap_matches_the_geodesic_whatever_the_influence(shape, influence):
    """The relaxed line is a polygon circumscribing the surface: longer than the
    geodesic by about ``L phi^2 / 12`` at most (a tangent polygon of turning ``phi`` per
    vertex exceeds its arc by ``r (2 tan(phi/2) - phi) ~ r phi^3 / 12`` per vertex, and
    the vertices' ``r phi`` sum to the arc, at most the path length ``L``), and shorter
    by the depth it presses into the band, ``F/k`` per unit of turning: here
    ``k`` = 1e5 N/m and a few newtons, so below 0.05 mm (measured 0.01-0.03 mm).
    Measured errors: +0.01 to +0.14 mm over 30-90 deg on all three shapes, the same to
    1e-6 m for every influence from 0.5 to 8 mm."""
    for err, phi, converged, clearance, exact in cached_sweep(shape, influence, "surface"):
        assert converged
        assert -5e-5 <= err <= exact * phi ** 2 / 12 + 1e-5, (err, phi)
        # on the surface, not on the band's outer edge: at most 0.05 mm deep, never out
        smallest = CASES[shape].radii[0] if shape == "cylinder" else CASES[shape].radii.min()
        assert 1 - 5e-5 / smallest <= clearance <= 1 + 1e-6


@pytest.mark.parametrize("shape", A.SHAPES)
def test_band_error_grows_with_the_influence_and_the_surface_error_does_not(shape):
    thin, thick = INFLUENCES[0], INFLUENCES[-1]
    band_thin = np.array([e for e, *_ in cached_sweep(shape, thin, "band")])
    band_thick = np.array([e for e, *_ in cached_sweep(shape, thick, "band")])
    surf_thin = np.array([e for e, *_ in cached_sweep(shape, thin, "surface")])
    surf_thick = np.array([e for e, *_ in cached_sweep(shape, thick, "surface")])
    # a band line rides ~h above the surface: longer by at least h times the wrap angle
    # (measured: sphere 8 mm band +6.2 .. +14.7 mm against +0.3 .. +0.9 mm at 0.5 mm)
    grow = band_thick - band_thin
    assert np.all(grow >= 0.9 * (thick - thin) * np.radians(WRAPS_DEG)), grow
    # the surface line does not move with h (the wall's zero is on the surface and its
    # force k (h - d) does not depend on h): the same to 1 micrometre
    np.testing.assert_allclose(surf_thick, surf_thin, atol=1e-6)
    assert np.all(np.abs(surf_thick) < np.abs(band_thin))


def field_doc(shape="ellipsoid", wrap="surface", **extra):
    d = {"name": "f", "shape": shape, "effect": "repel", "bone": "base",
         "centre": [0.0, 0.0, 0.0], "wrap": wrap}
    if shape == "capsule":
        d.update(radius=0.02, half_length=0.05)
    else:
        d["radii"] = [0.02, 0.03, 0.04]
    d.update(extra)
    return d


def one_muscle(fields, extra_skeleton=None):
    return {"skeleton": {"bones": ["base", "end"], "joints": [
        {"name": "j", "type": "revolute", "parent": "base", "child": "end",
         "axis": [0, 0, 1]}]},
        "muscles": [{"name": "m", "nodes": [
            {"position": [0.1, 0.05, 0.0], "bone": "base"},
            {"position": [0.0, 0.06, 0.0], "bone": "base", "dynamic": True},
            {"position": [-0.1, 0.05, 0.0], "bone": "end"}]}],
        "fields": fields}


@pytest.mark.parametrize("shape,influence,smallest", [
    ("ellipsoid", 0.02, 0.02), ("ellipsoid", 0.05, 0.02), ("capsule", 0.02, 0.02),
    ("capsule", 0.03, 0.02)])
def test_surface_wrap_band_must_fit_inside(shape, influence, smallest):
    doc = one_muscle([field_doc(), field_doc(shape, influence=influence, name="g")])
    with pytest.raises(SceneError) as exc:
        Scene.from_yaml(yaml.safe_dump(doc))
    paths = [p.path for p in exc.value.problems]
    assert paths == ["fields[1].influence"]
    assert f"{smallest:g}" in str(exc.value)


@pytest.mark.parametrize("shape,effect", [("metaball", "repel"), ("ellipsoid", "attract")])
def test_surface_wrap_needs_a_repelling_wall(shape, effect):
    doc = one_muscle([field_doc(shape, effect=effect)])
    with pytest.raises(SceneError) as exc:
        Scene.from_yaml(yaml.safe_dump(doc))
    assert [p.path for p in exc.value.problems] == ["fields[0].wrap"]


def test_unknown_wrap_value_is_refused_at_its_path():
    doc = one_muscle([field_doc(wrap="surfce")])
    with pytest.raises(SceneError) as exc:
        Scene.from_yaml(yaml.safe_dump(doc))
    assert exc.value.problems[0].path == "fields[0].wrap"
    assert "did you mean 'surface'" in str(exc.value)


def test_a_spec_built_in_a_program_is_checked_by_the_core():
    from muscle_ros.model.scene import Scene as CoreScene
    from muscle_ros.io.scene_file import load_scene_text
    spec = load_scene_text(yaml.safe_dump(one_muscle([field_doc(influence=0.005)])), ".")
    spec.fields[0].influence = 0.02                      # past the reader's check
    with pytest.raises(SceneError) as exc:
        CoreScene(spec)
    assert [p.path for p in exc.value.problems] == ["fields[0].influence"]


def test_surface_compiles_to_the_shrunk_band_and_band_compiles_as_before():
    from muscle_ros.model.kernels import CAPSULE
    doc = one_muscle([field_doc(wrap="band", influence=0.005),
                      field_doc(influence=0.005, name="s"),
                      field_doc("capsule", influence=0.005, name="c"),
                      field_doc("capsule", wrap="band", influence=0.005, name="cb")])
    fs = Scene.from_yaml(yaml.safe_dump(doc)).model.lines.fields
    np.testing.assert_array_equal(fs.radii[0], [0.02, 0.03, 0.04])
    np.testing.assert_allclose(fs.radii[1], np.array([0.02, 0.03, 0.04]) * (1 - 0.005 / 0.02))
    np.testing.assert_allclose(fs.radii[2], [0.015, 0.015, 0.05])
    np.testing.assert_array_equal(fs.radii[3], [0.02, 0.02, 0.05])
    np.testing.assert_array_equal(fs.surface[1], [0.02, 0.03, 0.04])
    assert fs.shape[2] == CAPSULE and np.array_equal(fs.kernel_shape, fs.shape)
    # the band's outer edge is on the given surface along every direction: the kernels'
    # distance s_f (rho_f - 1) equals h on the ellipsoid's surface
    rng = np.random.default_rng(3)
    v = rng.normal(size=(50, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    on_surface = v * fs.surface[1]           # rho = 1 on the given ellipsoid (axis-aligned)
    rho_f = np.linalg.norm(on_surface / fs.radii[1], axis=1)
    np.testing.assert_allclose(fs.scale[1] * (rho_f - 1), 0.005, rtol=1e-12)


# ---------------------------------------------------------------------------
# the hard cases with a surface wrap
# ---------------------------------------------------------------------------
def _base_skeleton():
    return {"bones": ["base", "lift", "end"], "joints": [
        {"name": "l", "type": "prismatic", "parent": "base", "child": "lift", "axis": [0, 1, 0]},
        {"name": "j", "type": "revolute", "parent": "base", "child": "end", "axis": [0, 0, 1]}]}


def straight_line(n=10):
    return {"name": "m", "nodes": [{"position": [-0.1 + 0.2 * i / (n - 1), 0.0, 0.0],
                                    "bone": "base"} for i in range(n)]}


def min_scaled(x, centre, radii, capsule_half=None, samples=4001):
    """Smallest scaled radius over the segments of x, by dense sampling (an independent
    check): |(p - c) / radii| for an ellipsoid, distance to the axis segment / r."""
    t = np.linspace(0.0, 1.0, samples)[:, None]
    out = np.inf
    for a, b in zip(x[:-1], x[1:]):
        p = a + t * (b - a) - centre
        if capsule_half is not None:
            p[:, 2] -= np.clip(p[:, 2], -capsule_half, capsule_half)
            out = min(out, np.linalg.norm(p, axis=1).min() / radii[0])
        else:
            out = min(out, np.linalg.norm(p / radii, axis=1).min())
    return out


@pytest.mark.parametrize("influence", [5e-4, 8e-3])
@pytest.mark.parametrize("shape", ["ellipsoid", "capsule"])
@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_field_jumping_onto_the_line_pushes_it_out_on_the_surface(mode, shape, influence):
    """A surface field on the lift bone jumps from 6 cm aside onto the line in one
    message (0.5 mm is a thin band: the line must not tunnel through it)."""
    f = field_doc(shape, influence=influence, bone="lift", centre=[0.0, -0.06, 0.0])
    if shape == "capsule":
        f.update(radius=0.02, half_length=0.05, rpy=[0.0, 0.0, 0.0])
    else:
        f["radii"] = [0.02, 0.025, 0.03]
    scene = Scene.from_yaml(yaml.safe_dump({"skeleton": _base_skeleton(),
                                            "muscles": [straight_line()], "fields": [f],
                                            "solver": {"mode": mode}}))
    scene.update({"l": 0.0}, t=0.0)
    r = scene.update({"l": 0.06}, t=1 / 30)
    if mode == "dynamic":
        for i in range(2, 60):
            r = scene.update({"l": 0.06}, t=i / 30)
    x = r["m"].nodes
    assert np.isfinite(x).all()
    assert r.residual < scene.options.tolerance
    radii = np.array([0.02, 0.02, 0.02]) if shape == "capsule" else np.array(f["radii"])
    rho = min_scaled(x, np.zeros(3), radii, 0.05 if shape == "capsule" else None)
    # on the surface within the depth F/k the wall needs to carry the line, not through
    # it: a contact carries at most the turns of both its segment's ends, F <= 2 T phi,
    # and on an ellipsoid the wall is softer by r_max / r_min where it curves less
    # (measured here at k = 1e4 N/m, T = 5.2 N: 0.35 mm on the ellipsoid, 0.22 mm on the
    # capsule, the same for h = 0.5 and 8 mm; 1/10 of it at k = 1e5)
    depth = (1 - rho) * radii.min()
    assert -1e-9 <= depth <= 1.1 * 2 * max_tension(scene, x) * largest_turn(x) / 1e4 * (
        radii.max() / radii.min())
    assert (x[1:-1, 1] > 0).all()                   # pushed out on the side it came from


@pytest.mark.parametrize("shape", A.SHAPES)
def test_random_jumps_converge_on_the_surface_and_match_a_fresh_scene(shape):
    """40 random postures in one sweep, each reached by a jump: converged, on the surface,
    within the geodesic bound, and what a fresh scene gives at that posture (a function
    of the posture, to 0.1 mm)."""
    case = CASES[shape]
    text = wrap_yaml(case, 0.004, "surface")
    scene = Scene.from_yaml(text)
    q_hi = case.q_for_wrap(90.0)
    rng = np.random.default_rng(7)
    for q in rng.uniform(-0.3, q_hi, 40):
        m = scene.update({case.joint: float(q)})["wrap"]
        assert m.converged and np.isfinite(m.nodes).all()
        assert case.clearance(m.nodes) >= 1 - 1e-4 / case.radii.min()
        exact = case.exact_length(float(q))
        assert -5e-5 <= m.length - exact <= exact * largest_turn(m.nodes) ** 2 / 12 + 1e-5
    fresh = Scene.from_yaml(text).update({case.joint: float(q)})["wrap"]
    np.testing.assert_allclose(m.nodes, fresh.nodes, atol=1e-4)


@pytest.mark.parametrize("shape", ["sphere", "cylinder"])
def test_fast_motion_in_dynamic_mode_stays_on_the_surface(shape):
    """Dynamic mode at 30 Hz, the insertion swinging 0 .. 90 deg of wrap and back in 0.5 s
    (the end point moves at about 0.6 m/s) with a 0.5 mm band: every update converged,
    never through the surface (at most 0.5 mm in, transiently), finite."""
    case = CASES[shape]
    scene = Scene.from_yaml(wrap_yaml(case, 5e-4, "surface", mode="dynamic"))
    q_hi = case.q_for_wrap(90.0)
    t = np.arange(0.0, 2.0, 1 / 30)
    qs = 0.5 * q_hi * (1 - np.cos(2 * math.pi * t / 0.5))
    worst = np.inf
    for ti, q in zip(t, qs):
        r = scene.update({case.joint: float(q)}, t=float(ti))
        m = r["wrap"]
        assert np.isfinite(m.nodes).all()
        assert m.converged
        worst = min(worst, case.clearance(m.nodes))
    assert worst >= 1 - 5e-4 / case.radii.min()


# ---------------------------------------------------------------------------
# scenes without the new keys are computed exactly as before
# ---------------------------------------------------------------------------
#: sum of the relaxed nodes (m, float.hex) of the band wrap scenes below at joint angles
#: 0, 0.4, 0.9, 0.3 (in that order), recorded with the code before wrap/side existed.
#: Compared to 1e-8 relative, not bit for bit: a compiler update may reorder or fuse
#: floating-point operations (a few ulp), and a solver that takes another path to the
#: same equilibrium stops elsewhere within its tolerance (3e-9 when steps cut by the
#: line search began to damp the next one), while a changed formula moves these sums
#: by far more
BEFORE = {
    "sphere": ["0x1.4499aff2cae45p-1", "0x1.3fe45630d6457p-1", "0x1.22031bb7b0bd4p-1",
               "0x1.42c7994a457e2p-1"],
    "cylinder": ["0x1.e76a66540e2c5p-2", "0x1.e084f169b7a69p-2", "0x1.b3db14eaf15dfp-2",
                 "0x1.e4d358e44c5a3p-2"],
    "ellipsoid": ["0x1.0177929f62c8bp-3", "0x1.13b2e74a7e650p-2", "0x1.9e18d5f681176p-2",
                  "0x1.df5afcacfdaafp-3"],
}


@pytest.mark.parametrize("shape", A.SHAPES)
def test_a_band_field_gives_the_numbers_it_gave_before(shape):
    case = A.wrap_case(shape)
    sc = Scene.from_yaml(A.wrap_scene_yaml(shape, 12, strength=1e5, influence=2e-4, case=case))
    got = [float(sc.update({case.joint: q})["wrap"].nodes.sum()) for q in (0.0, 0.4, 0.9, 0.3)]
    want = [float.fromhex(h) for h in BEFORE[shape]]
    np.testing.assert_allclose(got, want, rtol=1e-8, atol=0.0)


def test_the_bundled_scene_compiles_fields_without_the_keys_as_before():
    """A field of the bundled arm scene that uses neither key compiles to its own radii
    and its plain shape code, so the kernels run the very same arithmetic for it (the
    scene before the keys existed was checked bit for bit against the code before them
    on 60 random postures, nodes and vertices)."""
    from pathlib import Path
    scene = Scene.from_file(str(Path(__file__).parents[1] / "config" / "arm.yaml"))
    fs = scene.model.lines.fields
    plain = [i for i, f in enumerate(scene.spec.fields) if f.wrap == "band" and f.side == "all"]
    for i in plain:
        np.testing.assert_array_equal(fs.radii[i], fs.surface[i])
        assert fs.kernel_shape[i] == fs.shape[i] and fs.side[i] == 0
