"""The drawing being annotated: a ``celproxy.drawing`` v1 document, edited frame by frame.

The document is kept as the JSON object it is on disk, so that an annotator's distinction survives:
a marker that is ``null`` was marked *not visible*; a marker that is absent is *not annotated yet*
(both read as "not visible" by celproxy). Every change is validated with
:func:`~celproxy.io.drawing_json.drawing_from_dict` before it is written, atomically, so a bad edit is
refused with the file, frame and field named and never reaches the file.
"""

from __future__ import annotations

import copy
import hashlib
import math
import os
import threading
from pathlib import Path
from typing import Any

import numpy as np

from ..core.markers import MARKERS
from ..errors import InputError
from ..io.atomic import atomic_write_json
from ..io.drawing_json import FORMAT, drawing_from_dict, drawing_to_dict
from ..io.jsonfile import load_json

__all__ = ["IMAGE_SUFFIXES", "DrawingStore", "DiskConflict", "frame_images", "new_document", "interpolate_gaps", "parse_markers",
           "VIEW_FORMAT", "view_sidecar", "check_view"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
#: the fields of a frame the page may change (``image`` and ``segmentation`` stay as they are)
EDITABLE = ("points", "boxes")
DECIMALS = 3
VIEW_FORMAT = "celproxy.view"


def frame_images(folder: Path) -> list[Path]:
    """The frame images of a folder (PNG/JPG), in name order."""
    return sorted(p for p in Path(folder).iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
                  and not p.name.startswith("."))


def parse_markers(text: str | None) -> list[str]:
    """``--markers a,b,c``: canonical marker names (all 21 when not given)."""
    if not text:
        return list(MARKERS)
    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in MARKERS]
    if bad or not names:
        raise InputError(f"unknown marker(s) {', '.join(bad) or '(none)'}; expected a comma list of: {', '.join(MARKERS)}",
                         field="markers")
    if len(set(names)) != len(names):
        raise InputError("a marker is listed twice", field="markers")
    return [m for m in MARKERS if m in names]  # canonical order


def new_document(folder: Path, *, fps: float = 24.0, markers: list[str] | None = None) -> dict:
    """A drawing document for a folder of frame images, no marker annotated yet.

    Raises InputError when the folder has no images or they differ in size.
    """
    from ..io.images import image_size

    images = frame_images(folder)
    if not images:
        raise InputError(f"no frame images ({', '.join(IMAGE_SUFFIXES)}) in the folder", source=str(folder))
    size = None
    for i, p in enumerate(images):
        this = image_size(p, frame=i)
        if size is None:
            size = this
        elif this != size:
            raise InputError(f"image is {this[0]}x{this[1]}, the first frame is {size[0]}x{size[1]}; "
                             "expected one size for the whole sequence", source=str(p), frame=i, field="image")
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise InputError(f"expected a frame rate > 0, got {fps!r}", field="fps")
    return {
        "format": FORMAT, "version": 1,
        "image_size": [int(size[0]), int(size[1])],
        "fps": float(fps),
        "markers": list(markers or MARKERS),
        "frames": [{"image": p.name, "points": {}} for p in images],
    }


def _round_xy(v: Any) -> Any:
    """A point [x, y] rounded as celproxy writes it; anything else unchanged (the validator judges it)."""
    if isinstance(v, list) and len(v) == 2 and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v):
        return [round(float(c), DECIMALS) for c in v]
    return v


def _clean_frame(frame: Any) -> Any:
    if not isinstance(frame, dict):
        return frame
    out = dict(frame)
    if isinstance(out.get("points"), dict):
        out["points"] = {k: _round_xy(v) for k, v in out["points"].items()}
    if isinstance(out.get("boxes"), dict):
        out["boxes"] = {k: ([_round_xy(c) for c in q] if isinstance(q, list) else q) for k, q in out["boxes"].items()}
        if not out["boxes"]:
            del out["boxes"]
    return out


def interpolate_gaps(frames: list[dict], markers: list[str], start: int, end: int) -> list[int]:
    """Fill, in place, the markers not annotated yet between two frames where they are set.

    For each marker, every run of frames in ``start..end`` where it is *absent* (not annotated),
    bounded on both sides (within the range) by frames where it is set to a point, gets the points
    on the straight line between those two, by frame number. A ``null`` (marked not visible) is
    kept and bounds no run. Returns the indices of the frames that changed.
    """
    changed: set[int] = set()
    for m in markers:
        last = None  # (frame, [x, y]) of the last frame in the range where m is set
        for i in range(start, end + 1):
            pts = frames[i].get("points") or {}
            if m not in pts:
                continue
            p = pts[m]
            if p is None:
                last = None
                continue
            if last is not None and i - last[0] > 1:
                (a, pa) = last
                for j in range(a + 1, i):
                    s = (j - a) / (i - a)
                    frames[j].setdefault("points", {})[m] = [round(pa[0] + s * (p[0] - pa[0]), DECIMALS),
                                                             round(pa[1] + s * (p[1] - pa[1]), DECIMALS)]
                    changed.add(j)
            last = (i, p)
    return sorted(changed)


