"""The scene generator: project, then check what was drawn."""

from __future__ import annotations

import numpy as np
import pytest

from celproxy.core.markers import LIMBS
from celproxy.core.view import facing_yaw
from celproxy.io.mocap import read_clip
from celproxy.synth import LIMB_RADII, SynthOptions, make_scene


@pytest.fixture(scope="module")
def clip(sample_dir):
    return read_clip(sample_dir / "truth_walk_12_01.bvh")


def scene_of(clip, **kw):
    opts = SynthOptions(**{"duration": 1.0, "image_size": (320, 240), **kw})
    return make_scene(clip.markers(), clip.profile.markers, clip.motion.fps, opts)


def test_markers_are_the_projection_of_the_truth(clip):
    scene, images = scene_of(clip)
    cam = scene.camera.frames(scene.drawing.n_frames)
    np.testing.assert_allclose(scene.drawing.points, cam.project(scene.points3d), atol=1e-9)
    np.testing.assert_allclose(scene.depth, cam.depth(scene.points3d), atol=1e-12)
    assert scene.drawing.n_frames == 24 and len(images) == 24
    w, h = scene.drawing.image_size
    x = scene.drawing.points
    assert (x[..., 0] > 0).all() and (x[..., 0] < w).all() and (x[..., 1] > 0).all() and (x[..., 1] < h).all()


def test_truth_is_the_clip_at_drawing_times(clip):
    scene, _ = scene_of(clip, start=0.5, fps=12)
    # frame k shows clip time 0.5 + k/12 s
    np.testing.assert_allclose(scene.clip_frames, (0.5 + np.arange(12) / 12) * clip.motion.fps)
    k = 5
    f = scene.clip_frames[k]
    lo = int(np.floor(f))
    w = f - lo
    mk = clip.markers()
    np.testing.assert_allclose(scene.points3d[k], (1 - w) * mk[lo] + w * mk[lo + 1], atol=1e-12)


def test_view_is_relative_to_the_character(clip):
    names = clip.profile.markers
    for az, expect in ((90, "left"), (-90, "right"), (0, "front")):
        scene, _ = scene_of(clip, azimuth=az)
        d = scene.depth[0]
        lz, rz = d[names.index("l_shoulder")], d[names.index("r_shoulder")]
        if expect == "left":
            assert lz < rz  # its left shoulder is nearer the camera
        elif expect == "right":
            assert rz < lz
        else:
            # seen from the front, its left appears on the image's right
            x = scene.drawing.points[0]
            assert x[names.index("l_shoulder"), 0] > x[names.index("r_shoulder"), 0]
    yaw = facing_yaw(clip.markers()[0], names)
    scene, _ = scene_of(clip, azimuth=30)
    assert (scene.world_azimuth - yaw - 30 + 180) % 360 - 180 == pytest.approx(0, abs=1e-9)


def test_on_twos_holds_each_drawing(clip):
    scene, images = scene_of(clip, on_twos=True)
    p = scene.drawing.points
    np.testing.assert_array_equal(p[0::2], p[1::2])
    assert not np.allclose(p[0], p[2])
    assert np.array_equal(np.asarray(images[0]), np.asarray(images[1]))


def test_noise_perturbs_markers_not_truth(clip):
    clean, _ = scene_of(clip)
    noisy, _ = scene_of(clip, noise_px=2.0, seed=3)
    np.testing.assert_allclose(noisy.points3d, clean.points3d)
    d = (noisy.drawing.points - clean.drawing.points).ravel()
    assert 1.7 < d.std() < 2.3 and abs(d.mean()) < 0.3


def test_squash_and_stretch_changes_limb_lengths(clip):
    names = clip.profile.markers
    plain, _ = scene_of(clip)
    squashed, _ = scene_of(clip, squash=0.2, seed=1)
    a, b = names.index("l_elbow"), names.index("l_wrist")
    ratio = np.linalg.norm(squashed.points3d[:, b] - squashed.points3d[:, a], axis=-1) / np.linalg.norm(
        plain.points3d[:, b] - plain.points3d[:, a], axis=-1)
    assert ratio.min() < 0.9 and ratio.max() > 1.1 and 0.79 < ratio.min() and ratio.max() < 1.21
    pel = names.index("pelvis")
    np.testing.assert_allclose(squashed.points3d[:, pel], plain.points3d[:, pel])  # the root stays


def test_tracking_camera_keeps_the_figure_centred(clip):
    static, _ = scene_of(clip, duration=2.0)
    track, _ = scene_of(clip, duration=2.0, tracking=True)
    pel = clip.profile.markers.index("pelvis")
    w = static.drawing.image_size[0]
    drift_static = np.ptp(static.drawing.points[:, pel, 0])
    drift_track = np.ptp(track.drawing.points[:, pel, 0])
    assert drift_track < 0.3 * drift_static
    assert abs(track.drawing.points[:, pel, 0].mean() - w / 2) < 0.1 * w
    assert track.camera.n_frames == track.drawing.n_frames and static.camera.is_static


def test_line_art_follows_the_limbs(clip):
    scene, images = scene_of(clip)
    img = np.asarray(images[0], dtype=float)
    names = clip.profile.markers
    x = scene.drawing.points[0]
    f = scene.camera.K[0, 0, 0]
    # the outline of the left shin lies about its drawn radius from the axis, the inside is white
    a, b = x[names.index("l_knee")], x[names.index("l_ankle")]
    mid = 0.5 * (a + b)
    u = (b - a) / np.linalg.norm(b - a)
    perp = np.array([-u[1], u[0]])
    depth = scene.depth[0, names.index("l_knee")]
    r = f * np.mean(LIMB_RADII["l_shin"]) / depth
    profile = [img[int(round(p[1])), int(round(p[0]))] for p in (mid + perp * s for s in np.linspace(-2 * r, 2 * r, 81))]
    dark = np.flatnonzero(np.array(profile) < 128)
    assert dark.size >= 2
    width = (dark.max() - dark.min()) / 80 * 4 * r
    assert width == pytest.approx(2 * r, rel=0.35)
    assert img.min() == 0 or img.min() < 60
    assert np.mean(img > 250) > 0.8  # mostly white paper
    assert {l.name for l in LIMBS} == set(scene.radii)
