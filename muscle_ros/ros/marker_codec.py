"""CDR bytes for ``visualization_msgs/Marker`` triangle lists, built with numpy.

What it is for: the node publishes one TRIANGLE_LIST marker per muscle per
tick, tens of thousands of vertices each.  Building a ``geometry_msgs/Point``
and a ``std_msgs/ColorRGBA`` object per vertex and letting rclpy serialize
them costs far more than the deformation itself.  This module writes the
serialized message directly: the constant parts of the message are computed
once per encoder, the vertex data is copied in with one numpy assignment, and
the result is ``bytes`` that ``Publisher.publish`` accepts as an already
serialized message (rclpy takes ``bytes``, not ``bytearray``/``memoryview``).

The bytes are those rclpy's ``serialize_message`` produces for the same
content (the tests check this byte for byte), apart from alignment padding:
this module writes padding as zeros, while rclpy's serializer leaves padding
bytes uninitialised (the test suite checks every differing byte is padding).

Wire format (ROS 2 Jazzy, plain little-endian CDR, XCDR1):

* 4-byte encapsulation header ``00 01 00 00``, then the body;
* every primitive aligned to its own size (at most 8), counted from the start
  of the body;
* ``string``: uint32 length including the terminating NUL, the UTF-8 bytes,
  the NUL;
* ``T[]``: uint32 count, then the elements (no alignment at all when the
  count is 0).

Marker body (field order as in ``Marker.get_fields_and_field_types()``)::

    header.stamp.sec int32, header.stamp.nanosec uint32, header.frame_id string,
    ns string, id int32, type int32, action int32,
    pose (7 x float64: position xyz, orientation xyzw),
    scale (3 x float64), color (4 x float32), lifetime (int32, uint32),
    frame_locked bool, points (uint32 n + n x 3 x float64),
    colors (uint32 m + m x 4 x float32), texture_resource string,
    texture (header, format string, data uint8[]), uv_coordinates (uint32 k +
    k x 2 x float32), text string, mesh_resource string,
    mesh_file (filename string, data uint8[]), mesh_use_embedded_materials bool

Only the padding in front of ``pose`` depends on where the marker starts
(mod 8): everything from ``pose`` on is at the same offsets relative to the
8-aligned ``pose``.  A consequence: the ``points`` count always lands at
4 mod 8, so the float64 vertex block needs no padding of its own.  Inside a
``visualization_msgs/MarkerArray`` (uint32 count, then the markers, each
starting 4-aligned) alignment is counted from the start of the *array* body,
so the first marker starts at offset 4 and a standalone-encoded marker can be
copied verbatim only where it lands on a multiple of 8;
:func:`encode_marker_array` re-pads the others.  A marker with empty texture,
uv, text and mesh fields (all that :class:`TriangleListEncoder` writes) ends
at 1 mod 8 after its 8-aligned pose, so in an array of such markers *every*
marker starts at 4 mod 8: :meth:`TriangleListEncoder.encode_body` with
``base_offset=4`` is what the array holds.

Only numpy is imported; rclpy is not needed to encode or decode.
"""
from __future__ import annotations

import operator
import struct

import numpy as np

__all__ = [
    "ARROW",
    "TRIANGLE_LIST",
    "ADD",
    "DELETE",
    "DELETEALL",
    "ENCAPSULATION_CDR_LE",
    "TriangleListEncoder",
    "encode_delete_all",
    "encode_marker_array",
    "decode_triangle_list_points",
    "decode_marker_array_points",
    "decode_marker_array_stamps",
]

# visualization_msgs/Marker constants (same values as Marker.TRIANGLE_LIST etc.)
ARROW = 0
TRIANGLE_LIST = 11
ADD = 0
DELETE = 2
DELETEALL = 3

#: Encapsulation header of a little-endian plain-CDR message.
ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"

_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
_UINT32_MAX = 2**32 - 1

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
# pose (identity), scale, color, lifetime (0), frame_locked, 3 bytes padding.
# Starts 8-aligned, so the layout inside is fixed: 56 + 24 + 16 + 8 + 1 + 3.
_MID = struct.Struct("<7d3d4fiI?3x")
_MID_SIZE = _MID.size  # 108; the points count follows at 4 mod 8

