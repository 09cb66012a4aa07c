"""Label Studio keypoint projects: its JSON export and its JSON-MIN export.

Read (https://labelstud.io/guide/export, https://labelstud.io/tags/keypointlabels):

- **JSON**: a list of tasks ``{"id", "data": {"image": URL or path, ...}, "annotations": [{"result":
  [...], "was_cancelled"}], "file_upload"?}``; each keypoint a result ``{"type": "keypointlabels",
  "original_width", "original_height", "value": {"x", "y", "width", "keypointlabels": [label]}}``,
  x and y in **percent** of the image (0–100), origin top-left.
- **JSON-MIN**: a list of ``{"image": URL or path, "id", "<tag name>": [{"x", "y", "width",
  "keypointlabels", "original_width", "original_height"}], ...}``.

One task = one drawn frame. Pixels: x / 100 × original_width (Label Studio stores the point's centre,
so no half-pixel shift). The frames are the tasks in natural order of their images' file names, Label
Studio's upload prefix (8 hex digits and ``-``) left out; the images are looked up beside the export
(or in ``images_dir``) under that name or the uploaded one. A task's first annotation not cancelled is
read (others are named in a note); predictions are not annotations. Labels map to the canonical
markers by the same rules as COCO's (:func:`celproxy.io.importers._names.alias_marker`); two points
with one label in one task are refused (one character per drawing).
"""

from __future__ import annotations

import os
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np

from ...errors import InputError
from ..jsonfile import as_number, load_json
from ._common import ImportResult, absolute, check_fps, frame_list, make_result, resolve_image_size
from ._names import alias_marker, assign_markers, frame_order, without_upload_prefix

__all__ = ["import_label_studio"]

DEFAULT_FPS = 24.0


def _image_ref(task: dict, minimal: bool) -> str | None:
    """The task's image as Label Studio names it (a URL, /data/upload/..., or a path)."""
    if minimal:
        v = task.get("image")
        return v if isinstance(v, str) else None
    data = task.get("data")
    if not isinstance(data, dict):
        return None
    for key in ("image", "img", "$image"):
        if isinstance(data.get(key), str):
            return data[key]
    return next((v for v in data.values() if isinstance(v, str)), None)


def _file_name(ref: str | None) -> str | None:
    if not ref:
        return None
    path = unquote(urlparse(ref).path) if "://" in ref or ref.startswith("/data/") else ref
    if "?d=" in ref:  # local files served by Label Studio: /data/local-files/?d=folder/0001.png
        path = unquote(ref.split("?d=", 1)[1])
    return os.path.basename(path.replace("\\", "/")) or None


def _results(task: dict, t: int, minimal: bool, source: str, skipped: list[int]) -> list[dict]:
    """The keypoint results of task ``t`` (JSON-MIN: its lists of points, all tags)."""
    if minimal:
        out = []
        for key, v in task.items():
            if isinstance(v, list) and v and all(isinstance(p, dict) and "keypointlabels" in p for p in v):
                out += [{"value": p, "original_width": p.get("original_width"),
                         "original_height": p.get("original_height")} for p in v]
        return out
    anns = task.get("annotations", task.get("completions"))
    if not isinstance(anns, list):
        raise InputError("expected an 'annotations' list", source=source, frame=t, field="annotations")
    kept = [a for a in anns if isinstance(a, dict) and not a.get("was_cancelled")]
    if len(kept) > 1:
        skipped.append(t)
    if not kept:
        return []
    res = kept[0].get("result")
    if not isinstance(res, list):
        raise InputError("expected a 'result' list", source=source, frame=t, field="annotations.result")
    return [r for r in res if isinstance(r, dict) and r.get("type") == "keypointlabels"]


