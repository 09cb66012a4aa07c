"""Levels 1 and 2: project with the scene generator, then recover (known camera)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from click.testing import CliRunner

from celproxy.cli import main
from celproxy.config import DEFAULT_LIMB_RADII
from celproxy.core.markers import LIMBS
from celproxy.pipeline import align_prior, solve_proxy
from celproxy.synth import SynthOptions, make_scene


@pytest.fixture(scope="module", params=[False, True], ids=["static", "tracking"])
def scene(request, truth_clip):
    opts = SynthOptions(azimuth=90, elevation=5, duration=2.0, tracking=request.param, image_size=(640, 480))
    return make_scene(truth_clip.markers(), truth_clip.profile.markers, truth_clip.motion.fps, opts)


def aligned(scene, clip):
    d = scene.drawing
    return align_prior(d, clip.markers(), clip.profile.markers, clip.motion.fps, camera=scene.camera)


def test_truth_as_prior_recovers_points(scene, truth_clip):
    sc, _ = scene
    al = aligned(sc, truth_clip)
    res = solve_proxy(sc.drawing, al, levels=("points",))
    e = np.linalg.norm(res.proxy.points - sc.points3d, axis=-1)
    rms = np.sqrt(np.mean(e ** 2))
    print(f"3D error: RMS {rms * 1000:.2f} mm, median {np.median(e) * 1000:.2f} mm, max {e.max() * 1000:.2f} mm")
    assert rms < 0.001
    assert np.nanmax(res.reprojection_px) <= 0.01


def test_other_walk_prior_reprojects_exactly(scene, other_walk):
    sc, _ = scene
    al = aligned(sc, other_walk)
    res = solve_proxy(sc.drawing, al, levels=("points",))
    cam = sc.camera.frames(sc.drawing.n_frames)
    dz = np.abs(cam.depth(res.proxy.points) - sc.depth).mean()
    dz_prior = np.abs(cam.depth(al.prior_points) - sc.depth).mean()
    print(f"reprojection max {np.nanmax(res.reprojection_px):.5f} px; depth error {dz:.3f} m (the registered prior's: {dz_prior:.3f} m)")
    assert np.nanmax(res.reprojection_px) <= 0.01
    assert abs(dz - dz_prior) < 0.02  # level 1 takes its depth from the prior


def test_missing_markers_give_full_smooth_trajectories(scene, truth_clip):
    sc, _ = scene
    rng = np.random.default_rng(7)
    pts = sc.drawing.points.copy()
    drop = rng.random(pts.shape[:2]) < 0.2
    pts[drop] = np.nan
    d = replace(sc.drawing, points=pts)
    al = align_prior(d, truth_clip.markers(), truth_clip.profile.markers, truth_clip.motion.fps, camera=sc.camera)
    res = solve_proxy(d, al, levels=("points",))
    P = res.proxy.points
    assert np.isfinite(P).all()
    assert np.array_equal(res.proxy.filled, drop)
    acc = np.linalg.norm(np.diff(P, 2, axis=0), axis=-1)
    acc_true = np.linalg.norm(np.diff(sc.points3d, 2, axis=0), axis=-1)
    assert acc.max() < 2 * acc_true.max() + 0.01  # no jumps where markers are missing
    e = np.linalg.norm(P - sc.points3d, axis=-1)
    print(f"with 20% dropped: filled markers err mean {e[drop].mean() * 1000:.1f} mm, drawn {e[~drop].mean() * 1000:.1f} mm")
    assert e[drop].mean() < 0.03
    assert np.nanmax(res.reprojection_px[~drop]) <= 0.01
    assert any("filled from the prior" in w for w in res.warnings)


def true_boxes(sc, names):
    """Quadrilaterals p1 p2 p3 p4 around each limb, from the generator's radii and depths."""
    d = sc.drawing
    f = sc.camera.K[0, 0, 0]
    boxes = {}
    for limb in LIMBS:
        a, b = names.index(limb.start), names.index(limb.end)
        A, B = d.points[:, a], d.points[:, b]
        u = (B - A) / np.linalg.norm(B - A, axis=-1, keepdims=True)
        perp = np.stack([-u[:, 1], u[:, 0]], -1)
        r1, r2 = DEFAULT_LIMB_RADII[limb.name]
        ra = (f * r1 / sc.depth[:, a])[:, None]
        rb = (f * r2 / sc.depth[:, b])[:, None]
        boxes[limb.name] = np.stack([A + perp * ra, B + perp * rb, B - perp * rb, A - perp * ra], axis=1)
    return boxes


