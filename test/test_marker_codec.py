"""muscle_ros.ros.marker_codec against rclpy's own serializer (no node needed).

rclpy's serializer (Fast-CDR) leaves alignment padding uninitialised, so
"byte for byte" here means: same length, every byte equal except at padding
positions, and our padding is zero.  The padding positions come from a walker
driven by the installed message definitions (``get_fields_and_field_types``),
independent of the codec's hand-written layout.
"""
from __future__ import annotations

import importlib
import math
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from sensor_msgs.msg import CompressedImage
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray, MeshFile, UVCoordinate

from muscle_ros.ros import marker_codec as mc
from muscle_ros.bench.markers import benchmark
from muscle_ros.ros.marker_codec import (
    TriangleListEncoder,
    decode_marker_array_points,
    decode_triangle_list_points,
    encode_delete_all,
    encode_marker_array,
)

# -- an independent CDR walker built from the message definitions --------------

_PRIM = {
    "boolean": 1, "octet": 1, "uint8": 1, "int8": 1, "char": 1,
    "int16": 2, "uint16": 2, "int32": 4, "uint32": 4, "float": 4,
    "int64": 8, "uint64": 8, "double": 8,
}


def _msg_class(type_name: str):
    pkg, name = type_name.split("/")
    return getattr(importlib.import_module(pkg + ".msg"), name)


def _align(pos, base, a, pads):
    p = (-(pos - base)) % a
    pads.update(range(pos, pos + p))
    return pos + p


def _walk_type(t, data, pos, base, pads):
    if t in _PRIM:
        return _align(pos, base, _PRIM[t], pads) + _PRIM[t]
    if t == "string":
        pos = _align(pos, base, 4, pads)
        (n,) = struct.unpack_from("<I", data, pos)
        assert data[pos + 4 + n - 1] == 0, "string without NUL"
        return pos + 4 + n
    if t.startswith("sequence<"):
        inner = t[len("sequence<"):-1]
        pos = _align(pos, base, 4, pads)
        (k,) = struct.unpack_from("<I", data, pos)
        pos += 4
        for _ in range(k):
            pos = _walk_type(inner, data, pos, base, pads)
        return pos
    assert "/" in t, f"type {t!r} not handled by the test walker"
    for sub in _msg_class(t).get_fields_and_field_types().values():
        pos = _walk_type(sub, data, pos, base, pads)
    return pos


def padding_positions(data: bytes, msg_cls) -> set[int]:
    """Indices (in ``data``) of alignment padding; checks the total length."""
    pads: set[int] = set()
    pos = 4
    for t in msg_cls.get_fields_and_field_types().values():
        pos = _walk_type(t, data, pos, 4, pads)
    assert pos == len(data), f"walker ended at {pos}, message has {len(data)} bytes"
    return pads


def assert_same_cdr(ours: bytes, theirs: bytes, msg_cls, zero_padding=True) -> None:
    """Equal up to padding; ``zero_padding=False`` when ``ours`` was built from
    rclpy-serialized parts (their padding is copied as it is)."""
    assert isinstance(ours, bytes)
    assert len(ours) == len(theirs)
    assert ours[:4] == theirs[:4] == b"\x00\x01\x00\x00"
    pads = padding_positions(theirs, msg_cls)
    assert padding_positions(ours, msg_cls) == pads
    a = np.frombuffer(ours, np.uint8)
    b = np.frombuffer(theirs, np.uint8)
    diff = set(np.flatnonzero(a != b).tolist())
    assert diff <= pads, f"non-padding bytes differ at {sorted(diff - pads)[:10]}"
    if zero_padding:
        assert all(ours[i] == 0 for i in pads), "our padding must be zero"


# -- helpers -----------------------------------------------------------------


