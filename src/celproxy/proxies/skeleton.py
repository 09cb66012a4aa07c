"""Level 3: the skeleton (paper §3.4.3; METHOD.md step 4c).

Per frame i the unknowns are the 3D markers X_i (3N), taken relative to the prior's pelvis (the root
moves as in the prior). The rows, weighted by :class:`celproxy.config.SkeletonWeights`:

- input match against the *modified* pose x^m (pose descriptor, §3.2): R₂ₓ₃ X_ij = x^m_ij;
- motion prior: X_ij = X̃_ij;
- fixed bone lengths, linearised about the prior: 2 d̃ᵀ(X₁ − X₂) = L² + d̃ᵀd̃ with d̃ = X̃₁ − X̃₂ and L
  the prior skeleton's length between the two markers;

stacked, and solved in closed form in a PCA subspace of an activity-specific motion set:
X_i = µ + V b_i, (W A V) b_i = W b − W A µ.

The solved markers then become joint rotations on the prior's own hierarchy (so bone lengths are
exactly the prior's), from the pelvis outwards: each marker joint is turned so that the directions to
its next markers match the solved ones (the least rotation for one, Kabsch's for several); the twist
about a bone, which markers cannot give, stays the prior's, and so do joints that carry no marker.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..config import SKELETON_WEIGHTS, SkeletonWeights
from ..core.blocks import frame_blocks, map_blocks
from ..core.camera import view_rotation
from ..core.markers import LIMBS, ResolvedProfile
from ..core.motion import Motion, forward_kinematics
from ..core.rotations import nearest_rotation, rotation_y
from ..core.sampling import frame_weights, sample_frames
from ..core.skeleton import Skeleton
from ..errors import EstimationError

__all__ = ["Subspace", "pca_subspace", "bone_lengths", "solve_skeleton_markers", "sample_motion",
           "markers_to_motion", "SkeletonResult", "place", "marker_segments", "fit_branch_offsets"]


@dataclass(frozen=True, eq=False)
class Subspace:
    """mean : (3N,), basis : (3N, P) orthonormal columns, explained : fraction of variance kept."""

    mean: np.ndarray
    basis: np.ndarray
    explained: float
    note: str | None = None


def _relative(markers: np.ndarray, root: int) -> np.ndarray:
    return (markers - markers[:, root:root + 1]).reshape(markers.shape[0], -1)


def pca_subspace(sets: list[np.ndarray], root: int, dims: int | None) -> Subspace:
    """PCA of root-relative poses of an activity-specific motion set.

    sets : list of (N_k, M, 3) marker arrays (metres); root : the pelvis column; dims : P or None (all).
    If the set supports fewer than P dimensions, says so in ``note`` and uses what it supports.
    """
    data = np.concatenate([_relative(s, root) for s in sets], axis=0)
    mean = data.mean(axis=0)
    D = data.shape[1]
    if dims is None:
        return Subspace(mean, np.eye(D), 1.0)
    _, sv, vt = np.linalg.svd(data - mean, full_matrices=False)
    rank = int(np.sum(sv > sv[0] * 1e-9)) if sv.size else 0
    note = None
    P = dims
    if rank < dims:
        note = f"the PCA set ({data.shape[0]} poses) supports only {rank} dimensions; using {rank} instead of {dims}"
        P = rank
    if P < 1:
        raise EstimationError("the PCA set has no variation")
    var = sv ** 2
    return Subspace(mean, vt[:P].T, float(var[:P].sum() / max(var.sum(), 1e-300)), note)


def bone_lengths(markers: np.ndarray, names: tuple[str, ...]) -> dict[tuple[int, int], float]:
    """The prior's length L of each limb (marker pair), metres: the mean over its clip."""
    idx = {n: i for i, n in enumerate(names)}
    out = {}
    for limb in LIMBS:
        if limb.start in idx and limb.end in idx:
            a, b = idx[limb.start], idx[limb.end]
            out[(a, b)] = float(np.linalg.norm(markers[:, a] - markers[:, b], axis=-1).mean())
    return out


