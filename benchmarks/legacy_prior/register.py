"""Registering the prior to the drawing under a known camera (METHOD.md step 3, "When the camera is known").

With a layout camera (or in a synthetic test) the camera is not estimated; instead the time-aligned
prior is placed in the camera's world: a rigid transform — a rotation ψ about the up axis and a
horizontal translation (the prior's floor stays on the ground) — plus a smooth per-frame slide δ_i of
the whole pose along the prior's own root path, so that a prior walking faster or slower than the
drawn character stays under it. All are found by minimising the reprojection error (pixels).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from celproxy.config import REGISTRATION_WEIGHTS, RegistrationWeights
from celproxy.core.camera import Camera
from celproxy.core.rotations import rotation_y
from celproxy.errors import EstimationError

__all__ = ["Registration", "RootPath", "register_prior"]


@dataclass(frozen=True, eq=False)
class RootPath:
    """The prior's horizontal root path, parameterised by arc length.

    xz : (N, 2) float, metres — the root's (x, z) per clip frame.
    s : (N,) float, metres — cumulative arc length at each clip frame.
    """

    xz: np.ndarray
    s: np.ndarray

    @classmethod
    def from_root(cls, root: np.ndarray) -> "RootPath":
        """From the root's world positions (N, 3)."""
        xz = np.asarray(root, float)[:, [0, 2]]
        step = np.linalg.norm(np.diff(xz, axis=0), axis=1)
        return cls(xz, np.concatenate([[0.0], np.cumsum(step)]))

    def at_frames(self, frames: np.ndarray) -> np.ndarray:
        """Arc length at fractional clip frames."""
        return np.interp(frames, np.arange(len(self.s)), self.s)

    def point(self, s: np.ndarray) -> np.ndarray:
        """(…, 2) root (x, z) at arc length s; beyond the ends, straight on along the end direction."""
        s = np.asarray(s, float)
        if self.s[-1] < 1e-9:
            return np.broadcast_to(self.xz[0], s.shape + (2,)).copy()
        # arc length is non-decreasing; make it strictly increasing for interpolation
        keep = np.concatenate([[True], np.diff(self.s) > 1e-9])
        ss, xz = self.s[keep], self.xz[keep]
        out = np.stack([np.interp(s, ss, xz[:, 0]), np.interp(s, ss, xz[:, 1])], axis=-1)
        if len(ss) >= 2:
            d0 = (xz[1] - xz[0]) / (ss[1] - ss[0])
            d1 = (xz[-1] - xz[-2]) / (ss[-1] - ss[-2])
            lo, hi = s < ss[0], s > ss[-1]
            out[lo] = xz[0] + (s[lo] - ss[0])[:, None] * d0
            out[hi] = xz[-1] + (s[hi] - ss[-1])[:, None] * d1
        return out


@dataclass(frozen=True, eq=False)
class Registration:
    """The prior placed under a known camera.

    yaw : degrees about +Y (about the prior's mean root). translation : (3,) metres, y = 0.
    scale : the prior's size change (about its centre on the floor; 1 when not fitted).
    slide : (F,) metres along the prior's root path. points : (F, M, 3) metres, the registered prior.
    rms_px : RMS reprojection error over visible markers; per_frame_px : (F,) the same per frame.
    """

    yaw: float
    translation: np.ndarray
    scale: float
    slide: np.ndarray
    points: np.ndarray
    rms_px: float
    per_frame_px: np.ndarray
    centre: np.ndarray
    path: RootPath

    def frame_offsets(self, prior_times: np.ndarray) -> np.ndarray:
        """(F, 3) metres: what each frame adds after the scaled yaw about ``centre`` (the slide,
        turned, plus the translation): X' = s R_y (X − centre) + centre + offset_i."""
        zero = np.zeros((len(prior_times), 1, 3))
        c = self.centre
        turned = self.scale * (zero - c) @ rotation_y(np.radians(self.yaw)).T + c
        return (self.apply(zero, prior_times) - turned)[:, 0]

    def apply(self, prior: np.ndarray, prior_times: np.ndarray) -> np.ndarray:
        """The same transform (yaw, translation, slide) applied to the prior at other clip times.

        prior : (F, M, 3) metres, the prior's markers at ``prior_times`` (F,). Returns (F, M, 3).
        """
        params = np.concatenate([[np.radians(self.yaw), self.translation[0], self.translation[2], np.log(self.scale)],
                                 self.slide])
        return _apply(params, prior, self.centre, self.path, self.path.at_frames(prior_times))


N_GLOBAL = 4  # yaw (rad), tx, tz (m), log scale


def _apply(params, prior, centre, path, s0):
    """params: [ψ, tx, tz, log s, δ_0 .. δ_F-1]; prior (F, M, 3) → registered (F, M, 3)."""
    F = prior.shape[0]
    psi, tx, tz, log_s = params[:N_GLOBAL]
    delta = params[N_GLOBAL:N_GLOBAL + F]
    R = rotation_y(psi)
    sc = np.exp(log_s)
    moved = sc * (prior - centre) @ R.T + centre
    shift = path.point(s0 + delta) - path.point(s0)  # (F, 2) along the prior's own path
    off = np.zeros((F, 3))
    off[:, 0], off[:, 2] = shift[:, 0], shift[:, 1]
    off = sc * off @ R.T + np.array([tx, 0.0, tz])
    return moved + off[:, None, :]


