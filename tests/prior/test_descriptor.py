"""The pose descriptor and upper-body retargeting (paper §3.2)."""

from __future__ import annotations

import numpy as np
import pytest

from celproxy.core.markers import LOWER_BODY, UPPER_BODY_CHAINS
from celproxy.prior.descriptor import (
    angle_difference,
    link_chains,
    links,
    pose_descriptor,
    retarget_upper_body,
)

NAMES = (
    "pelvis", "spine", "chest", "neck", "head",
    "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
    "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle",
)
COL = {n: i for i, n in enumerate(NAMES)}

#: A standing prior pose, metres in the image plane (x right, y down).
PRIOR_POSE = {
    "pelvis": (0.0, 0.0), "spine": (0.01, -0.2), "chest": (0.0, -0.4), "neck": (0.0, -0.55),
    "head": (0.02, -0.75),
    "l_shoulder": (0.18, -0.5), "l_elbow": (0.24, -0.22), "l_wrist": (0.28, 0.02),
    "r_shoulder": (-0.18, -0.5), "r_elbow": (-0.23, -0.22), "r_wrist": (-0.27, 0.03),
    "l_hip": (0.1, 0.02), "l_knee": (0.12, 0.45), "l_ankle": (0.1, 0.88),
    "r_hip": (-0.1, 0.02), "r_knee": (-0.11, 0.46), "r_ankle": (-0.12, 0.9),
}
#: A drawn pose (pixels): arms raised, head tilted, squashed and stretched proportions.
DRAWN_POSE = {
    "pelvis": (300.0, 250.0), "spine": (305.0, 200.0), "chest": (315.0, 160.0), "neck": (320.0, 130.0),
    "head": (345.0, 80.0),
    "l_shoulder": (370.0, 140.0), "l_elbow": (420.0, 100.0), "l_wrist": (430.0, 30.0),
    "r_shoulder": (280.0, 135.0), "r_elbow": (230.0, 150.0), "r_wrist": (180.0, 120.0),
    "l_hip": (320.0, 255.0), "l_knee": (340.0, 330.0), "l_ankle": (330.0, 420.0),
    "r_hip": (280.0, 255.0), "r_knee": (250.0, 320.0), "r_ankle": (240.0, 410.0),
}
F = 4


def poses(table, rng, jitter):
    base = np.array([table[n] for n in NAMES], dtype=float)
    return base + rng.normal(size=(F, len(NAMES), 2)) * jitter


@pytest.fixture
def prior2d():
    return poses(PRIOR_POSE, np.random.default_rng(0), 0.02)


@pytest.fixture
def drawn():
    return poses(DRAWN_POSE, np.random.default_rng(1), 5.0)


def upper_links(names=NAMES):
    return [pc for pc, ch in zip(links(names), link_chains(names)) if ch in UPPER_BODY_CHAINS]


def angle(points, a, b):
    d = points[..., COL[b], :] - points[..., COL[a], :]
    return np.arctan2(d[..., 1], d[..., 0])


def length(points, a, b):
    return np.linalg.norm(points[..., COL[b], :] - points[..., COL[a], :], axis=-1)


def rotate(points, alpha, centre=(0.0, 0.0)):
    c, s = np.cos(alpha), np.sin(alpha)
    R = np.array([[c, -s], [s, c]])
    return (points - centre) @ R.T + centre


# --------------------------------------------------------------------------------------------
# links
# --------------------------------------------------------------------------------------------


def test_links_walk_from_the_pelvis_parents_first():
    ls = links(NAMES)
    chains = link_chains(NAMES)
    assert len(ls) == len(chains) == len(NAMES) - 1  # every marker but the pelvis ends one link
    children_so_far = {COL["pelvis"]}
    for p, c in ls:
        assert p in children_so_far  # the parent link came first
        children_so_far.add(c)
    named = [(NAMES[p], NAMES[c]) for p, c in ls]
    assert named[:4] == [("pelvis", "spine"), ("spine", "chest"), ("chest", "neck"), ("neck", "head")]
    assert ("neck", "l_shoulder") in named and ("pelvis", "r_hip") in named
    for (p, c), ch in zip(ls, chains):
        assert (NAMES[c] in LOWER_BODY) == (ch not in UPPER_BODY_CHAINS)


