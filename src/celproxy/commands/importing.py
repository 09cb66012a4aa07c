"""``celproxy import FORMAT SRC -o DRAWING``: another tool's annotations → a celproxy drawing file.

The formats are :data:`celproxy.io.importers.IMPORTERS` (the CLI's choice list comes from it); an
option reaches an importer only when its signature takes it, so an option given for the wrong format
is refused naming the formats that take it.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.drawing import DrawnSequence
from ..errors import InputError
from ..io.drawing_json import check_drawing_output, images_outside, write_drawing
from ..io.importers import IMPORTERS
from ..io.outdir import check_not_input

__all__ = ["ImportRun", "run_import", "formats_taking"]


@dataclass(frozen=True)
class ImportRun:
    """What :func:`run_import` wrote: the drawing, the importer's notes and unmapped keypoint names, and
    the images that lie outside the drawing file's folder (absolute paths)."""

    output: Path
    sequence: DrawnSequence
    notes: tuple[str, ...]
    unmapped: tuple[str, ...]
    outside: tuple[str, ...]


def formats_taking(option: str) -> list[str]:
    """The formats whose importer takes keyword ``option``."""
    return [name for name, fn in IMPORTERS.items() if option in inspect.signature(fn).parameters]


def run_import(fmt: str, src: Path, output: Path, *, force: bool = False, **options: Any) -> ImportRun:
    """Import ``src`` with the ``fmt`` importer and write the drawing ``output`` (atomically).

    ``options``: the importer's keywords (``fps``, ``image_size``, ``layout``, ``order``, …); None
    means not given. One that ``fmt``'s importer does not take is refused (field ``fmt``).
    """
    if fmt not in IMPORTERS:
        raise InputError(f"unknown format {fmt!r}; expected one of {', '.join(IMPORTERS)}", field="format")
    importer = IMPORTERS[fmt]
    takes = inspect.signature(importer).parameters
    given = {k: v for k, v in options.items() if v is not None}
    wrong = [k for k in given if k not in takes]
    if wrong:
        flags = ", ".join("--" + k.replace("_", "-") for k in wrong)
        raise InputError(f"{flags}: for {' and '.join(formats_taking(wrong[0])) or 'no format'} only", field=fmt)
    check_drawing_output(output, inputs=(src, given.get("images_dir")), force=force)
    res = importer(src, **given)
    # the frames' images are known only now: the drawing is never written over one, --force or not
    check_not_input(Path(output), [p for p in (*res.sequence.images, *res.sequence.segmentations) if p],
                    inside_ok=True)
    write_drawing(res.sequence, output)
    return ImportRun(output, res.sequence, tuple(res.notes), tuple(res.unmapped),
                     tuple(images_outside(output, res.sequence)))
