"""Compositing the renders of added elements back onto the drawing (paper §3.5; METHOD.md step 5).

- :mod:`.depth` — the drawing as a layer: colour Υʰ, alpha α, occlusion ηʰ and depth Δʰ (arrays).
- :mod:`.blend` — the depth test and the final image I (arrays).
- :mod:`.run` — :func:`run_composite`: files in, frames and a video out.
"""

from .blend import FrameComposite, composite, depth_test, final_image
from .depth import COMPOSITE_SETTINGS, CompositeSettings, DrawingDepth, DrawingLayer, drawing_depth, drawing_layer, \
    figure_from_segmentation, limb_half_widths
from .run import CompositeResult, run_composite

__all__ = ["COMPOSITE_SETTINGS", "CompositeSettings", "CompositeResult", "DrawingDepth", "DrawingLayer", "FrameComposite",
           "composite", "depth_test", "drawing_depth", "drawing_layer", "figure_from_segmentation", "final_image",
           "limb_half_widths", "run_composite"]
