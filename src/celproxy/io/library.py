"""A folder of motion-capture clips as a searchable library, with its index (issue 9).

``load_library(folder)`` walks the folder for ``*.bvh`` files (any case, any depth; hidden folders
skipped), reads each with :func:`~celproxy.io.mocap.read_clip` (any rig the marker profiles know) and
keeps what the search needs (:class:`~celproxy.prior.search.LibraryClip`): the canonical markers
resampled to :data:`INDEX_RATE` as float32, their names, the file's rate and first frame, and the
character's heading per sample. (Not 2D pose features: those depend on the drawing's markers, rate
and views, and the search gets all of them from the 3D markers with one matrix product.)

The index: one ``.npz`` per clip in a cache folder, named by a hash of the clip's path relative to the
library and holding that path, the file's size and modification time (ns) and :data:`INDEX_VERSION`.
An entry whose file still has that size and time is used as it is (the BVH is not read again); a file
that changed or is new is read and its entry rewritten (atomically); entries of files that are gone are
removed. A file that cannot be used (bad BVH, unknown rig) gets an entry too, recording why, so it is
reported without being read again until it changes.

The cache folder holds the entries of one library: by default ``FOLDER/.celproxy-index/`` when that
can be written, else ``$XDG_CACHE_HOME/celproxy/index/<hash of the folder's path>/`` (``~/.cache`` when
XDG_CACHE_HOME is unset); or the folder given.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import INPUT_LIMITS
from ..core.view import facing_track
from ..errors import CelproxyError, InputError
from ..prior.search import LibraryClip
from ..prior.timewarp import resample
from .atomic import atomic_path
from .mocap import MocapClip, read_clip

__all__ = ["INDEX_VERSION", "INDEX_RATE", "INDEX_DIRNAME", "Library", "find_bvh", "default_cache_dir",
           "index_clip", "load_library"]

#: Bumped whenever what an index entry holds (or how it is computed) changes: older entries are rebuilt.
INDEX_VERSION: int = 1
#: Samples per second of the markers kept in the index (the search resamples them to the drawing's rate).
INDEX_RATE: float = 60.0
#: The cache folder's name beside the library.
INDEX_DIRNAME: str = ".celproxy-index"

_ENTRY = re.compile(r"^[0-9a-f]{20}\.npz$")


@dataclass(frozen=True, eq=False)
class Library:
    """A loaded library.

    root : the library folder. cache_dir : where its index lives (None: it could not be written).
    clips : the usable clips, sorted by name. notes : files left out and why, cache remarks.
    read : BVH files read this time (new or changed); reused : clips taken from the index as they were;
    removed : index entries dropped because their file is gone.
    """

    root: Path
    cache_dir: Path | None
    clips: tuple[LibraryClip, ...]
    notes: tuple[str, ...]
    read: int
    reused: int
    removed: int

    def clip(self, name: str) -> LibraryClip:
        for c in self.clips:
            if c.name == name:
                return c
        raise KeyError(name)


def find_bvh(folder: str | os.PathLike) -> list[Path]:
    """Every ``*.bvh`` under ``folder`` (case-insensitive, hidden folders skipped), sorted by relative path."""
    root = Path(folder)
    found = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for f in filenames:
            if f.lower().endswith(".bvh") and not f.startswith("."):
                found.append(Path(dirpath) / f)
    return sorted(found, key=lambda p: p.relative_to(root).as_posix())


def _user_cache_dir(root: Path) -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    digest = hashlib.sha1(str(root.resolve()).encode("utf-8")).hexdigest()[:16]
    return Path(base) / "celproxy" / "index" / digest


def _writable_dir(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def default_cache_dir(folder: str | os.PathLike) -> Path | None:
    """``FOLDER/.celproxy-index`` if it can be written, else the user cache folder (None if neither)."""
    root = Path(folder)
    for cand in (root / INDEX_DIRNAME, _user_cache_dir(root)):
        if _writable_dir(cand):
            return cand
    return None


def index_clip(clip: MocapClip, name: str, path: str | os.PathLike) -> LibraryClip:
    """What the search keeps of a read clip: markers at :data:`INDEX_RATE` (float32) and the heading."""
    markers = clip.markers()
    fps = float(clip.motion.fps)
    pts, _ = resample(markers, fps, INDEX_RATE)
    names = tuple(clip.profile.markers)
    return LibraryClip(name=name, path=str(path), markers=pts.astype(np.float32), names=names,
                       rate=INDEX_RATE, fps=fps, first_frame=int(clip.first_frame), n_frames=int(markers.shape[0]),
                       facing=facing_track(pts, names).astype(np.float32))


def _entry_path(cache: Path, rel: str) -> Path:
    return cache / (hashlib.sha1(rel.encode("utf-8")).hexdigest()[:20] + ".npz")


def _stamp(rel: str, st: os.stat_result) -> dict:
    return {"version": INDEX_VERSION, "rate": INDEX_RATE, "relpath": rel, "size": int(st.st_size),
            "mtime_ns": int(st.st_mtime_ns)}


def _read_entry(entry: Path, stamp: dict, path: Path) -> LibraryClip | str | None:
    """The cached clip (or the recorded reason the file is unusable); None when missing or stale."""
    try:
        with np.load(entry, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if any(meta.get(k) != v for k, v in stamp.items()):
                return None
            if "error" in meta:
                return str(meta["error"])
            return LibraryClip(name=stamp["relpath"], path=str(path), markers=np.array(z["markers"], dtype=np.float32),
                               names=tuple(meta["names"]), rate=float(meta["rate"]), fps=float(meta["fps"]),
                               first_frame=int(meta["first_frame"]), n_frames=int(meta["n_frames"]),
                               facing=np.array(z["facing"], dtype=np.float32))
    except (OSError, ValueError, KeyError, TypeError, json.JSONDecodeError):
        return None


def _write_entry(entry: Path, stamp: dict, clip: LibraryClip | None, error: str | None) -> None:
    meta = dict(stamp)
    arrays: dict[str, np.ndarray] = {}
    if clip is None:
        meta["error"] = error
    else:
        meta.update(names=list(clip.names), fps=clip.fps, first_frame=clip.first_frame, n_frames=clip.n_frames)
        arrays = {"markers": clip.markers, "facing": clip.facing}
    with atomic_path(entry) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)


def _reason(exc: BaseException) -> str:
    """Why a file is unusable, without its path (the note names the file)."""
    if isinstance(exc, InputError):
        return str(InputError(exc.message, line=exc.line, frame=exc.frame, field=exc.field))
    if isinstance(exc, OSError):
        return f"cannot be read ({exc.strerror or exc})"
    return str(exc)


def load_library(
    folder: str | os.PathLike,
    *,
    cache_dir: str | os.PathLike | None = None,
    rebuild: bool = False,
    progress: Callable[[str], None] | None = None,
) -> Library:
    """Load a library folder, from its index where the index is current (see the module docstring).

    Parameters
    ----------
    folder : the library: BVH files at any depth.
    cache_dir : the index folder (holding this library's entries only); default :func:`default_cache_dir`.
    rebuild : read every file again (and rewrite the index).
    progress : called with each file's relative path before it is read.

    Raises
    ------
    InputError
        The folder does not exist, holds no BVH file, or none of its BVH files can be used.
    """
    root = Path(folder)
    if not root.is_dir():
        raise InputError("not a folder (expected a folder of BVH files)" if root.exists() else "folder does not exist",
                         source=str(folder))
    files = find_bvh(root)
    if not files:
        raise InputError("no BVH files (*.bvh) found in this folder or below it", source=str(folder))
    notes: list[str] = []
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir(root)
    if cache is not None and not _writable_dir(cache):
        notes.append(f"index folder {cache} cannot be written: the library is read without an index")
        cache = None
    clips: list[LibraryClip] = []
    read = reused = 0
    wanted: set[str] = set()
    for path in files:
        rel = path.relative_to(root).as_posix()
        try:
            st = path.stat()
        except OSError as exc:
            notes.append(f"{rel}: cannot be read ({exc.strerror or exc}); skipped")
            continue
        if not stat.S_ISREG(st.st_mode):  # a FIFO or a device would block or never end: never opened
            notes.append(f"{rel}: not a regular file (a pipe, socket or device); skipped")
            continue
        if st.st_size > INPUT_LIMITS.max_bvh_bytes:
            notes.append(f"{rel}: {st.st_size} bytes, over the {INPUT_LIMITS.max_bvh_bytes} a BVH file may have; skipped")
            continue
        stamp = _stamp(rel, st)
        entry = _entry_path(cache, rel) if cache is not None else None
        if entry is not None:
            wanted.add(entry.name)
        cached = None if (rebuild or entry is None) else _read_entry(entry, stamp, path)
        if cached is not None:
            reused += 1
            if isinstance(cached, str):
                notes.append(f"{rel}: {cached}; skipped")
            else:
                clips.append(cached)
            continue
        if progress is not None:
            progress(rel)
        read += 1
        clip: LibraryClip | None = None
        error: str | None = None
        try:
            clip = index_clip(read_clip(path), rel, path)
        except (CelproxyError, OSError, UnicodeDecodeError) as exc:
            error = _reason(exc)
            notes.append(f"{rel}: {error}; skipped")
        else:
            clips.append(clip)
        if entry is not None:
            try:
                _write_entry(entry, stamp, clip, error)
            except OSError as exc:
                notes.append(f"index entry for {rel} could not be written ({exc.strerror or exc})")
    removed = 0
    if cache is not None:
        for f in cache.iterdir():
            if _ENTRY.match(f.name) and f.name not in wanted:
                try:
                    f.unlink()
                    removed += 1
                except OSError:
                    pass
    if not clips:
        raise InputError(f"none of the {len(files)} BVH file(s) can be used: " + "; ".join(notes), source=str(folder))
    return Library(root, cache, tuple(clips), tuple(notes), read, reused, removed)
