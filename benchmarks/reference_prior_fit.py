"""An independent reference solver for placing a motion-capture prior under a known camera.

Written separately from celproxy's own solver (it imports nothing from celproxy) so that its answers
and its speed can be compared against it. Plain numpy / scipy.

Given a hand-drawn character (2D markers per drawn frame), the drawing's known pinhole camera per
frame (OpenCV: x ~ K (R X + t)) and a motion-capture clip of a similar motion (3D markers in the
clip's own Y-up world, floor at y = 0), it returns the clip placed in the camera's world:

1. time alignment - the prior is resampled at ``OVERSAMPLE`` x the drawing rate; for a grid of yaw
   angles (and for the prior and its mirror image) each prior pose is projected orthographically
   through each drawn frame's camera rotation, normalised (centroid removed, divided by the RMS
   radius) and compared with the drawn pose (1 - cosine). A small DTW with one prior sample per drawn
   frame and a bounded step (speed 0.5x to 2x, a weak penalty away from 1x) aligns them.
2. registration - for the best few (mirror, yaw) candidates, a similarity transform of the
   time-aligned prior: yaw about +Y, scale s in [0.5, 2] about its root's spot on the floor (weak
   log-scale penalty), and a horizontal root path: first a straight line at constant speed (the
   prior's own straight-line travel is taken out, its within-stride sway kept), then for the winner
   one position per frame with a second-difference smoothness penalty. The path is deliberately not
   tied to the prior's facing: a yaw a few degrees off (different people swing differently) would
   otherwise tilt the whole path in depth. Fitted by scipy's least_squares (soft_l1, analytic
   Jacobian) on the reprojection error, started from the pinhole depth z ~ f * size3D / size2D.
   The winner is re-timed once with perspective projections of its own placement and refitted.
   The prior's floor is the camera world's floor (no vertical offset is fitted: at low elevation the
   feet on the floor are what fixes depth against scale), see FOOT_FLOOR_BAND for the one exception.
3. mirroring - the prior reflected x -> -x with l_/r_ columns swapped is tried alongside the prior;
   the better reprojection wins and is reported.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

try:  # keep BLAS single-threaded (small problems; the machine is shared)
    from threadpoolctl import threadpool_limits as _tpl
except ImportError:  # pragma: no cover
    _tpl = None

__all__ = ["reference_fit"]

OVERSAMPLE = 2          # prior samples per drawn frame in the DTW (steps 1..4 -> speed 0.5x .. 2x)
STEPS = (1, 2, 3, 4)
STEP_PENALTY = 0.01     # DTW cost per step, times log2(step / OVERSAMPLE)^2
YAW_GRID = np.arange(0.0, 360.0, 10.0)
N_STARTS = 3            # (mirror, yaw) candidates refined per mirror
HUBER_PX = 2.0          # soft_l1 scale, pixels
LOGS_WEIGHT = 3.0       # pixels per unit log-scale
SMOOTH_WEIGHT = 2.0     # pixel-equivalents per metre-per-frame^2, times focal / depth
# The prior's floor is trusted (its y = 0 is the camera world's floor) unless its feet markers never
# come down into this band (metres; lowest foot marker, 2nd percentile over the clip's frames): then
# it is shifted vertically onto the nearest edge. At low camera elevation the floor is the main
# depth cue, so a floor 5 cm off costs about z * 5 cm / camera height of depth.
FOOT_FLOOR_BAND = (0.0, 0.045)


# ----------------------------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------------------------

def _roty(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _droty(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[-s, 0.0, c], [0.0, 0.0, 0.0], [-c, 0.0, -s]])


def _resample(x: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of x (N, ...) at fractional frame indices."""
    n = x.shape[0]
    s = np.clip(np.asarray(times, float), 0, n - 1)
    lo = np.floor(s).astype(int)
    hi = np.minimum(lo + 1, n - 1)
    w = (s - lo).reshape((-1,) + (1,) * (x.ndim - 1))
    return (1 - w) * x[lo] + w * x[hi]


