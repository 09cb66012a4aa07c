"""Scanning a drawing for the thickness of its limbs (paper §3.4.2; METHOD.md step 4b).

For a limb between markers A and B, the quadrilateral p1 p2 p3 p4 that level 2 back-projects is found
by walking outward from the 2D segment A→B, perpendicular to it, until the edge of the drawn limb:

- line art (dark outlines on a light background, the interior light): the edge is the middle of the
  outline stroke, found from its first *dark* pixel (the paper's "first black pixel", the stroke's inner
  side: the same for a thin pen line, half a stroke short on a thick marker line) to where the stroke
  ends; a station whose axis point lies on a stroke (the marker put on one of a thin limb's two
  outlines) measures from that stroke to the next one;
- filled, painted figures (the interior coloured): the edge is where the paint ends, a little inside
  the first *background* pixel (a pixel close to the background colour, estimated from the image
  border): where the paint's contrast with the paper falls to ``paint_edge_fraction`` of its largest
  across the edge's faint halo; or ``mask == 0`` when a segmentation mask is given.

Each limb is scanned at several stations near each end (by default 20–35 % and 65–80 % of its length,
away from the joints where limbs overlap), on both sides, and the median per side and end is kept.
The quadrilateral's corners lie on the edges found, at the stations' mean positions along the axis
(27.5 % and 72.5 % by default; :attr:`LimbScan.stations`), each side at its own distance.
A limb whose scan cannot be trusted gets no quadrilateral but a warning naming the limb and the
reason (no edge within the search cap; an edge right at the axis: a limb drawn as one line; stations
that disagree: an overlap; two sides that disagree: edges from different strokes; a limb too thin);
the caller then uses a default radius.

Conventions: images are arrays (never paths), ``(H, W)`` gray or ``(H, W, 3|4)`` RGB(A), uint8 (or
any integer type, scaled by its maximum) or float in [0, 1]. Pixel ``(row i, column j)`` has its
centre at ``x = j, y = i``; x to the right, y down; points are in pixels. "Left" of A→B is the left as
the image is displayed: the unit normal ``n = (d_y, −d_x) / |d|`` for ``d = B − A``.

Nothing here issues Python warnings: problems come back as strings in :attr:`LimbScan.warning`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import distance_transform_edt, map_coordinates

from ..config import SCAN_SETTINGS, ScanSettings
from ..core.images import as_float_image, border_colour, over_white
from ..core.markers import LIMBS, Limb
from ..errors import InputError

__all__ = ["ScanSettings", "LimbScan", "SCAN_SETTINGS", "drawing_style", "scan_limbs", "STYLES", "one_end"]

# ScanSettings and SCAN_SETTINGS live in celproxy.config (the one home of tolerances); re-exported here.

#: The drawing styles :func:`scan_limbs` knows.
STYLES: tuple[str, ...] = ("line", "filled")




@dataclass(frozen=True)
class LimbScan:
    """The scan of one limb.

    limb : the limb's name (``l_forearm``).
    quad : (4, 2) float pixels, p1 p2 p3 p4 going round (p1, p2 on the left of A→B near A and near B;
        p3, p4 on the right near B and near A), at the stations' mean positions along the axis; None when
        the scan failed.
    half_widths : (near A, near B) pixels, each the mean of its two sides; None when the scan failed.
    warning : why the scan failed ("<limb>: <reason>"); None when it succeeded.
    stations : (t_A, t_B), the fractions of A→B where the quad's ends lie (where the half-widths hold).
    one_sided : at an end, only one side had a clear edge (the other against another limb, or the scan
        disagreeing there): the limb is taken as symmetric about its axis at that end.
    """

    limb: str
    quad: np.ndarray | None
    half_widths: tuple[float, float] | None
    warning: str | None
    stations: tuple[float, float] | None = None
    one_sided: bool = False
    #: (2 sides: left, right; 2 ends: near A, near B) pixels, each side's edge distance from the axis where
    #: it was measured (NaN where not), also when the scan as a whole failed; None when not scanned.
    sides: np.ndarray | None = field(default=None, compare=False, repr=False)
    #: line art: the median width (pixels) of the outline strokes at the ends measured in full; None
    #: where none was (a filled figure, a limb drawn as one line).
    outline: float | None = field(default=None, compare=False, repr=False)


# ---------------------------------------------------------------------------------------------
# Inputs
# ---------------------------------------------------------------------------------------------


def _as_float_image(image: np.ndarray) -> np.ndarray:
    """(H, W, C) float64 in [0, 1], C = 1 or 3, alpha composited over white."""
    a = np.asarray(image)
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (1, 2, 3, 4)) or a.shape[0] < 2 or a.shape[1] < 2:
        raise InputError(f"image must be (H, W) gray or (H, W, 3|4) RGB(A), got shape {np.shape(image)}",
                         field="image")
    if not (a.dtype == bool or np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
        raise InputError(f"image must be integer or float, got dtype {a.dtype}", field="image")
    if np.issubdtype(a.dtype, np.floating) and not np.all(np.isfinite(a)):
        raise InputError("image has non-finite values", field="image")
    return over_white(as_float_image(a)).astype(float)


def _as_mask(mask: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray | None:
    if mask is None:
        return None
    m = np.asarray(mask)
    if m.ndim == 3:
        m = m[..., 0]
    if m.shape != shape:
        raise InputError(f"mask shape {m.shape} does not match the image's {shape}", field="mask")
    return (m > 0).astype(float)


def _points_dict(points) -> dict[str, np.ndarray]:
    """Marker name → (2,) pixels, dropping absent (NaN) markers."""
    if isinstance(points, Mapping):
        items = list(points.items())
    else:
        try:
            names, arr = points
        except (TypeError, ValueError):
            raise InputError("points must be {name: (x, y)} or (names, (M, 2) array)", field="points") from None
        arr = np.asarray(arr, dtype=float)
        names = list(names)
        if arr.shape != (len(names), 2):
            raise InputError(f"points array must be ({len(names)}, 2) for {len(names)} names, got {arr.shape}",
                             field="points")
        items = list(zip(names, arr))
    out = {}
    for name, p in items:
        if p is None:
            continue
        q = np.asarray(p, dtype=float).reshape(-1)
        if q.shape != (2,):
            raise InputError(f"point {name!r} must be (x, y), got {p!r}", field="points")
        if np.all(np.isfinite(q)):
            out[str(name)] = q
    return out


def _background(img: np.ndarray, settings: ScanSettings) -> np.ndarray:
    """(C,) the median colour of the image's border strip."""
    return border_colour(img, settings.border_of_image)


