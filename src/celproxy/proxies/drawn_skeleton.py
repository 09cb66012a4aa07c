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

from ..config import FRAME_BLOCK, SKELETON_WEIGHTS, SkeletonWeights
from ..core.camera import Camera
from ..core.markers import mirror_name

__all__ = ["DrawnLengths", "drawing_bone_lengths", "foot_contacts", "confirm_contacts", "solve_markers_on_rays", "FOOT_MARKERS",
           "foot_slide"]

#: the markers planted during contacts (the ones a rig has)
FOOT_MARKERS: tuple[str, ...] = ("l_ankle", "r_ankle", "l_toe", "r_toe")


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
    the rig's tree plus a star to the root. Eliminated leaves first (each marker's block into its
    parent's and the root's: no fill beyond those), then solved back from the root: exact, and
    O(F · M) with numpy over the frames — written out because a dense or banded solve of the same
    system costs O(F · M³) (why no library call). The planted feet: each contact (a run of frames) has
    one planted point q, an unknown of its own, with the row κ (X_j − q) in each of its frames
    (:func:`_solve_with_planted_points`).
    """
    F, M = points.shape[:2]
    w = weights
    cam = camera.frames(F)
    vis = ~np.isnan(drawn[..., 0])
    parent = {c: a for a, c in lengths}
    order = _post_order(M, root, parent)
    C = cam.centers()
    pix = np.concatenate([np.where(vis[..., None], drawn, 0.0), np.ones((F, M, 1))], axis=-1)
    ray = np.einsum("fba,fmb->fma", cam.R, np.einsum("fab,fmb->fma", np.linalg.inv(cam.K), pix))  # Rᵀ K⁻¹ x̃
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    rr = ray[..., :, None] * ray[..., None, :]  # (F, M, 3, 3)
    eye = np.eye(3)
    v = vis[..., None, None].astype(float)
    # the rows that stay: on the ray (I − r rᵀ)(X − C) = 0, along it r rᵀ (X − X¹) = 0, undrawn X = X¹
    Hd0 = v * ((w.ray ** 2) * (eye - rr) + (w.depth ** 2) * rr) + (1.0 - v) * (w.depth ** 2) * eye
    g0 = (v[..., 0] * ((w.ray ** 2) * np.einsum("fmab,fb->fma", eye - rr, C) + (w.depth ** 2) * np.einsum("fmab,fmb->fma", rr, points))
          + (1.0 - v[..., 0]) * (w.depth ** 2) * points)
    # the pose prior: X_j − X_root = the prior's, for j ≠ root
    rho = prior - prior[:, root:root + 1]
    wp = w.pose ** 2
    others = np.array([j for j in range(M) if j != root], int)
    Hd0[:, others] += wp * eye
    Hd0[:, root] += wp * len(others) * eye
    g0[:, others] += wp * rho[:, others]
    g0[:, root] -= wp * rho[:, others].sum(axis=1)
    runs = {}  # foot marker -> (F,) its contacts numbered from 0, −1 where not planted
    for j in range(M):
        on = contacts[:, j] >= 0
        if on.any():
            runs[j] = np.full(F, -1)
            runs[j][on] = np.unique(contacts[on, j], return_inverse=True)[1]
    seg_a = np.array([a for a, _ in lengths], int)
    seg_c = np.array([c for _, c in lengths], int)
    seg_L = np.stack([np.broadcast_to(np.asarray(v, float), (F,)) for v in lengths.values()], axis=1) if lengths else np.zeros((F, 0))
    onehot = np.eye(M)
    ends = onehot[seg_a] + onehot[seg_c]  # (S, M)
    signs = onehot[seg_a] - onehot[seg_c]
    at_root = seg_a == root
    X = points.copy()
    n_it = max(1, w.bone_iterations)
    planted = None
    for it in range(n_it):
        Hd, g = Hd0.copy(), g0.copy()
        Hp = np.zeros((F, M, 3, 3))  # block (j, parent j)
        Hr = np.zeros((F, M, 3, 3))  # block (j, root)
        Hr[:, others] = -wp * eye
        # Newton on b² (|Δ| − L)², Δ = X_a − X_c, about the current Δ₀ = |Δ₀| d̂: b² (d̂d̂ᵀ + κ P⊥),
        # κ = (|Δ₀| − L)/|Δ₀| where positive (P⊥ = I − d̂d̂ᵀ); without the curvature the rays may
        # stretch a bone sideways freely (measured: bones 10 cm too long on a painted drawing).
        # All segments at once (S of them), scattered onto the markers by one-hot matrices.
        D0 = X[:, seg_a] - X[:, seg_c]  # (F, S, 3)
        norm = np.maximum(np.linalg.norm(D0, axis=-1), 1e-9)
        d = D0 / norm[..., None]
        dd = d[..., :, None] * d[..., None, :]
        kappa = np.maximum(0.0, (norm - seg_L) / norm)[..., None, None]
        Q = (w.bone ** 2) * (dd + kappa * (eye - dd))  # (F, S, 3, 3)
        t = (w.bone ** 2) * seg_L[..., None] * d
        Hd += np.einsum("sm,fsab->fmab", ends, Q)
        g += np.einsum("sm,fsa->fma", signs, t)
        Hr[:, seg_c[at_root]] -= Q[:, at_root]
        Hp[:, seg_c[~at_root]] -= Q[:, ~at_root]
        k2 = w.contact ** 2
        if it in (0, n_it - 1):  # the planted points solved exactly
            X, planted = _solve_with_planted_points(Hd, Hp, Hr, g, order, parent, root, runs, k2)
        else:  # in between each is its contact's mean of the current solution (one right-hand side)
            for j, lab in runs.items():
                on = lab >= 0
                q = np.zeros((lab.max() + 1, 3))
                np.add.at(q, lab[on], X[on, j])
                q /= np.bincount(lab[on])[:, None]
                Hd[on, j] += k2 * eye
                g[on, j] += k2 * q[lab[on]]
            X = _solve_tree(Hd, Hp, Hr, g, order, parent, root)
    return X


def _solve_with_planted_points(Hd, Hp, Hr, g, order, parent, root, runs: dict[int, np.ndarray],
                               k2: float) -> tuple[np.ndarray, dict[int, np.ndarray] | None]:
    """The per-frame system plus, for each contact run r of foot marker j, the rows κ (X_j − q_r) with
    q_r an unknown of its own (the planted point), solved exactly: the tree elimination with three
    more right-hand sides per foot gives each frame's X as X_g + Σ_j X_j q (frames stay independent),
    then the planted points' own equations Σ_{i ∈ r} (X_j(i) − q_r) = 0, a small sparse system over
    the runs (runs of the two feet couple through the frames they share). Returns (X (F, M, 3), the
    planted points {foot marker: (runs, 3)}, None without contacts)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import spsolve

    feet = [j for j, lab in runs.items() if (lab >= 0).any()]
    if not feet:
        return _solve_tree(Hd, Hp, Hr, g, order, parent, root), None
    F, M = g.shape[:2]
    Hd = Hd.copy()
    G = np.zeros((F, M, 3, 1 + 3 * len(feet)))
    G[..., 0] = g
    for n, j in enumerate(feet):
        on = runs[j] >= 0
        Hd[on, j] += k2 * np.eye(3)
        G[on, j, :, 1 + 3 * n:4 + 3 * n] = k2 * np.eye(3)
    # X's response to the planted points, needed at the feet only; X itself is solved again below with
    # the planted points' loads (one right-hand side): the wide columns stay on the legs
    wide = set()
    for j in feet:  # the feet and the markers above them
        while j in parent and j not in wide:
            wide.add(j)
            j = parent[j]
        wide.add(j)
    Z = _solve_tree(Hd, Hp, Hr, G, order, parent, root, wide=wide)  # (F, M, 3, 1 + 3 · feet)
    base = [0]
    for j in feet:
        base.append(base[-1] + int(runs[j].max()) + 1)
    rows, cols, vals = [], [], []
    b = np.zeros(3 * base[-1])
    ii, jj = (a.ravel() for a in np.meshgrid(np.arange(3), np.arange(3), indexing="ij"))
    for n, j in enumerate(feet):
        lab = runs[j]
        on = np.flatnonzero(lab >= 0)
        r = base[n] + lab[on]  # (k,) this foot's run of each planted frame
        np.add.at(b, (3 * r[:, None] + np.arange(3)).ravel(), -Z[on, j, :, 0].ravel())
        for n2, j2 in enumerate(feet):
            both = runs[j2][on] >= 0
            r2 = base[n2] + runs[j2][on][both]
            blk = Z[on[both], j, :, 1 + 3 * n2:4 + 3 * n2]  # (k, 3, 3): X_j's response to q of foot j2's run
            if n2 == n:
                blk = blk - np.eye(3)
            rows.append((3 * r[both][:, None] + ii).ravel())
            cols.append((3 * r2[:, None] + jj).ravel())
            vals.append(blk.reshape(len(r2), 9).ravel())
    A = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(len(b), len(b))).tocsc()
    q = np.atleast_1d(spsolve(A, b)).reshape(-1, 3)
    loads = g.copy()
    for n, j in enumerate(feet):
        lab = runs[j]
        on = lab >= 0
        loads[on, j] += k2 * q[base[n] + lab[on]]
    X = _solve_tree(Hd, Hp, Hr, loads, order, parent, root)
    return X, {j: q[base[n]:base[n + 1]] for n, j in enumerate(feet)}


