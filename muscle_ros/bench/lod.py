"""Stage ``lod``: what the node's ``lod`` parameter costs in accuracy and saves in bytes and time.

``lod`` scales every muscle mesh's ``rings`` and ``sides`` (:func:`muscle_ros.ros.markers.apply_lod`),
so it sets the vertex budget of a marker set. For each ``lod`` the same postures of the
demo motion are updated with meshes, and each muscle's mesh is compared with the mesh
of a fine reference (``lod`` 4, 16 times the default vertices) at the same posture:

* **surface deviation**: for every reference vertex, the distance to the nearest point of
  the coarse mesh's triangles, sampled (each coarse triangle sampled on a 6 x 6
  barycentric grid, so the figure is within about a sixth of a triangle's edge of
  the exact point-to-surface distance, and never smaller than it); max and the 99th
  percentile over all muscles and postures, in mm;
* **volume**: the mesh volume against the reference's (median and worst relative error);
* **cost**: vertices, bytes of one marker set (a Marker per muscle, no colours), and the
  time of one update with meshes plus the encoding of its markers (median, the first
  posture of each scene left out: it starts from rest). Both scenes see the same
  postures in the same order (the model's state depends on the path it came by).

Only the public API: ``Scene`` and its results, :func:`apply_lod`, the marker encoder.
Prints; asserts nothing.
"""
from __future__ import annotations

import time

import numpy as np

LODS = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0)
REFERENCE_LOD = 4.0
_GRID = 6


def _surface_samples(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Points on every triangle (a barycentric grid of :data:`_GRID` steps), (K, 3)."""
    u, v = np.meshgrid(np.linspace(0, 1, _GRID + 1), np.linspace(0, 1, _GRID + 1))
    keep = u + v <= 1.0 + 1e-12
    u, v = u[keep], v[keep]
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    pts = a[:, None] + u[None, :, None] * (b - a)[:, None] + v[None, :, None] * (c - a)[:, None]
    return pts.reshape(-1, 3)


def _scene(scene_path: str, lod: float):
    from ..io.scene_file import load_scene_file
    from ..ros.markers import apply_lod
    from ..scene import Scene
    return Scene(apply_lod(load_scene_file(scene_path), lod))


def run(scene_path: str, postures: int = 12, out=print, lods=LODS) -> list[dict]:
    """Print one line per ``lod``; return the figures."""
    from scipy.spatial import cKDTree

    from ..ros.demo import demo_motion
    from ..ros.markers import MuscleMarkers

    ref = _scene(scene_path, REFERENCE_LOD)
    names = ref.joint_names
    motion = demo_motion(names)
    times = np.linspace(0.0, 6.0, postures)
    ref_results = []
    for t in times:
        r = ref.update(dict(zip(names, motion(t).tolist())), float(t), meshes=True)
        ref_results.append({m.name: (np.array(m.vertices), m.volume) for m in r
                            if m.vertices is not None})
    rows = []
    out(f"\nlevel of detail (bundled scene unless named; {postures} postures of the demo "
        f"motion; reference lod {REFERENCE_LOD:g}):")
    for lod in lods:
        sc = _scene(scene_path, lod)
        mk = MuscleMarkers(sc.model.spec.muscles, sc.muscle_names, "world", [1, 1, 1, 1])
        dev, vol_err, cost = [], [], []
        n_vertices = nbytes = 0
        for t, refs in zip(times, ref_results):
            q = dict(zip(names, motion(t).tolist()))
            t0 = time.perf_counter()
            r = sc.update(q, float(t), meshes=True)
            blobs = mk.encode(r, 1, 0)
            cost.append(time.perf_counter() - t0)
            nbytes = sum(len(b) for b in blobs)
            n_vertices = 0
            for m in r:
                if m.vertices is None or m.name not in refs:
                    continue
                n_vertices += len(m.vertices)
                rv, rvol = refs[m.name]
                d, _ = cKDTree(_surface_samples(np.asarray(m.vertices), m.triangles)).query(rv)
                dev.append(d)
                if m.volume is not None and rvol:
                    vol_err.append(abs(m.volume / rvol - 1.0))
        d = np.concatenate(dev) * 1e3
        v = np.array(vol_err) * 100
        row = {"lod": lod, "vertices": n_vertices, "bytes": nbytes,
               "max_mm": float(d.max()), "p99_mm": float(np.percentile(d, 99)),
               "volume_median_pct": float(np.median(v)) if len(v) else float("nan"),
               "volume_max_pct": float(v.max()) if len(v) else float("nan"),
               "update_encode_ms": float(np.median(cost[1:] or cost)) * 1e3}
        rows.append(row)
        out(f"  lod {lod:<4g}: {n_vertices:6d} vertices, {nbytes / 1e6:5.2f} MB a set, update + "
            f"encode {row['update_encode_ms']:5.2f} ms; surface deviation from the reference "
            f"max {row['max_mm']:.2f} mm, p99 {row['p99_mm']:.2f} mm; volume error median "
            f"{row['volume_median_pct']:.2f} %, max {row['volume_max_pct']:.2f} %")
    return rows


def main(argv=None) -> int:
    import argparse

    from ..io.bundled import bundled_scene_path
    p = argparse.ArgumentParser(prog="python -m muscle_ros.bench.lod",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("scene", nargs="?", default=None)
    p.add_argument("--postures", type=int, default=12)
    args = p.parse_args(argv)
    from .machine import machine
    print(f"machine: {machine()}")
    run(args.scene or bundled_scene_path(), args.postures)
    return 0


if __name__ == "__main__":
    import sys
    sys.exit(main())
