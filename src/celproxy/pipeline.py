"""The chain of steps on arrays: time warp, view, camera (estimated or registered), modified pose.

One function per stage of METHOD.md, each taking arrays and returning a frozen result. The CLI and the
demo call these; nothing here touches files.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .camera.estimate import CameraEstimate, estimate_camera
from .config import (
    DEGENERATE_WARP,
    MIN_MARKERS,
    PLAUSIBLE_DEPTH_RATIO,
    POSE_MISMATCH_RATIO,
    PRIOR_CUT_SPEED,
    REFINE_SPANS,
    REFINE_STEPS,
    SETTINGS,
    SKELETON_WEIGHTS,
    ScanSettings,
    Settings,
    SkeletonWeights,
)
from .core.camera import Camera, view_rotation
from .core.drawing import DrawnSequence
from .core.markers import LIMBS, ResolvedProfile, mirror_name
from .core.motion import Motion, mirror_motion
from .core.rotations import rotation_y
from .core.skeleton import Skeleton
from .errors import EstimationError, InputError
from .prior.descriptor import retarget_upper_body
from .prior.register import Registration, fit_under_camera
from .prior.timewarp import TimeWarp, sample_prior, time_warp
from .prior.view import ViewEstimate, reflect_prior, search_view
from .proxies.drawn_skeleton import confirm_contacts, drawing_bone_lengths, foot_contacts, solve_markers_on_rays
from .proxies.model import Proxy
from .proxies.points import solve_attachment_points
from .proxies.scan import one_end, scan_limbs
from .proxies.skeleton import (
    SkeletonResult,
    bone_lengths,
    fit_branch_offsets,
    marker_segments,
    markers_to_motion,
    pca_subspace,
    place,
    sample_motion,
    solve_skeleton_markers,
)
from .proxies.volumes import solve_volumes

__all__ = ["PriorAlignment", "KeyframeFit", "fit_keyframes", "common_markers", "sample_prior", "perspective_prior", "refine_times", "align_prior", "LEVELS", "check_levels",
           "SolveResult", "solve_proxy", "solve_skeleton"]



@dataclass(frozen=True, eq=False)
class PriorAlignment:
    """The motion prior made to fit the drawing (METHOD.md steps 1–3).

    markers : (M,) the markers used (the drawing's that the prior has), columns of the arrays below.
    warp : the time warp (``prior_times``: fractional clip frame per drawn frame, refined).
    view : (azimuth, elevation) degrees in the prior's world; ``view_search`` when it was searched.
    mirrored : the drawing's left/right matched to the prior's right/left.
    camera : per-frame camera (estimated, or the one given).
    camera_estimated : whether the camera was estimated.
    prior_points : (F, M, 3) metres: the time-aligned prior in the camera's world (registered when the
        camera was given).
    modified_pose : (F, M, 2): x^m, the prior's orthographic projection with the upper body turned to
        the drawing's angles (metres in the image plane of ``view``).
    reprojection_px : (F, M) px: the prior's reprojection error (NaN where not drawn).
    """

    markers: tuple[str, ...]
    warp: TimeWarp
    view: tuple[float, float]
    mirrored: bool
    view_search: ViewEstimate | None
    camera: Camera
    camera_estimated: bool
    prior_points: np.ndarray
    modified_pose: np.ndarray
    reprojection_px: np.ndarray
    registration: Registration | None = None
    estimate: CameraEstimate | None = None
    notes: tuple[str, ...] = field(default=())

    @property
    def rms_px(self) -> float:
        return float(np.sqrt(np.nanmean(self.reprojection_px ** 2)))


def common_markers(drawing: DrawnSequence, prior_names: tuple[str, ...]) -> tuple[list[int], list[int], tuple[str, ...]]:
    """Columns of the drawing and of the prior for the markers both have."""
    names = tuple(m for m in drawing.markers if m in prior_names)
    return [drawing.markers.index(m) for m in names], [prior_names.index(m) for m in names], names


def refine_times(times: np.ndarray, frame_cost: Callable[[np.ndarray], np.ndarray], n_frames: int,
                 spans: tuple[float, ...] = REFINE_SPANS) -> np.ndarray:
    """Sub-frame timing of the prior, jointly with the camera.

    For a few offsets of every drawn frame's clip time, ``frame_cost(times)`` fits the cameras to the
    prior at those times and returns each frame's reprojection error (F,); each frame keeps the offset
    with the least error, refined by a parabola through its neighbours. DTW alone leaves the timing
    coarse (half a clip frame at best) and a camera fitted to a mistimed pose turns to make up for it.

    One pass per span, coarse to fine; ``n_frames`` is the clip's length (times stay inside it).
    Returns (F,) clip frames, kept monotone.
    """
    out = np.asarray(times, float)
    for span in spans:
        offs = np.linspace(-span, span, REFINE_STEPS)
        cand = np.clip(out[:, None] + offs[None, :], 0.0, n_frames - 1.0)  # (F, S)
        C = np.stack([frame_cost(cand[:, k]) ** 2 for k in range(REFINE_STEPS)], axis=1)
        best = np.argmin(C, axis=1)
        new = cand[np.arange(len(out)), best]
        i = np.flatnonzero((best > 0) & (best < REFINE_STEPS - 1))
        c0, c1, c2 = C[i, best[i] - 1], C[i, best[i]], C[i, best[i] + 1]
        den = c0 - 2 * c1 + c2
        shift = np.where(den > 0, 0.5 * (c0 - c2) / np.where(den > 0, den, 1.0), 0.0)
        new[i] = np.clip(new[i] + np.clip(shift, -0.5, 0.5) * (offs[1] - offs[0]), 0.0, n_frames - 1.0)
        out = np.maximum.accumulate(new)
    return out


def perspective_prior(markers: np.ndarray, camera: Camera, times: np.ndarray) -> np.ndarray:
    """Every clip frame projected by the camera of the drawn frame nearest it in time. (N, M, 2) px."""
    N = markers.shape[0]
    F = times.shape[0]
    cam = camera.frames(F)
    order = np.argsort(times, kind="stable")
    near = order[np.clip(np.searchsorted(times[order], np.arange(N)), 0, F - 1)]
    return Camera(cam.K[near], cam.R[near], cam.t[near], cam.image_size).project(markers)


def align_prior(
    drawing: DrawnSequence,
    prior_markers: np.ndarray,
    prior_names: tuple[str, ...],
    prior_fps: float,
    *,
    view: tuple[float, float] | None = None,
    camera: Camera | None = None,
    focal: float | None = None,
    band: int | None = None,
    settings: Settings = SETTINGS,
) -> PriorAlignment:
    """Fit a motion-capture prior to a drawn sequence.

    Parameters
    ----------
    drawing : DrawnSequence
    prior_markers : (N, Mp, 3) float, metres: the prior clip's canonical markers (its world, Y up)
    prior_names : (Mp,) their names
    prior_fps : the clip's frame rate
    view : (azimuth, elevation) degrees in the prior's world; None: searched
    camera : a known camera (then the prior is registered under it instead of estimating a camera)
    focal : pixels, for camera estimation
    band : Sakoe-Chiba band of the time warp, drawn frames
    settings : the weights; this step uses its ``camera``, ``registration`` and ``warp`` sections
    """
    cuts = prior_cuts(prior_markers, prior_fps)
    if cuts.size:
        return _align_on_stretches(drawing, prior_markers, prior_names, prior_fps, cuts, view=view, camera=camera,
                                   focal=focal, band=band, settings=settings)
    camera_weights, registration_weights, warp_settings = settings.camera, settings.registration, settings.warp
    dcols, pcols, names = common_markers(drawing, prior_names)
    notes = []
    missing = [m for m in drawing.markers if m not in names]
    if missing:
        notes.append(f"the prior has no {', '.join(missing)}: left out")
    if len(names) < MIN_MARKERS:
        raise InputError(f"the drawing and the prior share only {len(names)} markers ({', '.join(names)}); need "
                         f"{MIN_MARKERS} or more", field="markers")
    drawn = drawing.points[:, dcols]
    prior = prior_markers[:, pcols]
    F = drawing.n_frames
    if camera is not None and camera.n_frames not in (1, F):
        raise InputError(f"the camera has {camera.n_frames} frames; the drawing has {F}", field="camera")

    search = None
    if view is None:
        # a known camera fixes the elevation of the view (its pitch toward the figure): only the azimuth,
        # the prior's turn, is searched
        elevations = {} if camera is None else {"elevations": (camera_elevation(camera.frames(F), drawn),)}
        search = search_view(drawn, drawing.fps, prior, prior_fps, names, band=band, warp_settings=warp_settings,
                             **elevations)
        view, mirrored = (search.best.azimuth, search.best.elevation), search.best.mirrored
        warp = search.warp
    else:
        mirrored = False
        warp = time_warp(drawn, drawing.fps, prior @ view_rotation(*view)[:2].T, prior_fps, band=band,
                         settings=warp_settings)
    captured = prior
    registration = estimate = None
    times = warp.prior_times
    if camera is None:
        def estimate_for(P, view, warp):
            """The cameras estimated for the prior P (as captured or mirrored) from the view search's view
            and timing: estimate; re-time under the perspective cameras; refine the timing with the camera;
            estimate again. Returns (estimate, warp, times, notes)."""
            def fit(t, weights=camera_weights):
                return estimate_camera(drawn, sample_prior(P, t), drawing.image_size, view, focal=focal, weights=weights)

            said = []
            est = fit(warp.prior_times)
            persp = perspective_prior(P, est.camera, warp.prior_times)
            if np.isfinite(persp[:, warp.columns]).all():
                warp = time_warp(drawn, drawing.fps, persp, prior_fps, band=band, columns=warp.columns,
                                 settings=warp_settings)
            else:  # clip frames far from the drawn stretch fall behind the drawn frames' cameras
                said.append("re-timing under the estimated cameras skipped: part of the clip projects behind them")
            per_frame = replace(camera_weights, window=0)
            t = refine_times(warp.prior_times, lambda t: fit(t, per_frame).per_frame_px, len(P))
            return fit(t), warp, t, said

        # both labellings kept to the end, each from its own view and timing, and chosen by the final cost:
        # the view search's labelling unless the other reprojects clearly better (by the margin used under
        # a known camera). Without a floor or a known camera a symmetric motion's two labellings reproject
        # alike (Watercolor-Man: 15.6 px as captured, 15.7 px mirrored), and the search's match over every
        # view is then the better evidence (there the mirrored one agrees with the artist's layers in 100 %
        # of the frames, the captured one in 89 %)
        candidates = [(mirrored, view, warp)]
        if search is not None and (not mirrored) in search.per_labelling:
            c, w = search.per_labelling[not mirrored]
            candidates.append((not mirrored, (c.azimuth, c.elevation), w))
        fits = []
        for lab, v, w in candidates:
            P = reflect_prior(captured, names) if lab else captured
            fits.append((lab, v, P) + estimate_for(P, v, w))
        margin = registration_weights.mirror_margin
        k = int(np.argmin([f[3].rms_px * (1.0 - margin if i == 0 else 1.0) for i, f in enumerate(fits)]))
        mirrored, view, prior, estimate, warp, times, said = fits[k]
        notes += said
        if len(fits) > 1:
            other = fits[1 - k][3].rms_px
            notes.append(f"labelling {'mirrored' if mirrored else 'as captured'} chosen by the camera fit: "
                         f"{estimate.rms_px:.1f} px against {other:.1f} px {'as captured' if mirrored else 'mirrored'}")
        cam = estimate.camera
        points = sample_prior(prior, times)
    else:
        cam = camera
        # both labellings registered; the one that fits the drawing is kept (the view search's 2D
        # match alone cannot tell a walk seen from its left from the mirrored walk seen from its right)
        starts = times if search is None else {
            m: w.prior_times for m, (_, w) in search.per_labelling.items()}
        fit = fit_under_camera(drawn, cam, captured, names, starts, prior_fps, drawing.fps,
                               weights=registration_weights, labellings=(mirrored, not mirrored),
                               warp_settings=warp_settings)
        registration, times = fit.registration, fit.times
        if fit.mirrored:
            prior = reflect_prior(captured, names)
        if fit.mirrored != mirrored:
            view = view_of_registration(registration, cam)
        mirrored = fit.mirrored
        if fit.other_rms_px is not None:
            notes.append(f"labelling {'mirrored' if mirrored else 'as captured'} chosen by the registration: "
                         f"{fit.rms_px:.1f} px against {fit.other_rms_px:.1f} px "
                         f"{'as captured' if mirrored else 'mirrored'}")
        points = registration.points
        lo, hi = registration_weights.scale_bounds
        if registration_weights.fit_scale and not lo * 1.001 < registration.scale < hi / 1.001:
            notes.append(f"the prior's size reached its bound (x{registration.scale:.2f}): the prior's actor is far "
                         "smaller or larger than the drawn character, or the fit is off")
        size = figure_size_px(drawn)
        if size > 0 and fit.rms_px > POSE_MISMATCH_RATIO * size:
            notes.append(f"the prior's poses differ from the drawing's: registered, it reprojects at {fit.rms_px:.1f} px "
                         f"RMS, {fit.rms_px / size:.0%} of the drawn figure's size ({size:.0f} px); its depths may be "
                         "off by tens of centimetres (a prior closer to the drawn motion fits better)")
    err = np.linalg.norm(cam.frames(F).project(points) - drawn, axis=-1)
    err[np.isnan(drawn[..., 0])] = np.nan
    R = view_rotation(*view)
    prior2d = sample_prior(prior, times) @ R[:2].T
    xm = retarget_upper_body(prior2d, drawn, names, names)
    final_warp = TimeWarp(np.rint(times).astype(int), times, warp.cost, warp.path, warp.columns)
    span = (times[-1] - times[0]) / prior_fps
    drawn_span = (F - 1) / drawing.fps
    if F > 2 and span < DEGENERATE_WARP * drawn_span:
        notes.append(f"the time warp matched the {drawn_span:.2f} s drawing to only {span:.2f} s of the prior: "
                     "the prior's motion may not resemble the drawing's")
    if mirrored:
        notes.append("mirrored: the prior is reflected (its left and right swapped), as if performed with the "
                     "other hand")
    notes += depth_check(drawn, points, cam.frames(F))
    return PriorAlignment(names, final_warp, (float(view[0]), float(view[1])), mirrored, search, cam,
                          camera is None, points, xm, err, registration, estimate, tuple(notes))


def prior_cuts(markers: np.ndarray, fps: float, speed: float = PRIOR_CUT_SPEED) -> np.ndarray:
    """(K,) int: the clip frames k after which the prior jumps (its markers' centre moves faster than
    ``speed`` m/s from frame k to k + 1: a cut, a looped clip's seam). markers (N, M, 3) metres."""
    if markers.shape[0] < 2:
        return np.zeros(0, int)
    centre = np.nanmean(markers, axis=1)
    step = np.linalg.norm(np.diff(centre, axis=0), axis=-1) * fps
    return np.flatnonzero(np.nan_to_num(step) > speed)


def _align_on_stretches(drawing: DrawnSequence, prior_markers: np.ndarray, prior_names, prior_fps: float,
                        cuts: np.ndarray, **kw) -> PriorAlignment:
    """:func:`align_prior` on each continuous stretch of a prior that jumps (``cuts``), the one that fits
    best kept (reprojection RMS of the fitted prior), its times counted in the whole clip: a warp
    across the jump would place the prior on both sides of it."""
    bounds = np.concatenate([[0], cuts + 1, [prior_markers.shape[0]]])
    tried, failed = [], []
    for a, b in zip(bounds[:-1], bounds[1:]):
        try:
            al = align_prior(drawing, prior_markers[a:b], prior_names, prior_fps, **kw)
        except (InputError, EstimationError) as exc:
            failed.append(f"{a}-{b - 1}: {exc}")
            continue
        tried.append((al.rms_px, int(a), int(b), al))
    jumps = ", ".join(str(int(k)) for k in cuts[:5]) + (" ..." if len(cuts) > 5 else "")
    if not tried:
        raise EstimationError(f"the prior jumps after clip frame(s) {jumps} (a cut or a looped clip's seam) and no "
                              f"continuous stretch of it fits: {'; '.join(failed[:3])}")
    rms, a, b, al = min(tried, key=lambda t: t[0])
    w = al.warp
    warp = TimeWarp(w.prior_frames + a, w.prior_times + a, w.cost, w.path, w.columns)
    note = (f"the prior jumps after clip frame(s) {jumps} (its markers move over {PRIOR_CUT_SPEED:g} m/s: a cut or a "
            f"looped clip's seam); fitted on each continuous stretch, kept frames {a}-{b - 1} ({rms:.1f} px)")
    return replace(al, warp=warp, notes=(note,) + tuple(al.notes))


@dataclass(frozen=True, eq=False)
class KeyframeFit:
    """The prior fitted to a drawing's keyframes only (``celproxy propagate``).

    keyframes : (K,) drawn frames the fit used. alignment : :func:`align_prior` on those frames.
    prior_times : (F,) fractional clip frame of every drawn frame (the keyframes' warp, interpolated).
    camera : every frame's camera (the keyframes' estimated parameters interpolated). prior_px : (F, M, 2)
    pixels, the prior's projection in the drawing's columns (NaN for markers the prior lacks).
    """

    keyframes: np.ndarray
    alignment: PriorAlignment
    prior_times: np.ndarray
    camera: Camera
    prior_px: np.ndarray


def fit_keyframes(drawing: DrawnSequence, keyframes: np.ndarray, prior_markers: np.ndarray, prior_names: tuple[str, ...],
                  prior_fps: float, *, view=None, focal: float | None = None, settings: Settings = SETTINGS) -> KeyframeFit:
    """Fit the prior to the keyframes of ``drawing`` (time warp, view, estimated camera, as
    :func:`align_prior` does, on the keyframes as a sequence of their own), then place the prior on
    every frame: its clip time and the camera's parameters (yaw, pitch, roll, centre) are interpolated
    linearly between the keyframes, and the prior sampled at those times is projected."""
    from .camera.estimate import camera_rotation

    keys = np.asarray(keyframes, int)
    F = drawing.n_frames
    al = align_prior(drawing.keyframes(keys), prior_markers, prior_names, prior_fps, view=view, focal=focal, settings=settings)
    dcols, pcols, names = common_markers(drawing, prior_names)
    frames = np.arange(F)
    times = np.interp(frames, keys, al.warp.prior_times)
    prior = prior_markers[:, pcols]
    if al.mirrored:
        prior = reflect_prior(prior, names)
    points = sample_prior(prior, times)
    P = al.estimate.params  # (K, 6): yaw, pitch, roll (degrees), centre (metres)
    angles = np.degrees(np.unwrap(np.radians(P[:, :3]), axis=0))
    Pf = np.stack([np.interp(frames, keys, col) for col in np.concatenate([angles, P[:, 3:]], axis=1).T], axis=1)
    R = camera_rotation(Pf[:, 0], Pf[:, 1], Pf[:, 2])
    K = al.camera.K[:1] if al.camera.K.ndim == 3 else al.camera.K[None]
    cam = Camera(np.repeat(K, F, axis=0), R, -np.einsum("fab,fb->fa", R, Pf[:, 3:]), drawing.image_size)
    px = np.full((F, len(drawing.markers), 2), np.nan)
    px[:, dcols] = cam.project(points)
    return KeyframeFit(keys, al, times, cam, px)


def camera_elevation(camera: Camera, drawn: np.ndarray) -> float:
    """The elevation (degrees, positive looking down) at which a known camera sees the drawn figure: the
    ray through the figure's centre pixel in each frame, its elevation the median over the frames drawn.

    camera : F frames (or one); drawn (F, M, 2) float, pixels, NaN where not drawn.
    """
    F = drawn.shape[0]
    cam = camera.frames(F)
    ok = np.isfinite(drawn[..., 0]).any(axis=1)
    if not ok.any():  # nothing drawn: the image centre's ray
        ok[:] = True
        drawn = np.broadcast_to(np.asarray(cam.image_size, float) / 2, (F, 1, 2))
    pix = np.concatenate([np.nanmedian(drawn[ok], axis=1), np.ones((int(ok.sum()), 1))], axis=1)
    rays = np.einsum("fji,fj->fi", cam.R[ok], np.linalg.solve(cam.K[ok], pix[..., None])[..., 0])  # Rᵀ K⁻¹ x
    back = -rays / np.linalg.norm(rays, axis=1, keepdims=True)
    return float(np.degrees(np.arcsin(np.median(back[:, 1]))))


def view_of_registration(registration: Registration, camera: Camera) -> tuple[float, float]:
    """The orthographic view (azimuth, elevation), degrees in the prior's world, of a known camera over the
    registered prior: the direction from the prior's centre to the camera centre, turned back by the
    registration's yaw, at the middle drawn frame."""
    F = registration.points.shape[0]
    cam = camera.frames(F)
    i = F // 2
    back = cam.centers()[i] - registration.points[i].mean(axis=0)
    back = back @ rotation_y(np.radians(registration.yaw))  # R_y(ψ)ᵀ applied: camera world → prior world
    n = np.linalg.norm(back)
    return (float(np.degrees(np.arctan2(back[0], back[2]))), float(np.degrees(np.arcsin(back[1] / n))))


def _spread(X: np.ndarray, vis: np.ndarray) -> np.ndarray:
    """(F,) the diagonal of each frame's bounding box over the ``vis`` (F, M) markers of X (F, M, D);
    NaN where fewer than two are visible."""
    hi = np.where(vis[..., None], X, -np.inf).max(axis=1)
    lo = np.where(vis[..., None], X, np.inf).min(axis=1)
    many = vis.sum(1) >= 2
    return np.where(many, np.linalg.norm(np.where(many[:, None], hi - lo, 0.0), axis=-1), np.nan)


def figure_size_px(drawn: np.ndarray) -> float:
    """The drawn figure's size: its bounding box's diagonal over the drawn markers (pixels), the median
    over the frames with two or more; 0.0 where there is none. drawn (F, M, 2), NaN where not drawn."""
    spread = _spread(drawn, np.isfinite(drawn[..., 0]))
    return float(np.nanmedian(spread)) if np.isfinite(spread).any() else 0.0


def depth_check(drawn: np.ndarray, points: np.ndarray, camera: Camera) -> list[str]:
    """Warnings when the fitted prior is not where the drawing says it is.

    ``drawn`` (F, M, 2) px, ``points`` (F, M, 3) m, ``camera`` with F frames. The depth the drawing implies
    is the pinhole's z ≈ f · (the markers' spread across the view) / (their spread in pixels), per frame:
    the character behind the camera, or its median depth off by more than
    :data:`~celproxy.config.PLAUSIBLE_DEPTH_RATIO` from that, is reported with the numbers. The spread
    across the view is in the camera's x and y (a standing figure seen from above is short in the
    image because it is foreshortened, not because it is far).
    """
    z = camera.depth(points)  # (F, M)
    out = []
    behind = int((np.nanmin(z, axis=1) <= 0).sum())
    if behind:
        out.append(f"the fitted prior lies behind the camera in {behind} of {len(z)} frames (depth down to "
                   f"{np.nanmin(z):.2f} m): the camera or the registration is wrong")
        return out
    vis = np.isfinite(drawn[..., 0])
    if not (vis.sum(1) >= 2).any():
        return out
    spread2d, spread3d = _spread(drawn, vis), _spread(camera.to_camera(points)[..., :2], vis)
    f = camera.K[:, 0, 0]
    ok = np.isfinite(spread2d) & (spread2d > 1.0)
    if not ok.any():
        return out
    implied = float(np.median(f[ok] * spread3d[ok] / spread2d[ok]))
    median = float(np.median(np.nanmedian(z, axis=1)))
    if max(median / implied, implied / median) > PLAUSIBLE_DEPTH_RATIO:
        out.append(f"the fitted prior is {median:.2f} m from the camera but the drawing's size implies about "
                   f"{implied:.2f} m: the camera (its focal length or position) may not be the drawing's")
    return out


# ------------------------------------------------------------------------------------ the proxies

LEVELS: tuple[str, ...] = ("points", "volumes", "skeleton")


def check_levels(levels: tuple[str, ...]) -> None:
    """Refuse an empty list of levels or one not in :data:`LEVELS` (InputError, field ``levels``)."""
    bad = [lv for lv in levels if lv not in LEVELS]
    if bad or not levels:
        raise InputError(f"unknown level(s) {', '.join(bad) or '(none)'}; expected {', '.join(LEVELS)}", field="levels")


@dataclass(frozen=True, eq=False)
class SolveResult:
    """proxy : the proxies. alignment : the fitted prior. reprojection_px : (F, M) of the attachment
    points (NaN where not drawn). warnings : what went wrong on the way (scan failures, ...).
    skeleton : level 3, when it ran."""

    proxy: Proxy
    alignment: PriorAlignment
    reprojection_px: np.ndarray
    warnings: tuple[str, ...]
    skeleton: SkeletonResult | None = None


def solve_proxy(
    drawing: DrawnSequence,
    alignment: PriorAlignment,
    *,
    levels: tuple[str, ...] = ("points", "volumes"),
    point_markers: tuple[str, ...] | None = None,
    images: list[np.ndarray | None] | None = None,
    masks: list[np.ndarray | None] | None = None,
    prior_motion: Motion | None = None,
    prior_profile: ResolvedProfile | None = None,
    prior_markers: np.ndarray | None = None,
    pca_sets: list[np.ndarray] = (),
    settings: Settings = SETTINGS,
) -> SolveResult:
    """Levels 1 and 2 on a drawing whose prior has been fitted (:func:`align_prior`).

    Parameters
    ----------
    drawing : DrawnSequence
    alignment : PriorAlignment
    levels : of ``"points"``, ``"volumes"``, ``"skeleton"``
    prior_motion, prior_profile : the prior clip (at its own rate) and its rig's marker profile, for
        level 3; pca_sets : extra clips' markers (N_k, M, 3) in ``alignment.markers`` columns
    point_markers : the markers whose attachment points are reported (default: all)
    images, masks : per frame, the drawing (H, W[, 3]) and its figure mask, as arrays, or None —
        for the limb-width scan of level 2
    settings : the weights; the levels use its ``points``, ``scan`` and ``skeleton`` sections
    """
    check_levels(levels)
    if "skeleton" in levels and (prior_motion is None or prior_profile is None or prior_markers is None):
        raise ValueError("level 3 needs prior_motion, prior_profile and prior_markers")
    names = alignment.markers
    if point_markers is not None:
        absent = [m for m in point_markers if m not in names]
        if absent:
            raise InputError(f"--points names markers the drawing and prior do not share: {', '.join(absent)}",
                             field="points")
    F = drawing.n_frames
    dcols = [drawing.markers.index(m) for m in names]
    drawn = drawing.points[:, dcols]
    warnings: list[str] = list(alignment.notes)
    cam = alignment.camera.frames(F)
    ap = solve_attachment_points(drawn, cam, alignment.prior_points, settings.points)
    err = np.linalg.norm(cam.project(ap.points) - drawn, axis=-1)
    err[np.isnan(drawn[..., 0])] = np.nan
    filled_counts = ap.filled.sum(axis=0)
    for m, n in zip(names, filled_counts):
        if n:
            warnings.append(f"{m}: not drawn in {n} frame(s); filled from the prior and smoothness")
    volumes, spheres = (), ()
    if "volumes" in levels:
        quads = _limb_quads(drawing, names, images, masks, warnings, settings.scan)
        volumes, spheres = solve_volumes(ap.points, names, cam, quads)
        for v in volumes:
            if all(s == "default" for s in v.source):
                r1, r2 = (round(float(r), 3) for r in v.radius[0])
                warnings.append(f"{v.name}: no quadrilateral in any frame; default radii ({r1}, {r2}) m")
    skeleton = None
    if "skeleton" in levels:
        skeleton = solve_skeleton(alignment, prior_motion, prior_profile, prior_markers, drawing.fps, pca_sets,
                                  settings.skeleton, drawn=drawn, points=ap.points)
        if skeleton.subspace.note and skeleton.lengths is None:  # the subspace is the paper's level 3's
            warnings.append(skeleton.subspace.note)
    points = ap.points.copy()
    if point_markers is not None:
        keep = np.isin(np.array(names), np.array(point_markers))
        points[:, ~keep] = np.nan
    proxy = Proxy(names, drawing.fps, drawing.image_size, cam, points, ap.filled, alignment.warp.prior_frames,
                  volumes, spheres)
    return SolveResult(proxy, alignment, err, tuple(warnings), skeleton)


def solve_skeleton(alignment: PriorAlignment, prior_motion: Motion, prior_profile: ResolvedProfile,
                   prior_markers: np.ndarray, fps: float, pca_sets=(),
                   weights: SkeletonWeights = SKELETON_WEIGHTS, *, drawn: np.ndarray | None = None,
                   points: np.ndarray | None = None) -> SkeletonResult:
    """Level 3: the skeleton's markers in closed form, then joint angles on the prior's rig.

    With ``drawn`` (F, M, 2) and the level-1 ``points`` (F, M, 3), and ``weights.follow_drawing``: the
    skeleton in the drawing's proportions, every marker on its drawn ray, the feet planted
    (:mod:`celproxy.proxies.drawn_skeleton`); else the paper's closed form on x^m (§3.4.3) with the
    prior's bone lengths.

    prior_markers : (N, M, 3) the prior clip's markers in ``alignment.markers`` columns (unmirrored).
    fps : the drawing's frame rate (the skeleton's).
    pca_sets : more clips' markers, same columns, for the activity-specific subspace.
    """
    names = alignment.markers
    if "pelvis" not in names:
        raise InputError("level 3 needs the pelvis marker in the drawing", field="markers")
    joint_names = names
    if alignment.mirrored:
        # the prior was mirrored geometrically: mirror its motion the same way, so that the skeleton's
        # left arm is the drawing's left arm (on the left side)
        prior_motion, paired = mirror_motion(prior_motion)
        prior_markers = reflect_prior(prior_markers, names)
        pca_sets = [reflect_prior(s, names) for s in pca_sets]
        if not paired:  # joints not paired by name: the drawing's left markers go on the prior's right joints
            joint_names = tuple(mirror_name(m) for m in names)
    prior = prior_markers
    times = alignment.warp.prior_times
    X_prior = sample_prior(prior, times)
    lengths = bone_lengths(prior, names)
    root = names.index("pelvis")
    sub = pca_subspace([prior] + list(pca_sets), root, weights.pca_dims)
    base = sample_motion(prior_motion, times, fps)
    reg = alignment.registration
    F = X_prior.shape[0]
    yaw, centre, offsets, scale = (0.0, np.zeros(3), np.zeros((F, 3)), 1.0) if reg is None else (
        reg.yaw, reg.centre, reg.frame_offsets(), reg.scale)
    R = rotation_y(np.radians(yaw))
    marker_joints = ResolvedProfile(prior_profile.profile, joint_names, tuple(prior_profile.joint_of(m) for m in joint_names))
    follow = weights.follow_drawing and drawn is not None and points is not None
    drawn_lengths = contacts = None
    if follow:
        contacts, _ = confirm_contacts(foot_contacts(prior, prior_motion.fps, times, names, weights), points, weights)
        segments = marker_segments(prior_motion.skeleton, prior_profile, joint_names)
        lengths = {(a, c): float(np.linalg.norm(prior[:, a] - prior[:, c], axis=-1).mean()) for a, c in segments}
        drawn_lengths = drawing_bone_lengths(points, drawn, names, segments, {k: scale * v for k, v in lengths.items()},
                                             weights)
        solved = solve_markers_on_rays(drawn, alignment.camera, points, alignment.prior_points, root,
                                       drawn_lengths.lengths, contacts, weights)
        solved_prior_world = ((solved - centre - offsets[:, None]) / scale) @ R + centre
        base = _in_proportions(base, prior_profile, joint_names,
                               {key: v / scale for key, v in drawn_lengths.lengths.items()}, lengths)
        base = fit_branch_offsets(base, prior_profile, joint_names, solved_prior_world, weights)
        motion = markers_to_motion(base, prior_profile, joint_names, solved_prior_world, weights.branch_aim_rounds)
        # the root's path: per frame the translation that best carries the joints onto the solved
        # markers, the planted feet weighted as in the solve (the joint angles leave a small gap)
        fk = motion.markers(marker_joints)
        wgt = np.where(contacts >= 0, weights.contact ** 2, weights.ray ** 2)[..., None]
        shift = (wgt * (solved_prior_world - fk)).sum(axis=1) / wgt.sum(axis=1)
        pos = motion.joint_positions()  # known from the joint angles' pass
        motion = replace(motion, root_translation=motion.root_translation + shift).with_positions(pos + shift[:, None])
    else:
        solved = solve_skeleton_markers(alignment.modified_pose, X_prior, alignment.view, names, lengths, sub, weights)
        motion = markers_to_motion(base, prior_profile, joint_names, solved, weights.branch_aim_rounds)
        if reg is not None:
            solved = scale * (solved - centre) @ R.T + centre + offsets[:, None]
    if reg is not None:
        motion = place(motion, yaw, centre, offsets, scale)
    fk = motion.markers(marker_joints)
    return SkeletonResult(motion, fk, solved, sub, drawn_lengths, contacts)


def _in_proportions(base: Motion, profile: ResolvedProfile, joint_names: tuple[str, ...],
                    targets: dict[tuple[int, int], float], prior_lengths: dict[tuple[int, int], float]) -> Motion:
    """``base`` with each segment's bones scaled to its target length {(a, c): metres, the prior's
    world} (marker columns of ``joint_names``): every offset on the hierarchy's path from joint a's joint
    down to c's, by target / the prior's mean marker distance (a segment whose end is not below its
    start keeps its bones). A segment the rig draws with no length (two markers on one point, such as a
    neck joint at the chest's: nothing to scale) gets it: its first bone is given the target length,
    pointing the way the bones below it go at rest (up where none do)."""
    skel = base.skeleton
    offsets = skel.offsets.copy()
    k = np.ones(skel.n_joints)
    children = {j: np.flatnonzero(skel.parents == j) for j in range(skel.n_joints)}
    for (a, c), L in targets.items():
        ja, jc = profile.joint_of(joint_names[a]), profile.joint_of(joint_names[c])
        path, j = [], jc
        while j >= 0 and j != ja:
            path.append(j)
            j = int(skel.parents[j])
        if j != ja or not path:
            continue
        rest = float(np.linalg.norm(skel.offsets[path].sum(axis=0)))
        if rest > 1e-3 and prior_lengths[(a, c)] > 1e-3:
            k[path] = L / prior_lengths[(a, c)]
            continue
        below, j = np.zeros(3), jc  # the rest direction of the bones below the segment's end
        while np.linalg.norm(below) < 1e-6 and len(children[j]):
            j = int(children[j][0])
            below = below + skel.offsets[j]
        up = below / np.linalg.norm(below) if np.linalg.norm(below) >= 1e-6 else np.array([0.0, 1.0, 0.0])
        offsets[path[-1]] = L * up  # the path's first bone, below joint a
    jt = None
    if base.joint_translations is not None:  # per-frame offsets: scaled alike (a lengthened bone: its rest one)
        jt = base.joint_translations * k[None, :, None]
        changed = np.flatnonzero(np.any(offsets != skel.offsets, axis=1))
        jt[:, changed] = offsets[changed]
    return Motion(base.fps, Skeleton(skel.names, skel.parents, offsets * k[:, None], skel.end_sites),
                  base.root_translation, base.rotations, jt)


def _limb_quads(drawing, names, images, masks, warnings,
                scan: ScanSettings) -> dict[str, tuple[np.ndarray, list[str]]]:
    """Per limb: (F, 4, 2) quadrilaterals from the drawing's boxes, else from the image scan."""
    F = drawing.n_frames
    out: dict[str, tuple[np.ndarray, list[str]]] = {}
    for limb in LIMBS:
        if limb.start in names and limb.end in names:
            out[limb.name] = (np.full((F, 4, 2), np.nan), ["default"] * F)
    for limb, arr in drawing.boxes.items():
        if limb in out:
            ok = ~np.isnan(arr).any(axis=(1, 2))
            out[limb][0][ok] = arr[ok]
            for i in np.flatnonzero(ok):
                out[limb][1][i] = "box"
    have_images = images is not None and any(im is not None for im in images)
    if not have_images:
        if not drawing.boxes:
            warnings.append("no images and no limb boxes: collision volumes use default radii")
        return out
    limbs = {lb.name: lb for lb in LIMBS}
    failures: dict[str, tuple[list[int], str]] = {}  # limb -> (frames, last reason)
    one_sided: dict[str, int] = {}  # limb -> frames measured on one side only
    for i in range(F):
        if images[i] is None:
            continue
        pts = {m: tuple(drawing.points[i, drawing.markers.index(m)]) for m in names
               if not np.isnan(drawing.points[i, drawing.markers.index(m), 0])}
        for res in scan_limbs(images[i], pts, mask=None if masks is None else masks[i], settings=scan):
            if res.limb not in out or out[res.limb][1][i] == "box":
                continue
            if res.quad is not None:
                out[res.limb][0][i] = res.quad
                out[res.limb][1][i] = "scan"
                if res.one_sided:
                    one_sided[res.limb] = one_sided.get(res.limb, 0) + 1
            else:
                lb = limbs[res.limb]
                half = one_end(res, pts[lb.start], pts[lb.end])
                if half is not None:  # used where no frame of the limb is measured at both ends (solve_volumes)
                    out[res.limb][0][i] = half.quad
                    out[res.limb][1][i] = "borrowed"
                frames, _ = failures.get(res.limb, ([], ""))
                reason = (res.warning or "no edge found").removeprefix(f"{res.limb}: ")
                failures[res.limb] = (frames + [i], reason)
    for limb, (frames, reason) in failures.items():
        warnings.append(f"{limb}: limb-width scan failed in {len(frames)} frame(s) ({reason})")
        borrowed = out[limb][1].count("borrowed")
        if borrowed and not {"box", "scan"} & set(out[limb][1]):
            warnings.append(f"{limb}: measured at one end only in {borrowed} frame(s); the other end's radius is "
                            "borrowed from it")
    for limb, n in one_sided.items():
        warnings.append(f"{limb}: width measured on one side in {n} frame(s) (the other side lies against more "
                        "paint; taken as symmetric)")
    return out
