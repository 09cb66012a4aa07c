"""Level 1, :func:`celproxy.proxies.points.solve_attachment_points` (paper §3.4.1, appendix), on arrays only."""

from __future__ import annotations

import numpy as np

from celproxy.core.camera import Camera, intrinsics, look_at
from celproxy.proxies.points import solve_attachment_points


def _scene(F=12, M=5, seed=0):
    rng = np.random.default_rng(seed)
    K = intrinsics(800.0, (640, 480))
    R, t = look_at(np.array([0.0, 1.2, 5.0]), np.array([0.0, 1.0, 0.0]))
    cam = Camera(K[None], R[None], t[None], (640, 480))
    base = rng.uniform([-0.4, 0.2, -0.3], [0.4, 1.7, 0.3], size=(M, 3))
    s = np.linspace(0, 1, F)[:, None, None]
    truth = base[None] + 0.2 * np.sin(2 * np.pi * s + np.arange(M)[None, :, None]) * np.array([1.0, 0.3, 0.5])
    return cam, truth


def test_points_lie_on_the_drawn_rays_at_the_prior_depth():
    """Drawn = the truth's projection; prior = the truth pushed 0.3 m along z: the points reproject onto
    the drawing (≤ 0.01 px) and take the prior's depth (the depth row)."""
    cam, truth = _scene()
    drawn = cam.project(truth)
    prior = truth + np.array([0.0, 0.0, 0.3])
    ap = solve_attachment_points(drawn, cam, prior)
    err = np.linalg.norm(cam.project(ap.points) - drawn, axis=-1)
    assert err.max() < 1e-2
    dz = np.abs(cam.depth(ap.points) - cam.depth(prior))
    assert np.median(dz) < 0.02  # the prior's depth, up to the smoothness term's pull
    assert not ap.filled.any()


def test_undrawn_marker_is_filled_from_the_prior():
    """A marker not drawn in three frames is filled: flagged, within 10 cm of the prior there (the prior's
    pull against the smoothness term), and bridging its drawn neighbours without a jump."""
    cam, truth = _scene(seed=1)
    drawn = cam.project(truth)
    drawn[4:7, 2] = np.nan
    ap = solve_attachment_points(drawn, cam, truth)
    assert ap.filled[4:7, 2].all() and ap.filled.sum() == 3
    assert np.linalg.norm(ap.points[4:7, 2] - truth[4:7, 2], axis=-1).max() < 0.10
    steps = np.linalg.norm(np.diff(ap.points[:, 2], axis=0), axis=-1)
    assert steps[3:7].max() < 2 * steps[[0, 1, 2, 7, 8, 9, 10]].max()


def test_the_banded_solve_is_the_stacked_systems_least_squares_solution():
    """The block-built normal equations with refinement give the least-squares solution of the stacked
    system of the appendix (built as a sparse matrix, solved per marker by SVD) to 1e-7 m, with a
    moving camera and markers missing; AᵀA itself matches the product of the sparse rows."""
    import scipy.sparse as sp

    from celproxy.proxies.points import attachment_normal_equations, attachment_system

    F, M = 30, 4
    cam0, truth = _scene(F=F, M=M, seed=3)
    rng = np.random.default_rng(3)
    t = cam0.t[0] + rng.normal(0, 0.05, (F, 3))
    cam = Camera(np.repeat(cam0.K, F, 0), np.repeat(cam0.R, F, 0), t, cam0.image_size)
    drawn = cam.project(truth) + rng.normal(0, 1.0, (F, M, 2))
    drawn[5:9, 1] = np.nan
    prior = truth + rng.normal(0, 0.05, truth.shape)
    ap = solve_attachment_points(drawn, cam, prior)
    A, b = attachment_system(drawn, cam, prior)
    A = sp.csc_matrix(A)
    ab, rhs = attachment_normal_equations(drawn, cam, prior)
    AtA = (A.T @ A).toarray()
    n = AtA.shape[0]
    for k in range(ab.shape[0]):  # upper band form: ab[u - k, j] = AtA[j - k, j]
        u = ab.shape[0] - 1
        np.testing.assert_allclose(ab[u - k, k:], np.diagonal(AtA, k), rtol=1e-12, atol=1e-9 * np.abs(AtA).max())
    assert np.abs(np.triu(AtA, ab.shape[0])).max() == 0  # nothing outside the band
    np.testing.assert_allclose(rhs, A.T @ b, rtol=1e-12, atol=1e-12 * np.abs(rhs).max())
    assert n == 4 * F * M
    for j in range(M):
        cols = slice(4 * F * j, 4 * F * (j + 1))
        Aj = A[:, cols]
        rows = np.unique(Aj.nonzero()[0])
        X = np.linalg.lstsq(Aj[rows].toarray(), b[rows], rcond=None)[0].reshape(F, 4)
        np.testing.assert_allclose(ap.points[:, j], X[:, :3] / X[:, 3:], atol=1e-7)
