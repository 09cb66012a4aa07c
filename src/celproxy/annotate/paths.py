"""Paths a request may name: inside the served folder, nothing else."""

from __future__ import annotations

import os
from pathlib import Path, PurePosixPath

from ..errors import OutsideRoot

__all__ = ["OutsideRoot", "resolve_inside", "relative_to_root", "listed_outside"]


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


def listed_outside(root: Path, base: Path, doc: dict) -> dict[str, tuple[Path | None, str | None]]:
    """The image and segmentation files a drawing document lists outside ``root``, resolved once.

    ``base``: the drawing's folder (the paths are relative to it, or absolute). Returns
    ``{path as listed: (the file, None) or (None, why it is refused)}``: refused are a link, something
    that is not a regular file, and a file that does not exist. Files inside ``root`` are not listed
    (``/files/`` serves them).
    """
    out: dict[str, tuple[Path | None, str | None]] = {}
    for fr in doc.get("frames", []):
        for key in ("image", "segmentation"):
            listed = fr.get(key) if isinstance(fr, dict) else None
            if not isinstance(listed, str) or not listed or listed in out:
                continue
            p = Path(listed) if os.path.isabs(listed) else Path(base) / listed
            if relative_to_root(root, p) is not None:
                continue
            if p.is_symlink():
                out[listed] = (None, "it is a link")
            elif not p.exists():
                out[listed] = (None, "no such file")
            elif not p.is_file():
                out[listed] = (None, "not a regular file")
            else:
                out[listed] = (p.resolve(), None)
    return out