def _mirror(prior: np.ndarray, names) -> np.ndarray:
    """The prior reflected across its world's x = 0 plane, with left/right columns swapped."""
    idx = {n: i for i, n in enumerate(names)}
    perm = []
    for n in names:
        if n.startswith("l_") and "r_" + n[2:] in idx:
            perm.append(idx["r_" + n[2:]])
        elif n.startswith("r_") and "l_" + n[2:] in idx:
            perm.append(idx["l_" + n[2:]])
        else:
            perm.append(idx[n])
    out = prior[:, perm].copy()
    out[..., 0] *= -1
    return out


def _project(X: np.ndarray, K: np.ndarray, R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """X (F, M, 3) world -> pixels (F, M, 2) and camera-space points (F, M, 3)."""
    Xc = np.einsum("fij,fmj->fmi", R, X) + t[:, None, :]
    h = np.einsum("fij,fmj->fmi", K, Xc)
    return h[..., :2] / h[..., 2:3], Xc


def _norm_drawn(drawn: np.ndarray, vis: np.ndarray) -> np.ndarray:
    """Drawn poses centred on their visible markers and divided by their RMS radius (NaN -> 0)."""
    w = vis.astype(float)
    k = np.maximum(w.sum(1), 1.0)
    d = np.where(vis[..., None], drawn, 0.0)
    c = d.sum(1) / k[:, None]
    d = (d - c[:, None]) * w[..., None]
    r = np.sqrt((d ** 2).sum((1, 2)) / k)
    return d / np.maximum(r, 1e-9)[:, None, None]


# ----------------------------------------------------------------------------------------------
# 1. time alignment
# ----------------------------------------------------------------------------------------------

def _dtw(C: np.ndarray) -> tuple[float, np.ndarray]:
    """Open-begin / open-end DTW: each drawn frame f takes one prior sample n_f with
    n_f - n_{f-1} in STEPS (plus 0, a hold, when the prior is too short to do without).
    C (F, N). Returns (mean cost, path (F,))."""
    F, N = C.shape
    steps = STEPS if N >= (F - 1) * min(STEPS) + 1 else (0,) + STEPS
    pen = {j: STEP_PENALTY * (np.log2(j / OVERSAMPLE) ** 2 if j else 4.0) for j in steps}
    D = C[0].copy()
    back = np.zeros((F, N), dtype=np.int16)
    inf = np.inf
    for f in range(1, F):
        best = np.full(N, inf)
        arg = np.zeros(N, dtype=np.int16)
        for j in steps:
            cand = np.full(N, inf)
            cand[j:] = D[:N - j] + pen[j]
            better = cand < best
            best[better] = cand[better]
            arg[better] = j
        D = best + C[f]
        back[f] = arg
    n = int(np.argmin(D))
    cost = float(D[n]) / F
    path = np.empty(F, dtype=int)
    for f in range(F - 1, -1, -1):
        path[f] = n
        n -= int(back[f, n])
    return cost, path


def _ortho_costs(dn: np.ndarray, vis: np.ndarray, P: np.ndarray, R: np.ndarray, yaws: np.ndarray) -> np.ndarray:
    """1 - cos between normalised drawn poses and normalised orthographic projections of the prior
    P (N, M, 3) through each frame's rotation after a yaw. Returns (len(yaws), F, N).
    With A = R_f[:2] Roty(yaw): cos = <A X, d> / (|A X_c| |d|), where <A X, d> = A : G and
    |A X_c|^2 = (A^T A) : S, G = sum_m d_m X_m^T and S the second moment of the prior's markers
    about their centroid, both over frame f's visible markers (S per distinct visibility pattern)."""
    F, M, _ = dn.shape
    N = P.shape[0]
    # G[f, n] (2x3) by one matrix product
    G = (dn.transpose(0, 2, 1).reshape(F * 2, M) @ P.transpose(1, 0, 2).reshape(M, N * 3))
    G = G.reshape(F, 2, N, 3).transpose(0, 2, 1, 3)                   # (F, N, 2, 3)
    S = np.empty((F, N, 9))
    patterns, inverse = np.unique(vis, axis=0, return_inverse=True)
    for i, pat in enumerate(patterns):
        Q = P[:, pat]
        Qc = Q - Q.mean(1, keepdims=True)
        S[inverse.ravel() == i] = np.einsum("nma,nmb->nab", Qc, Qc).reshape(N, 9)
    rdn = np.maximum(np.sqrt((dn ** 2).sum((1, 2))), 1e-9)
    out = np.empty((len(yaws), F, N))
    for i, y in enumerate(yaws):
        A = R[:, :2, :] @ _roty(np.radians(y))                        # (F, 2, 3)
        ab = np.einsum("fab,fnab->fn", A, G)
        AtA = np.einsum("fab,fac->fbc", A, A).reshape(F, 1, 9)
        aa = (S * AtA).sum(-1)
        out[i] = 1.0 - ab / (np.sqrt(np.maximum(aa, 1e-12)) * rdn[:, None])
    return out


def _perspective_costs(dn, vis, P, root_idx, anchor, params, K, R, t) -> np.ndarray:
    """1 - cos between normalised drawn poses and each prior pose P (N, M, 3) placed (yaw and scale
    from params) with its root at frame f's fitted root position ``anchor[f]``, seen by camera f. (F, N)."""
    yaw, s = params[0], np.exp(params[1])
    rel = (P - P[:, root_idx:root_idx + 1]) @ _roty(yaw).T * s        # (N, M, 3)
    cam = np.einsum("fij,fj->fi", R, anchor) + t                      # root in camera coordinates
    Xc = np.einsum("fij,nmj->fnmi", R, rel) + cam[:, None, None, :]   # (F, N, M, 3)
    x = np.einsum("fij,fnmj->fnmi", K[:, :2], Xc) / Xc[..., 2:3]
    wv = vis[:, None, :, None]
    k = np.maximum(vis.sum(1), 1)[:, None, None, None]
    x = np.where(wv, x, 0.0)
    x = (x - x.sum(2, keepdims=True) / k) * wv
    r = np.sqrt((x ** 2).sum((2, 3)))
    ab = np.einsum("fnma,fma->fn", x, dn)
    rdn = np.maximum(np.sqrt((dn ** 2).sum((1, 2))), 1e-9)
    return 1.0 - ab / (np.maximum(r, 1e-12) * rdn[:, None])


# ----------------------------------------------------------------------------------------------
# 2. registration
# ----------------------------------------------------------------------------------------------

#: reprojection weights by marker name (substring); the feet carry the floor cue, which at low
#: camera elevation is the main cue to depth
MARKER_WEIGHTS = {"ankle": 2.0, "toe": 2.0}


def _marker_weight(name: str) -> float:
    for k, w in MARKER_WEIGHTS.items():
        if k in name:
            return w
    return 1.0


class _Model:
    """X_f = s * Roty(yaw) (P_f - r_f) + (px_f, 0, pz_f), with r_f the prior root's straight-line
    horizontal path (a linear fit over the aligned frames, on the floor) and the root path
    (px, pz) = B @ (cx, cz) for a basis B (F, k): [1, f] for a straight path at constant speed, or
    the identity (one position per frame, with a second-difference smoothness penalty).
    params = (yaw, log s, cx (k), cz (k))."""

    def __init__(self, P, drawn, vis, K, R, t, root_idx, names, basis):
        self.K, self.R, self.t, self.vis = K, R, t, vis
        F = P.shape[0]
        self.F, self.root_idx, self.B = F, root_idx, basis
        root = P[:, root_idx]
        A = np.c_[np.ones(F), np.arange(F)]
        coef, *_ = np.linalg.lstsq(A, root[:, [0, 2]], rcond=None)
        line = A @ coef
        self.Pc = P.copy()
        self.Pc[..., 0] -= line[:, :1]
        self.Pc[..., 2] -= line[:, 1:]
        self.target = drawn[vis]
        wm = np.array([_marker_weight(n) for n in names])
        self.w = np.repeat(np.broadcast_to(wm, vis.shape)[vis], 2)
        self.smooth_w = 0.0
        self.D2B = np.diff(basis, 2, axis=0) if F > 2 else np.zeros((0, basis.shape[1]))
        self.smooth = bool(np.abs(self.D2B).max() > 0) if self.D2B.size else False

    def path(self, p):
        k = self.B.shape[1]
        return self.B @ p[2:2 + k], self.B @ p[2 + k:2 + 2 * k]

    def points(self, p):
        s = np.exp(p[1])
        X = s * (self.Pc @ _roty(p[0]).T)
        px, pz = self.path(p)
        X[..., 0] += px[:, None]
        X[..., 2] += pz[:, None]
        return X

    def residuals(self, p):
        x, _ = _project(self.points(p), self.K, self.R, self.t)
        r = [(x[self.vis] - self.target).ravel() * self.w]
        if self.smooth:
            k = self.B.shape[1]
            r += [self.smooth_w * (self.D2B @ p[2:2 + k]), self.smooth_w * (self.D2B @ p[2 + k:])]
        r.append([LOGS_WEIGHT * p[1]])
        return np.concatenate(r)

    def jacobian(self, p):
        s = np.exp(p[1])
        Rot, dRot = _roty(p[0]), _droty(p[0])
        X = self.points(p)
        Xc = np.einsum("fij,fmj->fmi", self.R, X) + self.t[:, None, :]
        h = np.einsum("fij,fmj->fmi", self.K, Xc)
        iz = 1.0 / h[..., 2]
        dxdh = np.zeros(h.shape[:2] + (2, 3))                          # d pixels / d (K Xc)
        dxdh[..., 0, 0] = iz
        dxdh[..., 1, 1] = iz
        dxdh[..., :, 2] = -h[..., :2] * iz[..., None] ** 2
        Jx = np.einsum("fmab,fbc->fmac", dxdh, self.K @ self.R)        # d pixels / d world (F, M, 2, 3)
        g0 = np.einsum("fmac,fmc->fma", Jx, s * (self.Pc @ dRot.T))    # yaw
        g1 = np.einsum("fmac,fmc->fma", Jx, s * (self.Pc @ Rot.T))     # log s
        v = self.vis
        w = self.w[:, None]
        k = self.B.shape[1]
        n_img = 2 * int(v.sum())
        n_s = 2 * self.D2B.shape[0] if self.smooth else 0
        J = np.zeros((n_img + n_s + 1, 2 + 2 * k))
        J[:n_img, 0] = g0[v].ravel()
        J[:n_img, 1] = g1[v].ravel()
        Bf = np.broadcast_to(self.B[:, None, None, :], Jx.shape[:3] + (k,))
        J[:n_img, 2:2 + k] = (Jx[..., 0, None] * Bf)[v].reshape(-1, k)
        J[:n_img, 2 + k:] = (Jx[..., 2, None] * Bf)[v].reshape(-1, k)
        J[:n_img] *= w
        if self.smooth:
            m = self.D2B.shape[0]
            J[n_img:n_img + m, 2:2 + k] = self.smooth_w * self.D2B
            J[n_img + m:n_img + 2 * m, 2 + k:] = self.smooth_w * self.D2B
        J[-1, 1] = LOGS_WEIGHT
        return J


def _root_targets(model: _Model, yaw: float, drawn, vis) -> np.ndarray:
    """Where each frame's root would be at scale 1 and the pinhole depth z = f * size3D / size2D
    of that frame (sizes: RMS radii of the orthographically projected prior pose and the drawn one)."""
    K, R, t, F, r = model.K, model.R, model.t, model.F, model.root_idx
    rel = (model.Pc - model.Pc[:, r:r + 1]) @ _roty(yaw).T
    W = vis.astype(float)
    k = np.maximum(W.sum(1), 1)
    proj = np.einsum("fij,fmj->fmi", R[:, :2], rel)
    pm = (proj * W[..., None]).sum(1) / k[:, None]
    r3 = np.sqrt((((proj - pm[:, None]) ** 2).sum(-1) * W).sum(1) / k)
    d0 = np.where(vis[..., None], drawn, 0.0)
    dm = d0.sum(1) / k[:, None]
    r2 = np.sqrt((((d0 - dm[:, None]) ** 2).sum(-1) * W).sum(1) / k)
    z = K[:, 0, 0] * r3 / np.maximum(r2, 1e-9)
    # the image position of the root: drawn, or the centroid of the drawn markers (shifted by the
    # prior's centroid-to-root offset) when it is missing
    xr = np.where(vis[:, r, None], np.nan_to_num(drawn[:, r]), dm - (pm - proj[:, r]) * (K[:, 0, 0] / z)[:, None])
    ray = np.einsum("fij,fj->fi", np.linalg.inv(K), np.c_[xr, np.ones(F)])
    Xc = ray / ray[:, 2:3] * z[:, None]
    roots = np.einsum("fji,fj->fi", R, Xc - t)                        # R^T (Xc - t)
    ok = (W.sum(1) >= 3) & (r2 > 1e-6) & np.isfinite(roots).all(1)
    if ok.any() and not ok.all():  # frames with too little drawn: interpolate their neighbours
        f = np.arange(F)
        roots = np.stack([np.interp(f, f[ok], roots[ok, a]) for a in range(3)], 1)
    return roots


def _path_coefs(B: np.ndarray, px: np.ndarray, pz: np.ndarray) -> np.ndarray:
    cx, *_ = np.linalg.lstsq(B, px, rcond=None)
    cz, *_ = np.linalg.lstsq(B, pz, rcond=None)
    return np.r_[cx, cz]


def _start(model: _Model, yaw: float, log_s: float, roots: np.ndarray) -> np.ndarray:
    """Parameters putting each frame's model root (at this yaw and scale) nearest ``roots`` (F, 3)."""
    s = np.exp(log_s)
    off = s * (model.Pc[:, model.root_idx] @ _roty(yaw).T)
    return np.r_[yaw, log_s, _path_coefs(model.B, roots[:, 0] - off[:, 0], roots[:, 2] - off[:, 2])]


def _fit(model: _Model, p0: np.ndarray, max_nfev: int = 60):
    lo = np.full_like(p0, -np.inf)
    hi = np.full_like(p0, np.inf)
    lo[1], hi[1] = np.log(0.5), np.log(2.0)
    p0 = p0.copy()
    p0[1] = np.clip(p0[1], lo[1] + 1e-6, hi[1] - 1e-6)
    return least_squares(model.residuals, p0, jac=model.jacobian, bounds=(lo, hi), loss="soft_l1",
                         f_scale=HUBER_PX, x_scale="jac", max_nfev=max_nfev, method="trf")


# ----------------------------------------------------------------------------------------------
# the solver
# ----------------------------------------------------------------------------------------------

def reference_fit(drawn, K, R, t, prior, prior_fps, drawing_fps, names):
    """drawn (F, M, 2) px with NaN where not drawn; K (F,3,3), R (F,3,3), t (F,3); prior (N, M, 3) metres,
    same marker columns as drawn; names: M marker names like 'pelvis','l_wrist','r_ankle' (l_/r_ = the character's left/right).
    Returns dict(points=(F, M, 3) metres in the camera's world, prior_times=(F,) fractional clip frames,
                 mirrored=bool, scale=float, yaw_deg=float, rms_px=float)
    (plus floor_shift=float: the vertical shift, metres, applied to the prior to bring its feet into
    FOOT_FLOOR_BAND of its floor; 0 for most clips, negative = lowered)."""
    if _tpl is not None:
        with _tpl(limits=1):
            return _reference_fit(drawn, K, R, t, prior, prior_fps, drawing_fps, names)
    return _reference_fit(drawn, K, R, t, prior, prior_fps, drawing_fps, names)


def _reference_fit(drawn, K, R, t, prior, prior_fps, drawing_fps, names):
    drawn = np.asarray(drawn, float)
    K, R, t = (np.asarray(a, float) for a in (K, R, t))
    prior = np.asarray(prior, float)
    names = list(names)
    F, M, _ = drawn.shape
    vis = np.isfinite(drawn).all(-1)
    root_idx = names.index("pelvis") if "pelvis" in names else 0
    # a prior marker missing (NaN) anywhere: fill it along time, else drop it from the fit
    prior = prior.copy()
    for m in range(M):
        bad = ~np.isfinite(prior[:, m]).all(-1)
        if bad.all():
            vis[:, m] = False
            prior[:, m] = 0.0
        elif bad.any():
            ok = np.nonzero(~bad)[0]
            for a in range(3):
                prior[bad, m, a] = np.interp(np.nonzero(bad)[0], ok, prior[ok, m, a])

    prior, floor_shift = _level_floor(prior, names)

    # prior resampled at OVERSAMPLE x the drawing rate
    N = prior.shape[0]
    rate = OVERSAMPLE * drawing_fps
    n_s = int(np.floor((N - 1) / prior_fps * rate + 1e-9)) + 1
    s_times = np.arange(n_s) * prior_fps / rate                       # clip frames of the samples
    dn = _norm_drawn(drawn, vis)

    variants = {False: prior, True: _mirror(prior, names)}
    cands = []
    for mirrored, P in variants.items():
        Ps = _resample(P, s_times)
        costs = _ortho_costs(dn, vis, Ps, R, YAW_GRID)
        # DTW per yaw (cheap), then the best local minima over yaw
        dt = [_dtw(c) for c in costs]
        cy = np.array([c for c, _ in dt])
        order = np.argsort(cy)
        picked = []
        for i in order:
            if all(min(abs(YAW_GRID[i] - YAW_GRID[j]) % 360, 360 - abs(YAW_GRID[i] - YAW_GRID[j]) % 360) > 35
                   for j in picked):
                picked.append(i)
            if len(picked) == N_STARTS:
                break
        for i in picked:
            cands.append((cy[i], mirrored, YAW_GRID[i], dt[i][1], Ps))

    fx = float(np.median(K[:, 0, 0]))
    line = np.c_[np.ones(F), np.arange(F) / max(F - 1, 1)]
    best = None
    for _, mirrored, yaw_deg, path, Ps in cands:
        model = _Model(Ps[path], drawn, vis, K, R, t, root_idx, names, line)
        yaw = np.radians(yaw_deg)
        res = _fit(model, _start(model, yaw, 0.0, _root_targets(model, yaw, drawn, vis)))
        if best is None or res.cost < best[0].cost:
            best = (res, model, mirrored, path, Ps)

    # the winner: a free (smooth) root path, re-timed with perspective projections of its own
    # placement, refitted
    res, model, mirrored, path, Ps = best
    eye = np.eye(F)
    z_med = float(np.median(_project(model.points(res.x), K, R, t)[1][..., 2]))
    smooth_w = SMOOTH_WEIGHT * fx / max(z_med, 0.1)
    for it in range(2):
        X = model.points(res.x)
        roots = X[:, root_idx]
        if it == 1:
            # only prior samples near the current alignment (a second back and forth)
            win = int(round(OVERSAMPLE * drawing_fps))
            lo = max(int(path[0]) - win, 0)
            hi = min(int(path[-1]) + win + 1, len(Ps))
            C = _perspective_costs(dn, vis, Ps[lo:hi], root_idx, roots, res.x, K, R, t)
            _, path2 = _dtw(C)
            path2 = path2 + lo
            if np.array_equal(path2, path):
                break
            path = path2
        m2 = _Model(Ps[path], drawn, vis, K, R, t, root_idx, names, eye)
        m2.smooth_w = smooth_w
        res2 = _fit(m2, _start(m2, res.x[0], res.x[1], roots))
        if it == 0 or res2.cost < res.cost:
            res, model = res2, m2

    X = model.points(res.x)
    x, _ = _project(X, K, R, t)
    err = x[vis] - drawn[vis]
    rms = float(np.sqrt((err ** 2).sum(-1).mean())) if err.size else float("nan")
    return dict(points=X, prior_times=s_times[path], mirrored=bool(mirrored), scale=float(np.exp(res.x[1])),
                yaw_deg=float((np.degrees(res.x[0]) + 180) % 360 - 180), rms_px=rms, floor_shift=floor_shift)


def _level_floor(prior: np.ndarray, names) -> tuple[np.ndarray, float]:
    """Shift the prior vertically when its feet never get near its floor (see FOOT_FLOOR_BAND)."""
    feet = [i for i, n in enumerate(names) if any(k in n for k in ("ankle", "toe", "foot", "heel"))]
    if not feet:
        return prior, 0.0
    h = float(np.percentile(prior[:, feet, 1].min(1), 2))
    shift = float(np.clip(h, *FOOT_FLOOR_BAND) - h)
    if shift == 0.0:
        return prior, 0.0
    out = prior.copy()
    out[..., 1] += shift
    return out, shift
