"""What the page's 3D views and the review overlay draw, computed from celproxy's own files.

- :func:`prior_payload`: the motion prior's canonical markers (metres, Y up) for the artist's-view panel.
- :func:`review_payload`: a solve's proxies reprojected into the drawing (paper §3.3 camera) with the
  error of each drawn marker, and the cylinder outlines of the collision volumes.
- :func:`scan_frame`: limb quadrilaterals scanned from a frame's image (paper §3.4.2, ``proxies.scan``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.markers import LIMBS, subset_parents
from ..errors import InputError
from ..io.jsonfile import load_json

__all__ = ["MAX_PRIOR_FRAMES", "prior_payload", "review_payload", "scan_frame"]

#: the artist's-view panel gets at most this many prior frames (evenly subsampled)
MAX_PRIOR_FRAMES = 400


def _nulls(a: np.ndarray, decimals: int) -> list:
    """A float array as nested lists, NaN → None."""
    r = np.round(a, decimals).astype(object)
    r[~np.isfinite(a)] = None
    return r.tolist()


def prior_payload(prior_path: Path) -> dict:
    """The prior's markers for the artist's view: names, parents, frames × markers × 3 (metres), fps,
    the file frame of each sample, and the facing yaw of its first frame (degrees about +Y; 0: +Z), which
    turns a view relative to the character into the prior's world (as ``celproxy.commands.align.run_align`` does)."""
    from ..core.view import facing_yaw
    from ..io.mocap import read_clip

    clip = read_clip(prior_path)
    names = tuple(clip.profile.markers)
    X = clip.markers()
    step = max(1, int(np.ceil(X.shape[0] / MAX_PRIOR_FRAMES)))
    idx = np.arange(0, X.shape[0], step)
    return {
        "name": clip.name,
        "markers": list(names),
        "parents": subset_parents(names),
        "fps": float(clip.motion.fps) / step,
        "file_frames": (idx + clip.first_frame).tolist(),
        "points": _nulls(X[idx], 4),
        "facing_yaw": facing_yaw(X[0], names),
    }


def review_payload(out_dir: Path, drawing: dict) -> dict:
    """The solve in ``out_dir`` as the review overlay draws it.

    Returns ``{markers, fps, frames, points (F×M×2 px or null), filled (F×M), error_px (F×M, null where
    not drawn), per_marker (report.json's), max_px, volumes [{name, from, to, outline: F×4×2}], warnings,
    lines}``. The error is the distance from each reprojected attachment point to the drawn marker of the
    drawing as it is now.
    """
    from ..io.proxy_json import read_proxy

    proxy_file = out_dir / "proxy.json"
    if not proxy_file.exists():
        raise FileNotFoundError(proxy_file)
    proxy = read_proxy(proxy_file)
    report = load_json(out_dir / "report.json") if (out_dir / "report.json").exists() else {}
    F, M = proxy.points.shape[:2]
    cam = proxy.camera.frames(F)
    x = cam.project(proxy.points)  # (F, M, 2)
    drawn = np.full((F, M, 2), np.nan)
    frames = drawing.get("frames", [])
    for i in range(min(F, len(frames))):
        pts = frames[i].get("points") or {}
        for k, m in enumerate(proxy.markers):
            p = pts.get(m)
            if p is not None:
                drawn[i, k] = p
    err = np.linalg.norm(x - drawn, axis=-1)
    col = {m: k for k, m in enumerate(proxy.markers)}
    volumes = []
    for v in proxy.volumes:
        ends = proxy.points[:, [col[v.start], col[v.end]]]  # (F, 2, 3)
        xy = cam.project(ends)
        depth = cam.depth(ends)
        focal = cam.K[:, 0, 0][:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            r_px = focal * v.radius / depth  # (F, 2)
            d = xy[:, 1] - xy[:, 0]
            n = np.stack([d[:, 1], -d[:, 0]], axis=-1) / np.linalg.norm(d, axis=-1, keepdims=True)
        a, b = xy[:, 0], xy[:, 1]
        outline = np.stack([a + r_px[:, :1] * n, b + r_px[:, 1:] * n, b - r_px[:, 1:] * n, a - r_px[:, :1] * n], axis=1)
        volumes.append({"name": v.name, "from": v.start, "to": v.end, "outline": _nulls(outline, 2),
                        "source": list(v.source)})
    rep = report.get("reprojection", {})
    lines = (out_dir / "report.txt").read_text(encoding="utf-8").splitlines() if (out_dir / "report.txt").exists() else []
    return {
        "markers": list(proxy.markers),
        "fps": proxy.fps,
        "frames": F,
        "points": _nulls(x, 2),
        "filled": proxy.filled.tolist(),
        "error_px": _nulls(err, 3),
        "per_marker": rep.get("per_marker", {}),
        "max_px": rep.get("max_px"),
        "volumes": volumes,
        "warnings": report.get("warnings", []),
        "lines": lines,
        "view": proxy.extras.get("view"),
    }


def scan_frame(drawing: dict, base: Path, index: int, *, source: str) -> dict:
    """Scan frame ``index``'s image for limb quadrilaterals around its drawn markers.

    Returns ``{"boxes": {limb: [[x, y] × 4]}, "warnings": [...]}`` (p1, p4 at the limb's first marker).
    """
    from ..io.images import read_image
    from ..proxies.scan import scan_limbs
    from .paths import OutsideRoot, resolve_inside

    frames = drawing["frames"]
    if not 0 <= index < len(frames):
        raise InputError(f"no frame {index}; the sequence has {len(frames)} frames", source=source, frame=index, field="frames")
    fr = frames[index]
    if not fr.get("image"):
        raise InputError("the frame has no image to scan", source=source, frame=index, field="image")
    try:
        image_path = resolve_inside(base, fr["image"])
        mask_path = resolve_inside(base, fr["segmentation"]) if fr.get("segmentation") else None
    except OutsideRoot:
        raise InputError("the frame's image lies outside the drawing's folder", source=source, frame=index,
                         field="image") from None
    image = read_image(image_path, source=source, frame=index, field="image")
    mask = None if mask_path is None else read_image(mask_path, source=source, frame=index, field="segmentation")
    if mask is not None and mask.ndim == 3:
        mask = mask[..., 0]
    points = {m: p for m, p in (fr.get("points") or {}).items() if p is not None}
    scans = scan_limbs(image, points, mask=mask, limbs=LIMBS)
    return {
        "boxes": {s.limb: np.round(s.quad, 3).tolist() for s in scans if s.quad is not None},
        "warnings": [s.warning for s in scans if s.warning],
    }
