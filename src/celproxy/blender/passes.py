"""Blender's multilayer EXR channels → celproxy's render passes, as arrays (numpy only; no ``bpy``).

- beauty: the added elements only, RGBA 8-bit sRGB, straight alpha;
- depth: camera-space z in metres, ``inf`` where nothing is;
- mask: the elements' occlusion ηʳ (their alpha), 8-bit.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["BLENDER_NO_HIT", "linear_to_srgb", "passes_from_raw"]

#: Blender's depth value where a pixel's depth sample hit nothing.
BLENDER_NO_HIT = 1e9


def linear_to_srgb(c: np.ndarray) -> np.ndarray:
    """Linear light → sRGB-encoded values (IEC 61966-2-1), both in [0, 1]."""
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def passes_from_raw(channels: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Blender's multilayer EXR channels → (beauty (H, W, 4) uint8 straight-alpha sRGB, depth (H, W)
    float32 metres with inf where empty — where nothing was covered, or Blender's depth sample hit nothing —
    mask (H, W) uint8).

    ``channels``: ``<layer>.Combined.{R,G,B,A}`` (linear, premultiplied) and ``<layer>.Depth.Z``.
    """
    def chan(suffix: str) -> np.ndarray:
        for k, v in channels.items():
            if k.endswith(suffix):
                return v
        raise InputError(f"the render has no {suffix} channel (found {sorted(channels)})")

    rgb = np.stack([chan("Combined.R"), chan("Combined.G"), chan("Combined.B")], axis=-1)
    a = np.clip(chan("Combined.A"), 0.0, 1.0)
    mask = np.round(a * 255).astype(np.uint8)
    with np.errstate(invalid="ignore", divide="ignore"):
        straight = np.where(a[..., None] > 0, rgb / a[..., None], 0.0)
    beauty = np.concatenate([np.round(linear_to_srgb(straight) * 255), mask[..., None]], axis=-1).astype(np.uint8)
    z = chan("Depth.Z")
    # Blender writes 1e10 where its depth sample missed every surface (also at some partly covered edges)
    depth = np.where((mask > 0) & (z < BLENDER_NO_HIT), z, np.inf).astype(np.float32)
    return beauty, depth, mask