def rclpy_marker(sec, nanosec, frame_id, ns, marker_id, points, colors=None,
                 color=(1.0, 1.0, 1.0, 1.0), scale=(1.0, 1.0, 1.0),
                 frame_locked=False, action=Marker.ADD) -> Marker:
    m = Marker()
    m.header.stamp = Time(sec=sec, nanosec=nanosec)
    m.header.frame_id = frame_id
    m.ns = ns
    m.id = marker_id
    m.type = Marker.TRIANGLE_LIST
    m.action = action
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in scale)
    m.color = ColorRGBA(r=float(color[0]), g=float(color[1]), b=float(color[2]),
                        a=float(color[3]))  # rclpy mis-serializes int values here
    m.frame_locked = frame_locked
    m.points = [Point(x=x, y=y, z=z) for x, y, z in np.asarray(points, float).tolist()]
    if colors is not None:
        m.colors = [ColorRGBA(r=r, g=g, b=b, a=a)
                    for r, g, b, a in np.asarray(colors, np.float32).tolist()]
    return m


def make_points(n, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.normal(scale=0.3, size=(n, 3))
    cols = rng.random((n, 4), dtype=np.float32)
    return pts, cols


LENGTHS = [0, 1, 2, 3, 4, 5, 7, 8]


# -- (0) the message definition the codec assumes -------------------------------


def test_marker_field_order_matches_installed_definition():
    assert list(Marker.get_fields_and_field_types().items()) == [
        ("header", "std_msgs/Header"), ("ns", "string"), ("id", "int32"),
        ("type", "int32"), ("action", "int32"), ("pose", "geometry_msgs/Pose"),
        ("scale", "geometry_msgs/Vector3"), ("color", "std_msgs/ColorRGBA"),
        ("lifetime", "builtin_interfaces/Duration"), ("frame_locked", "boolean"),
        ("points", "sequence<geometry_msgs/Point>"),
        ("colors", "sequence<std_msgs/ColorRGBA>"), ("texture_resource", "string"),
        ("texture", "sensor_msgs/CompressedImage"),
        ("uv_coordinates", "sequence<visualization_msgs/UVCoordinate>"),
        ("text", "string"), ("mesh_resource", "string"),
        ("mesh_file", "visualization_msgs/MeshFile"),
        ("mesh_use_embedded_materials", "boolean"),
    ]
    assert (Marker.TRIANGLE_LIST, Marker.ADD, Marker.DELETE, Marker.DELETEALL, Marker.ARROW) \
        == (mc.TRIANGLE_LIST, mc.ADD, mc.DELETE, mc.DELETEALL, mc.ARROW)
    assert list(MarkerArray.get_fields_and_field_types().items()) == [
        ("markers", "sequence<visualization_msgs/Marker>")]


# -- (1) byte for byte ------------------------------------------------------------


_BYTE_CASES = [
    (n, c, lf, ln)
    for n in (0, 3, 3000) for c in (False, True) for lf in LENGTHS
    for ln in ((0, 1, 2, 3, 4, 5, 7) if n < 3000 else (0, 3))  # bound rclpy's slow side
]


@pytest.mark.parametrize("n,with_colors,len_frame,len_ns", _BYTE_CASES)
def test_bytes_match_rclpy(n, with_colors, len_frame, len_ns):
    pts, cols = make_points(n, seed=len_frame * 10 + len_ns)
    cols = cols if with_colors else None
    frame_id, ns = "f" * len_frame, "n" * len_ns
    enc = TriangleListEncoder(ns, 7, frame_id, color_rgba=(0.1, 0.2, 0.3, 0.4),
                              scale=(1.0, 1.0, 1.0))
    ours = enc.encode(123, 456789, pts, cols)
    theirs = serialize_message(rclpy_marker(123, 456789, frame_id, ns, 7, pts, cols,
                                            color=(0.1, 0.2, 0.3, 0.4)))
    assert_same_cdr(ours, theirs, Marker)
    assert enc.encode_body(123, 456789, pts, cols, base_offset=0) == ours[4:]


def test_bytes_match_rclpy_other_settings():
    pts, cols = make_points(6)
    enc = TriangleListEncoder("arm/biceps", -5, "base_link", color_rgba=(1, 0, 0.5, 1),
                              scale=(2.0, 0.5, 3.0), frame_locked=True, action=mc.DELETE)
    ours = enc.encode(-3, 2**32 - 1, pts.astype(np.float32), cols.astype(np.float64))
    theirs = serialize_message(rclpy_marker(
        -3, 2**32 - 1, "base_link", "arm/biceps", -5, pts.astype(np.float32), cols,
        color=(1, 0, 0.5, 1), scale=(2.0, 0.5, 3.0), frame_locked=True,
        action=Marker.DELETE))
    assert_same_cdr(ours, theirs, Marker)


def test_setters_recompute():
    pts, cols = make_points(9)
    enc = TriangleListEncoder("a", 1, "x")
    enc.frame_id = "world_frame"
    enc.ns = "muscles"
    enc.color_rgba = (0.25, 0.5, 0.75, 1.0)
    assert (enc.frame_id, enc.ns, enc.color_rgba) == ("world_frame", "muscles",
                                                      (0.25, 0.5, 0.75, 1.0))
    theirs = serialize_message(rclpy_marker(1, 2, "world_frame", "muscles", 1, pts,
                                            color=(0.25, 0.5, 0.75, 1.0)))
    assert_same_cdr(enc.encode(1, 2, pts), theirs, Marker)
    with pytest.raises(ValueError):
        enc.color_rgba = (0.0, 0.0, 2.0, 1.0)
    with pytest.raises(ValueError):
        enc.frame_id = "bad\x00frame"


@pytest.mark.parametrize("len_frame", LENGTHS)
@pytest.mark.parametrize("len_ns", [0, 1, 3, 4])
def test_delete_all_matches_rclpy(len_frame, len_ns):
    m = Marker()
    m.header.stamp = Time(sec=9, nanosec=10)
    m.header.frame_id = "g" * len_frame
    m.ns = "s" * len_ns
    m.action = Marker.DELETEALL
    ours = encode_delete_all(9, 10, "g" * len_frame, ns="s" * len_ns)
    assert_same_cdr(ours, serialize_message(m), Marker)


# -- (2) every field through rclpy's deserializer --------------------------------------


@pytest.mark.parametrize("n,with_colors", [(0, False), (3, True), (3000, True), (3000, False)])
def test_rclpy_deserializes_every_field(n, with_colors):
    pts, cols = make_points(n, seed=n)
    cols = cols if with_colors else None
    enc = TriangleListEncoder("muscle", 42, "upper_arm", color_rgba=(0.9, 0.1, 0.2, 0.8),
                              scale=(1.0, 1.0, 1.0), frame_locked=True)
    m = deserialize_message(enc.encode(1700000000, 999999999, pts, cols), Marker)
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1700000000, 999999999)
    assert m.header.frame_id == "upper_arm"
    assert m.ns == "muscle"
    assert (m.id, m.type, m.action) == (42, Marker.TRIANGLE_LIST, Marker.ADD)
    p, o = m.pose.position, m.pose.orientation
    assert (p.x, p.y, p.z, o.x, o.y, o.z, o.w) == (0, 0, 0, 0, 0, 0, 1)
    assert (m.scale.x, m.scale.y, m.scale.z) == (1, 1, 1)
    np.testing.assert_allclose([m.color.r, m.color.g, m.color.b, m.color.a],
                               [0.9, 0.1, 0.2, 0.8], rtol=1e-7)
    assert (m.lifetime.sec, m.lifetime.nanosec) == (0, 0)
    assert m.frame_locked is True
    got = np.array([(q.x, q.y, q.z) for q in m.points], float).reshape(-1, 3)
    np.testing.assert_allclose(got, pts, rtol=0, atol=0)
    gotc = np.array([(c.r, c.g, c.b, c.a) for c in m.colors], np.float32).reshape(-1, 4)
    if cols is None:
        assert len(m.colors) == 0
    else:
        np.testing.assert_allclose(gotc, cols, rtol=1e-7)
    assert m.texture_resource == ""
    assert m.texture.header.frame_id == "" and m.texture.format == ""
    assert (m.texture.header.stamp.sec, m.texture.header.stamp.nanosec) == (0, 0)
    assert len(m.texture.data) == 0
    assert len(m.uv_coordinates) == 0
    assert m.text == "" and m.mesh_resource == ""
    assert m.mesh_file.filename == "" and len(m.mesh_file.data) == 0
    assert m.mesh_use_embedded_materials is False


