"""The character-relative view: which way a pose faces, azimuths relative to it, and angle wraps.

celproxy's views are (azimuth, elevation) in degrees: azimuth about +Y, 0 looking at the character's
front when it faces +Z, 90 at its left side; elevation looks down (see
:func:`celproxy.core.camera.view_rotation`). A view *relative to the character* is the world azimuth
minus the pose's heading (:func:`facing_yaw`); the commands take and print relative views, the numeric
code works in the prior's world.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError

__all__ = ["wrap_degrees", "wrap_radians", "facing_track", "facing_yaw", "world_azimuth", "relative_azimuth"]


def wrap_degrees(angle):
    """Degrees wrapped to [−180, 180); a float for a scalar, an array for an array; NaN stays NaN.

    >>> wrap_degrees(190.0), wrap_degrees(-180.0), wrap_degrees(540.0)
    (-170.0, -180.0, -180.0)
    """
    a = (np.asarray(angle, dtype=float) + 180.0) % 360.0 - 180.0
    return float(a) if a.ndim == 0 else a


def wrap_radians(angle: np.ndarray) -> np.ndarray:
    """Radians wrapped to (−π, π]; NaN stays NaN.

    >>> float(wrap_radians(np.array(3 * np.pi)))
    3.141592653589793
    """
    w = np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)
    return np.where(w <= -np.pi, w + 2.0 * np.pi, w)  # np.mod may round up to 2π


def facing_track(markers: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """Heading per frame, degrees about +Y, 0 when facing +Z: the horizontal normal of the hips' line
    (left − right) × up, else of the shoulders' where the hips do not tell.

    markers : (N, M, 3) float, metres → (N,) float; NaN where neither pair tells.

    >>> X = np.array([[[0.0, 1.0, -0.1], [0.0, 1.0, 0.1]]])  # the left hip at −z: facing +x
    >>> facing_track(X, ("l_hip", "r_hip")).tolist()
    [90.0]
    """
    idx = {n: i for i, n in enumerate(names)}
    out = np.full(np.shape(markers)[0], np.nan)
    for a, b in (("l_shoulder", "r_shoulder"), ("l_hip", "r_hip")):  # hips last: where they tell, they win
        if a in idx and b in idx:
            across = np.asarray(markers[:, idx[a]] - markers[:, idx[b]], dtype=float)
            fx, fz = -across[:, 2], across[:, 0]  # across × +Y
            ok = np.hypot(fx, fz) > 1e-6
            out[ok] = np.degrees(np.arctan2(fx[ok], fz[ok]))
    return out


def facing_yaw(markers: np.ndarray, names: Sequence[str]) -> float:
    """Heading of one pose (:func:`facing_track`), degrees.

    markers : (M, 3) float, metres; names : the columns' marker names (both hips or both shoulders).

    Raises
    ------
    InputError
        Neither the hips nor the shoulders tell which way the pose faces.
    """
    yaw = facing_track(np.asarray(markers, dtype=float)[None], names)[0]
    if not np.isfinite(yaw):
        raise InputError("cannot tell which way the character faces: need both hips or both shoulders",
                         field="markers")
    return float(yaw)


def world_azimuth(relative: float, facing: float) -> float:
    """The world azimuth of a view ``relative`` degrees around a character heading ``facing``.

    >>> world_azimuth(90.0, 120.0)
    -150.0
    """
    return wrap_degrees(relative + facing)


def relative_azimuth(world: float, facing: float) -> float:
    """A world azimuth relative to a character heading ``facing`` (the inverse of :func:`world_azimuth`)."""
    return wrap_degrees(world - facing)
