"""Registering the prior to the drawing under a known camera (METHOD.md step 3, "When the camera is known").

With a layout camera (or in a synthetic test) the camera is not estimated; instead the time-aligned
prior is placed in the camera's world: a similarity — a rotation ψ about the up axis, a horizontal
translation (the prior's floor stays on the ground) and a size s about its centre on the floor — plus
a smooth per-frame horizontal offset o_i of the whole pose, so that a prior that walks faster, slower
or along another curve than the drawn character stays under it (a free path, smooth by its second
difference: tying it to the prior's own path makes a few degrees of yaw error tilt the whole path in
depth). All are found by minimising the reprojection error (pixels, a robust loss) with two more terms
that keep the fit from running away where the floor no longer pins it (feet off the ground, a prior
that hardly travels): a weak pull of log s towards 0 within hard bounds, and the projected size of the
pose per frame held to the drawing's (a badly matching pose would otherwise shrink into the distance).
Where the *drawing* shows a foot planted on the floor (:func:`floor_anchors`), the prior's same foot is
held at that foot's depth: the floor pins the depth even when the prior's own feet are in the air (a
dance fitted to a walk came 0.9 m too near, its raised feet pulled down onto the drawn ones).

:func:`fit_under_camera` alternates timing and registration and chooses between the prior as captured
and mirrored geometrically by the fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..config import MIN_MARKERS, REGISTRATION_WEIGHTS, WARP_SETTINGS, RegistrationWeights, WarpSettings
from ..core.camera import Camera
from ..core.markers import FOOT_MARKERS
from ..core.rotations import rotation_y
from ..errors import EstimationError
from .timewarp import PRIOR_OVERSAMPLING, sample_prior, smooth_times, steps_for, warp_path
from .view import mirror_permutation, reflect_prior

__all__ = ["Registration", "register_prior", "retime", "CameraFit", "fit_under_camera", "floor_shift", "FloorAnchors",
           "floor_anchors", "floor_heights"]


@dataclass(frozen=True, eq=False)
class Registration:
    """The prior placed under a known camera: X' = s R_y(ψ) (X − centre) + centre + translation + offset_i.

    yaw : ψ, degrees about +Y. translation : (3,) metres, y = 0. scale : s (1 when not fitted).
    slide : (F, 2) metres, the per-frame horizontal offset (x, z). points : (F, M, 3) metres, the
    registered prior. rms_px : RMS reprojection error over visible markers; per_frame_px : (F,) the same
    per frame (NaN on a frame with nothing drawn). centre : (3,) metres, the prior's centre on the floor
    (y = 0). floor : metres added to the prior's heights first (:func:`floor_shift`).
    """

    yaw: float
    translation: np.ndarray
    scale: float
    slide: np.ndarray
    points: np.ndarray
    rms_px: float
    per_frame_px: np.ndarray
    centre: np.ndarray
    floor: float = 0.0

    def frame_offsets(self) -> np.ndarray:
        """(F, 3) metres: what each frame adds after the scaled yaw about ``centre``:
        X' = s R_y (X + floor − centre) + centre + offset_i (the translation plus the frame's offset)."""
        off = np.zeros((len(self.slide), 3))
        off[:, 0], off[:, 2] = self.slide[:, 0], self.slide[:, 1]
        R = rotation_y(np.radians(self.yaw))
        lift = self.scale * np.array([0.0, self.floor, 0.0]) @ R.T
        return off + self.translation + lift

    def apply(self, prior: np.ndarray) -> np.ndarray:
        """The same transform applied to the prior at other clip times. prior : (F, M, 3) → (F, M, 3)."""
        R = rotation_y(np.radians(self.yaw))
        return self.scale * (prior - self.centre) @ R.T + self.centre + self.frame_offsets()[:, None, :]


N_GLOBAL = 4  # yaw (rad), tx, tz (m), log scale


def _apply(params, prior, centre):
    """params: [ψ, tx, tz, log s, (o_x, o_z) per frame]; prior (F, M, 3) → registered (F, M, 3)."""
    F = prior.shape[0]
    psi, tx, tz, log_s = params[:N_GLOBAL]
    o = params[N_GLOBAL:].reshape(F, 2) if len(params) > N_GLOBAL else np.zeros((F, 2))
    off = np.zeros((F, 3))
    off[:, 0], off[:, 2] = o[:, 0] + tx, o[:, 1] + tz
    return np.exp(log_s) * (prior - centre) @ rotation_y(psi).T + centre + off[:, None, :]


def floor_shift(prior: np.ndarray, names: tuple[str, ...], band: float) -> float:
    """Metres to add to a prior's heights so that its feet reach the floor.

    Rigs put the ankle and toe joints at different heights above the sole (2 to 10 cm in the shared
    clips); at a low camera every centimetre of floor error is several of depth. When the lowest foot
    marker (its 2nd percentile over the clip) stays higher than ``band`` above y = 0, the prior is
    lowered to ``band``; a prior whose feet already reach the floor is left as it is.

    prior : (N, M, 3) metres; names : (M,). Returns a shift ≤ 0 (0 without foot markers).
    """
    feet = [names.index(m) for m in FOOT_MARKERS if m in names]
    if not feet:
        return 0.0
    low = float(np.percentile(prior[:, feet, 1].min(axis=1), 2))
    return -(low - band) if low > band else 0.0


@dataclass(frozen=True, eq=False)
class FloorAnchors:
    """Drawn feet planted on the floor, one entry per (frame, foot marker): ``frames`` (A,) int,
    ``markers`` (A,) int columns, ``depths`` (A,) metres, the camera depth where the drawn foot's ray
    is at that foot marker's height then (see :func:`floor_anchors`)."""

    frames: np.ndarray
    markers: np.ndarray
    depths: np.ndarray

    @classmethod
    def none(cls) -> FloorAnchors:
        return cls(np.zeros(0, int), np.zeros(0, int), np.zeros(0))


