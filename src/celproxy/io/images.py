"""Reading image files: the one place celproxy opens an image (Pillow).

:func:`read_image` returns what the numeric code takes (:mod:`celproxy.core.images`): ``(H, W)`` or
``(H, W, 2|3|4)`` uint8, ``(H, W)`` uint16 for 16-bit gray, float32 in [0, 1] for 32-bit integer or
float images. A missing or unreadable file is an :class:`~celproxy.errors.InputError` naming the file
that listed it, the frame and the field.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["read_image", "read_frame_images", "read_rgb_frames", "image_size", "size_of"]


def read_image(path: str | os.PathLike, *, source: str | None = None, frame: int | None = None,
               field: str = "image") -> np.ndarray:
    """An image file as an array (see the module's docstring).

    ``source``, ``frame``, ``field``: where the path came from, for the error message.
    """
    from PIL import Image, UnidentifiedImageError

    if not Path(path).is_file():
        raise InputError(f"the image {path} does not exist", source=source or str(path), frame=frame, field=field)
    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            if mode in ("I;16", "I;16B", "I;16L"):
                return np.asarray(im, dtype=np.uint16)
            if mode in ("I", "F"):
                a = np.asarray(im, dtype=np.float64)
                top = a.max() if a.max() > 255 else 255.0
                return np.clip(a / top, 0, 1).astype(np.float32)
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
                      field: str = "image") -> list[np.ndarray | None]:
    """Per frame, :func:`read_image` of its file, or None where the frame lists none."""
    return [None if p is None else read_image(p, source=source, frame=i, field=field) for i, p in enumerate(paths)]


def read_rgb_frames(paths: Sequence[str | os.PathLike]) -> Iterator[np.ndarray]:
    """Each file as (H, W, 3) uint8 RGB, one at a time (for writing a video)."""
    from PIL import Image

    for p in paths:
        with Image.open(p) as im:
            yield np.asarray(im.convert("RGB"))


def image_size(path: str | os.PathLike, *, source: str | None = None, frame: int | None = None,
               field: str = "image") -> tuple[int, int] | None:
    """(width, height) of an image file read from its header, or None when there is no such file."""
    from PIL import Image, UnidentifiedImageError

    if not os.path.isfile(path):
        return None
    try:
        with Image.open(path) as im:
            return im.size
    except (OSError, UnidentifiedImageError) as exc:
        raise InputError(f"cannot read image {path}: {exc}", source=source or str(path), frame=frame,
                         field=field) from None


def size_of(image: np.ndarray) -> tuple[int, int]:
    """(width, height) of an image array."""
    return (image.shape[1], image.shape[0])