def check_view(doc: Any, *, source: str) -> dict:
    """A view sidecar object ``{azimuth, elevation}`` (degrees, relative to the character), validated."""
    if not isinstance(doc, dict):
        raise InputError("expected an object {azimuth, elevation}", source=source)
    out = {"format": VIEW_FORMAT, "version": 1}
    for key, lo, hi in (("azimuth", -360.0, 360.0), ("elevation", -90.0, 90.0)):
        v = doc.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
            raise InputError(f"expected degrees in [{lo:g}, {hi:g}], found {v!r}", source=source, field=key)
        out[key] = round(float(v), 3)
    src = doc.get("source", "manual")
    if src not in ("manual", "searched"):
        raise InputError(f"expected 'manual' or 'searched', found {src!r}", source=source, field="source")
    out["source"] = src
    return out


def view_sidecar(drawing_path: Path) -> Path:
    """Where the artist's view of a drawing is kept: ``<stem>.view.json`` beside it."""
    return drawing_path.with_name(drawing_path.stem + ".view.json")


class DiskConflict(Exception):
    """The drawing's file is not what the page last loaded or saved: another program changed, corrupted or
    deleted it. The page offers to reload it or to overwrite it (``reason`` says which of these happened)."""

    def __init__(self, source: str, reason: str) -> None:
        self.source = source
        self.reason = reason
        super().__init__(f"{source}: {reason} since this page loaded it; reload it from disk (your unsaved edits "
                         "are lost) or overwrite it with this page's drawing")


def _stamp(path: Path) -> tuple[int, int, str] | None:
    """(mtime in ns, size in bytes, SHA-256) of the file at ``path``; None when there is no file."""
    try:
        st = os.stat(path)
        with open(path, "rb") as fh:
            digest = hashlib.sha256(fh.read()).hexdigest()
    except FileNotFoundError:
        return None
    return st.st_mtime_ns, st.st_size, digest