def import_label_studio(
    src: str | os.PathLike,
    *,
    fps: float | None = None,
    image_size: tuple[int, int] | None = None,
    images_dir: str | os.PathLike | None = None,
) -> ImportResult:
    """Read a Label Studio JSON or JSON-MIN export of a keypoint project (see the module docstring).

    Parameters
    ----------
    src : the exported ``.json`` file.
    fps : frame rate; default 24 (Label Studio stores none).
    image_size : (width, height); default the results' ``original_width``/``original_height``.
    images_dir : folder of the frames' images; default the export's own folder.
    """
    source = str(src)
    rate = check_fps(fps, DEFAULT_FPS, source=source)
    doc = load_json(src)
    if isinstance(doc, dict):
        doc = [doc]  # one task exported alone
    if not isinstance(doc, list) or not doc or not all(isinstance(t, dict) for t in doc):
        raise InputError("expected Label Studio's export: a list of tasks", source=source)
    minimal = not any("annotations" in t or "completions" in t or "data" in t for t in doc)
    refs = [_image_ref(t, minimal) for t in doc]
    names_of = [_file_name(r) or f"task {t.get('id', k)}" for k, (t, r) in enumerate(zip(doc, refs))]
    order = frame_order(names_of)

    labels: list[str] = []
    points: list[dict[str, tuple[float, float]]] = []
    declared: list[tuple[int, int] | None] = []
    several: list[int] = []
    for f, k in enumerate(order):
        task = doc[k]
        here: dict[str, tuple[float, float]] = {}
        size = None
        for r in _results(task, f, minimal, source, several):
            value = r.get("value")
            if not isinstance(value, dict):
                raise InputError("a keypoint result without a 'value'", source=source, frame=f, field="value")
            lab = value.get("keypointlabels")
            if not (isinstance(lab, list) and lab and isinstance(lab[0], str)):
                raise InputError("a keypoint without a label (keypointlabels)", source=source, frame=f,
                                 field="keypointlabels")
            label = lab[0]
            w = as_number(r.get("original_width"), source=source, frame=f, field=f"{label}.original_width", positive=True)
            h = as_number(r.get("original_height"), source=source, frame=f, field=f"{label}.original_height", positive=True)
            x = as_number(value.get("x"), source=source, frame=f, field=f"{label}.x")
            y = as_number(value.get("y"), source=source, frame=f, field=f"{label}.y")
            if size is not None and size != (int(w), int(h)):
                raise InputError(f"the points of one task give two image sizes ({size[0]}x{size[1]}, {int(w)}x{int(h)})",
                                 source=source, frame=f, field=f"{label}.original_width")
            size = (int(w), int(h))
            if label in here:
                raise InputError(f"two points labelled {label!r} in this task; celproxy reads one character per "
                                 "drawing", source=source, frame=f, field=label)
            here[label] = (x / 100.0 * w, y / 100.0 * h)  # percent of the image → pixels
            if label not in labels:
                labels.append(label)
        points.append(here)
        declared.append(size)
    if not labels:
        raise InputError("no keypoint (a keypointlabels result) in any task: an export of a keypoint project "
                         "not yet annotated?", source=source, field="keypointlabels")
    values = np.full((len(order), len(labels), 2), np.nan)
    for f, here in enumerate(points):
        for label, xy in here.items():
            values[f, labels.index(label)] = xy

    folder = Path(images_dir) if images_dir is not None else Path(src).parent
    images: list[str | None] = []
    for k in order:
        name = _file_name(refs[k])
        found = None
        if name:
            for cand in (folder / name, folder / without_upload_prefix(name)):
                if cand.is_file():
                    found = absolute(cand)
                    break
        images.append(found)
    size = resolve_image_size([(f, p, d) for f, (p, d) in enumerate(zip(images, declared))], override=image_size,
                              source=source)
    columns, unmapped, notes = assign_markers(labels, alias_marker)
    if several:
        notes.append(f"{frame_list(several)}: several annotations; read the first not cancelled")
    empty = [f for f, here in enumerate(points) if not here]
    if empty:
        notes.append(f"{frame_list(empty)}: no keypoints")
    missing = sum(p is None for p in images)
    if missing:
        notes.append(f"{missing} of {len(images)} frame images not found in {folder} (give --images-dir)")
    return make_result(source=source, names=labels, columns=columns, values=values, image_size=size, fps=rate,
                       images=images, unmapped=unmapped, notes=notes)
