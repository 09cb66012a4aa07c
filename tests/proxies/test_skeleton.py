"""Level 3, the skeleton: project with the scene generator, then recover (paper §3.4.3, Fig. 22)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import MOCAP

from celproxy.cli import main
from celproxy.core.markers import LOWER_BODY, UPPER_BODY
from celproxy.io.mocap import read_clip
from celproxy.pipeline import align_prior, solve_proxy
from celproxy.proxies.skeleton import pca_subspace
from celproxy.synth import SynthOptions, make_scene


@pytest.fixture(scope="module")
def scene(truth_clip):
    opts = SynthOptions(azimuth=90, elevation=5, duration=2.0, tracking=True, image_size=(640, 480))
    return make_scene(truth_clip.markers(), truth_clip.profile.markers, truth_clip.motion.fps, opts)[0]


def level3(scene, clip, **kw):
    d = scene.drawing
    al = align_prior(d, clip.markers(), clip.profile.markers, clip.motion.fps, camera=scene.camera)
    cols = [clip.profile.markers.index(m) for m in al.markers]
    res = solve_proxy(d, al, levels=("points", "skeleton"), prior_motion=clip.motion, prior_profile=clip.profile,
                      prior_markers=clip.markers()[:, cols], **kw)
    return al, res


def test_truth_as_prior_reproduces_the_markers(scene, truth_clip):
    al, res = level3(scene, truth_clip)
    e = np.linalg.norm(res.skeleton.markers - scene.points3d, axis=-1)
    rms = np.sqrt((e ** 2).mean())
    print(f"skeleton markers vs truth: RMS {rms * 100:.2f} cm, max {e.max() * 100:.2f} cm "
          f"(at {al.markers[np.unravel_index(e.argmax(), e.shape)[1]]})")
    # the 20-dimensional subspace and x^m's orthographic angles (of a perspective drawing) cost a little
    assert rms < 0.01 and np.median(e) < 0.005
    # the joint angles carry the prior's rig onto the solved markers
    gap = np.linalg.norm(res.skeleton.markers - res.skeleton.solved, axis=-1)
    print(f"skeleton joints vs solved markers: max {gap.max() * 100:.2f} cm")
    assert gap.max() < 0.01


def test_bone_lengths_fixed(scene, truth_clip):
    _, res = level3(scene, truth_clip)
    m = res.skeleton.motion
    pos = m.joint_positions()
    child = np.arange(1, m.skeleton.n_joints)
    lengths = np.linalg.norm(pos[:, child] - pos[:, m.skeleton.parents[child]], axis=-1)
    assert np.ptp(lengths, axis=0).max() < 1e-6
    np.testing.assert_allclose(lengths[0], m.skeleton.bone_lengths()[child], atol=1e-9)
    assert m.fps == scene.drawing.fps and m.n_frames == scene.drawing.n_frames


def _fig22(scene, **kw):
    """Prior = a walk by another actor: per-marker root-relative RMS (m) of the prior and of level 3,
    and the upper- and lower-body columns."""
    other = read_clip(MOCAP / "cmu-cc" / "cmu_07_12_brisk_walk.bvh")
    al, res = level3(scene, other, **kw)
    names = al.markers
    p = names.index("pelvis")

    def rms_per_marker(X):
        rel = (X - X[:, p:p + 1]) - (scene.points3d - scene.points3d[:, p:p + 1])
        return np.sqrt((np.linalg.norm(rel, axis=-1) ** 2).mean(axis=0))

    prior_err, proxy_err = rms_per_marker(al.prior_points), rms_per_marker(res.skeleton.markers)
    print("marker        prior   level 3  (root-relative RMS, cm)")
    for m, a, b in zip(names, prior_err, proxy_err):
        print(f"{m:12s} {a * 100:7.2f} {b * 100:7.2f}  {'upper' if m in UPPER_BODY else 'lower' if m in LOWER_BODY else ''}")
    up = [i for i, m in enumerate(names) if m in UPPER_BODY]
    lo = [i for i, m in enumerate(names) if m in LOWER_BODY]
    return prior_err, proxy_err, up, lo, res


def test_level3_follows_the_drawing_above_and_below_the_waist(scene):
    """Fig. 22, beyond the paper: with the drawing's bone lengths and every marker on its drawn ray,
    both the upper and the lower body come out better than the prior's."""
    prior_err, proxy_err, up, lo, res = _fig22(scene)
    assert proxy_err[up].mean() < 0.8 * prior_err[up].mean()
    assert proxy_err[lo].mean() < 0.8 * prior_err[lo].mean()
    assert res.skeleton.lengths is not None and (res.skeleton.contacts >= 0).any()


