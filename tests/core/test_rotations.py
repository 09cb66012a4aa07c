"""celproxy.core.rotations: Euler angles in every order."""

from __future__ import annotations

import numpy as np

from celproxy.core.rotations import euler_to_matrix, matrix_to_euler


def test_euler_round_trip_any_order():
    rng = np.random.default_rng(4)
    ang = rng.uniform(-80, 80, size=(50, 3))
    for order in ("ZYX", "XYZ", "YXZ", "ZXY"):
        R = euler_to_matrix(ang, order)
        np.testing.assert_allclose(euler_to_matrix(matrix_to_euler(R, order, unwrap_axis=None), order), R, atol=1e-12)

