"""Shared reading of versioned celproxy JSON files: clear errors for every way they go wrong."""

from __future__ import annotations

import json
import math
import os
import re
import stat
from pathlib import Path
from typing import Any

import numpy as np

from ..config import INPUT_LIMITS, JSON_LIMITS
from ..errors import InputError

__all__ = ["load_json", "parse_json", "check_header", "as_number", "as_point", "check_regular_file", "as_image_size", "as_fps"]

_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')


def _depth(data: bytes) -> int:
    """The deepest nesting of ``[`` and ``{`` in JSON text (strings skipped), without recursion."""
    bare = np.frombuffer(_STRING.sub(b'""', data), dtype=np.uint8)
    step = np.isin(bare, (ord("["), ord("{"))).astype(np.int64) - np.isin(bare, (ord("]"), ord("}")))
    return int(np.cumsum(step).max(initial=0))


class _HugeInt(Exception):
    def __init__(self, text: str) -> None:
        self.text = text


def _int(text: str) -> int:
    if len(text.lstrip("-")) > JSON_LIMITS.max_int_digits:
        raise _HugeInt(text)
    return int(text)


def parse_json(data: bytes | str, *, source: str | None = None) -> Any:
    """Parse JSON text with every number bounded and no recursion limit reachable.

    Nesting deeper than :attr:`~celproxy.config.JsonLimits.max_depth` (no celproxy format needs more)
    and whole numbers with more digits than ``max_int_digits`` are refused with an :class:`InputError`
    naming ``source`` and the line. Floats that overflow read as infinity and ``NaN``/``Infinity`` tokens
    (which some tools write) as themselves: each reader refuses them where they stand, naming the frame
    and the field (:func:`as_number`).
    """
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    depth = _depth(raw)
    if depth > JSON_LIMITS.max_depth:
        raise InputError(f"JSON nested {depth} levels deep; celproxy files nest at most {JSON_LIMITS.max_depth}",
                         source=source)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("not UTF-8 text; expected a JSON file", source=source) from None
    try:
        return json.loads(text, parse_int=_int)
    except _HugeInt as exc:
        line = text.count("\n", 0, max(text.find(exc.text), 0)) + 1
        raise InputError(f"a whole number with {len(exc.text.lstrip('-'))} digits; numbers in celproxy files have "
                         f"at most {JSON_LIMITS.max_int_digits}", source=source, line=line) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"malformed JSON: {exc.msg} (column {exc.colno})", source=source, line=exc.lineno) from None


def check_regular_file(path: str | os.PathLike, *, what: str = "file", max_bytes: int | None = None) -> Path:
    """``path`` as a Path when it is a regular file (no FIFO, device or folder: those are never opened)
    of at most ``max_bytes``; else an :class:`InputError`."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise InputError("file does not exist", source=str(path)) from None
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror})", source=str(path)) from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"is a folder; expected a {what}", source=str(path))
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"is not a regular file (a pipe, socket or device); expected a {what}", source=str(path))
    if max_bytes is not None and st.st_size > max_bytes:
        raise InputError(f"is {st.st_size} bytes; a {what} is read only up to {max_bytes} bytes", source=str(path))
    return p


def load_json(path: str | os.PathLike) -> Any:
    """Parse a JSON file (:func:`parse_json`); a missing file or a syntax error is an :class:`InputError`."""
    p = check_regular_file(path, what="JSON file", max_bytes=JSON_LIMITS.max_bytes)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror})", source=str(path)) from None
    return parse_json(data, source=str(path))


def check_header(doc: Any, fmt: str, versions: tuple[int, ...], source: str) -> int:
    """Check the ``"format"`` and ``"version"`` fields; return the version."""
    if not isinstance(doc, dict):
        raise InputError(f"expected a JSON object with \"format\": \"{fmt}\"", source=source)
    got = doc.get("format")
    if got != fmt:
        raise InputError(f"expected \"format\": \"{fmt}\", found {got!r}", source=source, field="format")
    ver = doc.get("version")
    if isinstance(ver, bool) or not isinstance(ver, int) or ver not in versions:
        raise InputError(
            f"unsupported version {ver!r}; this celproxy reads {fmt} version "
            + ", ".join(map(str, versions)),
            source=source, field="version",
        )
    return ver


def as_number(v: Any, *, source: str, field: str, frame: int | None = None, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"expected a number, found {json.dumps(v)[:40]}", source=source, frame=frame, field=field)
    f = float(v)
    if not math.isfinite(f):
        raise InputError(f"expected a finite number, found {v}", source=source, frame=frame, field=field)
    if positive and f <= 0:
        raise InputError(f"expected a positive number, found {v}", source=source, frame=frame, field=field)
    return f


def as_point(v: Any, *, source: str, field: str, frame: int | None = None) -> tuple[float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise InputError(f"expected [x, y], found {json.dumps(v)[:40]}", source=source, frame=frame, field=field)
    return (as_number(v[0], source=source, field=field, frame=frame),
            as_number(v[1], source=source, field=field, frame=frame))


def as_image_size(v: Any, *, source: str, field: str = "image_size") -> tuple[int, int]:
    """``[width, height]``: whole pixels from 1 to :attr:`~celproxy.config.InputLimits.max_image_side`."""
    hi = INPUT_LIMITS.max_image_side
    if not (isinstance(v, list) and len(v) == 2
            and all(isinstance(x, int) and not isinstance(x, bool) and 0 < x <= hi for x in v)):
        shown = json.dumps(v)[:60] if not isinstance(v, (int, float)) or abs(v) < 1e15 else "a huge number"
        raise InputError(f"expected [width, height] in whole pixels from 1 to {hi}, found {shown}", source=source,
                         field=field)
    return int(v[0]), int(v[1])


def as_fps(v: Any, *, source: str, field: str = "fps") -> float:
    """A frame rate from :attr:`~celproxy.config.InputLimits.min_fps` to ``max_fps`` frames per second."""
    f = as_number(v, source=source, field=field, positive=True)
    if not INPUT_LIMITS.min_fps <= f <= INPUT_LIMITS.max_fps:
        raise InputError(f"expected a frame rate from {INPUT_LIMITS.min_fps:.4g} to {INPUT_LIMITS.max_fps:g} frames "
                         f"per second, found {f:.6g}", source=source, field=field)
    return f
