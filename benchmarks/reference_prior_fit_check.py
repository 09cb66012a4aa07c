"""Check the independent reference solver (benchmarks/reference_prior_fit.py) on synthetic scenes.

Run from the repository root:  python benchmarks/reference_prior_fit_check.py
For two truth walks seen at azimuth 90 and 45 (elevation 5, tracking camera, 48 frames at 24 fps)
and a set of priors (other walks, the truth itself, two jumping clips), prints the mean camera-space
depth error |z - z_true| over all markers and frames, the mirrored flag, the fitted scale, the
reprojection RMS, the vertical shift the solver applied to a prior whose feet never come near its floor, and the wall time of each fit. celproxy is used only to load clips and generate the scenes.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reference_prior_fit import reference_fit  # noqa: E402

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"
TRUTHS = ["cmu-cc/cmu_07_03_walk.bvh", "cmu-cgspeed/cmu_12_01_walk.bvh"]
VIEWS = [90.0, 45.0]
OTHER_WALKS = ["cmu-cc/cmu_06_01_walk.bvh", "cmu-cc/cmu_07_12_brisk_walk.bvh", "cmu-cgspeed/cmu_16_11_walk_veer_left.bvh"]
JUMPS = ["cmu-cgspeed/cmu_01_01_forward_jumps.bvh", "cmu-cgspeed/cmu_131_03_mj_start_hop_stop.bvh"]


def load(path: str):
    from celproxy.io.mocap import read_clip
    clip = read_clip(MOCAP / path)
    return clip.markers(), tuple(clip.profile.markers), float(clip.motion.fps)


def make_case(truth: str, view: float):
    from celproxy.synth import SynthOptions, make_scene
    markers, names, fps = load(truth)
    opts = SynthOptions(azimuth=view, elevation=5.0, fps=24.0, duration=2.0, image_size=(640, 480), tracking=True)
    scene, _ = make_scene(markers, names, fps, opts)
    F = scene.drawing.points.shape[0]
    cam = scene.camera.frames(F)
    return scene, np.asarray(cam.K), np.asarray(cam.R), np.asarray(cam.t)


def depth(X, R, t):
    return (np.einsum("fij,fmj->fmi", R, X) + t[:, None, :])[..., 2]


def main() -> None:
    priors = {p: load(p) for p in OTHER_WALKS + TRUTHS + JUMPS}
    rows = []
    print(f"{'truth':<16} {'view':>4}  {'prior':<30} {'mean|dz| m':>10} {'mirrored':>8} {'scale':>6} "
          f"{'rms px':>7} {'y shift m':>9} {'wall s':>6}")
    for truth in TRUTHS:
        for view in VIEWS:
            scene, K, R, t = make_case(truth, view)
            dnames = tuple(scene.drawing.markers)
            drawn = np.asarray(scene.drawing.points, float)
            z_true = depth(np.asarray(scene.points3d, float), R, t)
            for pname in OTHER_WALKS + [truth] + JUMPS:
                pm, pnames, pfps = priors[pname]
                cols = [pnames.index(n) for n in dnames]   # match the prior's columns by name
                prior = pm[:, cols]
                t0 = time.perf_counter()
                out = reference_fit(drawn, K, R, t, prior, pfps, 24.0, dnames)
                wall = time.perf_counter() - t0
                err = float(np.abs(depth(out["points"], R, t) - z_true).mean())
                tag = "(truth)" if pname == truth else ""
                rows.append((truth, view, pname, err, wall))
                print(f"{Path(truth).stem:<16} {view:>4.0f}  {Path(pname).stem + ' ' + tag:<30} {err:>10.4f} "
                      f"{str(out['mirrored']):>8} {out['scale']:>6.3f} {out['rms_px']:>7.2f} {out.get('floor_shift', 0.0):>9.3f} {wall:>6.2f}", flush=True)
    same = [r[3] for r in rows if r[0] == r[2]]
    walks = [r[3] for r in rows if r[2] in OTHER_WALKS]
    print(f"truth as prior: max {max(same):.4f} m (target < 0.01); other walks: max {max(walks):.4f} m, "
          f"mean {np.mean(walks):.4f} m (target well below 0.2); slowest fit {max(r[4] for r in rows):.2f} s")


if __name__ == "__main__":
    main()
