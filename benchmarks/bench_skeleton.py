"""Speed and accuracy of level 3, the skeleton (issue: 200 frames under 0.5 s including the joint-angle
conversion), beside a baseline measured in the same run: the same objective with *exact*
(non-linearised) bone-length constraints, solved by scipy's least_squares frame by frame.

Run from the repository root:  python benchmarks/bench_skeleton.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from celproxy.config import SKELETON_WEIGHTS
from celproxy.core.camera import view_rotation
from celproxy.core.markers import UPPER_BODY
from celproxy.io.mocap import read_clip
from celproxy.pipeline import align_prior, sample_prior
from celproxy.proxies.skeleton import bone_lengths, markers_to_motion, pca_subspace, sample_motion, solve_skeleton_markers
from celproxy.synth import SynthOptions, make_scene

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"


def exact_baseline(xm, prior, view, names, lengths, w=SKELETON_WEIGHTS):
    """Same terms, bone lengths exact: ‖X₁ − X₂‖ = L, full space, Levenberg–Marquardt per frame."""
    R2 = view_rotation(*view)[:2]
    F, M = prior.shape[:2]
    pairs = list(lengths)
    out = np.empty_like(prior)
    for i in range(F):
        def res(x):
            X = x.reshape(M, 3)
            r_in = w.input * (X @ R2.T - xm[i]).ravel()
            r_pr = w.prior * (X - prior[i]).ravel()
            r_b = w.bone * np.array([np.linalg.norm(X[a] - X[b]) - lengths[(a, b)] for a, b in pairs])
            return np.concatenate([r_in, r_pr, r_b])
        out[i] = least_squares(res, prior[i].ravel(), method="lm").x.reshape(M, 3)
    return out


def main() -> None:
    truth = read_clip(MOCAP / "cmu-cc" / "cmu_07_03_walk.bvh")
    prior_clip = read_clip(MOCAP / "cmu-cc" / "cmu_07_12_brisk_walk.bvh")
    opts = SynthOptions(azimuth=90, elevation=5, fps=100, duration=2.0, image_size=(640, 480))
    sc, _ = make_scene(truth.markers(), truth.profile.markers, truth.motion.fps, opts)
    d = sc.drawing
    al = align_prior(d, prior_clip.markers(), prior_clip.profile.markers, prior_clip.motion.fps,
                     view=(sc.world_azimuth, 5.0), focal=sc.camera.K[0, 0, 0])
    names = al.markers
    cols = [prior_clip.profile.markers.index(m) for m in names]
    prior_all = prior_clip.markers()[:, cols]
    times = al.warp.prior_times
    X_prior = sample_prior(prior_all, times)
    lengths = bone_lengths(prior_all, names)
    F = d.n_frames
    print(f"{F} drawn frames x {len(names)} markers; prior {prior_clip.name}")

    def closed_form():
        sub = pca_subspace([prior_all], names.index("pelvis"), SKELETON_WEIGHTS.pca_dims)
        X = solve_skeleton_markers(al.modified_pose, X_prior, al.view, names, lengths, sub)
        motion = markers_to_motion(sample_motion(prior_clip.motion, times, d.fps), prior_clip.profile, names, X)
        return X, motion

    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        X, motion = closed_form()
        best = min(best, time.perf_counter() - t0)
    t0 = time.perf_counter()
    Xb = exact_baseline(al.modified_pose, X_prior, al.view, names, lengths)
    t_base = time.perf_counter() - t0

    # errors in the camera's frame (the estimated camera's world is the prior's), root-relative
    cam = al.camera.frames(F)
    truth_c = sc.camera.frames(F).to_camera(sc.points3d)
    p = names.index("pelvis")
    up = [i for i, m in enumerate(names) if m in UPPER_BODY]

    def err(Xw):
        Xc = cam.to_camera(Xw)
        e = np.linalg.norm((Xc - Xc[:, p:p + 1]) - (truth_c - truth_c[:, p:p + 1]), axis=-1)
        return np.sqrt((e ** 2).mean()), np.sqrt((e[:, up] ** 2).mean())

    fk = motion.markers(prior_clip.profile)[:, [prior_clip.profile.markers.index(m) for m in names]]
    bl = np.linalg.norm(np.diff(motion.joint_positions()[:, [0, 1]], axis=1), axis=-1)
    print(f"closed form (PCA {SKELETON_WEIGHTS.pca_dims}, linearised bones) + joint angles: {best * 1e3:7.1f} ms "
          f"(target < 500 ms: {'met' if best < 0.5 else 'NOT met'}); marker error RMS {err(fk)[0] * 100:.2f} cm, "
          f"upper body {err(fk)[1] * 100:.2f} cm (skeleton FK)")
    print(f"baseline (exact bones, least_squares, full space, markers only): {t_base * 1e3:7.1f} ms; marker error RMS "
          f"{err(Xb)[0] * 100:.2f} cm, upper body {err(Xb)[1] * 100:.2f} cm")
    print(f"prior alone: RMS {err(X_prior)[0] * 100:.2f} cm, upper body {err(X_prior)[1] * 100:.2f} cm; "
          f"speed-up {t_base / best:.1f}x; skeleton bone length spread {np.ptp(bl):.1e} m")


if __name__ == "__main__":
    main()
