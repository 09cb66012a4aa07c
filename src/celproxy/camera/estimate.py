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
from scipy.linalg import solveh_banded
from scipy.optimize import least_squares

from ..config import CAMERA_WEIGHTS, DEFAULT_FOCAL_FACTOR, MIN_MARKERS, CameraWeights
from ..core.camera import Camera, intrinsics, view_rotation
from ..core.checks import Shapes
from ..errors import EstimationError

__all__ = ["CameraEstimate", "camera_rotation", "estimate_camera"]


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


#: Levenberg–Marquardt of the whole-sequence solve: iterations at most, the relative decrease of the
#: cost below which it stops, and the forward-difference step of the Jacobian (relative, with a floor).
LM_MAX_ITERATIONS = 100
LM_TOLERANCE = 1e-8
LM_STEP = 1e-6


def _banded(JtJ: np.ndarray, smoothness: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """The LM matrix blockdiag(JᵀJ) + smoothness² (DᵀD ⊗ I₆), damped by (1 + lam) on its diagonal, in
    ``scipy.linalg.solveh_banded``'s upper form (7, 6F) — a frame's 6 × 6 block and the smoothness
    coupling of a parameter with the same parameter of the next frame, 6 places on — and its diagonal."""
    F = JtJ.shape[0]
    n = 6 * F
    ab = np.zeros((7, n))
    s2 = smoothness ** 2
    for k in range(6):  # within a frame's block: entries (a, a + k)
        band = np.zeros((F, 6))
        band[:, k:] = np.stack([JtJ[:, a - k, a] for a in range(k, 6)], axis=1) if k < 6 else 0.0
        ab[6 - k] = band.ravel()  # ab[u − k, j] = H[j − k, j], j = 6 f + a
    deg = np.full(F, 2.0)
    deg[[0, -1]] = 1.0
    if F == 1:
        deg[:] = 0.0
    diag = ab[6] + s2 * np.repeat(deg, 6)
    ab[6] = diag * (1.0 + lam)
    ab[0, 6:] = -s2  # H[j − 6, j]: the same parameter, one frame on
    return ab, diag


def _whole_sequence_lm(frame_block, x0: np.ndarray, smoothness: float, jacobian=None) -> tuple[np.ndarray, int]:
    """Minimise Σ_i ‖frame_block(ρ_i)‖² + smoothness² Σ_i ‖ρ_{i+1} − ρ_i‖² over all ρ (F, 6).

    Levenberg–Marquardt with the exact step. Why not scipy's ``least_squares``: its sparse trust-region
    step is an inexact LSMR solve, which on this problem (residuals in pixels, a very weak smoothness
    coupling) needs many more iterations as the sequence grows — time grew like frames² (48 s at 2,000
    frames). Here each frame's residuals depend on its own 6 parameters only, so JᵀJ is block-diagonal
    and the smoothness couples each parameter with the same one of the next frame: the system is banded
    (half-bandwidth 6), solved by a banded Cholesky (``solveh_banded``), linear in the frames. The
    Jacobian is ``jacobian(ρ) → (r, J)`` when given (exact), else 6 forward differences over all frames
    at once. Returns (ρ (F, 6), residual evaluations).
    """
    F = x0.shape[0]
    frames = None  # every frame (the windows frame_block built once)

    def smooth_grad(P):
        g = np.zeros_like(P)
        d = np.diff(P, axis=0)
        g[:-1] -= d
        g[1:] += d
        return (smoothness ** 2) * g

    def cost_of(P, r):
        return float(np.sum(r ** 2) + (smoothness ** 2) * np.sum(np.diff(P, axis=0) ** 2))

    P = x0.copy()
    r = frame_block(P, frames)
    cost = cost_of(P, r)
    nfev, lam = 1, 1e-3
    for _ in range(LM_MAX_ITERATIONS):
        if jacobian is not None:
            r, J = jacobian(P)
            nfev += 1
        else:
            J = np.empty(r.shape + (6,))  # (F, n_frame, 6): each frame's block against its own ρ
            for c in range(6):
                h = LM_STEP * np.maximum(1.0, np.abs(P[:, c]))
                Ph = P.copy()
                Ph[:, c] += h
                J[:, :, c] = (frame_block(Ph, frames) - r) / h[:, None]
            nfev += 6
        JtJ = np.matmul(J.transpose(0, 2, 1), J)  # (F, 6, 6)
        g = (np.matmul(J.transpose(0, 2, 1), r[..., None])[..., 0] + smooth_grad(P)).ravel()
        improved = False
        while lam < 1e12:
            ab, diag = _banded(JtJ, smoothness, lam)
            ab[6] = np.maximum(ab[6], 1e-12 * (1.0 + lam))
            try:
                step = solveh_banded(ab, -g, check_finite=False).reshape(F, 6)
            except np.linalg.LinAlgError:
                lam *= 4.0
                continue
            P_new = P + step
            r_new = frame_block(P_new, frames)
            nfev += 1
            new_cost = cost_of(P_new, r_new)
            if new_cost < cost:
                improved = True
                done = cost - new_cost <= LM_TOLERANCE * cost
                P, r, cost = P_new, r_new, new_cost
                lam = max(lam / 3.0, 1e-12)
                break
            lam *= 4.0
        if not improved or done:
            break
    return P, nfev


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
    shapes = Shapes()
    shapes.check("drawn", drawn, "F, M, 2")
    shapes.check("prior", prior, "F, M, 3")
    F = shapes["F"]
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

    def window(frames: np.ndarray):
        """The frames' windows: prior (n, W·M, 3), target (n, W·M, 2), weights (n, W·M, 1), 0 where unused."""
        js = frames[:, None] + offsets[None, :]
        valid = (js >= 0) & (js < F)
        js = np.clip(js, 0, F - 1)
        use = valid[:, :, None] & vis[js]  # (n, W, M)
        wts = np.where(use, wwin[None, :, None], 0.0)
        n = len(frames)
        return prior[js].reshape(n, -1, 3), target[js].reshape(n, -1, 2), wts.reshape(n, -1, 1)

    whole = window(np.arange(F))  # the whole sequence's windows, built once

    def project(P: np.ndarray, win):
        """The windows ``win`` (from :func:`window`) under the cameras ρ = P: K R, X − c, h = K R (X − c),
        its depth's safe divisor, the mask of points in front, the pixels x (1e4 behind the camera)."""
        Xw = win[0]
        KR = K @ camera_rotation(P[:, 0], P[:, 1], P[:, 2])  # (n, 3, 3): x ~ K (R X + t) = KR (X − c)
        d = Xw - P[:, None, 3:]  # (n, W·M, 3)
        h = np.matmul(d, KR.transpose(0, 2, 1))
        ok = h[..., 2:3] > 1e-6
        zs = np.where(ok, h[..., 2:3], 1.0)
        return KR, d, zs, ok, np.where(ok, h[..., :2] / zs, 1e4)

    def extra_rows(P: np.ndarray) -> np.ndarray:
        """The ground and roll residuals (n, 2)."""
        return np.stack([weights.ground * np.maximum(0.0, weights.mu - P[:, 4]), weights.roll * P[:, 2]], -1)

    def frame_block(P: np.ndarray, frames: np.ndarray | None) -> np.ndarray:
        """Residuals (n, n_frame) of the given frames' windows (None: every frame) under their own cameras."""
        win = whole if frames is None else window(frames)
        x = project(P, win)[-1]
        r = ((x - win[1]) * win[2]).reshape(len(P), -1)
        return np.concatenate([weights.reprojection * r, extra_rows(P)], axis=1)

    def frame_jacobian(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every frame's residuals (F, n_frame) and their Jacobian (F, n_frame, 6) against its own ρ.

        Exact chain rule through the projection x = h₁₂ / h₃, h = K R (X − c): ∂h/∂c = −K R, and
        ∂h/∂θ = K (∂R/∂θ)(X − c) with ∂R/∂θ by central differences of :func:`camera_rotation` (a 3 × 3
        per frame: cheap, and exact to 1e-10 for these smooth functions of the angles).
        """
        _, tw, ww = whole
        KR, d, zs, ok, x = project(P, whole)
        scale = (weights.reprojection * ww * ok) / zs  # (F, W·M, 1): 0 where unused or behind the camera
        r = (weights.reprojection * (x - tw) * ww).reshape(len(P), -1)
        n_rep = r.shape[1]
        J = np.zeros((len(P), n_rep + 2, 6))
        eps = 1e-4  # degrees
        for k in range(6):
            if k < 3:
                dP = np.zeros((len(P), 3))
                dP[:, k] = eps
                dR = (camera_rotation(*(P[:, :3] + dP).T) - camera_rotation(*(P[:, :3] - dP).T)) / (2 * eps)
                dh = np.matmul(d, (K @ dR).transpose(0, 2, 1))  # ∂h/∂θ_k = K (∂R/∂θ_k)(X − c)
            else:
                dh = -KR[:, None, :, k - 3]  # ∂h/∂c = −K R
            J[:, :n_rep, k] = ((dh[..., :2] - x * dh[..., 2:3]) * scale).reshape(len(P), -1)
        J[:, n_rep, 4] = np.where(weights.mu - P[:, 4] > 0, -weights.ground, 0.0)
        J[:, n_rep + 1, 2] = weights.roll
        return np.concatenate([r, extra_rows(P)], axis=1), J

    if whole_sequence:
        P, iters = _whole_sequence_lm(frame_block, x0, weights.smoothness, jacobian=frame_jacobian)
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