def _luminance(img: np.ndarray) -> np.ndarray:
    if img.shape[-1] == 1:
        return img[..., 0]
    return img @ np.array([0.299, 0.587, 0.114])


def _background_distance(img: np.ndarray, bg: np.ndarray) -> np.ndarray:
    return np.max(np.abs(img - bg), axis=-1)


def _edge_field(img: np.ndarray, mask: np.ndarray | None, style: str, settings: ScanSettings):
    """A field that is ≥ 0 on edge pixels, and its value outside the image (a background pixel)."""
    bg = _background(img, settings)
    if style == "line":
        bg_lum = max(float(_luminance(bg[None, None])[0, 0]), 1e-6)
        field = (1.0 - _luminance(img) / bg_lum) - settings.dark_contrast
        outside = -settings.dark_contrast
        if mask is not None:  # the mask's boundary bounds the search too
            field = np.maximum(field, 0.5 - mask)
            outside = 0.5
        return field, outside
    if mask is not None:
        return 0.5 - mask, 0.5
    return settings.background_tolerance - _background_distance(img, bg), settings.background_tolerance


def _sample(field: np.ndarray, xy: np.ndarray, cval: float, order: int = 1) -> np.ndarray:
    """Bilinear samples of a 2D field at points ``xy`` (..., 2) pixels."""
    flat = xy.reshape(-1, 2)
    v = map_coordinates(field, [flat[:, 1], flat[:, 0]], order=order, mode="constant", cval=cval)
    return v.reshape(xy.shape[:-1])


# ---------------------------------------------------------------------------------------------
# Style
# ---------------------------------------------------------------------------------------------


def _segments(points, limbs: Sequence[Limb]) -> np.ndarray:
    """(K, 2, 2) limb segments from a (K, 2, 2) array or from the points forms of :func:`scan_limbs`."""
    if isinstance(points, np.ndarray) and points.ndim == 3:
        p = np.asarray(points, dtype=float)
        if p.shape[1:] != (2, 2):
            raise InputError(f"segments must be (K, 2, 2), got shape {p.shape}", field="points")
        return p[np.all(np.isfinite(p), axis=(1, 2))]
    pts = _points_dict(points)
    segs = [[pts[lb.start], pts[lb.end]] for lb in limbs if lb.start in pts and lb.end in pts]
    return np.array(segs, dtype=float).reshape(-1, 2, 2)


