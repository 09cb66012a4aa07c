"""The depth test and the final image (paper §3.5; METHOD.md step 5). Arrays in, arrays out.

All colours are float32 in [0, 1], in the images' own sRGB encoding (as an 8-bit compositor blends);
alphas are straight (not premultiplied). Depths are in the renderer's units, ``inf`` = nothing there.

- Depth test: where the drawing is the figure's (ηʰ = 1) and an added element is there (ηʳ > 0), the
  drawing keeps its alpha if it is nearer (Δʰ < Δʳ) and loses it otherwise:
  ``α_new = α if Δʰ < Δʳ else 0``; elsewhere ``α_new = α``.
- Final image: ``I = α_new Υʰ + (1 − α_new) C``, ``C = Υʳ over B = aʳ Υʳ + (1 − aʳ) B``.
  B, what lies behind the element, is the white paper where the drawing stays in front, and the
  drawing itself (over white) where it was put behind — so a translucent element in front of the
  figure lets the figure show through, and with nothing rendered (aʳ = 0, Δʳ = inf) ``I`` is the
  drawing exactly. Where the drawing is opaque (α = 1) or put behind, this is the paper's formula
  with B the drawing; it differs only on soft edges that stay in front, where the paper's form would
  count the edge's colour twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.checks import Shapes
from ..core.images import as_float_image
from .depth import COMPOSITE_SETTINGS, CompositeSettings, DrawingDepth, drawing_depth, drawing_layer, figure_from_segmentation

__all__ = ["FrameComposite", "depth_test", "final_image", "composite", "to_uint8"]


def depth_test(alpha: np.ndarray, eta_h: np.ndarray, depth_h: np.ndarray, depth_r: np.ndarray,
               eta_r: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The drawing's new alpha after the depth test.

    Parameters
    ----------
    alpha : (H, W) float32, the drawing's α.
    eta_h : (H, W) bool, ηʰ: the figure's pixels.
    depth_h : (H, W) float, Δʰ in the renderer's depth units (inf where none).
    depth_r : (H, W) float, Δʳ in the same units (inf, or NaN, where nothing was rendered).
    eta_r : (H, W) float or bool, optional
        ηʳ, the added elements' occlusion; the test only applies where it is > 0. Default: everywhere.

    Returns
    -------
    alpha_new : (H, W) float32
    behind : (H, W) bool — the pixels where the drawing was put behind an element.
    """
    alpha = np.asarray(alpha, np.float32)
    shapes = Shapes()
    shapes.check("alpha", alpha, "H, W")
    for name, a in (("eta_h", eta_h), ("depth_h", depth_h), ("depth_r", depth_r)) + ((("eta_r", eta_r),) if eta_r is not None else ()):
        shapes.check(f"depth_test: {name}", a, "H, W")
    depth_r = np.asarray(depth_r, np.float32)
    with np.errstate(invalid="ignore"):
        nearer = np.asarray(depth_h, np.float32) < np.where(np.isnan(depth_r), np.float32(np.inf), depth_r)
    behind = np.asarray(eta_h, bool) & ~nearer
    if eta_r is not None:
        behind &= np.asarray(eta_r) > 0
    return np.where(behind, np.float32(0), alpha).astype(np.float32), behind


def final_image(colour_h: np.ndarray, alpha_new: np.ndarray, drawing_over_white: np.ndarray,
                    behind: np.ndarray, colour_r: np.ndarray, alpha_r: np.ndarray,
                    paper: np.ndarray | None = None) -> np.ndarray:
    """The final image ``I = P (α_new Υʰ + (1 − α_new)(aʳ Υʳ + (1 − aʳ) B))``, P the paper's colour.

    Parameters
    ----------
    colour_h : (H, W, 3) float32, Υʰ (straight).
    alpha_new : (H, W) float32, from :func:`depth_test`.
    drawing_over_white : (H, W, 3) float32, the drawing as seen (Υʰ over white).
    behind : (H, W) bool, from :func:`depth_test`: there B is the drawing, elsewhere white paper.
    colour_r : (H, W, 3) float32, Υʳ (straight).
    alpha_r : (H, W) float32, aʳ: the render's alpha (0 where a proxy holds the element out).
    paper : (3,) or (H, W, 3) float32, optional — P, the paper's colour the drawing's layers are in units of
        (:attr:`DrawingLayer.paper`); default white.

    Returns
    -------
    (H, W, 3) float32 in [0, 1]
    """
    a_r = np.asarray(alpha_r, np.float32)[..., None]
    B = np.where(np.asarray(behind, bool)[..., None], drawing_over_white, np.float32(1))
    C = a_r * colour_r + (np.float32(1) - a_r) * B
    a = np.asarray(alpha_new, np.float32)[..., None]
    out = a * colour_h + (np.float32(1) - a) * C
    if paper is not None:
        out = out * np.asarray(paper, np.float32)
    return np.clip(out, 0.0, 1.0).astype(np.float32)


