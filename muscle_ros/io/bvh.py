"""BVH motion-capture clips: the hierarchy, the motion table, segment rotations.

The hierarchy (joint names, parents, offsets, channel lists) is read by bvhio
(https://github.com/Wasserwecken/bvhio, MIT). The motion table is read here, in
float64, from the lines after ``Frame Time:``, for three reasons: bvhio turns every
frame into single-precision (PyGLM) quaternions at once, which costs about 1e-7 rad
before any use; it accepts ``nan``/``inf`` and rows with too few numbers without a
word; and its line reader loops forever when the file ends before the announced
frames. So this module checks, before bvhio sees the file, that the ``MOTION``,
``Frames:`` and ``Frame Time:`` lines are there (bvhio's hierarchy parser then stops
at ``MOTION`` at the latest), and reads and checks every frame itself.

BVH conventions (Biovision): a joint's frame is its parent's frame translated by
its ``OFFSET`` and rotated by its rotation channels, applied in the order listed,
each about the joint's (moving) axis: channels ``Zrotation Xrotation Yrotation``
with values (z, x, y) degrees give ``R = Rz(z) @ Rx(x) @ Ry(y)`` (parent <- child,
column vectors). With every channel zero (the rest pose) every joint frame is
parallel to the BVH world frame. Rotation channels a joint does not list are zero.

Every problem raises :class:`BvhError` naming the file and the line (and the
frame, joint and channel for a bad number).
"""
from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

__all__ = ["BvhError", "BvhClip", "read_bvh", "ROTATION_CHANNELS", "POSITION_CHANNELS"]

ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
_AXIS = {"X": 0, "Y": 1, "Z": 2}


class BvhError(ValueError):
    """A BVH file that cannot be used: ``str(err)`` is ``file:line: what``."""

    def __init__(self, detail: str, source: str | None = None, line: int | None = None):
        self.detail, self.source, self.line = detail, source, line
        where = source or "BVH"
        if line:
            where += f":{line}"
        super().__init__(f"{where}: {detail}")


@dataclass
class BvhClip:
    """A BVH clip, rotations as given (degrees), in float64.

    Attributes (N joints in file order, F frames, C channels in all)
    ----------
    source : str                    the file it came from
    names : list[str] (N,)
    parents : (N,) int              index of the parent joint, -1 for the root
    offsets : (N, 3) float          OFFSET of each joint in its parent's frame (BVH units)
    channels : list[list[str]] (N,) channel names of each joint, in file order
    columns : (N,) int              first column of each joint's channels in ``motion``
    frame_time : float              s per frame
    motion : (F, C) float           every frame's channel values (degrees, BVH units)
    motion_line : int               file line of the first frame
    """

    source: str
    names: list
    parents: np.ndarray
    offsets: np.ndarray
    channels: list
    columns: np.ndarray
    frame_time: float
    motion: np.ndarray
    motion_line: int
    index: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self.index = {n: i for i, n in enumerate(self.names)}

    @property
    def n_frames(self) -> int:
        return self.motion.shape[0]

    @property
    def times(self) -> np.ndarray:
        """(F,) s: frame k at ``k * frame_time``."""
        return np.arange(self.n_frames) * self.frame_time

    def children(self, joint: int) -> list[int]:
        return [i for i, p in enumerate(self.parents) if p == joint]

    def local_rotations(self, joint: int) -> np.ndarray:
        """(F, 3, 3): the joint's frame in its parent's frame, every frame."""
        out = np.broadcast_to(np.eye(3), (self.n_frames, 3, 3)).copy()
        start = self.columns[joint]
        for k, ch in enumerate(self.channels[joint]):
            if ch in ROTATION_CHANNELS:
                out = out @ axis_rotations(_AXIS[ch[0]], np.radians(self.motion[:, start + k]))
        return out

    def path(self, reference: int, joint: int) -> list[int]:
        """Joints from ``reference`` (excluded) down to ``joint`` (included); raises
        ValueError when ``reference`` is not an ancestor of ``joint``."""
        chain, j = [], joint
        while j != reference:
            if j < 0:
                raise ValueError(f"'{self.names[reference]}' is not an ancestor of "
                                 f"'{self.names[joint]}'")
            chain.append(j)
            j = int(self.parents[j])
        return chain[::-1]

    def relative_rotations(self, joint: int, reference: int) -> np.ndarray:
        """(F, 3, 3): the frame of ``joint`` in the frame of its ancestor ``reference``,
        every frame (the product of the local rotations on the path between them)."""
        out = np.broadcast_to(np.eye(3), (self.n_frames, 3, 3)).copy()
        for j in self.path(reference, joint):
            out = out @ self.local_rotations(j)
        return out

    def rotation_channels(self, joint: int) -> list[str]:
        return [c for c in self.channels[joint] if c in ROTATION_CHANNELS]


