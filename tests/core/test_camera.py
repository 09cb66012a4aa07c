"""celproxy.core.camera: projection, back-projection, static cameras, the view rotation."""

from __future__ import annotations

import numpy as np
import pytest

from celproxy.core.camera import Camera, intrinsics, look_at, orthographic_project, view_rotation


def random_camera(rng, F=4, size=(640, 480)):
    Ks, Rs, ts = [], [], []
    for _ in range(F):
        eye = rng.normal(size=3) * 2 + np.array([0, 1.5, 6])
        R, t = look_at(eye, np.array([0, 1, 0]))
        Ks.append(intrinsics(rng.uniform(500, 1200), size, (size[0] / 2 + rng.normal() * 5, size[1] / 2)))
        Rs.append(R)
        ts.append(t)
    return Camera(np.stack(Ks), np.stack(Rs), np.stack(ts), size)


def test_project_then_back_project_recovers_points():
    rng = np.random.default_rng(1)
    cam = random_camera(rng)
    X = rng.normal(size=(4, 30, 3)) * 0.5 + np.array([0, 1, 0])
    x = cam.project(X)
    z = cam.depth(X)
    assert (z > 0).all()
    np.testing.assert_allclose(cam.back_project(x, z), X, atol=1e-9)


def test_projection_matrix_matches_project():
    rng = np.random.default_rng(2)
    cam = random_camera(rng)
    X = rng.normal(size=(4, 5, 3))
    M = cam.projection_matrices()
    h = np.einsum("fab,fnb->fna", M, np.concatenate([X, np.ones((4, 5, 1))], -1))
    np.testing.assert_allclose(h[..., :2] / h[..., 2:], cam.project(X), atol=1e-9)
    np.testing.assert_allclose(h[..., 2], cam.depth(X), atol=1e-9)  # K's last row is (0, 0, 1)


def test_static_camera_applies_to_every_frame():
    rng = np.random.default_rng(3)
    cam = random_camera(rng, F=1)
    X = rng.normal(size=(7, 3, 3)) + [0, 1, 0]
    assert cam.project(X).shape == (7, 3, 2)
    assert cam.frames(7).n_frames == 7
    with pytest.raises(ValueError, match="Camera has 4 frames; cannot apply it to 7"):
        random_camera(rng, F=4).project(X)


def test_point_behind_camera_projects_to_nan():
    cam = Camera(intrinsics(500, (100, 100)), np.eye(3), np.zeros(3), (100, 100))
    x = cam.project(np.array([[[0, 0, -1.0], [0, 0, 1.0]]]))
    assert np.isnan(x[0, 0]).all() and np.allclose(x[0, 1], [50, 50])


def test_camera_centre():
    R, t = look_at(np.array([1.0, 2.0, 3.0]), np.zeros(3))
    cam = Camera(intrinsics(500, (100, 100)), R, t, (100, 100))
    np.testing.assert_allclose(cam.centers()[0], [1, 2, 3])


@pytest.mark.parametrize("az, el", [(0, 0), (90, 0), (-135, 20), (30, -10)])
def test_view_rotation_is_a_rotation_with_zero_roll(az, el):
    R = view_rotation(az, el)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert abs(R[0, 1]) < 1e-12  # the image x axis stays horizontal: no roll


def test_view_conventions():
    # azimuth 0 looks along -Z; world up appears as image up (negative y); +X appears to the right
    R = view_rotation(0, 0)
    np.testing.assert_allclose(R[2], [0, 0, -1], atol=1e-12)
    x = orthographic_project(np.array([[1.0, 0, 0], [0, 1.0, 0]]), R)
    np.testing.assert_allclose(x, [[1, 0], [0, -1]], atol=1e-12)
    # azimuth 90: camera on the +X side looking along -X
    np.testing.assert_allclose(view_rotation(90, 0)[2], [-1, 0, 0], atol=1e-12)
    # positive elevation looks down
    assert view_rotation(0, 30)[2][1] < 0

