"""COCO keypoints JSON (the COCO 2017 "person keypoints" layout, as CVAT and Label Studio export it).

Read: ``{"images": [{"id", "file_name", "width", "height"}], "annotations": [{"image_id",
"category_id", "keypoints": [x, y, v] × K, "bbox"?, "area"?}], "categories": [{"id", "name",
"keypoints": [names], "skeleton"}]}``; x, y in pixels (origin top-left); v = 0 not labelled, 1
labelled but occluded, 2 visible. The frames are the images in natural sort order of
``file_name`` (Label Studio's upload prefix, 8 hex digits and ``-``, left out of the order), resolved
against the JSON's folder, or where CVAT's COCO export zips them (``images/<subset>/`` beside
``annotations/person_keypoints_<subset>.json``). Keypoint names may be COCO-17's (nose,
left_eye, ..., right_ankle) or free-form names (``"Left Wrist"``, ``"r_knee"``, ``"LeftHand"``),
matched by :func:`celproxy.io.importers._names.alias_marker`; eyes and ears are reported as
unmapped.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ...errors import InputError
from ..jsonfile import as_number, load_json
from ._common import ImportResult, absolute, check_fps, frame_list, make_result, resolve_image_size
from ._names import alias_marker, assign_markers, frame_order
from .openpose import track_person

__all__ = ["import_coco"]

DEFAULT_FPS = 24.0


def _key(v) -> str:
    """An id as text: exporters write category and image ids as numbers or as strings ("1")."""
    return str(v)


def _category(doc: dict, wanted: str | int | None, source: str) -> dict:
    """The keypoint category to read: ``wanted`` (name or id), else the only one annotations use."""
    cats = [c for c in doc["categories"] if isinstance(c, dict) and isinstance(c.get("keypoints"), list) and c["keypoints"]]
    if not cats:
        raise InputError("no category lists keypoints; expected a COCO keypoints file", source=source, field="categories")
    if wanted is not None:
        hit = [c for c in cats if _key(wanted) in (_key(c.get("id")), _key(c.get("name")))]
        if not hit:
            raise InputError(f"no keypoint category {wanted!r}; categories: "
                             + ", ".join(f"{c.get('name')!r} (id {c.get('id')})" for c in cats),
                             source=source, field="categories")
        cat = hit[0]
    else:
        cat = _auto_category(doc, cats, source)
    if not all(isinstance(n, str) for n in cat["keypoints"]):
        raise InputError("keypoint names must be strings", source=source, field="categories.keypoints")
    return cat


def _auto_category(doc: dict, cats: list[dict], source: str) -> dict:
    used = {_key(a.get("category_id")) for a in doc["annotations"] if isinstance(a, dict) and a.get("keypoints")}
    in_use = [c for c in cats if _key(c.get("id")) in used] or cats
    if len(in_use) > 1:
        raise InputError("several keypoint categories: " + ", ".join(f"{c.get('name')!r}" for c in in_use)
                         + "; pass category= (name or id) to choose one", source=source, field="categories")
    return in_use[0]


def _images(doc: dict, source: str) -> tuple[list[dict], dict]:
    """Images in frame order, and image id → frame index."""
    images = doc["images"]
    if not images:
        raise InputError("the file lists no images", source=source, field="images")
    for i, im in enumerate(images):
        if not isinstance(im, dict) or not isinstance(im.get("file_name"), str) or "id" not in im:
            raise InputError("expected {id, file_name, width, height}", source=source, field=f"images[{i}]")
    images = [images[k] for k in frame_order([im["file_name"] for im in images])]
    frame_of: dict = {}
    for f, im in enumerate(images):
        if _key(im["id"]) in frame_of:
            raise InputError(f"image id {im['id']!r} is used twice", source=source, frame=f, field="images.id")
        frame_of[_key(im["id"])] = f
    return images, frame_of


def _image_folders(src: Path) -> list[Path]:
    """Where the images may lie: beside the JSON, else as CVAT's COCO export zips them
    (``annotations/person_keypoints_<subset>.json`` beside ``images/<subset>/``)."""
    base = src.parent
    subset = src.stem.split("_", 2)[-1] if src.stem.startswith("person_keypoints_") else "default"
    return [base, base.parent / "images" / subset, base.parent / "images", base / "images"]


def _declared(im: dict, frame: int, source: str) -> tuple[int, int] | None:
    w, h = im.get("width"), im.get("height")
    if w is None or h is None:
        return None
    return (int(as_number(w, source=source, frame=frame, field="images.width", positive=True)),
            int(as_number(h, source=source, frame=frame, field="images.height", positive=True)))


def _box_area(ann: dict, where: str, frame: int, source: str) -> float:
    bbox = ann.get("bbox")
    if isinstance(bbox, list) and len(bbox) == 4:
        return (as_number(bbox[2], source=source, frame=frame, field=f"{where}.bbox")
                * as_number(bbox[3], source=source, frame=frame, field=f"{where}.bbox"))
    if ann.get("area") is not None:
        return as_number(ann["area"], source=source, frame=frame, field=f"{where}.area")
    return 0.0


def import_coco(
    src: str | os.PathLike,
    *,
    fps: float | None = None,
    image_size: tuple[int, int] | None = None,
    occluded: str = "keep",
    category: str | int | None = None,
) -> ImportResult:
    """Read a COCO keypoints JSON file.

    Parameters
    ----------
    src : path
        The JSON file.
    fps : float, optional
        Frame rate; default 24.
    image_size : (width, height), optional
        Overrides the images' size (from the files if they exist, else their width/height fields).
    occluded : {"keep", "drop"}
        What to do with keypoints labelled occluded (v = 1): keep them as visible, or drop them.
    category : str or int, optional
        Name or id of the keypoint category to read, when the file has several.

    Notes
    -----
    With several annotations on an image, one person is followed: in the first annotated frame the
    one with the most labelled keypoints (ties: the largest box), then each frame the one nearest
    the previous frame's pose (:func:`celproxy.io.importers.openpose.track_person`).
    """
    source = str(src)
    rate = check_fps(fps, DEFAULT_FPS, source=source)
    if occluded not in ("keep", "drop"):
        raise InputError(f"occluded must be 'keep' or 'drop', got {occluded!r}", source=source, field="occluded")
    doc = load_json(src)
    if not isinstance(doc, dict):
        raise InputError("expected a COCO object with images, annotations and categories", source=source)
    for key in ("images", "annotations", "categories"):
        if not isinstance(doc.get(key), list):
            raise InputError(f"missing or not a list: {key!r}; a COCO keypoints file has images, annotations "
                             "and categories", source=source, field=key)
    cat = _category(doc, category, source)
    names = list(cat["keypoints"])
    K = len(names)
    images, frame_of = _images(doc, source)

    per_frame: list[list[np.ndarray]] = [[] for _ in images]
    rank: list[list[tuple[int, float]]] = [[] for _ in images]
    for a, ann in enumerate(doc["annotations"]):
        where = f"annotations[{a}]"
        if not isinstance(ann, dict):
            raise InputError("expected an object", source=source, field=where)
        if _key(ann.get("category_id")) != _key(cat["id"]) or not ann.get("keypoints"):
            continue
        if _key(ann.get("image_id")) not in frame_of:
            raise InputError(f"image_id {ann.get('image_id')!r} is not in 'images'", source=source,
                             field=f"{where}.image_id")
        f = frame_of[_key(ann["image_id"])]
        kp = ann["keypoints"]
        if not isinstance(kp, list) or len(kp) != 3 * K:
            raise InputError(f"expected {3 * K} numbers x, y, v for the {K} keypoints of category "
                             f"{cat.get('name')!r}", source=source, frame=f, field=f"{where}.keypoints")
        for i, val in enumerate(kp):
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not np.isfinite(val):
                raise InputError(f"{'xyv'[i % 3]} of keypoint {names[i // 3]!r} must be a finite number, found "
                                 f"{json.dumps(val)[:20]}", source=source, frame=f, field=f"{where}.keypoints")
        arr = np.array(kp, dtype=float).reshape(K, 3)
        v = arr[:, 2]
        if not np.isin(v, (0, 1, 2)).all():
            bad = names[int(np.flatnonzero(~np.isin(v, (0, 1, 2)))[0])]
            raise InputError(f"visibility v of keypoint {bad!r} must be 0 (not labelled), 1 (occluded) or 2 (visible)",
                             source=source, frame=f, field=f"{where}.keypoints")
        taken = (v == 2) | ((v == 1) & (occluded == "keep"))
        det = np.column_stack([np.where(taken[:, None], arr[:, :2], np.nan), taken.astype(float)])
        per_frame[f].append(det)
        rank[f].append((int((v > 0).sum()), _box_area(ann, where, f, source)))

    detections = [np.stack(d) if d else np.empty((0, K, 3)) for d in per_frame]
    live = [f for f, d in enumerate(detections) if (~np.isnan(d[..., 0])).any()]
    start = None
    if live:
        f0 = live[0]
        ok = [p for p in range(len(detections[f0])) if (~np.isnan(detections[f0][p, :, 0])).any()]
        start = max(ok, key=lambda p: rank[f0][p])
    track = track_person(detections, start=start)

    columns, unmapped, notes = assign_markers(names, alias_marker)
    crowded = [f for f, d in enumerate(per_frame) if len(d) > 1]
    if crowded:
        notes.append(f"several people annotated in {frame_list(crowded)}; followed the one with the most "
                     "labelled keypoints in the first frame by nearest pose")
    empty = [f for f in range(len(images)) if track.chosen[f] < 0]
    if empty:
        notes.append(f"{frame_list(empty)}: no labelled keypoints")
    base = Path(src).parent
    folder = next((d for d in _image_folders(Path(src)) if (d / images[0]["file_name"]).is_file()), base)
    paths = [absolute(folder / im["file_name"]) for im in images]
    size = resolve_image_size([(f, p, _declared(im, f, source)) for f, (p, im) in enumerate(zip(paths, images))],
                              override=image_size, source=source)
    return make_result(source=source, names=names, columns=columns, values=track.poses[..., :2], image_size=size,
                       fps=rate, images=paths, unmapped=unmapped, notes=notes)
