"""The ``celproxy.proxy`` file (v1) and the solve report: see ``docs/formats.md``."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..config import INPUT_LIMITS
from ..errors import InputError
from .atomic import atomic_write_json
from .camera_json import camera_from_dict, camera_to_dict
from .jsonfile import as_fps, as_image_size, check_header, load_json

__all__ = ["FORMAT", "proxy_to_dict", "write_proxy", "read_proxy", "proxy_from_dict", "report_to_dict", "find_proxy"]

FORMAT = "celproxy.proxy"
VERSIONS = (1,)


def _nullable(a: np.ndarray, decimals: int = 6):
    """``a`` rounded, for :func:`~celproxy.io.atomic.dumps_json`, with None in place of each last-axis
    row that holds a NaN: an array where there is none (written by orjson), nested lists where there is."""
    a = np.round(np.asarray(a, float), decimals)
    bad = np.isnan(a).any(axis=-1)
    if a.ndim == 1:
        return None if bad else a
    if not bad.any():
        return a
    if a.ndim == 2:
        return [None if b else row for row, b in zip(a.tolist(), bad)]
    return [_nullable(sub, decimals) for sub in a]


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
        "prior_frames": np.asarray(proxy.prior_frames),
        "view": view,
        "points": _nullable(proxy.points),
        "filled": proxy.filled.astype(bool),
        "volumes": [
            {"name": v.name, "from": v.start, "to": v.end, "radius": np.round(v.radius, 5), "source": list(v.source)}
            for v in proxy.volumes
        ],
        "spheres": [{"at": s.marker, "radius": np.round(s.radius, 5)} for s in proxy.spheres],
        "skeleton": proxy.skeleton,
    }
    if prior_search is not None:
        doc["prior_search"] = prior_search
    return doc


def write_proxy(proxy, path: str | os.PathLike, **kw) -> None:
    atomic_write_json(path, proxy_to_dict(proxy, **kw))


def read_proxy(path: str | os.PathLike):
    """Read and validate a ``proxy.json`` (``celproxy.proxy`` v1) into a :class:`Proxy`."""
    return proxy_from_dict(load_json(path), source=str(path))


def _array(v, shape_tail: tuple[int, ...], F: int, *, source: str, field: str, what: str) -> np.ndarray:
    """A per-frame nested list (nulls → NaN) as a float array of shape (F, *shape_tail)."""
    def conv(x, depth):
        if x is None:
            return np.full(shape_tail[depth:], np.nan) if depth < len(shape_tail) else np.nan
        if depth == len(shape_tail):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise InputError(f"expected numbers ({what}), found {x!r}"[:120], source=source, field=field)
            if not (math.isfinite(x) and abs(x) <= INPUT_LIMITS.max_coordinate_m):
                raise InputError(f"expected a finite number within ±{INPUT_LIMITS.max_coordinate_m:g} m ({what}), "
                                 f"found {x:.6g}", source=source, field=field)
            return float(x)
        if not isinstance(x, list) or len(x) != shape_tail[depth]:
            raise InputError(f"expected {what}", source=source, field=field)
        return [conv(y, depth + 1) for y in x]

    if not isinstance(v, list) or len(v) != F:
        raise InputError(f"expected one entry per frame ({F}) of {what}", source=source, field=field)
    out = np.empty((F, *shape_tail))
    for i, x in enumerate(v):
        try:
            out[i] = conv(x, 0)
        except InputError as exc:
            raise InputError(exc.message, source=source, frame=i, field=field) from None
    return out


def _list(doc: dict, key: str, source: str) -> list:
    v = doc.get(key) or []
    if not isinstance(v, list):
        raise InputError("expected a list", source=source, field=key)
    return v


def _radii(r: np.ndarray, *, source: str, field: str) -> np.ndarray:
    """Radii (F, ...) in metres: every one given (no null) and positive."""
    bad = ~(r > 0)
    if bad.any():
        i = int(np.nonzero(bad)[0][0])
        v = r[i].ravel()[np.nonzero(bad[i].ravel())[0][0]]
        raise InputError(f"expected a radius > 0 m, found {'null' if np.isnan(v) else f'{v:g}'}", source=source,
                         frame=i, field=field)
    return r


def proxy_from_dict(doc, *, source: str = "<proxy>"):
    from ..proxies.model import Proxy, Sphere, Volume

    check_header(doc, FORMAT, VERSIONS, source)
    markers = doc.get("markers")
    if not isinstance(markers, list) or not markers or not all(isinstance(m, str) for m in markers):
        raise InputError("expected a non-empty list of marker names", source=source, field="markers")
    points = doc.get("points")
    if not isinstance(points, list) or not points:
        raise InputError("expected frames x markers x 3 points", source=source, field="points")
    F, M = len(points), len(markers)
    P = _array(points, (M, 3), F, source=source, field="points", what=f"{M} markers x [x, y, z] (or null)")
    cam = camera_from_dict(doc.get("cameras"), source=f"{source} (cameras)", n_frames=F).frames(F)
    size = as_image_size(doc.get("image_size"), source=source)
    fps = as_fps(doc.get("fps"), source=source)
    filled = doc.get("filled")
    if not (isinstance(filled, list) and len(filled) == F and all(isinstance(r, list) and len(r) == M
                                                                  and all(isinstance(b, bool) for b in r) for r in filled)):
        raise InputError(f"expected {F} frames x {M} markers of true/false", source=source, field="filled")
    prior_frames = doc.get("prior_frames", [0] * F)
    if not isinstance(prior_frames, list) or len(prior_frames) != F or not all(
            isinstance(k, int) and not isinstance(k, bool) and k >= 0 for k in prior_frames):
        raise InputError(f"expected one prior frame (a whole number >= 0) per drawn frame ({F})", source=source,
                         field="prior_frames")
    volumes = []
    for j, v in enumerate(_list(doc, "volumes", source)):
        fld = f"volumes[{j}]"
        if not isinstance(v, dict) or not all(k in v for k in ("name", "from", "to", "radius")):
            raise InputError("expected {name, from, to, radius}", source=source, field=fld)
        if not isinstance(v["name"], str):
            raise InputError("expected a limb name", source=source, field=f"{fld}.name")
        for k in ("from", "to"):
            if not isinstance(v[k], str) or v[k] not in markers:
                raise InputError(f"{k} marker {v[k]!r} is not one of the file's markers"[:160], source=source, field=fld)
        r = _radii(_array(v["radius"], (2,), F, source=source, field=f"{fld}.radius", what="[r1, r2] in metres"),
                   source=source, field=f"{fld}.radius")
        src = v.get("source") or ["default"] * F
        if not (isinstance(src, list) and len(src) == F and all(isinstance(x, str) for x in src)):
            raise InputError(f"expected one radius source (a word) per frame ({F})", source=source, field=f"{fld}.source")
        volumes.append(Volume(v["name"], v["from"], v["to"], r, tuple(src)))
    spheres = []
    for j, s in enumerate(_list(doc, "spheres", source)):
        fld = f"spheres[{j}]"
        if not isinstance(s, dict) or not isinstance(s.get("at"), str) or s["at"] not in markers:
            raise InputError("expected {at: a marker of the file, radius}", source=source, field=fld)
        r = _radii(_array(s.get("radius"), (), F, source=source, field=f"{fld}.radius", what="a radius in metres"),
                   source=source, field=f"{fld}.radius")
        spheres.append(Sphere(s["at"], r))
    if doc.get("skeleton") is not None and not isinstance(doc["skeleton"], str):
        raise InputError("expected the skeleton's file name or null", source=source, field="skeleton")
    return Proxy(
        markers=tuple(markers), fps=float(fps), image_size=(int(size[0]), int(size[1])), camera=cam,
        points=P, filled=np.asarray(filled, bool), prior_frames=np.asarray(prior_frames, int),
        volumes=tuple(volumes), spheres=tuple(spheres), skeleton=doc.get("skeleton"),
        extras={k: doc[k] for k in ("prior", "view", "prior_search") if k in doc},
    )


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
    doc = {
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
    sk = result.skeleton
    if sk is not None:
        doc["skeleton"] = _skeleton_report(sk, result.proxy, al)
    return doc


def _skeleton_report(sk, proxy, al) -> dict:
    """Level 3: per marker how far the skeleton reprojects from the drawing (RMS px over the drawn
    frames) and from the level-1 point (metres); with the drawing's proportions also the bone lengths
    and the planted feet (frames, and how far they move per frame beside the prior's own slide)."""
    from ..proxies.drawn_skeleton import foot_slide

    names = proxy.markers
    cam = proxy.camera.frames(proxy.n_frames)
    drawn_ok = ~np.isnan(proxy.points[..., 0]) & ~proxy.filled
    e = np.linalg.norm(cam.project(sk.markers) - cam.project(proxy.points), axis=-1)  # level 1 is the drawing
    gap = np.linalg.norm(sk.markers - proxy.points, axis=-1)
    out = {"follows_drawing": sk.lengths is not None,
           "per_marker": {m: {"rms_px": _f(np.sqrt(np.mean(e[drawn_ok[:, k], k] ** 2))) if drawn_ok[:, k].any() else None,
                              "max_from_level1_m": _f(np.nanmax(gap[:, k])) if np.isfinite(gap[:, k]).any() else None}
                          for k, m in enumerate(names)}}
    if sk.lengths is not None:
        out["bone_lengths_m"] = {f"{names[a]}-{names[c]}": _f(v) for (a, c), v in sk.lengths.lengths.items()}
        out["bone_lengths_paired"] = list(sk.lengths.symmetric)
        s, p = foot_slide(sk.markers, sk.contacts), foot_slide(al.prior_points, sk.contacts)
        planted = sk.contacts >= 0
        out["contacts"] = {"frames": {names[j]: int(planted[:, j].sum()) for j in range(len(names)) if planted[:, j].any()},
                           "slide_max_m": _f(s["max"]), "slide_mean_m": _f(s["mean"]),
                           "prior_slide_max_m": _f(p["max"]), "prior_slide_mean_m": _f(p["mean"])}
    return out


def _f(x) -> float:
    return round(float(x), 6)


def find_proxy(path: str | os.PathLike) -> Path:
    """``path`` is a solve's output folder (holding proxy.json) or a proxy.json itself."""
    p = Path(path)
    if p.is_dir():
        p = p / "proxy.json"
    if not p.is_file():
        raise InputError("no proxy.json here; give the output folder of `celproxy solve` or its proxy.json",
                         source=str(path))
    return p

