"""The prior × truth matrix (issue 13): every shared walk of another subject drawn as truth, against every
other shared clip as prior, with the camera known and with it estimated.

A cell: :mod:`celproxy.synth` draws the truth clip (48 frames at 24 fps, 640×480, elevation 5°, a
tracking camera framing the character, about 4.5 m away) from its side (90°) or three quarters (45°);
the prior is fitted (:func:`celproxy.pipeline.align_prior`, the view searched) and its depth compared with
the truth in camera coordinates (mean |z − z_true| over every marker and frame, metres; an estimated
camera's own coordinates against the true camera's). Mode "height" is the camera estimated with the drawn
character's height given (``--height``: the prior scaled to the truth's height first), which an estimated
camera cannot find: the absolute depth of a drawing seen through a given focal length is the figure's size
over its size in pixels. With the camera known, level 3 is solved too and its left wrist compared with
level 1's (the sides of a mirrored prior). ``benchmarks/bench_prior_fit.py``
prints the same matrix with the speed beside the fit before issue 13 and an independent reference.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

__all__ = ["draw_truth", "clip_label", "TRUTHS", "TRUTH_STARTS", "WALKS", "WALK_TARGET", "WRIST_TARGET", "JUMPY", "VIEWS", "cell", "run_matrix", "summarize", "matrix_lines", "all_priors"]

TRUTHS = ("cmu-cc/cmu_07_03_walk.bvh", "cmu-cc/cmu_06_01_walk.bvh", "cmu-cgspeed/cmu_12_01_walk.bvh",
          "cmu-cgspeed/cmu_16_11_walk_veer_left.bvh", "cmu-cgspeed/cmu_131_01_mj_start_walk_stop.bvh")
WALKS = TRUTHS + ("cmu-cc/cmu_07_12_brisk_walk.bvh",)
#: the clips the issue holds to 0.30 m: the jumps, the hop and the shuffle (the sideways dribble)
JUMPY = ("cmu-cc/cmu_02_04_jump_balance.bvh", "cmu-cgspeed/cmu_01_01_forward_jumps.bvh",
         "cmu-cgspeed/cmu_131_03_mj_start_hop_stop.bvh", "cmu-cc/cmu_06_09_sideways_dribble.bvh",
         "animated-drawings/fair1/jumping.bvh", "animated-drawings/cmu1/jumping_jacks.bvh")
VIEWS = (90.0, 45.0)
#: metres: issue 13's bound on a walk-by-another-subject cell with the camera known
WALK_TARGET = 0.10
#: metres: issue 13's bound on the skeleton's left wrist from level 1's, every frame, the camera known
WRIST_TARGET = 0.15
#: seconds into a truth clip where its drawn 2 s begin (0 where not listed): 131_01 stands and shifts its
#: weight for its first 1.75 s (the root at 0.1 to 0.35 m/s) and walks from about 3.5 s on (0.8 to 1.3 m/s
#: from 4 s): the matrix draws walks
TRUTH_STARTS = {"cmu-cgspeed/cmu_131_01_mj_start_walk_stop.bvh": 4.0}


def subject(path: str) -> str:
    """CMU subject number of a clip (``cmu_07_03`` → 07), or the file stem."""
    name = Path(path).stem
    return name.split("_")[1] if name.startswith("cmu_") else name


def clip_label(path: str) -> str:
    """A clip's short name: ``cmu_07_03_walk`` → 07_03, else the file stem."""
    name = Path(path).stem
    return "_".join(name.split("_")[1:3]) if name.startswith("cmu_") else name


