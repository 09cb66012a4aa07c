"""celproxy.core.markers: the canonical markers' hierarchy, limbs and chains."""

from __future__ import annotations

from celproxy.core.markers import CHAINS, LIMBS, LOWER_BODY, MARKERS, UPPER_BODY, mirror_name, subset_parents


def test_marker_hierarchy():
    assert len(MARKERS) == 21
    assert subset_parents(["pelvis", "l_wrist", "l_shoulder"]) == [-1, 2, 0]
    assert mirror_name("l_knee") == "r_knee" and mirror_name("head") == "head"
    assert {"l_wrist", "head"} <= UPPER_BODY and "l_knee" in LOWER_BODY and not (UPPER_BODY & LOWER_BODY)
    assert all(c[0] in ("pelvis", "neck") for c in CHAINS.values())
    assert {l.name for l in LIMBS} >= {"torso", "l_forearm", "r_shin", "neck"}



def test_figure_chain_legs_and_trunk():
    """Legs (hip–knee–ankle, both sides' mean) plus pelvis–neck–head; it scales with the figure; the
    legs, pelvis and head are needed."""
    import numpy as np
    import pytest

    from celproxy.core.markers import figure_chain
    from celproxy.errors import InputError

    names = ("pelvis", "neck", "head", "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle")
    X = np.array([[0, 1, 0], [0, 1.5, 0], [0, 1.7, 0], [0.1, 1, 0], [0.1, 0.5, 0], [0.1, 0.1, 0],
                  [-0.1, 1, 0], [-0.1, 0.6, 0], [-0.1, 0.1, 0]], float)[None].repeat(3, axis=0)
    assert figure_chain(X, names) == pytest.approx(0.9 + 0.7)
    assert figure_chain(2 * X, names) == pytest.approx(2 * 1.6)
    no_neck = tuple(n if n != "neck" else "spine" for n in names)
    assert figure_chain(X, no_neck) == pytest.approx(0.9 + 0.7)  # pelvis–head straight
    with pytest.raises(InputError, match="r_knee"):
        figure_chain(X[:, :7], names[:7])