def test_links_of_a_subset_skip_to_the_nearest_present_ancestor():
    names = ("neck", "pelvis", "head", "l_wrist", "l_shoulder", "l_ankle")
    named = [(names[p], names[c]) for p, c in links(names)]
    assert named == [("pelvis", "neck"), ("neck", "head"), ("neck", "l_shoulder"),
                     ("l_shoulder", "l_wrist"), ("pelvis", "l_ankle")]
    assert link_chains(names) == ["head", "head", "l_arm", "l_arm", "l_leg"]


def test_links_reject_unknown_names():
    with pytest.raises(ValueError, match="unknown marker name 'tail'"):
        links(("pelvis", "tail"))


# --------------------------------------------------------------------------------------------
# pose descriptor
# --------------------------------------------------------------------------------------------


def test_descriptor_is_the_polar_angle_with_y_down():
    names = ("pelvis", "spine", "l_hip", "r_hip")
    pts = np.array([[0.0, 0.0], [0.0, -1.0], [2.0, 0.0], [-1.0, 1.0]])  # spine up, l_hip right
    np.testing.assert_allclose(pose_descriptor(pts, names), [-np.pi / 2, 0.0, 3 * np.pi / 4])


def test_descriptor_is_invariant_to_translation_and_scale(drawn):
    rng = np.random.default_rng(7)
    for relative in (False, True):
        ref = pose_descriptor(drawn, NAMES, relative=relative)
        assert ref.shape == (F, len(NAMES) - 1)
        for _ in range(5):
            moved = drawn * rng.uniform(0.1, 10.0) + rng.uniform(-500, 500, size=2)
            np.testing.assert_allclose(
                angle_difference(pose_descriptor(moved, NAMES, relative=relative), ref), 0.0, atol=1e-9)


def test_descriptor_is_vectorised_over_leading_dimensions(drawn):
    stacked = np.stack([drawn, drawn[::-1]])  # (2, F, M, 2)
    out = pose_descriptor(stacked, NAMES, relative=True)
    assert out.shape == (2, F, len(NAMES) - 1)
    np.testing.assert_array_equal(out[1], pose_descriptor(drawn[::-1], NAMES, relative=True))
    np.testing.assert_array_equal(out[0, 2], pose_descriptor(drawn[2], NAMES, relative=True))


def test_rotating_the_pose_changes_absolute_angles_and_only_root_relative_angles(drawn):
    alpha = 0.7
    turned = rotate(drawn, alpha, centre=(300.0, 250.0))
    d_abs = angle_difference(pose_descriptor(turned, NAMES), pose_descriptor(drawn, NAMES))
    np.testing.assert_allclose(d_abs, alpha, atol=1e-9)
    d_rel = angle_difference(pose_descriptor(turned, NAMES, relative=True),
                             pose_descriptor(drawn, NAMES, relative=True))
    root = np.array([NAMES[p] == "pelvis" for p, _ in links(NAMES)])  # pelvis→spine, →l_hip, →r_hip
    assert root.sum() == 3
    np.testing.assert_allclose(d_rel[:, root], alpha, atol=1e-9)
    np.testing.assert_allclose(d_rel[:, ~root], 0.0, atol=1e-9)


def test_relative_is_absolute_minus_parent_link():
    names = ("pelvis", "spine", "neck")
    pts = np.array([[0.0, 0.0], [0.0, -1.0], [1.0, -2.0]])
    rel = pose_descriptor(pts, names, relative=True)
    np.testing.assert_allclose(rel, [-np.pi / 2, -np.pi / 4 + np.pi / 2])
    # wrapped: up, then down-left
    pts[2] = (-1.0, 0.5)
    np.testing.assert_allclose(pose_descriptor(pts, names, relative=True)[1],
                               np.arctan2(1.5, -1.0) + np.pi / 2 - 2 * np.pi)


