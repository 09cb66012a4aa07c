"""``celproxy find-prior``: the clips of a motion-capture library that best match a drawing."""

from __future__ import annotations

from pathlib import Path

from ..config import COMMAND_DEFAULTS
from ..core.drawing import DrawnSequence
from ..errors import InputError
from ..io.drawing_json import read_drawing
from ..io.library import Library, load_library
from ..prior.search import SearchResult, search_library

__all__ = ["run_find_prior", "choose_prior"]


def run_find_prior(drawing_path: Path, library: Path, *, top: int = COMMAND_DEFAULTS.top, rebuild: bool = False,
                   drawing: DrawnSequence | None = None) -> tuple[Library, SearchResult]:
    """``celproxy find-prior``: (the library, the ranked :class:`~celproxy.prior.search.SearchResult`).

    ``drawing``: the drawing already read from ``drawing_path`` (not read again)."""
    if top < 1:
        raise InputError(f"--top must be at least 1, got {top}", field="top")
    if drawing is None:
        drawing = read_drawing(drawing_path).with_suggestions()
    lib = load_library(library, rebuild=rebuild)
    return lib, search_library(drawing, lib.clips, top=top)


def choose_prior(drawing_path: Path, library: Path, *, drawing: DrawnSequence | None = None) -> tuple[Path, str, dict]:
    """The best clip of a library for a drawing: (its path, a --prior-range around the match, the match)."""
    lib, res = run_find_prior(drawing_path, library, top=1, drawing=drawing)
    m = res.best
    clip = lib.clip(m.clip)
    pad = max((m.end_frame - m.start_frame) // 4, 1)
    last = clip.first_frame + clip.n_frames
    prior_range = f"{max(m.start_frame - pad, clip.first_frame)}:{min(m.end_frame + 1 + pad, last)}"
    return Path(m.path), prior_range, {"library": str(lib.root), **m.to_dict()}

