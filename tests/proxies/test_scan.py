"""The limb scan of level 2 (paper §3.4.2; METHOD.md step 4b): quadrilaterals from drawn limbs."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import yaml
from conftest import DRAWN
from PIL import Image, ImageDraw

from celproxy.core.markers import Limb
from celproxy.errors import InputError
from celproxy.proxies.scan import SCAN_SETTINGS, LimbScan, ScanSettings, drawing_style, one_end, scan_limbs

WATERCOLOR = DRAWN / "charactergan" / "Watercolor-Man"
CHARACTERS = DRAWN / "animated-drawings" / "characters"

FOREARM = (Limb("l_forearm", "l_elbow", "l_wrist"),)
SS = 4  # supersampling of the synthetic drawings (drawn at 4×, box-filtered down: sub-pixel edges)


# ------------------------------------------------------------------------------ synthetic drawings


def _frame(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    u = d / np.hypot(*d)
    return a, d, np.array([u[1], -u[0]])  # n: the left of A→B as displayed (the scan's convention)


def _limb_outline(a, b, left, right):
    """Polygon of a limb whose half-width on each side follows ``left(t)``, ``right(t)``."""
    a, d, n = _frame(a, b)
    ts = np.linspace(0.0, 1.0, 101)
    lefts = [a + t * d + left(t) * n for t in ts]
    rights = [a + t * d - right(t) * n for t in ts[::-1]]
    return np.array(lefts + rights)


def _render(polys, size=(320, 240), background=255):
    """Draw ``[(polygon, fill), ...]`` in order at SS× and box-filter down; returns (H, W, 3) uint8."""
    w, h = size
    im = Image.new("RGB", (w * SS, h * SS), (background,) * 3)
    dr = ImageDraw.Draw(im)
    for poly, fill in polys:
        pts = [tuple(float(v) for v in (p + 0.5) * SS - 0.5) for p in poly]
        dr.polygon(pts, fill=fill)
    return np.asarray(im.resize((w, h), Image.BOX))


def _step(at_a, at_b):
    """A half-width of ``at_a`` over the first 40 % of the limb, ``at_b`` over the last 40 %."""
    return lambda t: at_a if t <= 0.4 else at_b if t >= 0.6 else at_a + (at_b - at_a) * (t - 0.4) / 0.2


A, B = (50.0, 70.0), (270.0, 150.0)
POINTS = {"l_elbow": A, "l_wrist": B}


def line_art(left, right, outline=2.0):
    """Dark outline centred on the half-widths (the limb's contour: the scan puts each edge in the
    stroke's middle)."""
    h = 0.5 * outline
    outer = _limb_outline(A, B, lambda t: left(t) + h, lambda t: right(t) + h)
    inner = _limb_outline(A, B, lambda t: left(t) - h, lambda t: right(t) - h)
    return _render([(outer, (20, 20, 20)), (inner, (250, 250, 250))])


def filled(left, right, colour=(190, 70, 60)):
    return _render([(_limb_outline(A, B, left, right), colour)])


def _check_quad(scan: LimbScan, left_a, right_a, left_b, right_b, tol):
    """Corners on the drawn edges: each corner's distance from the axis is its side's half-width."""
    a, d, n = _frame(A, B)
    assert scan.quad is not None and scan.quad.shape == (4, 2)
    t_a, t_b = scan.stations
    assert 0.2 <= t_a <= 0.35 and 0.65 <= t_b <= 0.8
    p1, p2, p3, p4 = scan.quad
    # p1, p2 on the left (+n), p3, p4 on the right; p1, p4 near A, p2, p3 near B
    for p, t, want in ((p1, t_a, left_a), (p2, t_b, left_b), (p3, t_b, -right_b), (p4, t_a, -right_a)):
        along = float(np.dot(p - a, d) / np.dot(d, d))
        across = float(np.dot(p - a, n))
        assert along == pytest.approx(t, abs=1e-6)
        assert across == pytest.approx(want, rel=tol)


def test_line_art_step_limb_half_widths_and_corners():
    img = line_art(_step(12, 8), _step(12, 8))
    assert drawing_style(img, POINTS, limbs=FOREARM) == "line"
    (s,) = scan_limbs(img, POINTS, limbs=FOREARM)
    assert s.limb == "l_forearm" and s.warning is None
    assert s.half_widths[0] == pytest.approx(12, rel=0.10)
    assert s.half_widths[1] == pytest.approx(8, rel=0.10)
    _check_quad(s, 12, 12, 8, 8, tol=0.10)


def test_line_art_linear_taper_and_unequal_sides():
    # 14 → 8 px on the left, 10 → 6 px on the right; the scan reports the width at its stations.
    left, right = (lambda t: 14 - 6 * t), (lambda t: 10 - 4 * t)
    img = line_art(left, right)
    (s,) = scan_limbs(img, POINTS, limbs=FOREARM, style="line")
    assert s.warning is None
    t_a, t_b = s.stations
    _check_quad(s, left(t_a), right(t_a), left(t_b), right(t_b), tol=0.10)
    assert s.half_widths[0] == pytest.approx((left(t_a) + right(t_a)) / 2, rel=0.10)
    assert s.half_widths[1] == pytest.approx((left(t_b) + right(t_b)) / 2, rel=0.10)


def test_filled_limb_on_white():
    img = filled(_step(12, 8), _step(12, 8))
    assert drawing_style(img, POINTS, limbs=FOREARM) == "filled"
    (s,) = scan_limbs(img, POINTS, limbs=FOREARM)
    assert s.warning is None
    assert s.half_widths == pytest.approx((12, 8), rel=0.10)
    _check_quad(s, 12, 12, 8, 8, tol=0.10)
    # the same drawing scanned as line art: the first dark pixel is right at the axis
    (s_line,) = scan_limbs(img, POINTS, limbs=FOREARM, style="line")
    assert s_line.quad is None and "edge at the axis" in s_line.warning


def test_filled_with_mask_and_rgba_float_gray_inputs():
    # paint almost the background's colour: only the mask tells the figure from the paper
    img = filled(_step(12, 8), _step(12, 8), colour=(252, 252, 252))
    mask = filled(_step(12, 8), _step(12, 8), colour=(0, 0, 0))[..., 0] < 128
    (s,) = scan_limbs(img, POINTS, mask=mask, style="filled", limbs=FOREARM)
    assert s.half_widths == pytest.approx((12, 8), rel=0.10)
    painted = filled(_step(12, 8), _step(12, 8))
    rgba = np.dstack([painted, np.full(painted.shape[:2], 255, np.uint8)])
    for variant in (rgba, painted / 255.0, painted.mean(axis=2).astype(np.uint8)):
        (v,) = scan_limbs(variant, (["l_elbow", "l_wrist"], np.array([A, B])), limbs=FOREARM)
        assert v.half_widths == pytest.approx((12, 8), rel=0.10)


def _dilated_mask(left, right, grow):
    """A segmentation mask drawn ``grow`` px wide of a limb (as AnimatedDrawings' are, 2-3.5 px)."""
    return filled(lambda t: left(t) + grow, lambda t: right(t) + grow, colour=(0, 0, 0))[..., 0] < 128


def test_a_mask_drawn_wide_of_the_figure_is_moved_in_to_its_edge():
    """A mask 3 px wide of a painted limb: the edges move in to where the paint ends; with no room to
    look inside the mask (mask_margin 0) they stay on the mask, 3 px out."""
    img = filled(_step(12, 8), _step(12, 8))
    mask = _dilated_mask(_step(12, 8), _step(12, 8), 3.0)
    (s,) = scan_limbs(img, POINTS, mask=mask, style="filled", limbs=FOREARM)
    assert s.half_widths == pytest.approx((12, 8), abs=0.5)
    (wide,) = scan_limbs(img, POINTS, mask=mask, style="filled", limbs=FOREARM,
                         settings=ScanSettings(mask_margin=0.0))
    assert wide.half_widths == pytest.approx((15, 11), abs=0.5)


def test_line_art_measured_on_a_wide_mask_keeps_the_outline_middle():
    """Line art whose outline scan fails (a crease drawn along the limb's middle, on its axis) is
    measured on its mask, 4 px wide of the outline: each edge moves in to the outline stroke's middle
    (the limb's contour), not the mask's edge nor the stroke's outer side."""
    h = 1.5  # the outline stroke is 3 px wide, centred on the contour
    outer = _limb_outline(A, B, lambda t: _step(14, 10)(t) + h, lambda t: _step(14, 10)(t) + h)
    inner = _limb_outline(A, B, lambda t: _step(14, 10)(t) - h, lambda t: _step(14, 10)(t) - h)
    crease = _limb_outline(A, B, lambda t: 1.0, lambda t: 1.0)
    img = _render([(outer, (20, 20, 20)), (inner, (250, 250, 250)), (crease, (20, 20, 20))])
    mask = _dilated_mask(_step(14 + h, 10 + h), _step(14 + h, 10 + h), 4.0)
    (alone,) = scan_limbs(img, POINTS, style="line", limbs=FOREARM)
    assert alone.quad is None  # the crease on the axis: the outline scan cannot measure it
    (s,) = scan_limbs(img, POINTS, mask=mask, style="line", limbs=FOREARM)
    assert s.half_widths == pytest.approx((14, 10), abs=0.75)
    (wide,) = scan_limbs(img, POINTS, mask=mask, style="line", limbs=FOREARM, settings=ScanSettings(mask_margin=0.0))
    assert wide.half_widths == pytest.approx((14 + h + 4, 10 + h + 4), abs=0.75)


@pytest.mark.parametrize("width", [1, 2])
@pytest.mark.parametrize("style", ["auto", "line", "filled"])
def test_stick_figure_warns(width, style):
    im = Image.new("RGB", (320, 240), "white")
    ImageDraw.Draw(im).line([A, B], fill=(30, 30, 30), width=width)
    img = np.asarray(im)
    assert drawing_style(img, POINTS, limbs=FOREARM) == "line"
    (s,) = scan_limbs(img, POINTS, limbs=FOREARM, style=style)
    assert s.quad is None and s.half_widths is None
    assert s.warning.startswith("l_forearm: ")
    assert "edge at the axis" in s.warning or "too thin" in s.warning


def test_marker_on_one_outline_of_a_thin_limb():
    """A thin limb drawn with two outlines (their middles 5 px either side of its axis), its markers put
    on the left outline: each station measures from the stroke it sits on to the next one; the quad's
    corners lie on the two outlines. A single line with another stroke more than half the limb's length
    away (another limb) is still a limb drawn as one line; nearer, the two are read as its outlines. A
    line along the middle of an outlined limb (a crease), with strokes as near on both sides, is not an
    outline, nor is the outline of a nearer limb over the limb (its other outline twice as far)."""
    a, d, n = _frame(A, B)
    img = line_art(_step(5, 5), _step(5, 5))
    on_line = {"l_elbow": tuple(a + 5 * n), "l_wrist": tuple(a + d + 5 * n)}
    (s,) = scan_limbs(img, on_line, limbs=FOREARM, style="line")
    assert s.warning is None and s.half_widths == pytest.approx((5, 5), rel=0.15)
    for corner, across in zip(s.quad, (0, 0, -10, -10)):  # from the shifted axis: the left line, the right one
        assert float(np.dot(corner - (a + 5 * n), n)) == pytest.approx(across, abs=1.0)
    # a 100 px limb (searched 80 px out) drawn as one line, another line parallel to it 60 px away
    pa, pb = (50.0, 60.0), (150.0, 60.0)
    for gap, paired in ((60, False), (30, True)):
        im = Image.new("RGB", (320, 240), "white")
        draw = ImageDraw.Draw(im)
        draw.line([pa, pb], fill=(30, 30, 30), width=2)
        draw.line([(pa[0], pa[1] + gap), (pb[0], pb[1] + gap)], fill=(30, 30, 30), width=2)
        (one,) = scan_limbs(np.asarray(im), {"l_elbow": pa, "l_wrist": pb}, limbs=FOREARM, style="line")
        assert (one.quad is not None) == paired, gap
        if paired:  # the two lines as the limb's outlines, 30 px apart
            assert one.half_widths == pytest.approx((15, 15), abs=1.0)
        else:
            assert "edge at the axis" in one.warning
    # a crease along the middle of a limb outlined 12 px either side, the markers on it: not an outline;
    # nor the outline of a nearer limb drawn over this one, whose other outline lies 24 px further
    for left, right in ((12, 12), (12, 24)):
        img = line_art(_step(left, left), _step(right, right))
        crease = Image.fromarray(img)
        ImageDraw.Draw(crease).line([A, B], fill=(30, 30, 30), width=2)
        (s,) = scan_limbs(np.asarray(crease), POINTS, limbs=FOREARM, style="line")
        assert s.quad is None and "edge at the axis" in s.warning, (left, right)


def test_no_edge_within_cap_and_overlap():
    # a line-art limb open on one side: no edge within the cap
    a, d, n = _frame(A, B)
    im = Image.new("RGB", (320, 240), "white")
    ImageDraw.Draw(im).line([tuple(a + 10 * n), tuple(a + d + 10 * n)], fill=(0, 0, 0), width=2)
    (s,) = scan_limbs(np.asarray(im), POINTS, limbs=FOREARM, style="line")
    assert s.quad is None and "no edge within" in s.warning and "right" in s.warning
    # a filled limb with a big blob (a torso) beside its A end: the stations disagree or find nothing
    torso = np.array([a - 2 * n, a + 0.3 * d - 2 * n, a + 0.3 * d - 60 * n, a - 60 * n])
    img = _render([(_limb_outline(A, B, _step(12, 8), _step(12, 8)), (190, 70, 60)), (torso, (60, 90, 200))])
    (s,) = scan_limbs(img, POINTS, limbs=FOREARM, style="filled")
    assert s.quad is None and s.warning is not None



def test_one_end_measured_lends_its_width_to_the_other():
    """A filled limb with another part (a torso) beside its A end: the scan fails there but measures the
    B end on both sides; one_end makes a quadrilateral at B's width at both ends (each side at its own
    distance). A limb measured in full, or at neither end, lends nothing."""
    a, d, n = _frame(A, B)
    torso = np.array([a - 2 * n, a + 0.3 * d - 2 * n, a + 0.3 * d - 60 * n, a - 60 * n])
    img = _render([(_limb_outline(A, B, _step(12, 8), _step(12, 8)), (190, 70, 60)), (torso, (60, 90, 200))])
    (s,) = scan_limbs(img, POINTS, limbs=FOREARM, style="filled")
    assert s.quad is None
    half = one_end(s, A, B)
    assert half is not None and half.stations == s.stations
    assert half.half_widths == pytest.approx((8, 8), abs=0.5)
    np.testing.assert_allclose(half.sides[:, 0], half.sides[:, 1])
    (whole,) = scan_limbs(filled(_step(12, 8), _step(12, 8)), POINTS, limbs=FOREARM)
    assert whole.quad is not None and one_end(whole, A, B) is None
    blank = np.full((240, 320, 3), 255, np.uint8)
    (none,) = scan_limbs(blank, POINTS, limbs=FOREARM, style="filled")
    assert none.quad is None and one_end(none, A, B) is None


def test_missing_markers_and_bad_inputs():
    img = filled(_step(12, 8), _step(12, 8))
    pts = {"l_elbow": A, "l_wrist": B, "l_shoulder": (np.nan, np.nan)}
    out = scan_limbs(img, pts)  # every limb but the forearm lacks a marker: skipped, no entry
    assert [s.limb for s in out] == ["l_forearm"]
    assert scan_limbs(img, {"l_elbow": A}) == []
    with pytest.raises(InputError):
        scan_limbs(img, POINTS, style="pencil")
    with pytest.raises(InputError):
        scan_limbs(img, POINTS, mask=np.ones((10, 10)))
    with pytest.raises(InputError):
        scan_limbs(img[..., :2].reshape(-1), POINTS)
    with pytest.raises(InputError):
        scan_limbs(img, (["l_elbow", "l_wrist"], np.zeros((3, 2))))
    # too short to scan
    (s,) = scan_limbs(img, {"l_elbow": A, "l_wrist": (A[0] + 2, A[1])}, limbs=FOREARM)
    assert s.quad is None and "too short" in s.warning


def test_settings_are_frozen_and_documented_defaults():
    assert SCAN_SETTINGS == ScanSettings()
    with pytest.raises(AttributeError):
        SCAN_SETTINGS.step = 1.0  # type: ignore[misc]
    assert SCAN_SETTINGS.stations_a == (0.20, 0.35) and SCAN_SETTINGS.stations_b == (0.65, 0.80)
    with pytest.raises(InputError):
        ScanSettings(stations_a=(0.4, 0.2))
    with pytest.raises(InputError):
        ScanSettings(step=0)
    # custom settings reach the scan: one station per end, in the middle of each range
    img = filled(_step(12, 8), _step(12, 8))
    (s,) = scan_limbs(img, POINTS, limbs=FOREARM, settings=ScanSettings(stations_per_end=1,
                                                                        stations_a=(0.3, 0.3)))
    assert s.stations == pytest.approx((0.3, 0.725)) and s.half_widths == pytest.approx((12, 8), rel=0.10)


# ------------------------------------------------------------------------------------ real drawings

needs_drawn = pytest.mark.skipif(not DRAWN.is_dir(), reason=f"real drawings not found at {DRAWN}")

_CG_NAMES = {"Head": "head"}
_AD_NAMES = {"hip": "pelvis", "neck": "neck"}
for _side, _p in (("Left", "l_"), ("Right", "r_")):
    for _part, _marker in (("Shoulder", "shoulder"), ("Elbow", "elbow"), ("Hand", "wrist"),
                           ("Hip", "hip"), ("Knee", "knee"), ("Foot", "ankle")):
        _CG_NAMES[f"{_side}-{_part}"] = _p + _marker
        _AD_NAMES[f"{_side.lower()}_{_part.lower()}"] = _p + _marker


def watercolor(frame: str):
    with open(WATERCOLOR / "keypoints.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    pts = {_CG_NAMES[r[0]]: (float(r[1]), float(r[2])) for r in rows if r[3] == frame and r[0] in _CG_NAMES}
    return np.asarray(Image.open(WATERCOLOR / frame)), pts


def character(name: str):
    folder = CHARACTERS / name
    cfg = yaml.safe_load((folder / "char_cfg.yaml").read_text())
    pts = {_AD_NAMES[j["name"]]: tuple(map(float, j["loc"])) for j in cfg["skeleton"] if j["name"] in _AD_NAMES}
    return np.asarray(Image.open(folder / "texture.png")), np.asarray(Image.open(folder / "mask.png")), pts


# Hand measurements. For each limb: perpendicular intensity profiles printed with numpy (nearest pixel,
# 1 px steps out from the axis A→B) at t = 0.20, 0.275, 0.35 and 0.65, 0.725, 0.80 of its length,
# both sides, read by eye. Watercolor-Man (painted on white): the distance to the first pixel that is
# white (within ~25 levels of 255 in every channel; faint tints kept as figure). char1 (purple marker
# on grey paper ~145): the distance to the first clearly inked pixel (luminance below ~100; ink ~50).
# Per station the two sides were averaged; the number below is the median of the three stations at
# each end, in pixels (near A, near B). E.g. Watercolor 0001 l_thigh at t = 0.275 (row y = 138):
# axis x = 70.8, first white pixels at x = 86 (left, +x) and x = 59 (right): 15 and 12 px → 13.5.
WATERCOLOR_HAND = {
    ("0001.jpg", "l_thigh"): (13.3, 14.0),  # the two thighs share one baggy trouser shape
    ("0001.jpg", "r_thigh"): (13.3, 15.5),
    ("0001.jpg", "l_shin"): (19.0, 5.3),  # trouser hem near the knee, then the thin red sock
    ("0020.jpg", "l_upper_arm"): (6.5, 7.8),  # the forward arm, clear of the torso
}
#: to the middle of the outline (a marker stroke about 15 px wide), read on strips across the limb at the
#: stations' mean positions (celproxy.evaluate.widths.HAND_1, measurer 1)
CHAR1_HAND = {
    "l_upper_arm": (38.2, 42.5),
    "r_upper_arm": (36.8, 37.8),
    "l_thigh": (48.8, 51.8),
    "r_thigh": (42.0, 52.5),
}


@needs_drawn
@pytest.mark.parametrize("frame", sorted({f for f, _ in WATERCOLOR_HAND}))
def test_watercolor_man_matches_hand_measurements(frame):
    img, pts = watercolor(frame)
    assert drawing_style(img, pts) == "filled"
    scans = {s.limb: s for s in scan_limbs(img, pts)}
    assert "torso" not in scans and "neck" not in scans  # no pelvis, no neck marker: skipped
    for (f, limb), hand in WATERCOLOR_HAND.items():
        if f != frame:
            continue
        s = scans[limb]
        assert s.warning is None, s.warning
        assert s.half_widths == pytest.approx(hand, rel=0.25), limb


@needs_drawn
def test_watercolor_man_arm_over_the_torso():
    """Both upper arms lie over the shirt in 0001: one side of each scan runs into the torso's paint.
    The left arm is marked along its outline (its one clear side is far narrower than an arm): refused.
    The right arm's clear side is measured and taken as symmetric (one-sided): within 25 % of the
    hand-measured width of the arm where it is clear of the torso (0020)."""
    img, pts = watercolor("0001.jpg")
    scans = {s.limb: s for s in scan_limbs(img, pts)}
    left, right = scans["l_upper_arm"], scans["r_upper_arm"]
    assert left.quad is None and left.warning.startswith("l_upper_arm: ")
    assert right.one_sided and right.half_widths == pytest.approx(WATERCOLOR_HAND["0020.jpg", "l_upper_arm"], rel=0.25)


def test_filled_limb_against_another_is_measured_on_its_clear_side():
    """A painted thigh whose right side touches the other thigh's paint (no paper within reach there):
    its left side is measured and the limb taken as symmetric; a line-art limb open on one side is not."""
    a, d, n = _frame(A, B)
    other = np.array([a - 23 * n, a + d - 21 * n, a + d - 140 * n, a - 140 * n])  # more paint, touching, past the cap
    img = _render([(_limb_outline(A, B, _step(24, 22), _step(24, 22)), (120, 170, 40)), (other, (110, 160, 30))])
    (s,) = scan_limbs(img, POINTS, limbs=FOREARM, style="filled")
    assert s.warning is None and s.one_sided
    assert s.half_widths == pytest.approx((24, 22), rel=0.15)
    (both,) = scan_limbs(filled(_step(12, 8), _step(12, 8)), POINTS, limbs=FOREARM)
    assert not both.one_sided


@needs_drawn
@pytest.mark.parametrize("use_mask", [False, True])
def test_char1_outline_drawing_matches_hand_measurements(use_mask):
    img, mask, pts = character("char1")
    assert drawing_style(img, pts) == "line"
    scans = {s.limb: s for s in scan_limbs(img, pts, mask=mask if use_mask else None)}
    for limb, hand in CHAR1_HAND.items():
        s = scans[limb]
        assert s.warning is None, s.warning
        assert s.half_widths == pytest.approx(hand, rel=0.25), limb
    # the quad's corners lie on the outline, paper 12 px inside; nearly all in the stroke's middle (ink
    # 3 px either side across it; a stroke that runs on along the limb keeps its inner side)
    lum = img[..., :3].astype(float) @ np.array([0.299, 0.587, 0.114])

    def ink(p):
        return lum[int(round(p[1])), int(round(p[0]))] < 110

    middle = 0
    for limb in CHAR1_HAND:
        q = scans[limb].quad
        centre_a, centre_b = (q[0] + q[3]) / 2, (q[1] + q[2]) / 2
        for corner, centre in ((q[0], centre_a), (q[3], centre_a), (q[1], centre_b), (q[2], centre_b)):
            out = (corner - centre) / np.linalg.norm(corner - centre)
            assert (ink(corner) or ink(corner + 3 * out)) and not ink(corner - 12 * out), (limb, corner)
            middle += ink(corner - 3 * out) and ink(corner) and ink(corner + 3 * out)
    assert middle >= 14


@needs_drawn
@pytest.mark.parametrize("use_mask", [False, True])
def test_char4_stick_figure_warns(use_mask):
    """A stick figure: the outline scan finds no limb (each is one pen line) and warns for each; with
    its mask (a silhouette a pen stroke wide around each line) the limbs are measured on the mask, the
    strokes' half-widths (3-12 px; the figure is 216 px wide), where the markers sit beside the lines too."""
    img, mask, pts = character("char4")
    assert drawing_style(img, pts) == "line"
    scans = scan_limbs(img, pts, mask=mask if use_mask else None)
    limbs = {s.limb for s in scans}
    assert {"l_forearm", "r_forearm", "l_thigh", "r_shin"} <= limbs
    if not use_mask:
        for s in scans:
            assert s.quad is None and s.half_widths is None, s.limb
            assert s.warning.startswith(s.limb + ": ")
        return
    limbs = [s for s in scans if s.limb != "torso"]
    measured = [s for s in limbs if s.quad is not None]
    assert len(measured) >= len(limbs) - 1
    for s in measured:
        assert 3.0 <= min(s.half_widths) and max(s.half_widths) <= 12.0, (s.limb, s.half_widths)
    for s in limbs:
        assert (s.quad is None) == (s.warning is not None) and (s.warning is None or s.warning.startswith(s.limb + ": "))


def test_filled_limb_widened_at_one_station_keeps_its_narrow_stations():
    """A painted limb with a blob of paint against it at one station near B (a hand, another limb): a
    silhouette only widens at an overlap, so the narrowest stations (as many as must find an edge) give
    the width when they agree; line art, where a stroke across would narrow it, still refuses."""
    a, d, n = _frame(A, B)

    def blob(t0, t1, out):  # paint against the limb's left side over t0..t1, out to ``out`` px
        return np.array([a + t0 * d + 10 * n, a + t1 * d + 10 * n, a + t1 * d + out * n, a + t0 * d + out * n])

    # the stations near B sit at 0.65, 0.6875, ..., 0.80: the first two run into paint (45 and 20 px),
    # so the five disagree, and the four narrowest agree
    img = _render([(_limb_outline(A, B, _step(14, 12), _step(14, 12)), (120, 170, 40)),
                   (blob(0.64, 0.66, 45), (120, 170, 40)), (blob(0.678, 0.697, 20), (120, 170, 40))])
    (s,) = scan_limbs(img, POINTS, limbs=FOREARM, style="filled")
    assert s.warning is None
    assert s.half_widths == pytest.approx((14, 12), rel=0.15)


def test_filled_stroke_beside_its_markers_is_measured():
    """A limb drawn as one thick stroke (filled, 14 px wide) with its markers 9 px beside it (off the
    figure) or along its edge: each station measures the strip nearest it, its half-width 7 px."""
    for offset in (9.0, 6.0):
        stroke = _limb_outline(A, B, lambda t: -offset + 7.0, lambda t: offset + 7.0)  # centred offset px right
        (s,) = scan_limbs(_render([(stroke, (30, 30, 30))]), POINTS, limbs=FOREARM, style="filled")
        assert s.warning is None, (offset, s.warning)
        assert s.half_widths == pytest.approx((7.0, 7.0), abs=1.0), offset
    far = _limb_outline(A, B, lambda t: -40.0, lambda t: 48.0)  # a stroke 44 px away: another limb's
    (s,) = scan_limbs(_render([(far, (30, 30, 30))]), POINTS, limbs=FOREARM, style="filled")
    assert s.quad is None


def test_painted_edge_is_measured_inside_its_halo():
    """A painted limb whose edge is soft (blurred over a few pixels, as watercolour and JPEG leave it): the
    scan ends it where its contrast with the paper has fallen to ``paint_edge_fraction`` (0.35) of the
    paint's, close to the drawn edge (0.4 σ outside it for a blur of σ px: 1 px here); the first
    paper-coloured pixel lies well outside it."""
    from dataclasses import replace

    from PIL import ImageFilter

    img = Image.fromarray(filled(_step(12, 12), _step(12, 12))).filter(ImageFilter.GaussianBlur(2.5))
    (s,) = scan_limbs(np.asarray(img), POINTS, limbs=FOREARM, style="filled")
    assert s.half_widths == pytest.approx((13, 13), abs=0.5)
    # at the first paper-coloured pixel (fraction 0: the halo kept as paint) it is wider
    (wide,) = scan_limbs(np.asarray(img), POINTS, limbs=FOREARM, style="filled",
                         settings=replace(SCAN_SETTINGS, paint_edge_fraction=0.0))
    assert min(wide.half_widths) > max(s.half_widths) + 1.5
