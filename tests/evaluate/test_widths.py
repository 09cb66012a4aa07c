"""The hand-measured limb widths (celproxy.evaluate.widths) and the level-2 scan beside them (issue 16)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import DATA

from celproxy.evaluate.widths import HAND_1, HAND_2, half_widths_2, hand_agreement, scan_hand_limbs
from celproxy.proxies.scan import LimbScan


def test_the_two_measurers_cover_the_same_limb_frames_with_sane_edges():
    assert set(HAND_1) == set(HAND_2)
    for key, ends in HAND_2.items():
        for lo, hi in ends:
            assert lo is None or hi is None or lo < hi, key
        for h1, h2 in zip(HAND_1[key], half_widths_2(key)):
            assert h1 is None or h1 > 0
            assert h2 is None or h2 > 0


def _scan(limb, widths):
    return LimbScan(limb, None if widths is None else np.zeros((4, 2)), widths, None if widths else "refused")


def test_agreement_counts_refusals_as_outside_and_uses_only_the_ends_both_measured():
    # the scan matching measurer 1 exactly everywhere it measured, and refusing the rest
    scans = {k: _scan(k[1], tuple(v if v is not None else 1.0 for v in w)) for k, w in HAND_1.items()}
    a = hand_agreement(scans)
    assert a.by_measurer[1] == (len(HAND_1), len(HAND_1))
    assert a.consensus_ends[0] == a.consensus_ends[1] == a.measurers[0]  # within 15 % of the mean of two ≤ 15 % apart
    refused = dict(scans)
    key = next(k for k in HAND_1 if HAND_1[k][0] is not None)
    refused[key] = _scan(key[1], None)
    b = hand_agreement(refused)
    assert b.by_measurer[1] == (len(HAND_1) - 1, len(HAND_1))
    assert 0 < a.measurers[0] < a.measurers[1]  # the measurers do differ here and there


@pytest.mark.skipif(not (DATA / "drawn").is_dir(), reason=f"real drawings not found at {DATA}")
def test_scan_within_15_percent_where_the_measurers_agree():
    """Issue 16: on at least 40 hand-measured limb-frames, 90 % within 15 % of the hand width; the hand
    width being the two measurers' mean where they agree with each other (they do at about four ends in
    five: at 4-6 px, 15 % is under a pixel)."""
    a = hand_agreement(scan_hand_limbs(DATA))
    ok, n = a.consensus_limbs
    assert n >= 40
    assert ok >= 0.9 * n, a
    assert 0.9 < a.ratio < 1.1
