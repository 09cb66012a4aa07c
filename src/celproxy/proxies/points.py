"""Level 1: attachment points (paper §3.4.1 and its appendix; METHOD.md step 4a).

Unknowns: X_ij, the homogeneous 3D position of marker j in frame i. Per frame, stacked and weighted
(:class:`celproxy.config.PointWeights`):

- input match, exact in the image: x̃_ij × (M_i X_ij) = 0, linear in X as C M_i X = 0 with
  C = [[0, −1, ỹ], [1, 0, −x̃], [−ỹ, x̃, 0]] (two independent rows; the first two are used), divided by
  the prior's depth z̃_ij so the residual is in pixels. It puts X on the ray through the drawn point;
- motion prior: m₃ᵀ X_ij = m₃ᵀ X̃_ij, the depth of the marker is the prior's;
- regularisation: X_ij − X_(i+1)j = 0, temporal smoothness;
- normalisation: [0 0 0 1] X_ij = 1;
- (celproxy) a weak pull X_ij ≈ X̃_ij, which keeps a marker that is not drawn in a frame determined:
  there it is filled from the prior and the smoothness term, and flagged.

One marker's trajectory decouples from the others, so the whole system is block-banded: its normal
equations are built block by block (:func:`attachment_normal_equations`) and solved by a banded
Cholesky in time linear in the frames. :func:`attachment_system` builds the stacked system itself as
one scipy.sparse matrix (the reference the normal equations are checked against).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import cho_solve_banded, cholesky_banded

from ..config import POINT_WEIGHTS, PointWeights
from ..core.camera import Camera
from ..core.checks import Shapes
from ..errors import EstimationError

__all__ = ["AttachmentPoints", "AttachmentRows", "attachment_system", "attachment_normal_equations", "solve_attachment_points"]


@dataclass(frozen=True, eq=False)
class AttachmentPoints:
    """points : (F, M, 3) float, world metres. filled : (F, M) bool, True where not drawn."""

    points: np.ndarray
    filled: np.ndarray


def _projections_and_depths(camera: Camera, prior: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cameras' projection matrices (F, 3, 4) and the prior's depths z̃ (F, M) metres; raises
    EstimationError where part of the prior lies behind its camera."""
    F, M = prior.shape[:2]
    Mp = camera.projection_matrices(F)
    Xh = np.concatenate([prior, np.ones((F, M, 1))], axis=-1)
    z = np.einsum("fa,fma->fm", Mp[:, 2], Xh)  # K's last row is (0, 0, 1)
    if (z <= 0).any():
        raise EstimationError("attachment points: part of the prior lies behind the camera")
    return Mp, z


def attachment_system(drawn: np.ndarray, camera: Camera, prior: np.ndarray,
                      weights: PointWeights = POINT_WEIGHTS) -> tuple[sp.csr_matrix, np.ndarray]:
    """The weighted stacked system W A X = W b of all markers (unknowns marker-major, 4 per frame).

    Parameters
    ----------
    drawn : (F, M, 2) float, pixels, NaN where not drawn
    camera : Camera with F frames (or one)
    prior : (F, M, 3) float, metres: the time-aligned (registered) prior X̃

    Returns
    -------
    A : (rows, 4 F M) sparse, weighted. b : (rows,) weighted right-hand side.
    """
    F, M = drawn.shape[:2]
    Mp, z = _projections_and_depths(camera, prior)
    vis = ~np.isnan(drawn[..., 0])
    col = (np.arange(M)[None, :] * F + np.arange(F)[:, None]) * 4  # first unknown of (i, j): (F, M)
    rows, cols, vals, rhs = [], [], [], []
    r0 = 0

    def add(block_rows: np.ndarray, coeffs: np.ndarray, b: np.ndarray, first_col: np.ndarray) -> None:
        """Rows with 4 coefficients each on unknowns first_col .. first_col+3."""
        nonlocal r0
        n = coeffs.shape[0]
        rr = np.repeat(np.arange(r0, r0 + n), 4)
        cc = (first_col[:, None] + np.arange(4)[None, :]).ravel()
        rows.append(rr)
        cols.append(cc)
        vals.append(coeffs.ravel())
        rhs.append(b)
        r0 += n

    # ray constraint, visible markers only: rows 1 and 2 of C M_i, divided by the prior depth
    fi, mj = np.nonzero(vis)
    x, y = drawn[fi, mj, 0], drawn[fi, mj, 1]
    P = Mp[fi]  # (n, 3, 4)
    row1 = -P[:, 1] + y[:, None] * P[:, 2]
    row2 = P[:, 0] - x[:, None] * P[:, 2]
    scale = (weights.ray / z[fi, mj])[:, None]
    c = col[fi, mj]
    add(None, row1 * scale, np.zeros(len(fi)), c)
    add(None, row2 * scale, np.zeros(len(fi)), c)
    # motion prior: depth
    fa, ma = np.nonzero(np.ones((F, M), bool))
    add(None, weights.depth * Mp[fa, 2], weights.depth * z[fa, ma], col[fa, ma])
    # weak pull to the prior, and normalisation
    for k in range(3):
        e = np.zeros((len(fa), 4))
        e[:, k] = weights.prior
        add(None, e, weights.prior * prior[fa, ma, k], col[fa, ma])
    e = np.zeros((len(fa), 4))
    e[:, 3] = weights.normalisation
    add(None, e, np.full(len(fa), weights.normalisation), col[fa, ma])
    # smoothness: X_ij - X_(i+1)j, coordinate by coordinate (two unknowns per row)
    if F > 1:
        fs, ms = np.nonzero(np.ones((F - 1, M), bool))
        n = len(fs)
        for k in range(4):
            rr = np.arange(r0, r0 + n)
            rows.append(np.concatenate([rr, rr]))
            cols.append(np.concatenate([col[fs, ms] + k, col[fs + 1, ms] + k]))
            vals.append(np.concatenate([np.full(n, weights.smoothness), np.full(n, -weights.smoothness)]))
            rhs.append(np.zeros(n))
            r0 += n
    A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r0, 4 * F * M))
    return A, np.concatenate(rhs)


