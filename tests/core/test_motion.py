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



def test_scaled_motion_is_the_same_motion_by_a_larger_figure():
    """Every length times the factor (offsets, the root's path, animated translations), the rotations
    kept: the joints' positions are the original's times the factor, given or computed."""
    skel = Skeleton(("root", "a", "b"), np.array([-1, 0, 1]), np.array([[0, 0, 0], [0, 1, 0], [0.2, 1, 0]]), np.zeros(3, bool))
    rot = np.broadcast_to(np.eye(3), (2, 3, 3, 3)).copy()
    rot[1, 1] = euler_to_matrix(np.array([10.0, 20.0, 90.0]), "XYZ")
    jt = np.zeros((2, 3, 3))
    jt[:, 2] = [0.1, 0.9, 0.3]
    m = Motion(30.0, skel, np.array([[0, 0.9, 0], [1, 0.8, 0.5]]), rot, jt)
    big = m.scaled(1.3)
    np.testing.assert_allclose(big.joint_positions(), 1.3 * m.joint_positions(), atol=1e-12)
    np.testing.assert_array_equal(big.rotations, m.rotations)
    assert big.fps == m.fps and m.skeleton.offsets[1, 1] == 1  # the original is untouched
    given = Motion(30.0, skel, m.root_translation, rot, jt).with_positions(m.joint_positions().copy())
    np.testing.assert_allclose(given.scaled(0.5).known_positions(), 0.5 * m.joint_positions(), atol=1e-12)
