"""OpenPose body keypoints (``*_keypoints.json``, format version 1.3; older files that name the
field ``pose_keypoints`` are read too).

Read: one JSON file per frame, ``{"version": 1.3, "people": [{"pose_keypoints_2d": [x, y, c] × K}]}``
with x, y in pixels (origin top-left) and c the detection confidence; ``(0, 0, 0)`` marks a keypoint
not found. Layouts: BODY_25 and COCO-18 (OpenPose's ``--model_pose BODY_25`` / ``COCO``) and
BODY_25B (the experimental model). OpenPose's R/L are the person's own sides. Nose → head,
Neck (BODY_25B: UpperNeck) → neck, MidHip → pelvis, Wrist → wrist, Ankle → ankle, BigToe → toe; eyes,
ears, heels, small toes and BODY_25B's HeadTop are reported as unmapped. The hand and face
keypoints are not read.

When several people are in view, one person is followed through the sequence
(:func:`track_person`), and a person OpenPose split into two detections is merged back.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ...config import TOL
from ...errors import InputError
from ..jsonfile import load_json
from ._common import ImportResult, absolute, check_fps, frame_list, make_result, resolve_image_size
from ._names import assign_markers, natural_key, table_lookup

__all__ = [
    "import_openpose",
    "LAYOUTS",
    "JOINTS",
    "Track",
    "track_person",
    "pose_distance",
    "pose_size",
    "detect_body25_variant",
]

#: Keypoint names of each layout, in OpenPose's order.
LAYOUTS: dict[str, tuple[str, ...]] = {
    "body25": (
        "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip",
        "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar",
        "LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel",
    ),
    "body25b": (
        "Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist",
        "RWrist", "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle", "UpperNeck", "HeadTop",
        "LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel",
    ),
    "coco18": (
        "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "RHip",
        "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar",
    ),
}
LAYOUT_TITLES = {"body25": "BODY_25", "body25b": "BODY_25B", "coco18": "COCO-18"}

#: OpenPose keypoint name → canonical marker (names absent here are unmapped).
JOINTS: dict[str, str] = {
    "Nose": "head",
    "Neck": "neck",
    "UpperNeck": "neck",
    "MidHip": "pelvis",
    **{f"{s}{part}": f"{s.lower()}_{marker}"
       for s in ("L", "R")
       for part, marker in (("Shoulder", "shoulder"), ("Elbow", "elbow"), ("Wrist", "wrist"), ("Hip", "hip"),
                            ("Knee", "knee"), ("Ankle", "ankle"), ("BigToe", "toe"))},
}

DEFAULT_FPS = 24.0
_IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".PNG", ".JPG", ".JPEG")


# ---------------------------------------------------------------------------------------------
# Array logic: detections are (P, K, 3) float arrays of x, y (pixels) and confidence, with x, y
# NaN where a keypoint is not visible.
# ---------------------------------------------------------------------------------------------


def pose_distance(pose: np.ndarray, detections: np.ndarray) -> np.ndarray:
    """How far each detection is from a pose.

    Parameters
    ----------
    pose : (K, 3) float
        x, y (pixels), confidence; NaN x, y where not visible.
    detections : (P, K, 3) float
        Likewise.

    Returns
    -------
    (P,) float, pixels
        The mean distance over the keypoints visible in both; where none is, the distance between
        the centroids of the visible keypoints; inf where either has no visible keypoint.
    """
    pv = ~np.isnan(pose[:, 0])
    if not pv.any():
        return np.full(len(detections), np.inf)
    dv = ~np.isnan(detections[..., 0])
    common = dv & pv
    n_common = common.sum(axis=1)
    gap = np.linalg.norm(np.where(common[..., None], detections[..., :2] - pose[:, :2], 0.0), axis=-1)
    mean = gap.sum(axis=1) / np.maximum(n_common, 1)
    n_det = dv.sum(axis=1)
    centre = pose[pv, :2].mean(axis=0)
    det_centre = np.where(dv[..., None], detections[..., :2], 0.0).sum(axis=1) / np.maximum(n_det, 1)[:, None]
    apart = np.linalg.norm(det_centre - centre, axis=-1)
    return np.where(n_common > 0, mean, np.where(n_det > 0, apart, np.inf))


def pose_size(pose: np.ndarray) -> float:
    """Diagonal (pixels) of the bounding box of a (K, 3) pose's visible keypoints; 0 if none."""
    xy = pose[~np.isnan(pose[:, 0]), :2]
    return float(np.hypot(*np.ptp(xy, axis=0))) if len(xy) else 0.0


