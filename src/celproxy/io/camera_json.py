"""The ``celproxy.camera`` file format (v1): see ``docs/formats.md``."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ..config import INPUT_LIMITS, TOL
from ..core.camera import Camera
from ..errors import InputError
from .atomic import atomic_write_json
from .jsonfile import as_image_size, as_number, check_header, load_json

__all__ = ["FORMAT", "read_camera", "camera_from_dict", "camera_to_dict", "write_camera"]

FORMAT = "celproxy.camera"
VERSIONS = (1,)


def _matrix(v: Any, rows: int, cols: int, *, source: str, frame: int, field: str, bound: float) -> np.ndarray:
    """A rows × cols matrix (cols 1: a vector) of finite numbers of magnitude at most ``bound``."""
    shape = f"{rows}x{cols}" if cols > 1 else f"{rows}"
    if cols == 1:
        if not isinstance(v, list) or len(v) != rows:
            raise InputError(f"expected a list of {rows} numbers", source=source, frame=frame, field=field)
        out = np.array([as_number(x, source=source, frame=frame, field=field) for x in v])
    elif not isinstance(v, list) or len(v) != rows or not all(isinstance(r, list) and len(r) == cols for r in v):
        raise InputError(f"expected a {shape} matrix as a list of {rows} rows", source=source, frame=frame, field=field)
    else:
        out = np.array([[as_number(x, source=source, frame=frame, field=field) for x in r] for r in v])
    if np.abs(out).max() > bound:
        raise InputError(f"a number of magnitude {np.abs(out).max():.3g}; expected at most {bound:g}", source=source,
                         frame=frame, field=field)
    return out


def read_camera(path: str | os.PathLike, n_frames: int | None = None) -> Camera:
    """Read and validate a camera file; with ``n_frames``, check it fits that many drawn frames."""
    return camera_from_dict(load_json(path), source=str(path), n_frames=n_frames)


def camera_from_dict(doc: Any, *, source: str = "<camera>", n_frames: int | None = None) -> Camera:
    check_header(doc, FORMAT, VERSIONS, source)
    size = as_image_size(doc.get("image_size"), source=source)
    frames = doc.get("frames")
    if not isinstance(frames, list) or not frames:
        raise InputError("expected a non-empty list of per-frame cameras", source=source, field="frames")
    if n_frames is not None and len(frames) not in (1, n_frames):
        raise InputError(
            f"has {len(frames)} cameras; expected 1 (static) or one per drawn frame ({n_frames})",
            source=source, field="frames",
        )
    Ks, Rs, ts = [], [], []
    tol = TOL.rotation_orthonormality
    for i, fr in enumerate(frames):
        if not isinstance(fr, dict):
            raise InputError("expected an object with K, R, t", source=source, frame=i)
        K = _matrix(fr.get("K"), 3, 3, source=source, frame=i, field="K", bound=INPUT_LIMITS.max_focal_px)
        R = _matrix(fr.get("R"), 3, 3, source=source, frame=i, field="R", bound=np.inf)
        t = _matrix(fr.get("t"), 3, 1, source=source, frame=i, field="t", bound=INPUT_LIMITS.max_coordinate_m)
        if not np.allclose(K[2], [0, 0, 1]) or K[0, 0] <= 0 or K[1, 1] <= 0 or abs(K[1, 0]) > 0:
            raise InputError(
                "expected K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0",
                source=source, frame=i, field="K",
            )
        # a rotation's entries are at most 1: checked first, so a huge entry cannot overflow the products
        if (np.abs(R).max() > 1.0 + tol or np.abs(R.T @ R - np.eye(3)).max() > tol
                or abs(np.linalg.det(R) - 1) > tol):
            raise InputError("R is not a rotation (orthonormal, determinant +1)", source=source, frame=i, field="R")
        Ks.append(K)
        Rs.append(R)
        ts.append(t)
    return Camera(np.stack(Ks), np.stack(Rs), np.stack(ts), (size[0], size[1]))


def camera_to_dict(cam: Camera) -> dict:
    return {
        "format": FORMAT,
        "version": 1,
        "image_size": list(cam.image_size),
        "frames": [
            {"K": K, "R": R, "t": t}
            for K, R, t in zip(np.round(cam.K, 6), np.round(cam.R, 9), np.round(cam.t, 6))
        ],
    }


def write_camera(cam: Camera, path: str | os.PathLike) -> None:
    atomic_write_json(path, camera_to_dict(cam))
