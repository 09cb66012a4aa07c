"""The ``celproxy.proxy`` file (v1) and the solve report: see ``docs/formats.md``."""

from __future__ import annotations

import os

import numpy as np

from .atomic import atomic_write_json
from .camera_json import camera_to_dict

__all__ = ["FORMAT", "proxy_to_dict", "write_proxy", "report_to_dict"]

FORMAT = "celproxy.proxy"


def _nullable(a: np.ndarray, decimals: int = 6):
    """Nested lists with None for NaN entries of the last axis."""
    a = np.asarray(a, float)
    if a.ndim == 1:
        return None if np.isnan(a).any() else np.round(a, decimals).tolist()
    return [_nullable(x, decimals) for x in a]


def proxy_to_dict(proxy, *, prior_file: str, view: dict, prior_search: dict | None = None) -> dict:
    """``proxy``: a :class:`celproxy.proxies.model.Proxy`; ``prior_search``: the library match the
    prior was chosen by, when it was (``solve --prior LIBRARY_DIR``)."""
    doc = {
        "format": FORMAT,
        "version": 1,
        "markers": list(proxy.markers),
        "fps": proxy.fps,
        "image_size": list(proxy.image_size),
        "cameras": camera_to_dict(proxy.camera),
        "prior": prior_file,
        "prior_frames": np.asarray(proxy.prior_frames).tolist(),
        "view": view,
        "points": _nullable(proxy.points),
        "filled": proxy.filled.astype(bool).tolist(),
        "volumes": [
            {"name": v.name, "from": v.start, "to": v.end, "radius": np.round(v.radius, 5).tolist(), "source": list(v.source)}
            for v in proxy.volumes
        ],
        "spheres": [{"at": s.marker, "radius": np.round(s.radius, 5).tolist()} for s in proxy.spheres],
        "skeleton": proxy.skeleton,
    }
    if prior_search is not None:
        doc["prior_search"] = prior_search
    return doc


def write_proxy(proxy, path: str | os.PathLike, **kw) -> None:
    atomic_write_json(path, proxy_to_dict(proxy, **kw))


def report_to_dict(result, *, view: dict) -> dict:
    """Per-marker and per-frame reprojection error, the time warp's cost, the view, the warnings."""
    err = result.reprojection_px
    names = result.proxy.markers
    with np.errstate(invalid="ignore"):
        per_marker = {m: {"rms_px": _f(np.sqrt(np.nanmean(err[:, k] ** 2))) if np.isfinite(err[:, k]).any() else None,
                          "max_px": _f(np.nanmax(err[:, k])) if np.isfinite(err[:, k]).any() else None,
                          "drawn_frames": int(np.isfinite(err[:, k]).sum()),
                          "filled_frames": int(result.proxy.filled[:, k].sum())}
                      for k, m in enumerate(names)}
        per_frame = [_f(np.sqrt(np.nanmean(row ** 2))) if np.isfinite(row).any() else None for row in err]
    al = result.alignment
    return {
        "format": "celproxy.report",
        "version": 1,
        "frames": result.proxy.n_frames,
        "markers": list(names),
        "reprojection": {
            "max_px": _f(np.nanmax(err)) if np.isfinite(err).any() else None,
            "per_marker": per_marker,
            "per_frame_rms_px": per_frame,
        },
        "prior_reprojection_rms_px": al.rms_px,
        "warp_cost": al.warp.cost,
        "view": view,
        "camera_estimated": al.camera_estimated,
        "volumes": len(result.proxy.volumes),
        "warnings": list(result.warnings),
    }


def _f(x) -> float:
    return round(float(x), 6)
