"""The ``celproxy.alignment`` file (v1): the motion prior fitted to a drawing (``celproxy align``)."""

from __future__ import annotations

import os

import numpy as np

from .atomic import atomic_write_json

__all__ = ["FORMAT", "view_to_dict", "alignment_to_dict", "write_alignment"]

FORMAT = "celproxy.alignment"


def _nan_to_none(a: np.ndarray, decimals: int) -> list:
    a = np.round(np.asarray(a, float), decimals)
    return [None if np.isnan(v) else float(v) for v in a.ravel()] if a.ndim == 1 else [_nan_to_none(r, decimals) for r in a]


def view_to_dict(al, relative_view: tuple[float, float]) -> dict:
    """The view of a :class:`celproxy.pipeline.PriorAlignment`, as written in alignment, proxy and report files."""
    search = al.view_search
    view = {
        "azimuth": al.view[0], "elevation": al.view[1], "mirrored": al.mirrored,
        "relative_azimuth": relative_view[0], "searched": search is not None,
    }
    if search is not None:
        view["cost"] = search.best.cost
        if search.runner_up is not None:
            r = search.runner_up
            view["runner_up"] = {"azimuth": r.azimuth, "elevation": r.elevation, "mirrored": r.mirrored, "cost": r.cost}
    return view


def alignment_to_dict(al, *, prior_file: str, first_frame: int, relative_view: tuple[float, float]) -> dict:
    """``al``: a :class:`celproxy.pipeline.PriorAlignment`."""
    view = view_to_dict(al, relative_view)
    per_marker = np.sqrt(np.nanmean(al.reprojection_px ** 2, axis=0))
    return {
        "format": FORMAT,
        "version": 1,
        "prior": prior_file,
        "markers": list(al.markers),
        "prior_frames": (al.warp.prior_frames + first_frame).tolist(),
        "prior_times": np.round(al.warp.prior_times + first_frame, 4).tolist(),
        "warp_cost": al.warp.cost,
        "view": view,
        "camera_estimated": al.camera_estimated,
        "reprojection_rms_px": al.rms_px,
        "reprojection_rms_px_per_marker": dict(zip(al.markers, _nan_to_none(per_marker, 3))),
        "prior_points": np.round(al.prior_points, 5).tolist(),
        "modified_pose": np.round(al.modified_pose, 5).tolist(),
        "notes": list(al.notes),
    }


def write_alignment(al, path: str | os.PathLike, **kw) -> None:
    atomic_write_json(path, alignment_to_dict(al, **kw))
