"""The pose descriptor and upper-body retargeting (paper §3.2; METHOD.md step 2).

A 2D pose is described by the polar angle θ_k of each link's child marker in a frame fixed at its
parent marker, for every link of the marker chains walked out from the pelvis (:data:`CHAINS`). The
angle is *absolute* (against the image x axis) or *relative* (against the parent link's direction).
It ignores translation, scale and limb lengths.

Angles are ``atan2(dy, dx)`` in image coordinates, x right and y **down**: 0 points right, +π/2
points down, so on screen angles increase **clockwise**. Every angle returned here is wrapped to
(−π, π].

Retargeting (the modified pose x^m of §3.2) rotates the upper-body links of the projected prior, in
the image plane, onto the drawing's link directions while keeping the prior's projected link
lengths; the legs and the pelvis stay the prior's, so its ground contacts survive.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..core.markers import CHAINS, UPPER_BODY_CHAINS, check_marker_names, subset_parents
from ..core.view import wrap_radians

__all__ = ["links", "link_chains", "pose_descriptor", "angle_difference", "retarget_upper_body"]


# --------------------------------------------------------------------------------------------
# Links
# --------------------------------------------------------------------------------------------


def _walk(names: Sequence[str]) -> list[tuple[int, int, str]]:
    """(parent column, child column, chain name) of each link, parents' links first."""
    names = check_marker_names(names)
    col = {n: i for i, n in enumerate(names)}
    parents = subset_parents(names)
    out = []
    for chain, members in CHAINS.items():  # head chain first: it holds the arms' root (neck)
        for m in members[1:]:
            if m in col and parents[col[m]] >= 0:
                out.append((parents[col[m]], col[m], chain))
    return out


def links(names: Sequence[str]) -> list[tuple[int, int]]:
    """The links of a marker subset, walked out from the pelvis along :data:`CHAINS` (paper §3.2).

    A marker's parent is its nearest ancestor present in ``names`` (:func:`subset_parents`); a marker
    with no ancestor present starts no link. Order: chain by chain (head, l_arm, r_arm, l_leg, r_leg),
    root outwards, so a parent link always comes before its children's links.

    Parameters
    ----------
    names : sequence of str
        Canonical marker names, one per column.

    Returns
    -------
    list of (int, int)
        ``(parent column, child column)`` per link.
    """
    return [(p, c) for p, c, _ in _walk(names)]


def link_chains(names: Sequence[str]) -> list[str]:
    """The chain (a key of :data:`CHAINS`) of each link of :func:`links`, in the same order.

    A link is upper body (retargeted to the drawing, §3.2) when its chain is in
    :data:`UPPER_BODY_CHAINS`, i.e. when its child marker is in :data:`UPPER_BODY`.
    """
    return [chain for _, _, chain in _walk(names)]


def _parent_links(walk: list[tuple[int, int, str]]) -> list[int]:
    """Index of each link's parent link (the link ending at its parent marker), or -1 for a root link."""
    ending_at = {c: k for k, (_, c, _) in enumerate(walk)}
    return [ending_at.get(p, -1) for p, _, _ in walk]


# --------------------------------------------------------------------------------------------
# Angles
# --------------------------------------------------------------------------------------------


