"""The motion prior and the artist's camera: project with the scene generator, then recover."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from celproxy.cli import main
from celproxy.core.drawing import DrawnSequence
from celproxy.core.view import facing_yaw
from celproxy.errors import InputError
from celproxy.pipeline import align_prior, camera_elevation
from celproxy.prior.register import register_prior
from celproxy.prior.timewarp import time_warp
from celproxy.prior.view import search_view
from celproxy.synth import SynthOptions, make_scene


@pytest.fixture(scope="module", params=[False, True], ids=["static", "tracking"])
def scene(request, truth_clip):
    opts = SynthOptions(azimuth=90, elevation=5, duration=2.0, tracking=request.param, image_size=(640, 480))
    return make_scene(truth_clip.markers(), truth_clip.profile.markers, truth_clip.motion.fps, opts)[0]


def angle_between(Ra, Rb):
    return np.degrees(np.arccos(np.clip((np.trace(Ra @ Rb.T) - 1) / 2, -1, 1)))


def test_prior_equal_to_truth_recovers_camera_and_time(scene, truth_clip):
    d = scene.drawing
    al = align_prior(d, truth_clip.markers(), truth_clip.profile.markers, truth_clip.motion.fps,
                     focal=scene.camera.K[0, 0, 0])
    true = scene.camera.frames(d.n_frames)
    est = al.camera.frames(d.n_frames)
    angles = [angle_between(a, b) for a, b in zip(est.R, true.R)]
    dist = np.linalg.norm(true.centers() - scene.points3d.mean(axis=1), axis=1)
    rel = np.linalg.norm(est.centers() - true.centers(), axis=1) / dist
    print(f"max rotation error {max(angles):.3f} deg, max centre error {rel.max():.4%} of the distance")
    assert max(angles) < 1.0
    assert rel.max() < 0.01
    # the time warp is the identity, up to resampling (a clip frame)
    assert np.abs(al.warp.prior_times - scene.clip_frames).max() < 1.0
    assert al.camera_estimated and al.rms_px < 1.0


def test_prior_another_walk_reprojection_is_bounded(scene, other_walk):
    d = scene.drawing
    al = align_prior(d, other_walk.markers(), other_walk.profile.markers, other_walk.motion.fps,
                     focal=scene.camera.K[0, 0, 0])
    per_marker = np.sqrt(np.nanmean(al.reprojection_px ** 2, axis=0))
    print("prior reprojection RMS per marker (px):", {m: round(float(v), 1) for m, v in zip(al.markers, per_marker)})
    print(f"overall {al.rms_px:.2f} px")
    assert al.rms_px < 12.0
    assert np.all(np.diff(al.warp.prior_times) >= 0)


def test_view_search_finds_the_true_view(truth_clip, other_walk):
    for az, el in ((90, 5), (45, 15), (-120, 10)):
        opts = SynthOptions(azimuth=az, elevation=el, duration=1.5, image_size=(640, 480))
        sc = make_scene(truth_clip.markers(), truth_clip.profile.markers, truth_clip.motion.fps, opts)[0]
        for clip in (truth_clip, other_walk):
            names = clip.profile.markers
            v = search_view(sc.drawing.points, sc.drawing.fps, clip.markers(), clip.motion.fps, names)
            yaw = facing_yaw(clip.markers()[v.warp.prior_frames[0]], names)
            rel = (v.best.azimuth - yaw + 180) % 360 - 180
            err = abs((rel - az + 180) % 360 - 180)
            print(f"true ({az}, {el}) found ({rel:.1f}, {v.best.elevation}) mirrored={v.best.mirrored} with {clip.name}")
            assert err <= 15 and abs(v.best.elevation - el) <= 15 and not v.best.mirrored


def test_known_camera_fixes_the_view_elevation(truth_clip):
    """A known camera's pitch toward the figure is the view's elevation: the search then turns the prior
    only (one elevation, a third of the views)."""
    names = truth_clip.profile.markers
    for el, tracking in ((5, True), (25, False), (-8, True)):
        opts = SynthOptions(azimuth=60, elevation=el, duration=1.0, tracking=tracking, image_size=(640, 480))
        sc = make_scene(truth_clip.markers(), names, truth_clip.motion.fps, opts)[0]
        found = camera_elevation(sc.camera, sc.drawing.points)
        print(f"elevation {el}: {found:.2f} from the camera")
        assert abs(found - el) < 3.0
        al = align_prior(sc.drawing, truth_clip.markers(), names, truth_clip.motion.fps, camera=sc.camera)
        full = search_view(sc.drawing.points, sc.drawing.fps, truth_clip.markers(), truth_clip.motion.fps, names)
        assert {c.elevation for c, _ in al.view_search.per_labelling.values()} == {found}
        assert 2 * al.view_search.evaluated < full.evaluated


def test_camera_elevation_where_frames_are_not_drawn(truth_clip):
    """Frames with no marker drawn are left out of the median; with none drawn at all, the image centre's ray."""
    names = truth_clip.profile.markers
    opts = SynthOptions(azimuth=90, elevation=15, duration=1.0, tracking=True, image_size=(640, 480))
    sc = make_scene(truth_clip.markers(), names, truth_clip.motion.fps, opts)[0]
    drawn = sc.drawing.points.copy()
    full = camera_elevation(sc.camera, drawn)
    drawn[::2] = np.nan
    assert abs(camera_elevation(sc.camera, drawn) - full) < 1.0
    drawn[:] = np.nan
    R = sc.camera.frames(drawn.shape[0]).R
    axis = np.degrees(np.arcsin(-np.median(R[:, 2, 1])))  # the optical axis: forward · Y is −sin(elevation)
    assert abs(camera_elevation(sc.camera, drawn) - axis) < 1e-6