def floor_heights(prior: np.ndarray, names: tuple[str, ...], percentile: float) -> np.ndarray:
    """Each marker's height when it stands on the floor (M,) metres: the ``percentile`` of its heights
    over the clip, the lower of the two sides' for a left/right pair — a rig's two feet are alike, and a
    dance that keeps one foot pointed or raised (the shared jesse_dance: its right ankle never below
    14 cm, 24 cm at the 5th percentile, the left 10 cm) leaves that side's percentile in the air, where
    an anchor at that height puts the figure too near. prior (N, M, 3) metres."""
    low = np.percentile(prior[:, :, 1], percentile, axis=0)
    return np.minimum(low, low[mirror_permutation(names)])


def floor_anchors(drawn: np.ndarray, camera: Camera, feet: np.ndarray, heights: np.ndarray, fps: float,
                  max_speed: float) -> FloorAnchors:
    """Where the drawing shows a foot on the floor under a known camera.

    Each drawn foot marker's ray meets the horizontal plane at the marker's height in that frame
    (``heights``, metres: the prior's, so that a rig's ankle 10 cm up stays 10 cm up). A foot planted
    on the floor keeps that point still; a foot in the air moves it by metres per second (at a low
    camera, 1 cm of height is about 3.5 cm of depth). So a (frame, foot) is an anchor where the point
    moves slower than ``max_speed`` (m/s) from the frame before and to the frame after. Found from the
    drawing and the camera alone: a jump drawn in the air gives no anchor in its flight.

    drawn (F, M, 2) pixels, NaN where not drawn; camera F frames (or one); feet (K,) columns;
    heights (F, M) or (M,) metres; fps the drawing's.
    """
    F = drawn.shape[0]
    heights = np.broadcast_to(np.asarray(heights, float), (F, drawn.shape[1]))
    cam = camera.frames(F)
    centres = cam.centers()
    Kinv = np.linalg.inv(cam.K)
    frames, markers, depths = [], [], []
    for k in np.asarray(feet, int):
        uv1 = np.concatenate([drawn[:, k], np.ones((F, 1))], axis=1)
        ray = np.einsum("fij,fj->fi", Kinv, uv1)  # camera coordinates, z = 1: its scale is the depth
        d = np.einsum("fji,fj->fi", cam.R, ray)  # world direction
        down = np.isfinite(d[:, 1]) & (d[:, 1] < -1e-9)  # rays above the horizon never meet the floor
        z = np.where(down, (heights[:, k] - centres[:, 1]) / np.where(down, d[:, 1], -1.0), np.nan)
        ok = down & (z > 0)
        P = centres + z[:, None] * d
        step = np.where(ok[1:] & ok[:-1], np.linalg.norm(np.diff(P, axis=0), axis=1) * fps, np.inf)  # (F-1,)
        speed = np.full(F, np.inf)
        speed[1:-1] = np.maximum(step[1:], step[:-1])  # to and from the frames on either side
        on = np.flatnonzero(ok & (speed < max_speed))
        frames.append(on)
        markers.append(np.full(len(on), k))
        depths.append(z[on])
    if not frames:
        return FloorAnchors.none()
    return FloorAnchors(np.concatenate(frames).astype(int), np.concatenate(markers).astype(int),
                        np.concatenate(depths).astype(float))


