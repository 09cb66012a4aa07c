"""What ``celproxy info`` reports about a file: plain dictionaries, ready for JSON or a table."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..core.markers import MARKERS
from ..core.motion import is_reference_frame
from ..errors import InputError
from .bvh import read_bvh
from .camera_json import camera_from_dict
from .drawing_json import drawing_from_dict
from .jsonfile import load_json
from .mocap import match_motion_rig, read_markers_map

__all__ = ["describe_file"]


def describe_file(path: str | os.PathLike, markers_map: str | None = None) -> dict[str, Any]:
    """Describe a BVH, drawing or camera file."""
    p = Path(path)
    if not p.exists():
        raise InputError("file does not exist", source=str(path))
    if p.suffix.lower() == ".bvh":
        return _describe_bvh(p, markers_map)
    doc = load_json(p)
    fmt = doc.get("format") if isinstance(doc, dict) else None
    if fmt == "celproxy.drawing":
        return _describe_drawing(doc, p)
    if fmt == "celproxy.camera":
        cam = camera_from_dict(doc, source=str(p))
        return {"file": str(p), "kind": "camera", "frames": cam.n_frames, "static": cam.is_static,
                "image_size": list(cam.image_size),
                "focal_px": [float(v) for v in np.unique(np.round(cam.K[:, 0, 0], 3))]}
    raise InputError(
        f"cannot describe format {fmt!r}; expected a .bvh file or a celproxy.drawing / celproxy.camera JSON",
        source=str(p), field="format",
    )


def _describe_bvh(p: Path, markers_map: str | None) -> dict[str, Any]:
    mapping = read_markers_map(markers_map) if markers_map else None
    motion, info = read_bvh(p, markers_map=mapping)
    out: dict[str, Any] = {
        "file": str(p),
        "kind": "bvh",
        "frames": motion.n_frames,
        "fps": round(motion.fps, 4),
        "frame_time": info.frame_time,
        "duration_s": round(motion.duration, 4),
        "joints": motion.skeleton.n_joints - int(motion.skeleton.end_sites.sum()),
        "end_sites": int(motion.skeleton.end_sites.sum()),
        "channels": info.n_channels,
        "units": info.units + (" (guessed from the figure's size)" if info.units_guessed else ""),
        "metres_per_unit": info.metres_per_unit,
        "up_axis": info.up_axis + (" (found)" if info.up_guessed else " (given)"),
        "translation": info.translation_modes,
        "joint_names": [n for n, e in zip(motion.skeleton.names, motion.skeleton.end_sites) if not e],
    }
    try:
        prof = match_motion_rig(motion, info, mapping, source=str(p))
    except InputError as exc:
        out["profile"] = None
        out["profile_error"] = exc.message
        return out
    out["profile"] = prof.profile
    out["markers"] = {m: motion.skeleton.names[j] for m, j in zip(prof.markers, prof.joints)}
    out["markers_unmapped"] = list(prof.missing)
    # how each marker was found (profile, name rule, structure, override), what the skeleton showed,
    # and what the checks doubt (celproxy.core.rigs)
    out["markers_how"] = dict(zip(prof.markers, prof.how))
    out["rig_structure"] = prof.structure
    out["rig_doubts"] = list(prof.doubts)
    pos = motion.markers(prof)
    head = pos[:, prof.markers.index("head"), 1]
    feet = [prof.markers.index(m) for m in ("l_ankle", "r_ankle", "l_toe", "r_toe") if m in prof.markers]
    out["frame0_reference_pose"] = is_reference_frame(pos)  # a T-/bind pose, left out when used as a prior
    out["head_height_m"] = round(float(np.median(head)), 3)
    out["lowest_foot_m"] = round(float(pos[:, feet, 1].min()), 3)
    return out


def _describe_drawing(doc: dict, p: Path) -> dict[str, Any]:
    seq = drawing_from_dict(doc, source=str(p), base=p.parent)
    images = [i for i in seq.images if i is not None]
    return {
        "file": str(p),
        "kind": "drawing",
        "frames": seq.n_frames,
        "fps": seq.fps,
        "image_size": list(seq.image_size),
        "markers": list(seq.markers),
        "visible_frames": seq.visibility_counts(),
        "images": len(images),
        "images_missing": sum(not Path(i).exists() for i in images),
        "boxes": {k: int((~np.isnan(v[:, 0, 0])).sum()) for k, v in seq.boxes.items()},
        "segmentations": sum(s is not None for s in seq.segmentations),
        "markers_not_annotated": [m for m in MARKERS if m not in seq.markers],
    }
