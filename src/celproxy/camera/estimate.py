"""Per-frame camera estimation (paper §3.3; METHOD.md step 3).

The drawing cannot tell camera motion from character motion. Assume the character's root moves as
in the time-aligned prior; what the drawn markers do beyond that is the camera. Per frame i the
camera has fixed intrinsics (focal length given, principal point at the image centre, zero skew) and
extrinsics ρ(i) = (yaw, pitch, roll, centre), found by minimising

    ω₁ e_g + ω₂ e_l + ω₃ e_o + ω₄ e_s

over the whole sequence at once (one sparse non-linear least squares; each frame's residuals depend
on its own ρ and, through e_s, its neighbour's): e_g the reprojection error of the prior over a
window of frames around i, e_l the camera kept above height µ, e_o the roll, e_s the frame-to-frame
change of ρ. Weights: :class:`celproxy.config.CameraWeights` (the paper's by default).

Initialisation (the paper: roll 0, yaw and pitch from the orthographic guess, the centre placed so
the first prior pose fits the image): here the centre of *every* frame is placed by a weak-perspective
fit of that frame's prior pose to its drawn pose, which keeps a moving character in view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from ..config import CAMERA_WEIGHTS, DEFAULT_FOCAL_FACTOR, CameraWeights
from ..core.camera import Camera, intrinsics, view_rotation
from ..errors import EstimationError

__all__ = ["CameraEstimate", "camera_rotation", "estimate_camera", "MIN_MARKERS"]

#: A frame's window must hold at least this many drawn markers, not all on one line.
MIN_MARKERS: int = 4


@dataclass(frozen=True, eq=False)
class CameraEstimate:
    """camera : the per-frame cameras. params : (F, 6) yaw, pitch, roll (degrees), centre (metres).
    rms_px : RMS reprojection error of the prior (frame i under camera i). per_frame_px : (F,)."""

    camera: Camera
    params: np.ndarray
    rms_px: float
    per_frame_px: np.ndarray
    iterations: int


def camera_rotation(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """World→camera rotations (F, 3, 3) from yaw (azimuth), pitch (elevation) and roll, degrees.

    ``R = Rz(roll) · view_rotation(yaw, pitch)`` (see :func:`celproxy.core.camera.view_rotation`):
    roll turns the image about the optical axis. Vectorised.
    """
    az, el, r = (np.deg2rad(np.atleast_1d(np.asarray(a, float))) for a in (yaw, pitch, roll))
    back = np.stack([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)], -1)
    forward = -back
    right = np.stack([np.cos(az), np.zeros_like(az), -np.sin(az)], -1)
    down = np.cross(forward, right)
    c, s_ = np.cos(r)[:, None], np.sin(r)[:, None]
    return np.stack([c * right - s_ * down, s_ * right + c * down, forward], axis=1)


def _check_frames(vis: np.ndarray, drawn: np.ndarray, window: int) -> None:
    F = vis.shape[0]
    for i in range(F):
        lo, hi = max(0, i - window), min(F, i + window + 1)
        pts = drawn[lo:hi][vis[lo:hi]]
        if len(pts) < MIN_MARKERS:
            raise EstimationError(
                f"camera estimation: frame {i} and its neighbours show {len(pts)} drawn marker(s); "
                f"need at least {MIN_MARKERS}"
            )
        c = pts - pts.mean(axis=0)
        sv = np.linalg.svd(c, compute_uv=False)
        if sv.size < 2 or sv[1] < 1e-6 * max(sv[0], 1e-12):
            raise EstimationError(f"camera estimation: frame {i}: the drawn markers lie on one line (degenerate pose)")


def _weak_perspective_centre(prior_i, drawn_i, R, K):
    """Camera centre that puts a pose where it is drawn, at the depth that gives it its drawn size."""
    u = prior_i @ R[:2].T
    du, dx = u - u.mean(0), drawn_i - drawn_i.mean(0)
    s = np.sqrt((dx ** 2).sum() / max((du ** 2).sum(), 1e-12))  # pixels per metre
    z = K[0, 0] / max(s, 1e-9)
    ray = np.linalg.solve(K, np.append(drawn_i.mean(0), 1.0))
    return prior_i.mean(0) - R.T @ (z * ray)


def estimate_camera(
    drawn: np.ndarray,
    prior: np.ndarray,
    image_size: tuple[int, int],
    view: tuple[float, float],
    *,
    focal: float | None = None,
    weights: CameraWeights = CAMERA_WEIGHTS,
    whole_sequence: bool = True,
) -> CameraEstimate:
    """Estimate the artist's per-frame camera.

    Parameters
    ----------
    drawn : (F, M, 2) float, pixels, NaN where missing
    prior : (F, M, 3) float, metres: the time-aligned prior's markers (its own world, Y up)
    image_size : (width, height) pixels
    view : (azimuth, elevation) degrees, in the prior's world: the orthographic first guess
    focal : pixels (default :data:`~celproxy.config.DEFAULT_FOCAL_FACTOR` × width)
    whole_sequence : solve all frames in one sparse problem (True), or frame by frame (the baseline;
        no smoothness term)

    Raises
    ------
    EstimationError
        A frame (with its window) has too few drawn markers, or they are collinear.
    """
    F, M = drawn.shape[:2]
    if prior.shape != (F, M, 3):
        raise ValueError(f"prior must be (F, M, 3) = ({F}, {M}, 3); got {prior.shape}")
    vis = ~np.isnan(drawn[..., 0])
    W = int(weights.window)
    _check_frames(vis, drawn, W)
    f = float(focal) if focal is not None else DEFAULT_FOCAL_FACTOR * image_size[0]
    K = intrinsics(f, image_size)
    target = np.where(vis[..., None], drawn, 0.0)

    R0 = view_rotation(*view)
    x0 = np.zeros((F, 6))
    x0[:, 0], x0[:, 1] = view
    for i in range(F):
        x0[i, 3:] = _weak_perspective_centre(prior[i, vis[i]], drawn[i, vis[i]], R0, K) if vis[i].sum() >= 2 else np.nan
    bad = np.isnan(x0[:, 3])
    if bad.any():  # frames with under two markers: take the neighbours' centre
        good = np.flatnonzero(~bad)
        for c in range(3, 6):
            x0[bad, c] = np.interp(np.flatnonzero(bad), good, x0[good, c])

    offsets = np.arange(-W, W + 1)
    wwin = np.where(offsets == 0, 1.0, weights.window_weight)
    n_w = len(offsets)
    n_frame = n_w * M * 2 + 2

    def frame_block(P: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """Residuals (len(frames), n_frame) of the given frames' windows under their own cameras."""
        R = camera_rotation(P[:, 0], P[:, 1], P[:, 2])
        t = -np.einsum("fab,fb->fa", R, P[:, 3:])
        js = frames[:, None] + offsets[None, :]
        valid = (js >= 0) & (js < F)
        js = np.clip(js, 0, F - 1)
        Xc = np.einsum("fab,fwmb->fwma", R, prior[js]) + t[:, None, None, :]
        h = Xc @ K.T
        z = h[..., 2:3]
        ok = z > 1e-6
        x = np.where(ok, h[..., :2] / np.where(ok, z, 1.0), 1e4)
        use = (valid[:, :, None] & vis[js])[..., None]
        r = np.where(use, (x - target[js]) * wwin[None, :, None, None], 0.0).reshape(len(frames), -1)
        extra = np.stack([weights.ground * np.maximum(0.0, weights.mu - P[:, 4]), weights.roll * P[:, 2]], -1)
        return np.concatenate([weights.reprojection * r, extra], axis=1)

    all_frames = np.arange(F)

    def residuals(x):
        P = x.reshape(F, 6)
        parts = [frame_block(P, all_frames).ravel()]
        if F > 1:
            parts.append(weights.smoothness * np.diff(P, axis=0).ravel())
        return np.concatenate(parts)

    if whole_sequence:
        n_res = F * n_frame + (6 * (F - 1) if F > 1 else 0)
        S = lil_matrix((n_res, 6 * F), dtype=int)
        for i in range(F):
            S[i * n_frame:(i + 1) * n_frame, 6 * i:6 * i + 6] = 1
        base = F * n_frame
        for i in range(F - 1):
            for c in range(6):
                S[base + 6 * i + c, 6 * i + c] = 1
                S[base + 6 * i + c, 6 * (i + 1) + c] = 1
        sol = least_squares(residuals, x0.ravel(), jac_sparsity=S, method="trf", x_scale="jac", max_nfev=100)
        P = sol.x.reshape(F, 6)
        iters = int(sol.nfev)
    else:
        P = np.empty((F, 6))
        iters = 0
        for i in range(F):
            sol = least_squares(lambda p: frame_block(p[None], np.array([i]))[0], x0[i], method="lm", max_nfev=200)
            P[i] = sol.x
            iters += int(sol.nfev)
    Rs = camera_rotation(P[:, 0], P[:, 1], P[:, 2])
    ts = -np.einsum("fab,fb->fa", Rs, P[:, 3:])
    cam = Camera(np.broadcast_to(K, (F, 3, 3)), Rs, ts, image_size)
    err = np.linalg.norm(cam.project(prior) - drawn, axis=-1)
    err = np.where(vis, err, np.nan)
    per_frame = np.sqrt(np.nanmean(err ** 2, axis=1))
    rms = float(np.sqrt(np.nanmean(err ** 2)))
    if not np.isfinite(rms):
        raise EstimationError("camera estimation: the prior ended up behind the camera")
    return CameraEstimate(cam, P, rms, per_frame, iters)
