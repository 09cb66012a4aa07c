"""Level 3's closed form, :func:`celproxy.proxies.skeleton.solve_skeleton_markers` (paper §3.4.3), on arrays."""

from __future__ import annotations

import numpy as np

from celproxy.core.camera import view_rotation
from celproxy.proxies.skeleton import bone_lengths, pca_subspace, solve_skeleton_markers

NAMES = ("pelvis", "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle")


def _walk(F=20):
    s = np.linspace(0, 2 * np.pi, F)
    X = np.zeros((F, len(NAMES), 3))
    X[:, 0] = [0.0, 1.0, 0.0]
    for side, k in (("l", 1), ("r", 4)):
        x = 0.1 if side == "l" else -0.1
        phase = 0.0 if side == "l" else np.pi
        X[:, k] = [x, 1.0, 0.0]
        X[:, k + 1] = np.stack([np.full(F, x), 1.0 - 0.45 * np.cos(0.3 * np.sin(s + phase)),
                                0.45 * np.sin(0.3 * np.sin(s + phase))], -1)
        X[:, k + 2] = X[:, k + 1] + np.stack([np.zeros(F), -0.43 * np.ones(F), 0.1 * np.sin(s + phase)], -1)
    return X


def test_exact_input_and_prior_give_the_prior_back():
    """x^m the prior's own orthographic projection, the full space: the solve returns the prior, within
    1 cm (the bone-length rows are linearised)."""
    X = _walk()
    view = (90.0, 10.0)
    xm = (X - X[:, :1]) @ view_rotation(*view)[:2].T
    sub = pca_subspace([X], 0, None)
    out = solve_skeleton_markers(xm, X, view, NAMES, bone_lengths(X, NAMES), sub)
    np.testing.assert_allclose(out - out[:, :1], X - X[:, :1], atol=1e-2)


def test_bone_lengths_pull_a_stretched_input_back():
    """The drawing's shins 30 % longer in the image than the prior's: the solved shins stay near the
    prior's length (the bone rows), closer to it than the input's stretch."""
    X = _walk()
    view = (90.0, 0.0)
    R2 = view_rotation(*view)[:2]
    stretched = X.copy()
    for knee, ankle in ((2, 3), (5, 6)):
        stretched[:, ankle] = X[:, knee] + 1.3 * (X[:, ankle] - X[:, knee])
    xm = (stretched - stretched[:, :1]) @ R2.T
    sub = pca_subspace([X], 0, None)
    out = solve_skeleton_markers(xm, X, view, NAMES, bone_lengths(X, NAMES), sub)
    shin = np.linalg.norm(out[:, 3] - out[:, 2], axis=-1)
    prior_shin = np.linalg.norm(X[:, 3] - X[:, 2], axis=-1)
    assert np.abs(shin / prior_shin - 1).max() < 0.15  # the input says 1.3
