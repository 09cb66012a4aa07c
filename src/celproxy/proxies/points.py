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

One marker's trajectory decouples from the others, so the whole system is block-banded: it is built
as one scipy.sparse matrix and solved through its sparse normal equations in time linear in frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solveh_banded
from scipy.sparse.linalg import spsolve

from ..config import POINT_WEIGHTS, PointWeights
from ..core.camera import Camera
from ..core.checks import Shapes
from ..errors import EstimationError

__all__ = ["AttachmentPoints", "attachment_system", "solve_attachment_points"]


@dataclass(frozen=True, eq=False)
class AttachmentPoints:
    """points : (F, M, 3) float, world metres. filled : (F, M) bool, True where not drawn."""

    points: np.ndarray
    filled: np.ndarray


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
    Mp = camera.projection_matrices(F)  # (F, 3, 4)
    vis = ~np.isnan(drawn[..., 0])
    Xh = np.concatenate([prior, np.ones((F, M, 1))], axis=-1)
    z = np.einsum("fa,fma->fm", Mp[:, 2], Xh)  # prior depth (K's last row is (0, 0, 1))
    if (z <= 0).any():
        raise EstimationError("attachment points: part of the prior lies behind the camera")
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


#: The normal equations are solved as a banded system when their half-bandwidth is at most this (the
#: unknowns are ordered marker by marker and frame by frame, so the smoothness rows only reach the next
#: frame: a half-bandwidth of 7 for 4 unknowns a frame), else by a sparse LU.
MAX_BANDWIDTH = 64


def _solve_normal(A: sp.csr_matrix, b: np.ndarray) -> np.ndarray:
    """The least-squares solution of A x = b through AᵀA x = Aᵀb.

    AᵀA is symmetric positive definite and banded here, so a banded Cholesky (``scipy.linalg.
    solveh_banded``, linear in the unknowns) replaces the general sparse LU; the two agree to rounding.
    """
    AtA = (A.T @ A).tocsr()
    rhs = A.T @ b
    coo = AtA.tocoo()
    u = int(np.abs(coo.row - coo.col).max()) if coo.nnz else 0
    if u > MAX_BANDWIDTH:
        return spsolve(AtA.tocsc(), rhs)
    n = AtA.shape[0]
    ab = np.zeros((u + 1, n))
    for k in range(u + 1):  # upper form: ab[u - k, j] = AtA[j - k, j]
        ab[u - k, k:] = AtA.diagonal(k)
    try:
        return solveh_banded(ab, rhs, check_finite=False)
    except np.linalg.LinAlgError:  # not positive definite in floating point: the general solve says more
        return spsolve(AtA.tocsc(), rhs)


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
    A, b = attachment_system(drawn, camera, prior, weights)
    X = _solve_normal(A, b)
    X = X.reshape(M, F, 4).transpose(1, 0, 2)
    if not np.isfinite(X).all() or np.any(np.abs(X[..., 3]) < 1e-9):
        raise EstimationError("attachment points: the system is singular")
    pts = X[..., :3] / X[..., 3:4]
    return AttachmentPoints(pts, np.isnan(drawn[..., 0]))