def test_descriptor_is_nan_where_a_marker_is_missing_or_the_link_has_no_length(drawn):
    pts = drawn.copy()
    pts[1, COL["l_elbow"]] = np.nan
    pts[2, COL["chest"]] = pts[2, COL["neck"]]
    ls = [(NAMES[p], NAMES[c]) for p, c in links(NAMES)]
    absolute = pose_descriptor(pts, NAMES)
    relative = pose_descriptor(pts, NAMES, relative=True)
    nan_abs = {(1, ("l_shoulder", "l_elbow")), (1, ("l_elbow", "l_wrist")), (2, ("chest", "neck"))}
    nan_rel = nan_abs | {(2, ("neck", "head")), (2, ("neck", "l_shoulder")), (2, ("neck", "r_shoulder"))}
    for i in range(F):
        for k, link in enumerate(ls):
            assert np.isnan(absolute[i, k]) == ((i, link) in nan_abs)
            assert np.isnan(relative[i, k]) == ((i, link) in nan_rel)


def test_angles_wrap_to_minus_pi_exclusive_pi_inclusive():
    eps = 1e-3
    np.testing.assert_allclose(angle_difference(np.pi - eps, -np.pi + eps), -2 * eps, atol=1e-12)
    np.testing.assert_allclose(angle_difference(-np.pi + eps, np.pi - eps), 2 * eps, atol=1e-12)
    assert angle_difference(-np.pi, 0.0) == np.pi
    assert angle_difference(np.pi, -np.pi) == 0.0
    a = np.linspace(-20, 20, 1001)
    w = angle_difference(a, 0.0)
    assert np.all((w > -np.pi) & (w <= np.pi))
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert np.isnan(angle_difference(np.nan, 1.0))
    # a link pointing left, just above and just below the x axis: ±π, yet nearly the same angle
    names = ("pelvis", "l_hip")
    above = pose_descriptor(np.array([[0.0, 0.0], [-1.0, -1e-6]]), names)
    below = pose_descriptor(np.array([[0.0, 0.0], [-1.0, 1e-6]]), names)
    assert above[0] < -3.14 and below[0] > 3.14
    np.testing.assert_allclose(angle_difference(above, below), 2e-6, atol=1e-12)
    assert pose_descriptor(np.array([[0.0, 0.0], [-1.0, -0.0]]), names)[0] == np.pi


def test_descriptor_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"\(\.\.\., 17, 2\).*got \(4, 16, 2\)"):
        pose_descriptor(np.zeros((4, 16, 2)), NAMES)
    with pytest.raises(ValueError, match=r"\(\.\.\., 17, 2\).*got \(17, 3\)"):
        pose_descriptor(np.zeros((17, 3)), NAMES)
    with pytest.raises(ValueError, match=r"got \(34,\)"):
        pose_descriptor(np.zeros(34), NAMES)


# --------------------------------------------------------------------------------------------
# retargeting
# --------------------------------------------------------------------------------------------


def check_matches_drawing(xm, prior2d, drawn, frames=slice(None)):
    for p, c in upper_links():
        a, b = NAMES[p], NAMES[c]
        np.testing.assert_allclose(
            angle_difference(angle(xm, a, b), angle(drawn, a, b))[frames], 0.0, atol=1e-9, err_msg=f"{a}→{b}")
        np.testing.assert_allclose(length(xm, a, b), length(prior2d, a, b), rtol=1e-12, err_msg=f"{a}→{b}")


def test_retarget_takes_drawn_angles_and_prior_lengths_and_keeps_the_legs(prior2d, drawn):
    prior_before, drawn_before = prior2d.copy(), drawn.copy()
    xm = retarget_upper_body(prior2d, drawn, NAMES, NAMES)
    assert xm.shape == prior2d.shape and xm is not prior2d
    np.testing.assert_array_equal(prior2d, prior_before)  # inputs untouched
    np.testing.assert_array_equal(drawn, drawn_before)
    check_matches_drawing(xm, prior2d, drawn)
    for n in ("pelvis", *LOWER_BODY & set(NAMES)):
        np.testing.assert_array_equal(xm[:, COL[n]], prior2d[:, COL[n]], err_msg=n)
    # the upper body did move: the drawn pose is not the prior's
    assert np.abs(xm[:, COL["l_wrist"]] - prior2d[:, COL["l_wrist"]]).max() > 0.1


