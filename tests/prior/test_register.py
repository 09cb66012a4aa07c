"""Fitting the prior so that it holds on motion it was not tuned on (issue 13): a slope-constrained time
warp that cannot collapse, a registration with an exact Jacobian that cannot run away, and mirroring
decided by the fit and done geometrically (the skeleton's left arm is the drawing's left arm)."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import MOCAP
from scipy.optimize._numdiff import approx_derivative

from celproxy.config import REGISTRATION_WEIGHTS, WarpSettings
from celproxy.core.markers import ResolvedProfile, mirror_name
from celproxy.core.motion import mirror_motion, mirror_pairs
from celproxy.io.mocap import read_clip
from celproxy.pipeline import align_prior, solve_proxy
from celproxy.prior import register as reg_mod
from celproxy.prior.register import floor_shift
from celproxy.prior.timewarp import sample_prior, time_warp, warp_path
from celproxy.prior.view import reflect_prior, search_view
from celproxy.synth import SynthOptions, make_scene


@pytest.fixture(scope="module")
def sample_clips(sample_dir):
    return read_clip(sample_dir / "truth_walk_12_01.bvh"), read_clip(sample_dir / "prior_walk_06_01.bvh")


def _scene(clip, markers=None, view=90.0, duration=2.0):
    X = clip.markers() if markers is None else markers
    opts = SynthOptions(azimuth=view, elevation=5.0, fps=24.0, duration=duration, image_size=(640, 480), tracking=True)
    scene, _ = make_scene(X, clip.profile.markers, clip.motion.fps, opts)
    return scene


# ------------------------------------------------------------------------------------ the time warp

def test_warp_path_is_the_cheapest_path_with_bounded_steps():
    rng = np.random.default_rng(3)
    C = rng.random((5, 25))
    j, total = warp_path(C, 1, 3)
    assert np.all(np.diff(j) >= 1) and np.all(np.diff(j) <= 3)
    best = min((sum(C[i, p[i]] for i in range(5)), p) for j0 in range(25)
               for steps in itertools.product((1, 2, 3), repeat=4)
               for p in [np.concatenate([[j0], j0 + np.cumsum(steps)])] if p[-1] < 25)
    assert total == pytest.approx(best[0]) and list(j) == list(best[1])


def test_the_warp_cannot_fold_a_drawing_onto_one_pose(sample_clips):
    """A prior that stands still for most of its length beside a short walk: an unconstrained warp may
    match the whole drawing to the standing poses; the slope constraint keeps it moving."""
    truth, prior = sample_clips
    scene = _scene(truth, duration=1.5)
    d = scene.drawing
    names = [m for m in d.markers if m in prior.profile.markers]
    P = prior.markers()[:, [prior.profile.markers.index(m) for m in names]]
    still = np.repeat(P[:1], 600, axis=0)
    clip = np.concatenate([still, P, still])
    from celproxy.core.camera import view_rotation

    R = view_rotation(90.0, 5.0)
    w = time_warp(d.points[:, [d.markers.index(m) for m in names]], d.fps, clip @ R[:2].T, prior.motion.fps)
    span = (w.prior_times[-1] - w.prior_times[0]) / prior.motion.fps
    drawn_span = (d.n_frames - 1) / d.fps
    assert span >= WarpSettings().min_speed * drawn_span - 1e-9, span
    assert np.all(np.diff(w.prior_times) > 0)


# ------------------------------------------------------------------------------------ the registration

def test_the_registration_jacobian_is_exact(sample_clips):
    truth, prior = sample_clips
    scene = _scene(truth, view=60.0, duration=0.4)
    d = scene.drawing
    names = [m for m in d.markers if m in prior.profile.markers]
    drawn = d.points[:, [d.markers.index(m) for m in names]].copy()
    drawn[2, 3] = np.nan
    F = d.n_frames
    P = sample_prior(prior.markers()[:, [prior.profile.markers.index(m) for m in names]], np.linspace(40, 70, F))
    vis = ~np.isnan(drawn[..., 0])
    # floor anchors on some frames, two on frame 3 (their rows are each frame's mean)
    feet = [names.index(m) for m in ("l_ankle", "r_ankle")]
    anchors = reg_mod.FloorAnchors(np.array([1, 3, 3, 6]), np.array([feet[0], feet[0], feet[1], feet[1]]),
                                   np.array([4.0, 4.2, 4.1, 3.9]))
    model = reg_mod._Model(vis, np.where(vis[..., None], drawn, 0.0), scene.camera.frames(F), P,
                           P.reshape(-1, 3).mean(0) * [1, 0, 1], REGISTRATION_WEIGHTS, True, anchors)
    assert np.count_nonzero(model._floor(model._terms(np.zeros(4 + 2 * F), False), False)[0]) == 3
    x = np.concatenate([[0.3, 0.2, -0.1, 0.1], np.linspace(-0.1, 0.1, 2 * F)])
    numeric = approx_derivative(model.residuals, x, method="3-point")
    J = model.jacobian(x)  # dense for short sequences, sparse for long ones: both checked
    np.testing.assert_allclose(J if isinstance(J, np.ndarray) else J.toarray(), numeric, atol=1e-5 * np.abs(numeric).max())
    old, reg_mod._DENSE_FRAMES = reg_mod._DENSE_FRAMES, 0
    try:
        np.testing.assert_allclose(model.jacobian(x).toarray(), numeric, atol=1e-5 * np.abs(numeric).max())
    finally:
        reg_mod._DENSE_FRAMES = old


def test_the_truth_as_prior_registers_exactly(sample_clips):
    truth, _ = sample_clips
    scene = _scene(truth, view=45.0)
    d = scene.drawing
    names = d.markers
    P = truth.markers()[:, [truth.profile.markers.index(m) for m in names]]
    al = align_prior(d, P, names, truth.motion.fps, camera=scene.camera)
    depth_err = np.abs(scene.camera.frames(d.n_frames).depth(al.prior_points) - scene.depth).mean()
    assert depth_err < 0.01 and not al.mirrored, (depth_err, al.notes)
    assert not any("poses differ" in n for n in al.notes), al.notes


def test_the_size_stays_within_its_bounds_and_the_fit_in_front(sample_clips):
    """A prior twice too small (a doll) is fitted at the bound, not made up for by distance alone."""
    truth, prior = sample_clips
    scene = _scene(truth, view=90.0, duration=1.0)
    d = scene.drawing
    names = [m for m in d.markers if m in prior.profile.markers]
    P = prior.markers()[:, [prior.profile.markers.index(m) for m in names]] * 0.3
    al = align_prior(d, P, tuple(names), prior.motion.fps, camera=scene.camera)
    lo, hi = REGISTRATION_WEIGHTS.scale_bounds
    assert lo - 1e-9 <= al.registration.scale <= hi + 1e-9
    assert (scene.camera.frames(d.n_frames).depth(al.prior_points) > 0).all()
    assert any("size reached its bound" in n for n in al.notes), al.notes  # and it says so


def test_floor_anchors_are_the_planted_feet_at_their_depth(sample_clips):
    """The drawn feet of a walk under its known camera: anchors only where a foot stands (its truth
    barely moves), each at that foot's true camera depth within a few centimetres; a foot lifted 30 cm
    in every other frame (in the air) gives none."""
    truth, _ = sample_clips
    scene = _scene(truth, view=60.0)
    d = scene.drawing
    F = d.n_frames
    cam = scene.camera.frames(F)
    feet = np.array([d.markers.index(m) for m in ("l_ankle", "r_ankle", "l_toe", "r_toe")])
    X = scene.points3d
    heights = np.zeros(len(d.markers))
    heights[feet] = np.percentile(X[:, feet, 1], 5, axis=0)
    a = reg_mod.floor_anchors(d.points, scene.camera, feet, heights, d.fps, REGISTRATION_WEIGHTS.anchor_speed)
    assert len(a.frames) >= F // 2  # a walk always has a foot down
    true_depth = cam.depth(X)[a.frames, a.markers]
    assert np.median(np.abs(a.depths - true_depth)) < 0.05, np.abs(a.depths - true_depth)
    speed = np.linalg.norm(np.gradient(X[:, feet], axis=0), axis=-1) * d.fps  # (F, 4) the truth's
    assert np.median(speed[a.frames, np.searchsorted(feet, a.markers)]) < 0.3
    # a foot in the air: lifted 30 cm on every other frame, it has no anchor on any frame
    Y = X.copy()
    Y[::2, feet[0], 1] += 0.3
    b = reg_mod.floor_anchors(cam.project(Y), scene.camera, feet[:1], heights, d.fps, REGISTRATION_WEIGHTS.anchor_speed)
    assert len(b.frames) == 0


@pytest.mark.skipif(not MOCAP.exists(), reason="shared motion capture not found")
def test_a_dance_prior_on_a_drawn_walk_is_held_on_the_floor():
    """A dance whose feet are in the air half the time, fitted to a drawn walk under the known camera:
    its raised feet pulled down onto the drawn ones brought it 0.87 m too near; the drawn feet planted
    on the floor hold it (floor anchors off: the same fit, for the comparison)."""
    import dataclasses

    from celproxy.config import SETTINGS

    truth = read_clip(MOCAP / "cmu-cc/cmu_07_03_walk.bvh")
    prior = read_clip(MOCAP / "animated-drawings/rokoko/jesse_dance.bvh")
    scene = _scene(truth, view=45.0)
    d = scene.drawing
    errs = {}
    for w in (REGISTRATION_WEIGHTS.floor_anchor, 0.0):
        settings = dataclasses.replace(SETTINGS, registration=dataclasses.replace(REGISTRATION_WEIGHTS, floor_anchor=w))
        al = align_prior(d, prior.markers(), prior.profile.markers, prior.motion.fps, camera=scene.camera,
                         settings=settings)
        cols = [d.markers.index(m) for m in al.markers]
        errs[w] = np.abs(scene.camera.frames(d.n_frames).depth(al.prior_points) - scene.depth[:, cols]).mean()
        assert any("poses differ from the drawing's" in n for n in al.notes), al.notes  # and it says so
    anchored, free = errs[REGISTRATION_WEIGHTS.floor_anchor], errs[0.0]
    assert anchored < 0.45 and anchored < 0.6 * free, errs


def test_floor_shift_brings_feet_to_the_floor():
    names = ("pelvis", "l_ankle", "r_ankle")
    X = np.zeros((10, 3, 3))
    X[:, 0, 1] = 1.0
    X[:, 1:, 1] = 0.12
    assert floor_shift(X, names, 0.045) == pytest.approx(-0.075)
    X[:, 1:, 1] = 0.02
    assert floor_shift(X, names, 0.045) == 0.0
    assert floor_shift(X[:, :1], names[:1], 0.045) == 0.0


def test_floor_heights_take_the_lower_side_of_a_pair():
    """A clip that keeps its right foot raised (a pointed dancer's foot): its right ankle's 5th percentile
    is in the air; on the floor both ankles stand at the left one's height. An unpaired marker keeps its own."""
    names = ("pelvis", "l_ankle", "r_ankle", "head")
    X = np.zeros((100, 4, 3))
    X[:, 0, 1], X[:, 3, 1] = 1.0, 1.7
    X[:, 1, 1] = 0.08
    X[:, 2, 1] = np.linspace(0.15, 0.6, 100)
    low = reg_mod.floor_heights(X, names, 5.0)
    assert low[1] == pytest.approx(0.08) and low[2] == pytest.approx(0.08)
    assert low[0] == pytest.approx(1.0) and low[3] == pytest.approx(1.7)
    X[:, 1, 1] = 0.3  # the left raised instead: the right's percentile
    assert reg_mod.floor_heights(X, names, 5.0)[1] == pytest.approx(np.percentile(X[:, 2, 1], 5.0))


# ------------------------------------------------------------------------------------ mirroring

def test_mirror_motion_is_the_reflected_clip(sample_clips):
    for clip in sample_clips:
        m = clip.motion.slice(0, 40)
        mirrored, paired = mirror_motion(m)
        assert paired and mirror_pairs(m.skeleton) is not None
        np.testing.assert_allclose(mirrored.markers(clip.profile), reflect_prior(m.markers(clip.profile),
                                                                                 clip.profile.markers), atol=1e-12)


def test_a_rig_without_paired_names_is_mirrored_by_reflection_alone(sample_clips):
    clip = sample_clips[0]
    from celproxy.core.motion import Motion
    from celproxy.core.skeleton import Skeleton

    sk = clip.motion.skeleton
    odd = Skeleton(tuple(f"j{i}" for i in range(sk.n_joints)), sk.parents, sk.offsets, sk.end_sites)
    m = Motion(clip.motion.fps, odd, clip.motion.root_translation[:20], clip.motion.rotations[:20])
    mirrored, paired = mirror_motion(m)
    assert not paired
    np.testing.assert_allclose(mirrored.joint_positions(), m.joint_positions() * [-1, 1, 1], atol=1e-12)


@pytest.mark.parametrize("view", [90.0, 45.0])
def test_a_mirrored_drawing_gets_a_mirrored_prior_and_a_skeleton_true_to_its_sides(sample_clips, view):
    """The drawing is the prior's own performance mirrored (done with the other hand): under the known
    camera the fit chooses the mirrored prior; level 1, the volumes' sides and the skeleton's left wrist
    follow the drawing's left."""
    prior, _ = sample_clips  # 12_01: its feet reach the floor, so the prior is not lowered (floor_shift)
    X = reflect_prior(prior.markers(), prior.profile.markers)
    scene = _scene(prior, markers=X, view=view)
    d = scene.drawing
    al = align_prior(d, prior.markers(), prior.profile.markers, prior.motion.fps, camera=scene.camera)
    assert al.mirrored, al.notes
    names = al.markers
    pcols = [prior.profile.markers.index(m) for m in names]
    res = solve_proxy(d, al, levels=("points", "skeleton"), prior_motion=prior.motion, prior_profile=prior.profile,
                      prior_markers=prior.markers()[:, pcols])
    F = d.n_frames
    depth = np.abs(scene.camera.frames(F).depth(res.proxy.points) - scene.depth[:, [d.markers.index(m) for m in names]])
    assert depth.mean() < 0.02, depth.mean()
    k = names.index("l_wrist")
    gap = np.linalg.norm(res.skeleton.markers[:, k] - res.proxy.points[:, k], axis=-1)
    assert gap.max() < 0.15, gap.max()
    # the skeleton's joint that carries l_wrist is the rig's left hand
    assert res.skeleton.motion.skeleton.names[prior.profile.joint_of("l_wrist")].lower().startswith("left")


@pytest.mark.parametrize("reflected", [False, True])
def test_the_estimated_camera_keeps_both_labellings_to_the_end(sample_clips, reflected):
    """With the cameras estimated, both labellings are fitted and the final cost chooses (the view
    search's unless the other fits clearly better); the note gives both costs."""
    prior, _ = sample_clips
    X = reflect_prior(prior.markers(), prior.profile.markers) if reflected else prior.markers()
    scene = _scene(prior, markers=X, view=60.0)
    d = scene.drawing
    al = align_prior(d, prior.markers(), prior.profile.markers, prior.motion.fps, focal=float(scene.camera.K[0, 0, 0]))
    assert al.mirrored == reflected, al.notes
    note = [n for n in al.notes if "chosen by the camera fit" in n]
    assert len(note) == 1, al.notes
    chosen, other = (float(x) for x in re.findall(r"([0-9.]+) px", note[0]))
    assert chosen < other / 0.65, note


@pytest.mark.skipif(not MOCAP.exists(), reason="shared motion capture not found")
def test_each_labelling_starts_from_its_own_timing():
    """A walk and its mirror match half a stride apart. Started from the mirrored labelling's timing (the
    view search's best), the labelling as captured stayed in the wrong phase: another subject's walk at
    45° then reprojected at 21.7 px and 0.33 m of depth error, and the mirrored prior was chosen. From
    its own timing it fits (10.7 px, 0.11 m) and is kept."""
    truth, prior = read_clip(MOCAP / "cmu-cc/cmu_06_01_walk.bvh"), read_clip(MOCAP / "cmu-cc/cmu_07_03_walk.bvh")
    scene = _scene(truth, view=45.0)
    d = scene.drawing
    names = tuple(m for m in d.markers if m in prior.profile.markers)
    P = prior.markers()[:, [prior.profile.markers.index(m) for m in names]]
    sv = search_view(d.points[:, [d.markers.index(m) for m in names]], d.fps, P, prior.motion.fps, names)
    assert set(sv.per_labelling) == {False, True}
    best, warp = sv.per_labelling[sv.best.mirrored]
    assert best == sv.best and np.array_equal(warp.prior_times, sv.warp.prior_times)
    al = align_prior(d, prior.markers(), prior.profile.markers, prior.motion.fps, camera=scene.camera)
    cols = [d.markers.index(m) for m in al.markers]
    err = np.abs(scene.camera.frames(d.n_frames).depth(al.prior_points) - scene.depth[:, cols]).mean()
    assert not al.mirrored and al.registration.rms_px < 15.0 and err < 0.15, (al.registration.rms_px, err, al.notes)


@pytest.mark.skipif(not MOCAP.exists(), reason="shared motion capture not found")
@pytest.mark.parametrize("truth_path, prior_path", [
    ("cmu-cc/cmu_07_03_walk.bvh", "cmu-cgspeed/cmu_131_03_mj_start_hop_stop.bvh"),
    ("cmu-cc/cmu_07_03_walk.bvh", "cmu-cgspeed/cmu_01_01_forward_jumps.bvh"),
])
def test_a_hop_or_jump_prior_does_not_run_away(truth_path, prior_path):
    """Feet that leave the floor no longer pin the depth: the bounded size and the image-size term do
    (a broad jump ran away to 7 m of depth error before)."""
    truth, prior = read_clip(MOCAP / truth_path), read_clip(MOCAP / prior_path)
    scene = _scene(truth, view=90.0)
    d = scene.drawing
    al = align_prior(d, prior.markers(), prior.profile.markers, prior.motion.fps, camera=scene.camera)
    cols = [d.markers.index(m) for m in al.markers]
    err = np.abs(scene.camera.frames(d.n_frames).depth(al.prior_points) - scene.depth[:, cols]).mean()
    assert err < 0.5, (err, al.notes)


def test_joint_names_swap_sides():
    from celproxy.core.motion import _swap_side

    pairs = {"LeftArm": "RightArm", "Hand_L": "Hand_R", "upperarm_l": "upperarm_r", "DEF-thigh.L": "DEF-thigh.R",
             "Bip01 L Foot": "Bip01 R Foot", "LHipJoint": "RHipJoint", "mixamorig:LeftLeg": "mixamorig:RightLeg",
             "Spine": "Spine", "Neck": "Neck", "LowerBack": "LowerBack", "Hips": "Hips"}
    for a, b in pairs.items():
        assert _swap_side(a) == b and _swap_side(b) == a, a
    assert mirror_name("l_wrist") == "r_wrist" and ResolvedProfile  # the marker twin, for reference


def test_a_drawing_without_pelvis_and_neck_gets_them_derived_and_a_skeleton(sample_dir, tmp_path):
    """A CharacterGAN-like drawing (no pelvis, no neck): the pelvis is derived between the hips, the neck
    between the shoulders, and level 3 and the report work."""
    import json

    from celproxy.commands.solve import run_solve
    from celproxy.core.drawing import with_derived_markers
    from celproxy.io.drawing_json import read_drawing, write_drawing

    full = read_drawing(sample_dir / "drawing.json")
    keep = [m for m in full.markers if m not in ("pelvis", "neck", "spine", "chest")]
    from celproxy.core.drawing import DrawnSequence

    images = tuple(str(tmp_path / "frames" / Path(p).name) for p in full.images)
    seq = DrawnSequence(tuple(keep), full.points[:, [full.column(m) for m in keep]], full.image_size, full.fps,
                        images)
    derived, how = with_derived_markers(seq)
    assert how == {"pelvis": ("l_hip", "r_hip"), "neck": ("l_shoulder", "r_shoulder")}
    np.testing.assert_allclose(derived.points[:, derived.column("pelvis")],
                               (seq.points[:, seq.column("l_hip")] + seq.points[:, seq.column("r_hip")]) / 2)
    d = tmp_path / "frames"
    d.symlink_to(sample_dir / "frames")
    write_drawing(seq, tmp_path / "d.json")
    res, _, lines = run_solve(tmp_path / "d.json", sample_dir / "prior_walk_06_01.bvh", tmp_path / "out",
                              levels=("points", "volumes", "skeleton"))
    assert res.skeleton is not None and {"pelvis", "neck"} <= set(res.proxy.markers)
    assert any("pelvis between l_hip and r_hip" in ln for ln in lines)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["derived_markers"]["neck"] == ["l_shoulder", "r_shoulder"]
