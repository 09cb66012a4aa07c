"""The chain of steps on arrays: time warp, view, camera (estimated or registered), modified pose.

One function per stage of METHOD.md, each taking arrays and returning a frozen result. The CLI and the
demo call these; nothing here touches files.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from .camera.estimate import CameraEstimate, estimate_camera
from .config import CAMERA_WEIGHTS, REGISTRATION_WEIGHTS, CameraWeights, RegistrationWeights
from .core.camera import Camera, view_rotation
from .core.drawing import DrawnSequence
from .errors import InputError
from .prior.descriptor import retarget_upper_body
from .prior.register import Registration, register_prior
from .prior.timewarp import TimeWarp, time_warp
from .prior.view import ViewEstimate, mirror_permutation, search_view

__all__ = ["PriorAlignment", "common_markers", "sample_prior", "refine_times", "align_prior"]

#: Sub-frame timing refinement: clip frames searched on each side of the DTW's time, in steps.
REFINE_SPAN: float = 1.5
REFINE_STEPS: int = 5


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


def sample_prior(markers: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Prior markers at fractional clip frames, by linear interpolation. (N, M, 3) → (F, M, 3)."""
    n = markers.shape[0]
    t = np.clip(np.asarray(times, float), 0, n - 1)
    lo = np.floor(t).astype(int)
    hi = np.minimum(lo + 1, n - 1)
    w = (t - lo)[:, None, None]
    return (1 - w) * markers[lo] + w * markers[hi]


def refine_times(times: np.ndarray, frame_cost: Callable[[np.ndarray], np.ndarray], span: float = REFINE_SPAN) -> np.ndarray:
    """Sub-frame timing of the prior, jointly with the camera.

    For a few offsets of every drawn frame's clip time, ``frame_cost(times)`` fits the cameras to the
    prior at those times and returns each frame's reprojection error (F,); each frame keeps the offset
    with the least error, refined by a parabola through its neighbours. DTW alone leaves the timing
    coarse (half a clip frame at best) and a camera fitted to a mistimed pose turns to make up for it.

    Returns (F,) clip frames, kept monotone.
    """
    offs = np.linspace(-span, span, REFINE_STEPS)
    C = np.stack([frame_cost(times + o) ** 2 for o in offs], axis=1)  # (F, S)
    best = np.argmin(C, axis=1)
    out = times + offs[best]
    i = np.flatnonzero((best > 0) & (best < REFINE_STEPS - 1))
    c0, c1, c2 = C[i, best[i] - 1], C[i, best[i]], C[i, best[i] + 1]
    den = c0 - 2 * c1 + c2
    shift = np.where(den > 0, 0.5 * (c0 - c2) / np.where(den > 0, den, 1.0), 0.0)
    out[i] += np.clip(shift, -0.5, 0.5) * (offs[1] - offs[0])
    return np.maximum.accumulate(out)


def _perspective_prior(markers: np.ndarray, camera: Camera, times: np.ndarray) -> np.ndarray:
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
    prior_root: np.ndarray | None = None,
    view: tuple[float, float] | None = None,
    camera: Camera | None = None,
    focal: float | None = None,
    band: int | None = None,
    camera_weights: CameraWeights = CAMERA_WEIGHTS,
    registration_weights: RegistrationWeights = REGISTRATION_WEIGHTS,
) -> PriorAlignment:
    """Fit a motion-capture prior to a drawn sequence.

    Parameters
    ----------
    drawing : DrawnSequence
    prior_markers : (N, Mp, 3) float, metres: the prior clip's canonical markers (its world, Y up)
    prior_names : (Mp,) their names
    prior_fps : the clip's frame rate
    prior_root : (N, 3) float, metres: the clip's root path (for registration; default its pelvis)
    view : (azimuth, elevation) degrees in the prior's world; None: searched
    camera : a known camera (then the prior is registered under it instead of estimating a camera)
    focal : pixels, for camera estimation
    band : Sakoe-Chiba band of the time warp, drawn frames
    """
    dcols, pcols, names = common_markers(drawing, prior_names)
    notes = []
    missing = [m for m in drawing.markers if m not in names]
    if missing:
        notes.append(f"the prior has no {', '.join(missing)}: left out")
    if len(names) < 4:
        raise InputError(f"the drawing and the prior share only {len(names)} markers ({', '.join(names)}); need 4 or more",
                         field="markers")
    drawn = drawing.points[:, dcols]
    prior = prior_markers[:, pcols]
    F = drawing.n_frames
    if camera is not None and camera.n_frames not in (1, F):
        raise InputError(f"the camera has {camera.n_frames} frames; the drawing has {F}", field="camera")

    search = None
    if view is None:
        search = search_view(drawn, drawing.fps, prior, prior_fps, names, band=band)
        view, mirrored = (search.best.azimuth, search.best.elevation), search.best.mirrored
        warp = search.warp
    else:
        mirrored = False
        warp = time_warp(drawn, drawing.fps, prior @ view_rotation(*view)[:2].T, prior_fps, band=band)
    if mirrored:
        prior = prior[:, mirror_permutation(names)]
        notes.append("mirrored: the drawing's left/right labels match the prior's right/left")

    registration = estimate = None
    times = warp.prior_times
    if camera is None:
        def fit(t, weights=camera_weights):
            return estimate_camera(drawn, sample_prior(prior, t), drawing.image_size, view, focal=focal, weights=weights)

        # estimate; re-time under the perspective cameras; refine the timing with the camera; estimate again
        estimate = fit(times)
        warp = time_warp(drawn, drawing.fps, _perspective_prior(prior, estimate.camera, times), prior_fps,
                         band=band, columns=warp.columns)
        per_frame = replace(camera_weights, window=0)
        times = refine_times(warp.prior_times, lambda t: fit(t, per_frame).per_frame_px)
        estimate = fit(times)
        cam = estimate.camera
        points = sample_prior(prior, times)
    else:
        cam = camera
        root = prior[:, names.index("pelvis")] if prior_root is None and "pelvis" in names else prior_root
        if root is None:
            root = prior.mean(axis=1)
        registration = register_prior(drawn, cam, sample_prior(prior, times), root, times, weights=registration_weights)
        points = registration.points
    err = np.linalg.norm(cam.frames(F).project(points) - drawn, axis=-1)
    err[np.isnan(drawn[..., 0])] = np.nan
    R = view_rotation(*view)
    prior2d = sample_prior(prior, times) @ R[:2].T
    xm = retarget_upper_body(prior2d, drawn, names, names)
    final_warp = TimeWarp(np.rint(times).astype(int), times, warp.cost, warp.path, warp.columns)
    return PriorAlignment(names, final_warp, (float(view[0]), float(view[1])), mirrored, search, cam,
                          camera is None, points, xm, err, registration, estimate, tuple(notes))
