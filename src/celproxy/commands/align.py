"""``celproxy align``: the motion prior fitted to a drawing (time warp, view, camera), from paths to files.

:func:`run_align` loads the drawing and the clip, fits them (:func:`celproxy.pipeline.align_prior`) and
returns an :class:`AlignRun`; :func:`write_align` writes ``camera.json`` and ``alignment.json``. The
other commands that fit a prior (``solve``, the web app, the demo) call :func:`run_align` too.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..config import INPUT_LIMITS, SETTINGS, Settings
from ..core.drawing import DrawnSequence, with_derived_markers
from ..core.markers import figure_height
from ..core.motion import Motion
from ..core.view import facing_yaw, relative_azimuth, world_azimuth
from ..errors import InputError
from ..io.camera_json import read_camera
from ..io.drawing_json import drawing_files, read_drawing
from ..io.mocap import MocapClip, read_clip
from ..pipeline import PriorAlignment, align_prior
from .options import parse_range, parse_weights

__all__ = ["AlignRun", "run_align", "prior_at_height", "write_align", "align_command"]


@dataclass(frozen=True, eq=False)
class AlignRun:
    """What :func:`run_align` found.

    alignment : the fit. clip : the prior clip as read. motion : the part of it used, and ``markers``
    (N, M, 3) metres, its markers in ``clip.profile.markers`` order. relative_view : (azimuth,
    elevation) degrees relative to the character. first_frame : the file frame the used part starts at.
    inputs : every file and folder the run read (the drawing, its images, the prior, the camera, the
    map). drawing : the drawing as fitted (the file's, with the markers it lacks derived where its
    others define them). derived : {derived marker: the two drawn markers it is the midpoint of}.
    settings : the weights the fit used.
    """

    alignment: PriorAlignment
    clip: MocapClip
    motion: Motion
    markers: np.ndarray
    relative_view: tuple[float, float]
    first_frame: int
    inputs: tuple = ()
    drawing: DrawnSequence | None = None
    derived: dict = field(default_factory=dict)
    settings: Settings = SETTINGS


def run_align(drawing_path: Path, prior_path: Path, *, view=None, camera_path: Path | None = None,
              focal: float | None = None, band: int | None = None, prior_range: str | None = None,
              markers_map: Path | None = None, weights=None, output: Path | None = None,
              extra_inputs: tuple = (), force: bool = False, drawing: DrawnSequence | None = None,
              confirmed_only: bool = False, height: float | None = None) -> AlignRun:
    """Load, align (:func:`celproxy.pipeline.align_prior`), and return an :class:`AlignRun`.

    ``view``: (azimuth, elevation) relative to the character, degrees (None: searched). ``weights``:
    ``SECTION.NAME=VALUE`` overrides (:func:`~celproxy.commands.options.parse_weights`) or a
    :class:`~celproxy.config.Settings`. ``output``: the folder the caller will write; checked against
    every input (``extra_inputs`` too) before the fit, so a run that could not write its result fails at
    once. ``drawing``: the drawing already read from ``drawing_path`` (not read again). The drawing's
    suggested markers (``celproxy propagate``) are fitted as drawn, unless ``confirmed_only``.
    ``height``: the drawn character's standing height, metres: the prior is scaled to it first
    (:func:`prior_at_height`); else it keeps its actor's size, which with the camera estimated sets
    every depth (a note says so).
    """
    from ..io.outdir import check_output_folder

    if camera_path is not None and view is not None:
        raise InputError("give --camera or --view, not both (a known camera fixes the view)", field="view")
    settings = weights if isinstance(weights, Settings) else parse_weights(weights)
    if drawing is None:
        drawing = read_drawing(drawing_path)
    inputs = [*drawing_files(drawing_path, drawing), prior_path, camera_path, markers_map, *extra_inputs]
    drawing = drawing.confirmed_only() if confirmed_only else drawing.with_suggestions()
    drawing, derived = with_derived_markers(drawing)
    if output is not None:
        check_output_folder(output, inputs=inputs, force=force)
    clip = read_clip(prior_path, markers_map=markers_map)
    start, stop = parse_range(prior_range)
    start_in_clip = max(start - clip.first_frame, 0)
    stop_in_clip = None if stop is None else stop - clip.first_frame
    if clip.motion.n_frames < 2:
        raise InputError(f"the clip has {clip.motion.n_frames} frame; a motion prior needs at least 2",
                         source=str(prior_path), field="Frames")
    if start_in_clip >= clip.motion.n_frames - 1:
        raise InputError(f"--prior-range starts past the clip's {clip.motion.n_frames} frames", field="prior-range")
    motion = clip.motion.slice(start_in_clip, stop_in_clip)
    markers = motion.markers(clip.profile)
    size_note = None
    if height is not None:
        motion, factor, actor = prior_at_height(motion, markers, clip.profile.markers, height)
        markers = markers * factor
        size_note = (f"the prior scaled x{factor:.2f} to a character {height:.2f} m tall (--height; its actor is about "
                     f"{actor:.2f} m)")
    elif camera_path is None:
        try:
            actor = figure_height(markers, clip.profile.markers)
            size_note = (f"the camera is estimated: every depth assumes the drawn character is the prior's actor's "
                         f"size, about {actor:.2f} m tall (give --height to set the character's)")
        except InputError:  # a rig without legs or a head: no size to state (--height would say so)
            size_note = ("the camera is estimated: every depth assumes the drawn character is the prior's actor's "
                         "size (give --height to set the character's)")
    camera = read_camera(camera_path, n_frames=drawing.n_frames) if camera_path else None
    if camera is not None and tuple(camera.image_size) != tuple(drawing.image_size):
        raise InputError(f"the camera is for {camera.image_size[0]}x{camera.image_size[1]} images but the drawing "
                         f"{drawing_path} is {drawing.image_size[0]}x{drawing.image_size[1]}", source=str(camera_path),
                         field="image_size")
    yaw = facing_yaw(markers[0], clip.profile.markers)
    in_world = None if view is None else (world_azimuth(view[0], yaw), view[1])
    al = align_prior(drawing, markers, clip.profile.markers, motion.fps,
                     view=in_world, camera=camera, focal=focal, band=band, settings=settings)
    if size_note is not None:
        al = replace(al, notes=al.notes + (size_note,))
    # a mirrored prior's view is in the reflected world, where the character faces −yaw
    facing = -yaw if al.mirrored else yaw
    rel = (relative_azimuth(al.view[0], facing), al.view[1])
    return AlignRun(al, clip, motion, markers, rel, clip.first_frame + start_in_clip, tuple(inputs), drawing, derived,
                    settings)


def prior_at_height(motion: Motion, markers: np.ndarray, names: tuple[str, ...],
                    height: float) -> tuple[Motion, float, float]:
    """The prior clip performed by a figure ``height`` metres tall: (the scaled motion, the factor, its
    actor's height in metres, :func:`~celproxy.core.markers.figure_height`); markers (N, M, 3) the
    clip's, ``names`` their markers."""
    lo, hi = INPUT_LIMITS.height_range
    if not (np.isfinite(height) and lo <= height <= hi):
        raise InputError(f"--height must be a standing height of {lo:g} to {hi:g} m, got {height!r}", field="height")
    actor = figure_height(markers, names)
    factor = height / actor
    return motion.scaled(factor), factor, actor


def write_align(run: AlignRun, folder: Path) -> list[str]:
    """Write ``camera.json`` and ``alignment.json`` of a run into ``folder``; returns their names."""
    from ..io.alignment_json import write_alignment
    from ..io.camera_json import write_camera

    write_camera(run.alignment.camera, folder / "camera.json")
    write_alignment(run.alignment, folder / "alignment.json", prior_file=run.clip.name, first_frame=run.first_frame,
                    relative_view=run.relative_view)
    return ["camera.json", "alignment.json"]


def align_command(drawing_path: Path, prior_path: Path, output: Path, *, force: bool = False, **options) -> AlignRun:
    """``celproxy align``: :func:`run_align`, then its files written into ``output`` (replaced as a whole)."""
    from ..io.outdir import output_folder

    run = run_align(drawing_path, prior_path, output=output, force=force, **options)
    with output_folder(output, inputs=run.inputs, force=force) as tmp:
        write_align(run, tmp)
    return run
