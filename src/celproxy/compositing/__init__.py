"""Compositing the renders of added elements back onto the drawing (paper §3.5; METHOD.md step 5).

- :mod:`.depth` — the drawing as a layer: colour Υʰ, alpha α, occlusion ηʰ and depth Δʰ (arrays).
- :mod:`.blend` — the depth test and the final image I (arrays).
- :mod:`.frames` — one frame's limbs (segments, depths, radii) from a proxy; render passes rescaled.

Files in, frames and a video out: :mod:`celproxy.commands.composite`.
"""

from .blend import FrameComposite, composite, depth_test, final_image
from .depth import (
           COMPOSITE_SETTINGS,
           CompositeSettings,
           DrawingDepth,
           DrawingLayer,
           drawing_depth,
           drawing_layer,
           figure_from_segmentation,
           limb_half_widths,
           paper_colour,
)
from .frames import frame_limbs, is_uniform_downscale, upscale_passes

__all__ = ["COMPOSITE_SETTINGS", "CompositeSettings", "DrawingDepth", "DrawingLayer", "FrameComposite",
           "composite", "depth_test", "drawing_depth", "drawing_layer", "figure_from_segmentation", "final_image",
           "frame_limbs", "is_uniform_downscale", "limb_half_widths", "paper_colour", "upscale_passes"]
