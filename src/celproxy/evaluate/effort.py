"""Annotation effort (``celproxy evaluate``, section 7; also ``python benchmarks/bench_propagate.py``):
markers suggested from keyframes (``celproxy propagate``), each method beside linear interpolation
measured in the same run.

Synthetic line art (``celproxy synth``'s ``make_scene``: 48 frames, 512×384, marker noise 1 px) from
three shared clips, each drawn from the side (90°, 0°) and three-quarter (45°, 10°), the prior another
clip of a similar activity (never the drawn one); keyframes every 2nd, 4th and 8th frame (and the
last). Measured: the share of suggested markers (non-keyframes) within 4 px of the noise-free truth.
Then Watercolor-Man (CharacterGAN, painted, artist's order): keyframes every 2nd frame, the artist's
own keypoints as truth, the share within 3% of the figure's height. Last, the clicks left: a marker
placed per suggestion farther than the tolerance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.drawing import DrawnSequence
from ..io.mocap import read_clip
from ..pipeline import fit_keyframes
from ..prior.suggest import METHODS, suggest_markers
from ..synth import SynthOptions, make_scene

__all__ = ["CASES", "HELD_OUT", "VIEWS", "SPACINGS", "run_effort", "pooled", "synthetic", "watercolor"]

#: (drawn clip, prior clip): another subject's walk, a jump with another jumping clip, a sidestep
#: dribble with a brisk walk (the prior's activity only roughly the drawn one).
CASES = (
    ("cmu-cc/cmu_07_03_walk.bvh", "cmu-cc/cmu_06_01_walk.bvh"),
    ("cmu-cc/cmu_02_04_jump_balance.bvh", "cmu-cgspeed/cmu_01_01_forward_jumps.bvh"),
    ("cmu-cc/cmu_06_09_sideways_dribble.bvh", "cmu-cc/cmu_07_12_brisk_walk.bvh"),
)
#: Held out (the gates of SuggestSettings were set on CASES): run with --held-out.
HELD_OUT = (
    ("cmu-cgspeed/cmu_131_01_mj_start_walk_stop.bvh", "cmu-cgspeed/cmu_12_01_walk.bvh"),
    ("cmu-cc/cmu_05_02_pirouette.bvh", "cmu-cc/cmu_05_11_sidesteps_pirouette.bvh"),
)
VIEWS = ((90.0, 0.0), (45.0, 10.0))
SPACINGS = (2, 4, 8)


def key_mask(F: int, step: int) -> np.ndarray:
    keys = np.zeros(F, bool)
    keys[::step] = True
    keys[-1] = True
    return keys


def evaluate_sequence(seq: DrawnSequence, truth: np.ndarray, images, keys: np.ndarray, prior, tol: float) -> dict:
    """Share within ``tol`` px of ``truth`` (F, M, 2) per method, on the non-keyframes."""
    drawn = np.where(keys[:, None, None], seq.points, np.nan)
    d = DrawnSequence(seq.markers, drawn, seq.image_size, seq.fps)
    fit = fit_keyframes(d, np.flatnonzero(keys), prior.markers(), prior.profile.markers, prior.motion.fps)
    out = {}
    for method in METHODS:
        s = suggest_markers(drawn, keys, prior_px=fit.prior_px, image=lambda f: images[f], image_size=seq.image_size,
                            method=method)
        ok = np.isfinite(truth[..., 0]) & ~keys[:, None]
        err = np.linalg.norm(s.points - truth, axis=-1)[ok]
        out[method] = (float(np.mean(err <= tol)), int(np.sum(~(err <= tol))), int(ok.sum()))
    return out


def synthetic(data: Path, cases=CASES) -> dict:
    rows = {}
    for drawn_clip, prior_clip in cases:
        c, p = read_clip(data / "mocap" / drawn_clip), read_clip(data / "mocap" / prior_clip)
        for az, el in VIEWS:
            opts = SynthOptions(azimuth=az, elevation=el, image_size=(512, 384), duration=48 / 24.0, noise_px=1.0)
            scene, pil = make_scene(c.markers(), c.profile.markers, c.motion.fps, opts)
            F = scene.drawing.n_frames
            truth = scene.camera.frames(F).project(scene.points3d)
            images = [np.asarray(im, np.uint8) for im in pil]
            for step in SPACINGS:
                rows[(Path(drawn_clip).stem, Path(prior_clip).stem, (az, el), step)] = evaluate_sequence(
                    scene.drawing, truth, images, key_mask(F, step), p, 4.0)
    return rows


def watercolor(data: Path, prior_clip: str = "cmu-cc/cmu_06_01_walk.bvh") -> dict:
    from ..core.drawing import with_derived_markers
    from ..io.images import read_frame_images
    from ..io.importers import IMPORTERS

    imported = IMPORTERS["charactergan"](data / "drawn/charactergan/Watercolor-Man")
    seq, _ = with_derived_markers(imported.sequence)
    imgs = []
    for a in read_frame_images(seq.images):
        a = a[..., :3].astype(float) @ [0.299, 0.587, 0.114] if a.ndim == 3 else a
        imgs.append(np.clip(a, 0, 255).astype(np.uint8))
    vis = seq.visible
    height = np.nanmedian(np.nanmax(seq.points[..., 1], axis=1) - np.nanmin(seq.points[..., 1], axis=1))
    tol = 0.03 * height
    prior = read_clip(data / "mocap" / prior_clip)
    res = evaluate_sequence(seq, np.where(vis[..., None], seq.points, np.nan), imgs, key_mask(seq.n_frames, 2), prior, tol)
    return {"tol_px": tol, "height_px": height, "frames": seq.n_frames, "result": res, "prior": Path(prior_clip).stem}


def pooled(rows: dict) -> dict:
    """Per keyframe spacing and method: (share within the tolerance, clicks left, suggestions), all cases pooled."""
    out = {}
    for step in SPACINGS:
        out[step] = {}
        for m in METHODS:
            bad = sum(r[m][1] for k, r in rows.items() if k[3] == step)
            n = sum(r[m][2] for k, r in rows.items() if k[3] == step)
            out[step][m] = (1 - bad / n if n else float("nan"), bad, n)
    return out


def run_effort(data: Path, *, held_out: bool = True) -> dict:
    """The synthetic cases, the held-out ones and Watercolor-Man ({"error"} where one failed)."""
    import traceback

    out = {}
    for key, fn in (("synthetic", lambda: synthetic(data, CASES)), ("held_out", lambda: synthetic(data, HELD_OUT)),
                    ("watercolor", lambda: watercolor(data))):
        if key == "held_out" and not held_out:
            continue
        try:
            out[key] = fn()
        except Exception as exc:  # a section that fails says so in the document instead of stopping it
            out[key] = {"error": f"{type(exc).__name__}: {exc}", "trace": traceback.format_exc(limit=3)}
    return out
