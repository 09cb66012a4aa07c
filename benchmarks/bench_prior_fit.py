"""The prior × truth matrix (issue 13): every shared walk of another subject drawn as truth, against every
other shared clip as prior, with the camera known and with it estimated; the worst cells, the checks of
the issue, and the speed beside celproxy's fit as it was before (``legacy_prior``) and beside the
independent reference solver (``reference_prior_fit.py``), all measured in this run.

    python benchmarks/bench_prior_fit.py [--quick] [--workers 2] [--modes known,estimated] [--no-speed]

Prints tables; writes nothing. A cell: ``celproxy.synth`` draws the truth clip (48 frames at 24 fps, 640×480,
elevation 5°, a tracking camera framing the character, about 4.5 m away) from the side (90°) or three
quarters (45°); the prior is fitted (``celproxy.pipeline.align_prior``, the view searched) and its depth
compared with the truth in camera coordinates (mean |z − z_true| over every marker and frame, metres).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from celproxy.evaluate.matrix import TRUTHS, draw_truth, matrix_lines, run_matrix, summarize

HERE = Path(__file__).resolve().parent
DATA_DIR = HERE.parent.parent / "shared" / "data"
DATA = DATA_DIR / "mocap"


def print_matrix(rows: list[dict], mode: str) -> dict:
    s = summarize(rows)
    print(f"\n## depth error (m), camera {mode} (m after a number: the mirrored prior was chosen)")
    print("\n".join(matrix_lines(rows, markdown=False)))
    w = s["worst"]
    if w:
        print(f"worst cell: {w['depth']:.3f} m — truth {w['truth']} at {w['view']:g}°, prior {w['prior']}")
    print(f"cells {s['cells']}, failed {len(s['failed'])}; mean {s['mean']:.3f} m; walks by another subject max "
          f"{s['walks_max']:.3f} m; jumps/hop/shuffle max {s['jumpy_max']:.3f} m; mirrored chosen in {s['mirrored']}; "
          f"time warps that collapsed (>1 s drawn onto < a third): {s['collapsed']}; align median "
          f"{s['seconds_median']:.2f} s")
    if s["wrist_gap_max"] is not None:
        print(f"skeleton left wrist vs level-1 left wrist: max {s['wrist_gap_max'] * 100:.1f} cm over every frame of "
              "every cell")
        for r in s["wrist_over"]:
            print(f"  above 15 cm: {r['truth']} {r['view']:g}° {r['prior']}: {r['wrist_gap'] * 100:.1f} cm; at that "
                  f"frame level 1 {r['wrist_gap_level1'] * 100:.0f} cm and level 3 {r['wrist_gap_level3'] * 100:.0f} cm "
                  "from the true wrist")
    for r in s["failed"]:
        print(f"  failed: {r['truth']} {r['view']:g}° {r['prior']}: {r['error']}")
    return s


def speed(repeats: int = 3) -> None:
    """A 48-frame drawing, the known camera and the estimated one: this celproxy, its fit before issue 13 and
    the independent reference, on the same inputs, in this run; and the wall time of the command."""
    sys.path.insert(0, str(HERE))
    from legacy_prior.pipeline import align_prior as legacy_align
    from reference_prior_fit import reference_fit
    from threadpoolctl import threadpool_limits

    from celproxy.io.mocap import read_clip
    from celproxy.pipeline import align_prior, solve_proxy

    truth, prior_path, view = "cmu-cc/cmu_07_03_walk.bvh", "cmu-cc/cmu_06_01_walk.bvh", 90.0
    scene = draw_truth(str(DATA_DIR), truth, view)
    d = scene.drawing
    F = d.n_frames
    p = read_clip(DATA / prior_path)
    print(f"\n## speed: a {F}-frame drawing ({truth} at {view:g}°), prior {prior_path}; median of {repeats}, "
          "one BLAS thread")

    def depth_of(points, camera, names):
        cols = [d.markers.index(m) for m in names]
        tc = scene.camera.frames(F).to_camera(scene.points3d[:, cols])
        return float(np.abs(camera.frames(F).to_camera(points)[..., 2] - tc[..., 2]).mean())

    rows = []
    for mode in ("known", "estimated"):
        kw = {"camera": scene.camera} if mode == "known" else {"focal": float(scene.camera.K[0, 0, 0])}
        for label, fn in (("celproxy", align_prior), ("before issue 13", legacy_align)):
            times, depth = [], None
            for _ in range(repeats):
                with threadpool_limits(1):
                    t0 = time.perf_counter()
                    extra = {"prior_root": p.motion.root_translation} if fn is legacy_align else {}
                    al = fn(d, p.markers(), p.profile.markers, p.motion.fps, **kw, **extra)
                    solve_proxy(d, al, levels=("points",))
                    times.append(time.perf_counter() - t0)
                depth = depth_of(al.prior_points, al.camera, al.markers)
            rows.append((mode, label, float(np.median(times)), depth))
        if mode == "known":
            names = [m for m in d.markers if m in p.profile.markers]
            dc = [d.markers.index(m) for m in names]
            pc = [p.profile.markers.index(m) for m in names]
            cam = scene.camera.frames(F)
            times = []
            for _ in range(repeats):
                with threadpool_limits(1):
                    t0 = time.perf_counter()
                    ref = reference_fit(d.points[:, dc], cam.K, cam.R, cam.t, p.markers()[:, pc], p.motion.fps, d.fps,
                                        names)
                    times.append(time.perf_counter() - t0)
            tc = scene.camera.frames(F).to_camera(scene.points3d[:, dc])
            rows.append((mode, "reference (independent)", float(np.median(times)),
                         float(np.abs(cam.to_camera(ref["points"])[..., 2] - tc[..., 2]).mean())))
    base = {m: t for m, lab, t, _ in rows if lab == "before issue 13"}
    print(f"{'camera':10s} {'solver':26s} {'seconds':>8s} {'vs before':>10s} {'depth m':>8s}")
    for mode, label, t, dep in rows:
        print(f"{mode:10s} {label:26s} {t:8.2f} {base[mode] / t:9.1f}x {dep:8.3f}")
    # the command a user runs, wall time from a fresh process (Python start-up and imports included)
    with tempfile.TemporaryDirectory() as tmp:
        from celproxy.io.camera_json import write_camera
        from celproxy.io.drawing_json import write_drawing

        write_drawing(d, Path(tmp) / "d.json")
        write_camera(scene.camera, Path(tmp) / "c.json")
        for mode, extra in (("known", ["--camera", str(Path(tmp) / "c.json")]),
                            ("estimated", ["--focal", str(float(scene.camera.K[0, 0, 0]))])):
            walls = []
            for k in range(repeats):
                t0 = time.perf_counter()
                r = subprocess.run([sys.executable, "-m", "celproxy.cli", "solve", str(Path(tmp) / "d.json"), "--prior",
                                    str(DATA / prior_path), "--levels", "points", "-o", str(Path(tmp) / f"out{k}"),
                                    *extra], capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
                walls.append(time.perf_counter() - t0)
                if r.returncode:
                    print(r.stderr)
            print(f"`celproxy solve --levels points` ({mode} camera): {np.median(walls):.2f} s wall, median of {repeats}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="one truth, one view per mode, a few priors")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--modes", default="known,estimated", help="camera modes of the matrix ('' for none)")
    ap.add_argument("--no-speed", action="store_true")
    a = ap.parse_args()
    if not DATA.exists():
        sys.exit(f"shared motion capture not found at {DATA}")
    truths = TRUTHS[:1] if a.quick else TRUTHS
    priors = (["cmu-cc/cmu_06_01_walk.bvh", "cmu-cgspeed/cmu_131_03_mj_start_hop_stop.bvh",
               "cmu-cgspeed/cmu_01_01_forward_jumps.bvh"] if a.quick else None)
    t0 = time.perf_counter()
    for mode in [m for m in a.modes.split(",") if m]:
        print_matrix(run_matrix(str(DATA_DIR), mode, truths, priors, workers=a.workers), mode)
    print(f"\nmatrix in {time.perf_counter() - t0:.0f} s")
    if not a.no_speed:
        speed()


if __name__ == "__main__":
    main()