def to_uint8(image: np.ndarray) -> np.ndarray:
    """[0, 1] float → uint8, rounded to nearest."""
    return np.clip(np.rint(np.asarray(image, np.float32) * np.float32(255)), 0, 255).astype(np.uint8)


@dataclass(frozen=True, eq=False)
class FrameComposite:
    """One composited frame.

    image : (H, W, 3) uint8, the final image I.
    drawing : the drawing's depth and occlusion (Δʰ in metres, ηʰ, the limb of each pixel).
    alpha_new : (H, W) float32, the drawing's alpha after the depth test.
    behind : (H, W) bool, where the drawing was put behind an added element.
    """

    image: np.ndarray
    drawing: DrawingDepth
    alpha_new: np.ndarray
    behind: np.ndarray


def composite(
    image: np.ndarray,
    segments: np.ndarray,
    depths: np.ndarray,
    beauty: np.ndarray,
    depth_r: np.ndarray,
    *,
    eta_r: np.ndarray | None = None,
    segmentation: np.ndarray | None = None,
    half_widths: np.ndarray | None = None,
    depth_scale: float = 1.0,
    settings: CompositeSettings = COMPOSITE_SETTINGS,
) -> FrameComposite:
    """Composite one rendered frame onto its drawing (paper §3.5).

    Parameters
    ----------
    image : (H, W) or (H, W, 1|2|3|4), uint8/uint16/float
        The drawn frame (with 2 or 4 channels, its own alpha).
    segments : (L, 2, 2) float, pixels — the limbs' 2D segments (start, end markers).
    depths : (L, 2) float, metres — the markers' camera-space depths.
    beauty : (H, W, 4) uint8/float — Υʳ and aʳ, straight alpha, sRGB.
    depth_r : (H, W) float — Δʳ in the renderer's units, inf where nothing was rendered.
    eta_r : (H, W), optional — ηʳ (uint8 or float); default: the beauty's alpha.
    segmentation : optional — the frame's segmentation image (any layout :func:`figure_from_segmentation`
        takes): the segmentation path. Without it, the threshold path, which needs ``half_widths``.
    half_widths : (L, 2) float, pixels — the limb windows (:func:`~celproxy.compositing.depth.limb_half_widths`).
    depth_scale : metres → the renderer's depth units (1 for metres).
    """
    layer = drawing_layer(image, settings)
    H, W = layer.alpha.shape
    b = as_float_image(beauty)
    shapes = Shapes(H=H, W=W)
    shapes.check("beauty (RGBA like the drawing)", b, "H, W, 4")
    eta_r_f = b[..., 3] if eta_r is None else as_float_image(eta_r)[..., 0]
    shapes.check("eta_r", eta_r_f, "H, W")
    figure = None if segmentation is None else figure_from_segmentation(segmentation, settings)
    dd = drawing_depth(segments, depths, (H, W), figure=figure, alpha=layer.alpha, half_widths=half_widths,
                       settings=settings)
    scaled = dd.depth * np.float32(depth_scale) if depth_scale != 1 else dd.depth
    alpha_new, behind = depth_test(layer.alpha, dd.eta, scaled, depth_r, eta_r_f)
    out = final_image(layer.colour, alpha_new, layer.over_white, behind, b[..., :3], b[..., 3], layer.paper)
    return FrameComposite(to_uint8(out), dd, alpha_new, behind)