def axis_rotations(axis: int, angles: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations about coordinate axis ``axis`` (0 x, 1 y, 2 z) by ``angles``
    (F,) rad."""
    c, s = np.cos(angles), np.sin(angles)
    out = np.zeros(angles.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def _motion_header(lines: list[str], source: str) -> tuple[int, int, float]:
    """(index of the first frame line, frame count, frame time) from the MOTION part."""
    start = next((i for i, ln in enumerate(lines) if ln.strip() == "MOTION"), None)
    if start is None:
        raise BvhError("no 'MOTION' line: the file ends inside the hierarchy or is not a BVH "
                       "clip", source)
    rest = [(i, ln.split()) for i, ln in enumerate(lines[start + 1:], start + 1) if ln.strip()]
    if not rest or rest[0][1][:1] != ["Frames:"] or len(rest[0][1]) != 2:
        raise BvhError("expected 'Frames: N' after 'MOTION'", source,
                       (rest[0][0] + 1) if rest else start + 1)
    i, tokens = rest[0]
    try:
        frames = int(tokens[1])
    except ValueError:
        raise BvhError(f"'Frames: {tokens[1]}': expected a whole number", source, i + 1) from None
    if frames < 1:
        raise BvhError(f"'Frames: {frames}': a clip needs at least one frame", source, i + 1)
    if len(rest) < 2 or rest[1][1][:2] != ["Frame", "Time:"] or len(rest[1][1]) != 3:
        raise BvhError("expected 'Frame Time: T' after 'Frames:'", source,
                       (rest[1][0] + 1) if len(rest) > 1 else i + 1)
    j, tokens = rest[1]
    try:
        frame_time = float(tokens[2])
    except ValueError:
        frame_time = math.nan
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise BvhError(f"'Frame Time: {tokens[2]}': expected a positive number of seconds",
                       source, j + 1)
    return j + 1, frames, frame_time


def _read_hierarchy(path: str, source: str, lines: list[str]):
    """bvhio's hierarchy: (names, parents, offsets, channels)."""
    try:
        with warnings.catch_warnings():       # bvhio's own 'import glm' is deprecated by PyGLM
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            import bvhio
    except ImportError:
        raise BvhError("reading BVH needs the pip package bvhio: pip install bvhio==1.5.4 "
                       "(rosdep has no key for it)", source) from None
    try:
        root = bvhio.readAsBvh(path, loadKeyFrames=False).Root
    except SyntaxError as exc:
        # bvhio raises SyntaxError(message, (file, line, column, text)); its line count
        # restarts inside nested joints, so find the line by its text
        info = exc.args[1] if len(exc.args) > 1 and isinstance(exc.args[1], tuple) else ()
        line = info[1] if len(info) > 1 and isinstance(info[1], int) else None
        if len(info) > 3 and isinstance(info[3], str):
            hits = [i + 1 for i, ln in enumerate(lines) if ln == info[3].rstrip("\r\n")]
            if hits:
                line = next((h for h in hits if line is None or h >= line), hits[0])
        raise BvhError(f"hierarchy: {exc.args[0] if exc.args else exc}", source, line) from None
    except (IndexError, ValueError) as exc:
        raise BvhError(f"hierarchy: cannot be read ({exc})", source) from None
    names, parents, offsets, channels = [], [], [], []

    def walk(joint, parent):
        me = len(names)
        names.append(joint.Name)
        parents.append(parent)
        offsets.append([float(joint.Offset.x), float(joint.Offset.y), float(joint.Offset.z)])
        channels.append(list(joint.Channels))
        for child in joint.Children:
            walk(child, me)

    walk(root, -1)
    return names, np.array(parents, dtype=np.intp), np.array(offsets, dtype=np.float64), \
        channels


def read_bvh(path: str | os.PathLike) -> BvhClip:
    """Read a BVH file; raises :class:`BvhError` (or FileNotFoundError)."""
    path = os.fspath(path)
    source = path
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except IsADirectoryError:
        raise BvhError("is a directory, not a BVH file", source) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BvhError(f"not UTF-8 text (byte {exc.start}: {exc.reason})", source) from None
    lines = text.splitlines()
    if not lines or lines[0].split() != ["HIERARCHY"]:
        first = next((i for i, ln in enumerate(lines) if ln.strip()), None)
        if first is None or lines[first].split() != ["HIERARCHY"]:
            raise BvhError("expected 'HIERARCHY' on the first line", source,
                           None if first is None else first + 1)
    first_frame, n_frames, frame_time = _motion_header(lines, source)
    names, parents, offsets, channels = _read_hierarchy(path, source, lines)

    known = ROTATION_CHANNELS + POSITION_CHANNELS
    for n, chs in zip(names, channels):
        for c in chs:
            if c not in known:
                raise BvhError(f"joint '{n}': unknown channel '{c}' (expected "
                               f"{', '.join(known)})", source)
        if len(set(chs)) != len(chs):
            raise BvhError(f"joint '{n}': a channel is listed twice in {chs}", source)
    widths = np.array([len(c) for c in channels], dtype=np.intp)
    columns = np.concatenate([[0], np.cumsum(widths)[:-1]]).astype(np.intp)
    n_cols = int(widths.sum())
    owner = np.repeat(np.arange(len(names)), widths)

    rows = [(i, ln) for i, ln in enumerate(lines[first_frame:], first_frame) if ln.strip()]
    if len(rows) < n_frames:
        raise BvhError(f"truncated: 'Frames: {n_frames}' announced, {len(rows)} frame line(s) "
                       "found", source, len(lines))
    if len(rows) > n_frames:
        raise BvhError(f"'Frames: {n_frames}' announced but the file has {len(rows)} frame "
                       f"lines (the first extra one here)", source, rows[n_frames][0] + 1)
    motion = np.empty((n_frames, n_cols))
    for k, (i, ln) in enumerate(rows):
        tokens = ln.split()
        if len(tokens) != n_cols:
            raise BvhError(f"frame {k}: {len(tokens)} numbers, the hierarchy's channels need "
                           f"{n_cols} (missing or extra channel values)", source, i + 1)
        try:
            motion[k] = np.array(tokens, dtype=np.float64)
        except ValueError:
            c = next(c for c, t in enumerate(tokens) if not _is_number(t))
            raise BvhError(f"frame {k}: {_which(c, owner, columns, names, channels)}: "
                           f"'{tokens[c]}' is not a number", source, i + 1) from None
        bad = np.flatnonzero(~np.isfinite(motion[k]))
        if len(bad):
            c = int(bad[0])
            raise BvhError(f"frame {k}: {_which(c, owner, columns, names, channels)}: "
                           f"'{tokens[c]}' is not a finite number", source, i + 1)
    return BvhClip(source, names, parents, offsets, channels, columns, frame_time, motion,
                   first_frame + 1)


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _which(column: int, owner, columns, names, channels) -> str:
    j = int(owner[column])
    return f"joint '{names[j]}' channel {channels[j][column - columns[j]]} (column {column + 1})"