# -- (3) MarkerArray ----------------------------------------------------------------


def _array_case(frames, nss, sizes):
    enc_bytes, msgs = [], []
    for i, (f, ns, n) in enumerate(zip(frames, nss, sizes)):
        pts, cols = make_points(n, seed=100 + i)
        cols = cols if i % 2 == 0 else None
        enc = TriangleListEncoder(ns, i, f, color_rgba=(0.5, 0.5, 0.5, 1.0))
        enc_bytes.append(enc.encode(10 + i, 20 + i, pts, cols))
        msgs.append(rclpy_marker(10 + i, 20 + i, f, ns, i, pts, cols,
                                 color=(0.5, 0.5, 0.5, 1.0)))
    return enc_bytes, msgs


@pytest.mark.parametrize("frames,nss,sizes", [
    (["base"], ["a"], [3]),
    (["", "a", "ab", "abc", "abcd"], ["m1", "", "xyz", "q", "long_ns"], [0, 3, 6, 30, 3000]),
    (["odom", "odom", "map"], ["n", "nn", "nnn"], [9, 0, 12]),
    (["a" * k for k in range(8)], ["b" * (7 - k) for k in range(8)], [3 * k for k in range(8)]),
])
def test_marker_array_matches_rclpy(frames, nss, sizes):
    enc_bytes, msgs = _array_case(frames, nss, sizes)
    ours = encode_marker_array(enc_bytes)
    theirs = serialize_message(MarkerArray(markers=msgs))
    assert_same_cdr(ours, theirs, MarkerArray)
    back = deserialize_message(ours, MarkerArray)
    assert len(back.markers) == len(msgs)
    for got, want in zip(back.markers, msgs):
        assert got.header.frame_id == want.header.frame_id and got.ns == want.ns
        assert (got.id, got.header.stamp.sec) == (want.id, want.header.stamp.sec)
        np.testing.assert_array_equal(
            np.array([(p.x, p.y, p.z) for p in got.points]).reshape(-1, 3),
            np.array([(p.x, p.y, p.z) for p in want.points]).reshape(-1, 3))
        assert len(got.colors) == len(want.colors)
    # numpy reader of the array
    decoded = decode_marker_array_points(ours)
    assert len(decoded) == len(msgs)
    for (p, c), want in zip(decoded, msgs):
        np.testing.assert_array_equal(
            p, np.array([(q.x, q.y, q.z) for q in want.points]).reshape(-1, 3))
        assert c.shape == (len(want.colors), 4)


