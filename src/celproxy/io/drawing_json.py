"""The ``celproxy.drawing`` file format (v1): see ``docs/formats.md``."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Any

import numpy as np

from ..config import TOL
from ..core.drawing import LIMB_NAMES, SUGGESTION_SOURCES, DrawnSequence, Suggestions
from ..core.markers import MARKER_PARENT, MARKERS
from ..errors import InputError
from .atomic import atomic_write_json, dumps_json
from .jsonfile import as_fps, as_image_size, as_point, check_header, load_json

__all__ = ["FORMAT", "read_drawing", "drawing_from_dict", "drawing_to_dict", "write_drawing", "drawing_files", "check_drawing_output",
           "allow_outside_images", "images_outside", "ALLOW_OUTSIDE_IMAGES"]

FORMAT = "celproxy.drawing"
VERSIONS = (1, 2)  # 2: frames[i].suggested (markers suggested by `celproxy propagate`, not yet confirmed)
#: "checksum": written by celproxy (:func:`write_drawing`), so that a drawing changed since (by hand, by
#: another program, in `celproxy annotate`) is not replaced by a command's output without --force
_TOP = {"format", "version", "image_size", "fps", "markers", "frames", "checksum"}
_FRAME = {"image", "points", "boxes", "segmentation"}
_FRAME_V2 = _FRAME | {"suggested"}


#: Whether drawings may name images outside their own folder tree (absolute paths, ``../``): off unless
#: the user says so (``celproxy --allow-outside-images``, or ``CELPROXY_ALLOW_OUTSIDE_IMAGES=1``), so a
#: drawing someone sent cannot make celproxy open ``/etc/passwd`` or a file beside the user's project.
ALLOW_OUTSIDE_IMAGES: ContextVar[bool] = ContextVar("celproxy_allow_outside_images",
                                                    default=os.environ.get("CELPROXY_ALLOW_OUTSIDE_IMAGES") == "1")


@contextmanager
def allow_outside_images(allow: bool = True) -> Iterator[None]:
    """Within the block, drawings may (or may not) name images outside their folder tree."""
    token = ALLOW_OUTSIDE_IMAGES.set(allow)
    try:
        yield
    finally:
        ALLOW_OUTSIDE_IMAGES.reset(token)


def images_outside(path: str | os.PathLike, seq: DrawnSequence) -> list[str]:
    """The image and segmentation files of ``seq`` that lie outside the folder of the drawing file ``path``."""
    base = Path(path).absolute().parent.resolve()
    out = []
    for p in (*seq.images, *seq.segmentations):
        if p is not None:
            r = Path(p).absolute().resolve()
            if base != r and base not in r.parents:
                out.append(str(p))
    return out


def read_drawing(path: str | os.PathLike) -> DrawnSequence:
    """Read and validate a drawing file. Image paths are resolved against the file's folder."""
    doc = load_json(path)
    return drawing_from_dict(doc, source=str(path), base=Path(path).parent)


def _image_path(val: str, base: Path | None, *, source: str, frame: int, field: str) -> str:
    """The file a drawing's relative image path names, refused when it leaves the drawing's folder tree."""
    outside = os.path.isabs(val) or os.path.normpath(val).split(os.sep)[0] == ".."
    if outside and not ALLOW_OUTSIDE_IMAGES.get():
        how = "an absolute path" if os.path.isabs(val) else "a path that leaves the drawing's folder"
        raise InputError(f"{val!r} is {how}; images must lie in the drawing's folder or below it (or pass "
                         "--allow-outside-images)", source=source, frame=frame, field=field)
    return str((base / val) if base is not None and not os.path.isabs(val) else Path(val))