def test_volumes_from_boxes_recover_radii(scene, truth_clip):
    sc, _ = scene
    names = sc.drawing.markers
    d = replace(sc.drawing, boxes=true_boxes(sc, names))
    al = aligned(sc, truth_clip)
    res = solve_proxy(d, al, levels=("points", "volumes"))
    vols = {v.name: v for v in res.proxy.volumes}
    assert set(vols) == {l.name for l in LIMBS}
    for name, v in vols.items():
        assert set(v.source) == {"box"}
        np.testing.assert_allclose(v.radius, np.broadcast_to(DEFAULT_LIMB_RADII[name], v.radius.shape), rtol=0.02)
    spheres = {s.marker: s.radius for s in res.proxy.spheres}
    np.testing.assert_allclose(spheres["l_elbow"], max(DEFAULT_LIMB_RADII["l_upper_arm"][1], DEFAULT_LIMB_RADII["l_forearm"][0]), rtol=0.02)


def test_volumes_without_images_use_defaults_and_say_so(scene, truth_clip):
    sc, _ = scene
    al = aligned(sc, truth_clip)
    res = solve_proxy(sc.drawing, al, levels=("points", "volumes"))
    assert all(set(v.source) == {"default"} for v in res.proxy.volumes)
    assert any("default radii" in w for w in res.warnings)


def test_solve_cli_writes_everything(sample_dir, tmp_path):
    out = tmp_path / "solve"
    r = CliRunner().invoke(main, ["solve", str(sample_dir / "drawing.json"), "--prior", str(sample_dir / "prior_walk_06_01.bvh"),
                                  "--camera", str(sample_dir / "camera.json"), "--points", "l_wrist,r_ankle", "-o", str(out)])
    assert r.exit_code == 0, r.output
    for name in ("proxy.json", "camera.json", "alignment.json", "report.json", "report.txt", "proxy.glb", "proxy.usdc"):
        assert (out / name).exists(), name
    doc = json.loads((out / "proxy.json").read_text())
    assert doc["format"] == "celproxy.proxy" and doc["version"] == 1
    assert doc["cameras"]["format"] == "celproxy.camera" and len(doc["cameras"]["frames"]) == 48
    assert len(doc["points"]) == 48 and len(doc["prior_frames"]) == 48
    k = doc["markers"].index("l_wrist")
    j = doc["markers"].index("head")
    assert all(fr[k] is not None and len(fr[k]) == 3 for fr in doc["points"])
    assert all(fr[j] is None for fr in doc["points"])  # not asked for
    assert {v["name"] for v in doc["volumes"]} >= {"l_forearm", "torso"} and doc["spheres"]
    assert all(len(v["radius"]) == 48 for v in doc["volumes"])
    report = json.loads((out / "report.json").read_text())
    assert report["reprojection"]["max_px"] <= 0.01
    assert set(report["reprojection"]["per_marker"]) == set(doc["markers"])


@pytest.mark.parametrize("args, match", [
    (["--levels", "points,skeleton", "--pca-dims", "zero"], "expected a whole number or 'all'"),
    (["--levels", "points,clouds"], "unknown level"),
    (["--points", "l_wrist,l_nose"], "--points names markers"),
])
def test_solve_cli_bad_options(sample_dir, tmp_path, args, match):
    out = tmp_path / "o"
    r = CliRunner().invoke(main, ["solve", str(sample_dir / "drawing.json"), "--prior", str(sample_dir / "prior_walk_06_01.bvh"),
                                  "--camera", str(sample_dir / "camera.json"), "-o", str(out)] + args)
    assert r.exit_code == 2 and match in r.output and not out.exists()
