"""Geometry of the collision volumes: how far points lie inside the tapered cylinders."""

from __future__ import annotations

import numpy as np

__all__ = ["depth_inside_cylinder"]


def depth_inside_cylinder(X: np.ndarray, a: np.ndarray, b: np.ndarray, r1: float, r2: float) -> np.ndarray:
    """How deep each point of ``X`` (N, 3) lies inside the tapered cylinder a → b (radii r1 at a, r2
    at b; metres): the distance to its surface for points inside, 0 for points outside.

    The cylinder is the set of points whose projection on the axis falls between a and b, within the
    linearly interpolated radius of the axis (flat caps). The depth is the smaller of the distance to
    the side (radius − distance from the axis) and to the nearer cap.
    """
    X, a, b = np.asarray(X, float), np.asarray(a, float), np.asarray(b, float)
    d = b - a
    L = float(np.linalg.norm(d))
    if not L > 0:
        return np.zeros(len(X))
    u = d / L
    rel = X - a
    s = rel @ u
    radial = np.linalg.norm(rel - s[:, None] * u, axis=1)
    r = r1 + (r2 - r1) * np.clip(s / L, 0.0, 1.0)
    side = r - radial
    cap = np.minimum(s, L - s)
    return np.where((side > 0) & (cap > 0), np.minimum(side, cap), 0.0)