def drawing_from_dict(doc: Any, *, source: str = "<drawing>", base: Path | None = None) -> DrawnSequence:
    check_header(doc, FORMAT, VERSIONS, source)
    frame_fields = _FRAME_V2 if doc.get("version") == 2 else _FRAME
    unknown = set(doc) - _TOP
    if unknown:
        raise InputError(f"unknown field(s) {', '.join(sorted(unknown))}; expected {', '.join(sorted(_TOP))}", source=source, field=sorted(unknown)[0])
    size = as_image_size(doc.get("image_size"), source=source)
    w, h = size
    fps = as_fps(doc.get("fps"), source=source)
    names = doc.get("markers")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise InputError("expected a non-empty list of marker names", source=source, field="markers")
    for n in names:
        if n not in MARKER_PARENT:
            raise InputError(f"unknown marker name {n!r}; expected one of: {', '.join(MARKERS)}", source=source, field="markers")
    if len(set(names)) != len(names):
        raise InputError("a marker is listed twice", source=source, field="markers")
    frames = doc.get("frames")
    if not isinstance(frames, list):
        raise InputError("expected a list of frames", source=source, field="frames")
    if not frames:
        raise InputError("the sequence is empty: 'frames' has no entries", source=source, field="frames")
    col = {n: i for i, n in enumerate(names)}
    F, M = len(frames), len(names)
    pts = np.full((F, M, 2), np.nan)
    sug = (np.full((F, M, 2), np.nan), np.zeros((F, M), np.int8), np.zeros((F, M)))
    images: list[str | None] = []
    segs: list[str | None] = []
    boxes: dict[str, np.ndarray] = {}
    margin = TOL.image_margin * max(w, h)
    for i, fr in enumerate(frames):
        if not isinstance(fr, dict):
            raise InputError("expected an object with 'points'", source=source, frame=i, field="frames")
        extra = set(fr) - frame_fields
        if extra:
            hint = " ('suggested' needs version 2)" if "suggested" in extra else ""
            raise InputError(f"unknown field(s) {', '.join(sorted(extra))}; expected {', '.join(sorted(frame_fields))}{hint}",
                             source=source, frame=i, field=sorted(extra)[0])
        for key, out in (("image", images), ("segmentation", segs)):
            val = fr.get(key)
            if val is None:
                out.append(None)
            elif isinstance(val, str) and val:
                out.append(_image_path(val, base, source=source, frame=i, field=key))
            else:
                raise InputError(f"expected a relative path string, found {val!r}", source=source, frame=i, field=key)
        points = fr.get("points", {})
        if not isinstance(points, dict):
            raise InputError("expected an object {marker: [x, y] or null}", source=source, frame=i, field="points")
        for name, p in points.items():
            if name not in col:
                hint = "not in the file's 'markers' list" if name in MARKER_PARENT else f"unknown marker; expected one of: {', '.join(names)}"
                raise InputError(f"marker {name!r}: {hint}", source=source, frame=i, field=f"points.{name}")
            if p is None:
                continue
            x, y = as_point(p, source=source, frame=i, field=f"points.{name}")
            if not (-margin <= x <= w + margin and -margin <= y <= h + margin):
                raise InputError(
                    f"point ({x:g}, {y:g}) lies far outside the {w}x{h} image (pixels, origin top-left)",
                    source=source, frame=i, field=f"points.{name}",
                )
            pts[i, col[name]] = (x, y)
        fb = fr.get("boxes", {}) or {}
        if not isinstance(fb, dict):
            raise InputError("expected an object {limb: [[x, y] × 4]}", source=source, frame=i, field="boxes")
        for limb, quad in fb.items():
            if limb not in LIMB_NAMES:
                raise InputError(f"unknown limb {limb!r}; expected one of: {', '.join(LIMB_NAMES)}", source=source, frame=i, field=f"boxes.{limb}")
            if quad is None:
                continue
            if not isinstance(quad, list) or len(quad) != 4:
                raise InputError("expected four corners [[x, y], [x, y], [x, y], [x, y]] (p1 p2 p3 p4)", source=source, frame=i, field=f"boxes.{limb}")
            arr = boxes.setdefault(limb, np.full((F, 4, 2), np.nan))
            for q, c in enumerate(quad):
                arr[i, q] = as_point(c, source=source, frame=i, field=f"boxes.{limb}[{q}]")
        _read_suggested(fr.get("suggested"), i, col, names, sug, margin, (w, h), source)
    suggested = Suggestions(*sug) if sug[1].any() else None
    return DrawnSequence(tuple(names), pts, (w, h), fps, tuple(images), boxes, tuple(segs), suggested)


def _read_suggested(val, i: int, col: dict, names, sug, margin: float, size, source: str) -> None:
    """frames[i].suggested into ``sug`` = (points (F, M, 2), source (F, M), confidence (F, M))."""
    if val is None:
        return
    if not isinstance(val, dict):
        raise InputError("expected an object {marker: {at, source, confidence}}", source=source, frame=i, field="suggested")
    w, h = size
    for name, s in val.items():
        field = f"suggested.{name}"
        if name not in col:
            raise InputError(f"marker {name!r} is not in the file's 'markers' list ({', '.join(names)})",
                             source=source, frame=i, field=field)
        if s is None:
            continue
        if not isinstance(s, dict) or set(s) - {"at", "source", "confidence"} or "at" not in s or "source" not in s:
            raise InputError('expected {"at": [x, y], "source": ..., "confidence": 0 to 1}', source=source, frame=i, field=field)
        x, y = as_point(s["at"], source=source, frame=i, field=f"{field}.at")
        if not (-margin <= x <= w + margin and -margin <= y <= h + margin):
            raise InputError(f"point ({x:g}, {y:g}) lies far outside the {w}x{h} image", source=source, frame=i, field=f"{field}.at")
        if s["source"] not in SUGGESTION_SOURCES[1:]:
            raise InputError(f"unknown source {s['source']!r}; expected one of {', '.join(SUGGESTION_SOURCES[1:])}",
                             source=source, frame=i, field=f"{field}.source")
        c = s.get("confidence", 0.0)
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not 0.0 <= c <= 1.0:
            raise InputError(f"expected a number from 0 to 1, found {c!r}", source=source, frame=i, field=f"{field}.confidence")
        k = col[name]
        sug[0][i, k] = (x, y)
        sug[1][i, k] = SUGGESTION_SOURCES.index(s["source"])
        sug[2][i, k] = float(c)