def angle_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a − b wrapped to (−π, π] (paper §3.2 compares pose descriptors angle by angle).

    Parameters
    ----------
    a, b : array_like float, radians, broadcastable.

    Returns
    -------
    ndarray float, radians, in (−π, π]; NaN where either is NaN.
    """
    return wrap_radians(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def _check_points(points: np.ndarray, names: Sequence[str], what: str) -> np.ndarray:
    arr = np.asarray(points, dtype=float)
    M = len(names)
    if arr.ndim < 2 or arr.shape[-2:] != (M, 2):
        raise ValueError(f"{what} must have shape (..., {M}, 2) for {M} marker names; got {arr.shape}")
    return arr


def pose_descriptor(points: np.ndarray, names: Sequence[str], *, relative: bool = False) -> np.ndarray:
    """The pose descriptor P = [θ₁ … θ_K] of 2D poses (paper §3.2).

    θ_k is the polar angle of link k's child marker in a frame fixed at its parent marker, for the
    links of :func:`links` in that order. Absolute: ``atan2(dy, dx)`` of (child − parent) against the
    image x axis, with y down (0 = right, +π/2 = down: clockwise on screen). Relative: the absolute
    angle minus the parent link's absolute angle; a root link (whose parent marker ends no link, e.g.
    pelvis→spine) keeps its absolute angle. Invariant to translation and uniform scale.

    Parameters
    ----------
    points : (..., M, 2) float
        Marker positions in the image plane (pixels, or metres for a projected prior), x right,
        y down; NaN where a marker is missing. Any leading dimensions (e.g. frames).
    names : sequence of str, length M
        Canonical marker name of each column.
    relative : bool
        Relative instead of absolute angles.

    Returns
    -------
    (..., K) float, radians in (−π, π]
        NaN where either marker of a link is NaN, and for a zero-length link (its angle is
        undefined); a relative angle is also NaN where its parent link's angle is.

    Raises
    ------
    ValueError
        ``points`` is not (..., M, 2), or a name is not a canonical marker.
    """
    walk = _walk(names)
    pts = _check_points(points, names, "points")
    par = np.array([p for p, _, _ in walk], dtype=int)
    chi = np.array([c for _, c, _ in walk], dtype=int)
    d = pts[..., chi, :] - pts[..., par, :]
    theta = np.arctan2(d[..., 1], d[..., 0])
    theta = np.where((d[..., 0] == 0) & (d[..., 1] == 0), np.nan, theta)
    if relative:
        up = np.array(_parent_links(walk), dtype=int)
        base = np.where(up >= 0, theta[..., np.maximum(up, 0)], 0.0)
        theta = theta - base
    return wrap_radians(theta)


# --------------------------------------------------------------------------------------------
# Retargeting
# --------------------------------------------------------------------------------------------


def _rotate(v: np.ndarray, angle: float | np.ndarray) -> np.ndarray:
    """Rotate (..., 2) image-plane vectors by ``angle`` radians (clockwise on screen, y down; an array
    of angles broadcasts against v's leading axes)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def _angles(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Polar angles (N,) of 2D vectors (N, 2), and whether each has a direction (is not zero)."""
    return np.arctan2(v[:, 1], v[:, 0]), (v[:, 0] != 0) | (v[:, 1] != 0)


def _descends(m: int, ancestor: int, parents: list[int]) -> bool:
    """Whether column ``m`` is ``ancestor`` or below it in the subset hierarchy."""
    while m >= 0:
        if m == ancestor:
            return True
        m = parents[m]
    return False


def _retarget_frames(
    prior: np.ndarray, drawing: np.ndarray, seen: np.ndarray, upper: list[tuple[int, int]], parents: list[int],
) -> np.ndarray:
    """x^m for N frames that show the same markers. ``prior``: (N, M, 2); ``drawing``: (N, M, 2) in the
    prior's columns; ``seen``: (M,) bool, the columns the drawing has in these frames.

    Links are placed root outwards. Each first keeps the prior's angle relative to its parent link
    (it turns by ``turn[parent]``, the amount the parent link turned); then, if the drawing shows it,
    it is turned onto the drawing (``_match_link`` / ``_match_subchain``). A marker matched to the
    drawing is *settled*: nothing moves it afterwards. Which branch a link takes depends only on
    ``seen``, so the frames go together; where a direction is zero (per frame) that frame's link is
    left as it is.
    """
    new = prior.copy()
    N, M = prior.shape[:2]
    turn = np.zeros((N, M))
    settled = np.zeros((N, M), dtype=bool)
    placed: list[int] = []
    for p, c in upper:
        new[:, c] = new[:, p] + _rotate(prior[:, c] - prior[:, p], turn[:, p])
        turn[:, c] = turn[:, p]
        placed.append(c)
        if not seen[c]:
            continue
        if seen[p]:
            _match_link(p, c, prior, drawing, new, turn, settled)
        else:
            _match_subchain(p, c, drawing, new, turn, settled, placed, parents, seen)
    return new


def _match_link(
    p: int, c: int, prior: np.ndarray, drawing: np.ndarray,
    new: np.ndarray, turn: np.ndarray, settled: np.ndarray,
) -> None:
    """Turn link p→c onto the drawing's p→c direction, keeping the prior's length (frames where the
    drawing shows a direction and the prior's link has a length)."""
    drawn, has_drawn = _angles(drawing[:, c] - drawing[:, p])
    own, has_own = _angles(prior[:, c] - prior[:, p])
    ok = has_drawn & has_own
    length = np.hypot(*(prior[ok, c] - prior[ok, p]).T)
    new[ok, c] = new[ok, p] + length[:, None] * np.stack([np.cos(drawn[ok]), np.sin(drawn[ok])], axis=-1)
    turn[ok, c] = drawn[ok] - own[ok]
    settled[ok, c] = True


def _match_subchain(
    p: int, c: int, drawing: np.ndarray, new: np.ndarray, turn: np.ndarray, settled: np.ndarray,
    placed: list[int], parents: list[int], seen: np.ndarray,
) -> None:
    """The drawing has c but not its parent p: rotate the prior's sub-chain from c's nearest drawn
    ancestor a down to c rigidly about a, so that a→c points as in the drawing.

    Everything already placed below the sub-chain's first marker turns with it. When that would move
    a settled marker (a sibling branch already matched), the link keeps its relative angle instead.
    """
    a = parents[p]
    while a >= 0 and not seen[a]:
        a = parents[a]
    if a < 0:
        return
    first = c
    while parents[first] != a:
        first = parents[first]
    moving = [m for m in placed if _descends(m, first, parents)]
    drawn, has_drawn = _angles(drawing[:, c] - drawing[:, a])
    current, has_current = _angles(new[:, c] - new[:, a])
    ok = ~settled[:, moving].any(axis=1) & has_drawn & has_current
    phi = (drawn - current)[ok]
    new[np.ix_(ok, moving)] = new[ok, a][:, None] + _rotate(new[np.ix_(ok, moving)] - new[ok, a][:, None], phi[:, None])
    turn[np.ix_(ok, moving)] += phi[:, None]
    settled[ok, c] = True


def retarget_upper_body(
    prior2d: np.ndarray,
    drawn: np.ndarray,
    prior_names: Sequence[str],
    drawn_names: Sequence[str],
) -> np.ndarray:
    """The modified 2D pose x^m: the projected prior with the drawing's upper-body pose (paper §3.2).

    Walking the upper-body links of the prior (:data:`UPPER_BODY_CHAINS`: head chain and both arms)
    from the pelvis outwards, each link is turned in the image plane so that its absolute polar angle
    is the drawing's for the same two marker names, keeping the prior's projected length:
    ``new_child = new_parent + L_prior · (cos θ_drawn, sin θ_drawn)``. Positions are rebuilt root
    outwards, so descendants follow their moved parents.

    Where the drawing cannot give a link's direction — it lacks the child marker (not annotated, or
    NaN in that frame), or its two markers coincide — the link keeps the prior's angle relative to its
    parent link (it turns by as much as its parent link turned). Where the drawing has the child c but
    not the parent p, the prior's sub-chain from c's nearest ancestor a that the drawing has, down to c,
    is rotated rigidly about a so that a→c points as in the drawing (lengths kept); if that would move a
    marker already matched to the drawing (the drawing lacks a branch point such as ``neck`` that
    several chains hang from), the first chain in walk order decides and the later link keeps its
    relative angle. Zero-length prior links stay zero-length. The legs and the pelvis are exactly the
    prior's.

    Parameters
    ----------
    prior2d : (F, M, 2) float
        The time-warped prior projected to the image plane (metres, orthographic), x right, y down;
        finite.
    drawn : (F, Md, 2) float
        The drawing's markers (pixels), x right, y down; NaN where missing. Its scale, translation and
        unit do not matter: only its link directions are used.
    prior_names : sequence of str, length M
        Canonical marker name of each prior column.
    drawn_names : sequence of str, length Md
        Canonical marker name of each drawing column (any subset; names the prior lacks are ignored).

    Returns
    -------
    (F, M, 2) float
        x^m in the prior's units and columns; a new array (the inputs are not modified).

    Raises
    ------
    ValueError
        Shapes do not match (the message gives expected and got), ``prior2d`` is not finite, or a name
        is not a canonical marker.
    """
    prior_names = check_marker_names(prior_names, field="prior_names")
    drawn_names = check_marker_names(drawn_names, field="drawn_names")
    prior2d = _check_points(prior2d, prior_names, "prior2d")
    drawn = _check_points(drawn, drawn_names, "drawn")
    if prior2d.ndim != 3:
        raise ValueError(f"prior2d must have shape (F, {len(prior_names)}, 2); got {prior2d.shape}")
    F = prior2d.shape[0]
    if drawn.shape != (F, len(drawn_names), 2):
        raise ValueError(f"drawn must have shape ({F}, {len(drawn_names)}, 2) like prior2d's frames; "
                         f"got {drawn.shape}")
    if not np.isfinite(prior2d).all():
        raise ValueError("prior2d must be finite (the projected prior has every marker in every frame)")

    drawn_col = {n: j for j, n in enumerate(drawn_names)}
    drawing = np.full(prior2d.shape, np.nan)
    for i, n in enumerate(prior_names):
        if n in drawn_col:
            drawing[:, i] = drawn[:, drawn_col[n]]
    walk = _walk(prior_names)
    upper = [(p, c) for p, c, chain in walk if chain in UPPER_BODY_CHAINS]
    parents = subset_parents(prior_names)
    out = prior2d.copy()
    seen = np.isfinite(drawing).all(axis=-1)  # (F, M)
    # the frames that show the same markers, together: each frame's pattern packed into bytes and read
    # as one key (numpy's unique over boolean rows sorts them as records: 90 ms at 20,000 frames)
    bits = np.packbits(seen, axis=1)
    bits = np.pad(bits, ((0, 0), (0, -bits.shape[1] % 8)))
    keys = bits.view(np.uint64) if bits.shape[1] == 8 else bits.view(np.dtype((np.void, bits.shape[1])))
    _, first, group = np.unique(keys.reshape(F), return_index=True, return_inverse=True)
    for k, pattern in enumerate(seen[first]):
        frames = np.flatnonzero(group.reshape(-1) == k)
        out[frames] = _retarget_frames(prior2d[frames], drawing[frames], pattern, upper, parents)
    return out