def drawing_style(
    image: np.ndarray,
    points,
    *,
    limbs: Sequence[Limb] = LIMBS,
    settings: ScanSettings = SCAN_SETTINGS,
) -> str:
    """Whether a drawing is line art (``"line"``) or a filled, painted figure (``"filled"``).

    Samples the image along the limb axes (over the stations' span, 20–80 % by default). In a filled
    figure the axis runs through paint: pixels unlike the background colour (estimated from the image
    border), well inside the painted region (``paint_depth_of_figure``). In line art it runs through the
    light interior, which has the background's colour; in a stick figure along the strokes themselves,
    which are thin beside the figure. "filled" when at least ``filled_fraction`` of the samples is paint.

    Parameters
    ----------
    image : (H, W) or (H, W, 3|4) array
    points : (K, 2, 2) array of segments ``[[xA, yA], [xB, yB]]``, pixels, or the points of
        :func:`scan_limbs` (``{marker: (x, y)}`` or ``(names, (M, 2) array)``), whose ``limbs`` give the
        segments.

    Raises
    ------
    InputError
        No segment of non-zero length lies inside the image.
    """
    img = _as_float_image(image)
    segs = _segments(points, limbs)
    h, w = img.shape[:2]
    lo, hi = settings.stations_a[0], settings.stations_b[1]
    xy = []
    for a, b in segs:
        length = float(np.hypot(*(b - a)))
        if length <= 0:
            continue
        t = np.linspace(lo, hi, max(2, int(math.ceil(length * (hi - lo)))))[:, None]
        q = a + t * (b - a)
        xy.append(q[(q[:, 0] >= 0) & (q[:, 0] <= w - 1) & (q[:, 1] >= 0) & (q[:, 1] <= h - 1)])
    xy = np.concatenate(xy) if xy else np.zeros((0, 2))
    if len(xy) == 0:
        raise InputError("no limb axis lies inside the image: cannot tell the drawing style", field="points")
    ends = segs.reshape(-1, 2)
    size = float(np.hypot(*(ends.max(axis=0) - ends.min(axis=0))))
    figure = _background_distance(img, _background(img, settings)) > settings.background_tolerance
    depth = distance_transform_edt(figure)  # 0 on background, else pixels to the nearest background pixel
    paint = _sample(depth, xy, cval=0.0, order=0) >= max(settings.paint_depth_of_figure * size, 1.0)
    return "filled" if paint.mean() >= settings.filled_fraction else "line"


# ---------------------------------------------------------------------------------------------
# Scan
# ---------------------------------------------------------------------------------------------


