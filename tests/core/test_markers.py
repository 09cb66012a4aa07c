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