class Track(NamedTuple):
    """One person followed through a sequence of detections.

    Attributes
    ----------
    poses : (F, K, 3) float
        The person's keypoints per frame (x, y pixels, confidence); NaN x, y and confidence 0 where
        not visible or where nobody is in view.
    chosen : (F,) int
        Index of the detection followed in each frame; -1 where nobody is in view.
    merged : tuple of tuple of int, (F,)
        Per frame, the other detections whose keypoints were merged into the followed one.
    """

    poses: np.ndarray
    chosen: np.ndarray
    merged: tuple[tuple[int, ...], ...]


def track_person(
    detections: Sequence[np.ndarray],
    *,
    start: int | None = None,
    merge_distance: float | None = None,
) -> Track:
    """Follow one person through per-frame detections.

    Parameters
    ----------
    detections : list of (P_i, K, 3) float, one per frame
        Each frame's detections: x, y (pixels) and confidence per keypoint; NaN x, y where not
        visible. P_i may be 0.
    start : int, optional
        Index of the detection to start from in the first frame where anyone is visible; default
        the one with the highest summed confidence.
    merge_distance : float, optional
        Merge split detections: a detection sharing at most one visible keypoint with the followed
        one, whose :func:`pose_distance` to the previous frame's pose is at most ``merge_distance``
        × that pose's :func:`pose_size`, fills in the keypoints the followed one lacks. None: never
        merge. (The first frame has no previous pose, so nothing is merged there.)

    Returns
    -------
    Track
        From the first frame on, each frame follows the detection nearest the previous frame's pose
        (:func:`pose_distance`); a frame with nobody keeps the last pose as the reference.
    """
    K = next((d.shape[1] for d in detections if d.size), 0)
    F = len(detections)
    poses = np.full((F, K, 3), np.nan)
    poses[..., 2] = 0.0
    chosen = np.full(F, -1)
    merged: list[tuple[int, ...]] = [()] * F
    prev: np.ndarray | None = None
    for f, det in enumerate(detections):
        live = np.flatnonzero((~np.isnan(det[..., 0])).any(axis=1)) if det.size else np.array([], int)
        if not len(live):
            continue
        if prev is None:
            if start is None:
                conf = np.where(np.isnan(det[live, :, 0]), 0.0, det[live, :, 2]).sum(axis=1)
                pick = int(live[np.argmax(conf)])
            elif start in live:
                pick = start
            else:
                raise ValueError(f"track_person: start detection {start} has no visible keypoint")
        else:
            dist = pose_distance(prev, det[live])
            pick = int(live[np.argmin(dist)])
        pose = det[pick].copy()
        if prev is not None and merge_distance is not None:
            reach = merge_distance * pose_size(prev)
            others = [int(p) for p in live if p != pick]
            dist = dict(zip(others, pose_distance(prev, det[others]))) if others else {}
            joined = []
            for p in sorted(others, key=dist.__getitem__):
                have, theirs = ~np.isnan(pose[:, 0]), ~np.isnan(det[p, :, 0])
                if (have & theirs).sum() <= 1 and dist[p] <= reach:
                    fill = theirs & ~have
                    pose[fill] = det[p, fill]
                    joined.append(p)
            merged[f] = tuple(joined)
        pose[np.isnan(pose[:, 0]), 2] = 0.0
        poses[f], chosen[f], prev = pose, pick, pose
    return Track(poses, chosen, tuple(merged))


def detect_body25_variant(people: np.ndarray) -> tuple[str, int, int]:
    """Tell BODY_25 from BODY_25B keypoints.

    In BODY_25 keypoint 8 (MidHip) lies at the midpoint of 9 and 12 (RHip, LHip) and keypoint 1 is
    the neck, well below the nose (0); in BODY_25B keypoint 1 is an eye beside the nose and 8, 9, 12
    are an elbow, a wrist and a hip. Each person with those five keypoints visible votes for the
    layout whose cue fits better.

    Parameters
    ----------
    people : (N, 25, 3) float
        Every detection of the sequence; NaN x, y where not visible.

    Returns
    -------
    layout : str
        ``"body25"`` or ``"body25b"`` (``"body25"``, OpenPose's default, when nobody could vote).
    votes_25, votes_25b : int
    """
    need = [0, 1, 8, 9, 12]
    ok = ~np.isnan(people[:, need, 0]).any(axis=1)
    votes_25 = votes_25b = 0
    for person in people[ok]:
        xy = person[:, :2]
        mid_gap = np.linalg.norm(xy[8] - (xy[9] + xy[12]) / 2)
        eye_gap = np.linalg.norm(xy[1] - xy[0])
        if mid_gap < eye_gap:
            votes_25 += 1
        else:
            votes_25b += 1
    return ("body25b" if votes_25b > votes_25 else "body25"), votes_25, votes_25b


# ---------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------