def test_marker_array_empty_and_rclpy_markers_with_everything():
    assert_same_cdr(encode_marker_array([]), serialize_message(MarkerArray()), MarkerArray)
    # Markers from rclpy with non-empty texture, uv, text, mesh (re-padded by
    # encode_marker_array, walked in full by decode_marker_array_points).
    msgs = []
    for i in range(4):
        m = rclpy_marker(i, i, "fr" * i, "n" * (i + 1), i, make_points(3 * i)[0])
        m.text = "t" * i
        m.texture_resource = "tex" * i
        m.texture = CompressedImage(format="png" if i else "", data=bytes(range(i * 3)))
        m.texture.header.frame_id = "cam" * i
        m.uv_coordinates = [UVCoordinate(u=0.5 * k, v=0.25) for k in range(i)]
        m.mesh_resource = "package://x/m.stl" if i % 2 else ""
        m.mesh_file = MeshFile(filename="f" * i, data=bytes(i))
        m.mesh_use_embedded_materials = bool(i % 2)
        msgs.append(m)
    parts = [serialize_message(m) for m in msgs]
    ours = encode_marker_array(parts)
    starts = []  # body offset (mod 8) of each marker in the array
    for i in range(len(parts)):
        end = len(encode_marker_array(parts[:i])) - 4
        starts.append((end + (-end) % 4) % 8)
    assert set(starts) == {0, 4}, "both the verbatim and the re-padding path"
    assert_same_cdr(ours, serialize_message(MarkerArray(markers=msgs)), MarkerArray,
                    zero_padding=False)
    back = deserialize_message(ours, MarkerArray)
    assert [m.text for m in back.markers] == [m.text for m in msgs]
    assert [bytes(m.mesh_file.data) for m in back.markers] == [bytes(i) for i in range(4)]
    for (p, _), m in zip(decode_marker_array_points(ours), msgs):
        assert p.shape == (len(m.points), 3)