def _first_edge(e: np.ndarray, r: np.ndarray, run: int) -> np.ndarray:
    """Distance of the first edge along each ray (NaN where none): e (R, N) ≥ 0 on edge samples."""
    ok = e >= 0
    if run > 1:
        pad = np.concatenate([ok, np.zeros((ok.shape[0], run - 1), bool)], axis=1).astype(np.int32)
        cs = np.concatenate([np.zeros((ok.shape[0], 1), np.int32), np.cumsum(pad, axis=1)], axis=1)
        ok = (cs[:, run:run + ok.shape[1]] - cs[:, :ok.shape[1]]) == run
    found = ok.any(axis=1)
    idx = np.argmax(ok, axis=1)
    rows = np.arange(e.shape[0])
    prev = np.maximum(idx - 1, 0)
    e0, e1 = e[rows, prev], e[rows, idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(e0 < e1, np.clip(e0 / (e0 - e1), 0.0, 1.0), 1.0)
    step = r[1] - r[0] if len(r) > 1 else 0.0
    dist = np.where(idx == 0, 0.0, r[prev] + frac * step)
    return np.where(found, dist, np.nan)


def _spread(span: tuple[float, float], k: int) -> np.ndarray:
    """k stations evenly spaced over ``span`` (its ends included); one station sits in its middle."""
    return np.linspace(*span, k) if k > 1 else np.array([0.5 * (span[0] + span[1])])


def _off_figure_stations(dist: np.ndarray, e: np.ndarray, r: np.ndarray, run: int, reach: float,
                         min_side: float) -> None:
    """Filled figures: a station whose axis point lies off the figure (markers a few pixels beside a
    limb drawn as one thick stroke) measures the strip of figure nearest it along its normal, within
    ``reach`` pixels, and one whose axis point lies within ``min_side`` of the figure's edge measures
    the cross-section through it: its width, split evenly between the two sides. dist (side, end,
    station) the first-edge distances, updated in place; e (side, end, station, sample) the edge field
    along the rays (≥ 0 off the figure), r (sample,) their distances."""
    off = (e[0, ..., 0] >= 0) & (e[1, ..., 0] >= 0)  # (end, station): the axis point is off the figure
    for j, i in zip(*np.nonzero(off)):
        best = None
        for s in range(2):
            inside = np.flatnonzero(e[s, j, i] < 0)
            if not len(inside) or r[inside[0]] > reach:
                continue
            start = inside[0]
            out = _first_edge(e[s, j, i, start:][None], r[start:] - r[start], run)[0]
            if np.isfinite(out) and (best is None or r[start] < best[0]):
                best = (r[start], out)
        if best is not None:
            dist[:, j, i] = 0.5 * best[1]
    # an axis point inside the figure but at its edge (the marker line along one side of the stroke):
    # the cross-section's width, split evenly
    near = np.isfinite(dist).all(axis=0) & (dist.min(axis=0) < min_side)
    dist[:, near] = 0.5 * dist[:, near].sum(axis=0)


def _agree(widths: np.ndarray, settings: ScanSettings) -> bool:
    """Whether a side's station widths agree: their interquartile range within ``max_spread`` of their
    median plus ``spread_slack`` pixels."""
    q1, q3 = np.percentile(widths, [25, 75])
    return bool(q3 - q1 <= settings.max_spread * abs(float(np.median(widths))) + settings.spread_slack)


def _half_maximum(dist: np.ndarray, e: np.ndarray, r: np.ndarray, tol: float, fraction: float) -> np.ndarray:
    """Painted figures: each ray's edge moved in from the first background pixel to where the paint's
    contrast with the paper falls to ``fraction`` of its largest inside the limb, across the edge's
    faint halo only (the samples between there and the background pixel; a light patch inside the limb,
    away from the edge, is not crossed). dist (...) the first-background distances (NaN: none), e (...,
    R) the field along the rays (tol − the colour distance from the background), r (R,) their
    distances."""
    out = dist.copy()
    flat_d, flat_e = out.reshape(-1), e.reshape(-1, e.shape[-1])
    for i in np.flatnonzero(np.isfinite(flat_d)):
        k = int(np.searchsorted(r, flat_d[i]))  # the samples before the edge lie inside the limb
        if k < 2:
            continue
        contrast = tol - flat_e[i, :k]
        half = fraction * float(contrast.max())
        if half <= tol:
            continue
        j = k - 1
        while j > 0 and contrast[j] < half:  # back across the halo
            j -= 1
        if j == k - 1:
            continue
        c0, c1 = contrast[j], contrast[j + 1]  # c0 ≥ half > c1: the crossing between samples j and j + 1
        flat_d[i] = r[j] + (c0 - half) / (c0 - c1) * (r[j + 1] - r[j])
    return out


def _within_mask(dist: np.ndarray, mask_e: np.ndarray, e: np.ndarray, r: np.ndarray, line: bool, margin: float,
                 min_side: float, min_cap: float, max_of_inner: float) -> np.ndarray:
    """A segmentation mask's edges moved in to the drawing's own edge where it lies just inside them:
    masks are drawn a little wide of the figure (AnimatedDrawings' lie 2-3.5 px beyond its last
    non-background pixel, measured on char1-char4), and an edge a mask puts on the outline's outer side
    (line art) or past the paint (a filled figure) widens every limb by that much. Where the last
    figure sample before a ray's mask edge lies within ``margin`` pixels of it, the edge becomes: line
    art, the middle of that outline stroke (as :func:`_stroke_centres` puts it, a stroke at most
    max(``min_cap``, ``max_of_inner`` × its inner distance) wide, with the limb's light interior inside
    it on the mask and at least ``min_side`` and the stroke's width deep; a limb drawn as one line, a
    stroke with paper inside it (a stick figure's line beside its axis), a thin interior (a line's light
    core, the mask's margin beside a line along the axis) or a dark region keeps the mask's edge); a
    filled figure, where its paint ends (the first background pixel; the caller moves it inside the
    halo). Elsewhere (no figure pixel near the mask's edge: a pale limb, a mask drawn wider still) the
    mask's edge stays. dist (...) the mask's edge distances (NaN: none), mask_e (..., R) the mask's field
    along the rays (≥ 0 off the mask), e (..., R) the image's (line art: ≥ 0 dark; filled: ≥ 0
    background), r (R,) their distances."""
    out = dist.copy()
    flat_d, flat_e, flat_m = out.reshape(-1), e.reshape(-1, e.shape[-1]), mask_e.reshape(-1, mask_e.shape[-1])
    step = r[1] - r[0] if len(r) > 1 else 1.0
    for i in np.flatnonzero(np.isfinite(flat_d)):
        k = int(np.searchsorted(r, flat_d[i]))  # samples before k lie inside the mask
        lo = int(np.searchsorted(r, flat_d[i] - margin))
        figure = flat_e[i, lo:k] >= 0 if line else flat_e[i, lo:k] < 0
        hit = np.flatnonzero(figure)
        if not len(hit):
            continue
        j = lo + int(hit[-1])  # the last figure sample inside the mask's edge
        if line:
            j0 = j
            while j0 > 0 and flat_e[i, j0 - 1] >= 0:
                j0 -= 1
            # the limb's light interior inside the stroke, on the mask (not paper beside a stick
            # figure's line) and at least as wide as the stroke (not a line's light core, nor the mask's
            # margin beside a line along the axis), and a stroke, not a dark region
            w = r[j] - r[j0]
            if r[j0] >= max(min_side, w) and flat_m[i, j0 - 1] < 0 and w <= max(min_cap, max_of_inner * r[j0]):
                flat_d[i] = 0.5 * (r[j0] + r[j])
        else:
            c0, c1 = flat_e[i, j], flat_e[i, min(j + 1, flat_e.shape[1] - 1)]
            flat_d[i] = r[j] + (c0 / (c0 - c1) if c1 > c0 else 1.0) * step
    return out


def _stroke_centres(dist: np.ndarray, s: np.ndarray, r: np.ndarray, min_side: float, max_of_inner: float,
                    min_cap: float) -> tuple[np.ndarray, np.ndarray]:
    """Line art: each ray's edge moved from the outline's inner side (its first dark sample) to the middle
    of the outline stroke, where the stroke ends within max(``min_cap``, ``max_of_inner`` × the inner
    distance) — a stroke, not a dark region beside the limb (a shoe, hair). Edges at the axis (nearer than
    ``min_side``: the marker on a line) are left alone. dist (...) the inner distances (NaN: none), s
    (..., R) the darkness along the rays (≥ 0 dark, without a mask), r (R,) their distances. Returns
    (the edges, the strokes' widths: NaN where the edge was left alone)."""
    out = dist.copy()
    width = np.full(dist.shape, np.nan)
    flat_d, flat_s, flat_w = out.reshape(-1), s.reshape(-1, s.shape[-1]), width.reshape(-1)
    step = r[1] - r[0] if len(r) > 1 else 1.0
    for i in np.flatnonzero(np.isfinite(flat_d) & (flat_d >= min_side)):
        k0 = int(np.searchsorted(r, flat_d[i]))
        light = np.flatnonzero(flat_s[i, k0:] < 0)
        if not len(light):
            continue
        k = k0 + int(light[0])  # the first light sample past the stroke: the crossing lies in [k - 1, k]
        c0, c1 = flat_s[i, k - 1], flat_s[i, k]
        end = r[k - 1] + (c0 / (c0 - c1) if c0 > c1 else 1.0) * step
        w = end - flat_d[i]
        if 0 <= w <= max(min_cap, max_of_inner * flat_d[i]):
            flat_d[i] += 0.5 * w
            flat_w[i] = w
    return out, width


def _runs(dark: np.ndarray, r: np.ndarray) -> list[tuple[float, float]]:
    """The dark runs along one ray, (start, end) distances: dark (R,) bool, r (R,) distances."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], dark.astype(np.int8), [0]])))
    return [(float(r[a]), float(r[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


def _along(sd: np.ndarray, at: float, r: np.ndarray, fraction: float) -> bool:
    """Whether a stroke runs along the limb at signed offset ``at`` (+ to the left) pixels from its axis:
    dark there at ``fraction`` of one end's stations or more. sd (side, station, R) the darkness along
    the rays, r (R,) their distances."""
    k = min(int(np.searchsorted(r, abs(at))), len(r) - 1)
    return bool(np.mean(sd[0 if at >= 0 else 1, :, k] >= 0) >= fraction)


def _on_one_contour(sd: np.ndarray, e: np.ndarray, r: np.ndarray, min_side: float,
                    max_width: float, ambiguity: float, parallel: float) -> tuple[np.ndarray, np.ndarray]:
    """Line art: stations whose axis point lies on (or within ``min_side`` of) a stroke — the marker put on
    one of a thin limb's two outlines. Along the station's whole normal line the stroke at the axis is
    one contour (its middle at c, signed, + to the left) and the nearest next stroke on either side the
    other (its middle at m), when the limb between them is at most ``max_width`` pixels wide and the
    other side's next stroke is more than ``ambiguity`` times as far (else the stroke at the axis may run
    along the limb's middle, a crease or a seam, with the outlines either side), and when both strokes
    run along the limb: dark at their offsets at ``parallel`` of the end's stations (a line across the
    limb, such as another limb's outline over it, is dark at one). sd (side,
    end, station, R) the darkness along the rays (≥ 0 dark, no mask), e the same rays' edge field (≥ 0
    on an edge or off the mask: the search ends there), r (R,) their distances. Returns the per-side
    edge distances (side, end, station) — m on the far contour's side, −c on the other (the limb need
    not straddle its axis) — and where they hold (end, station) bool."""
    dist = np.full(sd.shape[:3], np.nan)
    found = np.zeros(sd.shape[1:3], bool)
    for j in range(sd.shape[1]):
        for i in range(sd.shape[2]):
            runs = []
            for side, sign in ((0, 1.0), (1, -1.0)):
                dark = sd[side, j, i] >= 0
                off = np.flatnonzero((e[side, j, i] >= 0) & ~dark)  # off the mask: nothing further counts
                n = int(off[0]) if len(off) else len(r)
                runs.append([(sign * a, sign * b) for a, b in _runs(dark[:n], r[:n])])
            at_axis = [q for q in runs[0] + runs[1] if min(abs(q[0]), abs(q[1])) < min_side]
            if not at_axis:
                continue
            lo = min(min(q) for q in at_axis)
            hi = max(max(q) for q in at_axis)  # the axis stroke spans [lo, hi] (both rays start in it)
            c = 0.5 * (lo + hi)
            beyond = [(0, 0.5 * (a + b)) for a, b in runs[0] if min(a, b) > hi] + \
                     [(1, 0.5 * (a + b)) for a, b in runs[1] if max(a, b) < lo]
            if not beyond:
                continue
            side, m = min(beyond, key=lambda q: abs(q[1] - c))
            if abs(m - c) > max_width:
                continue
            if any(o != side and abs(mo - c) < ambiguity * abs(m - c) for o, mo in beyond):
                continue  # strokes about as near on both sides: a line along the limb's middle (a crease)
            if not (_along(sd[:, j], c, r, parallel) and _along(sd[:, j], m, r, parallel)):
                continue  # a line across the limb (another limb's outline), not one running beside its axis
            dist[side, j, i] = abs(m)
            dist[1 - side, j, i] = -c if side == 0 else c
            found[j, i] = True
    return dist, found


def _scan_one(limb: Limb, a: np.ndarray, b: np.ndarray, field: np.ndarray, outside: float,
              image_side: float, settings: ScanSettings, filled: bool = False, graded: bool = False,
              stroke: tuple[np.ndarray, float] | None = None,
              in_mask: tuple[str, np.ndarray, float] | None = None) -> LimbScan:
    """One limb's scan. stroke: line art's darkness field (≥ 0 dark, no mask) and its value outside the
    image, to put the edges at the outline strokes' middles (:func:`_stroke_centres`) and to measure a
    limb whose marker lies on one of its outlines (:func:`_on_one_contour`). in_mask: scanning a mask
    (``field`` its edge field), the drawing's style (``"line"`` or ``"filled"``), the image's own field
    in that style (line art's darkness, a filled figure's paint: :func:`_edge_field` without the mask)
    and its value outside the image, to move each mask edge in to the drawing's edge just inside it
    (:func:`_within_mask`)."""
    d = b - a
    length = float(np.hypot(*d))
    if length < settings.min_length:
        return LimbScan(limb.name, None, None,
                        f"{limb.name}: too short in the image ({length:.1f} px < {settings.min_length:g} px)")
    u = d / length
    n = np.array([u[1], -u[0]])  # left of A→B as displayed (y down)
    cap = min(settings.max_half_width_of_length * length, settings.max_half_width_of_image * image_side)
    r = np.arange(0.0, cap + 0.5 * settings.step, settings.step)
    run = max(1, int(round(settings.edge_run / settings.step)))
    k = max(1, int(settings.stations_per_end))
    ts = np.array([_spread(settings.stations_a, k), _spread(settings.stations_b, k)])  # (2 ends, k)
    stations = (float(ts[0].mean()), float(ts[1].mean()))
    centres = a + ts[..., None] * d  # (2, k, 2)
    sides = np.array([1.0, -1.0])  # left, right
    # rays (side, end, station, sample, xy)
    xy = (centres[None, :, :, None, :]
          + sides[:, None, None, None, None] * r[None, None, None, :, None] * n)
    e = _sample(field, xy, outside)
    dist = _first_edge(e.reshape(-1, len(r)), r, run).reshape(2, 2, k)  # (side, end, station)
    if in_mask is not None:
        ie = _sample(in_mask[1], xy, in_mask[2])
        moved = _within_mask(dist, e, ie, r, in_mask[0] == "line", settings.mask_margin, settings.min_side,
                             settings.stroke_min_cap, settings.stroke_of_inner)
        if in_mask[0] == "filled":  # paint against paper there: inside its faint halo, as without a mask
            moved = np.where(moved != dist, _half_maximum(moved, ie, r, settings.background_tolerance,
                                                          settings.paint_edge_fraction), moved)
        dist = moved
    if graded:
        dist = _half_maximum(dist, e, r, settings.background_tolerance, settings.paint_edge_fraction)
    contour = np.zeros((2, k), bool)  # (end, station): measured between the stroke at the axis and the next
    widths = np.full((2, 2, k), np.nan)  # (side, end, station): the outline strokes' widths (line art)
    if stroke is not None:
        sd = e if stroke[0] is field else _sample(stroke[0], xy, stroke[1])  # without a mask: the same field
        dist, widths = _stroke_centres(dist, sd, r, settings.min_side, settings.stroke_of_inner,
                                       settings.stroke_min_cap)
        at_axis = (np.isfinite(dist) & (dist < settings.min_side)).any(axis=0)  # (end, station)
        if at_axis.any():
            pair, found = _on_one_contour(sd, e, r, settings.min_side, settings.contour_pair_of_length * length,
                                          settings.contour_ambiguity, settings.min_valid_fraction)
            contour = at_axis & found
            dist = np.where(contour[None], pair, dist)
    if filled:
        _off_figure_stations(dist, e, r, run, settings.off_figure_of_length * length, settings.min_side)

    side_name = ("left", "right")
    end_name = (limb.start, limb.end)
    values = np.full((2, 2), np.nan)
    reasons: dict[tuple[int, int], str] = {}
    against = np.zeros((2, 2), bool)  # no edge at all on that side: the limb lies against more paint
    for s in range(2):
        for j in range(2):
            v = dist[s, j]
            at_axis = np.isfinite(v) & (v < settings.min_side) & ~contour[j]
            valid = np.isfinite(v) & ~at_axis
            if valid.sum() < settings.min_valid_fraction * k:
                if at_axis.sum() >= np.isnan(v).sum():
                    reasons[s, j] = ("edge at the axis (a limb drawn as a single line, a marker off the figure, "
                                     f"or a line across the limb) on the {side_name[s]} near {end_name[j]}")
                else:
                    reasons[s, j] = f"no edge within {cap:.0f} px on the {side_name[s]} near {end_name[j]}"
                    against[s, j] = True
                continue
            good = v[valid]
            if not _agree(good, settings) and filled:
                # a silhouette only widens where another part overlaps the limb (an arm at the
                # shoulder, a foot at the ankle): the narrowest stations, as many as must find an edge,
                # are the limb itself when they agree
                good = np.sort(good)[:max(1, math.ceil(settings.min_valid_fraction * k))]
            if not _agree(good, settings):
                reasons[s, j] = (f"stations disagree on the {side_name[s]} near {end_name[j]} "
                                 f"({np.min(v[valid]):.0f}–{np.max(v[valid]):.0f} px; an overlap?)")
                continue
            values[s, j] = float(np.median(good))
    both = ~np.isnan(values).any(axis=0)  # (end,): both sides measured
    thin = max(settings.min_half_width, settings.min_half_width_of_length * length)
    with np.errstate(invalid="ignore"):
        lo_hi = np.sort(values, axis=0)
        end_ok = (both & (values.mean(axis=0) >= thin)
                  & ((lo_hi[1] <= settings.max_side_ratio * lo_hi[0] + settings.spread_slack) | contour.any(axis=1)))
    partial = np.where(end_ok[None], values, np.nan)  # the ends measured in full, for a caller's second try
    w_ok = widths[:, end_ok]
    outline = float(np.median(w_ok[np.isfinite(w_ok)])) if np.isfinite(w_ok).any() else None
    one_sided = False
    if reasons:
        # a limb against another (the thighs at the crotch, a leg against the hip) shows one clear side:
        # where one side of an end finds no edge at all and the other a clear one, the limb is taken as
        # symmetric there (not where a side's stations disagree or meet a line: an overlap, a stroke)
        unmeasured = np.isnan(values)
        # line art draws every limb's outline, so an open side there is no limb against another; and a
        # side much narrower than the limb's length puts the axis at the figure's edge, not its middle
        # (an arm over the torso, marked along its outline), where symmetry would halve the width
        measured = np.where(unmeasured, -np.inf, values).max(axis=0)  # (end,) the wider measured side
        narrow = measured < settings.one_sided_min_of_length * length
        if (not (settings.one_sided and filled) or unmeasured.all(axis=0).any() or (unmeasured & ~against).any()
                or (narrow & unmeasured.any(axis=0)).any()):
            return LimbScan(limb.name, None, None, f"{limb.name}: {next(iter(reasons.values()))}", stations,
                            sides=partial, outline=outline)
        for j in range(2):
            if unmeasured[:, j].any():
                values[:, j] = measured[j]
        one_sided = True
    for j in np.flatnonzero(both & ~contour.any(axis=1)):  # between two contours one side may be ~0
        lo_side, hi_side = np.sort(values[:, j])
        if hi_side > settings.max_side_ratio * lo_side + settings.spread_slack:
            return LimbScan(limb.name, None, None,
                            f"{limb.name}: the sides disagree near {end_name[j]} ({values[0, j]:.0f} px left, "
                            f"{values[1, j]:.0f} px right; the edges belong to different strokes?)",
                            stations, sides=partial, outline=outline)
    half = values.mean(axis=0)  # (end,)
    if np.any(half < thin):
        return LimbScan(limb.name, None, None,
                        f"{limb.name}: too thin ({np.min(half):.1f} px half-width < {thin:.1f} px; "
                        "a stick figure?)", stations, sides=partial, outline=outline)
    return _measured(limb.name, a, d, values, stations, one_sided, outline)


def _measured(name: str, a: np.ndarray, d: np.ndarray, values: np.ndarray,
              stations: tuple[float, float], one_sided: bool, outline: float | None = None) -> LimbScan:
    """The scan of a limb from A along d = B − A whose sides' edges are ``values`` (2 sides, 2 ends)
    pixels from the axis at the ``stations``."""
    u = d / float(np.hypot(*d))
    n = np.array([u[1], -u[0]])  # left of A→B as displayed, as in _scan_one
    t_a, t_b = stations
    c_a, c_b = a + t_a * d, a + t_b * d
    quad = np.array([
        c_a + values[0, 0] * n,
        c_b + values[0, 1] * n,
        c_b - values[1, 1] * n,
        c_a - values[1, 0] * n,
    ])
    half = values.mean(axis=0)
    return LimbScan(name, quad, (float(half[0]), float(half[1])), None, stations, one_sided, values.copy(), outline)


def one_end(scan: LimbScan, a, b) -> LimbScan | None:
    """A failed scan that measured one end of the limb in full (both sides), the other end borrowed from
    it (a cylinder at that end's width, each side at its own distance): a torso whose stations near the
    neck run along the shoulder line, a forearm whose stations near the wrist cross the hand. None
    when the scan succeeded, or measured neither end or both. a, b : (2,) the limb's markers, pixels."""
    if scan.quad is not None or scan.sides is None or scan.stations is None:
        return None
    done = np.isfinite(scan.sides).all(axis=0)  # (end,)
    if done.sum() != 1:
        return None
    j = int(np.flatnonzero(done)[0])
    values = np.repeat(scan.sides[:, j:j + 1], 2, axis=1)
    a, b = np.asarray(a, float), np.asarray(b, float)
    return _measured(scan.limb, a, b - a, values, scan.stations, scan.one_sided, scan.outline)


def scan_limbs(
    image: np.ndarray,
    points,
    *,
    mask: np.ndarray | None = None,
    style: str = "auto",
    limbs: Sequence[Limb] = LIMBS,
    settings: ScanSettings = SCAN_SETTINGS,
) -> list[LimbScan]:
    """Scan a drawing for the quadrilateral of each limb.

    Parameters
    ----------
    image : (H, W) gray or (H, W, 3|4) RGB(A) array, uint8 or float in [0, 1].
    points : ``{marker: (x, y)}`` or ``(names, (M, 2) array)``, pixels; NaN = not drawn.
    mask : (H, W) array, optional; nonzero on the figure. With ``style="filled"`` the edge is
        ``mask == 0``; with ``"line"`` the mask's boundary also ends the search.
    style : ``"line"``, ``"filled"`` or ``"auto"`` (:func:`drawing_style` over the limbs' axes). Line
        art with a mask: a limb the outline scan cannot measure is measured on the mask (the figure's
        silhouette, the outline's outer side), except at an end the outline scan measured in full; the
        mask's edges move in by half the limb's outline width where it has one.
    limbs : the limbs to scan; those whose two markers are not both present are skipped.

    Returns
    -------
    list of LimbScan, one per limb scanned, in ``limbs`` order.
    """
    if style not in STYLES + ("auto",):
        raise InputError(f"style must be one of 'line', 'filled', 'auto', got {style!r}", field="style")
    img = _as_float_image(image)
    h, w = img.shape[:2]
    m = _as_mask(mask, (h, w))
    pts = _points_dict(points)
    todo = [(lb, pts[lb.start], pts[lb.end]) for lb in limbs if lb.start in pts and lb.end in pts]
    if not todo:
        return []
    if style == "auto":
        segs = np.array([[a, b] for _, a, b in todo])
        try:
            style = drawing_style(img, segs, limbs=limbs, settings=settings)
        except InputError:
            style = "line"  # every axis outside the image: nothing will be found anyway
    field, outside = _edge_field(img, m, style, settings)
    side = float(max(h, w))
    graded = style == "filled" and m is None  # paint against paper, not a mask's yes or no
    stroke = None if style != "line" else (field, outside) if m is None else _edge_field(img, None, "line", settings)
    # a filled figure's mask: its edges moved in to where the paint ends just inside them
    in_mask = ("filled",) + _edge_field(img, None, "filled", settings) if m is not None and style == "filled" else None
    out = [_scan_one(lb, a, b, field, outside, side, settings, style == "filled", graded, stroke, in_mask)
           for lb, a, b in todo]
    if m is not None and style == "line" and any(s.quad is None for s in out):
        # line art with a mask: a limb the outline scan cannot measure (a stroke inside it, a limb drawn
        # as one line) is measured on the mask, the figure's silhouette, its edges moved in to the
        # middle of the outline stroke just inside them (a stick figure's line, drawn as one stroke,
        # stays as the mask has it). An end the outline scan did measure on both sides keeps the
        # outline's edges (found along the whole ray, not only near the mask's edge).
        field, outside = _edge_field(img, m, "filled", settings)
        for i, (s, (lb, a, b)) in enumerate(zip(out, todo)):
            if s.quad is not None:
                continue
            on_mask = _scan_one(lb, a, b, field, outside, side, settings, True, in_mask=("line",) + stroke)
            keep = np.zeros(2, bool) if s.sides is None else np.isfinite(s.sides).all(axis=0)  # (end,)
            if on_mask.quad is not None and keep.any() and on_mask.stations == s.stations:
                values = np.where(keep[None], s.sides, on_mask.sides)
                if np.all(values.mean(axis=0) > 0):
                    on_mask = _measured(lb.name, a, b - a, values, s.stations, on_mask.one_sided, s.outline)
            out[i] = on_mask
    return out
