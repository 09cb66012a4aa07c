"""Speed of the prior-and-camera steps (issue: DTW + camera estimation, 200 drawn frames × 20 markers
against a 600-frame prior, under 1 s), beside baselines measured in the same run.

Run from the repository root:  python benchmarks/bench_prior.py
Baselines: DTW in pure numpy (row by row), and the camera solved frame by frame (no sparse
whole-sequence solve). Timings are the best of several repeats (the machine is shared and noisy).
"""

from __future__ import annotations

from pathlib import Path

from celproxy.camera.estimate import estimate_camera
from celproxy.core.camera import view_rotation
from celproxy.evaluate.speed import best_of, numpy_dtw  # the baselines, shared with celproxy evaluate
from celproxy.io.mocap import read_clip
from celproxy.pipeline import align_prior, sample_prior
from celproxy.prior.timewarp import PRIOR_OVERSAMPLING, fill_gaps, normalised_pose, resample, time_warp
from celproxy.synth import SynthOptions, make_scene

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"


def main() -> None:
    src = read_clip(MOCAP / "cmu-cgspeed" / "cmu_01_01_forward_jumps.bvh")
    prior_clip = read_clip(MOCAP / "cmu-cgspeed" / "cmu_131_03_mj_start_hop_stop.bvh")
    names = src.profile.markers[:-1]  # 20 markers
    keep = list(range(20))
    opts = SynthOptions(azimuth=70, elevation=10, fps=24, duration=200 / 24 + 1e-6, image_size=(640, 480), tracking=True)
    scene, _ = make_scene(src.markers()[:, keep], names, src.motion.fps, opts)
    d = scene.drawing
    prior = prior_clip.markers()[:600, keep]
    F, M, N = d.n_frames, d.points.shape[1], prior.shape[0]
    print(f"drawing: {F} frames x {M} markers at {d.fps:g} fps; prior: {N} frames at {prior_clip.motion.fps:g} fps")
    view = (float(scene.world_azimuth), 10.0)
    R = view_rotation(*view)

    t_dtw, warp = best_of(lambda: time_warp(d.points, d.fps, prior @ R[:2].T, prior_clip.motion.fps))
    fd = normalised_pose(fill_gaps(d.points)).reshape(F, -1)
    p, _ = resample(prior @ R[:2].T, prior_clip.motion.fps, d.fps * PRIOR_OVERSAMPLING)
    fp = normalised_pose(p).reshape(len(p), -1)
    t_np, _ = best_of(lambda: numpy_dtw(fd, fp), repeats=1)
    pts = sample_prior(prior, warp.prior_times)
    t_cam, est = best_of(lambda: estimate_camera(d.points, pts, d.image_size, view))
    t_cam_ff, est_ff = best_of(lambda: estimate_camera(d.points, pts, d.image_size, view, whole_sequence=False), repeats=1)
    t_all, al = best_of(lambda: align_prior(d, prior, names, prior_clip.motion.fps), repeats=1)

    print(f"DTW (dtaidistance, C):          {t_dtw * 1e3:8.1f} ms   | pure numpy DTW baseline {t_np * 1e3:9.1f} ms  "
          f"-> {t_np / t_dtw:6.1f}x faster")
    print(f"camera, whole sequence (sparse): {t_cam * 1e3:8.1f} ms   | frame by frame baseline {t_cam_ff * 1e3:9.1f} ms  "
          f"-> {t_cam_ff / t_cam:6.1f}x faster  (RMS {est.rms_px:.2f} px vs {est_ff.rms_px:.2f} px)")
    total = t_dtw + t_cam
    print(f"DTW + camera estimation:         {total * 1e3:8.1f} ms   (target < 1000 ms: {'met' if total < 1 else 'NOT met'}); "
          f"baselines together {(t_np + t_cam_ff) * 1e3:.1f} ms -> {(t_np + t_cam_ff) / total:.1f}x")
    print(f"the whole align_prior (view search over {al.view_search.evaluated} views, re-timing, refinement): "
          f"{t_all * 1e3:.0f} ms, reprojection RMS {al.rms_px:.2f} px")


if __name__ == "__main__":
    main()
