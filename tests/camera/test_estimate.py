"""Per-frame camera estimation, :func:`celproxy.camera.estimate.estimate_camera` (paper §3.3), on arrays."""

from __future__ import annotations

import numpy as np
import pytest

from celproxy.camera.estimate import estimate_camera
from celproxy.core.camera import Camera, intrinsics, look_at
from celproxy.errors import EstimationError


def test_camera_estimation_fails_with_a_reason():
    rng = np.random.default_rng(0)
    prior = rng.normal(size=(3, 5, 3)) + [0, 1, 0]
    drawn = np.full((3, 5, 2), np.nan)
    drawn[0, :2] = [[100.0, 100.0], [120.0, 90.0]]  # frame 0 and 1: two markers in all; frame 2: none
    with pytest.raises(EstimationError, match=r"frame 0 and its neighbours show 2 drawn marker\(s\); need at least 4"):
        estimate_camera(drawn, prior, (640, 480), (0, 0))
    line = np.stack([np.linspace(0, 100, 5), np.linspace(0, 50, 5)], -1)
    with pytest.raises(EstimationError, match="lie on one line"):
        estimate_camera(np.broadcast_to(line, (3, 5, 2)).copy(), prior, (640, 480), (0, 0))



def _figure(F: int, seed: int = 0) -> np.ndarray:
    """(F, 8, 3) metres: a box-like figure 1.7 m tall walking along +x at 1.2 m/s (24 fps), swaying."""
    rng = np.random.default_rng(seed)
    base = np.array([[0.0, 1.0, 0.0], [0.15, 0.95, 0.0], [-0.15, 0.95, 0.0], [0.2, 1.45, 0.0],
                     [-0.2, 1.45, 0.0], [0.0, 1.7, 0.0], [0.1, 0.05, 0.1], [-0.1, 0.05, -0.1]])
    t = np.arange(F) / 24.0
    X = base[None] + np.stack([1.2 * t, np.zeros(F), np.zeros(F)], -1)[:, None]
    X[:, 6:, 2] += 0.25 * np.sin(2 * np.pi * t)[:, None] * np.array([1.0, -1.0])
    return X + rng.normal(scale=0.01, size=X.shape)


def test_tracking_camera_recovered_and_steady():
    """A camera 4 m away at 1.5 m height following the walker: from the projection of a prior 5 % off in
    size, the estimated cameras stay above the floor and move smoothly (the ground and smoothness terms),
    and the prior reprojects within a few pixels."""
    F = 36
    X = _figure(F)
    K = intrinsics(900.0, (640, 480))
    Rs, ts = zip(*(look_at(np.array([X[i, 0, 0], 1.5, 4.0]), np.array([X[i, 0, 0], 1.0, 0.0])) for i in range(F)))
    cam = Camera(np.broadcast_to(K, (F, 3, 3)), np.stack(Rs), np.stack(ts), (640, 480))
    drawn = cam.project(X)
    prior = 1.05 * (X - X[:, :1]) + X[:, :1] + np.array([0.0, 0.05, 0.0])
    est = estimate_camera(drawn, prior, (640, 480), (0.0, 5.0), focal=900.0)
    c = est.camera.centers()
    assert c[:, 1].min() > 0.5  # above the floor (y = 0), near the true 1.5 m
    assert np.linalg.norm(np.diff(c, 2, axis=0), axis=1).max() < 0.1  # no frame-to-frame jumps
    assert est.rms_px < 5.0


def test_coarse_to_fine_reaches_the_direct_solves_minimum(monkeypatch):
    """A long sequence is solved on every 8th frame first, then on all of them from that start: the
    same minimum as the direct whole-sequence solve (the coarse level is only a start)."""
    import celproxy.camera.estimate as est_mod
    from celproxy.config import CAMERA_WEIGHTS as W

    F = 400
    X = _figure(F, seed=1)
    X[:, :, 1] += 0.1 * np.sin(np.arange(F) / 7.0)[:, None]  # a bob the prior does not have: cameras differ per frame
    K = intrinsics(900.0, (640, 480))
    Rs, ts = zip(*(look_at(np.array([X[i, 0, 0] + 0.5 * np.sin(i / 30), 1.5, 4.0]), np.array([X[i, 0, 0], 1.0, 0.0]))
                   for i in range(F)))
    cam = Camera(np.broadcast_to(K, (F, 3, 3)), np.stack(Rs), np.stack(ts), (640, 480))
    drawn = cam.project(X)
    prior = _figure(F, seed=2)
    problem = est_mod.CameraProblem(drawn, prior, K, W)

    def cost(P):
        return float(np.sum(problem.residuals(P) ** 2) + W.smoothness ** 2 * np.sum(np.diff(P, axis=0) ** 2))

    direct = estimate_camera(drawn, prior, (640, 480), (0.0, 5.0), focal=900.0)
    monkeypatch.setattr(est_mod, "COARSE_MIN_FRAMES", 16)  # 400 frames -> 51 -> all 400
    levels = []
    real = est_mod._whole_sequence_lm
    monkeypatch.setattr(est_mod, "_whole_sequence_lm", lambda pr, x0, s2: levels.append(len(x0)) or real(pr, x0, s2))
    c2f = estimate_camera(drawn, prior, (640, 480), (0.0, 5.0), focal=900.0)
    assert levels == [51, 400]
    assert cost(c2f.params) <= cost(direct.params) * (1 + 1e-6)
    assert np.abs(c2f.params - direct.params)[:, :3].max() < 0.05  # degrees
    assert np.abs(c2f.params - direct.params)[:, 3:].max() < 0.005  # metres