def solve_skeleton_markers(
    xm: np.ndarray,
    prior: np.ndarray,
    view: tuple[float, float],
    names: tuple[str, ...],
    lengths: dict[tuple[int, int], float],
    subspace: Subspace,
    weights: SkeletonWeights = SKELETON_WEIGHTS,
) -> np.ndarray:
    """The level-3 markers, in closed form.

    Parameters
    ----------
    xm : (F, M, 2) float, metres: the modified pose x^m (orthographic image plane of ``view``)
    prior : (F, M, 3) float, metres: the time-aligned prior X̃ (its own world)
    view : (azimuth, elevation) degrees, the orthographic view R₂ₓ₃
    names : (M,) marker names (must include the pelvis)
    lengths : {(a, b): L} limb lengths, metres
    subspace : the PCA subspace of root-relative poses (3M dimensions)

    Returns
    -------
    (F, M, 3) float, metres.
    """
    F, M = prior.shape[:2]
    root = names.index("pelvis")
    R2 = view_rotation(*view)[:2]
    pel = prior[:, root]  # (F, 3)
    rel_prior = prior - pel[:, None]
    pairs = list(lengths)
    V, mu = subspace.basis, subspace.mean  # (3M, P), (3M,)
    P_dims = V.shape[1]
    # The rows (paper §3.4.3): input u·R₂ X_j = u·(x^m_j − R₂ p), prior w·X = w·X̃, and per bone the
    # linearised length s·2dᵀ(X_a − X_c) = s(L² + dᵀd). The normal equations of the subspace coefficients
    # are assembled term by term (the input and prior rows are the same every frame), never as the
    # stacked (F, rows, 3M) matrix: the same equations, in memory linear in the frames and small.
    u, w = weights.input, weights.prior
    Vm = V.reshape(M, 3, P_dims)
    RV = np.einsum("ij,mjp->mip", R2, Vm).reshape(2 * M, P_dims)  # A_in V / u: (2M, P)
    const = (u ** 2) * RV.T @ RV + (w ** 2) * V.T @ V  # (P, P)
    mu_in = np.einsum("ij,mj->mi", R2, mu.reshape(M, 3)).reshape(-1)  # A_in μ / u
    s_ = {ac: weights.bone / (2 * max(L, 1e-6)) for ac, L in lengths.items()}
    dV = {(a, c): Vm[a] - Vm[c] for a, c in pairs}
    dmu = {(a, c): mu[3 * a:3 * a + 3] - mu[3 * c:3 * c + 3] for a, c in pairs}
    X = np.empty((F, M, 3))
    for sl in frame_blocks(F):  # the frames are independent: blocks that stay in cache
        n = sl.stop - sl.start
        b_in = (xm[sl] - (pel[sl] @ R2.T)[:, None]).reshape(n, -1)  # (n, 2M), without u
        rhs = (u ** 2) * (b_in - mu_in) @ RV + (w ** 2) * (rel_prior[sl].reshape(n, -1) - mu) @ V  # (n, P)
        lhs = np.broadcast_to(const, (n, P_dims, P_dims)).copy()
        if pairs:
            rows, targets = [], []
            for a, c in pairs:
                L, k = lengths[(a, c)], s_[(a, c)]
                d = prior[sl, a] - prior[sl, c]  # (n, 3)
                rows.append(2 * k * d @ dV[(a, c)])  # (n, P): this bone's row of A V
                targets.append(k * (L ** 2 + (d * d).sum(-1)) - 2 * k * (d * dmu[(a, c)]).sum(-1))
            B, T = np.stack(rows, axis=1), np.stack(targets, axis=1)  # (n, bones, P), (n, bones)
            lhs += np.swapaxes(B, 1, 2) @ B
            rhs += np.einsum("fbp,fb->fp", B, T)
        coef = np.linalg.solve(lhs, rhs[..., None])[..., 0]
        X[sl] = (mu + coef @ V.T).reshape(n, M, 3) + pel[sl, None]
    return X