def _post_order(M: int, root: int, parent: dict[int, int]) -> list[int]:
    """The markers other than the root, every marker before its parent."""
    depth = {}
    for j in range(M):
        k, n = j, 0
        while k in parent and k != root:
            k, n = parent[k], n + 1
        depth[j] = n
    return sorted((j for j in range(M) if j != root), key=lambda j: -depth[j])


def _inv3(A: np.ndarray) -> np.ndarray:
    """Inverses of 3 × 3 matrices A (..., 3, 3) by the adjugate over the determinant, elementwise over
    the stack (numpy's batched ``inv`` calls LAPACK once per matrix: ×50 slower for 3 × 3 blocks)."""
    a, b, c = A[..., 0, 0], A[..., 0, 1], A[..., 0, 2]
    d, e, f = A[..., 1, 0], A[..., 1, 1], A[..., 1, 2]
    g, h, i = A[..., 2, 0], A[..., 2, 1], A[..., 2, 2]
    co = np.stack([e * i - f * h, c * h - b * i, b * f - c * e,
                   f * g - d * i, a * i - c * g, c * d - a * f,
                   d * h - e * g, b * g - a * h, a * e - b * d], axis=-1).reshape(A.shape)
    det = a * co[..., 0, 0] + b * co[..., 1, 0] + c * co[..., 2, 0]
    return co / det[..., None, None]


