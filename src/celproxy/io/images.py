"""Reading image files: the one place celproxy opens an image (Pillow).

:func:`read_image` returns what the numeric code takes (:mod:`celproxy.core.images`): ``(H, W)`` or
``(H, W, 2|3|4)`` uint8, ``(H, W)`` uint16 for 16-bit gray, float32 in [0, 1] for 32-bit integer or
float images (a float image's [0, 1] kept; 8 or 16 bits of data in 32-bit integers scaled by 255 or
65535), turned upright by its EXIF orientation. A missing or unreadable file is an :class:`~celproxy.errors.InputError` naming the file
that listed it, the frame and the field.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from ..config import INPUT_LIMITS
from ..errors import InputError

__all__ = ["read_image", "read_frame_images", "read_rgb_frames", "image_size", "size_of"]


def _open(path, source, frame, field):
    """The image, decoded, turned upright by its EXIF orientation (a phone's or a scanner's tag), with
    Pillow's guard against decompression bombs as an InputError at celproxy's own pixel limit."""
    import warnings

    from PIL import Image, ImageOps

    default = Image.MAX_IMAGE_PIXELS  # Pillow's module-wide guard: set for this read only
    Image.MAX_IMAGE_PIXELS = INPUT_LIMITS.max_image_pixels
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            im = Image.open(path)
            im.load()
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        Image.MAX_IMAGE_PIXELS = None  # the header only, for the message
        with Image.open(path) as head:
            w, h = head.size
        raise InputError(f"the image is {w}x{h} pixels ({w * h / 1e6:.0f} MP); celproxy reads images of up to "
                         f"{INPUT_LIMITS.max_image_pixels / 1e6:.0f} MP", source=source or str(path), frame=frame,
                         field=field) from None
    finally:
        Image.MAX_IMAGE_PIXELS = default
    if im.getexif().get(0x0112, 1) != 1:  # Orientation
        upright = ImageOps.exif_transpose(im)
        im.close()
        im = upright
    return im


def read_image(path: str | os.PathLike, *, source: str | None = None, frame: int | None = None,
               field: str = "image", size: tuple[int, int] | None = None) -> np.ndarray:
    """An image file as an array (see the module's docstring).

    ``source``, ``frame``, ``field``: where the path came from, for the error message. ``size``: (width,
    height) the image must have (the drawing's ``image_size``), else an InputError.
    """
    from PIL import UnidentifiedImageError

    if not Path(path).is_file():
        what = "is a folder, not an image" if Path(path).is_dir() else "does not exist"
        raise InputError(f"the image {path} {what}", source=source or str(path), frame=frame, field=field)
    try:
        im = _open(path, source, frame, field)
        with im:
            if size is not None and tuple(im.size) != tuple(size):
                raise InputError(f"the image {path} is {im.size[0]}x{im.size[1]} pixels, expected {size[0]}x{size[1]} "
                                 "(the drawing's image_size)", source=source or str(path), frame=frame, field=field)
            mode = im.mode
            if mode in ("I;16", "I;16B", "I;16L"):
                return np.asarray(im, dtype=np.uint16)
            if mode in ("I", "F"):
                # float images hold [0, 1] (or 0-255); 32-bit integer ones 8 or 16 bits of data: one scale
                # for every frame of a sequence, not each image's own maximum
                a = np.asarray(im, dtype=np.float64)
                top = max(float(np.nanmax(a)) if a.size else 0.0, 0.0)
                scale = next(t for t in ((1.0,) if mode == "F" else ()) + (255.0, 65535.0, max(top, 1.0)) if top <= t)
                return np.clip(a / scale, 0, 1).astype(np.float32)
            if mode == "P":
                im = im.convert("RGBA" if "transparency" in im.info else "RGB")
            elif mode == "PA":
                im = im.convert("RGBA")
            elif mode == "1":
                im = im.convert("L")
            elif mode not in ("L", "LA", "RGB", "RGBA"):
                im = im.convert("RGBA" if "A" in mode or "transparency" in im.info else "RGB")
            elif mode in ("L", "RGB") and "transparency" in im.info:
                im = im.convert("LA" if mode == "L" else "RGBA")
            return np.asarray(im)
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"not a readable image ({exc})", source=str(path), frame=frame, field=field) from None


def read_frame_images(paths: Sequence[str | os.PathLike | None], *, source: str | None = None,
                      field: str = "image", size: tuple[int, int] | None = None) -> list[np.ndarray | None]:
    """Per frame, :func:`read_image` of its file (of ``size``, when given), or None where the frame lists none."""
    return [None if p is None else read_image(p, source=source, frame=i, field=field, size=size)
            for i, p in enumerate(paths)]


def read_rgb_frames(paths: Sequence[str | os.PathLike]) -> Iterator[np.ndarray]:
    """Each file as (H, W, 3) uint8 RGB, one at a time (for writing a video)."""

    for p in paths:
        with _open(p, None, None, "image") as im:
            yield np.asarray(im.convert("RGB"))


def image_size(path: str | os.PathLike, *, source: str | None = None, frame: int | None = None,
               field: str = "image") -> tuple[int, int] | None:
    """(width, height) of an image file read from its header, or None when there is no such file."""
    from PIL import Image, UnidentifiedImageError

    if not os.path.isfile(path):
        return None
    try:
        with Image.open(path) as im:
            w, h = im.size
            turned = im.getexif().get(0x0112, 1) in (5, 6, 7, 8)  # EXIF orientation: a quarter turn
            return (h, w) if turned else (w, h)
    except (OSError, UnidentifiedImageError) as exc:
        raise InputError(f"cannot read image {path}: {exc}", source=source or str(path), frame=frame,
                         field=field) from None


def size_of(image: np.ndarray) -> tuple[int, int]:
    """(width, height) of an image array."""
    return (image.shape[1], image.shape[0])
