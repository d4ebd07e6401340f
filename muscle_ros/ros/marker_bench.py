"""Side-by-side timing: rclpy message objects vs. :mod:`marker_codec` for one
TRIANGLE_LIST marker with per-vertex colours.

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


if __name__ == "__main__":  # python -m muscle_ros.ros.marker_bench
    for k, v in benchmark().items():
        print(f"{k:>18}: {v:.6g}" if isinstance(v, float) else f"{k:>18}: {v}")
