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

__all__ = ["CameraEstimate", "CameraProblem", "camera_rotation", "estimate_camera"]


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


def _windows(F: int, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame i's window: frames (F, 2w + 1) (clipped to the sequence) and whether each is inside it."""
    js = np.arange(F)[:, None] + np.arange(-window, window + 1)[None, :]
    return np.clip(js, 0, F - 1), (js >= 0) & (js < F)


def _check_frames(vis: np.ndarray, drawn: np.ndarray, window: int) -> None:
    """Every frame's window shows at least MIN_MARKERS drawn markers, not all on one line (all frames
    at once: the drawn points of each window, centred, and the singular values of their 2 × 2 scatter)."""
    F = vis.shape[0]
    js, inside = _windows(F, window)
    use = inside[:, :, None] & vis[js]  # (F, W, M)
    n = use.sum(axis=(1, 2))
    pts = np.where(use[..., None], drawn[js], 0.0)
    mean = pts.sum(axis=(1, 2)) / np.maximum(n, 1)[:, None]
    c = np.where(use[..., None], pts - mean[:, None, None], 0.0).reshape(F, -1, 2)
    ev = np.linalg.eigvalsh(np.einsum("fpa,fpb->fab", c, c))  # ascending: σ² of the centred points
    sv = np.sqrt(np.maximum(ev, 0.0))
    few = n < MIN_MARKERS
    line = ~few & (sv[:, 0] < 1e-6 * np.maximum(sv[:, 1], 1e-12))
    bad = np.flatnonzero(few | line)
    if bad.size == 0:
        return
    i = int(bad[0])
    if few[i]:
        raise EstimationError(
            f"camera estimation: frame {i} and its neighbours show {n[i]} drawn marker(s); "
            f"need at least {MIN_MARKERS}"
        )
    raise EstimationError(f"camera estimation: frame {i}: the drawn markers lie on one line (degenerate pose)")


def _weak_perspective_centres(prior: np.ndarray, drawn: np.ndarray, vis: np.ndarray, R: np.ndarray,
                              K: np.ndarray) -> np.ndarray:
    """(F, 3) camera centres that put each frame's pose where it is drawn, at the depth that gives it
    its drawn size (NaN for a frame with fewer than two drawn markers). prior (F, M, 3), drawn (F, M, 2)."""
    w = vis[..., None].astype(float)
    n = np.maximum(w.sum(axis=1), 1.0)  # (F, 1)
    u = prior @ R[:2].T
    x = np.where(vis[..., None], drawn, 0.0)
    du = (u - (u * w).sum(axis=1, keepdims=True) / n[:, None]) * w
    dx = (x - (x * w).sum(axis=1, keepdims=True) / n[:, None]) * w
    s = np.sqrt((dx ** 2).sum(axis=(1, 2)) / np.maximum((du ** 2).sum(axis=(1, 2)), 1e-12))  # pixels per metre
    z = K[0, 0] / np.maximum(s, 1e-9)
    mean_x = (x * w).sum(axis=1) / n
    ray = np.concatenate([mean_x, np.ones((len(x), 1))], axis=1) @ np.linalg.inv(K).T
    c = (prior * w).sum(axis=1) / n - (z[:, None] * ray) @ R
    c[vis.sum(axis=1) < 2] = np.nan
    return c


#: Levenberg–Marquardt of the whole-sequence solve: iterations at most, the relative decrease of the
#: cost below which it stops, and the forward-difference step of the Jacobian (relative, with a floor).
LM_MAX_ITERATIONS = 100
LM_TOLERANCE = 1e-8
LM_STEP = 1e-6
#: A frame's normal equations are recomputed when its camera moved by more than this (degrees or
#: metres) since they were; else carried over to first order.
NE_REUSE = 1e-4


def _banded(JtJ: np.ndarray, s2: np.ndarray, lam: float) -> np.ndarray:
    """The LM matrix blockdiag(JᵀJ) + Σ_gaps s2_g (DᵀD ⊗ I₆), damped by (1 + lam) on its diagonal, in
    ``scipy.linalg.solveh_banded``'s upper form (7, 6F) — a frame's 6 × 6 block and the smoothness
    coupling of a parameter with the same parameter of the next frame, 6 places on.
    s2 : (F − 1,) the squared smoothness weight of each gap between consecutive frames."""
    F = JtJ.shape[0]
    n = 6 * F
    ab = np.zeros((7, n))
    for k in range(6):  # within a frame's block: entries (a, a + k)
        band = np.zeros((F, 6))
        band[:, k:] = np.stack([JtJ[:, a - k, a] for a in range(k, 6)], axis=1)
        ab[6 - k] = band.ravel()  # ab[u − k, j] = H[j − k, j], j = 6 f + a
    deg = np.zeros(F)  # each frame's summed gap weights
    deg[:-1] += s2
    deg[1:] += s2
    ab[6] = (ab[6] + np.repeat(deg, 6)) * (1.0 + lam)
    ab[0, 6:] = -np.repeat(s2, 6)  # H[j − 6, j]: the same parameter, one frame on
    return ab


def _whole_sequence_lm(problem: CameraProblem, x0: np.ndarray, s2: np.ndarray) -> tuple[np.ndarray, int]:
    """Minimise Σ_i ‖r_i(ρ_i)‖² + Σ_i s2_i ‖ρ_{i+1} − ρ_i‖² over all ρ (F, 6); s2 (F − 1,) the squared
    smoothness weight of each gap.

    Levenberg–Marquardt with the exact step. Why not scipy's ``least_squares``: its sparse trust-region
    step is an inexact LSMR solve, which on this problem (residuals in pixels, a very weak smoothness
    coupling) needs many more iterations as the sequence grows — time grew like frames² (48 s at 2,000
    frames). Here each frame's residuals depend on its own 6 parameters only, so JᵀJ is block-diagonal
    and the smoothness couples each parameter with the same one of the next frame: the system is banded
    (half-bandwidth 6), solved by a banded Cholesky (``solveh_banded``), linear in the frames. The
    frames' residuals and exact normal equations come from ``problem`` (:class:`CameraProblem`).
    Returns (ρ (F, 6), residual evaluations).
    """
    F = x0.shape[0]

    s2 = np.asarray(s2, float)[:, None]

    def smooth_grad(P):
        g = np.zeros_like(P)
        d = s2 * np.diff(P, axis=0)
        g[:-1] -= d
        g[1:] += d
        return g

    def cost_of(P, r):
        return float(np.sum(r ** 2) + np.sum(s2 * np.diff(P, axis=0) ** 2))

    P = x0.copy()
    cost = cost_of(P, problem.residuals(P))
    nfev, lam = 1, 1e-3
    _, JtJ, Jtr = problem.normal_equations(P)
    P_eval = P.copy()
    for _ in range(LM_MAX_ITERATIONS):
        # A frame's JᵀJ and Jᵀr depend on its own ρ only: recomputed where ρ moved by more than
        # NE_REUSE, else carried to the new ρ to first order (Jᵀr + JᵀJ Δρ): the frames that have
        # settled are not computed again (measured: 10 % less time at 20,000 frames, the same cameras
        # to 4e-5°; most frames keep moving by more than 1e-4 until the last iterations).
        moved = np.abs(P - P_eval).max(axis=1) > NE_REUSE
        if moved.any():
            idx = np.flatnonzero(moved)
            _, JtJ[idx], Jtr[idx] = problem.normal_equations(P[idx], idx)
            P_eval[idx] = P[idx]
        nfev += 1
        Jtr_now = Jtr + (JtJ @ (P - P_eval)[..., None])[..., 0]
        g = (Jtr_now + smooth_grad(P)).ravel()
        improved = False
        while lam < 1e12:
            ab = _banded(JtJ, s2[:, 0], lam)
            ab[6] = np.maximum(ab[6], 1e-12 * (1.0 + lam))
            try:
                step = solveh_banded(ab, -g, check_finite=False).reshape(F, 6)
            except np.linalg.LinAlgError:
                lam *= 4.0
                continue
            P_new = P + step
            nfev += 1
            new_cost = cost_of(P_new, problem.residuals(P_new))
            if new_cost < cost:
                improved = True
                done = cost - new_cost <= LM_TOLERANCE * cost
                P, cost = P_new, new_cost
                lam = max(lam / 3.0, 1e-12)
                break
            lam *= 4.0
        if not improved or done:
            break
    return P, nfev


#: Coarse-to-fine in time: a sequence of at least COARSE_FACTOR × COARSE_MIN_FRAMES frames is first
#: solved on every COARSE_FACTOR-th frame (recursively), and that solution, interpolated, starts the
#: finer solve.
COARSE_FACTOR = 8
COARSE_MIN_FRAMES = 256


def _coarse_to_fine(drawn: np.ndarray, prior: np.ndarray, K: np.ndarray, weights: CameraWeights,
                    x0: np.ndarray) -> tuple[np.ndarray, int]:
    """The whole-sequence solve (:func:`_whole_sequence_lm`) started from coarser solves in time.

    From the start x0 (F, 6) a long sequence needs many Levenberg–Marquardt iterations (30 at 20,000
    frames, each over every frame), as its cameras travel far from the orthographic guess. Solved on
    every k-th frame first (each with its own window of neighbours, so the same residuals), the same
    iterations cost a k-th; the cameras interpolated linearly between those frames then start the finer
    solve close to its minimum. The coarse problem is the fine one's cost with the cameras linear
    between its frames: a gap of g frames costs s²/g ‖Δρ‖² of smoothness, and each coarse frame
    stands for F / n frames of data; divided by that, the gap's weight is s² n / (g F).
    Returns (ρ (F, 6), residual evaluations over all levels, in fine-frame units rounded up).
    """
    F = len(x0)
    levels = [np.arange(F)]
    while len(levels[-1]) >= COARSE_FACTOR * COARSE_MIN_FRAMES:
        idx = levels[-1][::COARSE_FACTOR]
        if idx[-1] != F - 1:
            idx = np.append(idx, F - 1)
        levels.append(idx)
    P = x0[levels[-1]]
    evaluations = 0.0
    for li in range(len(levels) - 1, -1, -1):
        idx = levels[li]
        if li < len(levels) - 1:  # start from the coarser level's cameras, interpolated
            coarse = levels[li + 1]
            P = np.stack([np.interp(idx, coarse, P[:, c]) for c in range(6)], axis=1)
        s2 = weights.smoothness ** 2 * len(idx) / (np.diff(idx) * F)
        problem = CameraProblem(drawn, prior, K, weights, None if li == 0 else idx)
        P, nfev = _whole_sequence_lm(problem, P, s2)
        evaluations += nfev * len(idx) / F
    return P, int(np.ceil(evaluations))


#: Frames per chunk when the normal equations are built (the per-point Jacobian of a chunk is
#: (n, 2 W M, 6): chunks keep it in cache and the memory flat as the sequence grows).
JACOBIAN_CHUNK = 1024


class CameraProblem:
    """The windowed camera residuals of a drawn sequence, e_g (reprojection of the prior over each
    frame's window, in pixels), e_l (ground) and e_o (roll), frame by frame.

    drawn : (F, M, 2) pixels, NaN where not drawn; prior : (F, M, 3) metres; K : (3, 3); frames :
    indices of the frames whose residuals the problem holds (default all; their windows still reach
    their neighbours in ``drawn`` and ``prior``). Each frame i
    has the residuals of its window's points under its own camera ρ_i = (yaw, pitch, roll in degrees,
    centre in metres): ``n_frame = 2 W M + 2`` numbers, W = 2 · window + 1.
    """

    def __init__(self, drawn: np.ndarray, prior: np.ndarray, K: np.ndarray, weights: CameraWeights,
                 frames: np.ndarray | None = None) -> None:
        vis = ~np.isnan(drawn[..., 0])
        js, inside = _windows(drawn.shape[0], int(weights.window))
        if frames is not None:  # the problem of these frames only (each with its own window)
            js, inside = js[frames], inside[frames]
        F = len(js)
        offsets = np.arange(-int(weights.window), int(weights.window) + 1)
        wwin = np.where(offsets == 0, 1.0, weights.window_weight)
        use = inside[:, :, None] & vis[js]  # (F, W, M)
        self.K = np.asarray(K, float)
        self.weights = weights
        # Coordinate-major (F, 3, N), N = W·M points: a frame's x, y or z of all its window's points are
        # contiguous, so the projection and each parameter's Jacobian rows are whole-row array operations
        # (measured: the normal equations in half the time of the point-major layout).
        self.prior = np.ascontiguousarray(prior[js].reshape(F, -1, 3).transpose(0, 2, 1))
        self.target = np.ascontiguousarray(np.where(use[..., None], drawn[js], 0.0).reshape(F, -1, 2).transpose(0, 2, 1))
        self.point_weight = weights.reprojection * np.where(use, wwin[None, :, None], 0.0).reshape(F, 1, -1)

    def _project(self, P: np.ndarray, sl):
        """Frames ``sl``'s windows under their cameras ρ = P (n, 6): K R (n, 3, 3), X − c (n, 3, N),
        h₃ = the depth's safe divisor (n, 1, N), the mask of points in front, the pixels x (n, 2, N)
        (1e4 behind the camera). h = K R (X − c), as x ~ K (R X + t)."""
        KR = self.K @ camera_rotation(P[:, 0], P[:, 1], P[:, 2])
        d = self.prior[sl] - P[:, 3:, None]
        h = KR @ d
        ok = h[:, 2:3] > 1e-6
        zs = np.where(ok, h[:, 2:3], 1.0)
        return KR, d, zs, ok, np.where(ok, h[:, :2] / zs, 1e4)

    def _extra(self, P: np.ndarray) -> np.ndarray:
        """The ground and roll residuals (n, 2)."""
        w = self.weights
        return np.stack([w.ground * np.maximum(0.0, w.mu - P[:, 4]), w.roll * P[:, 2]], -1)

    def residuals(self, P: np.ndarray, start: int = 0) -> np.ndarray:
        """(n, n_frame): frames start … start + n − 1's residuals, each under its own camera ρ = P (n, 6)
        (a frame's window's x errors, then its y errors, then e_l and e_o)."""
        out = []
        for lo in range(0, len(P), JACOBIAN_CHUNK):
            sl = slice(start + lo, start + min(lo + JACOBIAN_CHUNK, len(P)))
            x = self._project(P[lo:lo + JACOBIAN_CHUNK], sl)[-1]
            out.append(((x - self.target[sl]) * self.point_weight[sl]).reshape(len(x), -1))
        return np.concatenate([np.concatenate(out), self._extra(P)], axis=1)

    def normal_equations(self, P: np.ndarray, frames: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The frames' residuals r (n, n_frame), JᵀJ (n, 6, 6) and Jᵀr (n, 6), J the Jacobian of a
        frame's residuals against its own ρ; P (n, 6) the cameras of ``frames`` (indices; None: every
        frame, n = F).

        Exact chain rule through the projection x = h₁₂ / h₃, h = K R (X − c): ∂h/∂c = −K R, and
        ∂h/∂θ = K (∂R/∂θ)(X − c) with ∂R/∂θ by central differences of :func:`camera_rotation` (a 3 × 3
        per frame: cheap, and exact to 1e-10 for these smooth functions of the angles). Built chunk by
        chunk of frames; J itself is never held for the whole sequence.
        """
        w = self.weights
        F = len(P)
        N = self.prior.shape[2]
        r = np.empty((F, 2 * N + 2))
        JtJ = np.empty((F, 6, 6))
        Jtr = np.empty((F, 6))
        eps = 1e-4  # degrees
        for lo in range(0, F, JACOBIAN_CHUNK):
            sl = slice(lo, lo + JACOBIAN_CHUNK)
            Pc = P[sl]
            rows = sl if frames is None else frames[sl]
            n = len(Pc)
            KR, d, zs, ok, x = self._project(Pc, rows)
            scale = self.point_weight[rows] * ok / zs  # (n, 1, N): 0 unused or behind
            rc = ((x - self.target[rows]) * self.point_weight[rows]).reshape(n, -1)
            Jt = np.empty((n, 6, 2, N))  # ∂x/∂ρ_k, parameter-major, then coordinate: contiguous rows
            for k in range(6):
                if k < 3:
                    dP = np.zeros((n, 3))
                    dP[:, k] = eps
                    dR = (camera_rotation(*(Pc[:, :3] + dP).T) - camera_rotation(*(Pc[:, :3] - dP).T)) / (2 * eps)
                    dh = (self.K @ dR) @ d  # ∂h/∂θ_k = K (∂R/∂θ_k)(X − c)
                else:
                    dh = -KR[:, :, k - 3, None]  # ∂h/∂c = −K R
                np.multiply(scale, dh[:, :2] - x * dh[:, 2:3], out=Jt[:, k])
            Jt = Jt.reshape(n, 6, 2 * N)
            JtJ[sl] = Jt @ Jt.transpose(0, 2, 1)
            Jtr[sl] = (Jt @ rc[..., None])[..., 0]
            r[sl, :-2] = rc
        extra = self._extra(P)
        r[:, -2:] = extra
        ground = np.where(w.mu - P[:, 4] > 0, -w.ground, 0.0)  # ∂e_l/∂c_y
        JtJ[:, 4, 4] += ground ** 2
        Jtr[:, 4] += ground * extra[:, 0]
        JtJ[:, 2, 2] += w.roll ** 2  # ∂e_o/∂roll
        Jtr[:, 2] += w.roll * extra[:, 1]
        return r, JtJ, Jtr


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

    R0 = view_rotation(*view)
    x0 = np.zeros((F, 6))
    x0[:, 0], x0[:, 1] = view
    x0[:, 3:] = _weak_perspective_centres(prior, drawn, vis, R0, K)
    bad = np.isnan(x0[:, 3])
    if bad.any():  # frames with under two markers: take the neighbours' centre
        good = np.flatnonzero(~bad)
        for c in range(3, 6):
            x0[bad, c] = np.interp(np.flatnonzero(bad), good, x0[good, c])

    if whole_sequence:
        P, iters = _coarse_to_fine(drawn, prior, K, weights, x0)
    else:
        problem = CameraProblem(drawn, prior, K, weights)
        P = np.empty((F, 6))
        iters = 0
        for i in range(F):
            sol = least_squares(lambda p, i=i: problem.residuals(p[None], start=i)[0], x0[i], method="lm", max_nfev=200)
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