def draw_truth(data_dir: str, truth: str, view: float, clip=None, start: float | None = None):
    """The synthetic drawing of one matrix cell: the clip ``truth`` (relative to ``data_dir/mocap``) drawn
    from azimuth ``view``, as :mod:`celproxy.synth` does (a :class:`~celproxy.synth.SynthScene`);
    ``clip``: that clip already read (not read again); ``start``: seconds into the clip (None: its
    :data:`TRUTH_STARTS` entry, else 0).

    The drawn character stands on the scene's floor: a clip whose feet stay higher over the drawn stretch
    is lowered as a prior is (:func:`celproxy.prior.register.floor_shift`). CMU 06_01 as captured has its
    lowest foot marker 7.4 cm up (the other truths 2.5 to 3.3 cm): drawn floating 4.4 cm above the floor,
    its figure seen by a low camera is 10 to 17 cm farther than a prior on the floor puts it, and nothing
    in the drawing tells a floating figure from a farther one."""
    from ..config import REGISTRATION_WEIGHTS
    from ..io.mocap import read_clip
    from ..prior.register import floor_shift
    from ..synth import SynthOptions, make_scene

    clip = read_clip(Path(data_dir) / "mocap" / truth) if clip is None else clip
    start = TRUTH_STARTS.get(truth, 0.0) if start is None else start
    opts = SynthOptions(azimuth=view, elevation=5.0, fps=24.0, duration=2.0, image_size=(640, 480), tracking=True,
                        start=start)
    markers, names, fps = clip.markers(), clip.profile.markers, clip.motion.fps
    drawn = markers[int(start * fps):int(np.ceil((start + opts.duration) * fps)) + 1]  # the stretch drawn
    markers = markers + np.array([0.0, floor_shift(drawn, names, REGISTRATION_WEIGHTS.floor_band), 0.0])
    return make_scene(markers, names, fps, opts)[0]


def cell(args) -> dict:
    """One cell: (truth, view, prior, mode) → depth error, labelling, skeleton check, time."""
    data_dir, truth, view, prior_path, mode = args
    from threadpoolctl import threadpool_limits

    from ..core.markers import figure_height
    from ..io.mocap import read_clip
    from ..pipeline import align_prior, solve_proxy

    out = {"truth": truth, "view": view, "prior": prior_path, "mode": mode}
    try:
        t = read_clip(Path(data_dir) / "mocap" / truth)
        scene = draw_truth(data_dir, truth, view, clip=t)
        d = scene.drawing
        F = d.n_frames
        p = read_clip(Path(data_dir) / "mocap" / prior_path)
        kw = {"camera": scene.camera} if mode == "known" else {"focal": float(scene.camera.K[0, 0, 0])}
        markers = p.markers()
        out["truth_height"] = figure_height(t.markers(), t.profile.markers)
        out["prior_height"] = figure_height(markers, p.profile.markers)
        if mode == "height":  # as celproxy.commands.align.prior_at_height does for --height
            markers = markers * (out["truth_height"] / out["prior_height"])
        with threadpool_limits(1):
            t0 = time.perf_counter()
            al = align_prior(d, markers, p.profile.markers, p.motion.fps, **kw)
            out["seconds"] = time.perf_counter() - t0
            names = al.markers
            dcols = [d.markers.index(m) for m in names]
            truth_c = scene.camera.frames(F).to_camera(scene.points3d[:, dcols])
            Xc = al.camera.frames(F).to_camera(al.prior_points)
            dz = Xc[..., 2] - truth_c[..., 2]
            out["depth"] = float(np.abs(dz).mean())
            out["bias"] = float(dz.mean())  # signed: > 0 the prior is too far
            out["mirrored"] = bool(al.mirrored)
            out["span"] = float((al.warp.prior_times[-1] - al.warp.prior_times[0]) / p.motion.fps)
            out["drawn_span"] = (F - 1) / d.fps
            out["camera_distance"] = float(np.median(np.linalg.norm(scene.camera.frames(F).centers()
                                                                    - scene.points3d[:, dcols[names.index("pelvis")]],
                                                                    axis=1)))
            if mode == "known" and "l_wrist" in names:
                pcols = [p.profile.markers.index(m) for m in names]
                res = solve_proxy(d, al, levels=("points", "skeleton"), prior_motion=p.motion,
                                  prior_profile=p.profile, prior_markers=p.markers()[:, pcols])
                k = names.index("l_wrist")
                gap = np.linalg.norm(res.skeleton.markers[:, k] - res.proxy.points[:, k], axis=-1)
                i = int(np.argmax(gap))
                out["wrist_gap"] = float(gap[i])
                # at that frame, which of the two is off: each one's distance from the true wrist (m)
                true_wrist = scene.points3d[i, dcols[k]]
                out["wrist_gap_level1"] = float(np.linalg.norm(res.proxy.points[i, k] - true_wrist))
                out["wrist_gap_level3"] = float(np.linalg.norm(res.skeleton.markers[i, k] - true_wrist))
    except Exception as exc:  # a cell that fails is reported, not hidden
        out["error"] = f"{type(exc).__name__}: {exc}"
    return out


