"""A drawn sequence: per-frame 2D virtual markers on the drawings (paper §3.1)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .markers import LIMBS, check_marker_names

__all__ = ["DrawnSequence", "Suggestions", "SUGGESTION_SOURCES", "LIMB_NAMES", "DERIVED_MARKERS", "with_derived_markers"]

LIMB_NAMES: tuple[str, ...] = tuple(l.name for l in LIMBS)


#: Where a suggested (not yet confirmed) marker came from, by code: 1 the drawn keyframes interpolated,
#: 2 the fitted prior's projection (displaced to the keyframes), 3 tracked in the images from a keyframe.
SUGGESTION_SOURCES: tuple[str, ...] = ("", "interpolated", "prior", "tracked")


@dataclass(frozen=True, eq=False)
class Suggestions:
    """Markers suggested by ``celproxy propagate`` and not yet confirmed by the user.

    points : (F, M, 2) float, pixels, NaN where there is no suggestion. source : (F, M) int, an index of
    :data:`SUGGESTION_SOURCES` (0 where there is none). confidence : (F, M) float in [0, 1].
    """

    points: np.ndarray
    source: np.ndarray
    confidence: np.ndarray

    def __post_init__(self) -> None:
        pts = np.array(self.points, dtype=float)
        F, M = pts.shape[:2]
        src = np.array(self.source, dtype=np.int8).reshape(F, M)
        conf = np.clip(np.nan_to_num(np.array(self.confidence, dtype=float).reshape(F, M)), 0.0, 1.0)
        none = np.isnan(pts).any(axis=-1)
        pts[none] = np.nan
        src[none] = 0
        conf[none] = 0.0
        if ((src < 0) | (src >= len(SUGGESTION_SOURCES)) | (~none & (src == 0))).any():
            raise ValueError(f"Suggestions: each suggestion needs a source, one of {', '.join(SUGGESTION_SOURCES[1:])}")
        for a in (pts, src, conf):
            a.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "source", src)
        object.__setattr__(self, "confidence", conf)

    @property
    def present(self) -> np.ndarray:
        """(F, M) bool: where there is a suggestion."""
        return self.source > 0


@dataclass(frozen=True, eq=False)
class DrawnSequence:
    """The 2D input: markers drawn on each frame.

    Attributes
    ----------
    markers : tuple of str, (M,)
        Canonical marker names, in column order.
    points : (F, M, 2) float, pixels
        Marker positions, origin at the image's top-left, x right, y down. NaN where the marker is
        not visible in that frame.
    image_size : (int, int)
        (width, height) in pixels.
    fps : float
        Drawing frame rate (frames per second).
    images : tuple of (str or None), (F,)
        Path of each frame's image, or None.
    boxes : dict of str → (F, 4, 2) float, pixels
        Per limb, the quadrilateral p1 p2 p3 p4 around the drawn limb (p1, p4 at the limb's first
        marker; p2, p3 at its second). NaN in frames where none is given.
    segmentations : tuple of (str or None), (F,)
        Path of each frame's body-part segmentation (or figure mask) image, or None.
    suggested : Suggestions or None
        Markers suggested and not yet confirmed (``celproxy propagate``); ``points`` holds the
        confirmed ones only. A suggestion where a point is confirmed is dropped.
    """

    markers: tuple[str, ...]
    points: np.ndarray
    image_size: tuple[int, int]
    fps: float
    images: tuple[str | None, ...] = ()
    boxes: dict[str, np.ndarray] = field(default_factory=dict)
    segmentations: tuple[str | None, ...] = ()
    suggested: Suggestions | None = None

    def __post_init__(self) -> None:
        markers = check_marker_names(self.markers)
        pts = np.array(self.points, dtype=float)
        if pts.ndim != 3 or pts.shape[1:] != (len(markers), 2):
            raise ValueError(f"DrawnSequence: points must be (F, {len(markers)}, 2); got {pts.shape}")
        F = pts.shape[0]
        if F == 0:
            raise ValueError("DrawnSequence: the sequence has no frames")
        if np.isinf(pts).any():
            raise ValueError("DrawnSequence: points must be finite (NaN marks a missing marker)")
        pts[np.isnan(pts).any(axis=-1)] = np.nan
        w, h = (int(v) for v in self.image_size)
        if w <= 0 or h <= 0:
            raise ValueError(f"DrawnSequence: image_size must be positive, got {self.image_size}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"DrawnSequence: fps must be positive, got {self.fps}")
        images = tuple(self.images) if self.images else (None,) * F
        segs = tuple(self.segmentations) if self.segmentations else (None,) * F
        if len(images) != F or len(segs) != F:
            raise ValueError(f"DrawnSequence: images and segmentations need one entry per frame ({F})")
        boxes = {}
        for name, b in self.boxes.items():
            if name not in LIMB_NAMES:
                raise ValueError(f"DrawnSequence: unknown limb {name!r}; expected one of {', '.join(LIMB_NAMES)}")
            b = np.array(b, dtype=float)
            if b.shape != (F, 4, 2):
                raise ValueError(f"DrawnSequence: boxes[{name!r}] must be ({F}, 4, 2); got {b.shape}")
            b.setflags(write=False)
            boxes[name] = b
        sug = self.suggested
        if sug is not None:
            if sug.points.shape != pts.shape:
                raise ValueError(f"DrawnSequence: suggested points must be {pts.shape}; got {sug.points.shape}")
            confirmed = ~np.isnan(pts[..., 0])
            if (sug.present & confirmed).any() or not sug.present.any():
                keep = sug.present & ~confirmed
                sug = Suggestions(np.where(keep[..., None], sug.points, np.nan), np.where(keep, sug.source, 0),
                                  np.where(keep, sug.confidence, 0.0))
            if not sug.present.any():
                sug = None
        pts.setflags(write=False)
        object.__setattr__(self, "suggested", sug)
        object.__setattr__(self, "markers", markers)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "image_size", (w, h))
        object.__setattr__(self, "fps", float(self.fps))
        object.__setattr__(self, "images", images)
        object.__setattr__(self, "segmentations", segs)
        object.__setattr__(self, "boxes", boxes)

    @property
    def n_frames(self) -> int:
        return self.points.shape[0]

    @property
    def visible(self) -> np.ndarray:
        """(F, M) bool: True where the marker is drawn in that frame."""
        return ~np.isnan(self.points[..., 0])

    def column(self, marker: str) -> int:
        return self.markers.index(marker)

    def keyframes(self, keys) -> DrawnSequence:
        """The frames ``keys`` (sorted indices) as a sequence of their own, at the frame rate of their
        median spacing (how a fit to the keyframes alone sees them); no boxes, no suggestions."""
        keys = np.asarray(keys, int)
        step = float(np.median(np.diff(keys))) if len(keys) > 1 else 1.0
        return DrawnSequence(self.markers, self.points[keys], self.image_size, self.fps / step,
                             tuple(self.images[k] for k in keys), {}, tuple(self.segmentations[k] for k in keys))

    def with_suggestions(self) -> DrawnSequence:
        """The sequence with its suggested markers taken as drawn (what the solving commands use unless
        told ``--confirmed-only``); itself when it has none."""
        if self.suggested is None:
            return self
        return replace(self, points=np.where(self.suggested.present[..., None], self.suggested.points, self.points),
                       suggested=None)

    def confirmed_only(self) -> DrawnSequence:
        """The sequence without its suggestions."""
        if self.suggested is None:
            return self
        return replace(self, suggested=None)

    def visibility_counts(self) -> dict[str, int]:
        """Number of frames each marker is visible in."""
        vis = self.visible.sum(axis=0)
        return {m: int(v) for m, v in zip(self.markers, vis)}


#: Markers a drawing may lack that its others define (the canonical definition, METHOD.md §2): the
#: pelvis between the hips, the neck between the shoulders. Everything else a proxy needs and the drawing
#: lacks comes from the registered prior in 3D, as level 1 does for gaps.
DERIVED_MARKERS: dict[str, tuple[str, str]] = {"pelvis": ("l_hip", "r_hip"), "neck": ("l_shoulder", "r_shoulder")}


def with_derived_markers(seq: DrawnSequence) -> tuple[DrawnSequence, dict[str, tuple[str, str]]]:
    """The drawing with the markers of :data:`DERIVED_MARKERS` it lacks added, where both of their markers
    are drawn (the midpoint, per frame; NaN where either is missing).

    Returns (the drawing, {derived marker: the two markers it was made from}); the drawing itself when
    nothing could be derived.
    """
    extra = {m: pair for m, pair in DERIVED_MARKERS.items()
             if m not in seq.markers and all(p in seq.markers for p in pair)}
    if not extra:
        return seq, {}
    cols = [np.mean([seq.points[:, seq.column(p)] for p in pair], axis=0) for pair in extra.values()]
    points = np.concatenate([seq.points, np.stack(cols, axis=1)], axis=1)
    sug = seq.suggested
    if sug is not None:
        n = len(extra)
        F = seq.n_frames
        sug = Suggestions(np.concatenate([sug.points, np.full((F, n, 2), np.nan)], axis=1),
                          np.concatenate([sug.source, np.zeros((F, n), np.int8)], axis=1),
                          np.concatenate([sug.confidence, np.zeros((F, n))], axis=1))
    return DrawnSequence(seq.markers + tuple(extra), points, seq.image_size, seq.fps, seq.images, seq.boxes,
                         seq.segmentations, sug), extra
