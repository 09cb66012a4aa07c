"""Rotation conventions and batched conversions.

Conventions
-----------
- Rotation matrices ``R`` of shape ``(..., 3, 3)`` act on column vectors: ``v' = R @ v``.
- Right-handed frames; the world is Y up, metres.
- Euler angles are in degrees, as BVH writes them. An order string such as ``"ZYX"`` lists the
  channels as they appear in the BVH ``CHANNELS`` line, and means *intrinsic* rotations applied in
  that order: ``R = Rz @ Ry @ Rx``. (scipy's upper-case sequences are intrinsic, so this is
  ``Rotation.from_euler("ZYX", ...)``.)
- Euler angle tracks are unwrapped over time when written, so a channel never jumps by 360°.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["euler_to_matrix", "matrix_to_euler", "rotation_y", "rotation_x", "unwrap_degrees"]


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles (degrees) to rotation matrices.

    Parameters
    ----------
    angles : (..., 3) float
        Angles in degrees, in the order of ``order``.
    order : str
        Three letters of ``XYZ``, e.g. ``"ZYX"``.

    Returns
    -------
    R : (..., 3, 3) float
    """
    angles = np.asarray(angles, dtype=float)
    shape = angles.shape[:-1]
    mats = Rotation.from_euler(order.upper(), angles.reshape(-1, 3), degrees=True).as_matrix()
    return mats.reshape(*shape, 3, 3)


def matrix_to_euler(R: np.ndarray, order: str, *, unwrap_axis: int | None = 0) -> np.ndarray:
    """Rotation matrices to intrinsic Euler angles (degrees), unwrapped along ``unwrap_axis``.

    Parameters
    ----------
    R : (..., 3, 3) float
    order : str
    unwrap_axis : int or None
        Axis of ``R``'s leading dimensions along which to remove 360° jumps (time), or None.

    Returns
    -------
    angles : (..., 3) float, degrees
    """
    R = np.asarray(R, dtype=float)
    shape = R.shape[:-2]
    with warnings.catch_warnings():
        # At gimbal lock scipy sets the third angle to 0 and folds it into the first: the angles still
        # give back the same matrix, which is all a BVH needs.
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        ang = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_euler(order.upper(), degrees=True)
    ang = ang.reshape(*shape, 3)
    if unwrap_axis is not None and ang.ndim > 1 and shape[unwrap_axis] > 1:
        ang = unwrap_degrees(ang, axis=unwrap_axis)
    return ang


def unwrap_degrees(angles: np.ndarray, axis: int = 0) -> np.ndarray:
    """Remove jumps of 360° along ``axis`` (degrees in, degrees out)."""
    return np.rad2deg(np.unwrap(np.deg2rad(angles), axis=axis))


def rotation_y(angle: float | np.ndarray) -> np.ndarray:
    """Rotation(s) about +Y by ``angle`` radians; shape ``(..., 3, 3)``."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rotation_x(angle: float | np.ndarray) -> np.ndarray:
    """Rotation(s) about +X by ``angle`` radians; shape ``(..., 3, 3)``."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)