def test_blank_frames_count_against_no_marker(scene, other_walk):
    """Half the frames left blank (in-betweens not annotated), every marker drawn on the others: the prior
    is fitted, the blank frames get no reprojection error, and the drawn frames' depth is near the truth."""
    d = scene.drawing
    pts = d.points.copy()
    pts[1::2] = np.nan
    pts[2:6] = np.nan
    blank = DrawnSequence(d.markers, pts, d.image_size, d.fps)
    al = align_prior(blank, other_walk.markers(), other_walk.profile.markers, other_walk.motion.fps,
                     camera=scene.camera)
    drawn = np.isfinite(pts[..., 0]).any(axis=1)
    assert drawn.sum() < d.n_frames / 2
    assert np.isnan(al.registration.per_frame_px[~drawn]).all() and np.isfinite(al.registration.per_frame_px[drawn]).all()
    depth_err = np.abs(scene.camera.frames(d.n_frames).depth(al.prior_points) - scene.depth)[drawn].mean()
    print(f"{drawn.sum()} of {d.n_frames} frames drawn: depth error {depth_err:.3f} m")
    assert depth_err < 0.15


def test_known_camera_registration(scene, truth_clip, other_walk):
    d = scene.drawing
    for clip, bound in ((truth_clip, 0.02), (other_walk, 0.15)):
        al = align_prior(d, clip.markers(), clip.profile.markers, clip.motion.fps, camera=scene.camera)
        depth_err = np.abs(scene.camera.frames(d.n_frames).depth(al.prior_points) - scene.depth).mean()
        print(f"{clip.name}: mean depth error {depth_err:.3f} m, reprojection {al.rms_px:.2f} px")
        assert not al.camera_estimated and depth_err < bound
        assert al.registration is not None and abs(al.registration.translation[1]) == 0  # floor stays on the ground


def test_slide_beats_rigid_transform_for_a_faster_walk(scene, other_walk):
    d = scene.drawing
    names = other_walk.profile.markers
    v = search_view(d.points, d.fps, other_walk.markers(), other_walk.motion.fps, names)
    prior = other_walk.markers()[v.warp.prior_frames]
    errs = {}
    for slide in (False, True):
        r = register_prior(d.points, scene.camera, prior, slide=slide)
        errs[slide] = np.abs(scene.camera.frames(d.n_frames).depth(r.points) - scene.depth).mean()
    print(f"depth error: rigid {errs[False]:.3f} m, with slide {errs[True]:.3f} m")
    assert errs[True] < errs[False]


def test_time_warp_across_rates_and_twos(truth_clip):
    names = truth_clip.profile.markers
    for fps, twos in ((12, False), (24, True)):
        opts = SynthOptions(azimuth=90, elevation=0, duration=2.0, fps=fps, on_twos=twos, image_size=(640, 480))
        sc = make_scene(truth_clip.markers(), names, truth_clip.motion.fps, opts)[0]
        from celproxy.core.camera import view_rotation

        R = view_rotation(sc.world_azimuth, 0)
        span = truth_clip.markers()[: int(round(sc.clip_frames[-1])) + 1]  # a band needs matching ends
        w = time_warp(sc.drawing.points, sc.drawing.fps, span @ R[:2].T, truth_clip.motion.fps, band=6)
        assert np.all(np.diff(w.prior_frames) >= 0)
        # within a drawn frame of the truth
        assert np.abs(w.prior_times - sc.clip_frames).max() <= truth_clip.motion.fps / fps + 1e-9