# Everything after ``colors`` when texture, uv_coordinates, text and the mesh
# are empty.  It starts 4-aligned and holds no 8-byte field, so it is the same
# bytes wherever it lands.
_EMPTY_STRING = b"\x01\x00\x00\x00\x00\x00\x00\x00"  # len 1, NUL, 3 padding
_EMPTY_TAIL = b"".join(
    (
        _EMPTY_STRING,  # texture_resource ""
        b"\x00" * 8,  # texture.header.stamp
        _EMPTY_STRING,  # texture.header.frame_id ""
        _EMPTY_STRING,  # texture.format ""
        b"\x00" * 4,  # texture.data: count 0
        b"\x00" * 4,  # uv_coordinates: count 0
        _EMPTY_STRING,  # text ""
        _EMPTY_STRING,  # mesh_resource ""
        _EMPTY_STRING,  # mesh_file.filename ""
        b"\x00" * 4,  # mesh_file.data: count 0
        b"\x00",  # mesh_use_embedded_materials False
    )
)
assert len(_EMPTY_TAIL) == 69


def _pad4(n: int) -> int:
    return (-n) % 4


def _cdr_string(s: str) -> bytes:
    """``s`` as a CDR string (length incl. NUL, bytes, NUL), not padded."""
    if not isinstance(s, str):
        raise TypeError(f"expected str, got {type(s).__name__}")
    raw = s.encode("utf-8")
    if b"\x00" in raw:
        raise ValueError(f"string {s!r} contains a NUL character")
    return _U32.pack(len(raw) + 1) + raw + b"\x00"


def _int32(name: str, value) -> int:
    v = operator.index(value)
    if not _INT32_MIN <= v <= _INT32_MAX:
        raise ValueError(f"{name}={v} does not fit int32")
    return v


def _stamp(sec, nanosec) -> bytes:
    s = _int32("stamp_sec", sec)
    ns = operator.index(nanosec)
    if not 0 <= ns <= _UINT32_MAX:
        raise ValueError(f"stamp_nanosec={ns} does not fit uint32")
    return _STAMP.pack(s, ns)


def _head(frame_id: str, ns: str, marker_id: int, mtype: int, action: int) -> bytes:
    """Bytes from ``header.frame_id`` through ``action``, relative to offset 8.

    They start 4-aligned (just after the 8-byte stamp) and hold only 4-byte
    and 1-byte items, so they are the same wherever the marker starts.
    """
    parts = []
    for s in (frame_id, ns):
        b = _cdr_string(s)
        parts.append(b + b"\x00" * _pad4(len(b)))
    parts.append(struct.pack("<iii", marker_id, mtype, action))
    return b"".join(parts)


class _Layout:
    """Constant bytes of one marker for one start offset parity (0 or 4 mod 8)."""

    __slots__ = ("prefix", "pts_count_at", "size_fixed")

    def __init__(self, head: bytes, mid: bytes, parity: int):
        # body offsets relative to the marker start: stamp 0..8, head 8..e
        e = 8 + len(head)
        pad = (-(parity + e)) % 8  # pose must be 8-aligned in the outer body
        self.prefix = head + b"\x00" * pad + mid  # bytes [8, pts_count_at)
        self.pts_count_at = 8 + len(self.prefix)
        # stamp + prefix + points count + colors count + tail
        self.size_fixed = self.pts_count_at + 4 + 4 + len(_EMPTY_TAIL)