def register_prior(
    drawn: np.ndarray,
    camera: Camera,
    prior: np.ndarray,
    *,
    weights: RegistrationWeights = REGISTRATION_WEIGHTS,
    slide: bool = True,
    start: Registration | None = None,
    floor: float = 0.0,
    anchors: FloorAnchors | None = None,
) -> Registration:
    """Place the time-aligned prior in the camera's world.

    Parameters
    ----------
    drawn : (F, M, 2) float, pixels, NaN where missing
    camera : Camera with F frames or one (static)
    prior : (F, M, 3) float, metres: the prior's markers at the time-aligned frames (its own world)
    slide : also fit the per-frame horizontal offset (False: the similarity alone)
    start : an earlier registration of the same prior (another timing): its transform is the start and
        the yaw starts are skipped
    floor : metres added to the prior's heights first (:func:`floor_shift`)
    anchors : the drawn feet planted on the floor (:func:`floor_anchors`), held at their depths with
        ``weights.floor_anchor``

    With ``weights.fit_scale`` the prior may also change size about its centre on the floor (its feet
    stay on the ground, which is what makes size and distance tell apart under a known camera): a
    prior actor taller than the drawn character then stands at the character's distance, not further.
    """
    F, M = drawn.shape[:2]
    vis = ~np.isnan(drawn[..., 0])
    if vis.sum() < MIN_MARKERS:
        raise EstimationError(f"registration: only {int(vis.sum())} drawn markers in all; need at least 4")
    cam = camera.frames(F)
    target = np.where(vis[..., None], drawn, 0.0)
    prior = np.asarray(prior, float) + np.array([0.0, floor, 0.0])
    centre = prior.reshape(-1, 3).mean(axis=0) * np.array([1.0, 0.0, 1.0])  # on the floor: y = 0
    model = _Model(vis, target, cam, prior, centre, weights, slide, anchors)
    lo_s, hi_s = model.log_scale_bounds
    big = np.inf
    lb = np.array([-big, -big, -big, lo_s])
    ub = np.array([big, big, big, hi_s])

    def clipped(g):
        g = np.array(g, float)
        g[3] = np.clip(g[3], lo_s + 1e-9, hi_s - 1e-9)
        return g

    n_off = 2 * F if slide else 0
    lsq = dict(method="trf", loss=weights.loss, f_scale=weights.loss_scale, x_scale="jac")
    if start is not None:
        g = clipped([np.radians(start.yaw), start.translation[0], start.translation[2], np.log(start.scale)])
        x0 = np.concatenate([g, start.slide.ravel() if slide and start.slide.shape == (F, 2) else np.zeros(n_off)])
        best = None
    else:
        best = None
        starts = [clipped(model.initial(psi0)) for psi0 in np.linspace(-np.pi, np.pi, weights.yaw_starts, endpoint=False)]
        # only the most promising starts are refined (robust cost of the start itself)
        rho = [_soft_l1_cost(model.rigid_residuals(g), weights.loss_scale) for g in starts]
        for k in np.argsort(rho)[:weights.yaw_refined]:
            rigid = least_squares(model.rigid_residuals, starts[k], jac=model.rigid_jacobian, bounds=(lb, ub),
                                  max_nfev=100, **lsq)
            if best is None or rigid.cost < best.cost:
                best = rigid
        x0 = np.concatenate([best.x, np.zeros(n_off)])
    if slide:
        sol = least_squares(model.residuals, x0, jac=model.jacobian, max_nfev=100,
                            bounds=(np.concatenate([lb, np.full(n_off, -big)]),
                                    np.concatenate([ub, np.full(n_off, big)])), **lsq)
        x = sol.x
    else:
        x = x0[:N_GLOBAL] if best is None else best.x
    pts = _apply(x, prior, centre)
    err = np.linalg.norm(cam.project(pts) - drawn, axis=-1)
    seen = vis & np.isfinite(err)
    sq = np.where(seen, err, 0.0) ** 2
    n = seen.sum(axis=1)
    per_frame = np.where(n > 0, np.sqrt(sq.sum(axis=1) / np.maximum(n, 1)), np.nan)  # NaN: a frame not drawn
    rms = float(np.sqrt(sq.sum() / seen.sum())) if seen.any() else float("nan")
    if not np.isfinite(rms):
        raise EstimationError("registration: the prior could not be placed in front of the camera")
    offsets = x[N_GLOBAL:].reshape(F, 2) if slide else np.zeros((F, 2))
    return Registration(float(np.degrees(x[0])), np.array([x[1], 0.0, x[2]]), float(np.exp(x[3])),
                        offsets.copy(), pts, rms, per_frame, centre, float(floor))