def register_prior(
    drawn: np.ndarray,
    camera: Camera,
    prior: np.ndarray,
    root: np.ndarray,
    prior_times: np.ndarray,
    *,
    weights: RegistrationWeights = REGISTRATION_WEIGHTS,
    slide: bool = True,
) -> Registration:
    """Place the time-aligned prior in the camera's world.

    Parameters
    ----------
    drawn : (F, M, 2) float, pixels, NaN where missing
    camera : Camera with F frames or one (static)
    prior : (F, M, 3) float, metres: the prior's markers at the time-aligned frames (its own world)
    root : (N, 3) float, metres: the prior clip's root position per clip frame (for the slide)
    prior_times : (F,) float: fractional clip frame of each drawn frame
    slide : also fit the per-frame slide (False: the rigid transform alone)

    With ``weights.fit_scale`` the prior may also change size about its centre on the floor (its feet
    stay on the ground, which is what makes size and distance tell apart under a known camera): a
    prior actor taller than the drawn character then stands at the character's distance, not further.
    """
    F, M = drawn.shape[:2]
    vis = ~np.isnan(drawn[..., 0])
    if vis.sum() < 4:
        raise EstimationError(f"registration: only {int(vis.sum())} drawn markers in all; need at least 4")
    cam = camera.frames(F)
    target = np.where(vis[..., None], drawn, 0.0)
    path = RootPath.from_root(root)
    s0 = path.at_frames(prior_times)
    centre = prior.reshape(-1, 3).mean(axis=0) * np.array([1.0, 0.0, 1.0])  # on the floor: y = 0
    n_slide = F if slide else 0

    scale_weight = weights.scale_prior if weights.fit_scale else 1e6  # fixed at 1 unless fitted

    def residuals(p):
        full = np.concatenate([p[:N_GLOBAL], p[N_GLOBAL:] if slide else np.zeros(F)])
        x = cam.project(_apply(full, prior, centre, path, s0))
        r = np.where(vis[..., None], np.nan_to_num(x - target, nan=1e4), 0.0).ravel()
        r = np.concatenate([r, [scale_weight * p[3]]])
        if not slide:
            return r
        d = p[N_GLOBAL:]
        extra = [weights.slide_size * d]
        if F >= 3:
            extra.append(weights.slide_smoothness * (d[2:] - 2 * d[1:-1] + d[:-2]))
        return np.concatenate([r] + extra)

    # initial translation for a yaw: put the prior's marker centroid on the drawn centroid's ray, at
    # the depth where its apparent size matches the drawing's
    f = cam.K[:, 0, 0]

    def initial(psi):
        R = rotation_y(psi)
        moved = (prior - centre) @ R.T + centre
        T = []
        for i in range(F):
            v = vis[i]
            if v.sum() < 2:
                continue
            cam_pts = moved[i, v] @ cam.R[i].T
            spread3 = np.sqrt(((cam_pts[:, :2] - cam_pts[:, :2].mean(0)) ** 2).sum(1).mean())
            spread2 = np.sqrt(((drawn[i, v] - drawn[i, v].mean(0)) ** 2).sum(1).mean())
            if spread2 < 1e-6:
                continue
            z = f[i] * spread3 / spread2
            ray = np.linalg.solve(cam.K[i], np.append(drawn[i, v].mean(0), 1.0))
            goal = cam.R[i].T @ (z * ray - cam.t[i])
            T.append(goal - moved[i, v].mean(0))
        if not T:
            raise EstimationError("registration: no frame has two or more drawn markers apart")
        T = np.mean(T, axis=0)
        return np.array([psi, T[0], T[2], 0.0])

    sparsity = None
    if slide:
        G = N_GLOBAL
        n_res = F * M * 2 + 1 + F + max(F - 2, 0)
        sparsity = lil_matrix((n_res, G + F), dtype=int)
        sparsity[:, :G] = 1
        for i in range(F):
            sparsity[i * M * 2:(i + 1) * M * 2, G + i] = 1
        base = F * M * 2 + 1
        for i in range(F):
            sparsity[base + i, G + i] = 1
        base += F
        for k in range(F - 2):
            sparsity[base + k, G + k:G + k + 3] = 1

    best = None
    for psi0 in np.linspace(-np.pi, np.pi, weights.yaw_starts, endpoint=False):
        g = initial(psi0)
        rigid = least_squares(lambda q: residuals(np.concatenate([q, np.zeros(n_slide)])), g, max_nfev=200)
        if best is None or rigid.cost < best.cost:
            best = rigid
    x0 = np.concatenate([best.x, np.zeros(n_slide)])
    if slide:
        sol = least_squares(residuals, x0, jac_sparsity=sparsity, method="trf", x_scale="jac", max_nfev=300,
                            loss=weights.loss, f_scale=weights.loss_scale)
        x = sol.x
    else:
        x = best.x
    full = np.concatenate([x[:N_GLOBAL], x[N_GLOBAL:] if slide else np.zeros(F)])
    pts = _apply(full, prior, centre, path, s0)
    err = np.linalg.norm(cam.project(pts) - drawn, axis=-1)
    per_frame = np.sqrt(np.nanmean(np.where(vis, err, np.nan) ** 2, axis=1))
    rms = float(np.sqrt(np.nanmean(np.where(vis, err, np.nan) ** 2)))
    if not np.isfinite(rms):
        raise EstimationError("registration: the prior could not be placed in front of the camera")
    return Registration(float(np.degrees(full[0])), np.array([full[1], 0.0, full[2]]), float(np.exp(full[3])),
                        full[N_GLOBAL:].copy(), pts, rms, per_frame, centre, path)
