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

__all__ = ["inv3", "nearest_rotation", "euler_to_matrix", "matrix_to_euler", "rotation_y", "rotation_x", "unwrap_degrees"]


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


def inv3(A: np.ndarray) -> np.ndarray:
    """Inverses of 3 × 3 matrices A (..., 3, 3) by the adjugate over the determinant, elementwise over
    the stack (numpy's batched ``inv`` calls LAPACK once per matrix: ×50 slower for 3 × 3 blocks)."""
    a, b, c = A[..., 0, 0], A[..., 0, 1], A[..., 0, 2]
    d, e, f = A[..., 1, 0], A[..., 1, 1], A[..., 1, 2]
    g, h, i = A[..., 2, 0], A[..., 2, 1], A[..., 2, 2]
    co = np.stack([e * i - f * h, c * h - b * i, b * f - c * e,
                   f * g - d * i, a * i - c * g, c * d - a * f,
                   d * h - e * g, b * g - a * h, a * e - b * d], axis=-1).reshape(A.shape)
    det = a * co[..., 0, 0] + b * co[..., 1, 0] + c * co[..., 2, 0]
    return co / det[..., None, None]


def nearest_rotation(M: np.ndarray) -> np.ndarray:
    """The rotation nearest each M (..., 3, 3) (Frobenius): its orthogonal polar factor, by the scaled
    Newton iteration X ← (γX + X⁻ᵀ/γ)/2 (Higham), elementwise over the stack with :func:`inv3`. Where
    det M ≤ 0 (a reflection or a rank-deficient M) the SVD's rotation U diag(1, 1, ±1) Vᵀ instead.
    numpy's batched SVD calls LAPACK once per matrix: ×6 slower on stacks of 3 × 3 (measured)."""
    M = np.asarray(M, float)
    X = M.copy()
    det = (M[..., 0, 0] * (M[..., 1, 1] * M[..., 2, 2] - M[..., 1, 2] * M[..., 2, 1])
           - M[..., 0, 1] * (M[..., 1, 0] * M[..., 2, 2] - M[..., 1, 2] * M[..., 2, 0])
           + M[..., 0, 2] * (M[..., 1, 0] * M[..., 2, 1] - M[..., 1, 1] * M[..., 2, 0]))
    good = det > 1e-12 * np.maximum(np.abs(M).max(axis=(-1, -2)), 1e-300) ** 3
    X[~good] = np.eye(3)
    for _ in range(30):
        Xi = np.swapaxes(inv3(X), -1, -2)
        g = np.sqrt(np.linalg.norm(Xi, axis=(-1, -2)) / np.linalg.norm(X, axis=(-1, -2)))[..., None, None]
        Xn = 0.5 * (g * X + Xi / g)
        done = np.abs(Xn - X).max() < 1e-10  # quadratic: the next step would be below 1e-15
        X = Xn
        if done:
            break
    if not good.all():
        U, _, Vt = np.linalg.svd(M[~good])
        d = np.sign(np.linalg.det(U @ Vt))
        U[..., :, 2] *= d[..., None]
        X[~good] = U @ Vt
    return X