class TriangleListEncoder:
    """Encoder for one TRIANGLE_LIST marker (one namespace/id) published repeatedly.

    Parameters
    ----------
    ns : str
        Marker namespace.
    marker_id : int
        Marker id (int32).
    frame_id : str
        ``header.frame_id`` of the vertices.
    color_rgba : (4,) floats in [0, 1]
        ``Marker.color``; RViz uses it when no per-vertex colours are given.
    scale : (3,) floats
        ``Marker.scale``; RViz wants (1, 1, 1) for triangle lists.
    frame_locked : bool
    action : int
        ``ADD`` (0, default), ``DELETE`` (2) or ``DELETEALL`` (3).

    The pose is the identity and the lifetime 0 (forever); texture, uv
    coordinates, text and mesh fields are empty.  Everything except the stamp
    and the vertex data is precomputed; the setters recompute it.
    """

    def __init__(
        self,
        ns: str,
        marker_id: int,
        frame_id: str,
        color_rgba=(1.0, 1.0, 1.0, 1.0),
        scale=(1.0, 1.0, 1.0),
        frame_locked: bool = False,
        action: int = ADD,
    ):
        self._ns = ns
        self._marker_id = _int32("marker_id", marker_id)
        self._frame_id = frame_id
        self._color = self._check_color(color_rgba)
        self._scale = self._check_scale(scale)
        self._frame_locked = bool(frame_locked)
        self._action = _int32("action", action)
        self._type = TRIANGLE_LIST
        self._rebuild()

    # -- configuration -----------------------------------------------------

    @staticmethod
    def _check_color(rgba) -> tuple[float, float, float, float]:
        c = tuple(float(v) for v in rgba)
        if len(c) != 4:
            raise ValueError(f"color_rgba must have 4 components, got {len(c)}")
        if not all(0.0 <= v <= 1.0 for v in c):  # also rejects NaN
            raise ValueError(f"color_rgba components must be in [0, 1], got {c}")
        return c

    @staticmethod
    def _check_scale(scale) -> tuple[float, float, float]:
        s = tuple(float(v) for v in scale)
        if len(s) != 3:
            raise ValueError(f"scale must have 3 components, got {len(s)}")
        if not all(np.isfinite(s)):
            raise ValueError(f"scale must be finite, got {s}")
        return s

    def _rebuild(self) -> None:
        head = _head(self._frame_id, self._ns, self._marker_id, self._type, self._action)
        # float32 colour rounding is what rclpy does too (struct 'f' == C cast).
        mid = _MID.pack(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, *self._scale, *self._color,
                        0, 0, self._frame_locked)
        self._layouts = (_Layout(head, mid, 0), _Layout(head, mid, 4))

    @property
    def frame_id(self) -> str:
        return self._frame_id

    @frame_id.setter
    def frame_id(self, value: str) -> None:
        self._frame_id = value
        self._rebuild()

    @property
    def ns(self) -> str:
        return self._ns

    @ns.setter
    def ns(self, value: str) -> None:
        self._ns = value
        self._rebuild()

    @property
    def marker_id(self) -> int:
        return self._marker_id

    @property
    def color_rgba(self) -> tuple[float, float, float, float]:
        return self._color

    @color_rgba.setter
    def color_rgba(self, value) -> None:
        self._color = self._check_color(value)
        self._rebuild()

    @property
    def scale(self) -> tuple[float, float, float]:
        return self._scale

    @property
    def frame_locked(self) -> bool:
        return self._frame_locked

    @property
    def action(self) -> int:
        return self._action

    # -- encoding ----------------------------------------------------------

    def encode(self, stamp_sec: int, stamp_nanosec: int, points, colors=None,
               indices=None) -> bytes:
        """Serialized ``visualization_msgs/Marker`` (encapsulation header + body).

        Parameters
        ----------
        stamp_sec, stamp_nanosec : int
            ``header.stamp`` (int32 seconds, uint32 nanoseconds).
        points : array_like, shape (n, 3), float [metres]
            Triangle vertices in ``frame_id``, three per triangle; n must be a
            multiple of 3 (0 allowed) and every value finite.
        colors : array_like, shape (n, 4), float in [0, 1], or None
            Per-vertex RGBA, written as float32; None sends no colours (RViz
            then uses ``color_rgba``).
        indices : array_like, shape (k, 3), int, or None
            Triangles indexing ``points`` (and ``colors``): the triangle soup
            ``points[indices]`` is gathered straight into the message buffer,
            without an intermediate (3k, 3) copy.

        Returns
        -------
        bytes
            Ready for ``publisher.publish(data)``.

        Raises
        ------
        ValueError
            Wrong shapes, n not a multiple of 3, colour count != n, a
            non-finite point, or a colour outside [0, 1] (or NaN).
        """
        return self._encode(stamp_sec, stamp_nanosec, points, colors, 0, True, indices)

    def encode_body(self, stamp_sec: int, stamp_nanosec: int, points, colors=None,
                    base_offset: int = 0) -> bytes:
        """Marker body only (no encapsulation header), laid out to start at body
        offset ``base_offset`` of an enclosing message (a multiple of 4).

        ``encode_body(..., base_offset=0)`` is ``encode(...)[4:]``.  Use it to
        place the marker inside a hand-built outer message; for a MarkerArray
        :func:`encode_marker_array` does this for you.
        """
        if base_offset % 4:
            raise ValueError(f"base_offset must be a multiple of 4, got {base_offset}")
        return self._encode(stamp_sec, stamp_nanosec, points, colors, base_offset, False)

    def _encode(self, sec, nanosec, points, colors, base_offset, header, indices=None) -> bytes:
        pts = np.asarray(points)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points must have shape (n, 3), got {pts.shape}")
        idx = None
        if indices is not None:
            idx = np.asarray(indices)
            if idx.ndim != 2 or idx.shape[1] != 3 or not np.issubdtype(idx.dtype, np.integer):
                raise ValueError(f"indices must be (k, 3) integers, got {idx.shape} {idx.dtype}")
            if idx.size and (idx.min() < 0 or idx.max() >= len(pts)):
                raise ValueError(f"indices out of range for {len(pts)} points")
            idx = idx.reshape(-1)
        n = pts.shape[0] if idx is None else idx.shape[0]
        if n % 3:
            raise ValueError(f"a triangle list needs a multiple of 3 points, got {n}")
        if colors is None:
            m = 0
        else:
            col = np.asarray(colors)
            if col.ndim != 2 or col.shape[1] != 4:
                raise ValueError(f"colors must have shape (n, 4), got {col.shape}")
            m = col.shape[0] if idx is None else n
            if col.shape[0] != len(pts):
                raise ValueError(f"{col.shape[0]} colours for {len(pts)} points; need one "
                                 "per point")
        stamp = _stamp(sec, nanosec)

        lay = self._layouts[base_offset % 8 // 4]
        h = 4 if header else 0
        c = h + lay.pts_count_at  # points count, in the output buffer
        p = c + 4  # first vertex (already 8-aligned in the body)
        q = p + 24 * n  # colors count
        r = q + 4 + 16 * m  # tail
        buf = bytearray(h + lay.size_fixed + 24 * n + 16 * m)
        if header:
            buf[0:4] = ENCAPSULATION_CDR_LE
        buf[h:h + 8] = stamp
        buf[h + 8:c] = lay.prefix
        _U32.pack_into(buf, c, n)
        if n:
            view = np.frombuffer(buf, dtype="<f8", count=3 * n, offset=p).reshape(n, 3)
            if idx is None:
                view[...] = pts  # casts float32/int input as needed
            elif pts.dtype == np.float64:
                np.take(pts, idx, axis=0, out=view)
            else:
                view[...] = pts[idx]
            # min/max propagate NaN and see +-Inf; two passes, no temporaries.
            if not (np.isfinite(view.min()) and np.isfinite(view.max())):
                bad = np.argwhere(~np.isfinite(view))[0]
                raise ValueError(f"non-finite point coordinate at {tuple(bad)}: "
                                 f"{view[tuple(bad)]}")
        _U32.pack_into(buf, q, m)
        if m:
            cview = np.frombuffer(buf, dtype="<f4", count=4 * m, offset=q + 4).reshape(m, 4)
            if idx is None:
                cview[...] = col
            elif col.dtype == np.float32:
                np.take(col, idx, axis=0, out=cview)
            else:
                cview[...] = col[idx]
            if not (cview.min() >= 0.0 and cview.max() <= 1.0):  # False for NaN
                bad = np.argwhere(~((cview >= 0.0) & (cview <= 1.0)))[0]
                raise ValueError(f"colour component at {tuple(bad)} is "
                                 f"{cview[tuple(bad)]}, must be in [0, 1]")
        buf[r:] = _EMPTY_TAIL
        return bytes(buf)


def encode_delete_all(stamp_sec: int, stamp_nanosec: int, frame_id: str = "",
                      ns: str = "") -> bytes:
    """Serialized Marker with ``action = DELETEALL``; otherwise a default Marker
    (type ARROW, id 0, identity pose, zero scale and colour, no points)."""
    head = _head(frame_id, ns, 0, ARROW, DELETEALL)
    mid = _MID.pack(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
                    0.0, 0.0, 0.0, 0.0, 0, 0, False)
    lay = _Layout(head, mid, 0)
    return b"".join((ENCAPSULATION_CDR_LE, _stamp(stamp_sec, stamp_nanosec), lay.prefix,
                     b"\x00" * 8, _EMPTY_TAIL))


# -- reading ------------------------------------------------------------------


def _check_encapsulation(data) -> memoryview:
    mv = memoryview(data).cast("B")
    if len(mv) < 4:
        raise ValueError("too short for a CDR message")
    if bytes(mv[:2]) != ENCAPSULATION_CDR_LE[:2]:
        raise ValueError(f"not little-endian plain CDR: encapsulation {bytes(mv[:4]).hex()}")
    return mv


def _u32(mv, at: int) -> int:
    if at + 4 > len(mv):
        raise ValueError(f"truncated message: need 4 bytes at {at}, have {len(mv)}")
    return _U32.unpack_from(mv, at)[0]


# After ``colors``: the fields of the tail, as (kind, element alignment,
# element size): 's' string, 'u' fixed bytes, 'q' sequence.
_TAIL_SPEC = (
    ("s", 0, 0),  # texture_resource
    ("u", 4, 8),  # texture.header.stamp (int32 sec, uint32 nanosec)
    ("s", 0, 0),  # texture.header.frame_id
    ("s", 0, 0),  # texture.format
    ("q", 1, 1),  # texture.data uint8[]
    ("q", 4, 8),  # uv_coordinates (float32 u, v)
    ("s", 0, 0),  # text
    ("s", 0, 0),  # mesh_resource
    ("s", 0, 0),  # mesh_file.filename
    ("q", 1, 1),  # mesh_file.data uint8[]
    ("u", 1, 1),  # mesh_use_embedded_materials
)


def _walk_marker(mv, at: int, base: int, full: bool):
    """Locate the fields of the Marker whose body starts at ``mv[at]``.

    ``base`` is the index in ``mv`` of offset 0 of the body that alignment is
    counted from.  Returns ``(head_end, pose_at, pts_at, n, col_at, m, end)``:
    buffer indices just past ``action``, of the pose, of the first vertex and
    first colour, the counts, and (if ``full``) the index just past the
    marker (else None).
    """
    pos = at + 8  # stamp
    for _ in range(2):  # header.frame_id, ns
        pos += (-(pos - base)) % 4
        pos += 4 + _u32(mv, pos)
    pos += (-(pos - base)) % 4
    pos += 12  # id, type, action
    head_end = pos
    pose_at = pos + (-(pos - base)) % 8
    pos = pose_at + _MID_SIZE - 3  # points count follows frame_locked (4-aligned)
    pos += (-(pos - base)) % 4
    n = _u32(mv, pos)
    pos += 4
    if n:
        pos += (-(pos - base)) % 8
    pts_at = pos
    pos += 24 * n
    pos += (-(pos - base)) % 4
    m = _u32(mv, pos)
    col_at = pos = pos + 4
    pos += 16 * m
    if pos > len(mv):
        raise ValueError(f"truncated message: {n} points and {m} colours need "
                         f"{pos} bytes, have {len(mv)}")
    end = None
    if full:
        for kind, align, size in _TAIL_SPEC:
            if kind == "s":
                pos += (-(pos - base)) % 4
                pos += 4 + _u32(mv, pos)
            elif kind == "u":
                pos += (-(pos - base)) % align + size
            else:
                pos += (-(pos - base)) % 4
                k = _u32(mv, pos)
                pos += 4
                if k:
                    pos += (-(pos - base)) % align + k * size
        if pos > len(mv):
            raise ValueError(f"truncated message: need {pos} bytes, have {len(mv)}")
        end = pos
    return head_end, pose_at, pts_at, n, col_at, m, end


def _arrays(data, pts_at, n, col_at, m):
    points = np.frombuffer(data, dtype="<f8", count=3 * n, offset=pts_at).reshape(n, 3)
    colors = np.frombuffer(data, dtype="<f4", count=4 * m, offset=col_at).reshape(m, 4)
    return points, colors


def decode_triangle_list_points(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and colours of a serialized ``visualization_msgs/Marker``.

    Works on bytes from :class:`TriangleListEncoder` and from rclpy's
    ``serialize_message`` (any strings, any marker type).

    Returns
    -------
    points : np.ndarray, shape (n, 3), float64 [metres]
    colors : np.ndarray, shape (m, 4), float32
        Read-only views into ``data`` (``.copy()`` them to modify).
    """
    mv = _check_encapsulation(data)
    _, _, pts_at, n, col_at, m, _ = _walk_marker(mv, 4, 4, full=False)
    return _arrays(data, pts_at, n, col_at, m)


def decode_marker_array_points(data: bytes) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(points (n,3) float64, colors (m,4) float32)`` of every marker of a
    serialized ``visualization_msgs/MarkerArray``, as read-only views."""
    mv = _check_encapsulation(data)
    count = _u32(mv, 4)
    pos = 8
    out = []
    for _ in range(count):
        pos += (-(pos - 4)) % 4
        _, _, pts_at, n, col_at, m, pos = _walk_marker(mv, pos, 4, full=True)
        out.append(_arrays(data, pts_at, n, col_at, m))
    return out


def header_stamp(data: bytes) -> tuple[int, int]:
    """``header.stamp`` (sec, nanosec) of a serialized message that begins with a
    ``std_msgs/Header`` (a Marker, a DiagnosticArray), read from its first 8 bytes
    after the encapsulation header."""
    return _STAMP.unpack_from(data, 4)


def decode_marker_array_stamps(data: bytes) -> list[tuple[int, int]]:
    """``header.stamp`` (sec, nanosec) of every marker of a serialized
    ``visualization_msgs/MarkerArray``, without reading the vertex data."""
    mv = _check_encapsulation(data)
    count = _u32(mv, 4)
    pos = 8
    out = []
    for _ in range(count):
        pos += (-(pos - 4)) % 4
        if pos + 8 > len(mv):
            raise ValueError(f"truncated message: need {pos + 8} bytes, have {len(mv)}")
        out.append(_STAMP.unpack_from(mv, pos))
        pos = _walk_marker(mv, pos, 4, full=True)[-1]
    return out


def encode_marker_array(markers) -> bytes:
    """Serialized ``visualization_msgs/MarkerArray`` from serialized Markers.

    Parameters
    ----------
    markers : iterable of bytes
        Complete serialized ``visualization_msgs/Marker`` messages
        (encapsulation header included), e.g. from
        :meth:`TriangleListEncoder.encode`, :func:`encode_delete_all` or
        rclpy's ``serialize_message``.

    Each marker is placed at the next 4-aligned offset of the array body.
    Where that offset is a multiple of 8 the marker's body is copied verbatim;
    elsewhere (always for the first marker, at offset 4, and for every marker
    that follows one with empty texture/uv/text/mesh fields) the padding in
    front of ``pose`` changes by 4 bytes, so the part before the pose is
    re-padded and the rest (pose onwards, including the vertex block) copied
    as is.  Padding bytes are copied from the input as they are (rclpy's
    serializer leaves them uninitialised; this module writes zeros).  The
    result is assembled with one ``b"".join`` (one copy of the vertex data).
    """
    parts = [ENCAPSULATION_CDR_LE, None]
    pos = 4  # body offset of the first marker (after the uint32 count)
    count = 0
    for data in markers:
        mv = _check_encapsulation(data)
        count += 1
        pad = _pad4(pos)
        if pad:
            parts.append(b"\x00" * pad)
            pos += pad
        body = mv[4:]
        if pos % 8 == 0:
            parts.append(body)
            pos += len(body)
            continue
        # Re-pad in front of the (8-aligned) pose; the head before it and
        # everything from the pose on are position independent.
        head_end, pose_at, *_ = _walk_marker(mv, 4, 4, full=False)
        head = body[:head_end - 4]
        pad = (-(pos + len(head))) % 8
        rest = body[pose_at - 4:]
        parts += (head, b"\x00" * pad, rest)
        pos += len(head) + pad + len(rest)
    parts[1] = _U32.pack(count)
    return b"".join(parts)

