"""The prior × truth matrix's truths and its report of the walk cells above issue 13's bound."""

from __future__ import annotations

import numpy as np
from conftest import DATA, needs_mocap

from celproxy.config import REGISTRATION_WEIGHTS
from celproxy.core.markers import FOOT_MARKERS
from celproxy.evaluate.matrix import WALK_TARGET, WRIST_TARGET, cell, draw_truth, summarize
from celproxy.evaluate.report import _walks_over, _wrist_over


@needs_mocap
def test_truths_stand_on_the_floor_and_walk():
    """06_01 as captured floats (its lowest foot marker 7.4 cm up): drawn, its feet reach the floor band;
    131_01 is drawn from where it walks (its first 2 s stand), its root moving faster than 0.6 m/s."""
    band = REGISTRATION_WEIGHTS.floor_band
    for truth, start in (("cmu-cc/cmu_06_01_walk.bvh", None), ("cmu-cgspeed/cmu_131_01_mj_start_walk_stop.bvh", None),
                         ("cmu-cgspeed/cmu_131_01_mj_start_walk_stop.bvh", 0.0)):
        sc = draw_truth(str(DATA), truth, 90.0, start=start)
        names = sc.drawing.markers
        feet = [names.index(m) for m in FOOT_MARKERS]
        low = np.percentile(sc.points3d[:, feet, 1].min(axis=1), 2)
        assert low <= band + 0.002, (truth, low)  # the drawn frames are resampled from the clip
        root = sc.points3d[:, names.index("pelvis")]
        speed = np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=1).mean() * sc.drawing.fps
        if start is None:
            assert speed > 0.6, (truth, speed)
        else:
            assert speed < 0.4, speed  # the standing start


def test_walk_cells_above_the_bound_listed_with_their_offset():
    def row(truth, prior, depth, bias):
        return {"truth": truth, "prior": prior, "view": 45.0, "depth": depth, "bias": bias, "mirrored": False,
                "span": 1.9, "drawn_span": 1.96, "seconds": 1.0}

    walk131 = "cmu-cgspeed/cmu_131_01_mj_start_walk_stop.bvh"
    rows = [row("cmu-cc/cmu_07_03_walk.bvh", walk131, 0.17, -0.08),
            row("cmu-cgspeed/cmu_12_01_walk.bvh", walk131, 0.13, -0.04),
            row("cmu-cc/cmu_07_03_walk.bvh", "cmu-cgspeed/cmu_12_01_walk.bvh", 0.08, 0.01)]
    s = summarize(rows)
    assert s["walks"] == 3 and [r["depth"] for r in s["walks_over"]] == [0.17, 0.13]
    line = _walks_over(s)
    assert f"above {WALK_TARGET:.2f} m: 2 of 3" in line
    assert "07_03 @45° ← 131_01: 0.170 (-0.080)" in line and "12_01 @45° ← 131_01: 0.130 (-0.040)" in line
    assert "2 of them involve subject 131" in line and "39%" in line  # (0.08/0.17 + 0.04/0.13) / 2


@needs_mocap
def test_wrist_gap_says_which_wrist_is_off():
    """The matrix's widest skeleton-wrist gap (a walk drawn, the arabesque as prior): the cell gives both
    wrists' distances from the true one at the gap's frame, and the report lists it above the bound."""
    r = cell((str(DATA), "cmu-cc/cmu_06_01_walk.bvh", 90.0, "cmu-cc/cmu_05_14_attitude_arabesque.bvh", "known"))
    assert "error" not in r, r.get("error")
    print({k: round(v, 3) for k, v in r.items() if k.startswith("wrist")})
    gap, l1, l3 = r["wrist_gap"], r["wrist_gap_level1"], r["wrist_gap_level3"]
    assert abs(l1 - l3) <= gap + 1e-9 <= l1 + l3 + 2e-9  # the triangle the three points make
    s = summarize([r])
    if gap > WRIST_TARGET:
        assert s["wrist_over"] == [r]
        line = _wrist_over(s)
        assert f"{gap * 100:.1f} cm (level 1 {l1 * 100:.0f} cm from the true wrist" in line
        assert ("In 1 of them" if l3 < l1 else "In 0 of them") in line
    else:
        assert s["wrist_over"] == []
