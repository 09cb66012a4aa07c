"""Tasks: one user-facing job each, from paths to results (io → pipeline). The CLI and the demo call these."""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path

from .config import CAMERA_WEIGHTS, REGISTRATION_WEIGHTS, CameraWeights, RegistrationWeights
from .errors import InputError
from .io.camera_json import read_camera
from .io.drawing_json import read_drawing
from .io.mocap import read_clip
from .pipeline import align_prior
from .synth import facing_yaw

__all__ = ["parse_range", "parse_weights", "run_align"]


def parse_range(text: str | None) -> tuple[int, int | None]:
    if not text:
        return 0, None
    try:
        a, b = text.split(":")
        start = int(a) if a.strip() else 0
        stop = int(b) if b.strip() else None
    except ValueError:
        raise InputError(f"expected START:END in clip frames (e.g. 120:480), got {text!r}", field="prior-range") from None
    if start < 0 or (stop is not None and stop <= start + 1):
        raise InputError(f"the range {text!r} holds fewer than two frames", field="prior-range")
    return start, stop


def parse_weights(items: tuple[str, ...] | list[str] | None) -> tuple[CameraWeights, RegistrationWeights]:
    """``NAME=VALUE`` overrides of :class:`CameraWeights` and :class:`RegistrationWeights` fields."""
    cam, reg = {}, {}
    cam_fields = {f.name: f.type for f in fields(CameraWeights)}
    reg_fields = {f.name: f.type for f in fields(RegistrationWeights)}
    for item in items or ():
        name, sep, value = item.partition("=")
        name = name.strip().replace("-", "_")
        target = cam if name in cam_fields else reg if name in reg_fields else None
        if not sep or target is None:
            raise InputError(
                f"expected NAME=VALUE with NAME one of {', '.join(list(cam_fields) + list(reg_fields))}; got {item!r}",
                field="weight",
            )
        kind = (cam_fields | reg_fields)[name]
        try:
            target[name] = value if kind in ("str", str) else (int(value) if kind in ("int", int) else float(value))
        except ValueError:
            raise InputError(f"{name}: expected a number, got {value!r}", field="weight") from None
    return replace(CAMERA_WEIGHTS, **cam), replace(REGISTRATION_WEIGHTS, **reg)


def run_align(drawing_path: Path, prior_path: Path, *, view=None, camera_path: Path | None = None,
              focal: float | None = None, band: int | None = None, prior_range: str | None = None,
              markers_map: Path | None = None, weights: tuple[str, ...] | None = None):
    """Load, align (pipeline.align_prior), and return (alignment, clip, relative view, first file frame)."""
    cam_w, reg_w = parse_weights(weights)
    drawing = read_drawing(drawing_path)
    clip = read_clip(prior_path, markers_map=markers_map)
    start, stop = parse_range(prior_range)
    start_in_clip = max(start - clip.first_frame, 0)
    stop_in_clip = None if stop is None else stop - clip.first_frame
    if start_in_clip >= clip.motion.n_frames - 1:
        raise InputError(f"--prior-range starts past the clip's {clip.motion.n_frames} frames", field="prior-range")
    motion = clip.motion.slice(start_in_clip, stop_in_clip)
    markers = motion.markers(clip.profile)
    camera = read_camera(camera_path, n_frames=drawing.n_frames) if camera_path else None
    yaw = facing_yaw(markers[0], clip.profile.markers)
    world_view = None if view is None else ((view[0] + yaw + 180.0) % 360.0 - 180.0, view[1])
    al = align_prior(drawing, markers, clip.profile.markers, motion.fps, prior_root=motion.root_translation,
                     view=world_view, camera=camera, focal=focal, band=band,
                     camera_weights=cam_w, registration_weights=reg_w)
    rel = ((al.view[0] - yaw + 180.0) % 360.0 - 180.0, al.view[1])
    return al, clip, rel, clip.first_frame + start_in_clip
