"""Output folders written all at once: built in a temporary folder, then moved into place.

A folder celproxy made carries a marker file; only such a folder (or an empty one) is ever replaced,
so a user's own folder is never overwritten.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ..errors import InputError
from .atomic import umask_mode

__all__ = ["output_folder", "MARKER_FILE"]

MARKER_FILE = ".celproxy-output"


@contextmanager
def output_folder(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a fresh temporary folder; on success it replaces ``path`` as a whole.

    Raises
    ------
    InputError
        ``path`` is a file, or a non-empty folder that celproxy did not write.
    """
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise InputError("exists and is not a folder; choose another output folder", source=str(path))
        if any(path.iterdir()) and not (path / MARKER_FILE).exists():
            raise InputError(
                "exists, is not empty and was not written by celproxy; choose another output folder "
                "or remove it", source=str(path),
            )
    parent = path.absolute().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=parent))
    os.chmod(tmp, umask_mode(0o777))
    try:
        yield tmp
        (tmp / MARKER_FILE).write_text("written by celproxy; this folder may be replaced by a later run\n")
        old = None
        if path.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old.", dir=parent))
            old.rmdir()
            os.replace(path, old)
        os.replace(tmp, path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
