"""Paths a request may name: inside the served folder, nothing else."""

from __future__ import annotations

import os
from pathlib import Path, PurePosixPath

from ..errors import OutsideRoot

__all__ = ["OutsideRoot", "resolve_inside", "relative_to_root"]


def resolve_inside(root: Path, rel: str) -> Path:
    """The file ``rel`` (a URL path, already percent-decoded once) inside ``root``.

    Refused (:class:`OutsideRoot`): an empty path, an absolute path, a drive or a backslash, a NUL,
    any ``..`` segment, a segment still percent-encoded (``%2e%2e``: a double-encoded escape) and
    anything that resolves (following links) outside ``root``.
    """
    if not rel or not PurePosixPath(rel).parts or "\x00" in rel or "\\" in rel or rel.startswith("/") or ":" in PurePosixPath(rel).parts[0]:
        raise OutsideRoot(rel)
    parts = PurePosixPath(rel).parts
    if any(p in ("..", ".") or "%" in p for p in parts):
        raise OutsideRoot(rel)
    base = Path(root).resolve()
    target = (base / Path(*parts)).resolve()
    if target != base and base not in target.parents:
        raise OutsideRoot(rel)
    return target


def relative_to_root(root: Path, path: Path) -> str | None:
    """``path`` as a URL path relative to ``root``, or None when it lies outside."""
    base = Path(root).resolve()
    p = Path(path).resolve()
    if p != base and base not in p.parents:
        return None
    return Path(os.path.relpath(p, base)).as_posix()