def _rel(path: str | None, base: Path) -> str | None:
    if path is None:
        return None
    try:
        return Path(os.path.relpath(path, base)).as_posix()
    except ValueError:  # another drive (Windows)
        return Path(path).as_posix()


def drawing_to_dict(seq: DrawnSequence, base: Path | None = None) -> dict:
    """The JSON document of a drawn sequence; paths relative to ``base`` (the file's folder)."""
    base = Path(".") if base is None else base
    frames = []
    for i in range(seq.n_frames):
        fr: dict[str, Any] = {}
        img = _rel(seq.images[i], base)
        if img is not None:
            fr["image"] = img
        seg = _rel(seq.segmentations[i], base)
        if seg is not None:
            fr["segmentation"] = seg
        fr["points"] = {
            m: (None if np.isnan(seq.points[i, k, 0]) else [round(float(v), 3) for v in seq.points[i, k]])
            for k, m in enumerate(seq.markers)
        }
        b = {limb: [[round(float(v), 3) for v in c] for c in arr[i]]
             for limb, arr in seq.boxes.items() if not np.isnan(arr[i]).any()}
        if b:
            fr["boxes"] = b
        sug = seq.suggested
        if sug is not None and sug.present[i].any():
            fr["suggested"] = {
                m: {"at": [round(float(v), 3) for v in sug.points[i, k]], "source": SUGGESTION_SOURCES[sug.source[i, k]],
                    "confidence": round(float(sug.confidence[i, k]), 3)}
                for k, m in enumerate(seq.markers) if sug.present[i, k]
            }
        frames.append(fr)
    return {
        "format": FORMAT,
        "version": 1 if seq.suggested is None else 2,
        "image_size": list(seq.image_size),
        "fps": seq.fps,
        "markers": list(seq.markers),
        "frames": frames,
    }


def drawing_files(path: str | os.PathLike, seq: DrawnSequence) -> list[Path]:
    """The drawing file and every image and segmentation file it lists: what a command reading it reads."""
    return [Path(path)] + [Path(p) for p in (*seq.images, *seq.segmentations) if p is not None]


def check_drawing_output(path: str | os.PathLike, *, inputs=(), force: bool = False) -> None:
    """Refuse to write a drawing over an input of the command, a folder, or a file that is not a
    celproxy drawing (unless ``force``): a drawing file is replaced only when celproxy wrote it. It may
    lie in an input's folder (beside its images)."""
    from .outdir import check_not_input

    path = Path(path)
    check_not_input(path, inputs, inside_ok=True)
    if path.is_dir():
        raise InputError("is a folder; the output is a drawing file (e.g. drawing.json)", source=str(path))
    if path.exists() and not force:
        try:
            with open(path, "rb") as fh:
                head = fh.read(4096)
        except OSError as exc:
            raise InputError(f"cannot be read to check what it is ({exc.strerror})", source=str(path)) from None
        if f'"format": "{FORMAT}"'.encode() not in head:
            raise InputError("exists and is not a celproxy drawing; choose another output file or pass --force to "
                             "overwrite it", source=str(path))
        why = _changed_since_written(path)
        if why:
            raise InputError(f"exists and {why}; choose another output file or pass --force to overwrite it",
                             source=str(path))


def _digest(doc: dict) -> str:
    """The checksum of a drawing document (its fields but "checksum", as JSON reads them back)."""
    body = {k: v for k, v in doc.items() if k != "checksum"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    return "sha256:" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def _changed_since_written(path: Path) -> str | None:
    """Why the drawing file at ``path`` is not celproxy's own output as written, or None when it is."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return "cannot be read as JSON"
    if not isinstance(doc, dict) or "checksum" not in doc:
        return "has no checksum: celproxy did not write it (or a celproxy before 2026-12)"
    try:
        same = doc["checksum"] == _digest(doc)
    except ValueError:  # NaN or infinity written by hand: celproxy writes none
        same = False
    if not same:
        return "was changed since celproxy wrote it (its checksum does not match)"
    return None


def write_drawing(seq: DrawnSequence, path: str | os.PathLike) -> None:
    """Write a drawing file atomically; image paths are made relative to its folder."""
    path = Path(path)
    doc = drawing_to_dict(seq, path.parent.absolute())
    doc["checksum"] = _digest(json.loads(dumps_json(doc)))
    atomic_write_json(path, doc)
