"""The whole chain on a real drawn walk (CharacterGAN's Watercolor-Man), where no 3D truth exists.

What can be measured: the view found, the reprojection error per marker (prior, level 1, level 3), the
bone-length consistency of the proxies, and whether the proxies put the character's near limbs nearer
the camera than its far ones, as the artist's depth layers (``keypoints_layers.csv``) say.
"""

from __future__ import annotations

import csv
import time
import traceback
from pathlib import Path

import numpy as np

from .data import DRAWN_FOLDER, load_clip, prior_by_key

__all__ = ["run_drawn", "add_derived_markers", "read_layers", "PAIRS"]

#: Left/right marker pairs whose depth order is checked against the artist's layers.
PAIRS: tuple[str, ...] = ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")


def add_derived_markers(seq):
    """The drawing with ``pelvis`` (midway between the hips) and ``neck`` (midway between the
    shoulders) added where both ends are drawn: level 3 is rooted at the pelvis, and the torso's
    volume runs pelvis–neck. The importer leaves these out on purpose (it invents no marker)."""
    from ..core.drawing import DrawnSequence
    from ..core.markers import MARKERS

    cols = {m: seq.points[:, seq.markers.index(m)] for m in seq.markers}
    added = []
    for new, (a, b) in (("pelvis", ("l_hip", "r_hip")), ("neck", ("l_shoulder", "r_shoulder"))):
        if new not in cols and a in cols and b in cols:
            cols[new] = 0.5 * (cols[a] + cols[b])
            added.append(new)
    names = tuple(m for m in MARKERS if m in cols)
    pts = np.stack([cols[m] for m in names], axis=1)
    return DrawnSequence(names, pts, seq.image_size, seq.fps, seq.images, seq.boxes, seq.segmentations), added


def read_layers(folder: Path) -> dict[str, int]:
    """Canonical marker → the artist's depth layer (0 far side, 1 centre, 2 near side)."""
    from ..io.importers.charactergan import JOINTS

    path = folder / "keypoints_layers.csv"
    out: dict[str, int] = {}
    if not path.is_file():
        return out
    for row in csv.reader(path.read_text(encoding="utf-8-sig").splitlines()):
        if len(row) >= 2 and row[0].strip() in JOINTS:
            try:
                out[JOINTS[row[0].strip()]] = int(row[1])
            except ValueError:
                continue
    return out


