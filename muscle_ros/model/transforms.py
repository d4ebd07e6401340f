"""Rigid transforms as arrays: URDF roll-pitch-yaw, axis-angle, 4x4 homogeneous matrices."""
from __future__ import annotations

import numpy as np


def rpy_matrix(rpy) -> np.ndarray:
    """Rotation of URDF fixed-axis roll-pitch-yaw: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

    rpy : (..., 3) float, radians.  Returns (..., 3, 3).
    """
    rpy = np.asarray(rpy, dtype=np.float64)
    cr, cp, cy = np.cos(rpy[..., 0]), np.cos(rpy[..., 1]), np.cos(rpy[..., 2])
    sr, sp, sy = np.sin(rpy[..., 0]), np.sin(rpy[..., 1]), np.sin(rpy[..., 2])
    out = np.empty(rpy.shape[:-1] + (3, 3))
    out[..., 0, 0] = cy * cp
    out[..., 0, 1] = cy * sp * sr - sy * cr
    out[..., 0, 2] = cy * sp * cr + sy * sr
    out[..., 1, 0] = sy * cp
    out[..., 1, 1] = sy * sp * sr + cy * cr
    out[..., 1, 2] = sy * sp * cr - cy * sr
    out[..., 2, 0] = -sp
    out[..., 2, 1] = cp * sr
    out[..., 2, 2] = cp * cr
    return out


def axis_angle_matrix(axis, angle) -> np.ndarray:
    """Rodrigues rotation about unit ``axis`` (..., 3) by ``angle`` (...) radians -> (..., 3, 3)."""
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(angle)[..., None, None], np.sin(angle)[..., None, None]
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    k = np.zeros(axis.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2] = -z, y
    k[..., 1, 0], k[..., 1, 2] = z, -x
    k[..., 2, 0], k[..., 2, 1] = -y, x
    outer = axis[..., :, None] * axis[..., None, :]
    return c * np.eye(3) + s * k + (1.0 - c) * outer


def homogeneous(rotation, translation) -> np.ndarray:
    """(..., 3, 3) rotation and (..., 3) translation -> (..., 4, 4) transform."""
    rotation = np.asarray(rotation, dtype=np.float64)
    out = np.zeros(rotation.shape[:-2] + (4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


def invert(transform) -> np.ndarray:
    """Inverse of rigid (..., 4, 4) transforms."""
    transform = np.asarray(transform, dtype=np.float64)
    rt = np.swapaxes(transform[..., :3, :3], -1, -2)
    return homogeneous(rt, -np.einsum("...ij,...j->...i", rt, transform[..., :3, 3]))


def apply(transform, points) -> np.ndarray:
    """Apply (4, 4) or (n, 4, 4) transforms to (n, 3) points -> (n, 3)."""
    transform = np.asarray(transform, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    if transform.ndim == 2:
        return points @ transform[:3, :3].T + transform[:3, 3]
    return np.einsum("nij,nj->ni", transform[:, :3, :3], points) + transform[:, :3, 3]