def sample_motion(motion: Motion, times: np.ndarray, fps: float) -> Motion:
    """The motion at fractional frames (root linear, rotations by normalised quaternion blending), in
    blocks of drawn frames (celproxy.core.blocks; the quaternion temporaries stay small: fresh memory is what
    costs at 20,000 frames, measured)."""
    lo, hi, w = frame_weights(times, motion.n_frames)
    root = sample_frames(motion.root_translation, times)
    J = motion.skeleton.n_joints
    q = Rotation.from_matrix(motion.rotations.reshape(-1, 3, 3)).as_quat().reshape(-1, J, 4)  # each source frame once
    rot = np.empty((len(lo), J, 3, 3))
    for f in frame_blocks(len(lo)):
        q0, q1, wf = q[lo[f]], q[hi[f]], w[f, None, None]
        q1[np.einsum("fjk,fjk->fj", q0, q1) < 0] *= -1.0  # the shorter way round (q1 is a copy)
        qf = (1 - wf) * q0 + wf * q1
        qf /= np.linalg.norm(qf, axis=-1, keepdims=True)
        rot[f] = Rotation.from_quat(qf.reshape(-1, 4)).as_matrix().reshape(-1, J, 3, 3)
    jt = None
    if motion.joint_translations is not None:
        jt = sample_frames(motion.joint_translations, times)
    return Motion(fps, motion.skeleton, root, rot, jt)


def _next_markers(parents: np.ndarray, marker_joints: dict[int, int]) -> dict[int, list[int]]:
    """For each marker joint, the marker joints below it with no other marker joint between."""
    out: dict[int, list[int]] = {j: [] for j in marker_joints}
    for j in marker_joints:
        p = int(parents[j])
        while p >= 0 and p not in marker_joints:
            p = int(parents[p])
        if p >= 0:
            out[p].append(j)
    return out


def marker_segments(skeleton, profile: ResolvedProfile, names: tuple[str, ...]) -> list[tuple[int, int]]:
    """The rig's segments between markers, (a, c) columns of ``names``: each marker's joint and the
    next marker joints below it (no other marker joint between)."""
    joint_of = {profile.joint_of(m): k for k, m in enumerate(names) if m in profile.markers}
    return [(joint_of[j], joint_of[c]) for j, kids in _next_markers(skeleton.parents, joint_of).items() for c in kids]


def _align(v: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations taking the directions v (F, K, 3) onto u (F, K, 3): least rotation when
    K = 1, else the Kabsch rotation of the unit directions."""
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    F, K = v.shape[:2]
    if K == 1:
        a, b = v[:, 0], u[:, 0]
        axis = np.cross(a, b)
        s = np.linalg.norm(axis, axis=-1)
        c = (a * b).sum(-1)
        ang = np.arctan2(s, c)
        axis = np.where(s[:, None] > 1e-12, axis / np.maximum(s, 1e-12)[:, None], 0.0)
        return Rotation.from_rotvec(axis * ang[:, None]).as_matrix()
    H = np.swapaxes(v, -1, -2) @ u  # Σ_k v_k u_kᵀ
    return nearest_rotation(np.swapaxes(H, -1, -2))  # Kabsch: V diag(1, 1, ±1) Uᵀ for H = U S Vᵀ


def markers_to_motion(base: Motion, profile: ResolvedProfile, names: tuple[str, ...], markers: np.ndarray,
                      rounds: int = SKELETON_WEIGHTS.branch_aim_rounds) -> Motion:
    """Joint rotations on the prior's hierarchy that carry its joints onto the solved markers.

    Parameters
    ----------
    base : the prior at the drawn frames (:func:`sample_motion`): it gives the root's path, the twist
        about each bone and every joint without a marker (but one: below)
    profile : which joint carries each marker; names : (M,) the columns of ``markers``
    markers : (F, M, 3) float, metres, in the prior's world

    Each marker joint, root outwards, turns so the directions to its next marker joints match (least
    rotation for one, Kabsch for several); below a branching one (a pelvis with its hips and spine, a
    chest with its shoulders and neck), the first joint on each child's own path (a hip joint, a
    clavicle) also turns, to aim that child at its marker, alternating ``rounds`` times with the
    branching joint's turn (after the first, a fit to positions: :func:`_turn_to_reach`). Each frame's
    rotations are its own: computed in blocks of frames (celproxy.core.blocks).
    """
    F, J = base.rotations.shape[:2]
    rot, pos = base.rotations.copy(), np.empty((F, J, 3))
    map_blocks(lambda f: _markers_to_motion(base.slice(f.start, f.stop), profile, names, markers[f], rot[f], pos[f],
                                            rounds), F)
    # the pass computed the joints' world positions on the way: kept as the motion's (the same sums; a
    # second pass would cost as much again)
    return Motion(base.fps, base.skeleton, base.root_translation, rot, base.joint_translations).with_positions(pos)


def _branch_bones(parents: np.ndarray, joint_of: dict[int, int]) -> list[tuple[int, int, int]]:
    """(j, c, u) for each branching marker joint j (two or more marker joints next below it), each of
    those c, and the first joint u on the path from j down to c that is on c's path alone (c itself
    where the paths part at j's child)."""
    out = []
    for j, kids in _next_markers(parents, joint_of).items():
        if len(kids) < 2:
            continue
        paths = {}
        for c in kids:
            path, q = [], c
            while q != j:
                path.append(q)
                q = int(parents[q])
            paths[c] = path[::-1]  # from below j down to c
        for c, path in paths.items():
            others = {q for o in kids if o != c for q in paths[o]}
            u = next((q for q in path if q not in others), None)
            if u is not None:
                out.append((j, c, u))
    return out