#: Half-bandwidth of the normal equations with the unknowns ordered marker by marker, frame by frame,
#: 4 a frame: a frame's 4 × 4 block, and the smoothness coupling of each coordinate to the next frame's.
BANDWIDTH = 4
#: Steps of iterative refinement on the normal equations (below).
REFINEMENT_STEPS = 2
#: Markers decouple, so they are solved in groups of about this many unknowns (a group's band and
#: blocks stay in cache: one system for 20,000 frames × 20 markers ran ×2.5 slower per unknown).
UNKNOWNS_PER_GROUP = 100_000


@dataclass(frozen=True, eq=False)
class AttachmentRows:
    """The rows of :func:`attachment_system` per (marker, frame), without the sparse matrix; stored
    marker-major, as the unknowns are, so that a group of markers is one contiguous slice.

    ray1, ray2 : (M, F, 4) the two weighted ray rows (zero where not drawn); depth : (M, F, 4) the
    weighted depth row and depth_b : (M, F) its right-hand side; prior : (M, F, 3) metres;
    weights : the PointWeights.
    """

    ray1: np.ndarray
    ray2: np.ndarray
    depth: np.ndarray
    depth_b: np.ndarray
    prior: np.ndarray
    weights: PointWeights

    @classmethod
    def build(cls, drawn: np.ndarray, camera: Camera, prior: np.ndarray, weights: PointWeights) -> AttachmentRows:
        """From drawn (F, M, 2) pixels (NaN where not drawn), the camera and the prior (F, M, 3) metres."""
        F, M = drawn.shape[:2]
        Mp, z = _projections_and_depths(camera, prior)
        vis = ~np.isnan(drawn[..., 0])
        x = np.where(vis, drawn[..., 0], 0.0)[..., None]
        y = np.where(vis, drawn[..., 1], 0.0)[..., None]
        scale = np.where(vis, weights.ray / z, 0.0)[..., None]  # not drawn: no ray rows
        m3 = np.broadcast_to(Mp[:, None, 2], (F, M, 4))

        def mf(a):  # (F, M, ...) → contiguous (M, F, ...)
            return np.ascontiguousarray(np.swapaxes(a, 0, 1))

        return cls(mf((-Mp[:, None, 1] + y * m3) * scale), mf((Mp[:, None, 0] - x * m3) * scale),
                   mf(weights.depth * m3), mf(weights.depth * z), mf(np.asarray(prior, float)), weights)

    def normal_equations(self) -> tuple[np.ndarray, np.ndarray]:
        """AᵀA in ``scipy.linalg.solveh_banded``'s upper form, ab : (BANDWIDTH + 1, 4 M F)
        (ab[u − k, j] = AᵀA[j − k, j]), and Aᵀb : (4 M F,), marker-major like the unknowns.

        Each (marker, frame) gives a 4 × 4 block of outer products (both ray rows, the depth row, the
        pull to the prior, the normalisation); the smoothness rows add s² I to a frame's block and
        −s² I between a frame and the next.
        """
        w = self.weights
        M, F = self.depth_b.shape
        D = sum(np.einsum("mfa,mfb->mfab", r, r) for r in (self.ray1, self.ray2, self.depth))
        D += np.diag([w.prior ** 2] * 3 + [w.normalisation ** 2])
        rhs = self.depth_b[..., None] * self.depth
        rhs[..., :3] += w.prior ** 2 * self.prior
        rhs[..., 3] += w.normalisation ** 2
        s2 = w.smoothness ** 2
        if F > 1:  # each frame is in one smoothness row with each neighbour
            neighbours = np.full(F, 2.0)
            neighbours[[0, -1]] = 1.0
            D += s2 * neighbours[:, None, None] * np.eye(4)
        u = BANDWIDTH
        ab = np.zeros((u + 1, 4 * F * M))
        for d in range(4):
            band = ab[u - d].reshape(M, F, 4)
            for a in range(4 - d):
                band[:, :, a + d] = D[:, :, a, a + d]
        if F > 1:
            ab[0].reshape(M, F, 4)[:, 1:] = -s2  # X_ij − X_(i+1)j, coordinate by coordinate
        return ab, rhs.reshape(-1)

    def gradient(self, X: np.ndarray) -> np.ndarray:
        """Aᵀ (b − A X) : (4 M F,) marker-major, for X : (M, F, 4), from the rows (no AᵀA)."""
        w = self.weights
        g = np.zeros_like(X)
        for r, b in ((self.ray1, 0.0), (self.ray2, 0.0), (self.depth, self.depth_b)):
            g += r * (b - np.einsum("mfa,mfa->mf", r, X))[..., None]
        g[..., :3] += w.prior ** 2 * (self.prior - X[..., :3])
        g[..., 3] += w.normalisation ** 2 * (1.0 - X[..., 3])
        d = w.smoothness ** 2 * (X[:, 1:] - X[:, :-1])  # rows s (X_i − X_(i+1)), right-hand side 0
        g[:, :-1] += d
        g[:, 1:] -= d
        return g.reshape(-1)

    def markers(self, group: slice) -> AttachmentRows:
        """The rows of the markers ``group`` only (contiguous views: markers decouple)."""
        return AttachmentRows(self.ray1[group], self.ray2[group], self.depth[group],
                              self.depth_b[group], self.prior[group], self.weights)


