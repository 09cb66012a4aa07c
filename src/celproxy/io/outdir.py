"""Output folders written all at once: built in a temporary folder, then moved into place.

The rules (docs/promises.md):

* A folder celproxy made carries a marker file, ``.celproxy-output``, that lists every file it wrote
  there (a JSON manifest). Only such a folder, or an empty one, is ever replaced; a folder that holds
  anything the manifest does not list (a user's notes, an image put there by hand) is refused with the
  list of those files, unless the caller passes ``force=True`` (``--force`` on the command line).
* An output folder that is, contains, or lies inside any input of the command (the drawing, its
  images, the prior, the camera, a library folder, …) is refused: a run never eats its own input.
* The check and the replace happen under a lock (``.NAME.celproxy-lock`` beside the folder, removed
  when the run lets go of it), so concurrent runs writing one folder take turns; the earlier output is moved
  aside and removed only after the new one is in place, and put back if the move fails.
* Whatever happens inside the ``with`` block (an error, Ctrl-C, SIGTERM turned into
  :class:`~celproxy.errors.Interrupted` by the CLI), the temporary folder is removed.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import tempfile
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..config import OUTPUT_RULES
from ..errors import InputError
from .atomic import umask_mode

__all__ = ["output_folder", "check_output_folder", "check_not_input", "foreign_files", "missing_files", "MARKER_FILE", "lock_path"]

MARKER_FILE = ".celproxy-output"
_MARKER_FORMAT = "celproxy.output"


def lock_path(path: Path) -> Path:
    """The lock file that serialises replacing the output folder ``path``."""
    path = Path(path).absolute()
    return path.parent / f".{path.name}.celproxy-lock"


def _manifest(folder: Path) -> set[str] | None:
    """The files celproxy wrote into ``folder`` (relative POSIX paths), or None when it has no marker.

    A marker of celproxy 0.1 (plain text, no list) means the whole folder is celproxy's.
    """
    marker = folder / MARKER_FILE
    if not marker.is_file():
        return None
    try:
        doc = json.loads(marker.read_text(encoding="utf-8"))
        if isinstance(doc, dict) and doc.get("format") == _MARKER_FORMAT and isinstance(doc.get("files"), list):
            return {str(f) for f in doc["files"]}
    except (ValueError, UnicodeDecodeError):
        pass
    return {"*"}


def _files_under(folder: Path) -> list[str]:
    """Every file and link under ``folder`` (relative POSIX paths), folders left out, marker excluded.

    Links are listed, never followed: a link celproxy did not make is a foreign file like any other.
    """
    out = []
    for root, dirs, files in os.walk(folder, followlinks=False):
        rel_root = Path(root).relative_to(folder)
        for name in files + [d for d in dirs if (Path(root) / d).is_symlink()]:
            rel = (rel_root / name).as_posix()
            if rel != MARKER_FILE:
                out.append(rel)
    return sorted(out)


def missing_files(path: str | os.PathLike) -> list[str]:
    """The files celproxy wrote into the folder ``path`` (its marker's list) that are no longer there."""
    written = _manifest(Path(path)) or set()
    return sorted(f for f in written if f != "*" and not (Path(path) / f).exists())


def foreign_files(path: str | os.PathLike) -> list[str]:
    """The files in the existing folder ``path`` that celproxy did not write (relative paths).

    A folder with no marker: all its files. A folder with an old marker (no list): none.
    """
    path = Path(path)
    written = _manifest(path)
    present = _files_under(path)
    if written is None:  # every file, or the empty folders when there is none
        return present or sorted(p.name for p in path.iterdir())
    if "*" in written:
        return []
    return [f for f in present if f not in written]


def _is_within(a: Path, b: Path) -> bool:
    """``a`` is ``b`` or lies inside it (both resolved)."""
    return a == b or b in a.parents


def _resolved(path: str | os.PathLike) -> Path:
    """``path`` with its links followed; as given (absolute) where they loop."""
    try:
        return Path(path).resolve()
    except (OSError, RuntimeError):
        return Path(os.path.abspath(path))


def check_not_input(path: str | os.PathLike, inputs: Iterable[str | os.PathLike | None], *,
                    inside_ok: bool = False) -> None:
    """Refuse an output folder that is, contains or lies inside one of ``inputs``.

    ``inside_ok``: the output is one file, which may lie inside an input folder (a drawing written
    beside its images); it is still refused where it is, or holds, an input.

    Raises
    ------
    InputError
        Naming the output folder and the input it would touch.
    """
    out = _resolved(path)
    out_as_given = Path(os.path.abspath(path))
    for inp in inputs:
        if inp is None:
            continue
        p = _resolved(inp)
        # also as given, links not followed: a link inside the output folder would go with it
        if _is_within(p, out) or _is_within(Path(os.path.abspath(inp)), out_as_given):
            raise InputError(f"the output is, or holds, an input of this command ({inp}); choose another "
                             "output", source=str(path))
        if not inside_ok and _is_within(out, p) and p.is_dir():
            raise InputError(f"the output lies inside an input folder of this command ({inp}); choose "
                             "another output", source=str(path))


def check_output_folder(path: str | os.PathLike, *, inputs: Iterable[str | os.PathLike | None] = (),
                        force: bool = False) -> None:
    """Check, before any work, that ``path`` may be written as a whole (see the module docstring)."""
    path = Path(path)
    check_not_input(path, inputs)
    if path.is_symlink() or (path.exists() and not path.is_dir()):
        raise InputError("exists and is not a folder; choose another output folder", source=str(path))
    if path.exists() and not force:
        foreign = foreign_files(path)
        if foreign:
            n = OUTPUT_RULES.foreign_listed
            shown = ", ".join(foreign[:n]) + (f" and {len(foreign) - n} more" if len(foreign) > n else "")
            what = ("was not written by celproxy" if _manifest(path) is None
                    else "holds files celproxy did not write")
            raise InputError(f"exists, is not empty and {what} ({shown}); choose another output folder, move "
                             "them, or pass --force to replace the folder with them", source=str(path))


@contextmanager
def _locked(path: Path) -> Iterator[None]:
    """Hold the lock of the output folder ``path`` (nothing to hold when its parent does not exist yet).

    Written with ``fcntl.flock`` rather than the ``filelock`` package because the lock file must not be
    left behind in the user's folder: the holder unlinks it before it lets go, and a waiter that then
    finds it locked a file that is no longer the one at the path tries again (the usual unlink-safe
    lock-file protocol, which ``filelock`` does not implement).
    """
    lp = lock_path(path)
    if not lp.parent.is_dir():
        yield
        return
    deadline = time.monotonic() + OUTPUT_RULES.lock_timeout_s
    while True:
        fd = os.open(lp, os.O_CREAT | os.O_RDWR, 0o600)
        try:
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        raise InputError(f"another run has been writing this folder for "
                                         f"{OUTPUT_RULES.lock_timeout_s:g} s (lock {lp})", source=str(path)) from None
                    time.sleep(OUTPUT_RULES.lock_poll_s)
            held = os.fstat(fd)
            try:
                now = os.stat(lp)
            except FileNotFoundError:
                now = None
        except BaseException:
            os.close(fd)
            raise
        if now is not None and (now.st_ino, now.st_dev) == (held.st_ino, held.st_dev):
            break
        os.close(fd)  # the previous holder removed that file as it let go: take the new one
    try:
        yield
    finally:
        try:
            os.unlink(lp)
        finally:
            os.close(fd)


def _write_marker(tmp: Path) -> None:
    doc = {"format": _MARKER_FORMAT, "version": 1,
           "note": "written by celproxy; this folder may be replaced by a later run",
           "files": _files_under(tmp)}
    (tmp / MARKER_FILE).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


@contextmanager
def output_folder(path: str | os.PathLike, *, inputs: Iterable[str | os.PathLike | None] = (),
                  force: bool = False) -> Iterator[Path]:
    """Yield a fresh temporary folder; on success it replaces ``path`` as a whole.

    Parameters
    ----------
    path : path-like
        The output folder.
    inputs : iterable of path-like
        Every file or folder the command reads; the output may be none of them, hold none of them, and
        lie inside none of the folders.
    force : bool
        Replace ``path`` even when it holds files celproxy did not write.

    Raises
    ------
    InputError
        ``path`` is a file or a link, holds or is inside an input, or holds files celproxy did not write.
    """
    path = Path(path)
    inputs = list(inputs)
    with _locked(path):  # a concurrent run may be half-way through its replace: look when it is done
        check_output_folder(path, inputs=inputs, force=force)
    parent = path.absolute().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=parent))
    old: Path | None = None
    try:
        os.chmod(tmp, umask_mode(0o777))
        yield tmp
        _write_marker(tmp)
        with _locked(path):
            # another run may have written the folder since the check above: check again under the lock
            check_output_folder(path, inputs=inputs, force=force)
            if path.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old.", dir=parent))
                old.rmdir()
                os.replace(path, old)
            try:
                os.replace(tmp, path)
            except BaseException:
                if old is not None and not path.exists():
                    os.replace(old, path)
                    old = None
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