def _turn_to_reach(v: np.ndarray, u: np.ndarray, aimed: list[tuple[int, np.ndarray, np.ndarray]]) -> np.ndarray:
    """(F, 3, 3) the world-frame turn at a branching joint j, least squares on positions about j.

    v, u : (F, K, 3) its children's joints and markers, relative to j. aimed : for each child k whose
    first own joint a is aimed, (k, a − j (F, 3), the chain's length from a to the child (F,)): a is
    carried instead to the point on the line from it to the marker that lies that length short of the
    marker, from where the aimed chain reaches it.
    """
    pts, tgt = v.copy(), u.copy()
    for k, d, reach in aimed:
        line = u[:, k] - d
        pts[:, k] = d
        tgt[:, k] = u[:, k] - reach[:, None] * line / np.maximum(np.linalg.norm(line, axis=-1, keepdims=True), 1e-12)
    return nearest_rotation(np.swapaxes(pts, -1, -2) @ tgt).swapaxes(-1, -2)


def fit_branch_offsets(base: Motion, profile: ResolvedProfile, names: tuple[str, ...], markers: np.ndarray,
                       weights: SkeletonWeights = SKELETON_WEIGHTS) -> Motion:
    """``base`` with the rest offsets below each branching marker joint fitted to the solved markers.

    A marker joint with two or more marker joints next below it (a pelvis with its hips and spine, a
    chest with its shoulders and neck) turns them together: their placement relative to each other is
    the rig's (its hip width, its clavicles' angle), which the drawing need not share, and the joint
    angles cannot make up for it (measured: a 100-joint rig on a drawn CMU walk, every chain below
    the pelvis and chest 6-14 cm off the solved markers). For each such child c of a branching joint
    j, the first bone on the path from j down to c that is c's alone (u) gets the offset that carries
    the chain onto the solved c, on average: o_u = mean_i O_p(i)ᵀ (X_c − X_j − (P_p − P_j) − (P_c −
    P_u)), with P, O the joints' world positions and orientations under the joint angles (p the
    parent of u; the chain below u does not depend on o_u), over at most ``weights.branch_frames``
    frames evenly spread; the joint angles are solved again between ``weights.branch_rounds``. Fixed
    over the frames, so every bone keeps one length.

    markers : (F, M, 3) metres, the prior's world, in ``names`` columns (as :func:`markers_to_motion`).
    """
    skel = base.skeleton
    joint_of = {profile.joint_of(m): k for k, m in enumerate(names) if m in profile.markers}
    todo = _branch_bones(skel.parents, joint_of)
    if not todo:
        return base
    F = base.n_frames
    idx = np.unique(np.linspace(0, F - 1, min(F, weights.branch_frames)).round().astype(int))
    X = markers[idx]
    jt = None if base.joint_translations is None else base.joint_translations.copy()
    offsets = skel.offsets.copy()
    for _ in range(max(1, weights.branch_rounds)):
        sub = Motion(base.fps, Skeleton(skel.names, skel.parents, offsets.copy(), skel.end_sites), base.root_translation[idx],
                     base.rotations[idx], None if jt is None else jt[idx])
        m = markers_to_motion(sub, profile, names, X, weights.branch_aim_rounds)
        pos, ori = forward_kinematics(m.skeleton, m.root_translation, m.rotations, m.joint_translations)
        for j, c, u in todo:
            p = int(skel.parents[u])
            gap = X[:, joint_of[c]] - X[:, joint_of[j]] - (pos[:, p] - pos[:, j]) - (pos[:, c] - pos[:, u])
            offsets[u] = (np.swapaxes(ori[:, p], -1, -2) @ gap[..., None])[..., 0].mean(axis=0)
            if jt is not None:
                jt[:, u] = offsets[u]
    return Motion(base.fps, Skeleton(skel.names, skel.parents, offsets, skel.end_sites), base.root_translation,
                  base.rotations, jt)