def test_retarget_ignores_the_drawings_translation_scale_and_column_order(prior2d, drawn):
    xm = retarget_upper_body(prior2d, drawn, NAMES, NAMES)
    rng = np.random.default_rng(3)
    for _ in range(5):
        moved = drawn * rng.uniform(0.05, 20.0) + rng.uniform(-1000, 1000, size=2)
        np.testing.assert_allclose(retarget_upper_body(prior2d, moved, NAMES, NAMES), xm, atol=1e-9)
    order = rng.permutation(len(NAMES))
    shuffled = retarget_upper_body(prior2d, drawn[:, order], NAMES, [NAMES[j] for j in order])
    np.testing.assert_allclose(shuffled, xm, atol=1e-12)


def test_retarget_of_the_prior_onto_itself_changes_nothing(prior2d):
    np.testing.assert_allclose(retarget_upper_body(prior2d, prior2d * 300 + 7, NAMES, NAMES), prior2d,
                               atol=1e-12)


def test_missing_leaf_keeps_the_priors_relative_angle(prior2d, drawn):
    drawn = drawn.copy()
    drawn[2, COL["head"]] = np.nan
    drawn[1, COL["r_wrist"]] = np.nan
    xm = retarget_upper_body(prior2d, drawn, NAMES, NAMES)
    assert np.isfinite(xm).all()
    k_head = [(NAMES[p], NAMES[c]) for p, c in links(NAMES)].index(("neck", "head"))
    k_wrist = [(NAMES[p], NAMES[c]) for p, c in links(NAMES)].index(("r_elbow", "r_wrist"))
    rel_xm = pose_descriptor(xm, NAMES, relative=True)
    rel_prior = pose_descriptor(prior2d, NAMES, relative=True)
    np.testing.assert_allclose(angle_difference(rel_xm[2, k_head], rel_prior[2, k_head]), 0.0, atol=1e-9)
    np.testing.assert_allclose(angle_difference(rel_xm[1, k_wrist], rel_prior[1, k_wrist]), 0.0, atol=1e-9)
    # the other frames, and the other links of those frames, still follow the drawing
    check_matches_drawing(xm[[0, 3]], prior2d[[0, 3]], drawn[[0, 3]])
    np.testing.assert_allclose(angle_difference(angle(xm, "neck", "l_shoulder"),
                                                angle(drawn, "neck", "l_shoulder")), 0.0, atol=1e-9)
    np.testing.assert_allclose(length(xm, "neck", "head"), length(prior2d, "neck", "head"), rtol=1e-12)


def test_missing_middle_marker_rotates_the_sub_chain_onto_the_drawing(prior2d, drawn):
    drawn = drawn.copy()
    drawn[1, COL["l_elbow"]] = np.nan
    xm = retarget_upper_body(prior2d, drawn, NAMES, NAMES)
    assert np.isfinite(xm).all()
    np.testing.assert_allclose(angle_difference(angle(xm[1], "l_shoulder", "l_wrist"),
                                                angle(drawn[1], "l_shoulder", "l_wrist")), 0.0, atol=1e-9)
    for a, b in (("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist"), ("l_shoulder", "l_wrist")):
        np.testing.assert_allclose(length(xm[1], a, b), length(prior2d[1], a, b), rtol=1e-12)


def test_drawing_without_spine_and_chest_retargets_neck_head_and_arms(prior2d, drawn):
    sub = [n for n in NAMES if n not in ("spine", "chest")]
    xm = retarget_upper_body(prior2d, drawn[:, [COL[n] for n in sub]], NAMES, sub)
    assert np.isfinite(xm).all()
    # pelvis→neck points as drawn; the prior's pelvis-spine-chest-neck chain turned rigidly about the pelvis
    np.testing.assert_allclose(angle_difference(angle(xm, "pelvis", "neck"), angle(drawn, "pelvis", "neck")),
                               0.0, atol=1e-9)
    torso = ("pelvis", "spine", "chest", "neck")
    for i, a in enumerate(torso):
        for b in torso[i + 1:]:
            np.testing.assert_allclose(length(xm, a, b), length(prior2d, a, b), rtol=1e-12)
    for a, b in (("neck", "head"), ("neck", "l_shoulder"), ("l_elbow", "l_wrist"), ("r_shoulder", "r_elbow")):
        np.testing.assert_allclose(angle_difference(angle(xm, a, b), angle(drawn, a, b)), 0.0, atol=1e-9)
        np.testing.assert_allclose(length(xm, a, b), length(prior2d, a, b), rtol=1e-12)
    np.testing.assert_array_equal(xm[:, COL["l_knee"]], prior2d[:, COL["l_knee"]])