def _soft_l1_cost(r: np.ndarray, scale: float) -> float:
    """least_squares' soft-L1 cost of residuals ``r`` at ``scale``."""
    z = (r / scale) ** 2
    return float(scale ** 2 * np.sum(2.0 * (np.sqrt(1.0 + z) - 1.0)))


#: Sequences up to this many frames get a dense Jacobian (cheaper to build); longer ones a sparse one.
_DENSE_FRAMES = 120

#: Depth below which a registered point counts as at (or behind) the camera: its projection is taken
#: at this depth, so the residuals stay finite and large.
_Z_MIN = 0.05


class _Model:
    """The registration's residuals and their exact Jacobian (rows: reprojection (F·M·2, zero where not
    drawn), the scale prior, the image size per frame (F), the floor anchors per frame (F: the mean of
    the frame's anchors' depth errors, zero without one), then with the offsets their size (2F) and
    smoothness (2(F−2)); columns: ψ, tx, tz, log s, then (o_x, o_z) per frame).

    Written out rather than left to finite differences: the Jacobian is one batched evaluation, where
    differences cost one residual evaluation per column group, and the registration runs for every
    labelling and timing round.
    """

    def __init__(self, vis, target, cam, prior, centre, weights, slide, anchors=None):
        self.vis, self.target, self.cam, self.prior = vis, target, cam, prior
        self.centre, self.w, self.slide = centre, weights, slide
        self.F, self.M = vis.shape
        self.anchors = FloorAnchors.none() if anchors is None or weights.floor_anchor <= 0 else anchors
        n = np.bincount(self.anchors.frames, minlength=self.F).astype(float)
        # each frame's row is the mean of its anchors' depth errors, times the weight
        self.anchor_w = np.where(n > 0, weights.floor_anchor / np.maximum(n, 1.0), 0.0)
        self.anchor_n = n
        self.scale_weight = weights.scale_prior if weights.fit_scale else 1e6  # fixed at 1 unless fitted
        self.log_scale_bounds = ((np.log(weights.scale_bounds[0]), np.log(weights.scale_bounds[1]))
                                 if weights.fit_scale else (-1e-9, 1e-9))
        n = vis.sum(1)
        self.n_vis = np.maximum(n, 1)
        d = target - (target * vis[..., None]).sum(1, keepdims=True) / self.n_vis[:, None, None]
        self.sigma_drawn = np.sqrt(((d ** 2).sum(-1) * vis).sum(1) / self.n_vis)
        self.sized = (n >= 2) & (self.sigma_drawn > 1e-6)  # frames whose image size is measured

    def _terms(self, p, with_jac):
        F, M = self.F, self.M
        psi, tx, tz, log_s = p[:N_GLOBAL]
        R = rotation_y(psi)
        c, sn = np.cos(psi), np.sin(psi)
        dR = np.array([[-sn, 0.0, c], [0.0, 0.0, 0.0], [-c, 0.0, -sn]])
        sc = np.exp(log_s)
        B = self.prior - self.centre
        Xw = _apply(p if self.slide else p[:N_GLOBAL], self.prior, self.centre)
        Xc = np.einsum("fij,fmj->fmi", self.cam.R, Xw) + self.cam.t[:, None, :]
        z = np.maximum(Xc[..., 2], _Z_MIN)
        q = Xc[..., :2] / z[..., None]
        K2 = self.cam.K[:, :2, :2]
        u = np.einsum("fij,fmj->fmi", K2, q) + self.cam.K[:, None, :2, 2]
        out = {"u": u, "Xc": Xc}
        if not with_jac:
            return out
        # du/dXw = K2 · dq/dXc · Rc  (F, M, 2, 3)
        dq = np.zeros((F, M, 2, 3))
        dq[..., 0, 0] = 1.0 / z
        dq[..., 1, 1] = 1.0 / z
        dq[..., 0, 2] = -Xc[..., 0] / z ** 2
        dq[..., 1, 2] = -Xc[..., 1] / z ** 2
        du_dX = np.einsum("fab,fmbc,fcd->fmad", K2, dq, self.cam.R)
        dX = np.zeros((F, M, 3, N_GLOBAL))
        dX[..., :, 0] = sc * B @ dR.T
        dX[..., 0, 1] = 1.0
        dX[..., 2, 2] = 1.0
        dX[..., :, 3] = sc * B @ R.T
        out["du_global"] = np.einsum("fmad,fmdk->fmak", du_dX, dX)  # (F, M, 2, 4)
        out["dX_global"] = dX
        out["du_offset"] = du_dX[..., [0, 2]]  # (F, M, 2, 2): the frame's own o_x, o_z
        return out

    def _size(self, u, du=None):
        """log(σ_projected / σ_drawn) per frame, and its derivative along ``du`` (F, M, 2, K) → (F, K)."""
        vis, n = self.vis, self.n_vis
        ub = (u * vis[..., None]).sum(1, keepdims=True) / n[:, None, None]
        d = (u - ub) * vis[..., None]
        var = np.maximum((d ** 2).sum((1, 2)) / n, 1e-12)
        r = np.where(self.sized, 0.5 * np.log(var) - np.log(np.where(self.sized, self.sigma_drawn, 1.0)), 0.0)
        if du is None:
            return r, None
        dr = np.einsum("fma,fmak->fk", d, du) / (n * var)[:, None]
        return r, np.where(self.sized[:, None], dr, 0.0)

    def _floor(self, t, with_jac):
        """The floor anchors' rows (F,) pixels, and with ``with_jac`` their derivatives by the global
        parameters (F, 4) and by each frame's own offset (F, 2)."""
        a, F = self.anchors, self.F
        z = t["Xc"][a.frames, a.markers, 2]
        r = np.bincount(a.frames, weights=z - a.depths, minlength=F) * self.anchor_w
        if not with_jac:
            return r, None, None
        Rz = self.cam.R[:, 2, :]  # (F, 3): camera depth per world metre
        dg = np.zeros((F, N_GLOBAL))
        np.add.at(dg, a.frames, np.einsum("ad,adk->ak", Rz[a.frames], t["dX_global"][a.frames, a.markers]))
        do = Rz[:, [0, 2]] * (self.anchor_w * self.anchor_n)[:, None]
        return r, dg * self.anchor_w[:, None], do

    def rigid_residuals(self, g):
        return self._residuals(g, rigid=True)

    def rigid_jacobian(self, g):
        return self._jacobian(g, rigid=True)

    def residuals(self, p):
        return self._residuals(p, rigid=not self.slide)

    def jacobian(self, p):
        return self._jacobian(p, rigid=not self.slide)

    def _residuals(self, p, rigid):
        t = self._terms(p if not rigid else p[:N_GLOBAL], False)
        rep = np.where(self.vis[..., None], t["u"] - self.target, 0.0).ravel()
        size, _ = self._size(t["u"])
        parts = [rep, [self.scale_weight * p[3]], self.w.size_weight * size, self._floor(t, False)[0]]
        if not rigid:
            o = p[N_GLOBAL:].reshape(self.F, 2)
            parts.append(self.w.slide_size * o.ravel())
            if self.F >= 3:
                parts.append(self.w.slide_smoothness * (o[2:] - 2 * o[1:-1] + o[:-2]).ravel())
        return np.concatenate(parts)

    def _jacobian(self, p, rigid):
        from scipy.sparse import coo_matrix, csr_matrix, diags, hstack, kron, vstack

        F, M = self.F, self.M
        if not rigid and F <= _DENSE_FRAMES:
            return self._dense_jacobian(p)
        t = self._terms(p if not rigid else p[:N_GLOBAL], True)
        v = self.vis[..., None, None]
        Jg = (t["du_global"] * v).reshape(F * M * 2, N_GLOBAL)
        _, dsize_g = self._size(t["u"], t["du_global"])
        _, floor_g, floor_o = self._floor(t, True)
        rows_g = np.vstack([Jg, [[0.0, 0.0, 0.0, self.scale_weight]], self.w.size_weight * dsize_g, floor_g])
        if rigid:
            return rows_g
        do = t["du_offset"] * v  # (F, M, 2, 2)
        rr = np.repeat(np.arange(F * M * 2), 2)
        cc = (np.arange(F)[:, None, None, None] * 2 + np.arange(2)[None, None, None, :]) * np.ones((F, M, 2, 2), int)
        J_rep_o = coo_matrix((do.ravel(), (rr, cc.ravel())), shape=(F * M * 2, 2 * F))
        # the size term of frame i depends on frame i's offset: (F, 2) derivatives on a block diagonal
        _, ds = self._size(t["u"], t["du_offset"])
        J_size_o = coo_matrix((self.w.size_weight * ds.ravel(), (np.repeat(np.arange(F), 2), np.arange(2 * F))),
                              shape=(F, 2 * F))
        J_floor_o = coo_matrix((floor_o.ravel(), (np.repeat(np.arange(F), 2), np.arange(2 * F))), shape=(F, 2 * F))
        top = hstack([csr_matrix(rows_g), vstack([J_rep_o, csr_matrix((1, 2 * F)), J_size_o, J_floor_o])])
        reg = [diags(np.full(2 * F, self.w.slide_size))]
        n_reg = 2 * F
        if F >= 3:
            D2 = diags([np.ones(F - 2), -2 * np.ones(F - 2), np.ones(F - 2)], [0, 1, 2], shape=(F - 2, F))
            reg.append(self.w.slide_smoothness * kron(D2, np.eye(2)))
            n_reg += 2 * (F - 2)
        bottom = hstack([csr_matrix((n_reg, N_GLOBAL)), vstack(reg)])
        return vstack([top, bottom]).tocsr()

    def _dense_jacobian(self, p):
        """The same Jacobian as a dense array (short sequences: cheaper than building the sparse one)."""
        F, M = self.F, self.M
        t = self._terms(p, True)
        v = self.vis[..., None, None]
        n_rep = F * M * 2
        n_rows = n_rep + 1 + 2 * F + 2 * F + (2 * (F - 2) if F >= 3 else 0)
        J = np.zeros((n_rows, N_GLOBAL + 2 * F))
        J[:n_rep, :N_GLOBAL] = (t["du_global"] * v).reshape(n_rep, N_GLOBAL)
        J[n_rep, 3] = self.scale_weight
        _, dsize_g = self._size(t["u"], t["du_global"])
        r0 = n_rep + 1
        J[r0:r0 + F, :N_GLOBAL] = self.w.size_weight * dsize_g
        do = (t["du_offset"] * v).reshape(F, M * 2, 2)
        for c in range(2):  # frame i's rows, frame i's (o_x, o_z) columns
            J[np.arange(n_rep).reshape(F, M * 2), N_GLOBAL + 2 * np.arange(F)[:, None] + c] = do[..., c]
        _, ds = self._size(t["u"], t["du_offset"])
        J[r0 + np.repeat(np.arange(F), 2), N_GLOBAL + np.arange(2 * F)] = self.w.size_weight * ds.ravel()
        _, floor_g, floor_o = self._floor(t, True)
        rf = r0 + F
        J[rf:rf + F, :N_GLOBAL] = floor_g
        J[rf + np.repeat(np.arange(F), 2), N_GLOBAL + np.arange(2 * F)] = floor_o.ravel()
        r1 = rf + F
        J[r1 + np.arange(2 * F), N_GLOBAL + np.arange(2 * F)] = self.w.slide_size
        if F >= 3:
            r2 = r1 + 2 * F
            k = np.arange(F - 2)
            for c in range(2):
                rows = r2 + 2 * k + c
                for off, w in ((0, 1.0), (1, -2.0), (2, 1.0)):
                    J[rows, N_GLOBAL + 2 * (k + off) + c] = self.w.slide_smoothness * w
        return J

    def initial(self, psi):
        """[ψ, tx, tz, 0]: the prior's marker centroid on the drawn centroid's ray, at the depth where its
        apparent size matches the drawing's (the median over the frames)."""
        cam, vis, drawn = self.cam, self.vis, self.target
        R = rotation_y(psi)
        moved = (self.prior - self.centre) @ R.T + self.centre
        T = []
        f = cam.K[:, 0, 0]
        for i in range(self.F):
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
        T = np.median(T, axis=0)
        return np.array([psi, T[0], T[2], 0.0])