def test_pose_descriptor_helps_the_upper_body(scene):
    """Fig. 22 as in the paper (follow_drawing off: x^m and the prior's lengths): the upper-body error
    falls below the prior's, the lower body stays the prior's."""
    from dataclasses import replace

    from celproxy.config import SETTINGS

    paper = replace(SETTINGS, skeleton=replace(SETTINGS.skeleton, follow_drawing=False))
    prior_err, proxy_err, up, lo, res = _fig22(scene, settings=paper)
    assert proxy_err[up].mean() < 0.8 * prior_err[up].mean()
    assert abs(proxy_err[lo].mean() - prior_err[lo].mean()) < 0.25 * prior_err[lo].mean()
    assert res.skeleton.lengths is None


def test_pca_set_too_small_says_so(truth_clip):
    X = truth_clip.markers()[:8]
    sub = pca_subspace([X], truth_clip.profile.markers.index("pelvis"), 20)
    assert sub.basis.shape[1] == 7 and "supports only 7 dimensions" in sub.note
    full = pca_subspace([X], 0, None)
    assert full.basis.shape == (63, 63)


def test_solve_cli_writes_the_skeleton(sample_dir, tmp_path):
    out = tmp_path / "s"
    r = CliRunner().invoke(main, ["solve", str(sample_dir / "drawing.json"), "--prior", str(sample_dir / "prior_walk_06_01.bvh"),
                                  "--camera", str(sample_dir / "camera.json"), "--levels", "points,volumes,skeleton",
                                  "--pca-dims", "all", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "skeleton:" in r.output
    doc = json.loads((out / "proxy.json").read_text())
    assert doc["skeleton"] == "skeleton.bvh"
    from celproxy.io.bvh import read_bvh

    m, info = read_bvh(out / "skeleton.bvh")
    assert m.n_frames == 48 and info.units == "m"
    assert (out / "skeleton.glb").stat().st_size > 1000


def test_tree_elimination_is_the_dense_solve():
    """The leaves-first block elimination of the drawing-fitted solve gives the dense system's solution,
    for its own right-hand side and for loads at a few markers on a subset of the frames."""
    from celproxy.proxies.drawn_skeleton import _post_order, _TreeFactor

    rng = np.random.default_rng(3)
    F, M, root = 4, 6, 0
    parent = {1: 0, 2: 1, 3: 1, 4: 0, 5: 4}  # a tree below the root, every marker also tied to the root
    H = np.zeros((F, 3 * M, 3 * M))
    Hd, Hp, Hr = np.zeros((M, F, 3, 3)), {}, {}

    def block(i, j, B):
        H[:, 3 * i:3 * i + 3, 3 * j:3 * j + 3] += B
        if i != j:
            H[:, 3 * j:3 * j + 3, 3 * i:3 * i + 3] += np.swapaxes(B, -1, -2)

    for j in range(M):
        A = rng.normal(size=(F, 3, 3))
        D = A @ np.swapaxes(A, -1, -2) + 10 * np.eye(3)
        Hd[j] += D
        block(j, j, D)
    for j in range(1, M):
        B = rng.normal(size=(F, 3, 3))
        Hr[j] = B
        block(j, root, B)
        if parent[j] != root:
            B = rng.normal(size=(F, 3, 3))
            Hp[j] = B
            block(j, parent[j], B)
    g = rng.normal(size=(M, F, 3))
    fac = _TreeFactor(Hd.copy(), Hp, Hr, g.copy(), _post_order(M, root, parent), parent, root)
    dense = np.linalg.solve(H, g.transpose(1, 0, 2).reshape(F, -1, 1))[..., 0].reshape(F, M, 3)
    np.testing.assert_allclose(fac.solve(), dense.transpose(1, 0, 2), rtol=1e-9, atol=1e-9)
    frames = np.array([1, 3])
    loads = {5: rng.normal(size=(2, 3, 2)), 3: rng.normal(size=(2, 3, 2))}  # two right-hand sides at markers 3, 5
    full = np.zeros((2, 3 * M, 2))
    for j, L in loads.items():
        full[:, 3 * j:3 * j + 3] = L
    want = np.linalg.solve(H[frames], full).reshape(2, M, 3, 2)
    got = fac.solve_at(loads, frames)
    for j in range(M):
        np.testing.assert_allclose(got[j], want[:, j], rtol=1e-9, atol=1e-9)


def test_nearest_rotation_is_the_svds():
    """The polar iteration gives the SVD's nearest rotation, reflections and degenerate inputs included."""
    from celproxy.core.rotations import nearest_rotation

    rng = np.random.default_rng(5)
    M = rng.normal(size=(500, 3, 3))
    M[0] = np.diag([1.0, 1.0, 0.0])  # rank-deficient
    M[1] = -np.eye(3)  # a reflection
    U, _, Vt = np.linalg.svd(M)
    U[..., :, 2] *= np.sign(np.linalg.det(U @ Vt))[..., None]
    R = nearest_rotation(M)
    np.testing.assert_allclose(R[2:], (U @ Vt)[2:], atol=1e-10)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-10)
    assert (np.linalg.det(R) > 0.999).all()


def test_planted_feet_hold_still(scene):
    """Contacts from the prior (another actor's walk): during them the skeleton's feet hold still in
    the world (measured: 1.0 cm per frame at most, 0.2 cm on average, where the registered prior's
    slide up to 5.4 cm; what is left is the joint angles' gap to the solved markers)."""
    from celproxy.proxies.drawn_skeleton import foot_slide

    other = read_clip(MOCAP / "cmu-cc" / "cmu_07_12_brisk_walk.bvh")
    al, res = level3(scene, other)
    sk = res.skeleton
    slide = foot_slide(sk.markers, sk.contacts)
    print("planted feet:", slide, "prior's:", foot_slide(al.prior_points, sk.contacts),
          "level 1:", foot_slide(res.proxy.points, sk.contacts))
    prior = foot_slide(al.prior_points, sk.contacts)
    assert slide["pairs"] >= 10 and slide["max"] <= 0.015 and slide["mean"] <= 0.005
    assert slide["max"] < 0.5 * prior["max"] and slide["mean"] < 0.5 * prior["mean"]


def test_drawing_bone_lengths_pair_left_and_right_unless_they_differ():
    from celproxy.proxies.drawn_skeleton import drawing_bone_lengths

    names = ("pelvis", "l_knee", "r_knee")
    F = 5
    pts = np.zeros((F, 3, 3))
    pts[:, 1, 1] = -np.linspace(0.48, 0.52, F)  # l thigh: median 0.50
    pts[:, 2, 1] = -0.54  # r thigh 0.54: within 15 %
    drawn = np.zeros((F, 3, 2))
    drawn[0, 2] = np.nan  # a frame where the right knee is not drawn
    out = drawing_bone_lengths(pts, drawn, names, [(0, 1), (0, 2)], {(0, 1): 1.0, (0, 2): 1.0})
    assert out.lengths[(0, 1)] == out.lengths[(0, 2)] == pytest.approx(0.52)
    assert out.frames == {(0, 1): 5, (0, 2): 4} and out.symmetric == ("pelvis-l_knee",)
    pts[:, 2, 1] = -0.8  # clearly not symmetric: each keeps its own
    out = drawing_bone_lengths(pts, drawn, names, [(0, 1), (0, 2)], {(0, 1): 1.0, (0, 2): 1.0})
    assert out.lengths[(0, 1)] == pytest.approx(0.5) and out.lengths[(0, 2)] == pytest.approx(0.8)
    assert out.symmetric == ()


def test_drawing_fitted_markers_match_an_independent_least_squares(scene):
    """The closed form (Newton bone rows, the tree elimination, the planted points alternated) reaches
    the minimum that scipy's least_squares finds for the same objective written plainly: exact bone
    residuals |X_a − X_c| − L, each contact run's planted point an unknown of its own."""
    from scipy.optimize import least_squares

    from celproxy.config import SKELETON_WEIGHTS as W
    from celproxy.pipeline import align_prior
    from celproxy.proxies.drawn_skeleton import solve_markers_on_rays
    from celproxy.proxies.points import solve_attachment_points

    other = read_clip(MOCAP / "cmu-cc" / "cmu_07_12_brisk_walk.bvh")
    d = scene.drawing
    al = align_prior(d, other.markers(), other.profile.markers, other.motion.fps, camera=scene.camera)
    sl = slice(10, 22)  # 12 frames
    names = al.markers
    drawn = d.points[sl][:, [d.markers.index(m) for m in names]]
    cam = al.camera.frames(d.n_frames)
    cam = type(cam)(cam.K[sl], cam.R[sl], cam.t[sl], cam.image_size)
    prior = al.prior_points[sl]
    points = solve_attachment_points(drawn, cam, prior).points
    root = names.index("pelvis")
    segs = [(names.index(a), names.index(b)) for a, b in (("pelvis", "l_hip"), ("l_hip", "l_knee"), ("l_knee", "l_ankle"),
                                                          ("pelvis", "r_hip"), ("r_hip", "r_knee"), ("r_knee", "r_ankle"))]
    lengths = {(a, c): 1.05 * float(np.median(np.linalg.norm(points[:, a] - points[:, c], axis=-1))) for a, c in segs}
    contacts = np.full(drawn.shape[:2], -1)
    contacts[2:7, names.index("l_ankle")] = 0
    from dataclasses import replace

    weights = replace(W, bone_iterations=30)  # converged, to compare minima
    X = solve_markers_on_rays(drawn, cam, points, prior, root, lengths, contacts, weights)

    F, M = points.shape[:2]
    C = cam.centers()
    ray = np.einsum("fba,fmb->fma", cam.R, np.einsum("fab,fmb->fma", np.linalg.inv(cam.K),
                                                   np.concatenate([drawn, np.ones((F, M, 1))], -1)))
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    rho = prior - prior[:, root:root + 1]
    foot = names.index("l_ankle")

    def residuals(v):
        Y, q = v[:-3].reshape(F, M, 3), v[-3:]
        off = Y - C[:, None]
        along = (off * ray).sum(-1)
        perp = off - along[..., None] * ray
        r = [weights.ray * perp.ravel(), weights.depth * ((Y - points) * ray).sum(-1).ravel()]
        rel = Y - Y[:, root:root + 1]
        r.append(weights.pose * np.delete(rel - rho, root, axis=1).ravel())
        r += [weights.bone * (np.linalg.norm(Y[:, a] - Y[:, c], axis=-1) - L) for (a, c), L in lengths.items()]
        r.append(weights.contact * (Y[contacts[:, foot] >= 0, foot] - q).ravel())
        return np.concatenate(r)

    q0 = X[contacts[:, foot] >= 0, foot].mean(axis=0)
    ref = least_squares(residuals, np.concatenate([points.ravel(), points[contacts[:, foot] >= 0, foot].mean(0)]),
                        method="lm", xtol=1e-12, ftol=1e-12, max_nfev=20000)
    ours = np.concatenate([X.ravel(), q0])
    cost_ours, cost_ref = 0.5 * np.sum(residuals(ours) ** 2), ref.cost
    print(f"cost: ours {cost_ours:.6e}, least_squares {cost_ref:.6e}; markers differ by "
          f"{np.abs(X - ref.x[:-3].reshape(F, M, 3)).max() * 1000:.3f} mm at most")
    # the re-linearised bone rows converge linearly: on this registration 3e-6 above the minimum after 30
    # rounds, 2e-6 after 60 (measured); the markers then within half a millimetre of least_squares'
    assert cost_ours <= cost_ref * (1 + 1e-5) + 1e-12
    np.testing.assert_allclose(X, ref.x[:-3].reshape(F, M, 3), atol=5e-4)  # metres: half a millimetre


@pytest.mark.parametrize("clip_name", ["cmu-cc/cmu_07_12_brisk_walk.bvh", None])
def test_branch_offsets_follow_a_drawing_with_other_hips_and_shoulders(clip_name):
    """A character whose hips sit wider and lower and whose shoulders sit higher than the rig's (markers
    from the same motion on a rig with those offsets changed): the joint angles alone leave every
    chain below the pelvis and chest off by centimetres; with the branch offsets fitted, the skeleton's
    markers are the drawing's (the bundled sample's 100-joint rig too)."""
    from pathlib import Path

    from celproxy.core.motion import Motion
    from celproxy.core.skeleton import Skeleton
    from celproxy.proxies.skeleton import fit_branch_offsets, markers_to_motion

    if clip_name is None:
        import celproxy

        clip = read_clip(Path(celproxy.__file__).parent / "data" / "sample" / "prior_walk_06_01.bvh")
    else:
        clip = read_clip(MOCAP / clip_name)
    motion, prof = clip.motion.slice(0, 120), clip.profile
    names = prof.markers
    skel = motion.skeleton
    offsets = skel.offsets.copy()
    for m, change in (("l_hip", (1.4, 1.0, 1.0)), ("r_hip", (1.4, 1.0, 1.0)), ("l_shoulder", (1.0, 1.3, 1.0)),
                      ("r_shoulder", (1.0, 1.3, 1.0))):
        j = prof.joint_of(m)
        offsets[j] = offsets[j] * np.array(change) + np.array([0.0, -0.03 if "hip" in m else 0.03, 0.0])
    drawn_rig = Motion(motion.fps, Skeleton(skel.names, skel.parents, offsets, skel.end_sites), motion.root_translation,
                       motion.rotations, motion.joint_translations)
    X = drawn_rig.markers(prof)
    gap = lambda m: np.linalg.norm(m.markers(prof) - X, axis=-1)  # noqa: E731
    plain = gap(markers_to_motion(motion, prof, names, X))
    fitted = gap(markers_to_motion(fit_branch_offsets(motion, prof, names, X), prof, names, X))
    print(f"max gap: joint angles alone {plain.max() * 100:.1f} cm, branch offsets fitted {fitted.max() * 100:.2f} cm")
    assert plain.max() > 0.02
    assert fitted.max() < 0.2 * plain.max() and fitted.max() < 0.005


@pytest.mark.parametrize("clip_name", ["cmu-cgspeed/cmu_12_01_walk.bvh", "cmu-cc/cmu_07_12_brisk_walk.bvh"])
def test_joint_angles_follow_a_shrug_and_a_hip_sway_the_prior_does_not_make(clip_name, monkeypatch):
    """Markers of the prior's own rig whose clavicles shrug and whose hip joints sway frame by frame (up
    to 20°), which the base motion does not: the turn at the chest (Kabsch over neck and shoulders) or
    the pelvis cannot follow each child alone, so the first joint of each child's own path is aimed too,
    alternating with that turn; every marker is then reproduced to a few millimetres (on the cgspeed
    rig, clavicles and hip joints; on the cc rig, its clavicles, the neck's first joint aimed beside)."""
    from scipy.spatial.transform import Rotation

    import celproxy.proxies.skeleton as skeleton_module
    from celproxy.core.motion import Motion
    from celproxy.proxies.skeleton import _branch_bones, markers_to_motion

    clip = read_clip(MOCAP / clip_name)
    motion, prof = clip.motion.slice(0, 90), clip.profile
    names = prof.markers
    joint_of = {prof.joint_of(m): k for k, m in enumerate(names)}
    limbs = {joint_of[prof.joint_of(m)] for m in ("l_shoulder", "r_shoulder", "l_hip", "r_hip")}
    firsts = sorted({u for _, c, u in _branch_bones(motion.skeleton.parents, joint_of) if u != c and joint_of[c] in limbs})
    assert len(firsts) >= 2  # the clavicles, and the hip joints where the rig has them
    rot = motion.rotations.copy()
    phase = np.linspace(0, 2 * np.pi, motion.n_frames)
    for k, u in enumerate(firsts):
        turn = Rotation.from_rotvec(np.radians(20) * np.stack([np.sin(phase + k), np.cos(2 * phase + k),
                                                               0.5 * np.sin(3 * phase)], -1) / 1.5).as_matrix()
        rot[:, u] = rot[:, u] @ turn
    X = Motion(motion.fps, motion.skeleton, motion.root_translation, rot, motion.joint_translations).markers(prof)
    fk = markers_to_motion(motion, prof, names, X).markers(prof)
    gap = np.linalg.norm(fk - X, axis=-1)
    monkeypatch.setattr(skeleton_module, "_branch_bones", lambda *a: [])  # the turns at the branching joints alone
    plain = np.linalg.norm(markers_to_motion(motion, prof, names, X).markers(prof) - X, axis=-1)
    print(f"aimed joints {[motion.skeleton.names[u] for u in firsts]}: max gap {gap.max() * 1000:.1f} mm; "
          f"without aiming {plain.max() * 1000:.1f} mm")
    assert plain.max() > 0.02
    assert gap.max() < 0.005


def test_a_chest_turned_so_each_clavicle_reaches_its_shoulder(monkeypatch):
    """A ballet prior (CMU 05_14, a CC rig) on a drawn start-walk-stop (CMU 131_01, three-quarter view,
    camera known): the level-3 markers place the shoulders where the rig's chest, turned towards the
    directions of neck and shoulders, leaves a clavicle short of its shoulder by 8 cm. Turned instead so
    that each clavicle's root lies at its chain's length from its shoulder, the rig reproduces every
    marker within 6 cm (measured 4.9 cm; 8.2 cm turned by the directions)."""
    import celproxy.proxies.skeleton as skeleton_module
    from celproxy.evaluate.matrix import draw_truth

    data = MOCAP.parent
    scene = draw_truth(str(data), "cmu-cgspeed/cmu_131_01_mj_start_walk_stop.bvh", 45.0, start=0.0)  # from its standing start, as measured
    prior = read_clip(MOCAP / "cmu-cc" / "cmu_05_14_attitude_arabesque.bvh")
    al = align_prior(scene.drawing, prior.markers(), prior.profile.markers, prior.motion.fps, camera=scene.camera)
    cols = [prior.profile.markers.index(m) for m in al.markers]

    def gap() -> float:
        res = solve_proxy(scene.drawing, al, levels=("points", "skeleton"), prior_motion=prior.motion,
                          prior_profile=prior.profile, prior_markers=prior.markers()[:, cols])
        return float(np.linalg.norm(res.skeleton.markers - res.skeleton.solved, axis=-1).max())

    reach = gap()
    monkeypatch.setattr(skeleton_module, "_turn_to_reach", lambda v, u, *rest: skeleton_module._align(v, u))
    directions = gap()
    print(f"the rig's markers off the solved ones: {reach * 100:.1f} cm; turned by the directions {directions * 100:.1f} cm")
    assert reach < 0.06
    assert directions > reach + 0.02