def test_drawing_without_the_neck_lets_the_head_chain_place_it(prior2d, drawn):
    sub = [n for n in NAMES if n != "neck"]
    xm = retarget_upper_body(prior2d, drawn[:, [COL[n] for n in sub]], NAMES, sub)
    assert np.isfinite(xm).all()
    # chest→head follows the drawing (the head chain comes first); the shoulders then hang from that neck
    np.testing.assert_allclose(angle_difference(angle(xm, "chest", "head"), angle(drawn, "chest", "head")),
                               0.0, atol=1e-9)
    rel_xm = pose_descriptor(xm, NAMES, relative=True)
    rel_prior = pose_descriptor(prior2d, NAMES, relative=True)
    for side in ("l_shoulder", "r_shoulder"):
        k = [(NAMES[p], NAMES[c]) for p, c in links(NAMES)].index(("neck", side))
        np.testing.assert_allclose(angle_difference(rel_xm[:, k], rel_prior[:, k]), 0.0, atol=1e-9)
    for a, b in (("l_shoulder", "l_elbow"), ("r_elbow", "r_wrist")):
        np.testing.assert_allclose(angle_difference(angle(xm, a, b), angle(drawn, a, b)), 0.0, atol=1e-9)


def test_coincident_drawn_markers_and_zero_length_prior_links(prior2d, drawn):
    drawn = drawn.copy()
    drawn[:, COL["chest"]] = drawn[:, COL["neck"]]  # as the bundled sample draws them
    prior2d = prior2d.copy()
    prior2d[:, COL["l_wrist"]] = prior2d[:, COL["l_elbow"]]
    xm = retarget_upper_body(prior2d, drawn, NAMES, NAMES)
    assert np.isfinite(xm).all()
    k = [(NAMES[p], NAMES[c]) for p, c in links(NAMES)].index(("chest", "neck"))
    np.testing.assert_allclose(
        angle_difference(pose_descriptor(xm, NAMES, relative=True)[:, k],
                         pose_descriptor(prior2d, NAMES, relative=True)[:, k]), 0.0, atol=1e-9)
    np.testing.assert_array_equal(xm[:, COL["l_wrist"]], xm[:, COL["l_elbow"]])
    np.testing.assert_allclose(angle_difference(angle(xm, "neck", "head"), angle(drawn, "neck", "head")),
                               0.0, atol=1e-9)


def test_retarget_near_plus_minus_pi(prior2d):
    # the drawn right arm points left, alternately just above and just below the x axis
    drawn = prior2d * 100.0
    for i in range(F):
        sign = 1.0 if i % 2 else -1.0
        for a, b in (("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist")):
            drawn[i, COL[b]] = drawn[i, COL[a]] + (-30.0, sign * 1e-7)
    xm = retarget_upper_body(prior2d, drawn, NAMES, NAMES)
    for a, b in (("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist")):
        np.testing.assert_allclose(angle_difference(angle(xm, a, b), np.pi), 0.0, atol=1e-8)
        assert np.all(xm[:, COL[b], 0] < xm[:, COL[a], 0])


def test_retarget_rejects_bad_shapes(prior2d, drawn):
    with pytest.raises(ValueError, match=r"drawn must have shape \(4, 17, 2\).*got \(3, 17, 2\)"):
        retarget_upper_body(prior2d, drawn[:3], NAMES, NAMES)
    with pytest.raises(ValueError, match=r"prior2d must have shape \(\.\.\., 17, 2\).*got \(4, 16, 2\)"):
        retarget_upper_body(prior2d[:, 1:], drawn, NAMES, NAMES)
    with pytest.raises(ValueError, match=r"prior2d must have shape \(F, 17, 2\); got \(17, 2\)"):
        retarget_upper_body(prior2d[0], drawn[0], NAMES, NAMES)
    with pytest.raises(ValueError, match=r"drawn must have shape \(\.\.\., 16, 2\).*got \(4, 17, 2\)"):
        retarget_upper_body(prior2d, drawn, NAMES, NAMES[1:])
    bad = prior2d.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        retarget_upper_body(bad, drawn, NAMES, NAMES)