def test_missing_markers_are_left_out_of_the_warp(truth_clip):
    names = truth_clip.profile.markers
    sc = make_scene(truth_clip.markers(), names, truth_clip.motion.fps, SynthOptions(duration=1.5, image_size=(640, 480)))[0]
    pts = sc.drawing.points.copy()
    pts[:, names.index("l_hand")] = np.nan  # never drawn: left out
    pts[5:12, names.index("r_wrist")] = np.nan  # gap: bridged
    from celproxy.core.camera import view_rotation

    R = view_rotation(sc.world_azimuth, sc.view[1])
    w = time_warp(pts, 24, truth_clip.markers() @ R[:2].T, truth_clip.motion.fps)
    assert names.index("l_hand") not in w.columns and names.index("r_wrist") in w.columns
    assert np.abs(w.prior_times - sc.clip_frames).max() <= 5.0


def test_align_cli(sample_dir, tmp_path):
    out = tmp_path / "al"
    r = CliRunner().invoke(main, ["align", str(sample_dir / "drawing.json"), "--prior", str(sample_dir / "prior_walk_06_01.bvh"),
                                  "-o", str(out), "--prior-range", "0:170"])
    assert r.exit_code == 0, r.output
    assert "view (found)" in r.output and "reprojection RMS" in r.output
    doc = json.loads((out / "alignment.json").read_text())
    assert doc["format"] == "celproxy.alignment" and len(doc["prior_frames"]) == 48
    assert max(doc["prior_frames"]) < 170 and abs(doc["view"]["relative_azimuth"] - 90) < 15
    r = CliRunner().invoke(main, ["align", str(sample_dir / "drawing.json"), "--prior", str(sample_dir / "prior_walk_06_01.bvh"),
                                  "-o", str(tmp_path / "x"), "--prior-range", "oops"])
    assert r.exit_code == 2 and "field 'prior-range'" in r.output and not (tmp_path / "x").exists()


def test_weights_are_overridable(sample_dir, tmp_path):
    from celproxy.commands.options import parse_weights

    st = parse_weights(["camera.smoothness=0.01", "window=2", "registration.slide_smoothness=50", "skeleton.pca_dims=none",
                        "warp.allow_hold=true", "scale_bounds=0.8,1.2"])
    assert st.camera.smoothness == 0.01 and st.camera.window == 2 and st.registration.slide_smoothness == 50
    assert st.camera.reprojection == 1.0 and st.skeleton.pca_dims is None and st.warp.allow_hold is True
    assert st.registration.scale_bounds == (0.8, 1.2)
    with pytest.raises(InputError, match="'smoothness' is in camera, points"):
        parse_weights(["smoothness=1"])  # in two sections: the section must be named
    with pytest.raises(InputError, match="scan: step must be"):
        parse_weights(["scan.step=-1"])  # the section's own check, named
    r = CliRunner().invoke(main, ["align", str(sample_dir / "drawing.json"), "--prior", str(sample_dir / "prior_walk_06_01.bvh"),
                                  "-o", str(tmp_path / "w"), "--weight", "omega=3"])
    assert r.exit_code == 2 and "expected SECTION.NAME=VALUE with SECTION.NAME one of camera.reprojection" in r.output


def test_a_prior_looped_by_joining_it_to_itself_is_fitted_on_one_stretch(truth_clip, other_walk):
    """A clip joined to itself jumps back to its start at the seam (metres in one frame): the warp and
    the registration never span it. Each continuous stretch is fitted and the best kept, its times
    counted in the whole clip: the same fit as the clip alone, with a note naming the jump."""
    from celproxy.pipeline import prior_cuts

    opts = SynthOptions(azimuth=90, elevation=5, duration=1.5, tracking=True, image_size=(640, 480))
    sc = make_scene(truth_clip.markers(), truth_clip.profile.markers, truth_clip.motion.fps, opts)[0]
    X = other_walk.markers()
    head = 20
    looped = np.concatenate([X[:head] + [5.0, 0.0, 0.0], X])  # a short stretch 5 m aside, then the walk
    assert prior_cuts(looped, other_walk.motion.fps).tolist() == [head - 1]
    assert prior_cuts(X, other_walk.motion.fps).size == 0
    kw = {"camera": sc.camera}
    alone = align_prior(sc.drawing, X, other_walk.profile.markers, other_walk.motion.fps, **kw)
    al = align_prior(sc.drawing, looped, other_walk.profile.markers, other_walk.motion.fps, **kw)
    np.testing.assert_allclose(al.warp.prior_times, alone.warp.prior_times + head, atol=1e-6)
    np.testing.assert_allclose(al.prior_points, alone.prior_points, atol=1e-6)
    assert any(f"jumps after clip frame(s) {head - 1}" in n and f"kept frames {head}-" in n for n in al.notes), al.notes
