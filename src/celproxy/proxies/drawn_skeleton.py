"""Level 3 in the drawing's proportions (issue 16; docs/method.md, step 4, beyond the paper): bone
lengths fitted to the drawing, the markers solved in closed form on the drawn rays, and the feet
planted during contacts.

The paper's closed form (:func:`celproxy.proxies.skeleton.solve_skeleton_markers`) keeps the prior's
bone lengths and matches the drawing only through the modified pose x^m (the upper body's 2D limb
angles, orthographic): a character drawn with long arms or short legs, or legs that do not move like
the prior's, is not followed (12.8 px RMS on Watercolor-Man). Here, per sequence:

1. **Bone lengths** L from the drawing: each segment's length (a marker to the next marker below it
   on the rig: pelvis–spine, spine–neck, a shoulder–elbow, ...) in the level-1 points (the drawn
   markers back-projected at the prior's depths), the median over the frames where both ends are
   drawn; left and right share their mean unless they differ by more than
   ``SkeletonWeights.asymmetry`` (the drawing clearly is not symmetric). Held fixed over all frames;
   the rig's bones on each segment are scaled to it.
2. **Foot contacts** from the prior, at the clip's own rate: a foot marker is planted where the
   prior's is within ``contact_height`` of its lowest and moves slower than ``contact_speed``
   (:func:`foot_contacts`), kept where the drawing agrees: the foot's level-1 points stay within
   ``contact_drawn`` of one point over the contact (:func:`confirm_contacts`).
3. **The markers** (F, M, 3), from one linear least squares, re-linearised ``bone_iterations``
   times: each drawn marker on its drawn ray (two rows: its distance from the ray, metres) and at the
   level-1 depth along it; each undrawn marker at its level-1 point; the root-relative pose near the
   registered prior's (weak); each segment at its length L (Newton rows about the current solution);
   and each contact's foot at one planted point, an unknown of its own (the §6 proposal of the paper:
   linear constraints in the same closed-form solve). No PCA subspace: on Watercolor-Man P = 20 held
   the markers 11 px off their rays, the full space 1.8 px. Per frame the normal equations are 3 × 3
   blocks on the rig's tree plus a star to the root, eliminated leaves first (O(F · M)); the planted
   points couple the frames of a contact through a small sparse system (:func:`solve_markers_on_rays`).

Arrays in, arrays out; every row's residual is in metres (a marker's distance from its ray is its
reprojection error times depth / focal length).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import SKELETON_WEIGHTS, SkeletonWeights
from ..core.blocks import frame_blocks, map_blocks
from ..core.camera import Camera
from ..core.markers import FOOT_MARKERS, mirror_name
from ..core.rotations import inv3

__all__ = ["DrawnLengths", "drawing_bone_lengths", "foot_contacts", "confirm_contacts", "solve_markers_on_rays", "FOOT_MARKERS",
           "foot_slide"]


@dataclass(frozen=True)
class DrawnLengths:
    """lengths : {(a, c): L} metres, marker columns (the rig's segments between markers), held fixed;
    measured : {(a, c): L} before the left/right pairing; frames : {(a, c): frames measured};
    symmetric : the left segments ("a-c") that share their mean length with the right."""

    lengths: dict[tuple[int, int], float]
    measured: dict[tuple[int, int], float]
    frames: dict[tuple[int, int], int]
    symmetric: tuple[str, ...]


def drawing_bone_lengths(points: np.ndarray, drawn: np.ndarray, names: tuple[str, ...],
                         pairs: list[tuple[int, int]], fallback: dict[tuple[int, int], float],
                         weights: SkeletonWeights = SKELETON_WEIGHTS) -> DrawnLengths:
    """One length per segment for the sequence (module docstring, step 1).

    points : (F, M, 3) metres, the level-1 points (the drawn markers at the prior's depths)
    drawn : (F, M, 2) pixels, NaN where not drawn
    pairs : the segments (marker columns a, c): each marker and the next markers below it on the rig
    fallback : the prior's lengths, for a segment never drawn with both ends
    """
    vis = ~np.isnan(drawn[..., 0])
    measured, frames = {}, {}
    for a, c in pairs:
        both = vis[:, a] & vis[:, c]
        frames[(a, c)] = int(both.sum())
        measured[(a, c)] = (float(np.quantile(np.linalg.norm(points[both, a] - points[both, c], axis=-1),
                                              weights.length_quantile)) if both.any() else float(fallback[(a, c)]))
    lengths = dict(measured)
    symmetric = []
    key = {(names[a], names[c]): (a, c) for a, c in pairs}
    for (na, nc), ac in key.items():
        other = key.get((mirror_name(na), mirror_name(nc)))
        if other is None or other == ac or not na.startswith("l_") and not nc.startswith("l_"):
            continue
        if not frames[ac] or not frames[other]:
            continue
        la, lb = measured[ac], measured[other]
        if abs(la - lb) <= weights.asymmetry * 0.5 * (la + lb):
            lengths[ac] = lengths[other] = 0.5 * (la + lb)
            symmetric.append(f"{na}-{nc}")
    return DrawnLengths(lengths, measured, frames, tuple(symmetric))


def foot_contacts(clip: np.ndarray, clip_fps: float, times: np.ndarray, names: tuple[str, ...],
                  weights: SkeletonWeights = SKELETON_WEIGHTS) -> np.ndarray:
    """(F, M) int: for each drawn frame and foot marker, its contact (a label from 0, one per run of
    drawn frames planted at one point), −1 where not planted.

    Found in the prior clip at its own rate: clip (N, M, 3) metres (its own world, Y up), clip_fps,
    times (F,) the drawn frames' clip times (fractional clip frames). A clip frame is planted where
    the marker is within ``contact_height`` of its lowest over the matched stretch and moves slower
    than ``contact_speed`` (m/s); a drawn frame where its nearest clip frame is; two consecutive drawn
    frames share a contact when every clip frame between them is planted (at a low drawn frame rate
    the foot may have lifted between them)."""
    N, M = clip.shape[:2]
    times = np.asarray(times, float)
    F = len(times)
    out = np.full((F, M), -1, int)
    if N < 2 or F == 0:
        return out
    lo = int(np.clip(np.floor(times.min()), 0, N - 1))
    hi = int(np.clip(np.ceil(times.max()), 0, N - 1))
    near = np.clip(np.rint(times).astype(int), 0, N - 1)
    a = np.clip(np.floor(np.minimum(times[:-1], times[1:])).astype(int), 0, N - 1)
    b = np.clip(np.ceil(np.maximum(times[:-1], times[1:])).astype(int), 0, N - 1)
    for m in FOOT_MARKERS:
        if m not in names:
            continue
        j = names.index(m)
        y = clip[:, j, 1]
        speed = np.linalg.norm(np.gradient(clip[:, j], axis=0), axis=-1) * clip_fps
        planted = (y <= y[lo:hi + 1].min() + weights.contact_height) & (speed <= weights.contact_speed)
        flag = planted[near]
        unplanted = np.concatenate([[0], np.cumsum(~planted)])  # unplanted clip frames before each index
        held = unplanted[b + 1] - unplanted[a] == 0  # every clip frame from a to b planted
        joined = np.concatenate([[False], flag[:-1] & flag[1:] & held])
        start = flag & ~joined
        out[:, j] = np.where(flag, np.cumsum(start) - 1, -1)
    return out


def confirm_contacts(contacts: np.ndarray, points: np.ndarray,
                     weights: SkeletonWeights = SKELETON_WEIGHTS) -> tuple[np.ndarray, int]:
    """The prior's contacts that the drawing does not contradict: a contact is dropped where the foot's
    level-1 points (its drawn rays at the prior's depths) spread over its frames by more than
    ``contact_drawn`` metres from their mean (a prior that jumps, drawn walking: planting its feet
    would pull the skeleton off the drawing by tens of pixels, measured). contacts (F, M) labels,
    points (F, M, 3). Returns (the kept labels, how many contacts were dropped)."""
    out = contacts.copy()
    dropped = 0
    for j in range(contacts.shape[1]):
        for lab in np.unique(contacts[:, j][contacts[:, j] >= 0]):
            on = contacts[:, j] == lab
            P = points[on, j]
            if np.linalg.norm(P - P.mean(axis=0), axis=-1).max() > weights.contact_drawn:
                out[on, j] = -1
                dropped += 1
    return out, dropped


def foot_slide(X: np.ndarray, contacts: np.ndarray) -> dict[str, float]:
    """How far the planted feet move between consecutive frames of one contact (metres per frame):
    {"max", "mean", "pairs"}; X (F, M, 3), contacts (F, M) labels (:func:`foot_contacts`)."""
    both = (contacts[:-1] >= 0) & (contacts[:-1] == contacts[1:])
    if not both.any():
        return {"max": 0.0, "mean": 0.0, "pairs": 0}
    step = np.linalg.norm(np.diff(X, axis=0), axis=-1)[both]
    return {"max": float(step.max()), "mean": float(step.mean()), "pairs": int(both.sum())}


def solve_markers_on_rays(drawn: np.ndarray, camera: Camera, points: np.ndarray, prior: np.ndarray, root: int,
                          lengths: dict[tuple[int, int], float], contacts: np.ndarray,
                          weights: SkeletonWeights = SKELETON_WEIGHTS) -> np.ndarray:
    """The level-3 markers (F, M, 3) metres, camera's world (module docstring, step 3).

    drawn : (F, M, 2) pixels, NaN where not drawn; camera : F frames (or one)
    points : (F, M, 3) the level-1 points (finite: filled where not drawn)
    prior : (F, M, 3) the registered prior, camera's world (its root-relative pose is the pose prior)
    root : the pelvis column; lengths : {(a, c): L} metres, the rig's segments (a above c), a tree
    contacts : (F, M) int, the planted markers' contacts (:func:`foot_contacts`; −1: not planted)

    Per frame the unknowns are the M marker positions, and every row touches one marker, a marker and
    the root (the pose prior), or the two ends of a segment: the normal equations are 3 × 3 blocks on
    the rig's tree plus a star to the root, factored leaves first (:class:`_TreeFactor`). The planted
    feet: each contact (a run of frames) has one planted point q, an unknown of its own, with the row
    κ (X_j − q) in each of its frames (:func:`_add_planted_points`). Internally marker-major
    (M, F, ...): each marker's blocks contiguous over the frames.
    """
    F, M = points.shape[:2]
    w = weights
    cam = camera.frames(F)
    vis = ~np.isnan(drawn[..., 0])
    parent = {c: a for a, c in lengths}
    order = _post_order(M, root, parent)
    C = cam.centers()  # (F, 3)
    Kinv = np.linalg.inv(cam.K)
    P1 = np.ascontiguousarray(points.transpose(1, 0, 2))  # (M, F, 3)
    wp = w.pose ** 2
    others = np.array([j for j in range(M) if j != root], int)
    eye = np.eye(3)
    # the rows that do not change, per block of frames (their temporaries stay small): Hd0 (M, F, 3, 3),
    # g0 (M, F, 3)
    Hd0, g0 = np.empty((M, F, 3, 3)), np.empty((M, F, 3))
    for f in frame_blocks(F):
        pix = np.concatenate([np.where(vis[f, :, None], drawn[f], 0.0), np.ones(drawn[f].shape[:2] + (1,))], axis=-1)
        ray = pix @ np.swapaxes(Kinv[f], -1, -2) @ cam.R[f]  # (n, M, 3): (Rᵀ K⁻¹ x̃)ᵀ
        r = np.ascontiguousarray(ray.transpose(1, 0, 2))  # (M, n, 3)
        r /= np.linalg.norm(r, axis=-1, keepdims=True)
        v = vis[f].T[..., None]  # (M, n, 1)
        rr = r[..., :, None] * r[..., None, :]  # (M, n, 3, 3)
        # on the ray (I − r rᵀ)(X − C) = 0, along it r rᵀ (X − X¹) = 0, undrawn X = X¹
        Hd0[:, f] = np.where(v[..., None], (w.ray ** 2) * (eye - rr) + (w.depth ** 2) * rr, (w.depth ** 2) * eye)
        g0[:, f] = np.where(v, (w.ray ** 2) * (C[f] - r * (r * C[f]).sum(-1, keepdims=True))
                            + (w.depth ** 2) * r * (r * P1[:, f]).sum(-1, keepdims=True), (w.depth ** 2) * P1[:, f])
        # the pose prior: X_j − X_root = the prior's, for j ≠ root
        rho = (prior[f] - prior[f, root:root + 1]).transpose(1, 0, 2)
        Hd0[others, f] += wp * eye
        Hd0[root, f] += wp * len(others) * eye
        g0[others, f] += wp * rho[others]
        g0[root, f] -= wp * rho[others].sum(axis=0)
    runs = {}  # foot marker -> (F,) its contacts numbered from 0, −1 where not planted
    k2 = w.contact ** 2
    for j in range(M):
        on = contacts[:, j] >= 0
        if on.any():
            runs[j] = np.full(F, -1)
            runs[j][on] = np.unique(contacts[on, j], return_inverse=True)[1]
            Hd0[j, on] += k2 * eye
    seg_a = np.array([a for a, _ in lengths], int)
    seg_c = np.array([c for _, c in lengths], int)
    seg_L = (np.stack([np.broadcast_to(np.asarray(v, float), (F,)) for v in lengths.values()])
             if lengths else np.zeros((0, F)))  # (S, F)
    X = P1.copy()
    n_it = max(1, w.bone_iterations)
    feet = list(runs)
    planted = np.flatnonzero(np.any([runs[j] >= 0 for j in feet], axis=0)) if feet else np.zeros(0, int)
    for it in range(n_it):
        exact = bool(feet) and it in (0, n_it - 1)  # the planted points solved exactly
        if feet and not exact:  # in between each is its contact's mean of the current solution
            mean = {}
            for j, lab in runs.items():
                on = lab >= 0
                q = np.zeros((lab.max() + 1, 3))
                np.add.at(q, lab[on], X[j, on])
                mean[j] = q / np.bincount(lab[on])[:, None]
        Xn = np.empty_like(X)

        # the frames are independent: each block of frames built, factored and solved on its own, its
        # arrays in cache (the planted points couple them only through their own system)
        def block(f: slice):
            lo, n = f.start, f.stop - f.start
            Hd, g = Hd0[:, f].copy(), g0[:, f].copy()
            Hp = {}  # j -> (n, 3, 3): block (j, parent j) where the parent is not the root
            Hr = {j: np.broadcast_to(-wp * eye, (n, 3, 3)) for j in others}  # block (j, root)
            # Newton on b² (|Δ| − L)², Δ = X_a − X_c, about the current Δ₀ = |Δ₀| d̂: b² (d̂d̂ᵀ + κ P⊥),
            # κ = (|Δ₀| − L)/|Δ₀| where positive (P⊥ = I − d̂d̂ᵀ); without the curvature the rays may
            # stretch a bone sideways freely (measured: bones 10 cm too long on a painted drawing).
            D0 = X[seg_a, f] - X[seg_c, f]  # (S, n, 3)
            norm = np.maximum(np.linalg.norm(D0, axis=-1), 1e-9)
            d = D0 / norm[..., None]
            L = seg_L[:, f]
            kappa = np.maximum(0.0, (norm - L) / norm)
            Q = d[..., :, None] * (((w.bone ** 2) * (1.0 - kappa))[..., None, None] * d[..., None, :])  # (S, n, 3, 3)
            Q[..., [0, 1, 2], [0, 1, 2]] += ((w.bone ** 2) * kappa)[..., None]  # b² (d̂d̂ᵀ + κ (I − d̂d̂ᵀ))
            t = (w.bone ** 2) * L[..., None] * d
            for s, (a, c) in enumerate(zip(seg_a, seg_c)):
                Hd[a] += Q[s]
                Hd[c] += Q[s]
                g[a] += t[s]
                g[c] -= t[s]
                if a == root:
                    Hr[c] = Hr[c] - Q[s]
                else:
                    Hp[c] = -Q[s]
            if feet and not exact:
                for j, lab in runs.items():
                    on = lab[f] >= 0
                    g[j, on] += k2 * mean[j][lab[f][on]]
            fac = _TreeFactor(Hd, Hp, Hr, g, order, parent, root)
            Xn[:, f] = fac.solve()
            if exact:  # X's response to the planted points, at the planted frames of this block
                here = planted[(planted >= lo) & (planted < lo + n)]
                loads = {}
                for k, j in enumerate(feet):
                    Lj = np.zeros((len(here), 3, 3 * len(feet)))
                    Lj[runs[j][here] >= 0, :, 3 * k:3 * k + 3] = k2 * eye
                    loads[j] = Lj
                return fac.solve_at(loads, here - lo)
            return None
        Z = map_blocks(block, F)
        if exact:
            Z = {j: np.concatenate([z[j] for z in Z]) for j in range(M)}
            _add_planted_points(Xn, Z, planted, {j: runs[j][planted] for j in feet})
        X = Xn
    return np.ascontiguousarray(X.transpose(1, 0, 2))


def _add_planted_points(X: np.ndarray, Z: dict[int, np.ndarray], frames: np.ndarray, lab: dict[int, np.ndarray]) -> None:
    """The planted points solved exactly, and their loads added to X in place.

    For each contact run r of foot marker j the rows κ (X_j − q_r) hold its frames at one planted
    point q_r, an unknown of its own. X (M, F, 3) solves the system with κ² on each planted foot's
    diagonal and no load from q (X_g); Z {marker: (n, 3, K)}, at the planted frames ``frames`` (n,),
    is X's response to the planted points (K = 3 · feet columns, the feet in ``lab``'s order); lab
    {foot: (n,) its run at those frames, −1 where not planted}. Then X = X_g + Z q, and q is
    fixed by the planted points' own equations Σ_{i ∈ r} (X_j(i) − q_r) = 0: a small sparse
    system over the runs (runs of two feet couple through the frames they share). The frames are
    independent, so Z q is non-zero at the planted frames only."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import spsolve

    feet = list(lab)
    base = [0]
    for j in feet:
        base.append(base[-1] + int(lab[j].max()) + 1)
    rows, cols, vals = [], [], []
    b = np.zeros(3 * base[-1])
    ii, jj = (a.ravel() for a in np.meshgrid(np.arange(3), np.arange(3), indexing="ij"))
    for n, j in enumerate(feet):
        on = np.flatnonzero(lab[j] >= 0)
        r = base[n] + lab[j][on]  # (k,) this foot's run of each planted frame
        np.add.at(b, (3 * r[:, None] + np.arange(3)).ravel(), -X[j, frames[on]].ravel())
        for n2, j2 in enumerate(feet):
            both = lab[j2][on] >= 0
            r2 = base[n2] + lab[j2][on][both]
            blk = Z[j][on[both], :, 3 * n2:3 * n2 + 3]  # (k, 3, 3): X_j's response to q of foot j2's run
            if n2 == n:
                blk = blk - np.eye(3)
            rows.append((3 * r[both][:, None] + ii).ravel())
            cols.append((3 * r2[:, None] + jj).ravel())
            vals.append(blk.reshape(len(r2), 9).ravel())
    A = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(len(b), len(b))).tocsc()
    q = np.atleast_1d(spsolve(A, b)).reshape(-1, 3)
    qn = np.zeros((3 * len(feet), len(frames)))  # the planted points stacked as Z's columns, per planted frame
    for n, j in enumerate(feet):
        on = lab[j] >= 0
        qn[3 * n:3 * n + 3, on] = q[base[n] + lab[j][on]].T
    for j, Zj in Z.items():
        X[j, frames] += np.einsum("nak,kn->na", Zj, qn)


def _post_order(M: int, root: int, parent: dict[int, int]) -> list[int]:
    """The markers other than the root, every marker before its parent."""
    depth = {}
    for j in range(M):
        k, n = j, 0
        while k in parent and k != root:
            k, n = parent[k], n + 1
        depth[j] = n
    return sorted((j for j in range(M) if j != root), key=lambda j: -depth[j])


class _TreeFactor:
    """The per-frame block system of :func:`solve_markers_on_rays`, factored for several right-hand
    sides: Hd (M, F, 3, 3) the diagonal blocks; Hp {j: (F, 3, 3)} each marker's block with its parent
    (where the parent is not the root); Hr {j: (F, 3, 3)} with the root; g (M, F, 3) the first
    right-hand side, reduced on the way (:meth:`solve` gives its X). Eliminated in ``order`` (leaves
    first; each marker's block folds into its parent's and the root's, so there is no fill beyond
    those), then solved back from the root: exact, O(F · M) with numpy over the frames — written out
    because a dense or banded solve of the same system costs O(F · M³) (why no library call).
    Overwrites Hd and g."""

    def __init__(self, Hd: np.ndarray, Hp: dict, Hr: dict, g: np.ndarray, order: list[int], parent: dict[int, int],
                 root: int):
        self.order, self.parent, self.root = order, parent, root
        # per marker: S (its reduced block's inverse), A (its block with the parent, or None), B (its
        # reduced block with the root)
        self.S = {}
        self.A = {j: Hp.get(j) if parent.get(j, root) != root else None for j in order}
        self.B = {j: np.array(Hr[j], dtype=float) for j in order}
        T = lambda A: np.swapaxes(A, -1, -2)  # noqa: E731
        for j in order:
            Sj = inv3(Hd[j])
            self.S[j] = Sj
            B = self.B[j]
            A = self.A[j]
            if A is not None:  # one product for the three blocks it reduces: AᵀS [A | B | g_j]
                p = parent[j]
                R = (T(A) @ Sj) @ np.concatenate([A, B, g[j][..., None]], axis=-1)
                Hd[p] -= R[..., :3]
                self.B[p] -= R[..., 3:6]
                g[p] -= R[..., 6]
            R = (T(B) @ Sj) @ np.concatenate([B, g[j][..., None]], axis=-1)
            Hd[root] -= R[..., :3]
            g[root] -= R[..., 3]
        self.S_root = inv3(Hd[root])
        self.g = g

    def solve(self) -> np.ndarray:
        """X (M, F, 3) for the right-hand side g given to the factorisation."""
        root = self.root
        X = np.empty(self.g.shape)
        X[root] = _mv(self.S_root, self.g[root])
        for j in reversed(self.order):
            rhs = self.g[j] - _mv(self.B[j], X[root])
            if self.A[j] is not None:
                rhs -= _mv(self.A[j], X[self.parent[j]])
            X[j] = _mv(self.S[j], rhs)
        return X

    def solve_at(self, loads: dict[int, np.ndarray], frames: np.ndarray) -> dict[int, np.ndarray]:
        """X at the given frames only, {j: (n, 3, K)} for every marker, for loads at a few markers
        {j: (n, 3, K)} on those frames (zero elsewhere: carried down only where they are)."""
        sub = object.__new__(_TreeFactor)
        sub.order, sub.parent, sub.root = self.order, self.parent, self.root
        sub.S = {j: S[frames] for j, S in self.S.items()}
        sub.A = {j: None if A is None else A[frames] for j, A in self.A.items()}
        sub.B = {j: B[frames] for j, B in self.B.items()}
        sub.S_root = self.S_root[frames]
        return sub._solve(dict(loads))

    def _solve(self, g: dict) -> dict:
        """Down then back, for right-hand sides {j: (F, 3, K)} (markers absent have none)."""
        root, T = self.root, (lambda A: np.swapaxes(A, -1, -2))
        g = {j: np.array(v, dtype=float) for j, v in g.items()}
        for j in self.order:  # down: each marker's load folded into its parent's and the root's
            if j not in g:
                continue
            y = self.S[j] @ g[j]
            if self.A[j] is not None:
                p = self.parent[j]
                g[p] = g[p] - T(self.A[j]) @ y if p in g else -(T(self.A[j]) @ y)
            g[root] = g[root] - T(self.B[j]) @ y if root in g else -(T(self.B[j]) @ y)
        X = {root: self.S_root @ g[root]}
        for j in reversed(self.order):  # back from the root
            rhs = g[j] - self.B[j] @ X[root] if j in g else -(self.B[j] @ X[root])
            if self.A[j] is not None:
                rhs = rhs - self.A[j] @ X[self.parent[j]]
            X[j] = self.S[j] @ rhs
        return X


def _mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A (..., 3, 3) times x (..., 3)."""
    return (A @ x[..., None])[..., 0]
