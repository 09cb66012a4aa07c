"""``celproxy propagate``: markers suggested on every frame from a few annotated keyframes.

:func:`run_propagate` reads the drawing, takes its keyframes (given, or every frame with all of the
drawing's markers), fits the prior to those frames only (:func:`celproxy.pipeline.fit_keyframes`: time
warp, view, estimated camera), places the prior on every other frame, and suggests the missing markers
(:func:`celproxy.prior.suggest.suggest_markers`: the prior displaced onto the keyframes, refined by
tracking in the images). It writes a copy of the drawing whose confirmed points are the input's and
whose suggestions are stored as not yet confirmed (``celproxy.drawing`` version 2); ``solve`` and
``align`` take them as drawn unless ``--confirmed-only``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..config import MIN_MARKERS
from ..core.drawing import SUGGESTION_SOURCES, DrawnSequence, Suggestions
from ..errors import InputError
from ..io.drawing_json import check_drawing_output, drawing_files, read_drawing, write_drawing
from ..prior.suggest import METHODS, MarkerSuggestions, suggest_markers
from .options import parse_weights

__all__ = ["PropagateRun", "run_propagate", "propagate_sequence", "parse_keyframes", "keyframes_of", "gray_image"]


class PropagateRun(NamedTuple):
    """drawing : the drawing written (confirmed points and suggestions). keyframes : (K,) frames used.
    method : the method used. counts : suggestions by source. prior : the clip fitted (None for
    interpolation). notes : what the fit said."""

    drawing: DrawnSequence
    keyframes: np.ndarray
    method: str
    counts: dict
    prior: str | None
    notes: tuple


def parse_keyframes(text: str | None, n_frames: int) -> np.ndarray | None:
    """``0,8,16`` → sorted unique frame indices (checked against the drawing's frames); None for None."""
    if text is None:
        return None
    try:
        keys = sorted({int(t) for t in str(text).split(",") if t.strip()})
    except ValueError:
        raise InputError(f"expected comma-separated frame numbers, found {text!r}", field="keyframes") from None
    bad = [k for k in keys if not 0 <= k < n_frames]
    if bad:
        raise InputError(f"frame {bad[0]} is not one of the drawing's frames (0 to {n_frames - 1})", field="keyframes")
    return np.array(keys, int)


def keyframes_of(drawing: DrawnSequence, given: np.ndarray | None, source: str) -> np.ndarray:
    """The keyframes: ``given``, each checked to show at least MIN_MARKERS markers, or every frame
    with all of the drawing's markers. Raises InputError with fewer than two."""
    vis = drawing.visible
    if given is None:
        keys = np.flatnonzero(vis.all(axis=1))
        if len(keys) == 0:
            raise InputError("no frame has all of its markers annotated: annotate a few keyframes fully (or name "
                             "them with --keyframes)", source=source, field="frames")
    else:
        few = [int(k) for k in given if vis[k].sum() < MIN_MARKERS]
        if few:
            raise InputError(f"keyframe {few[0]} shows {int(vis[few[0]].sum())} markers; a keyframe needs at least "
                             f"{MIN_MARKERS}", source=source, frame=few[0], field="points")
        keys = np.asarray(given, int)
    if len(keys) < 2:
        raise InputError(f"only frame {int(keys[0])} is annotated as a keyframe; suggestions need at least two "
                         "keyframes", source=source, frame=int(keys[0]), field="frames")
    return keys


def gray_image(path: str | None, source: str, frame: int):
    """A frame's image as (H, W) uint8 gray levels for the tracker (alpha ignored), or None without one."""
    from ..io.images import read_image

    if path is None:
        return None
    a = read_image(path, source=source, frame=frame)
    if a.ndim == 3:
        a = a[..., :3].astype(float) @ np.array([0.299, 0.587, 0.114])
    return np.clip(a, 0, 255).astype(np.uint8)


def propagate_sequence(seq: DrawnSequence, keys: np.ndarray, *, clip=None, method: str = METHODS[-1], view=None,
                       focal: float | None = None, settings=None, source: str = "<drawing>") -> tuple[DrawnSequence, tuple]:
    """``seq``'s confirmed points with suggestions for every marker it lacks (see the module docstring).

    keys : (K,) keyframes (:func:`keyframes_of`); clip : the prior (a MocapClip), needed unless the method
    is interpolation. Returns (the sequence, the fit's notes).
    """
    from ..config import SETTINGS
    from ..pipeline import fit_keyframes

    settings = settings or SETTINGS
    confirmed = seq.confirmed_only()
    is_key = np.zeros(seq.n_frames, bool)
    is_key[keys] = True
    drawn = np.where(is_key[:, None, None], confirmed.points, np.nan)
    prior_px, notes = None, ()
    if method != "interpolation":
        fit = fit_keyframes(confirmed, keys, clip.markers(), clip.profile.markers, clip.motion.fps,
                            view=view, focal=focal, settings=settings)
        prior_px, notes = fit.prior_px, fit.alignment.notes
    sug = suggest_markers(drawn, is_key, prior_px=prior_px, image=lambda f: gray_image(seq.images[f], source, f),
                          image_size=seq.image_size, method=method, settings=settings.suggest)
    return _with_suggestions(confirmed, sug), tuple(notes)


def run_propagate(drawing_path: Path, output: Path, *, prior_path: Path | None = None, keyframes: str | None = None,
                  method: str = METHODS[-1], view=None, focal: float | None = None, markers_map: Path | None = None,
                  weights=None, force: bool = False) -> PropagateRun:
    """``celproxy propagate``: see the module docstring. Writes nothing when it fails."""
    from ..io.mocap import read_clip
    from .find_prior import choose_prior

    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}", field="method")
    if method != "interpolation" and prior_path is None:
        raise InputError(f"the {method} method needs --prior (a BVH clip or a folder of clips)", field="prior")
    drawing_path, output = Path(drawing_path), Path(output)
    settings = parse_weights(weights)
    seq = read_drawing(drawing_path)
    check_drawing_output(output, inputs=[*drawing_files(drawing_path, seq), prior_path, markers_map], force=force)
    keys = keyframes_of(seq.confirmed_only(), parse_keyframes(keyframes, seq.n_frames), str(drawing_path))
    clip = None
    if method != "interpolation":
        if Path(prior_path).is_dir():
            prior_path, _, _ = choose_prior(drawing_path, prior_path, drawing=seq.confirmed_only().keyframes(keys))
        clip = read_clip(prior_path, markers_map=markers_map)
    out, notes = propagate_sequence(seq, keys, clip=clip, method=method, view=view, focal=focal, settings=settings,
                                    source=str(drawing_path))
    write_drawing(out, output)
    counts = {name: int((out.suggested.source == code).sum()) if out.suggested is not None else 0
              for code, name in enumerate(SUGGESTION_SOURCES) if code}
    return PropagateRun(out, keys, method, counts, None if clip is None else clip.name, notes)


def _with_suggestions(seq: DrawnSequence, sug: MarkerSuggestions) -> DrawnSequence:
    """``seq`` (its confirmed points kept, all of them) with ``sug`` where it has no point."""
    free = ~seq.visible & (sug.source > 0)
    return replace(seq, suggested=Suggestions(np.where(free[..., None], sug.points, np.nan),
                                              np.where(free, sug.source, 0), np.where(free, sug.confidence, 0.0)))