def _limb_lengths(X: np.ndarray, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    from ..core.markers import LIMBS

    out = {}
    for limb in LIMBS:
        if limb.start in names and limb.end in names:
            out[limb.name] = np.linalg.norm(X[:, names.index(limb.start)] - X[:, names.index(limb.end)], axis=-1)
    return out


def _cv(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    return float(v.std() / v.mean()) if v.size and v.mean() > 0 else float("nan")


def _diagnose_retiming(seq, clip) -> str:
    """Why a time warp found no path although no band was set: replay align_prior's first steps (view
    search, camera estimate) and count the prior frames its re-timing step projects behind the camera."""
    try:
        from ..camera.estimate import estimate_camera
        from ..pipeline import common_markers, perspective_prior, sample_prior
        from ..prior.view import mirror_permutation, search_view

        dc, pc, names = common_markers(seq, clip.profile.markers)
        drawn, prior = seq.points[:, dc], clip.markers()[:, pc]
        sv = search_view(drawn, seq.fps, prior, clip.motion.fps, names)
        if sv.best.mirrored:
            prior = prior[:, mirror_permutation(names)]
        times = sv.warp.prior_times
        est = estimate_camera(drawn, sample_prior(prior, times), seq.image_size, (sv.best.azimuth, sv.best.elevation))
        x = perspective_prior(prior, est.camera, times)
        bad = int(np.isnan(x).any(axis=(1, 2)).sum())
        return (f"no band was set; after the camera estimate, align_prior re-times the prior against its "
                f"perspective projection, and {bad} of its {len(prior)} clip frames project behind the camera (NaN), "
                "which leaves the time warp no finite path")
    except Exception as exc:  # a diagnosis must not fail the run
        return f"diagnosis failed: {type(exc).__name__}: {exc}"


def run_drawn(data_dir: str, prior_keys: tuple[str, ...]) -> dict:
    try:
        return _run_drawn(data_dir, prior_keys)
    except Exception as exc:
        return {"error": f"{type(exc).__name__}: {exc}", "trace": traceback.format_exc(limit=4)}


def _run_drawn(data_dir: str, prior_keys: tuple[str, ...]) -> dict:
    from ..core.view import facing_yaw, relative_azimuth
    from ..io.images import read_frame_images
    from ..io.importers import IMPORTERS
    from ..pipeline import align_prior, solve_proxy
    from .figures import drawn_overlay

    folder = Path(data_dir) / DRAWN_FOLDER
    # the artist's order (animation_list.txt), the importer's default
    imported = IMPORTERS["charactergan"](folder)
    raw = imported.sequence
    seq, added = add_derived_markers(raw)
    out: dict = {"frames": seq.n_frames, "fps": seq.fps, "image_size": seq.image_size, "imported_markers": raw.markers,
                 "added": added, "unmapped": list(imported.unmapped), "tries": []}
    best = None
    for key in prior_keys:
        prior = prior_by_key(key)
        clip = load_clip(str(Path(data_dir) / "mocap" / prior.path))
        t0 = time.perf_counter()
        try:
            al = align_prior(seq, clip.markers(), clip.profile.markers, clip.motion.fps)
        except Exception as exc:
            row = {"prior": key, "label": prior.label, "error": f"{type(exc).__name__}: {exc}"}
            if "band" in str(exc):
                row["diagnosis"] = _diagnose_retiming(seq, clip)
            out["tries"].append(row)
            continue
        pcols = [clip.profile.markers.index(m) for m in al.markers]
        yaw = facing_yaw(clip.markers()[:, pcols][int(al.warp.prior_frames[0])], al.markers)

        def rel(az):
            return relative_azimuth(az, yaw)

        runner = al.view_search.runner_up if al.view_search is not None else None
        row = {"prior": key, "label": prior.label, "view": (rel(al.view[0]), al.view[1]), "mirrored": al.mirrored,
               "runner_up": None if runner is None else (rel(runner.azimuth), runner.elevation, runner.mirrored),
               "warp_cost": float(al.warp.cost), "rms_px": al.rms_px, "seconds": time.perf_counter() - t0,
               "prior_times": (float(al.warp.prior_times[0]), float(al.warp.prior_times[-1]))}
        out["tries"].append(row)
        if best is None or row["warp_cost"] < best[0]["warp_cost"]:
            best = (row, al, clip, pcols)
    if best is None:
        out["error"] = "no CMU walk could be fitted to the drawing: " + "; ".join(
            f"{t['prior']}: {t['error']}" for t in out["tries"])
        return out
    row, al, clip, pcols = best
    out["chosen"] = row
    images = read_frame_images(seq.images)
    t0 = time.perf_counter()
    res = solve_proxy(seq, al, levels=("points", "volumes", "skeleton"), images=images, prior_motion=clip.motion,
                      prior_profile=clip.profile, prior_markers=clip.markers()[:, pcols])
    out["solve_seconds"] = time.perf_counter() - t0
    names = al.markers
    F = seq.n_frames
    cam = al.camera.frames(F)
    dcols = [seq.markers.index(m) for m in names]
    drawn = seq.points[:, dcols]
    sk = res.skeleton

    def reproj(X):
        e = np.linalg.norm(cam.project(X) - drawn, axis=-1)
        return np.sqrt(np.nanmean(np.where(np.isnan(drawn[..., 0]), np.nan, e ** 2), axis=0))

    out["markers"] = names
    e3 = np.linalg.norm(cam.project(sk.markers) - drawn, axis=-1)
    out["level3_rms_px"] = float(np.sqrt(np.nanmean(e3[~np.isnan(drawn[..., 0])] ** 2)))
    pos = sk.motion.joint_positions()
    child = np.arange(1, sk.motion.skeleton.n_joints)
    out["bone_spread_m"] = float(np.ptp(np.linalg.norm(pos[:, child] - pos[:, sk.motion.skeleton.parents[child]], axis=-1),
                                        axis=0).max())
    if sk.contacts is not None:
        from ..proxies.drawn_skeleton import foot_slide

        out["foot_slide"] = {"skeleton": foot_slide(sk.markers, sk.contacts), "prior": foot_slide(al.prior_points, sk.contacts),
                             "level1": foot_slide(res.proxy.points, sk.contacts)}
        out["drawn_lengths"] = {f"{names[a]}-{names[c]}": v for (a, c), v in sk.lengths.lengths.items()}
    out["reproj"] = {"prior": np.sqrt(np.nanmean(al.reprojection_px ** 2, axis=0)),
                     "level1": np.sqrt(np.nanmean(res.reprojection_px ** 2, axis=0)),
                     "level3": reproj(sk.markers)}
    # bone lengths: the drawing's own (2D, pixels), level 1 (3D), level 3 (the skeleton's markers)
    L2d, L1, L3, Lp = (_limb_lengths(X, names) for X in (drawn, res.proxy.points, sk.markers, al.prior_points))
    out["bones"] = {limb: {"drawn_cv": _cv(L2d[limb]), "level1_cv": _cv(L1[limb]), "level1_mean": float(np.nanmean(L1[limb])),
                           "level3_cv": _cv(L3[limb]), "level3_mean": float(np.nanmean(L3[limb])),
                           "prior_mean": float(np.nanmean(Lp[limb]))} for limb in L1}
    out["bone_series"] = {"level1": L1, "level3": L3}
    # depth order against the artist's layers
    layers = read_layers(folder)
    z1, z3 = cam.depth(res.proxy.points), cam.depth(sk.markers)
    checks = []
    for part in PAIRS:
        a, b = f"l_{part}", f"r_{part}"
        if a in names and b in names and a in layers and b in layers and layers[a] != layers[b]:
            near, far = (a, b) if layers[a] > layers[b] else (b, a)
            i, j = names.index(near), names.index(far)
            checks.append({"pair": part, "near": near, "level1": float(np.mean(z1[:, i] < z1[:, j])),
                           "level3": float(np.mean(z3[:, i] < z3[:, j])),
                           "gap1": float(np.mean(z1[:, j] - z1[:, i])), "gap3": float(np.mean(z3[:, j] - z3[:, i]))})
    out["layers"] = checks
    out["layers_map"] = layers
    out["depth_series"] = {m: (z1[:, names.index(m)], z3[:, names.index(m)]) for m in names}
    src = [s for v in res.proxy.volumes for s in v.source]
    out["volume_sources"] = {k: src.count(k) for k in ("box", "scan", "borrowed", "interpolated", "default") if src.count(k)}
    out["volumes"] = {v.name: (float(np.nanmean(v.radius[:, 0])), float(np.nanmean(v.radius[:, 1]))) for v in res.proxy.volumes}
    out["warnings"] = list(res.warnings)
    out["camera_distance"] = float(np.median(np.linalg.norm(cam.centers() - res.proxy.points.mean(axis=1), axis=1)))
    out["focal_px"] = float(cam.K[0, 0, 0])
    out["figure_overlay"] = drawn_overlay(images, drawn, names, cam, res.proxy, sk.markers, layers)
    return out
