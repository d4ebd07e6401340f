"""Stage ``process``: offline throughput of ``muscle-ros process`` against the live node.

What it is for: the figure of the offline path (bag in, rosbag2 MCAP and per-frame
meshes out, no ROS graph) and its ratio to the live node's rate measured in the
same run. A bag of the demo motion at 100 Hz is written to a temporary folder,
then processed twice: with ``--export-meshes`` (meshes computed and written as
PLY for every message, markers at the default 10 Hz of bag time) and without
(meshes only for the marker sets). The live node is the ``node`` stage's
measurement with a marker subscriber (meshes and markers for every update): its
closed-loop rate (one posture at a time) and its flood rate (postures sent
faster than it can take them).

    muscle-ros bench [SCENE] --stage process

Prints the figures; asserts nothing.
"""
from __future__ import annotations

import math
import os
import random
import tempfile

import numpy as np

__all__ = ["run"]


def _motion_bag(scene, path, n: int) -> None:
    from ..io.mcap_bag import write_joint_states
    from ..ros.demo import demo_motion
    joints = scene.model.spec.skeleton.joints
    limits = {j.name: (j.lower if math.isfinite(j.lower) else None,
                       j.upper if math.isfinite(j.upper) else None) for j in joints}
    motion = demo_motion(scene.joint_names, limits,
                         prismatic=[j.name for j in joints if j.type == "prismatic"])
    q = np.array([motion(0.01 * i) for i in range(n)])
    stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 10_000_000
    write_joint_states(path, stamps, scene.joint_names, q)


def run(scene_path: str, quick: bool = False, out=print) -> dict:
    """Print the stage's figures through ``out``; return them."""
    from ..process import process_bag
    from ..scene import Scene
    n = 200 if quick else 1500
    res = {"messages": n}
    with tempfile.TemporaryDirectory(prefix="muscle_ros_bench_") as tmp:
        bag = os.path.join(tmp, "motion.mcap")
        _motion_bag(Scene.from_file(scene_path), bag, n)
        # a short first run: kernels loaded, caches warm
        warm = os.path.join(tmp, "warm.mcap")
        _motion_bag(Scene.from_file(scene_path), warm, 20)
        process_bag(warm, os.path.join(tmp, "w.mcap"), scene_path, progress=False,
                    export_meshes=os.path.join(tmp, "w_meshes"))
        st = process_bag(bag, os.path.join(tmp, "meshes.mcap"), scene_path, progress=False,
                         export_meshes=os.path.join(tmp, "meshes"))
        res["meshes_rate"] = st.rate
        res["meshes_cpu_rate"] = st.cpu_rate
        res["mesh_files"] = st.mesh_files
        res["meshes_bytes"] = sum(os.path.getsize(os.path.join(d, f))
                                  for d, _, fs in os.walk(os.path.join(tmp, "meshes"))
                                  for f in fs)
        st2 = process_bag(bag, os.path.join(tmp, "plain.mcap"), scene_path, progress=False)
        res["plain_rate"] = st2.rate
        res["plain_cpu_rate"] = st2.cpu_rate
        res["mcap_bytes"] = st2.out_bytes
    from .node import _measure
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    live = _measure(scene_path, None, True, 60 if quick else 300, 10 if quick else 30,
                    1.0 if quick else 3.0, random.randint(1, 200))
    res["node_closed_loop_rate"] = live["closed_loop_rate"]
    res["node_flood_rate"] = live["flood_update_rate"]
    out(f"\noffline processing (muscle-ros process), {n} JointState messages of the demo "
        f"motion at 100 Hz, against the live node in the same run:")
    out(f"  process --export-meshes: {res['meshes_rate']:7.0f} messages/s "
        f"({res['meshes_cpu_rate']:.0f} per s of CPU; {res['mesh_files']} PLY files, "
        f"{res['meshes_bytes'] / 1e6:.0f} MB; markers at 10 Hz of bag time)")
    out(f"  process, no mesh export: {res['plain_rate']:7.0f} messages/s "
        f"({res['plain_cpu_rate']:.0f} per s of CPU)")
    out(f"  live node with a marker subscriber: closed loop {res['node_closed_loop_rate']:.0f} "
        f"updates/s, flood {res['node_flood_rate']:.0f} updates/s")
    closed = res["meshes_rate"] / res["node_closed_loop_rate"]
    flood = res["meshes_rate"] / max(res["node_flood_rate"], 1e-9)
    out(f"  ratio process --export-meshes / node: {closed:.2f} (closed loop), "
        f"{flood:.2f} (flood)")
    return res