#: metres: the alternation of turn and aims ends when no child moved more than this in a round
AIMED = 1e-4


def _markers_to_motion(base: Motion, profile: ResolvedProfile, names: tuple[str, ...], markers: np.ndarray,
                       rot: np.ndarray, pos: np.ndarray, rounds: int = 1) -> None:
    """:func:`markers_to_motion` of one block of frames, written into rot (F, J, 3, 3) (holding the
    base's rotations on entry), and the joints' world positions pos (F, J, 3) under them."""
    skel = base.skeleton
    F, J = base.rotations.shape[:2]
    joint_of = {profile.joint_of(m): k for k, m in enumerate(names) if m in profile.markers}
    nxt = _next_markers(skel.parents, joint_of)
    jt = base.joint_translations

    def offset(j: int) -> np.ndarray:  # (F, 3, 1) joint j's local offset from its parent
        return np.broadcast_to((skel.offsets[j] if jt is None else jt[:, j])[..., None], (F, 3, 1))

    def chain(j: int, c: int, O: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(F, 3) joint c minus joint j, and (F, 3, 3) the world orientation of c's parent, j oriented O
        (F, 3, 3); the joints between keep their rotations."""
        path = [c]
        while skel.parents[path[-1]] != j:
            path.append(int(skel.parents[path[-1]]))
        v, G = np.zeros((F, 3, 1)), O
        for k in reversed(path):
            v = v + G @ offset(k)
            if k != c:
                G = G @ rot[:, k]
        return v[..., 0], G

    def below(j: int, c: int, O: np.ndarray) -> np.ndarray:
        return chain(j, c, O)[0]

    # below a branching marker joint b, the first joint u on each child c's path that is c's alone (a
    # clavicle, a hip joint) is turned to aim the chain at c where the markers put it from b (u ≠ c):
    # the turn at b (Kabsch over its children) is a compromise between them, and the rig's clavicle
    # turns are the prior's, not the drawing's (measured on the prior x truth matrix: the skeleton's
    # shoulders up to 18 cm from the solved ones, its left wrist up to 20 cm from level 1's; aimed,
    # within 2-7 cm). Relative to b, as the Kabsch is: the root's path is fitted afterwards.
    aim = {u: (j, c) for j, c, u in _branch_bones(skel.parents, joint_of) if u != c}
    # One pass root outwards (forward kinematics with each marker joint turned as it is reached): a
    # joint's parents are final when it is, so its turn sees the same chain as a fresh forward
    # kinematics would (a pass per joint instead would cost J passes).
    eye = np.broadcast_to(np.eye(3), (F, 3, 3))
    ori = np.empty((F, J, 3, 3))  # the joints' world orientations
    for j in range(J):
        p = int(skel.parents[j])
        G = eye if p < 0 else ori[:, p]
        pos[:, j] = base.root_translation if p < 0 else pos[:, p] + (G @ offset(j))[..., 0]
        if j in aim:  # c where the markers put it from the branching joint b: X_c − X_b + P_b
            b, c = aim[j]
            want = markers[:, joint_of[c]] - markers[:, joint_of[b]] + pos[:, b] - pos[:, j]
            Q = _align(below(j, c, G @ rot[:, j])[:, None], want[:, None])
            rot[:, j] = np.swapaxes(G, -1, -2) @ Q @ G @ rot[:, j]
        kids = nxt.get(j, [])
        if kids:
            u = np.stack([markers[:, joint_of[c]] - markers[:, joint_of[j]] for c in kids], axis=1)
            local = [(a, c) for a, (b, c) in aim.items() if b == j]
            last = None
            for r in range(max(1, rounds) if local else 1):
                v = np.stack([below(j, c, G @ rot[:, j]) for c in kids], axis=1)
                if last is not None and np.abs(v - last).max() < AIMED:  # the children no longer move: done
                    break
                last = v
                # world-frame turn at joint j: first the directions to its children (Kabsch); once the
                # children's first joints are aimed, the turn that brings each aimed joint a to where
                # its chain reaches c (a point on the line from a to c, the chain's length from c) and
                # each other child onto its marker: each chain's reach from a is fixed by the rig, so
                # directions alone can leave a chest turned where no clavicle reaches its shoulder
                # (measured on the prior x truth matrix: shoulders 5-8 cm off, 3-4 cm this way)
                if r == 0:
                    Q = _align(v, u)
                else:
                    aimed = []
                    for a, c in local:
                        d, Ga = chain(j, a, G @ rot[:, j])
                        aimed.append((kids.index(c), d, np.linalg.norm(below(a, c, Ga @ rot[:, a]), axis=-1)))
                    Q = _turn_to_reach(v, u, aimed)
                rot[:, j] = np.swapaxes(G, -1, -2) @ Q @ G @ rot[:, j]
                for a, c in local:  # each child aimed from where j's turn puts the joint a
                    d, Ga = chain(j, a, G @ rot[:, j])
                    want = markers[:, joint_of[c]] - markers[:, joint_of[j]] - d
                    Qa = _align(below(a, c, Ga @ rot[:, a])[:, None], want[:, None])
                    rot[:, a] = np.swapaxes(Ga, -1, -2) @ Qa @ Ga @ rot[:, a]
        ori[:, j] = G @ rot[:, j]


@dataclass(frozen=True, eq=False)
class SkeletonResult:
    """motion : the level-3 skeleton (prior's hierarchy, drawing's frame rate, camera's world).
    markers : (F, M, 3) its marker positions (forward kinematics), camera's world.
    solved : (F, M, 3) the closed-form markers, camera's world. subspace : the PCA subspace used."""

    motion: Motion
    markers: np.ndarray
    solved: np.ndarray
    subspace: Subspace
    #: the bone lengths fitted to the drawing and the planted feet (F, M) int (each frame's contact,
    #: −1 where not planted; celproxy.proxies.drawn_skeleton.foot_contacts), when it followed the
    #: drawing (celproxy.proxies.drawn_skeleton); None for the paper's closed form
    lengths: object | None = None
    contacts: np.ndarray | None = None


def place(motion: Motion, yaw_deg: float, centre: np.ndarray, offsets: np.ndarray, scale: float = 1.0) -> Motion:
    """A motion scaled by ``scale`` and turned by ``yaw`` about the vertical through ``centre``, then
    moved by per-frame ``offsets`` (F, 3): every joint goes to s R (X − centre) + centre + offset_i."""
    R = rotation_y(np.radians(yaw_deg))
    root = scale * (motion.root_translation - centre) @ R.T + centre + offsets
    rot = motion.rotations.copy()
    rot[:, 0] = R @ rot[:, 0]
    jt = None if motion.joint_translations is None else motion.joint_translations * scale
    placed = Motion(motion.fps, motion.skeleton.scaled(scale), root, rot, jt)
    pos = motion.known_positions()
    if pos is not None:  # the joints moved by the same map
        placed.with_positions(scale * (pos - centre) @ R.T + centre + offsets[:, None])
    return placed
