"""Stage ``markers``: rclpy message objects against :mod:`muscle_ros.ros.marker_codec`
for one TRIANGLE_LIST marker with per-vertex colours, side by side in the same run.

(a) what a node would do without the codec: one ``geometry_msgs/Point`` and
one ``std_msgs/ColorRGBA`` per vertex in a ``visualization_msgs/Marker``,
then ``rclpy.serialization.serialize_message`` (what ``publish(msg)`` does
internally); (b) :meth:`TriangleListEncoder.encode` from the numpy arrays.
Both run alternately in the same loop so machine noise hits both alike.
rclpy is imported only when :func:`benchmark` runs.
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from muscle_ros.ros.marker_codec import TriangleListEncoder, decode_triangle_list_points


def benchmark(n_points: int = 30000, repeats: int = 7, seed: int = 0) -> dict:
    """Median wall-clock seconds of (a) rclpy objects + serialize_message and
    (b) ``TriangleListEncoder.encode`` for the same marker.

    Parameters
    ----------
    n_points : int
        Vertices (rounded down to a multiple of 3, at least 3).
    repeats : int
        Timed runs of each path (after one untimed warm-up run of each).

    Returns
    -------
    dict
        ``n_points``, ``repeats``, ``bytes`` (message size), ``rclpy_build_s``
        (building the Marker), ``rclpy_serialize_s`` (serialize_message only),
        ``rclpy_s`` (both), ``codec_s``, ``ratio`` (= rclpy_s / codec_s).
    """
    from geometry_msgs.msg import Point
    from rclpy.serialization import serialize_message
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker

    n = max(3, n_points - n_points % 3)
    rng = np.random.default_rng(seed)
    points = rng.normal(scale=0.2, size=(n, 3))
    colors = rng.random((n, 4), dtype=np.float32)
    enc = TriangleListEncoder("bench", 0, "base_link", color_rgba=(0.8, 0.3, 0.3, 1.0))

    def with_rclpy():
        t0 = time.perf_counter()
        m = Marker()
        m.header.stamp.sec, m.header.stamp.nanosec = 1, 2
        m.header.frame_id = "base_link"
        m.ns, m.id, m.type, m.action = "bench", 0, Marker.TRIANGLE_LIST, Marker.ADD
        m.scale.x = m.scale.y = m.scale.z = 1.0
        m.color = ColorRGBA(r=0.8, g=0.3, b=0.3, a=1.0)
        m.points = [Point(x=x, y=y, z=z) for x, y, z in points.tolist()]
        m.colors = [ColorRGBA(r=r, g=g, b=b, a=a) for r, g, b, a in colors.tolist()]
        t1 = time.perf_counter()
        data = serialize_message(m)
        t2 = time.perf_counter()
        return data, t1 - t0, t2 - t1

    def with_codec():
        t0 = time.perf_counter()
        data = enc.encode(1, 2, points, colors)
        return data, time.perf_counter() - t0

    ref, _, _ = with_rclpy()  # warm-up, and a check that both say the same
    ours, _ = with_codec()
    if len(ref) != len(ours):
        raise AssertionError("codec and rclpy disagree on the message size")
    for a, b in zip(decode_triangle_list_points(ref), decode_triangle_list_points(ours)):
        np.testing.assert_array_equal(a, b)

    build, ser, codec = [], [], []
    for _ in range(max(1, repeats)):
        _, tb, ts = with_rclpy()
        build.append(tb)
        ser.append(ts)
        codec.append(with_codec()[1])
    total = [b + s for b, s in zip(build, ser)]
    rclpy_s = statistics.median(total)
    codec_s = statistics.median(codec)
    return {
        "n_points": n,
        "repeats": max(1, repeats),
        "bytes": len(ours),
        "rclpy_build_s": statistics.median(build),
        "rclpy_serialize_s": statistics.median(ser),
        "rclpy_s": rclpy_s,
        "codec_s": codec_s,
        "ratio": rclpy_s / codec_s,
    }


def run(n_points: int = 30000, repeats: int = 9, out=print) -> dict:
    """Print the stage's figures through ``out``; return them."""
    r = benchmark(n_points=n_points, repeats=repeats)
    out(f"\nMarker encoding, {r['n_points']} points with colours ({r['bytes']} bytes), median of "
        f"{r['repeats']}, alternating: rclpy objects {r['rclpy_build_s'] * 1e3:.1f} ms + "
        f"serialize_message {r['rclpy_serialize_s'] * 1e3:.1f} ms = {r['rclpy_s'] * 1e3:.1f} ms; "
        f"numpy CDR encoder {r['codec_s'] * 1e3:.2f} ms: ratio rclpy / codec {r['ratio']:.0f}x")
    return r
