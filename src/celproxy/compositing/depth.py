"""The drawing as a layer: its colour Υʰ, alpha α, occlusion ηʰ and depth Δʰ (paper §3.5; METHOD.md step 5).

Arrays in, arrays out; nothing here opens a file.

Conventions: images are ``(H, W)`` gray or ``(H, W, 2|3|4)`` gray+alpha / RGB / RGBA, uint8, uint16 or
float in [0, 1]. Pixel ``(row i, column j)`` has its centre at ``x = j, y = i`` (pixels, origin at the
top-left, x right, y down). Depths are camera-space z, metres, ``inf`` where the drawing has no depth.

The drawing as an ink layer over white paper
    An image with its own alpha channel is that layer: Υʰ its colour, α its alpha. Line art (no alpha,
    or an alpha channel that is opaque everywhere, as a scan or photo saved as RGBA)
    is ink on white paper: α = (255 − gray)/255 with gray the pixel's *darkest* channel (for a gray
    image: its value, the paper's formula), and Υʰ the ink's colour, ``(D − (1 − α)) / α``, so that Υʰ
    over white, ``α Υʰ + (1 − α)``, is the drawing D exactly (black for gray drawings). A drawing
    photographed on gray or tinted paper is first divided by the paper's colour (:func:`paper_colour`),
    so that the paper is not taken for ink, and the final image is multiplied by it again: where
    nothing is added the output is still D exactly, and an added element is lit like the paper.

The figure's pixels, ηʰ
    From a segmentation image when the frame has one (:func:`figure_from_segmentation`), otherwise the
    drawing's dark pixels (α ≥ ``dark_threshold``) inside an oriented window along each limb: a
    capsule around the limb's 2D segment whose half-width tapers from the collision volume's radius at
    one marker to the other's, projected to pixels (``radius · f / z``), times ``window_margin``, plus
    ``window_pad_px``.

Depth of a figure pixel, Δʰ
    The depth of the closest point on its limb's 2D segment A→B, interpolated linearly between the
    markers' depths: with ``t = clamp((p − A)·(B − A) / |B − A|², 0, 1)``, ``Δʰ = z_A + t (z_B − z_A)``
    (a pixel beyond an end takes that end's depth). Its limb is the one whose segment is nearest in
    2D (among the limbs whose window holds the pixel, on the threshold path; among all limbs, on the
    segmentation path). Limbs within ``tie_px`` of the nearest distance count as tied, and of tied
    limbs the one nearer the camera wins (a pixel on two crossing lines belongs to the front one).
    This rule does not depend on the order of the limbs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import COMPOSITE_SETTINGS, CompositeSettings
from ..core.images import as_float_image, border_strip

__all__ = ["CompositeSettings", "COMPOSITE_SETTINGS", "DrawingLayer", "DrawingDepth",
           "drawing_layer", "paper_colour", "figure_from_segmentation", "limb_half_widths", "drawing_depth"]


@dataclass(frozen=True, eq=False)
class DrawingLayer:
    """The drawing as a layer over white paper.

    colour : (H, W, 3) float32 in [0, 1], Υʰ (straight, not premultiplied).
    alpha : (H, W) float32 in [0, 1], α.
    over_white : (H, W, 3) float32 in [0, 1], Υʰ over white: the drawing as it is seen, divided by ``paper``.
    has_alpha : True when α is the image's own alpha channel, False for line art.
    paper : (3,) or (H, W, 3) float32 in (0, 1], the paper's colour: the three layers above are in units
        of it (the drawing divided by it, so that paper is white), and the final image is multiplied by
        it again. White, (3,) ones, with an alpha channel or when the border is not a bright, even
        sheet; else per pixel, the sheet's colour (:func:`paper_colour`) or the drawing where brighter.
    """

    colour: np.ndarray
    alpha: np.ndarray
    over_white: np.ndarray
    has_alpha: bool
    paper: np.ndarray


@dataclass(frozen=True, eq=False)
class DrawingDepth:
    """Depth and occlusion of the drawing in one frame.

    depth : (H, W) float32, metres: Δʰ, ``inf`` where ηʰ = 0.
    eta : (H, W) bool: ηʰ, the figure's pixels that have a depth.
    limb : (H, W) int16: index (into the segments given) of each figure pixel's limb, −1 elsewhere.
    figure : (H, W) bool: the figure's pixels before a limb was found for them (``eta`` ⊆ ``figure``).
    source : ``"segmentation"`` or ``"threshold"``.
    """

    depth: np.ndarray
    eta: np.ndarray
    limb: np.ndarray
    figure: np.ndarray
    source: str


def drawing_layer(image: np.ndarray, settings: CompositeSettings = COMPOSITE_SETTINGS) -> DrawingLayer:
    """The drawing's colour Υʰ and alpha α (see the module's docstring).

    Parameters
    ----------
    image : (H, W) or (H, W, 1|2|3|4), uint8/uint16/float
        The drawn frame. With 2 or 4 channels the last is its alpha.
    """
    a = as_float_image(image)
    C = a.shape[2]
    if C in (2, 4) and bool((a[..., C - 1] >= 1).all()):
        # An alpha channel that is opaque everywhere (a scan or photo saved as RGBA) says nothing about
        # the layer: the drawing is then its colour channels over paper, as line art.
        a, C = a[..., :C - 1], C - 1
    white = np.ones(3, np.float32)
    if C in (2, 4):
        rgb = a[..., :C - 1]
        rgb = np.repeat(rgb, 3, axis=2) if C == 2 else rgb
        alpha = np.ascontiguousarray(a[..., C - 1])
        over = alpha[..., None] * rgb + (np.float32(1) - alpha[..., None])
        return DrawingLayer(np.ascontiguousarray(rgb), alpha, over.astype(np.float32), True, white)
    rgb = np.repeat(a, 3, axis=2) if C == 1 else a
    sheet = paper_colour(rgb, settings)
    paper = white
    if (sheet < 1).any():
        # Where the sheet is brighter than its border's median, that pixel's paper is brighter too:
        # the output (the layer times the paper) is then still the drawing exactly.
        paper = np.maximum(rgb, sheet).astype(np.float32)
        rgb = (rgb / paper).astype(np.float32)
    alpha = np.float32(1) - rgb.min(axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        ink = (rgb - (np.float32(1) - alpha[..., None])) / alpha[..., None]
    ink = np.where(alpha[..., None] > 0, np.clip(ink, 0.0, 1.0), np.float32(0)).astype(np.float32)
    return DrawingLayer(ink, alpha.astype(np.float32), np.ascontiguousarray(rgb, dtype=np.float32), False, paper)


def paper_colour(rgb: np.ndarray, settings: CompositeSettings = COMPOSITE_SETTINGS) -> np.ndarray:
    """(3,) float32: the colour of the paper a line drawing is on (a photo's gray or cream paper).

    The median of the image's border strip (``settings.paper_border`` of its smaller side wide), when
    that strip is paper: every channel's median at least ``settings.paper_min``, and the median
    absolute deviation of its darkest channel at most ``settings.paper_max_spread``. Otherwise white.

    rgb : (H, W, 3) float32 in [0, 1].
    """
    strip = border_strip(rgb, settings.paper_border)
    med = np.median(strip, axis=0).astype(np.float32)
    darkest = strip.min(axis=1)
    spread = float(np.median(np.abs(darkest - np.median(darkest))))
    if (med < settings.paper_min).any() or spread > settings.paper_max_spread:
        return np.ones(3, np.float32)
    return np.minimum(med, np.float32(1))


def figure_from_segmentation(segmentation: np.ndarray, settings: CompositeSettings = COMPOSITE_SETTINGS) -> np.ndarray:
    """(H, W) bool: the figure's pixels in a body-part segmentation or figure mask.

    With an alpha channel (gray+alpha, RGBA): every pixel whose alpha is not 0. Without one (gray,
    RGB): the background is pure black or pure white, whichever more of the image's border pixels
    are (a white-on-black figure mask, colours painted on white); every pixel whose colour is not
    within ``settings.background_tolerance`` of it, in every channel, is the figure's.
    """
    a = as_float_image(segmentation)
    C = a.shape[2]
    if C in (2, 4):
        return a[..., C - 1] > 0
    border = np.concatenate([a[0], a[-1], a[:, 0], a[:, -1]])  # (n, C)
    tol = settings.background_tolerance
    n_black = int((border.max(axis=1) <= tol).sum())
    n_white = int((border.min(axis=1) >= 1 - tol).sum())
    if n_black > n_white:
        return a.max(axis=2) > tol
    return a.min(axis=2) < 1 - tol


def limb_half_widths(radii_m: np.ndarray, depths_m: np.ndarray, focal_px: float,
                     settings: CompositeSettings = COMPOSITE_SETTINGS) -> np.ndarray:
    """(L, 2) float, pixels: the limb windows' half-widths at each limb's two markers.

    radii_m : (L, 2) float, metres — the collision volumes' radii at (start, end).
    depths_m : (L, 2) float, metres — the markers' camera-space depths.
    focal_px : focal length in pixels (pixels per metre at depth 1 m).
    """
    radii_m = np.asarray(radii_m, float)
    depths_m = np.asarray(depths_m, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        px = radii_m * focal_px / depths_m
    return px * settings.window_margin + settings.window_pad_px


def _bbox(seg: np.ndarray, reach: float, shape: tuple[int, int]) -> tuple[slice, slice] | None:
    H, W = shape
    x0 = max(int(np.floor(seg[:, 0].min() - reach)), 0)
    x1 = min(int(np.ceil(seg[:, 0].max() + reach)) + 1, W)
    y0 = max(int(np.floor(seg[:, 1].min() - reach)), 0)
    y1 = min(int(np.ceil(seg[:, 1].max() + reach)) + 1, H)
    if x0 >= x1 or y0 >= y1:
        return None
    return slice(y0, y1), slice(x0, x1)


def drawing_depth(
    segments: np.ndarray,
    depths: np.ndarray,
    image_shape: tuple[int, int],
    *,
    figure: np.ndarray | None = None,
    alpha: np.ndarray | None = None,
    half_widths: np.ndarray | None = None,
    settings: CompositeSettings = COMPOSITE_SETTINGS,
) -> DrawingDepth:
    """Depth Δʰ and occlusion ηʰ of the drawing in one frame (paper §3.5).

    Parameters
    ----------
    segments : (L, 2, 2) float, pixels
        Each limb's 2D segment: its start and end markers' (x, y).
    depths : (L, 2) float, metres
        The two markers' camera-space depths (> 0).
    image_shape : (H, W)
    figure : (H, W) bool, optional
        The figure's pixels from a segmentation (:func:`figure_from_segmentation`): the segmentation
        path; every figure pixel goes to its nearest limb.
    alpha : (H, W) float in [0, 1], optional
        The drawing's α: the threshold path (used when ``figure`` is None); needs ``half_widths``.
    half_widths : (L, 2) float, pixels, optional
        The limb windows' half-widths at start and end (:func:`limb_half_widths`).

    Returns
    -------
    DrawingDepth
    """
    H, W = (int(v) for v in image_shape)
    segments = np.asarray(segments, float).reshape(-1, 2, 2)
    depths = np.asarray(depths, float).reshape(-1, 2)
    L = segments.shape[0]
    if depths.shape[0] != L:
        raise ValueError(f"segments (L, 2, 2) and depths (L, 2) disagree: {segments.shape} and {depths.shape}")
    if figure is not None:
        figure = np.asarray(figure, bool)
        if figure.shape != (H, W):
            raise ValueError(f"figure must be {(H, W)}; got {figure.shape}")
        source = "segmentation"
        hw = None
    else:
        if alpha is None or half_widths is None:
            raise ValueError("drawing_depth: give a segmentation's figure, or the drawing's alpha and half_widths")
        alpha = np.asarray(alpha, np.float32)
        if alpha.shape != (H, W):
            raise ValueError(f"alpha must be {(H, W)}; got {alpha.shape}")
        hw = np.asarray(half_widths, float).reshape(-1, 2)
        if hw.shape[0] != L:
            raise ValueError(f"half_widths must be ({L}, 2); got {hw.shape}")
        figure = alpha >= np.float32(settings.dark_threshold)
        source = "threshold"

    ok = np.isfinite(segments).all(axis=(1, 2)) & np.isfinite(depths).all(axis=1) & (depths > 0).all(axis=1)
    if hw is not None:
        ok &= np.isfinite(hw).all(axis=1)
    if source == "segmentation":
        rows = np.flatnonzero(figure.any(axis=1))
        cols = np.flatnonzero(figure.any(axis=0))
        fig_box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1)) if rows.size else None

    # Per limb, inside its box: distance of each pixel to the segment (inf outside its window), and t.
    parts = []
    for k in np.flatnonzero(ok):
        A, B = segments[k]
        if source == "segmentation":
            box = fig_box
        else:
            box = _bbox(segments[k], float(hw[k].max()), (H, W))
        if box is None:
            continue
        ys = np.arange(box[0].start, box[0].stop, dtype=np.float32)
        xs = np.arange(box[1].start, box[1].stop, dtype=np.float32)
        d = (B - A).astype(np.float32)
        dx = xs[None, :] - np.float32(A[0])
        dy = ys[:, None] - np.float32(A[1])
        L2 = float(d @ d)
        if L2 > 0:
            t = np.clip((dx * d[0] + dy * d[1]) / np.float32(L2), 0.0, 1.0)
        else:
            t = np.zeros((ys.size, xs.size), np.float32)
        px = dx - t * d[0]
        py = dy - t * d[1]
        dist = np.sqrt(px * px + py * py)
        if hw is not None:
            lim = np.float32(hw[k, 0]) + t * np.float32(hw[k, 1] - hw[k, 0])
            dist = np.where(dist <= lim, dist, np.float32(np.inf))
        z = np.float32(depths[k, 0]) + t * np.float32(depths[k, 1] - depths[k, 0])
        parts.append((k, box, dist, z))

    dmin = np.full((H, W), np.inf, np.float32)
    for _, box, dist, _ in parts:
        np.minimum(dmin[box], dist, out=dmin[box])
    best = np.full((H, W), np.inf, np.float32)
    limb = np.full((H, W), -1, np.int16)
    tie = np.float32(settings.tie_px)
    for k, box, dist, z in parts:
        take = (dist <= dmin[box] + tie) & np.isfinite(dist) & (z < best[box])
        best[box] = np.where(take, z, best[box])
        limb[box] = np.where(take, np.int16(k), limb[box])
    eta = figure & (limb >= 0)
    depth = np.where(eta, best, np.float32(np.inf)).astype(np.float32)
    limb = np.where(eta, limb, np.int16(-1)).astype(np.int16)
    return DrawingDepth(depth, eta, limb, figure, source)
