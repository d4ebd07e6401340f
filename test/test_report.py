"""``muscle-ros bench --report DIR --quick`` writes the Markdown, the PNGs and a JSON of
finite figures, and the Markdown shows every plot. Nothing here asserts a time."""
import json
import math
import re

import pytest

from muscle_ros.bench import machine
from muscle_ros.bench.report import _clean
from muscle_ros.cli import main

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SECTIONS = ("geodesic", "peers", "lod", "rules", "time_step", "stages")


def _numbers(x, path="$"):
    """Every number in a JSON value, with its path."""
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(x, (int, float)) and not isinstance(x, bool):
        yield path, x


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["bench", "--report", str(out), "--quick"]) == 0
    return out


def test_report_writes_markdown_json_and_plots(report):
    assert (report / "report.md").is_file()
    assert (report / "report.json").is_file()
    assert (report / "bench.log").stat().st_size > 0
    pngs = sorted(p.name for p in report.glob("*.png"))
    assert len(pngs) >= 8
    for name in pngs:
        data = (report / name).read_bytes()
        assert data[:8] == PNG_SIGNATURE, name
        # IHDR: width and height, big-endian, both positive
        assert data[12:16] == b"IHDR"
        assert int.from_bytes(data[16:20], "big") > 0 and int.from_bytes(data[20:24], "big") > 0


def test_markdown_references_every_png_and_names_the_machine(report):
    md = (report / "report.md").read_text()
    linked = set(re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md))
    assert linked == {p.name for p in report.glob("*.png")}
    assert machine() in md
    assert "measured in this run" in md


def test_json_has_every_section_with_finite_numbers(report):
    f = json.loads((report / "report.json").read_text())
    for key in SECTIONS + ("machine", "plots"):
        assert key in f, key
    assert sorted(f["plots"]) == sorted(p.name for p in report.glob("*.png"))
    numbers = list(_numbers(f))
    assert len(numbers) > 100
    bad = [(p, v) for p, v in numbers if not math.isfinite(v)]
    assert not bad
    g = f["geodesic"]
    assert {r["nodes"] for r in g["nodes"]} >= {g["default_nodes"]}
    assert any(math.isclose(r["tolerance"], g["default_tolerance"]) for r in g["tolerance"])
    assert any(math.isclose(r["influence_m"], g["default_influence_m"]) for r in g["influence"])
    for r in g["nodes"] + g["tolerance"] + g["influence"]:
        assert r["median_update_us"] > 0 and r["worst_abs_error_pct"] >= 0
    # both wraps over the same margins; at the thickest the band's line rides farther
    # out (its error grows with the margin), the surface wrap's does not
    for shape in {r["shape"] for r in g["influence"]}:
        by = {w: sorted((r["influence_m"], r["worst_abs_error_pct"]) for r in g["influence"]
                        if r["shape"] == shape and r["wrap"] == w) for w in ("band", "surface")}
        assert [h for h, _ in by["band"]] == [h for h, _ in by["surface"]]
        assert by["surface"][-1][1] < by["band"][-1][1]
        assert by["band"][-1][1] > by["band"][0][1]
    assert 1.0 in [r["lod"] for r in f["lod"]]
    assert f["rules"]["default"] in [r["rule"] for r in f["rules"]["rules"]]
    assert any(math.isclose(r["time_step"], f["time_step"]["default_time_step"])
               for r in f["time_step"]["steps"])
    st = f["stages"]
    assert len(st["muscle_scaling"]) >= 2 and len(st["vertex_scaling"]) >= 2
    for k in ("node_slope",):
        assert math.isfinite(st[k])
    assert st["scene"]["marker_rclpy_ms"] > 0 and st["synthetic_arm"]["LBS_sparse_ms"] > 0


def test_peers_not_installed_are_said_so_and_never_quoted(report):
    f = json.loads((report / "report.json").read_text())
    md = (report / "report.md").read_text()
    for peer, label in (("opensim", "OpenSim"), ("mujoco", "MuJoCo")):
        if not f["peers"][peer]["installed"]:
            assert f"{label}: not installed" in md
            assert set(f["peers"][peer]) == {"installed"}


def test_non_finite_figures_are_refused():
    assert _clean({"a": [1, 2.5]}) == {"a": [1, 2.5]}
    with pytest.raises(ValueError, match="not finite"):
        _clean({"a": [1.0, float("nan")]})
    with pytest.raises(ValueError, match="not finite"):
        _clean({"b": float("inf")})
