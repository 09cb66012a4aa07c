"""CharacterGAN keypoints (tohinz/CharacterGAN's ``keypoints.csv``).

Read: a CSV with no header, one row per joint and image, ``Name,x,y,image_file`` (x, y in pixels,
origin top-left; the image file relative to the CSV's folder). Humanoid characters annotate 14
joints: Head, Torso, Left-/Right-Shoulder, -Elbow, -Hand, -Hip, -Knee, -Foot. The frames are the
distinct image files in natural sort order. Head → head; Torso (midway between shoulders and hips)
→ spine; Hand (end of the forearm) → wrist; Foot → ankle. Other names (the tails and split feet of
the Dino and Fox examples) are reported as unmapped.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from ...errors import InputError
from ._common import ImportResult, absolute, check_fps, make_result, resolve_image_size, source_file
from ._names import assign_markers, natural_key, table_lookup

__all__ = ["import_charactergan", "JOINTS"]

#: CharacterGAN joint name → canonical marker (Left/Right are the character's own).
JOINTS: dict[str, str] = {
    "Head": "head",
    "Torso": "spine",
    **{f"{side}-{part}": f"{side[0].lower()}_{marker}"
       for side in ("Left", "Right")
       for part, marker in (("Shoulder", "shoulder"), ("Elbow", "elbow"), ("Hand", "wrist"),
                            ("Hip", "hip"), ("Knee", "knee"), ("Foot", "ankle"))},
}

DEFAULT_FPS = 12.0


def _read_rows(path: Path) -> list[tuple[int, str, float, float, str]]:
    """(line number, joint name, x, y, image file) per row; blank lines skipped."""
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise InputError("not UTF-8 text; expected a CharacterGAN keypoints CSV", source=source) from None
    rows = []
    for line_no, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != 4:
            raise InputError(f"expected 4 columns Name,x,y,image_file, found {len(row)}: {','.join(row)!r}",
                             source=source, line=line_no)
        name, xs, ys, image = (c.strip() for c in row)
        try:
            x, y = float(xs), float(ys)
        except ValueError:
            raise InputError(f"x and y must be numbers (pixels), found {xs!r}, {ys!r}",
                             source=source, line=line_no, field=name) from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise InputError(f"x and y must be finite, found {xs!r}, {ys!r}", source=source, line=line_no, field=name)
        if not name or not image:
            raise InputError("the joint name and the image file must not be empty", source=source, line=line_no)
        rows.append((line_no, name, x, y, image))
    if not rows:
        raise InputError("the file has no keypoint rows", source=source)
    return rows


def import_charactergan(
    src: str | os.PathLike,
    *,
    fps: float | None = None,
    image_size: tuple[int, int] | None = None,
    order: str = "auto",
) -> ImportResult:
    """Read a CharacterGAN ``keypoints.csv`` (or the folder holding it).

    The frames come in the artist's order, ``animation_list.txt`` beside the CSV (one image name a line),
    when there is one; else in natural file-name order. Listed frames without keypoints are kept as
    frames with no marker visible; keypoint frames the list leaves out are not part of the animation and
    are left out. The import's notes name both.

    Parameters
    ----------
    src : path
        The CSV file, or its folder (then ``keypoints.csv`` in it).
    fps : float, optional
        Frame rate; default 12.
    image_size : (width, height), optional
        Overrides the size read from the images (needed when they are absent).
    order : ``"auto"`` (the list when present), ``"list"`` (it must be present) or ``"file"`` (natural
        file-name order, every keypoint frame).
    """
    path = source_file(src, "keypoints.csv", "a CharacterGAN")
    source = str(path)
    rate = check_fps(fps, DEFAULT_FPS, source=source)
    if order not in ("auto", "list", "file"):
        raise InputError(f"unknown order {order!r}; expected auto, list or file", source=source, field="order")
    rows = _read_rows(path)
    frames = sorted({r[4] for r in rows}, key=natural_key)
    listed = _animation_list(path.parent / ANIMATION_LIST) if order != "file" else None
    if order == "list" and listed is None:
        raise InputError(f"no {ANIMATION_LIST} beside the keypoints", source=source, field="order")
    notes_order: list[str] = []
    if listed is not None:
        have = set(frames)
        empty = [img for img in listed if img not in have]
        left_out = [img for img in frames if img not in set(listed)]
        frames = listed
        notes_order.append(f"frames in the artist's order of {ANIMATION_LIST} ({len(listed)} frames)")
        if empty:
            notes_order.append(f"listed but without keypoints (kept, no marker visible): {', '.join(empty)}")
        if left_out:
            notes_order.append(f"keypoint frames not in {ANIMATION_LIST} (left out; import with order 'file' to keep "
                               f"them): {', '.join(left_out)}")
    names = list(dict.fromkeys(r[1] for r in rows))
    frame_of = {img: i for i, img in enumerate(frames)}
    col_of = {n: k for k, n in enumerate(names)}
    values = np.full((len(frames), len(names), 2), np.nan)
    for line_no, name, x, y, image in rows:
        if image not in frame_of:
            continue
        f, k = frame_of[image], col_of[name]
        if not np.isnan(values[f, k, 0]):
            raise InputError(f"joint {name!r} is listed twice for image {image}",
                             source=source, line=line_no, frame=f, field=name)
        values[f, k] = (x, y)
    columns, unmapped, notes = assign_markers(names, table_lookup(JOINTS))
    images = [absolute(path.parent / img) for img in frames]
    size = resolve_image_size([(i, p, None) for i, p in enumerate(images)], override=image_size, source=source)
    return make_result(source=source, names=names, columns=columns, values=values, image_size=size,
                       fps=rate, images=images, unmapped=unmapped, notes=notes_order + notes)


#: The artist's frame order beside a CharacterGAN ``keypoints.csv``.
ANIMATION_LIST = "animation_list.txt"


def _animation_list(path: Path) -> list[str] | None:
    """The image names of ``animation_list.txt`` in order (blank lines skipped), or None without one."""
    if not path.is_file():
        return None
    try:
        names = [ln.strip() for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot be read as text ({exc})", source=str(path)) from None
    if not names:
        raise InputError("lists no frames", source=str(path))
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise InputError(f"lists {dup} twice", source=str(path))
    return names