def retime(drawn: np.ndarray, camera: Camera, prior: np.ndarray, registration: Registration, times: np.ndarray,
           prior_fps: float, drawn_fps: float, *, reach_s: float, settings=None) -> np.ndarray:
    """The prior's timing under a registration: each drawn frame against every clip frame near its time.

    Every clip frame within ``reach_s`` seconds of a drawn frame's current time is placed by the
    registration (its turn, size and that drawn frame's own offset), projected through the drawn
    frame's camera and compared with the drawing in pixels, both centred on their visible markers (the
    pose, not where it stands: a slower or faster prior is placed by the slide, not by the timing). A
    slope-constrained warp (:func:`~celproxy.prior.timewarp.warp_path`) over those costs gives a time per
    drawn frame, refined to a sub-frame by a parabola through its neighbours' costs.

    drawn (F, M, 2) px; prior (N, M, 3) m, the clip in the registration's columns; times (F,) clip frames.
    Returns (F,) clip frames, monotone.
    """
    settings = WARP_SETTINGS if settings is None else settings
    F, M = drawn.shape[:2]
    N = prior.shape[0]
    vis = ~np.isnan(drawn[..., 0])
    cam = camera.frames(F)
    step = prior_fps / (drawn_fps * PRIOR_OVERSAMPLING)  # clip frames per sample
    samples = np.arange(0.0, N - 1 + 1e-9, step)
    S = len(samples)
    reach = int(np.ceil(reach_s * drawn_fps * PRIOR_OVERSAMPLING))
    centre_idx = np.searchsorted(samples, times)
    js = np.clip(centre_idx[:, None] + np.arange(-reach, reach + 1)[None, :], 0, S - 1)  # (F, B)
    t = samples[js]
    lo = np.floor(t).astype(int)
    hi = np.minimum(lo + 1, N - 1)
    w = (t - lo)[..., None, None]
    X = (1 - w) * prior[lo] + w * prior[hi]  # (F, B, M, 3)
    R = rotation_y(np.radians(registration.yaw))
    c = registration.centre
    Xw = registration.scale * (X - c) @ R.T + c + registration.frame_offsets()[:, None, None, :]
    uv = cam.project(Xw.reshape(F, -1, 3)).reshape(X.shape[:3] + (2,))  # NaN behind the camera
    behind = np.isnan(uv[..., 0]).any(-1)  # (F, B)
    uv = np.nan_to_num(uv)
    d = np.where(vis[..., None], drawn, 0.0)
    n = np.maximum(vis.sum(1), 1)[:, None]
    dc = d - (d * vis[..., None]).sum(1, keepdims=True) / n[..., None]
    uc = uv - (uv * vis[:, None, :, None]).sum(2, keepdims=True) / n[:, None, :, None]
    err = ((uc - dc[:, None]) ** 2).sum(-1) * vis[:, None, :]
    band_cost = err.sum(-1) / n  # (F, B) mean squared px
    band_cost[behind] = np.inf
    cost = np.full((F, S), np.inf)
    np.put_along_axis(cost, js, band_cost, axis=1)
    lo_s, hi_s = steps_for(settings)
    try:
        j, _ = warp_path(cost, lo_s, hi_s, settings.hold_penalty)
    except Exception:
        return np.asarray(times, float)
    # sub-sample: a parabola through the costs of the neighbouring samples
    out = samples[j].astype(float)
    inner = (j > 0) & (j < S - 1)
    i = np.flatnonzero(inner)
    c0, c1, c2 = cost[i, j[i] - 1], cost[i, j[i]], cost[i, j[i] + 1]
    ok = np.isfinite(c0) & np.isfinite(c2)
    c0, c2 = np.where(ok, c0, c1), np.where(ok, c2, c1)
    den = c0 - 2 * c1 + c2
    shift = np.where(ok & (den > 0), 0.5 * (c0 - c2) / np.where(den > 0, den, 1.0), 0.0)
    out[i] = out[i] + np.clip(shift, -0.5, 0.5) * step
    return np.clip(smooth_times(out, settings.smoothing), 0.0, N - 1.0)


