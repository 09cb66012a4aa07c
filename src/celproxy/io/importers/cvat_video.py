"""CVAT for video 1.1 XML (``annotations.xml`` of a CVAT video task, or the folder holding it).

Animators annotate a sequence as *tracks* (the format: https://docs.cvat.ai/docs/other/xml_format):

- a **skeleton track** ``<track label="person"><skeleton frame="F" keyframe="0|1" outside="0|1">``, each
  skeleton holding one ``<points label="left_wrist" points="x,y" outside="0|1" occluded="0|1"/>`` per
  element;
- or one **points track** per keypoint, ``<track label="left_wrist"><points frame="F" points="x,y"
  outside="0|1" occluded="0|1" keyframe="0|1"/>``.

CVAT exports every frame of a track, its interpolated frames too (``keyframe="0"``); a shape that is
``outside`` is not in the frame (not visible); an ``occluded`` one is labelled behind something (kept as
visible, or dropped with ``occluded="drop"``, as the COCO importer does). A keypoint missing from a frame
is not visible there. Names map to the canonical markers by the same rules as COCO's
(:func:`celproxy.io.importers._names.alias_marker`). Frames: the task's (``meta/task`` or ``meta/job``),
CVAT's frame numbers counted from ``start_frame`` in steps of ``frame_filter``'s ``step=N``,
``size`` of them (or up to the last annotated frame); a number that is not one of them is refused,
and two points for one label in one frame too (never one kept silently over the other). Their images
``frame_NNNNNN.png`` (CVAT's number, or the position) beside the XML in ``images/`` when present, the
image size from ``meta/task/original_size``. A file with ``<image>`` elements and no ``<track>`` is a
CVAT for images export (CVAT's ``mode`` says "annotation" for every task made from images, so it
does not decide).

Parsed with ``defusedxml`` (entity expansion and external entities refused: an XML file someone sent
cannot make celproxy read other files or exhaust memory).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

import numpy as np
from defusedxml import ElementTree
from defusedxml.common import DefusedXmlException

from ...config import INPUT_LIMITS
from ...errors import InputError
from ..jsonfile import check_regular_file
from ._common import ImportResult, absolute, check_fps, frame_list, make_result, resolve_image_size, source_file
from ._names import alias_marker, assign_markers

__all__ = ["import_cvat_video"]

DEFAULT_FPS = 24.0
_IMAGE_NAMES = ("frame_{:06d}.png", "frame_{:06d}.jpg", "frame_{:06d}.jpeg")


def _int(el, key: str, source: str, what: str) -> int:
    v = el.get(key)
    if v is None:
        raise InputError(f"{what}: missing attribute {key!r}", source=source, field=key)
    try:
        n = int(v)
    except ValueError:
        raise InputError(f"{what}: {key}={v[:20]!r} is not a whole number", source=source, field=key) from None
    if not 0 <= n < 10 ** 7:
        raise InputError(f"{what}: {key}={n} is out of range", source=source, field=key)
    return n


def _point(el, source: str, frame: int, label: str) -> tuple[float, float]:
    text = el.get("points", "")
    if ";" in text.strip().rstrip(";"):
        raise InputError(f"expected one point x,y; found {text.count(';') + 1} ({text[:40]!r})", source=source,
                         frame=frame, field=label)
    try:
        x, y = (float(v) for v in text.strip().rstrip(";").split(","))
    except ValueError:
        raise InputError(f"expected points=\"x,y\", found {text[:40]!r}", source=source, frame=frame,
                         field=label) from None
    if not (np.isfinite(x) and np.isfinite(y)):
        raise InputError("the point must be finite", source=source, frame=frame, field=label)
    return x, y


@dataclass(frozen=True)
class _Frames:
    """The task's frames: CVAT numbers them from ``start_frame`` in steps of ``frame_filter``'s
    ``step=N``; ``count`` frames (``meta/task/size``; None where not stated)."""

    start: int
    step: int
    stop: int | None
    count: int | None
    source: str

    def holds(self, number: int) -> bool:
        i, off = divmod(number - self.start, self.step)
        return not (number < self.start or off or (self.stop is not None and number > self.stop)
                    or (self.count is not None and i >= self.count))

    def index(self, number: int) -> int:
        """The drawing's frame index of CVAT's frame ``number``."""
        i = (number - self.start) // self.step
        if not self.holds(number):
            stop = self.stop if self.stop is not None else (
                "?" if self.count is None else self.start + (self.count - 1) * self.step)
            raise InputError(f"frame {number} is not one of the task's frames ({self.start} to {stop}, every "
                             f"{self.step}{'' if self.count is None else f'; {self.count} frames'})",
                             source=self.source, field="frame")
        return i

    def number(self, index: int) -> int:
        return self.start + index * self.step


def _task_frames(task, source: str) -> _Frames:
    def meta(key: str) -> int | None:
        text = (task.findtext(key) or "").strip() if task is not None else ""
        if not text:
            return None
        if not text.isdigit() or int(text) >= 10 ** 7:
            raise InputError(f"meta {key} {text[:20]!r} is not a whole number of frames", source=source, field=key)
        return int(text)

    step = 1
    filt = (task.findtext("frame_filter") or "").strip() if task is not None else ""
    if filt:
        m = re.fullmatch(r"step\s*=\s*(\d+)", filt)
        if m is None or int(m.group(1)) < 1:
            raise InputError(f"frame_filter {filt[:30]!r}; expected step=N", source=source, field="frame_filter")
        step = int(m.group(1))
    count = meta("size")
    return _Frames(meta("start_frame") or 0, step, meta("stop_frame"), count if count else None, source)


def import_cvat_video(
    src: str | os.PathLike,
    *,
    fps: float | None = None,
    image_size: tuple[int, int] | None = None,
    occluded: str = "keep",
) -> ImportResult:
    """Read a CVAT for video 1.1 export (see the module docstring).

    Parameters
    ----------
    src : the ``annotations.xml`` file or its folder.
    fps : frame rate; default 24 (CVAT does not store one).
    image_size : (width, height); default ``meta/task/original_size``.
    occluded : ``"keep"`` (occluded points are visible, labelled behind something) or ``"drop"``.
    """
    path = source_file(src, "annotations.xml", "a CVAT for video")
    source = str(path)
    check_regular_file(path, what="CVAT XML file", max_bytes=INPUT_LIMITS.max_annotation_bytes)
    rate = check_fps(fps, DEFAULT_FPS, source=source)
    if occluded not in ("keep", "drop"):
        raise InputError(f"occluded must be 'keep' or 'drop', got {occluded!r}", source=source, field="occluded")
    try:
        root = ElementTree.parse(str(path)).getroot()
    except ElementTree.ParseError as exc:
        raise InputError(f"malformed XML: {exc}", source=source, line=getattr(exc, "position", (None,))[0]) from None
    except DefusedXmlException as exc:
        raise InputError(f"refused XML ({type(exc).__name__}: entities are not allowed)", source=source) from None
    if root.tag != "annotations":
        raise InputError(f"expected <annotations> as the root, found <{root.tag}>", source=source)
    version = (root.findtext("version") or "").strip()
    if version and version != "1.1":
        raise InputError(f"CVAT XML version {version}; this reads 1.1", source=source, field="version")
    task = root.find("meta/task")
    if task is None:
        task = root.find("meta/job")
    tracks = root.findall("track")
    # decided by what the file holds, not by meta/task/mode: CVAT sets mode "annotation" on every task
    # made from images (drawn frames uploaded as PNGs), and its video export of such a task holds tracks
    if not tracks and root.find("image") is not None:
        raise InputError("this is a CVAT for images export (<image> elements, no <track>); use `celproxy import "
                         "coco` with a COCO keypoints export of the task", source=source, field="track")
    frames = _task_frames(task, source)

    # per (frame, keypoint name): (x, y) or None where outside / dropped
    seen: dict[tuple[int, str], tuple[float, float] | None] = {}
    names: list[str] = []
    occluded_n = outside_n = 0
    if not tracks:
        raise InputError("no <track> elements: a CVAT for video export holds its annotations as tracks",
                         source=source, field="track")
    people = [t for t in tracks if t.find("skeleton") is not None]
    if len(people) > 1:
        raise InputError(f"{len(people)} skeleton tracks; celproxy reads one character per drawing", source=source,
                         field="track")
    for t, track in enumerate(tracks):
        shapes = []
        for sk in track.findall("skeleton"):
            number = _int(sk, "frame", source, f"track {t} skeleton")
            whole_out = sk.get("outside") == "1"
            if whole_out and not frames.holds(number):  # a track's end marked past the task's last frame
                continue
            f = frames.index(number)
            for pt in sk.findall("points"):
                shapes.append((f, pt.get("label", ""), pt, whole_out))
        for pt in track.findall("points"):
            number = _int(pt, "frame", source, f"track {t} points")
            if pt.get("outside") == "1" and not frames.holds(number):
                continue
            shapes.append((frames.index(number), track.get("label", ""), pt, False))
        for f, label, pt, whole_out in shapes:
            if not label:
                raise InputError("a point without a label", source=source, frame=f, field="label")
            if label not in names:
                names.append(label)
            if (f, label) in seen:  # a second point for it: never one silently over the other
                raise InputError(f"two points labelled {label!r} in this frame (two characters drawn with points "
                                 "tracks, or a repeated element); celproxy reads one character per drawing",
                                 source=source, frame=f, field=label)
            if whole_out or pt.get("outside") == "1":
                outside_n += 1
                seen[(f, label)] = None
                continue
            if pt.get("occluded") == "1":
                occluded_n += 1
                if occluded == "drop":
                    seen[(f, label)] = None
                    continue
            seen[(f, label)] = _point(pt, source, f, label)
    if not seen:
        raise InputError("the tracks hold no points", source=source, field="track")
    n_frames = frames.count if frames.count is not None else max(f for f, _ in seen) + 1
    values = np.full((n_frames, len(names), 2), np.nan)
    col = {n: k for k, n in enumerate(names)}
    for (f, label), xy in seen.items():
        if xy is not None:
            values[f, col[label]] = xy
    images_dir = path.parent / "images"
    images: list[str | None] = [None] * n_frames
    if images_dir.is_dir():
        for f in range(n_frames):  # CVAT names them by the task's frame number (or, some, by position)
            for pattern in _IMAGE_NAMES:
                p = next((q for q in (images_dir / pattern.format(frames.number(f)), images_dir / pattern.format(f))
                          if q.is_file()), None)
                if p is not None:
                    images[f] = absolute(p)
                    break
    declared = None
    orig = task.find("original_size") if task is not None else None
    if orig is not None:
        try:
            declared = (int(orig.findtext("width") or ""), int(orig.findtext("height") or ""))
        except ValueError:
            raise InputError("original_size needs whole-number width and height", source=source,
                             field="original_size") from None
    elif image_size is None and not any(images):
        raise InputError("no meta/task/original_size; pass --image-size W H", source=source, field="original_size")
    size = resolve_image_size([(f, p, declared) for f, p in enumerate(images)] or [(0, None, declared)],
                              override=image_size, source=source)
    columns, unmapped, notes = assign_markers(names, alias_marker)
    empty = [f for f in range(n_frames) if np.isnan(values[f]).all()]
    if empty:
        notes.append(f"{frame_list(empty)}: no visible keypoints")
    if outside_n or occluded_n:
        notes.append(f"{outside_n} point(s) outside the frame (not visible); {occluded_n} occluded "
                     f"({'kept as visible' if occluded == 'keep' else 'dropped'})")
    return make_result(source=source, names=names, columns=columns, values=values, image_size=size, fps=rate,
                       images=images, unmapped=unmapped, notes=notes)
