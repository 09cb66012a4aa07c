"""The view search under a known camera, held out from the prior × truth matrix: the camera's own
elevation (``celproxy.pipeline.camera_elevation``, only the azimuth searched, as ``align_prior`` does)
beside the full azimuth × elevation grid (the search before), on the same drawings in the same run.

    python benchmarks/bench_view_elevation.py

The matrix draws every truth at 5° from a tracking camera; here the views, elevations (−5° to 40°),
static cameras and marker noise are ones it never uses, and each prior is another subject's walk.
Prints, per case, the mean depth error (m), reprojection RMS (px), fit time (s, one BLAS thread) and the
view's elevation for each search; writes nothing.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

import celproxy.pipeline as pipeline
from celproxy.config import REGISTRATION_WEIGHTS
from celproxy.io.mocap import read_clip
from celproxy.prior.register import floor_shift
from celproxy.synth import SynthOptions, make_scene

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "mocap"

#: (truth, azimuth, elevation, tracking camera, noise px, prior)
CASES = (("cmu-cc/cmu_07_12_brisk_walk.bvh", 135, 12, True, 0.0, "cmu-cgspeed/cmu_12_01_walk.bvh"),
         ("cmu-cc/cmu_07_12_brisk_walk.bvh", 20, 20, False, 1.5, "cmu-cc/cmu_06_01_walk.bvh"),
         ("cmu-cgspeed/cmu_12_01_walk.bvh", 160, 8, True, 1.0, "cmu-cc/cmu_07_03_walk.bvh"),
         ("cmu-cgspeed/cmu_16_11_walk_veer_left.bvh", -60, 30, False, 0.0, "cmu-cc/cmu_07_12_brisk_walk.bvh"),
         ("cmu-cc/cmu_06_01_walk.bvh", -110, -5, True, 1.0, "cmu-cgspeed/cmu_16_11_walk_veer_left.bvh"),
         ("cmu-cc/cmu_07_03_walk.bvh", 70, 40, True, 0.0, "cmu-cgspeed/cmu_12_01_walk.bvh"))


def main() -> None:
    camera_elevation_search = pipeline.search_view

    def full_grid(*args, **kwargs):  # the search before: every elevation of the default grid
        kwargs.pop("elevations", None)
        return camera_elevation_search(*args, **kwargs)

    print("truth, view, camera, noise <- prior: depth error, reprojection, fit time, view elevation")
    ratios = []
    with threadpool_limits(1):
        for truth, az, el, tracking, noise, prior in CASES:
            t, p = read_clip(DATA / truth), read_clip(DATA / prior)
            markers, names = t.markers(), t.profile.markers
            drawn = markers[:int(2.2 * t.motion.fps)]
            markers = markers + np.array([0.0, floor_shift(drawn, names, REGISTRATION_WEIGHTS.floor_band), 0.0])
            opts = SynthOptions(azimuth=az, elevation=el, duration=2.0, tracking=tracking, noise_px=noise)
            scene = make_scene(markers, names, t.motion.fps, opts)[0]
            d, F = scene.drawing, scene.drawing.n_frames
            parts, seconds = [], []
            for label, search in (("camera's elevation", camera_elevation_search), ("full grid", full_grid)):
                pipeline.search_view = search
                try:
                    t0 = time.perf_counter()
                    al = pipeline.align_prior(d, p.markers(), p.profile.markers, p.motion.fps, camera=scene.camera)
                    seconds.append(time.perf_counter() - t0)
                finally:
                    pipeline.search_view = camera_elevation_search
                cols = [d.markers.index(m) for m in al.markers]
                cam = scene.camera.frames(F)
                dz = cam.to_camera(al.prior_points)[..., 2] - cam.to_camera(scene.points3d[:, cols])[..., 2]
                parts.append(f"{label} {np.abs(dz).mean():.3f} m, {al.rms_px:.1f} px, {seconds[-1]:.2f} s, "
                             f"el {al.view[1]:.1f}°{' mirrored' if al.mirrored else ''}")
            ratios.append(seconds[1] / seconds[0])
            print(f"{Path(truth).stem} @{az}° el {el}° {'tracking' if tracking else 'static'} noise {noise:g} px <- "
                  f"{Path(prior).stem}: " + " | ".join(parts), flush=True)
    print(f"the camera's elevation is {np.median(ratios):.2f}x faster (median over {len(ratios)} cases)")


if __name__ == "__main__":
    main()
