"""Shared reading of versioned celproxy JSON files: clear errors for every way they go wrong."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from ..errors import InputError

__all__ = ["load_json", "check_header", "as_number", "as_point"]


def load_json(path: str | os.PathLike) -> Any:
    """Parse a JSON file; a missing file or a syntax error is an :class:`InputError` with the line."""
    p = Path(path)
    if not p.exists():
        raise InputError("file does not exist", source=str(path))
    if p.is_dir():
        raise InputError("is a folder; expected a JSON file", source=str(path))
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError("not UTF-8 text; expected a JSON file", source=str(path)) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"malformed JSON: {exc.msg} (column {exc.colno})", source=str(path), line=exc.lineno) from None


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
