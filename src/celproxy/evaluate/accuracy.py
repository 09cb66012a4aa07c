"""Accuracy on synthetic drawings of real motion capture: project a captured walk, recover it, compare.

One :class:`Case` is one drawing (a view of the ground-truth walk, perhaps perturbed) and one prior,
run through the chain as a user would: the prior fitted (:func:`celproxy.pipeline.align_prior`) with
the orthographic view given, as in the paper (the user turns the prior to the drawing), and the camera
given (or estimated when ``focal_factor`` is set), then levels 1 and 3
(:func:`celproxy.pipeline.solve_proxy`). For the depth study the chain is run a second time without the
view given (beyond the paper: the view searched, as ``solve`` does without ``--view``). Every error is
measured in camera coordinates (metres), so an estimated camera, whose world is the prior's, compares
with the truth as a known one does:

- depth: |z − z_true| per marker and frame (absolute: paper Fig. 19);
- 3D: ‖X − X_true‖ (absolute), and root-relative (both poses moved to their pelvis: Figs. 22, 23);
- reprojection: pixels between the projection and the drawn (input) marker, drawn markers only.

Each case runs in a worker process; :func:`run_case` never raises (a failure comes back as ``error``).
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from .data import GROUND_TRUTH, load_clip, prior_by_key

__all__ = ["Case", "run_case", "marker_errors", "HIDDEN_LIMB"]

#: The markers hidden together in the "limb hidden" sweep: the arm nearest a camera on the character's left.
HIDDEN_LIMB: tuple[str, ...] = ("l_elbow", "l_wrist", "l_hand")


@dataclass(frozen=True)
class Case:
    """One drawing and one prior.

    group : which study it belongs to ("depth", "noise", "squash", "missing", "hidden", "focal", "twos").
    setting : the swept value (for the report's tables and plots).
    focal_factor : None: the drawing's camera is given (the prior is registered under it); a number:
        the camera is estimated with this multiple of the true focal length.
    pca_dims : the level-3 subspace sizes solved (None: the full space); the first is the headline.
    """

    group: str
    prior: str
    view: float
    setting: float | str | None = None
    noise_px: float = 0.0
    squash: float = 0.0
    missing: float = 0.0
    hide_frames: int = 0
    focal_factor: float | None = None
    on_twos: bool = False
    pca_dims: tuple[int | None, ...] = (20,)
    duration: float = 2.0
    rerun_search: bool = True
    fps: float = 24.0
    elevation: float = 5.0
    seed: int = 0

    @property
    def name(self) -> str:
        return f"{self.group}:{self.prior}:{self.view:g}:{self.setting}"


@lru_cache(maxsize=8)
def _scene(data_dir: str, view: float, elevation: float, duration: float, fps: float, on_twos: bool,
           noise_px: float, squash: float, seed: int):
    from ..synth import SynthOptions, make_scene

    clip = load_clip(str(Path(data_dir) / "mocap" / GROUND_TRUTH.path))
    opts = SynthOptions(azimuth=view, elevation=elevation, fps=fps, on_twos=on_twos, duration=duration,
                        image_size=(640, 480), tracking=True, noise_px=noise_px, squash=squash, seed=seed)
    scene, _ = make_scene(clip.markers(), clip.profile.markers, clip.motion.fps, opts)
    return scene


def _with_missing(drawing, fraction: float, hide_frames: int, seed: int):
    """The drawing with ``fraction`` of its (frame, marker) entries removed at random, and the
    :data:`HIDDEN_LIMB` markers hidden for ``hide_frames`` frames in the middle of the sequence."""
    from ..core.drawing import DrawnSequence

    pts = np.array(drawing.points)
    F, M = pts.shape[:2]
    if fraction > 0:
        rng = np.random.default_rng(seed + 1)
        pts[rng.random((F, M)) < fraction] = np.nan
    if hide_frames > 0:
        a = max((F - hide_frames) // 2, 0)
        cols = [drawing.markers.index(m) for m in HIDDEN_LIMB if m in drawing.markers]
        pts[a:a + hide_frames, cols] = np.nan
    return DrawnSequence(drawing.markers, pts, drawing.image_size, drawing.fps, drawing.images, drawing.boxes,
                         drawing.segmentations)


def marker_errors(X: np.ndarray, camera, truth_c: np.ndarray, drawn: np.ndarray, pelvis: int) -> dict:
    """Errors of 3D markers X (F, M, 3, in ``camera``'s world) against the truth in camera coordinates.

    truth_c : (F, M, 3) the true markers in the true camera's coordinates; drawn : (F, M, 2) the input.
    """
    F = X.shape[0]
    cam = camera.frames(F)
    Xc = cam.to_camera(X)
    dz = np.abs(Xc[..., 2] - truth_c[..., 2])
    e = np.linalg.norm(Xc - truth_c, axis=-1)
    rel = (Xc - Xc[:, pelvis:pelvis + 1]) - (truth_c - truth_c[:, pelvis:pelvis + 1])
    er = np.linalg.norm(rel, axis=-1)
    vis = ~np.isnan(drawn[..., 0])
    x = cam.project(X)
    rp = np.linalg.norm(x - np.where(vis[..., None], drawn, 0.0), axis=-1)
    rp = np.where(vis & np.isfinite(rp), rp, np.nan)
    n_vis = np.maximum(vis.sum(axis=0), 1)
    return {
        "depth_frame": dz.mean(axis=1),
        "depth": float(dz.mean()),
        "err3d": float(e.mean()),
        "err3d_frame": e.mean(axis=1),
        "rootrel_rms": float(np.sqrt((er ** 2).mean())),
        "rootrel_marker": np.sqrt((er ** 2).mean(axis=0)),
        "reproj_rms": float(np.sqrt(np.nansum(rp ** 2) / max(vis.sum(), 1))),
        "reproj_marker": np.sqrt(np.nansum(rp ** 2, axis=0) / n_vis),
    }


def run_case(case: Case, data_dir: str) -> dict:
    """Run one case; a dict of numbers and small arrays (``error`` set when the chain failed)."""
    try:
        return _run_case(case, data_dir)
    except Exception as exc:  # the evaluation reports failures, it does not stop at them
        return {"case": case, "error": f"{type(exc).__name__}: {exc}",
                "trace": traceback.format_exc(limit=4)}


def _run_case(case: Case, data_dir: str) -> dict:
    from ..config import SKELETON_WEIGHTS
    from ..core.view import facing_yaw, relative_azimuth, world_azimuth, wrap_degrees
    from ..pipeline import align_prior, solve_proxy, solve_skeleton
    from ..prior.view import reflect_prior

    scene = _scene(data_dir, case.view, case.elevation, case.duration, case.fps, case.on_twos, case.noise_px,
                   case.squash, case.seed)
    drawing = scene.drawing
    if case.missing > 0 or case.hide_frames > 0:
        drawing = _with_missing(drawing, case.missing, case.hide_frames, case.seed)
    clip = load_clip(str(Path(data_dir) / "mocap" / prior_by_key(case.prior).path))
    F = drawing.n_frames
    # the paper's protocol: the user gives the orthographic view (here the true one, relative to the
    # prior's facing at its first frame, as `celproxy solve --view` takes it)
    yaw0 = facing_yaw(clip.markers()[0], clip.profile.markers)
    given = (world_azimuth(case.view, yaw0), case.elevation)
    kw: dict = {}
    if case.focal_factor is None:
        kw["camera"] = scene.camera
    else:
        kw["focal"] = float(scene.camera.K[0, 0, 0]) * case.focal_factor
    t_case = t0 = time.perf_counter()
    al = align_prior(drawing, clip.markers(), clip.profile.markers, clip.motion.fps, view=given, **kw)
    t_align = time.perf_counter() - t0
    names = al.markers
    dcols = [drawing.markers.index(m) for m in names]
    pcols = [clip.profile.markers.index(m) for m in names]
    prior_markers = clip.markers()[:, pcols]
    dims = case.pca_dims or (SKELETON_WEIGHTS.pca_dims,)
    t0 = time.perf_counter()
    res = solve_proxy(drawing, al, levels=("points", "skeleton"), prior_motion=clip.motion, prior_profile=clip.profile,
                      prior_markers=prior_markers)  # level 3 as `solve` runs it (the drawing's proportions)
    t_solve = time.perf_counter() - t0
    truth_c = scene.camera.frames(F).to_camera(scene.points3d[:, dcols])
    drawn = drawing.points[:, dcols]
    pel = names.index("pelvis")
    cam = al.camera
    centres = cam.frames(F).centers()
    out = {
        "case": case,
        "markers": names,
        "n_frames": F,
        "view_given": (float(case.view), float(case.elevation)),
        "mirrored": bool(al.mirrored),
        "camera_estimated": bool(al.camera_estimated),
        "prior_times": (float(al.warp.prior_times[0]), float(al.warp.prior_times[-1])),
        "warp_cost": float(al.warp.cost),
        "seconds": {"align": t_align, "solve": t_solve},
        "prior": marker_errors(al.prior_points, cam, truth_c, drawn, pel),
        "level1": marker_errors(res.proxy.points, cam, truth_c, drawn, pel),
        "level3": marker_errors(res.skeleton.markers, cam, truth_c, drawn, pel),
        "foot_slide": _foot_slide(res.skeleton, al.prior_points),
        "pca": {},
        "filled": int(res.proxy.filled.sum()),
        "warnings": list(res.warnings),
        "missing_entries": int(np.isnan(drawn[..., 0]).sum()),
        "camera_distance": float(np.median(np.linalg.norm(centres - res.proxy.points[:, pel], axis=1))),
        "true_camera_distance": float(np.median(np.linalg.norm(
            scene.camera.frames(F).centers() - scene.points3d[:, dcols[pel]], axis=1))),
    }
    out.update(_travel(al, clip, scene, dcols, names))
    out["prior_root_depth"] = float(np.median(cam.frames(F).depth(al.prior_points)[:, pel]))
    out["true_root_depth"] = float(np.median(truth_c[:, pel, 2]))
    if case.group == "depth" and case.rerun_search:
        # the chain as `solve` runs it without --view (beyond the paper): the view search (at a known
        # camera's elevation), then both labellings registered; the view and labelling it ends on, and the
        # prior's depth error with them
        t0 = time.perf_counter()
        try:
            al_s = align_prior(drawing, clip.markers(), clip.profile.markers, clip.motion.fps, **kw)
        except Exception as exc:
            out["search"] = {"error": f"{type(exc).__name__}: {exc}"}
        else:
            nm = al_s.markers
            P = clip.markers()[:, [clip.profile.markers.index(m) for m in nm]]
            P = reflect_prior(P, nm) if al_s.mirrored else P  # the view is in the kept labelling's world
            X0 = P[int(al_s.warp.prior_frames[0])]
            rel = (relative_azimuth(al_s.view[0], facing_yaw(X0, nm)), float(al_s.view[1]))
            gap = abs(wrap_degrees(rel[0] - case.view))
            agrees = not al_s.mirrored and gap <= 20.0 and abs(rel[1] - case.elevation) <= 15.0
            search = {"view": rel, "mirrored": bool(al_s.mirrored), "agrees": agrees,
                      "seconds": time.perf_counter() - t0, "rms_px": al_s.rms_px}
            if list(nm) == list(names):
                search["prior"] = marker_errors(al_s.prior_points, al_s.camera, truth_c, drawn, pel)
            out["search"] = search
    # the paper's closed form (x^m, the prior's bone lengths, a PCA subspace): Fig. 22 and 23 as published
    for k, P in enumerate(dims):
        sk = solve_skeleton(al, clip.motion, clip.profile, prior_markers, drawing.fps, (),
                            replace(SKELETON_WEIGHTS, pca_dims=P, follow_drawing=False))
        err = marker_errors(sk.markers, cam, truth_c, drawn, pel)
        if k == 0:
            out["level3_paper"] = err
        out["pca"][P] = _pca_row(err, sk)
    out["seconds"]["total"] = time.perf_counter() - t_case
    return out


def _path_length(xz: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(xz, axis=0), axis=1).sum()) if len(xz) > 1 else 0.0


def _travel(al, clip, scene, dcols, names) -> dict:
    """How far the prior's root travels over the stretch matched to the drawing, and how much it turns,
    beside the drawn character's own travel (metres, degrees)."""
    from ..core.view import facing_yaw, wrap_degrees

    t0, t1 = float(al.warp.prior_times[0]), float(al.warp.prior_times[-1])
    a, b = int(np.floor(t0)), int(np.ceil(t1))
    root = clip.motion.root_translation[a:b + 1]
    pcols = [clip.profile.markers.index(m) for m in names]
    X = clip.markers()[:, pcols]
    turn = wrap_degrees(facing_yaw(X[b], names) - facing_yaw(X[a], names))
    truth_root = scene.points3d[:, dcols[names.index("pelvis")]]
    return {"prior_travel": _path_length(root[:, [0, 2]]), "prior_turn": float(abs(turn)),
            "prior_span_s": (t1 - t0) / clip.motion.fps, "truth_travel": _path_length(truth_root[:, [0, 2]])}


def _foot_slide(skeleton, prior_points: np.ndarray) -> dict | None:
    """How far level 3's planted feet move per frame during the prior's contacts that the drawing
    agrees with, beside the registered prior's own feet on the same frames (metres per frame:
    :func:`celproxy.proxies.drawn_skeleton.foot_slide`); None without contacts."""
    from ..proxies.drawn_skeleton import foot_slide

    if skeleton.contacts is None:
        return None
    s, p = foot_slide(skeleton.markers, skeleton.contacts), foot_slide(prior_points, skeleton.contacts)
    return {"pairs": int(s["pairs"]), "max": float(s["max"]), "mean": float(s["mean"]),
            "prior_max": float(p["max"]), "prior_mean": float(p["mean"])}


def _pca_row(err: dict, skeleton) -> dict:
    return {"rootrel_rms": err["rootrel_rms"], "err3d": err["err3d"], "reproj_rms": err["reproj_rms"],
            "rootrel_marker": err["rootrel_marker"], "dims": int(skeleton.subspace.basis.shape[1]),
            "explained": float(skeleton.subspace.explained),
            "gap": float(np.linalg.norm(skeleton.markers - skeleton.solved, axis=-1).max())}
