"""Speed of the level-1 (attachment points) and level-2 (collision volumes) solves.

Issue: levels 1 and 2 for 200 frames × 20 markers under 0.2 s; the solve time for 200, 2,000 and
20,000 frames, to show it grows linearly; beside a baseline in the same run: the same system solved
densely with numpy (marker by marker, since one marker's trajectory decouples from the others).

Run from the repository root:  python benchmarks/bench_levels.py
"""

from __future__ import annotations

import time

import numpy as np

from celproxy.core.camera import Camera, intrinsics, look_at
from celproxy.core.markers import LIMBS, MARKERS
from celproxy.evaluate.speed import dense_level1  # the dense baseline, shared with celproxy evaluate
from celproxy.proxies.points import solve_attachment_points
from celproxy.proxies.volumes import solve_volumes

NAMES = MARKERS[:20]


def scene(F: int, rng: np.random.Generator):
    """Smooth random 3D marker paths seen by a static camera; noisy 2D markers; limb boxes."""
    t = np.arange(F) / 24.0
    base = rng.normal(size=(len(NAMES), 3)) * [0.3, 0.5, 0.2] + [0, 1.0, 0]
    X = base[None] + 0.1 * np.sin(2 * np.pi * (t[:, None, None] * rng.uniform(0.3, 1.5, (1, len(NAMES), 3)) + rng.uniform(0, 1, (1, len(NAMES), 3))))
    R, tt = look_at(np.array([0.0, 1.2, 6.0]), np.array([0.0, 1.0, 0.0]))
    cam = Camera(intrinsics(900, (640, 480)), R, tt, (640, 480))
    x = cam.frames(F).project(X) + rng.normal(0, 0.5, (F, len(NAMES), 2))
    prior = X + rng.normal(0, 0.02, X.shape)
    quads = {}
    for limb in LIMBS:
        if limb.start in NAMES and limb.end in NAMES:
            a, b = x[:, NAMES.index(limb.start)], x[:, NAMES.index(limb.end)]
            u = (b - a) / np.maximum(np.linalg.norm(b - a, axis=-1, keepdims=True), 1e-9)
            p = np.stack([-u[:, 1], u[:, 0]], -1) * 8
            quads[limb.name] = (np.stack([a + p, b + p, b - p, a - p], 1), ["box"] * F)
    return x, cam, prior, quads


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"{'frames':>7} {'level 1':>10} {'level 2':>10} {'1+2':>10} {'per frame':>12} {'dense numpy':>12} {'speed-up':>9}")
    base = None
    for F in (200, 2000, 20000):
        x, cam, prior, quads = scene(F, rng)
        best1 = best2 = np.inf
        for _ in range(3 if F <= 2000 else 1):
            t0 = time.perf_counter()
            ap = solve_attachment_points(x, cam, prior)
            t1 = time.perf_counter()
            solve_volumes(ap.points, NAMES, cam, quads)
            t2 = time.perf_counter()
            best1, best2 = min(best1, t1 - t0), min(best2, t2 - t1)
        total = best1 + best2
        dense, dense_points = dense_level1(x, cam, prior) if F <= 200 else (None, None)
        base = base or total / F
        dense_s = f"{dense * 1e3:10.1f}ms" if dense is not None else "   (skipped)"
        speed = f"{dense / best1:8.1f}x" if dense is not None else "        -"
        print(f"{F:7d} {best1 * 1e3:8.1f}ms {best2 * 1e3:8.1f}ms {total * 1e3:8.1f}ms {total / F * 1e6:9.1f}µs/f {dense_s} {speed}")
        if dense_points is not None:
            print(f"        largest difference from the dense least squares: {np.abs(ap.points - dense_points).max():.2e} m")
        if F == 200:
            print(f"        200 frames x 20 markers, levels 1+2: {total * 1e3:.1f} ms (target < 200 ms: {'met' if total < 0.2 else 'NOT met'})")
    print("per-frame cost roughly constant from 200 to 20,000 frames = linear growth; the dense baseline "
          "runs at 200 frames only (its cost grows with the cube of the frames: 8,000 unknowns per marker at 2,000).")


if __name__ == "__main__":
    main()