_FRAME_NUMBER = re.compile(r"^(.*?)(\d+)\D*$")


def _frame_files(src: Path) -> tuple[list[Path], list[str]]:
    """The frame files of a folder (or the one file given), in the order of the frame numbers in their
    names (natural sort): every ``*.json`` that holds OpenPose's ``people`` list, whatever it is called
    (``name_000000000000_keypoints.json`` as OpenPose writes them, ``cam01.0000.json`` as Pose2Sim and
    many scripts do). Other JSON files are skipped and named in the notes."""
    if src.is_dir():
        candidates = sorted((p for p in src.glob("*.json") if not p.name.startswith(".")),
                            key=lambda p: natural_key(p.name))
        files, skipped = [], []
        for p in candidates:
            (files if _holds_people(p) else skipped).append(p)
        if not files:
            raise InputError("no OpenPose JSON files (*.json holding a \"people\" list) in this folder",
                             source=str(src))
        notes = [f"skipped {len(skipped)} JSON files that hold no OpenPose \"people\" list: "
                 f"{', '.join(p.name for p in skipped[:5])}{' ...' if len(skipped) > 5 else ''}"] if skipped else []
        numbered = [_FRAME_NUMBER.match(p.name.removesuffix(".json").removesuffix("_keypoints")) for p in files]
        if all(numbered):
            prefixes = sorted({m.group(1) for m in numbered})
            if len(prefixes) > 1:  # cam0_..., cam1_...: two sequences, not one
                raise InputError(f"the folder holds {len(prefixes)} numbered sequences ({', '.join(repr(p) for p in prefixes[:4])}"
                                 f"{' ...' if len(prefixes) > 4 else ''}); import each from a folder of its own",
                                 source=str(src))
            nums = np.array([int(m.group(2)) for m in numbered])
            gaps = np.flatnonzero(np.diff(nums) > 1)
            if gaps.size:
                missing = int((np.diff(nums)[gaps] - 1).sum())
                notes.append(f"the frame numbers skip {missing} frame(s) (first after {files[gaps[0]].name}); the "
                             "drawing's frames are the files in order, so its timing closes up the gaps")
        return files, notes
    if not src.is_file():
        raise InputError("does not exist; expected an OpenPose JSON file or a folder of them", source=str(src))
    return [src], []


def _holds_people(path: Path) -> bool:
    """Whether a JSON file is an OpenPose frame (an object with a ``people`` list); unreadable files are
    frames, so that their error is reported with the frame."""
    try:
        doc = load_json(path)
    except InputError:
        return path.name.endswith("_keypoints.json")
    return isinstance(doc, dict) and isinstance(doc.get("people"), list)


def _read_people(path: Path, frame: int) -> list[np.ndarray]:
    """The raw (K, 3) body keypoints of each person in one frame file."""
    source = str(path)
    doc = load_json(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("people"), list):
        raise InputError('expected an OpenPose object {"version": 1.3, "people": [...]}',
                         source=source, frame=frame, field="people")
    people = []
    for j, person in enumerate(doc["people"]):
        kp = person.get("pose_keypoints_2d", person.get("pose_keypoints")) if isinstance(person, dict) else None
        if kp == []:
            continue  # a face- or hand-only detection
        if (not isinstance(kp, list)
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in kp)):
            raise InputError(f"person {j}: expected a list of numbers x, y, c per keypoint",
                             source=source, frame=frame, field="pose_keypoints_2d")
        if len(kp) % 3 or len(kp) // 3 not in (18, 25):
            raise InputError(
                f"person {j}: {len(kp)} numbers; expected x, y, c for 25 keypoints (BODY_25, BODY_25B) "
                f"or 18 (COCO-18), i.e. 75 or 54 numbers",
                source=source, frame=frame, field="pose_keypoints_2d",
            )
        arr = np.array(kp, dtype=float).reshape(-1, 3)
        if not np.isfinite(arr).all():
            raise InputError(f"person {j}: keypoints must be finite numbers", source=source, frame=frame,
                             field="pose_keypoints_2d")
        people.append(arr)
    return people


def _image_of(keypoint_file: Path, images_dir: Path, frame: int) -> str:
    stem = keypoint_file.name.removesuffix(".json").removesuffix("_keypoints")
    for ext in _IMAGE_EXTENSIONS:
        candidate = images_dir / (stem + ext)
        if candidate.is_file():
            return absolute(candidate)
    raise InputError(f"no image {stem}.png or {stem}.jpg in {images_dir}", source=str(keypoint_file),
                     frame=frame, field="images_dir")


