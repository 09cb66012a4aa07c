"""The ``celproxy.truth`` file (v1): the ground truth the scene generator writes beside a drawing."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ..errors import InputError
from .atomic import atomic_write_json
from .jsonfile import check_header, load_json

__all__ = ["FORMAT", "truth_to_dict", "read_truth", "write_truth"]

FORMAT = "celproxy.truth"


def truth_to_dict(scene, clip: str, first_frame: int = 0) -> dict[str, Any]:
    """``first_frame``: the file frame that the clip's frame 0 is (1 where a reference pose was dropped):
    ``clip_frames`` are the file's frame numbers."""
    return {
        "format": FORMAT,
        "version": 1,
        "clip": clip,
        "fps": scene.drawing.fps,
        "view": {"azimuth": scene.view[0], "elevation": scene.view[1], "world_azimuth": scene.world_azimuth},
        "markers": list(scene.drawing.markers),
        "clip_frames": np.round(scene.clip_frames + first_frame, 4).tolist(),
        "points3d": np.round(scene.points3d, 6).tolist(),
        "depth": np.round(scene.depth, 6).tolist(),
        "radii": {k: list(v) for k, v in scene.radii.items()},
    }


def write_truth(scene, clip: str, path: str | os.PathLike, first_frame: int = 0) -> None:
    atomic_write_json(path, truth_to_dict(scene, clip, first_frame))


def read_truth(path: str | os.PathLike) -> dict[str, Any]:
    """The ground truth as arrays: ``points3d`` (F, M, 3) metres, ``depth`` (F, M), ``clip_frames`` (F,)."""
    doc = load_json(path)
    check_header(doc, FORMAT, (1,), str(path))
    out = dict(doc)
    for key, nd in (("points3d", 3), ("depth", 2), ("clip_frames", 1)):
        try:
            arr = np.asarray(doc[key], dtype=float)
        except (KeyError, TypeError, ValueError):
            raise InputError("missing or not a numeric array", source=str(path), field=key) from None
        if arr.ndim != nd:
            raise InputError(f"expected a {nd}-dimensional array", source=str(path), field=key)
        out[key] = arr
    return out