def test_encode_body_at_offset_4_is_what_the_array_holds():
    pts, cols = make_points(6)
    enc = TriangleListEncoder("ns", 3, "frame")
    body4 = enc.encode_body(1, 2, pts, cols, base_offset=4)
    arr = encode_marker_array([enc.encode(1, 2, pts, cols)])
    assert arr == b"\x00\x01\x00\x00" + struct.pack("<I", 1) + body4
    # only the padding in front of the pose differs: 4 bytes more or less
    assert abs(len(body4) - len(enc.encode_body(1, 2, pts, cols))) == 4
    with pytest.raises(ValueError):
        enc.encode_body(1, 2, pts, cols, base_offset=2)


# -- (4) rejected input --------------------------------------------------------------


def test_rejects_bad_input():
    enc = TriangleListEncoder("ns", 0, "f")
    pts, cols = make_points(6)
    with pytest.raises(ValueError, match="multiple of 3"):
        enc.encode(0, 0, pts[:4])
    with pytest.raises(ValueError, match="colours for"):
        enc.encode(0, 0, pts, cols[:3])
    with pytest.raises(ValueError, match="shape"):
        enc.encode(0, 0, pts[:, :2])
    with pytest.raises(ValueError, match="shape"):
        enc.encode(0, 0, pts.ravel())
    with pytest.raises(ValueError, match="shape"):
        enc.encode(0, 0, pts, cols[:, :3])
    for bad in (np.nan, np.inf, -np.inf):
        p = pts.copy()
        p[4, 1] = bad
        with pytest.raises(ValueError, match="non-finite"):
            enc.encode(0, 0, p)
    if np.finfo(np.longdouble).max > 1e600:  # finite input that overflows float64
        huge = np.full((3, 3), 1e300, np.longdouble) * np.longdouble(1e300)
        with pytest.raises(ValueError, match="non-finite"), np.errstate(over="ignore"):
            enc.encode(0, 0, huge)
    for bad in (np.nan, -0.1, 1.5):
        c = cols.copy()
        c[2, 3] = bad
        with pytest.raises(ValueError, match=r"\[0, 1\]"):
            enc.encode(0, 0, pts, c)
    with pytest.raises(ValueError):
        enc.encode(2**31, 0, pts)
    with pytest.raises(ValueError):
        enc.encode(0, -1, pts)
    with pytest.raises(TypeError):
        enc.encode(0.5, 0, pts)
    with pytest.raises(ValueError):
        TriangleListEncoder("ns", 2**31, "f")
    with pytest.raises(ValueError):
        TriangleListEncoder("ns", 0, "f", color_rgba=(1, 1, 1))
    with pytest.raises(ValueError):
        TriangleListEncoder("ns", 0, "f", scale=(1, np.nan, 1))
    with pytest.raises(ValueError):
        decode_triangle_list_points(b"\x00\x00\x00\x00" + b"\x00" * 300)  # big-endian CDR
    with pytest.raises(ValueError, match="truncated"):
        decode_triangle_list_points(enc.encode(0, 0, pts)[:150])


# -- (5) numpy reader on rclpy's bytes --------------------------------------------------


@pytest.mark.parametrize("n", [0, 3, 3000])
@pytest.mark.parametrize("len_frame", [0, 1, 2, 3, 4, 5])
def test_decoder_reads_rclpy_bytes(n, len_frame):
    pts, cols = make_points(n, seed=n + len_frame)
    m = rclpy_marker(5, 6, "k" * len_frame, "ns" * len_frame, 1, pts, cols)
    m.text = "hello"  # fields after colors do not disturb the reader
    p, c = decode_triangle_list_points(serialize_message(m))
    assert p.shape == (n, 3) and p.dtype == np.float64
    assert c.shape == (n, 4) and c.dtype == np.float32
    np.testing.assert_array_equal(p, pts)
    np.testing.assert_array_equal(c, cols)


