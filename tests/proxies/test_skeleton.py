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


def test_pose_descriptor_helps_the_upper_body(scene):
    """Fig. 22: prior = a walk by another actor; upper-body error falls below the prior's, lower stays."""
    other = read_clip(MOCAP / "cmu-cc" / "cmu_07_12_brisk_walk.bvh")
    al, res = level3(scene, other)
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
    assert proxy_err[up].mean() < 0.8 * prior_err[up].mean()
    assert abs(proxy_err[lo].mean() - prior_err[lo].mean()) < 0.25 * prior_err[lo].mean()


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
