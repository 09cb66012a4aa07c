"""celproxy.core.motion and core.skeleton: forward kinematics, the skeleton's checks."""

from __future__ import annotations

import numpy as np
import pytest

from celproxy.core.motion import Motion
from celproxy.core.rotations import euler_to_matrix
from celproxy.core.skeleton import Skeleton


def test_forward_kinematics_small_chain():
    skel = Skeleton(("root", "a", "b"), np.array([-1, 0, 1]), np.array([[0, 0, 0], [0, 1, 0], [0, 1, 0]]), np.zeros(3, bool))
    rot = np.broadcast_to(np.eye(3), (2, 3, 3, 3)).copy()
    rot[1, 1] = euler_to_matrix(np.array([0, 0, 90.0]), "XYZ")  # joint a turns 90° about Z in frame 1
    m = Motion(30.0, skel, np.array([[0, 0, 0], [1, 0, 0.0]]), rot)
    pos = m.joint_positions()
    np.testing.assert_allclose(pos[0], [[0, 0, 0], [0, 1, 0], [0, 2, 0]], atol=1e-12)
    np.testing.assert_allclose(pos[1], [[1, 0, 0], [1, 1, 0], [0, 1, 0]], atol=1e-12)
    assert m.duration == pytest.approx(2 / 30)
    assert m.slice(1).n_frames == 1


def test_skeleton_rejects_bad_parents():
    with pytest.raises(ValueError, match="parent must come before it"):
        Skeleton(("r", "a"), np.array([-1, 1]), np.zeros((2, 3)), np.zeros(2, bool))