class DrawingStore:
    """The document, its file and the lock that orders edits. Thread-safe.

    Every save first checks that the file is still the one last loaded or saved (its modification
    time, size and SHA-256): a file another program changed, corrupted or deleted is not overwritten
    unless the page asks for it (:class:`DiskConflict`).
    """

    def __init__(self, path: Path, doc: dict, *, exists: bool) -> None:
        self.path = Path(path)
        self._doc = doc
        self.exists = exists
        self._lock = threading.Lock()
        self.validate(doc)
        self._disk = _stamp(self.path) if exists else None

    @classmethod
    def open(cls, path: Path, *, fps: float = 24.0, markers: list[str] | None = None) -> DrawingStore:
        """The drawing at ``path``, or a new one over the images of its folder (written on the first save)."""
        path = Path(path)
        if path.exists():
            return cls(path, load_json(path), exists=True)
        return cls(path, new_document(path.parent, fps=fps, markers=markers), exists=False)

    @property
    def source(self) -> str:
        return str(self.path)

    def validate(self, doc: dict):
        """The DrawnSequence of ``doc``; InputError (file, frame, field) when it is not a valid drawing."""
        return drawing_from_dict(doc, source=self.source, base=self.path.parent)

    def document(self) -> dict:
        with self._lock:
            return copy.deepcopy(self._doc)

    def _check_disk(self) -> None:
        """Raise :class:`DiskConflict` when the file is not the one this store last read or wrote."""
        now = _stamp(self.path)
        if now == self._disk:
            return
        if now is None:
            raise DiskConflict(self.source, "the file was deleted")
        if self._disk is None:
            raise DiskConflict(self.source, "another program created the file")
        if now[2] == self._disk[2]:  # touched, same bytes
            self._disk = now
            return
        try:
            self.validate(load_json(self.path))
        except InputError as exc:
            raise DiskConflict(self.source, f"the file was changed on disk and is no longer a valid drawing "
                                            f"({exc.message})") from None
        raise DiskConflict(self.source, "another program changed the file")

    def _commit(self, doc: dict, overwrite: bool = False) -> None:
        self.validate(doc)
        if not overwrite:
            self._check_disk()
        atomic_write_json(self.path, doc)
        self._doc = doc
        self.exists = True
        self._disk = _stamp(self.path)

    def save(self, overwrite: bool = False) -> None:
        """Write the document as it is (used before a solve of a drawing never saved)."""
        with self._lock:
            self._commit(copy.deepcopy(self._doc), overwrite)

    def reload(self) -> dict:
        """Read the file again (another program changed it); returns the new document.

        Raises
        ------
        InputError
            The file is missing or not a valid drawing (the page keeps its own document then).
        """
        with self._lock:
            doc = load_json(self.path)
            self.validate(doc)
            self._doc, self.exists, self._disk = doc, True, _stamp(self.path)
            return copy.deepcopy(doc)

    def put_frames(self, edits: dict[int, Any], overwrite: bool = False) -> dict:
        """Replace the editable fields of frames ``{index: {points, boxes}}``; validate; write. Returns them.

        ``overwrite``: write even when the file changed on disk since it was loaded (else :class:`DiskConflict`).
        """
        with self._lock:
            doc = copy.deepcopy(self._doc)
            n = len(doc["frames"])
            for i, frame in edits.items():
                if not 0 <= i < n:
                    raise InputError(f"no frame {i}; the sequence has {n} frames (0..{n - 1})", source=self.source,
                                     frame=i, field="frames")
                if not isinstance(frame, dict):
                    raise InputError("expected an object {points, boxes}", source=self.source, frame=i, field="frames")
                extra = set(frame) - set(EDITABLE)
                if extra:
                    raise InputError(f"field(s) {', '.join(sorted(extra))} cannot be edited here; expected "
                                     f"{', '.join(EDITABLE)}", source=self.source, frame=i, field=sorted(extra)[0])
                new = {k: v for k, v in doc["frames"][i].items() if k not in EDITABLE}
                new.update({k: frame[k] for k in EDITABLE if k in frame})
                new.setdefault("points", {})
                doc["frames"][i] = _clean_frame(new)
            self._commit(doc, overwrite)
            return {i: copy.deepcopy(doc["frames"][i]) for i in edits}

    def interpolate(self, start: int, end: int) -> dict:
        """:func:`interpolate_gaps` over frames ``start..end``, written. Returns the changed frames."""
        with self._lock:
            doc = copy.deepcopy(self._doc)
            n = len(doc["frames"])
            if not (isinstance(start, int) and isinstance(end, int) and 0 <= start < end < n):
                raise InputError(f"expected two frames 0 <= start < end <= {n - 1}, got {start!r}..{end!r}",
                                 source=self.source, field="frames")
            changed = interpolate_gaps(doc["frames"], doc["markers"], start, end)
            if changed:
                self._commit(doc)
            return {i: copy.deepcopy(doc["frames"][i]) for i in changed}

    def propagate(self, clip, keyframes: list[int] | None = None) -> dict:
        """Suggest the markers the drawing lacks from its keyframes (``celproxy propagate``, with the
        server's prior ``clip``; interpolation only without one) and write them as ``suggested``
        (version 2). Returns the document. Raises InputError as the command does."""
        from ..commands.propagate import keyframes_of, propagate_sequence

        with self._lock:
            doc = copy.deepcopy(self._doc)
            seq = self.validate(doc).confirmed_only()
            given = None if keyframes is None else np.array(sorted({int(k) for k in keyframes}), int)
            if given is not None and ((given < 0) | (given >= seq.n_frames)).any():
                raise InputError(f"keyframes must be frames 0..{seq.n_frames - 1}", source=self.source, field="keyframes")
            keys = keyframes_of(seq, given, self.source)
            out, _ = propagate_sequence(seq, keys, clip=clip, method="prior+tracking" if clip is not None else "interpolation",
                                        source=self.source)
            new = drawing_to_dict(out, self.path.parent.absolute())
            doc["version"] = new["version"]
            for fr, nf in zip(doc["frames"], new["frames"]):
                fr.pop("suggested", None)
                if "suggested" in nf:
                    fr["suggested"] = nf["suggested"]
            self._commit(doc)
            return copy.deepcopy(doc)

    def accept(self, frames: list[int] | None = None, min_confidence: float | None = None) -> dict:
        """Confirm suggestions: every one of ``frames``, or every one at least ``min_confidence`` sure.
        Confirmed markers move into ``points`` (a marker the frame already has, or has marked not
        visible, keeps that). Returns
        the changed frames."""
        with self._lock:
            doc = copy.deepcopy(self._doc)
            n = len(doc["frames"])
            if frames is not None:
                bad = [i for i in frames if not (isinstance(i, int) and 0 <= i < n)]
                if bad:
                    raise InputError(f"no frame {bad[0]!r}; the sequence has {n} frames", source=self.source, field="frames")
            if min_confidence is not None and not (isinstance(min_confidence, (int, float)) and 0 <= min_confidence <= 1):
                raise InputError("expected a number from 0 to 1", source=self.source, field="min_confidence")
            changed = []
            for i in (range(n) if frames is None else frames):
                fr = doc["frames"][i]
                sug = fr.get("suggested") or {}
                take = {m: s for m, s in sug.items()
                        if s is not None and (min_confidence is None or s.get("confidence", 0.0) >= min_confidence)}
                if not take:
                    continue
                pts = fr.setdefault("points", {})
                for m, s in take.items():
                    if m not in pts:  # annotated (or marked not visible, null) already: the user's word stays
                        pts[m] = [round(float(v), DECIMALS) for v in s["at"]]
                    del sug[m]
                if not sug:
                    fr.pop("suggested", None)
                changed.append(i)
            if changed:
                self._commit(doc)
            return {i: copy.deepcopy(doc["frames"][i]) for i in changed}