def all_priors(data_dir: str) -> list[str]:
    """Every BVH clip of the shared motion capture, as paths relative to ``data_dir/mocap``."""
    root = Path(data_dir) / "mocap"
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*.bvh"))


def run_matrix(data_dir: str, mode: str, truths=TRUTHS, priors=None, views=VIEWS, workers: int = 2,
               say: Callable[[str], None] = lambda s: None) -> list[dict]:
    """Every cell (truth × view × prior, the truth itself left out) for camera ``mode`` ("known",
    "estimated", or "height": estimated, the character's height given), in ``workers`` processes."""
    priors = all_priors(data_dir) if priors is None else list(priors)
    jobs = [(str(data_dir), t, v, p, mode) for t in truths for v in views for p in priors if p != t]
    say(f"evaluate: prior x truth matrix, camera {mode}: {len(jobs)} cells")
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
            return list(pool.map(cell, jobs))
    return [cell(j) for j in jobs]


def summarize(rows: list[dict]) -> dict:
    """The checks of issue 13 over a matrix's rows."""
    ok = [r for r in rows if "error" not in r]
    walks = [r for r in ok if r["prior"] in WALKS and subject(r["prior"]) != subject(r["truth"])]
    jumpy = [r for r in ok if r["prior"] in JUMPY]
    return {
        "cells": len(rows), "failed": [r for r in rows if "error" in r],
        "worst": max(ok, key=lambda r: r["depth"]) if ok else None,
        "mean": float(np.mean([r["depth"] for r in ok])) if ok else float("nan"),
        "walks_max": max((r["depth"] for r in walks), default=float("nan")),
        "walks": len(walks),
        # the walk cells above the bound, worst first, with their constant depth offset (signed mean)
        "walks_over": sorted((r for r in walks if r["depth"] > WALK_TARGET), key=lambda r: -r["depth"]),
        "jumpy_max": max((r["depth"] for r in jumpy), default=float("nan")),
        "mirrored": sum(r["mirrored"] for r in ok),
        "collapsed": sum(1 for r in ok if r["drawn_span"] > 1.0 and r["span"] < r["drawn_span"] / 3),
        "wrist_gap_max": max((r["wrist_gap"] for r in ok if "wrist_gap" in r), default=None),
        # the cells whose gap is above issue 13's 15 cm, worst first (with each wrist's distance from the truth)
        "wrist_over": sorted((r for r in ok if r.get("wrist_gap", 0.0) > WRIST_TARGET), key=lambda r: -r["wrist_gap"]),
        "seconds_median": float(np.median([r["seconds"] for r in ok])) if ok else float("nan"),
    }


def matrix_lines(rows: list[dict], markdown: bool = True) -> list[str]:
    """The matrix as a table (a markdown table, or plain text): a row per prior, a column per truth and
    view; ``m`` after a number marks a cell where the mirrored prior was chosen."""
    truths = [t for t in TRUTHS if any(r["truth"] == t for r in rows)]
    views = [v for v in VIEWS if any(r["view"] == v for r in rows)]
    priors = sorted({r["prior"] for r in rows})
    by = {(r["truth"], r["view"], r["prior"]): r for r in rows}
    cols = [f"{subject(t)} @{v:g}°" for t in truths for v in views]

    def val(r):
        if r is None:
            return "—"
        if "error" in r:
            return "failed"
        return f"{r['depth']:.3f}{' m' if r['mirrored'] else ''}"

    cells = [[p] + [val(by.get((t, v, p))) for t in truths for v in views] for p in priors]
    if markdown:
        out = ["| prior | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
        return out + ["| " + " | ".join(c) + " |" for c in cells]
    w = max(len(p) for p in priors) + 2
    out = [f"{'prior':{w}s}" + "".join(f"{c:>11s}" for c in cols)]
    return out + [f"{c[0]:{w}s}" + "".join(f"{x:>11s}" for x in c[1:]) for c in cells]