@dataclass(frozen=True, eq=False)
class CameraFit:
    """The prior fitted under a known camera: the registration, the timing, the labelling chosen.

    times : (F,) clip frames. mirrored : the prior mirrored geometrically (reflected, left/right swapped).
    rms_px : robust reprojection RMS of the chosen labelling; other_rms_px : the other labelling's.
    """

    registration: Registration
    times: np.ndarray
    mirrored: bool
    rms_px: float
    other_rms_px: float | None


def fit_under_camera(drawn: np.ndarray, camera: Camera, prior: np.ndarray,
                     names: tuple[str, ...], times: np.ndarray, prior_fps: float, drawn_fps: float, *,
                     weights: RegistrationWeights = REGISTRATION_WEIGHTS, labellings=(False, True),
                     warp_settings: WarpSettings = WARP_SETTINGS) -> CameraFit:
    """Register the prior under a known camera, alternating timing and registration, for each labelling.

    For each labelling (as captured, and mirrored geometrically): register (rigid from several yaw
    starts, then with the slide), re-time under the registration (:func:`retime`), register again from
    there, ``weights.timing_rounds`` times. The labelling whose registration reprojects best is kept —
    the mirrored one only when it is better by ``weights.mirror_margin`` (the other's RMS is returned
    too, to report the margin). No registration runs inside the timing
    search: re-timing costs one batched projection.

    drawn (F, M, 2) px; prior (N, M, 3) m, the clip in ``names`` columns (as captured); times (F,) clip
    frames, a first timing (the view search's warp), or {mirrored: (F,)}, a first timing per labelling (a
    walk and its mirror match half a stride apart: started from the other labelling's timing, a fit stays
    in the wrong phase). The prior's feet are first brought to the floor
    (:func:`floor_shift`); the drawn feet planted on the floor anchor the depth (:func:`floor_anchors`).
    """
    results = []
    floor = floor_shift(prior, names, weights.floor_band)
    feet = np.array([names.index(m) for m in FOOT_MARKERS if m in names], int)
    for mirrored in labellings:
        P = reflect_prior(prior, names) if mirrored else prior
        low = floor_heights(P, names, weights.anchor_percentile)  # (M,) each marker on the floor

        def register_at(t, start=None):
            Pt = sample_prior(P, t)
            # the drawn feet planted on the floor: where the prior's foot is down too, it stands at its own
            # height then; where it is in the air while the drawn one stands, at its height on the floor
            h = np.where(Pt[:, :, 1] <= low + weights.anchor_band, Pt[:, :, 1], low) + floor
            anchors = floor_anchors(drawn, camera, feet, h, drawn_fps, weights.anchor_speed)
            return register_prior(drawn, camera, Pt, weights=weights, start=start, floor=floor, anchors=anchors)

        t = np.asarray(times[mirrored] if isinstance(times, dict) else times, float)
        reg = register_at(t)
        for _ in range(weights.timing_rounds):
            t = retime(drawn, camera, P, reg, t, prior_fps, drawn_fps, reach_s=weights.timing_reach_s,
                       settings=warp_settings)
            reg = register_at(t, reg)
        results.append((mirrored, reg, t))
    rms = [r[1].rms_px for r in results]
    # the prior as captured unless the mirrored one fits clearly better: a walk mirrored is the walk half a
    # stride on, and fits about as well; the performance as captured is the likelier
    score = [r * (1.0 - weights.mirror_margin) if not m else r for r, (m, _, _) in zip(rms, results)]
    k = int(np.argmin(score))
    mirrored, reg, t = results[k]
    other = [rms[i] for i in range(len(results)) if i != k]
    return CameraFit(reg, t, mirrored, rms[k], other[0] if other else None)
