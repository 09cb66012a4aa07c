"""Depth maps as OpenEXR files (the ``OpenEXR`` package from the Academy Software Foundation).

celproxy's depth EXR holds one float32 channel ``Z``: camera-space z in metres (the same units as
the proxies), ``inf`` where nothing was rendered. Written atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_path

__all__ = ["write_depth_exr", "read_depth_exr", "read_exr_channels"]


def write_depth_exr(path: str | os.PathLike, depth: np.ndarray) -> None:
    """Write ``depth`` (H × W, metres, ``inf`` = empty) to ``path`` as a one-channel (``Z``) EXR."""
    import OpenEXR

    depth = np.ascontiguousarray(depth, dtype=np.float32)
    if depth.ndim != 2:
        raise ValueError(f"depth must be H x W, got shape {depth.shape}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path, suffix=".exr") as tmp:
        with OpenEXR.File(header, {"Z": depth}) as f:
            f.write(str(tmp))


def read_exr_channels(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """All channels of the first part of the EXR at ``path``, as float32 arrays (H × W)."""
    import OpenEXR

    path = Path(path)
    if not path.is_file():
        raise InputError("the EXR file does not exist", source=str(path))
    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            return {name: np.array(ch.pixels, dtype=np.float32) for name, ch in f.channels().items()}
    except (OSError, RuntimeError, ValueError) as exc:
        raise InputError(f"not a readable OpenEXR file ({exc})", source=str(path)) from None


def read_depth_exr(path: str | os.PathLike, shape: tuple[int, int] | None = None) -> np.ndarray:
    """The ``Z`` channel of the depth EXR at ``path`` (H × W float32, metres, ``inf`` = empty).

    ``shape`` = (H, W), when given, is checked (the render must have the drawing's size).
    """
    chans = read_exr_channels(path)
    key = "Z" if "Z" in chans else next((k for k in chans if k.split(".")[-1] in ("Z", "Depth", "V")), None)
    if key is None:
        raise InputError(f"no depth channel (expected 'Z'; found {sorted(chans)})", source=str(path))
    z = chans[key]
    if shape is not None and z.shape != tuple(shape):
        raise InputError(f"depth map is {z.shape[1]}x{z.shape[0]}, expected {shape[1]}x{shape[0]} (the drawing's size)",
                         source=str(path))
    return z
