"""Speed: every stage of the chain for 200, 2,000 and 20,000 drawn frames, each beside a baseline
measured in the same run, and the process's peak memory.

Run:  python -m celproxy.evaluate.speed [--sizes 200 2000 20000] [--data DIR]

The drawing and the prior are those of ``benchmarks/bench_prior.py``: CMU 01_01 (forward jumps, 20
markers) drawn at 24 fps from azimuth 70°, elevation 10° by a tracking camera, tiled back and forth
to the frame count; the prior is the first 600 frames of CMU 131_03 (start-hop-stop). Each frame
count runs in a fresh process, so its peak resident memory (``ru_maxrss``) is its own; the USD
writer's child process (from 4,000 frames on) runs beside it during the export, so the export is run
a second time, untimed, with the memory of the two together sampled (``export_tree_peak_mb``, Linux:
their proportional set sizes; ``ru_maxrss`` of a child counts the parent's pages it holds between its
fork and its exec).

Stages and their baselines (the ones the level issues name):

- DTW (dtaidistance's C) — plain DTW in numpy, cell by cell (as ``bench_prior.py``);
- camera estimation (one sparse whole-sequence solve) — the same camera solved frame by frame;
- level 1, attachment points (banded normal equations, refined) — the same system solved densely,
  marker by marker (timed), and the largest difference of the points from its exact least-squares
  solution (SVD; ``max_diff_m``)
  (``bench_levels.py``; at 200 frames only: its cost grows with the cube of the frames);
- level 2, collision volumes (vectorised back-projection) — the same back-projection frame by frame
  and limb by limb in Python;
- level 3, skeleton (as ``solve`` runs it: bone lengths from the drawing, the markers on the drawn rays
  with the feet planted, then joint angles; the paper's closed form in a 20-dimensional PCA subspace is
  timed beside it, ``paper_closed_form_s``) — exact bone lengths by scipy's least_squares frame by
  frame, in the full space (``bench_skeleton.py``);
- export (proxy.json, proxy.glb, proxy.usdc, skeleton.bvh, skeleton.glb, written as ``celproxy solve``
  writes them: from 4,000 frames on the USD stage in a child process beside the others) — the same
  arrays written raw with ``numpy.savez`` (the floor of writing the numbers at all); each file is also
  timed on its own, one after the other (``files``).

A baseline whose cost is linear in the frames is measured on at most ``--baseline-frames`` frames (the
level-3 one, about a second per frame, on a twentieth of that) and scaled to the full count (said so in
its note). Levels 1–3 and the export use the drawing's true camera
at every size (the camera estimate is not available at 20,000 frames, see below), so every size does
the same work. Each stage's time is the best of 3 runs at 200 frames, and of 1 above, except levels
1–3 and the DTW: the best of 2 at every size (levels 1–3: their seconds add up to one budget, on a
shared machine; the DTW: its growth from 2,000 to 20,000 frames is judged on a few hundred
milliseconds, within what one run's noise moves).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["STAGES", "measure", "run_speed", "main", "CAMERA_MAX_FRAMES", "LARGE"]

STAGES: tuple[str, ...] = ("DTW", "camera estimation", "level 1", "level 2", "level 3", "export")
#: The whole-sequence camera solve is run up to this many frames (beyond, its cost leaves the budget).
CAMERA_MAX_FRAMES: int = 20000
#: From this many frames on, the costly baselines are skipped.
LARGE: int = 20000
DENSE_MAX_FRAMES: int = 200
MARKERS = 20
VIEW = (70.0, 10.0)
FPS = 24.0
PRIOR_FRAMES = 600


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _tree_rss_mb(pid: int) -> float:
    """The memory that process ``pid`` and all its descendants hold now (MB): the sum of their
    proportional set sizes (Pss, Linux's /proc/PID/smaps_rollup), so that pages two processes share
    (a child between its fork and its exec shows all of its parent's) count once; 0.0 where /proc is
    not there, and a process that ends while it is read counts as 0."""
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/smaps_rollup") as fh:
                total += next((int(line.split()[1]) for line in fh if line.startswith("Pss:")), 0) / 1024.0
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as fh:
                    todo += [int(c) for c in fh.read().split()]
        except (OSError, ValueError):
            continue
    return total


class TreePeak:
    """The largest resident memory of this process and its children together (MB), sampled every
    ``every`` seconds by a thread while the ``with`` block runs: ``ru_maxrss`` is per process, and the
    USD writer's child runs beside the parent, so their peaks may or may not coincide. Linux only
    (``peak_mb`` stays 0.0 elsewhere)."""

    def __init__(self, every: float = 0.01) -> None:
        self.every, self.peak_mb = every, 0.0

    def __enter__(self) -> TreePeak:
        import threading

        self._stop = threading.Event()

        def sample() -> None:
            while True:
                self.peak_mb = max(self.peak_mb, _tree_rss_mb(os.getpid()))
                if self._stop.wait(self.every):
                    return

        self._thread = threading.Thread(target=sample, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()


def best_of(fn, repeats: int = 3):
    """(the shortest of ``repeats`` timed calls of ``fn``, seconds; its last result)."""
    best, out = np.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def numpy_dtw(a: np.ndarray, b: np.ndarray) -> float:
    """Plain DTW (symmetric steps) in numpy, row by row and cell by cell: the baseline for dtaidistance."""
    n, m = len(a), len(b)
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, n + 1):
        cost = ((b - a[i - 1]) ** 2).sum(axis=1)
        row, prev = D[i], D[i - 1]
        for j in range(1, m + 1):
            row[j] = cost[j - 1] + min(prev[j], row[j - 1], prev[j - 1])
    return float(np.sqrt(D[n, m]))


def dense_level1(x, cam, prior, markers=None) -> tuple[float, np.ndarray]:
    """Level 1's weighted stacked system, each marker's block solved densely through its normal
    equations (timed: seconds), and by least squares (SVD, ``numpy.linalg.lstsq``, not timed: the
    exact answer to compare with), points (F, M, 3) metres, NaN for the markers not solved."""
    from ..proxies.points import attachment_system

    F, M = x.shape[:2]
    A, b = attachment_system(x, cam, prior)
    A = A.tocsc()
    out = np.full((F, M, 3), np.nan)
    seconds = 0.0
    for j in range(M if markers is None else markers):
        cols = slice(4 * F * j, 4 * F * (j + 1))
        Aj = A[:, cols]
        rows = np.unique(Aj.nonzero()[0])
        t0 = time.perf_counter()
        D = Aj[rows].toarray()
        np.linalg.solve(D.T @ D, D.T @ b[rows])
        seconds += time.perf_counter() - t0
        X = np.linalg.lstsq(D, b[rows], rcond=None)[0].reshape(F, 4)
        out[:, j] = X[:, :3] / X[:, 3:]
    return seconds, out


def loop_level2(points, names, cam, quads) -> None:
    """Level 2's back-projection of the limb quadrilaterals, frame by frame and limb by limb."""
    from ..core.markers import LIMBS

    F = points.shape[0]
    idx = {n: i for i, n in enumerate(names)}
    for limb in LIMBS:
        if limb.name not in quads or limb.start not in idx or limb.end not in idx:
            continue
        q = quads[limb.name][0]
        for i in range(F):
            K, R, t = cam.K[min(i, cam.n_frames - 1)], cam.R[min(i, cam.n_frames - 1)], cam.t[min(i, cam.n_frames - 1)]
            Kinv = np.linalg.inv(K)
            za = (R @ points[i, idx[limb.start]] + t)[2]
            zb = (R @ points[i, idx[limb.end]] + t)[2]
            P = []
            for c, z in zip(q[i], (za, zb, zb, za)):
                ray = Kinv @ np.array([c[0], c[1], 1.0])
                P.append(R.T @ (ray * z - t))
            _ = (np.linalg.norm(P[0] - P[3]) / 2, np.linalg.norm(P[1] - P[2]) / 2)


def exact_level3(xm, prior, view, names, lengths) -> None:
    """Level 3's terms with exact bone lengths ‖X₁ − X₂‖ = L, full space, Levenberg–Marquardt per frame."""
    from scipy.optimize import least_squares

    from ..config import SKELETON_WEIGHTS as w
    from ..core.camera import view_rotation

    R2 = view_rotation(*view)[:2]
    F, M = prior.shape[:2]
    pairs = list(lengths)
    for i in range(F):
        def res(x, i=i):
            X = x.reshape(M, 3)
            r_in = w.input * (X @ R2.T - xm[i]).ravel()
            r_pr = w.prior * (X - prior[i]).ravel()
            r_b = w.bone * np.array([np.linalg.norm(X[a] - X[b]) - lengths[(a, b)] for a, b in pairs])
            return np.concatenate([r_in, r_pr, r_b])

        least_squares(res, prior[i].ravel(), method="lm")


def _tile(markers: np.ndarray, clip_fps: float, F: int) -> np.ndarray:
    """F frames at :data:`FPS` from a clip played back and forth (continuous at the turns)."""
    N = markers.shape[0]
    s = np.arange(F) / FPS * clip_fps
    period = 2 * (N - 1)
    ph = np.mod(s, period)
    ph = np.where(ph > N - 1, period - ph, ph)
    lo = np.floor(ph).astype(int)
    hi = np.minimum(lo + 1, N - 1)
    w = (ph - lo)[:, None, None]
    return (1 - w) * markers[lo] + w * markers[hi]


def _quads(x, names, radius_px: float = 8.0) -> dict:
    from ..core.markers import LIMBS

    out = {}
    for limb in LIMBS:
        if limb.start in names and limb.end in names:
            a, b = x[:, names.index(limb.start)], x[:, names.index(limb.end)]
            u = (b - a) / np.maximum(np.linalg.norm(b - a, axis=-1, keepdims=True), 1e-9)
            p = np.stack([-u[:, 1], u[:, 0]], -1) * radius_px
            out[limb.name] = (np.stack([a + p, b + p, b - p, a - p], 1), ["box"] * len(x))
    return out


def measure(F: int, data_dir: Path, baseline_frames: int = 200) -> dict:
    """Time every stage for F drawn frames (and its baseline); the process's peak memory after each."""
    from ..config import OUTPUT_RULES
    from ..core.camera import view_rotation
    from ..core.view import facing_yaw, world_azimuth
    from ..io.mocap import read_clip
    from ..pipeline import sample_prior
    from ..prior.descriptor import retarget_upper_body
    from ..synth import synth_camera
    from .data import SPEED_DRAWING, SPEED_PRIOR

    src = read_clip(Path(data_dir) / "mocap" / SPEED_DRAWING)
    prior_clip = read_clip(Path(data_dir) / "mocap" / SPEED_PRIOR)
    names = src.profile.markers[:MARKERS]
    keep = [src.profile.markers.index(m) for m in names]
    X = _tile(src.markers()[:, keep], src.motion.fps, F)
    yaw = facing_yaw(X[0], names)
    world_az = world_azimuth(VIEW[0], yaw)
    true_cam = synth_camera(X, world_az, VIEW[1], (640, 480), 1.4 * 640, True, 0.12, FPS).frames(F)
    x = true_cam.project(X)
    pkeep = [prior_clip.profile.markers.index(m) for m in names]
    prior = prior_clip.markers()[:PRIOR_FRAMES, pkeep]
    prior_motion = prior_clip.motion.slice(0, PRIOR_FRAMES)
    pyaw = facing_yaw(prior[0], names)
    view = (world_azimuth(VIEW[0], pyaw), VIEW[1])
    R = view_rotation(*view)
    row: dict = {"frames": F, "markers": len(names), "rss_start_mb": _rss_mb(), "stages": {}}
    rep = 3 if F <= 200 and baseline_frames >= 200 else 1  # a quick run (fewer baseline frames) times once
    rep_levels = max(rep, 2)  # levels 1-3 and the DTW: at least the better of two runs (a shared, noisy machine)
    n_base = min(F, baseline_frames)
    scale = F / n_base
    scaled_note = f"measured on {n_base} frames, x{scale:g}" if n_base < F else ""

    def stage(name, seconds, base_seconds=None, base_name="", note="", **extra):
        d = {"seconds": seconds, "baseline": base_name, "baseline_seconds": base_seconds, "note": note,
             "ratio": (base_seconds / seconds) if (base_seconds is not None and seconds) else None,
             "rss_mb": _rss_mb()}
        d.update(extra)
        row["stages"][name] = d

    # --- DTW
    from ..prior.timewarp import PRIOR_OVERSAMPLING, fill_gaps, normalised_pose, resample, time_warp

    t_dtw, warp = best_of(lambda: time_warp(x, FPS, prior @ R[:2].T, prior_clip.motion.fps), rep_levels)
    fd = normalised_pose(fill_gaps(x)).reshape(F, -1)
    p, _ = resample(prior @ R[:2].T, prior_clip.motion.fps, FPS * PRIOR_OVERSAMPLING)
    fp = normalised_pose(p).reshape(len(p), -1)
    t_np, _ = best_of(lambda: numpy_dtw(fd, fp), 1)
    stage("DTW", t_dtw, t_np, "plain DTW in numpy", f"{F} x {len(fp)} cells")
    P = sample_prior(prior, warp.prior_times)

    # --- camera estimation
    from ..camera.estimate import estimate_camera

    if F <= CAMERA_MAX_FRAMES:
        t_cam, est = best_of(lambda: estimate_camera(x, P, (640, 480), view), min(rep, 2))
        t_ff, _ = best_of(lambda: estimate_camera(x[:n_base], P[:n_base], (640, 480), view, whole_sequence=False), 1)
        stage("camera estimation", t_cam, t_ff * scale, "frame by frame", scaled_note,
              rms_px=est.rms_px, iterations=est.iterations)
    else:
        stage("camera estimation", None, None, "frame by frame",
              f"not run: the whole-sequence solve grows faster than the frames (see 200 and 2,000); "
              f"skipped above {CAMERA_MAX_FRAMES} frames")

    # --- level 1 (true camera; a prior 2 cm off the truth, as bench_levels.py)
    from ..proxies.points import solve_attachment_points

    rng = np.random.default_rng(0)
    prior3 = X + rng.normal(0, 0.02, X.shape)
    t1, ap = best_of(lambda: solve_attachment_points(x, true_cam, prior3), rep_levels)
    if F <= DENSE_MAX_FRAMES:
        t_dense, dense = dense_level1(x, true_cam, prior3)
        stage("level 1", t1, t_dense, "dense numpy, per marker", max_diff_m=float(np.abs(ap.points - dense).max()))
    else:
        stage("level 1", t1, None, "dense numpy, per marker",
              f"skipped above {DENSE_MAX_FRAMES} frames (cubic in the frames)")

    # --- level 2
    from ..proxies.volumes import solve_volumes

    quads = _quads(x, names)
    t2, vols = best_of(lambda: solve_volumes(ap.points, names, true_cam, quads), rep_levels)
    if F < LARGE:
        sub = {k: (v[0][:n_base], v[1][:n_base]) for k, v in quads.items()}
        tb, _ = best_of(lambda: loop_level2(ap.points[:n_base], names, true_cam.frames(F), sub), 1)
        stage("level 2", t2, tb * scale, "Python loop per frame and limb", scaled_note)
    else:
        stage("level 2", t2, None, "Python loop per frame and limb", "skipped at 20,000 frames (costly)")

    # --- level 3
    from ..config import SKELETON_WEIGHTS
    from ..proxies.skeleton import bone_lengths, markers_to_motion, pca_subspace, sample_motion, solve_skeleton_markers

    lengths = bone_lengths(prior, names)
    xm = retarget_upper_body(P @ R[:2].T, x, names, names)  # for the baseline (the timed run makes its own)

    from ..pipeline import PriorAlignment, solve_skeleton

    def level3():
        # as `celproxy solve` runs it: the skeleton in the drawing's proportions on the drawn rays, feet
        # planted (the prior's 3D points: the level-1 depth source, 2 cm off the truth)
        xm_run = retarget_upper_body(P @ R[:2].T, x, names, names)  # x^m, as the alignment computes it
        al = PriorAlignment(names, warp, view, False, None, true_cam, False, prior3, xm_run, np.zeros((F, len(names))))
        return solve_skeleton(al, prior_motion, prior_clip.profile, prior, FPS, drawn=x, points=ap.points).motion

    def paper_level3():
        sub = pca_subspace([prior], names.index("pelvis"), SKELETON_WEIGHTS.pca_dims)
        Xs = solve_skeleton_markers(xm, P, view, names, lengths, sub)
        return markers_to_motion(sample_motion(prior_motion, warp.prior_times, FPS), prior_clip.profile, names, Xs)

    t3, motion = best_of(level3, rep_levels)
    t_paper, _ = best_of(paper_level3, rep_levels)
    if F < LARGE:
        n3 = max(1, min(F, baseline_frames // 20))  # about a second per frame: a few frames, evenly spread, scaled
        pick = np.unique(np.linspace(0, F - 1, n3).round().astype(int))
        tb, _ = best_of(lambda: exact_level3(xm[pick], P[pick], view, names, lengths), 1)
        stage("level 3", t3, tb * F / len(pick), "exact bones, least_squares per frame",
              f"measured on {len(pick)} frames spread over the sequence, x{F / len(pick):g}",
              paper_closed_form_s=t_paper)
    else:
        stage("level 3", t3, None, "exact bones, least_squares per frame", "skipped at 20,000 frames (costly)",
              paper_closed_form_s=t_paper)

    # --- export
    from ..io.bvh import write_bvh
    from ..io.exports import write_exports
    from ..io.gltf import write_proxy_glb
    from ..io.gltf_skin import write_skeleton_glb
    from ..io.proxy_json import write_proxy
    from ..io.usd import write_proxy_usd
    from ..proxies.model import Proxy

    proxy = Proxy(names, FPS, (640, 480), true_cam, ap.points, ap.filled, warp.prior_frames, *vols, skeleton="skeleton.bvh")
    files = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # as `celproxy solve` writes them (the USD stage in a child process for a long sequence)
        (tmp / "solve").mkdir()
        def json_too() -> list[str]:  # proxy.json, written as solve writes it: while the USD stage is aside
            write_proxy(proxy, tmp / "solve" / "proxy.json", prior_file="prior.bvh", view={})
            return ["proxy.json"]

        t0 = time.perf_counter()
        write_exports(proxy, motion, tmp / "solve", others=json_too)
        t_exp = time.perf_counter() - t0
        # again, for the memory of this process and the USD child together (sampled: the sampling thread
        # reads /proc, which would slow the timed run)
        with TreePeak() as tree:
            write_exports(proxy, motion, tmp / "solve", others=json_too)
        row["export_tree_peak_mb"] = tree.peak_mb
        # each file on its own, one after the other (for the per-file times and sizes)
        writers = (("proxy.json", lambda p: write_proxy(proxy, p, prior_file="prior.bvh", view={})),
                   ("proxy.glb", lambda p: write_proxy_glb(proxy, p)),
                   ("proxy.usdc", lambda p: write_proxy_usd(proxy, p)),
                   ("skeleton.bvh", lambda p: write_bvh(motion, p)),
                   ("skeleton.glb", lambda p: write_skeleton_glb(motion, p)))
        for name, fn in writers:
            t0 = time.perf_counter()
            fn(tmp / name)
            files[name] = {"seconds": time.perf_counter() - t0, "mb": (tmp / name).stat().st_size / 1e6}
        if F >= LARGE:
            for name in ("proxy.glb", "skeleton.glb"):
                files[name]["validator"] = khronos_validator(tmp / name)
        t0 = time.perf_counter()
        np.savez(tmp / "raw.npz", points=ap.points, radii=np.stack([v.radius for v in vols[0]]), K=true_cam.K,
                 R=true_cam.R, t=true_cam.t, rot=motion.rotations, root=motion.root_translation)
        t_raw = time.perf_counter() - t0
    aside = F >= OUTPUT_RULES.usd_aside_frames
    stage("export", t_exp, t_raw, "numpy.savez of the same arrays",
          "the USD stage in a child process, beside the others" if aside else "", files=files,
          files_serial_s=sum(f["seconds"] for f in files.values()))
    # a slower format is the "ratio" < 1 here: the baseline is the floor, not a competitor
    row["rss_end_mb"] = _rss_mb()
    return row


def khronos_validator(path: Path) -> dict:
    """The Khronos glTF validator's counts for ``path`` ({"errors", "warnings"}), or {"skipped": why}
    (it runs from the repository's ``tests/gltf_validate.mjs`` with node and ``npm ci``'s node_modules)."""
    import shutil

    root = Path(__file__).resolve().parents[3]
    script = root / "tests" / "gltf_validate.mjs"
    node = shutil.which("node")
    if node is None or not script.exists() or not (root / "node_modules" / "gltf-validator").exists():
        return {"skipped": "node, tests/gltf_validate.mjs or node_modules/gltf-validator missing"}
    res = subprocess.run([node, str(script), str(path)], capture_output=True, text=True, timeout=300, cwd=root)
    if res.returncode != 0:
        return {"skipped": (res.stderr.strip().splitlines() or [f"exit {res.returncode}"])[-1]}
    rep = json.loads(res.stdout)
    return {"errors": rep["numErrors"], "warnings": rep["numWarnings"]}


def _one(F: int, data_dir: Path, baseline_frames: int, timeout: float | None) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "row.json"
        env = dict(os.environ)
        cmd = [sys.executable, "-m", "celproxy.evaluate.speed", "--one", str(F), "--data", str(data_dir),
               "--baseline-frames", str(baseline_frames), "--json", str(out)]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
        except subprocess.TimeoutExpired:
            return {"frames": F, "error": f"did not finish within {timeout:.0f} s", "stages": {}}
        if proc.returncode != 0 or not out.exists():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            return {"frames": F, "error": f"exit {proc.returncode}: {' | '.join(tail)}", "stages": {}}
        row = json.loads(out.read_text())
        row["wall_s"] = time.perf_counter() - t0
        return row


def run_speed(sizes=(200, 2000, 20000), data_dir: Path | None = None, baseline_frames: int = 200,
              progress=None, timeout: float | None = 480.0) -> list[dict]:
    """Every frame count in its own process; returns one row per count (``error`` where it failed)."""
    from .data import default_data_dir

    data_dir = Path(data_dir) if data_dir is not None else default_data_dir()
    rows = []
    for F in sizes:
        if progress:
            progress(f"speed: {F} frames")
        rows.append(_one(int(F), data_dir, baseline_frames, timeout))
    _extrapolate_camera(rows)
    return rows


def _extrapolate_camera(rows: list[dict]) -> None:
    """Where the camera solve was skipped, an estimate from the growth between the two largest runs."""
    done = [(r["frames"], r["stages"]["camera estimation"]["seconds"]) for r in rows
            if r.get("stages", {}).get("camera estimation", {}).get("seconds")]
    if len(done) < 2:
        return
    (f0, t0), (f1, t1) = done[-2], done[-1]
    k = np.log(t1 / t0) / np.log(f1 / f0)
    for r in rows:
        st = r.get("stages", {}).get("camera estimation")
        if st is not None and st.get("seconds") is None:
            est = t1 * (r["frames"] / f1) ** k
            st["extrapolated_s"] = float(est)
            st["growth_exponent"] = float(k)
            st["note"] += f"; at the growth seen from {f0} to {f1} frames (time ~ frames^{k:.2f}) it would take ~{est:.0f} s"


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return o


def ratio_text(r: float) -> str:
    """baseline / ours as text: ``12.3x``, or ``1/450x`` when the baseline is the faster (a floor)."""
    return f"{r:.1f}x" if r >= 0.1 else f"1/{1 / r:.0f}x"


def format_table(rows: list[dict]) -> list[str]:
    """Plain-text table: one line per (frames, stage)."""
    lines = [f"{'frames':>7} {'stage':<18} {'time':>10} {'baseline':>11} {'ratio':>8}  {'peak RSS':>9}  baseline / note"]
    for r in rows:
        if r.get("error"):
            lines.append(f"{r['frames']:7d} failed: {r['error']}")
            continue
        for name in STAGES:
            s = r["stages"].get(name)
            if s is None:
                continue
            t = "-" if s["seconds"] is None else f"{s['seconds'] * 1e3:8.1f}ms"
            b = "-" if s["baseline_seconds"] is None else f"{s['baseline_seconds'] * 1e3:9.1f}ms"
            ratio = "-" if s["ratio"] is None else ratio_text(s["ratio"])
            note = s["baseline"] + (f" ({s['note']})" if s["note"] else "")
            if s.get("max_diff_m") is not None:
                note += f"; points {s['max_diff_m']:.1e} m at most from the SVD least squares"
            lines.append(f"{r['frames']:7d} {name:<18} {t:>10} {b:>11} {ratio:>8}  {s['rss_mb']:7.0f}MB  {note}")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m celproxy.evaluate.speed", description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[200, 2000, 20000])
    ap.add_argument("--data", type=Path, default=None, help="the shared data folder (default ../shared/data)")
    ap.add_argument("--baseline-frames", type=int, default=200)
    ap.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--json", type=Path, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one is not None:
        from .data import default_data_dir

        row = measure(a.one, a.data or default_data_dir(), a.baseline_frames)
        if a.json:
            a.json.write_text(json.dumps(_jsonable(row)))
        else:
            print("\n".join(format_table([row])))
        return 0
    rows = run_speed(a.sizes, a.data, a.baseline_frames, progress=lambda m: print(m, file=sys.stderr))
    print("\n".join(format_table(rows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