def _solve_tree(Hd, Hp, Hr, g, order, parent, root, wide: set[int] | None = None) -> np.ndarray:
    """:func:`_solve_frames` in blocks of FRAME_BLOCK frames (the frames are independent; a block's
    arrays stay in cache)."""
    F = g.shape[0]
    if F <= FRAME_BLOCK:
        return _solve_frames(Hd, Hp, Hr, g, order, parent, root, wide)
    return np.concatenate([_solve_frames(Hd[lo:lo + FRAME_BLOCK], Hp[lo:lo + FRAME_BLOCK], Hr[lo:lo + FRAME_BLOCK],
                                         g[lo:lo + FRAME_BLOCK], order, parent, root, wide)
                           for lo in range(0, F, FRAME_BLOCK)])


def _solve_frames(Hd, Hp, Hr, g, order, parent, root, wide: set[int] | None = None) -> np.ndarray:
    """Solve the per-frame block system (module docstring of :func:`solve_markers_on_rays`): Hd (F, M,
    3, 3) the diagonal blocks, Hp (F, M, 3, 3) each marker's block with its parent, Hr with the root,
    g (F, M, 3) or (F, M, 3, K) for K right-hand sides; eliminated in ``order`` (leaves first).
    Returns X shaped as g. With K > 1 only the first right-hand side is solved for every marker when
    ``wide`` is given: the others (loads at some markers only) are carried only where they are non-zero
    on the way down, and solved back only for the markers in ``wide`` (and the root); elsewhere their
    columns are left zero."""
    single = g.ndim == 3
    Hd, Hr, g = Hd.copy(), Hr.copy(), (g[..., None] if single else g).copy()
    F, M = g.shape[:2]
    T = lambda A: np.swapaxes(A, -1, -2)  # noqa: E731
    live = np.ones(M, bool) if wide is None else np.abs(g[..., 1:]).reshape(F, M, -1).max(axis=(0, 2)) > 0
    S = {}
    for j in order:
        Sj = _inv3(Hd[:, j])
        S[j] = Sj
        p = parent.get(j)
        B = Hr[:, j]
        cols = slice(None) if live[j] else slice(0, 1)
        if p is not None and p != root:
            A = Hp[:, j]
            AS = T(A) @ Sj
            Hd[:, p] -= AS @ A
            Hr[:, p] -= AS @ B
            g[:, p, :, cols] -= AS @ g[:, j, :, cols]
            live[p] |= live[j]
        BS = T(B) @ Sj
        Hd[:, root] -= BS @ B
        g[:, root, :, cols] -= BS @ g[:, j, :, cols]
        live[root] |= live[j]
    X = np.zeros(g.shape)
    X[:, root] = _inv3(Hd[:, root]) @ g[:, root]
    for j in reversed(order):
        cols = slice(None) if wide is None or j in wide else slice(0, 1)
        p = parent.get(j)
        rhs = g[:, j, :, cols] - Hr[:, j] @ X[:, root, :, cols]
        if p is not None and p != root:
            rhs = rhs - Hp[:, j] @ X[:, p, :, cols]
        X[:, j, :, cols] = S[j] @ rhs
    return X[..., 0] if single else X