def test_decoder_reads_encoder_bytes_without_colors():
    pts, _ = make_points(30)
    p, c = decode_triangle_list_points(TriangleListEncoder("a", 1, "bb").encode(0, 0, pts))
    np.testing.assert_array_equal(p, pts)
    assert c.shape == (0, 4)


# -- property test -----------------------------------------------------------------------

_text = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
                max_size=12)
_coord = st.floats(allow_nan=False, allow_infinity=False)
_unit = st.floats(0.0, 1.0, width=32)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    frame_id=_text, ns=_text,
    marker_id=st.integers(-(2**31), 2**31 - 1),
    sec=st.integers(-(2**31), 2**31 - 1), nanosec=st.integers(0, 2**32 - 1),
    ntri=st.integers(0, 20), with_colors=st.booleans(), data=st.data(),
    color=st.tuples(_unit, _unit, _unit, _unit),
)
def test_property_matches_rclpy(frame_id, ns, marker_id, sec, nanosec, ntri, with_colors,
                                data, color):
    n = 3 * ntri
    pts = np.array(data.draw(st.lists(st.tuples(_coord, _coord, _coord),
                                      min_size=n, max_size=n)), float).reshape(n, 3)
    cols = None
    if with_colors:
        cols = np.array(data.draw(st.lists(st.tuples(_unit, _unit, _unit, _unit),
                                           min_size=n, max_size=n)),
                        np.float32).reshape(n, 4)
    enc = TriangleListEncoder(ns, marker_id, frame_id, color_rgba=color)
    ours = enc.encode(sec, nanosec, pts, cols)
    theirs = serialize_message(rclpy_marker(sec, nanosec, frame_id, ns, marker_id, pts,
                                            cols, color=color))
    assert_same_cdr(ours, theirs, Marker)
    p, c = decode_triangle_list_points(ours)
    np.testing.assert_array_equal(p, pts)
    assert c.shape == (0 if cols is None else n, 4)
    # the same marker twice in an array: offsets 4 and (4 + len) exercise both parities
    msg = deserialize_message(theirs, Marker)
    assert_same_cdr(encode_marker_array([ours, theirs, ours]),
                    serialize_message(MarkerArray(markers=[msg] * 3)),
                    MarkerArray, zero_padding=False)
    assert_same_cdr(encode_marker_array([ours, ours]),
                    serialize_message(MarkerArray(markers=[msg] * 2)), MarkerArray)


# -- benchmark smoke test (no timing assertions) -----------------------------------------


def test_benchmark_returns_positive_finite_figures():
    r = benchmark(n_points=30, repeats=2)
    for key in ("rclpy_s", "codec_s", "ratio"):
        assert math.isfinite(r[key]) and r[key] > 0


def test_indexed_encoding_equals_the_soup_encoding():
    """Gathering triangles straight into the buffer gives the bytes of the explicit soup."""
    rng = np.random.default_rng(11)
    verts = rng.normal(size=(50, 3))
    tris = rng.integers(0, 50, size=(40, 3))
    cols = rng.uniform(size=(50, 4)).astype(np.float32)
    enc = TriangleListEncoder("m", 3, "world")
    assert enc.encode(1, 2, verts, indices=tris) == enc.encode(1, 2, verts[tris].reshape(-1, 3))
    assert enc.encode(1, 2, verts, cols, indices=tris) == \
        enc.encode(1, 2, verts[tris].reshape(-1, 3), cols[tris].reshape(-1, 4))
    with pytest.raises(ValueError, match="out of range"):
        enc.encode(1, 2, verts, indices=tris + 50)
    bad = verts.copy()
    bad[tris[3, 1]] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        enc.encode(1, 2, bad, indices=tris)
