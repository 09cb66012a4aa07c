"""Atomic writes: a file is either its old self or completely new, never half-written."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from itertools import chain
from pathlib import Path
from typing import Any

import numpy as np
import orjson

__all__ = ["atomic_write_text", "atomic_write_bytes", "atomic_write_json", "atomic_path", "dumps_json", "umask_mode"]


def umask_mode(mode: int) -> int:
    """``mode`` as the user's umask would leave it (temporary files start private)."""
    mask = os.umask(0)
    os.umask(mask)
    return mode & ~mask


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``.

    The temporary name is ``.NAME.XXXX.tmp`` + ``suffix``, so that a writer that chooses its encoding by
    the file's suffix (usd-core, OpenEXR) sees ``suffix``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + suffix, dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if tmp_path.exists():
            os.chmod(tmp_path, umask_mode(0o666))
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    try:
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
    except OSError as exc:
        if exc.filename is None:  # a full disk or a quota says nothing of the file: name it
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


#: JSON of one value on one line (the standard library's C encoder: it is used only without indent)
_ONE_LINE = json.JSONEncoder(allow_nan=False, separators=(",", ": ")).encode
_SCALARS = frozenset({int, float, str, bool, type(None)})
_ROWS = frozenset({list, tuple, type(None)})


def _one_line(v: list | tuple) -> bool:
    """A list of numbers (strings, nulls), or a list of such lists or nulls (a frame's points, a 3×3 K,
    a volume's radii over the frames). The types are gathered by C-level iteration (``set(map(type,
    ...))``): a 20,000-frame proxy has millions of numbers."""
    types = set(map(type, v))
    if types <= _SCALARS:
        return True
    return types <= _ROWS and set(map(type, chain.from_iterable(filter(None, v)))) <= _SCALARS


def _array_line(a: np.ndarray) -> str:
    """A numpy array of at most two axes on one line, by orjson (numbers formatted in its compiled code,
    ×10 faster than ``tolist`` and the standard library; why a second encoder). NaN and infinities
    are refused as by the standard library (orjson would write them as null)."""
    if a.dtype.kind == "f" and not np.isfinite(a).all():
        raise ValueError("Out of range float values are not JSON compliant")
    return orjson.dumps(np.ascontiguousarray(a), option=orjson.OPT_SERIALIZE_NUMPY).decode()


def _emit(v: Any, depth: int, out: list[str]) -> None:
    if isinstance(v, dict) and v:
        pad = "\n" + "  " * (depth + 1)
        out.append("{")
        for i, (k, x) in enumerate(v.items()):
            out.append(("," if i else "") + pad + _ONE_LINE(k if isinstance(k, str) else json.dumps(k)) + ": ")
            _emit(x, depth + 1, out)
        out.append("\n" + "  " * depth + "}")
    elif isinstance(v, np.ndarray) and v.ndim <= 2:
        out.append(_array_line(v))
    elif (isinstance(v, np.ndarray) and len(v)) or (isinstance(v, (list, tuple)) and v and not _one_line(v)):
        pad = "\n" + "  " * (depth + 1)
        out.append("[")
        for i, x in enumerate(v):
            out.append(("," if i else "") + pad)
            _emit(x, depth + 1, out)
        out.append("\n" + "  " * depth + "]")
    else:
        out.append(_ONE_LINE(v.tolist() if isinstance(v, np.ndarray) else v))


def dumps_json(obj: Any) -> str:
    """JSON as celproxy writes it: two-space indents, and a list of numbers, or of rows of numbers
    (one frame's points, a volume's radii), on one line. A numpy array is written as its nested lists
    (one line for up to two axes, else a line per entry of its first axis). NaN and infinities are
    refused (ValueError), as JSON has none. Written by hand on the standard library's one-line (C)
    encoder and orjson for arrays: ``json.dumps(indent=2)`` puts every number on its own line and runs
    in Python, ×5 slower and ×3 larger on a 20,000-frame proxy."""
    out: list[str] = []
    _emit(obj, 0, out)
    out.append("\n")
    return "".join(out)


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    atomic_write_text(path, dumps_json(obj))
