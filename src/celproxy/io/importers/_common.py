"""Helpers shared by the importers: the result type, frame rates, image sizes."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...config import TOL
from ...core.drawing import DrawnSequence
from ...errors import InputError
from ..images import image_size
from ..jsonfile import as_fps, as_image_size

__all__ = ["ImportResult", "source_file", "check_fps", "check_image_size", "absolute", "frame_list", "resolve_image_size", "make_result"]

#: (width, height) in pixels.
Size = tuple[int, int]


@dataclass(frozen=True)
class ImportResult:
    """What an importer read.

    Attributes
    ----------
    sequence : DrawnSequence
        The imported markers, in canonical marker order.
    unmapped : tuple of str
        Source keypoint names that map to no canonical marker.
    notes : tuple of str
        Human-readable remarks (the layout detected, detections merged, frames with nobody, ...).
    """

    sequence: DrawnSequence
    unmapped: tuple[str, ...]
    notes: tuple[str, ...]


# ---------------------------------------------------------------------------------------------
# Helpers shared by the importers (defined before the importers are imported below).
# ---------------------------------------------------------------------------------------------


def source_file(src: str | os.PathLike, default_name: str, tool: str) -> Path:
    """The annotation file ``src``, or ``default_name`` inside it when ``src`` is a folder."""
    path = Path(src)
    if path.is_dir():
        path = path / default_name
    if not path.is_file():
        raise InputError(f"does not exist; expected {tool} {default_name} or its folder", source=str(path))
    return path


def check_fps(fps: float | None, default: float, *, source: str) -> float:
    """The frame rate to use: ``fps`` if given (must be positive), else the format's ``default``."""
    if fps is None:
        return default
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
        raise InputError(f"fps must be a positive number, got {fps!r}", source=source, field="fps")
    return float(fps)


def check_image_size(size: Sequence[int], *, source: str) -> Size:
    """A user-given ``(width, height)``: two positive whole numbers of pixels."""
    if (not isinstance(size, (tuple, list)) or len(size) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)):
        raise InputError(f"image_size must be (width, height) in whole pixels > 0, got {size!r}",
                         source=source, field="image_size")
    return int(size[0]), int(size[1])


def absolute(path: str | os.PathLike) -> str:
    """``path`` as an absolute, normalised path string (the file need not exist)."""
    return os.path.abspath(path)


def frame_list(frames: Sequence[int]) -> str:
    """``[1, 2, 5]`` → ``"frames 1, 2, 5"`` (shortened past ten)."""
    shown = ", ".join(map(str, frames[:10]))
    more = f", ... ({len(frames)} in all)" if len(frames) > 10 else ""
    return f"frame{'s' if len(frames) > 1 else ''} {shown}{more}"


def resolve_image_size(
    files: Sequence[tuple[int, str | None, Size | None]],
    *,
    override: Sequence[int] | None,
    source: str,
) -> Size:
    """The sequence's one image size.

    Parameters
    ----------
    files : sequence of (frame, image path or None, declared (width, height) or None)
        Each image of the sequence with the size the source states for it, if any.
    override : (width, height), optional
        The user's ``image_size``; it wins over everything else.

    Raises
    ------
    InputError
        An image file's size differs from the stated one or from another frame's, or no size is
        known at all (then the message asks for ``image_size``).
    """
    if override is not None:
        size = check_image_size(override, source=source)
        # the frames' images, where they exist, are what every later step lays the points on
        frame, path = next(((f, p) for f, p, _ in files if p is not None and os.path.isfile(p)), (None, None))
        found = None if path is None else image_size(path, source=source, frame=frame)
        if found is not None and tuple(found) != size:
            raise InputError(f"image_size {size[0]}x{size[1]} was given but the frame's image {path} is "
                             f"{found[0]}x{found[1]} pixels; the points are pixels of the images the drawing names",
                             source=source, frame=frame, field="image_size")
        return size
    first: tuple[int, Size] | None = None
    for frame, path, declared in files:
        found = None if path is None else image_size(path, source=source, frame=frame)
        if found is not None and declared is not None and tuple(found) != tuple(declared):
            raise InputError(
                f"image {path} is {found[0]}x{found[1]} pixels but the source says {declared[0]}x{declared[1]}",
                source=source, frame=frame, field="image_size",
            )
        size = found or declared
        if size is None:
            continue
        size = (int(size[0]), int(size[1]))
        if first is None:
            first = (frame, size)
        elif size != first[1]:
            raise InputError(
                f"this frame's image is {size[0]}x{size[1]} pixels but frame {first[0]}'s is "
                f"{first[1][0]}x{first[1][1]}; all frames of a sequence must share one image size",
                source=source, frame=frame, field="image_size",
            )
    if first is None:
        raise InputError(
            "no image size: the source states none and no image file was found; "
            "pass image_size=(width, height) in pixels (CLI: --image-size W H)",
            source=source, field="image_size",
        )
    return first[1]


def make_result(
    *,
    source: str,
    names: Sequence[str],
    columns: Mapping[str, int],
    values: np.ndarray,
    image_size: Size,
    fps: float,
    images: Sequence[str | None] = (),
    segmentations: Sequence[str | None] = (),
    unmapped: Sequence[str] = (),
    notes: Sequence[str] = (),
) -> ImportResult:
    """Assemble the :class:`ImportResult` from the source's keypoints.

    Parameters
    ----------
    names : sequence of str, (K,)
        The source's keypoint names (used in error messages).
    columns : mapping
        canonical marker → index into ``names``, in canonical marker order.
    values : (F, K, 2) float, pixels
        Keypoint positions per frame, origin top-left, NaN where not visible.

    Raises
    ------
    InputError
        No keypoint maps to a canonical marker, or a point lies far outside the image (the same
        check as :func:`celproxy.io.drawing_json.read_drawing`).
    """
    if not columns:
        raise InputError(
            "no keypoint name maps to a canonical marker; names seen: " + ", ".join(names),
            source=source, field="keypoints",
        )
    # the limits the drawing's reader holds it to: nothing is written that celproxy would then refuse
    fps = as_fps(fps, source=source)
    image_size = as_image_size([int(v) for v in image_size], source=source)
    values = np.asarray(values, float)
    if (values.ndim != 3 or values.shape[0] == 0 or values.shape[1] != len(names)
            or not np.isfinite(values[:, list(columns.values())]).any()):
        raise InputError("no marker is labelled in any frame (an annotation task not yet annotated?)",
                         source=source, field="keypoints")
    w, h = image_size
    margin = TOL.image_margin * max(w, h)
    for marker, k in columns.items():
        xy = values[:, k]
        bad = ~np.isnan(xy[:, 0]) & ((xy[:, 0] < -margin) | (xy[:, 0] > w + margin)
                                     | (xy[:, 1] < -margin) | (xy[:, 1] > h + margin))
        if bad.any():
            f = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"point ({xy[f, 0]:g}, {xy[f, 1]:g}) lies far outside the {w}x{h} image (pixels, origin top-left)",
                source=source, frame=f, field=names[k],
            )
    notes = list(notes)
    missing = [i for i, p in enumerate(images) if p is not None and not os.path.isfile(p)]
    if missing:
        notes.append(f"{len(missing)} of {len(images)} frame images not found (paths kept), first: {images[missing[0]]}")
    seq = DrawnSequence(
        markers=tuple(columns),
        points=values[:, list(columns.values())],
        image_size=image_size,
        fps=fps,
        images=tuple(images),
        segmentations=tuple(segmentations),
    )
    return ImportResult(seq, tuple(unmapped), tuple(notes))


# The importers use the helpers above, so they are imported after them.
