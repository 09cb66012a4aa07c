"""Images as arrays: one float conversion, alpha over white, the colour of an image's border.

Images are ``(H, W)`` gray or ``(H, W, C)`` with C = 1 (gray), 2 (gray + alpha), 3 (RGB) or 4 (RGBA);
integer types scale by their maximum (uint8 by 255, uint16 by 65535), floats are taken in [0, 1].
Nothing here opens a file (:mod:`celproxy.io.images` reads them).
"""

from __future__ import annotations

import numpy as np

__all__ = ["as_float_image", "over_white", "border_strip", "border_colour"]


def as_float_image(image: np.ndarray) -> np.ndarray:
    """``image`` as float32 in [0, 1], shape (H, W, C) with C in 1..4 (integer types scaled by their
    maximum; floats taken as they are, clipped to [0, 1])."""
    a = np.asarray(image)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[2] not in (1, 2, 3, 4) or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"an image must be (H, W) or (H, W, 1|2|3|4); got shape {a.shape}")
    if np.issubdtype(a.dtype, np.integer):
        return a.astype(np.float32) / np.float32(np.iinfo(a.dtype).max)
    if a.dtype == np.bool_:
        return a.astype(np.float32)
    return np.clip(a.astype(np.float32), 0.0, 1.0)



def over_white(image: np.ndarray) -> np.ndarray:
    """(H, W, 1|3) float32: a float image (from :func:`as_float_image`) with its alpha, if it has one,
    composited over white; without alpha, the image itself.

    >>> over_white(np.array([[[0.0, 0.5]]], np.float32))[0, 0, 0]
    0.5
    """
    C = image.shape[2]
    if C not in (2, 4):
        return image
    alpha = image[..., -1:]
    return (image[..., :-1] * alpha + (np.float32(1) - alpha)).astype(np.float32)


def border_strip(image: np.ndarray, fraction: float) -> np.ndarray:
    """(n, C) the pixels of the image's border strip, ``fraction`` of its smaller side wide (at least one
    pixel); ``image`` (H, W, C)."""
    h, w = image.shape[:2]
    b = max(1, int(round(fraction * min(h, w))))
    C = image.shape[2]
    return np.concatenate([image[:b].reshape(-1, C), image[-b:].reshape(-1, C),
                           image[:, :b].reshape(-1, C), image[:, -b:].reshape(-1, C)])


def border_colour(image: np.ndarray, fraction: float) -> np.ndarray:
    """(C,) the median colour of the image's border strip (:func:`border_strip`); ``image`` (H, W, C).

    >>> img = np.zeros((10, 10, 1)); img[1:-1, 1:-1] = 1.0
    >>> border_colour(img, 0.0).tolist()
    [0.0]
    """
    return np.median(border_strip(image, fraction), axis=0)