def import_openpose(
    src: str | os.PathLike,
    *,
    fps: float | None = None,
    image_size: tuple[int, int] | None = None,
    layout: str = "auto",
    min_confidence: float | None = None,
    images_dir: str | os.PathLike | None = None,
    merge_distance: float | None = None,
) -> ImportResult:
    """Read an OpenPose sequence: a folder of ``*_keypoints.json`` files, or one such file.

    Parameters
    ----------
    src : path
        The folder (files in natural sort order, one per frame) or a single file.
    fps : float, optional
        Frame rate; default 24.
    image_size : (width, height), optional
        Needed unless ``images_dir`` gives the frames' images (OpenPose JSON holds no image size).
    layout : {"auto", "body25", "body25b", "coco18"}
        Keypoint layout. ``auto``: 18 keypoints are COCO-18; 25 are BODY_25 or BODY_25B, told apart
        from the data (:func:`detect_body25_variant`) and said in the notes.
    min_confidence : float, optional
        Keypoints with a lower confidence are not visible; default ``TOL.keypoint_confidence``.
    images_dir : path, optional
        Folder of the frames' images: ``name_000000000000_keypoints.json`` → ``name_000000000000.png``
        (or .jpg, .jpeg).
    merge_distance : float, optional
        Reach for merging a split person, as a fraction of the person's size; default
        ``TOL.person_merge_distance`` (see :func:`track_person`).
    """
    root = Path(src)
    source = str(root)
    rate = check_fps(fps, DEFAULT_FPS, source=source)
    if layout != "auto" and layout not in LAYOUTS:
        raise InputError(f"unknown layout {layout!r}; expected auto, {', '.join(LAYOUTS)}", source=source, field="layout")
    threshold = TOL.keypoint_confidence if min_confidence is None else min_confidence
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not 0 <= threshold <= 1:
        raise InputError(f"min_confidence must be a number from 0 to 1, got {threshold!r}", source=source,
                         field="min_confidence")
    reach = TOL.person_merge_distance if merge_distance is None else merge_distance
    files, file_notes = _frame_files(root)

    frames: list[list[np.ndarray]] = []
    K: int | None = None if layout == "auto" else len(LAYOUTS[layout])
    for f, path in enumerate(files):
        people = _read_people(path, f)
        for person in people:
            if K is None:
                K = len(person)
            if len(person) != K:
                expected = f"the {LAYOUT_TITLES[layout]} layout" if layout != "auto" else "the earlier frames"
                raise InputError(f"{len(person)} keypoints per person; {expected} have {K}",
                                 source=str(path), frame=f, field="pose_keypoints_2d")
            hidden = (person[:, 2] <= 0) | (person[:, 2] < threshold)
            person[hidden, :2] = np.nan
        frames.append(people)
    if K is None:
        raise InputError("nobody is detected in any frame", source=source, field="people")
    detections = [np.stack(p) if p else np.empty((0, K, 3)) for p in frames]

    notes: list[str] = []
    if layout == "auto":
        if K == 18:
            layout = "coco18"
            notes.append("layout detected: COCO-18 (18 keypoints)")
        else:
            layout, v25, v25b = detect_body25_variant(np.concatenate(detections))
            how = (f"{max(v25, v25b)} of {v25 + v25b} people agree" if v25 + v25b
                   else "no person shows the cues; assumed OpenPose's default, pass layout= to choose")
            notes.append(f"layout detected: {LAYOUT_TITLES[layout]} ({how})")
    names = LAYOUTS[layout]

    track = track_person(detections, merge_distance=reach)
    crowded = [f for f, d in enumerate(detections) if len(d) > 1]
    if crowded:
        notes.append(f"several people in {frame_list(crowded)}; followed the most confident person of the "
                     "first frame by nearest pose")
    nobody = [f for f in range(len(files)) if track.chosen[f] < 0]
    if nobody:
        notes.append(f"{frame_list(nobody)}: nobody detected")
    for f, joined in enumerate(track.merged):
        if joined:
            notes.append(f"frame {f}: merged {len(joined) + 1} detections of the followed person (split by OpenPose)")

    columns, unmapped, clash_notes = assign_markers(names, table_lookup(JOINTS))
    images: list[str | None] = [None] * len(files)
    if images_dir is not None:
        folder = Path(images_dir)
        if not folder.is_dir():
            raise InputError("folder does not exist", source=str(folder), field="images_dir")
        images = [_image_of(path, folder, f) for f, path in enumerate(files)]
    size = resolve_image_size([(f, p, None) for f, p in enumerate(images)], override=image_size, source=source)
    return make_result(source=source, names=names, columns=columns, values=track.poses[..., :2], image_size=size,
                       fps=rate, images=images, unmapped=unmapped,
                       notes=notes + clash_notes + file_notes
                       + ([f"no --fps given: assumed {rate:g} frames per second"] if fps is None else []))