def attachment_normal_equations(drawn: np.ndarray, camera: Camera, prior: np.ndarray,
                                weights: PointWeights = POINT_WEIGHTS) -> tuple[np.ndarray, np.ndarray]:
    """AᵀA (banded upper form) and Aᵀb of :func:`attachment_system`, built block by block without A
    (:meth:`AttachmentRows.normal_equations`)."""
    return AttachmentRows.build(drawn, camera, prior, weights).normal_equations()


def _solve_group(rows: AttachmentRows) -> np.ndarray:
    """X (m, F, 4), homogeneous, of the markers in ``rows``."""
    m, F = rows.depth_b.shape
    ab, rhs = rows.normal_equations()
    try:  # symmetric positive definite and banded: a banded Cholesky, linear in the frames
        factor = (cholesky_banded(ab, check_finite=False), False)
    except np.linalg.LinAlgError as exc:
        raise EstimationError("attachment points: the system is singular") from exc
    X = cho_solve_banded(factor, rhs, check_finite=False).reshape(m, F, 4)
    # AᵀA squares the rows' condition (~10¹¹ here: pixels against the normalisation), so its solve
    # alone is good to ~1e-5 m; refining with the residual of the rows themselves (corrected
    # semi-normal equations, Björck 1987) brings it to the least-squares solution's own accuracy.
    for _ in range(REFINEMENT_STEPS):
        X = X + cho_solve_banded(factor, rows.gradient(X), check_finite=False).reshape(m, F, 4)
    return X


def solve_attachment_points(drawn: np.ndarray, camera: Camera, prior: np.ndarray,
                            weights: PointWeights = POINT_WEIGHTS) -> AttachmentPoints:
    """Solve level 1 in closed form: the 3D trajectories whose projections lie on the drawing.

    Parameters
    ----------
    drawn : (F, M, 2) float, pixels, NaN where not drawn
    camera : Camera with F frames (or one)
    prior : (F, M, 3) float, metres: the time-aligned prior, in the camera's world

    Returns
    -------
    AttachmentPoints
    """
    shapes = Shapes()
    shapes.check("drawn", drawn, "F, M, 2")
    shapes.check("prior", prior, "F, M, 3")
    F, M = shapes["F"], shapes["M"]
    rows = AttachmentRows.build(drawn, camera, prior, weights)
    X = np.empty((M, F, 4))
    step = max(1, UNKNOWNS_PER_GROUP // (4 * F))
    for first in range(0, M, step):
        group = slice(first, min(M, first + step))
        X[group] = _solve_group(rows.markers(group))
    X = X.transpose(1, 0, 2)
    if not np.isfinite(X).all() or np.any(np.abs(X[..., 3]) < 1e-9):
        raise EstimationError("attachment points: the system is singular")
    pts = X[..., :3] / X[..., 3:4]
    return AttachmentPoints(pts, np.isnan(drawn[..., 0]))
