"""Limb widths measured by hand on the shared real drawings, by two measurers, and the level-2 scan beside
them (issue 16; ``benchmarks/bench_radii.py`` prints it).

Each limb A→B is cut across at the scan's mean station positions, t = 0.275 (near A) and t = 0.725 (near
B), along the normal n = (d_y, −d_x)/|d|, the left of A→B as displayed (the scan's convention).

- **Measurer 1** (2026-12-15/16, a celproxy session): strips sampled along the normal at 4× nearest-pixel
  zoom, a tick every pixel; the edges read by eye where the paint visibly ends (its faint halo left out;
  line art: the middle of the outline stroke on each side; char3, filled: where the figure ends, paint or
  its pencil outline), the full width halved. Values: half-widths in pixels, (near A, near B).
- **Measurer 2** (2026-12-15, a helper given only the strips, blind to the scan and to measurer 1): the
  image resampled along the cut (16× for Watercolor-Man, 6× for the characters, 3× for torsos) beneath a
  crop showing the limb's axis and the cut; each edge's signed offset along n read by eye to 0.5 px, the
  same rules per style (char3: the pencil outline, where it differs from the paint). Values: (lo, hi)
  per end, pixels, lo on the −n side; the half-width is (hi − lo)/2.

None: not measurable there (the station on a cuff line, a fist, a shoulder line; hidden or merged with
another part with no visible boundary). The measurers differ between themselves by more than 15 % at a
fifth of the ends both measured (at 4-6 px half-widths, 15 % is under a pixel), so the scan is also
compared with the ends where the two agree (within 15 % of each other; their mean).

Arrays in, dicts out; no files are read here except by :func:`scan_hand_limbs`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["HAND_1", "HAND_2", "WATERCOLOR_FRAMES", "half_widths_2", "scan_hand_limbs",
           "HandAgreement", "hand_agreement"]

N = None
#: Measurer 1: half-widths (near A, near B), pixels; Watercolor-Man frames by file name, AnimatedDrawings
#: characters by folder (its one drawing, its char_cfg.yaml joints).
HAND_1: dict[tuple[str, str], tuple[float | None, float | None]] = {
    ("0010.jpg", "l_upper_arm"): (N, 8.0), ("0010.jpg", "l_forearm"): (7.5, N), ("0010.jpg", "r_upper_arm"): (N, 6.5),
    ("0010.jpg", "r_forearm"): (6.0, N), ("0010.jpg", "l_thigh"): (N, 12.0), ("0010.jpg", "l_shin"): (10.5, 4.5),
    ("0010.jpg", "r_thigh"): (10.5, 10.5), ("0010.jpg", "r_shin"): (9.5, 5.0),
    ("0030.jpg", "l_upper_arm"): (N, 6.0), ("0030.jpg", "l_forearm"): (5.5, N), ("0030.jpg", "r_forearm"): (7.5, N),
    ("0030.jpg", "l_thigh"): (N, 13.5), ("0030.jpg", "l_shin"): (11.0, 4.5), ("0030.jpg", "r_thigh"): (10.5, 10.5),
    ("0030.jpg", "r_shin"): (7.5, 4.5),
    ("0040.jpg", "l_upper_arm"): (7.0, 6.0), ("0040.jpg", "r_forearm"): (5.0, N), ("0040.jpg", "l_thigh"): (N, 11.0),
    ("0040.jpg", "l_shin"): (10.0, 4.0), ("0040.jpg", "r_thigh"): (N, 12.0), ("0040.jpg", "r_shin"): (10.0, 4.0),
    ("0050.jpg", "l_thigh"): (N, 10.0), ("0050.jpg", "l_shin"): (9.5, 4.0), ("0050.jpg", "r_thigh"): (8.5, 9.0),
    ("0050.jpg", "r_shin"): (9.0, 4.5),
    ("0070.jpg", "l_thigh"): (9.5, 10.0), ("0070.jpg", "l_shin"): (12.5, 4.0), ("0070.jpg", "r_thigh"): (9.5, 10.0),
    ("0070.jpg", "r_shin"): (N, 4.0),
    ("0090.jpg", "l_upper_arm"): (N, 7.0), ("0090.jpg", "l_thigh"): (11.5, 14.0), ("0090.jpg", "l_shin"): (13.0, 9.5),
    ("0090.jpg", "r_thigh"): (12.0, 14.0), ("0090.jpg", "r_shin"): (10.0, 4.5),
    ("char1", "torso"): (121.5, N), ("char1", "l_upper_arm"): (38.2, 42.5), ("char1", "l_forearm"): (36.8, N),
    ("char1", "r_upper_arm"): (36.8, 37.8), ("char1", "r_forearm"): (38.5, N), ("char1", "l_thigh"): (48.8, 51.8),
    ("char1", "l_shin"): (41.0, N), ("char1", "r_thigh"): (42.0, 52.5), ("char1", "r_shin"): (50.0, N),
    ("char2", "torso"): (33.5, 9.0), ("char2", "l_upper_arm"): (6.0, 4.0), ("char2", "l_forearm"): (2.5, N),
    ("char2", "r_upper_arm"): (7.0, 5.8), ("char2", "l_shin"): (5.8, N), ("char2", "r_shin"): (3.5, 4.0),
    ("char3", "torso"): (122.5, 96.5), ("char3", "l_upper_arm"): (14.5, 17.5), ("char3", "l_forearm"): (13.5, 11.0),
    ("char3", "r_upper_arm"): (16.5, 18.0), ("char3", "r_forearm"): (20.5, 22.0), ("char3", "l_thigh"): (16.0, 16.5),
    ("char3", "l_shin"): (18.0, 16.0), ("char3", "r_thigh"): (15.0, 17.0), ("char3", "r_shin"): (18.0, N),
    ("char4", "torso"): (28.5, N),
}
#: Measurer 2: the edges ((lo, hi) near A, (lo, hi) near B), signed pixels along n; the same limb-frames.
HAND_2: dict[tuple[str, str], tuple[tuple[float | None, float | None], tuple[float | None, float | None]]] = {
    ("0010.jpg", "l_upper_arm"): ((-7, 2), (-7.5, 4)),
    ("0010.jpg", "l_forearm"): ((-10.5, 1), (-10.5, -0.5)),
    ("0010.jpg", "r_upper_arm"): ((N, 3), (-7.5, 2)),
    ("0010.jpg", "r_forearm"): ((-7, 1.5), (N, N)),
    ("0010.jpg", "l_thigh"): ((-3.5, 13.5), (-7.5, 15)),
    ("0010.jpg", "l_shin"): ((-8, 12), (-4, 4)),
    ("0010.jpg", "r_thigh"): ((-6.5, 13), (-8.5, 13.5)),
    ("0010.jpg", "r_shin"): ((-9, 10), (-5, 4)),
    ("0030.jpg", "l_upper_arm"): ((-7, 2), (-7, 3.5)),
    ("0030.jpg", "l_forearm"): ((-9, 1), (-8.5, 0)),
    ("0030.jpg", "r_forearm"): ((-8, N), (N, N)),
    ("0030.jpg", "l_thigh"): ((-8.5, 13.5), (-11.5, 15)),
    ("0030.jpg", "l_shin"): ((-12.5, 9), (-5, 4)),
    ("0030.jpg", "r_thigh"): ((-9, 11), (-8.5, 12.5)),
    ("0030.jpg", "r_shin"): ((-8, 10), (-4.5, 4.5)),
    ("0040.jpg", "l_upper_arm"): ((-7, 3), (-9, 3.5)),
    ("0040.jpg", "r_forearm"): ((N, N), (-5, 2)),
    ("0040.jpg", "l_thigh"): ((-8, N), (-8.5, 13.5)),
    ("0040.jpg", "l_shin"): ((-9, 10), (-4, 4.5)),
    ("0040.jpg", "r_thigh"): ((-9.5, 14), (-9.5, 14)),
    ("0040.jpg", "r_shin"): ((-10.5, 10.5), (-3.5, 4.5)),
    ("0050.jpg", "l_thigh"): ((-4, 12), (-8.5, 12)),
    ("0050.jpg", "l_shin"): ((-9, 9), (-3.5, 4.5)),
    ("0050.jpg", "r_thigh"): ((-7, 11.5), (-6, 12)),
    ("0050.jpg", "r_shin"): ((-5.5, 12), (-2.5, 6)),
    ("0070.jpg", "l_thigh"): ((N, 10), (N, 10)),
    ("0070.jpg", "l_shin"): ((N, 8), (-4.5, 3)),
    ("0070.jpg", "r_thigh"): ((-7.5, N), (-6.5, N)),
    ("0070.jpg", "r_shin"): ((-7, N), (-4, 4)),
    ("0090.jpg", "l_upper_arm"): ((-7.5, 1.5), (-8.5, 3.5)),
    ("0090.jpg", "l_thigh"): ((N, 10), (N, 13)),
    ("0090.jpg", "l_shin"): ((N, 9), (N, N)),
    ("0090.jpg", "r_thigh"): ((-8.5, 14.5), (-8, 15)),
    ("0090.jpg", "r_shin"): ((-9, 10.5), (-3.5, 4.5)),
    ("char1", "torso"): ((-117, 125.5), (N, N)),
    ("char1", "l_upper_arm"): ((-44.5, 39.5), (-42, 42)),
    ("char1", "l_forearm"): ((-37.5, 35.5), (-22, 17)),
    ("char1", "r_upper_arm"): ((-38, 36), (-36, 37.5)),
    ("char1", "r_forearm"): ((-36.5, 39), (N, 35)),
    ("char1", "l_thigh"): ((-44.5, 55), (-46, 57.5)),
    ("char1", "l_shin"): ((-37, 43), (N, N)),
    ("char1", "r_thigh"): ((-38.5, 48.5), (-47.5, 57)),
    ("char1", "r_shin"): ((-45, 55), (-35.5, N)),
    ("char2", "torso"): ((-31.5, 34), (-7, 11.5)),
    ("char2", "l_upper_arm"): ((-7, 5), (-6.5, 2)),
    ("char2", "l_forearm"): ((-5.5, 1), (-1, 2)),
    ("char2", "r_upper_arm"): ((-7.5, 8), (-5, 5)),
    ("char2", "l_shin"): ((-4.5, 3.5), (-3.5, 1)),
    ("char2", "r_shin"): ((-6, 1.5), (-2.5, 2.5)),
    ("char3", "torso"): ((-124, 117), (-98.5, 96)),
    ("char3", "l_upper_arm"): ((-22.5, 0.5), (-22, 3)),
    ("char3", "l_forearm"): ((-15.5, 3), (-9, 5.5)),
    ("char3", "r_upper_arm"): ((-7, 23), (-8, 24.5)),
    ("char3", "r_forearm"): ((-9.5, 27.5), (-12, 23)),
    ("char3", "l_thigh"): ((-17, 11), (-17.5, 15)),
    ("char3", "l_shin"): ((-18, 14.5), (-14, 16)),
    ("char3", "r_thigh"): ((-18, 11), (-19, 10.5)),
    ("char3", "r_shin"): ((-20.5, 15.5), (N, N)),
    ("char4", "torso"): ((-36.5, 19), (-12.5, 8.5)),
}
#: The Watercolor-Man frames measured.
WATERCOLOR_FRAMES = tuple(sorted({f for f, _ in HAND_1 if f.endswith(".jpg")}))
#: Within this fraction of a hand width counts as agreeing (the issue's 15 %).
TOLERANCE = 0.15


def half_widths_2(key: tuple[str, str]) -> tuple[float | None, float | None]:
    """Measurer 2's half-widths (near A, near B), pixels: (hi − lo)/2 where both edges were read."""
    return tuple(None if lo is None or hi is None else 0.5 * (hi - lo) for lo, hi in HAND_2[key])  # type: ignore[return-value]


def scan_hand_limbs(data_dir: Path, settings=None) -> dict[tuple[str, str], object]:
    """{(drawing, limb): LimbScan} for the hand-measured limb-frames, the scan as the pipeline runs it
    (Watercolor-Man's keypoints.csv joints; the characters' char_cfg.yaml joints and segmentation
    masks)."""
    from ..config import SCAN_SETTINGS
    from ..io.images import read_frame_images
    from ..io.importers import IMPORTERS
    from ..proxies.scan import scan_limbs

    settings = SCAN_SETTINGS if settings is None else settings
    data_dir = Path(data_dir)
    # keypoints.csv as imported (every keypoint frame); its Torso joint (the importer's spine, midway
    # between shoulders and hips) left out: the hand widths were read on the limbs of the other joints
    seq = IMPORTERS["charactergan"](data_dir / "drawn" / "charactergan" / "Watercolor-Man", order="file").sequence
    frame_of = {Path(p).name: i for i, p in enumerate(seq.images)}
    out = {}
    for frame in WATERCOLOR_FRAMES:
        i = frame_of[frame]
        pts = {m: seq.points[i, j] for j, m in enumerate(seq.markers)
               if m != "spine" and np.isfinite(seq.points[i, j]).all()}
        (image,) = read_frame_images([seq.images[i]])
        out.update({(frame, s.limb): s for s in scan_limbs(image, pts, settings=settings)})
    for key in sorted({c for c, _ in HAND_1 if not c.endswith(".jpg")}):
        seq = IMPORTERS["animated-drawings"](data_dir / "drawn" / "animated-drawings" / "characters" / key).sequence
        (image,), (mask,) = read_frame_images(seq.images), read_frame_images(seq.segmentations)
        pts = {m: seq.points[0, j] for j, m in enumerate(seq.markers) if np.isfinite(seq.points[0, j]).all()}
        mask = (mask[..., 0] if mask.ndim == 3 else mask) > 0
        out.update({(key, s.limb): s for s in scan_limbs(image, pts, mask=mask, settings=settings)})
    return out


@dataclass(frozen=True)
class HandAgreement:
    """The scan beside the hand widths. Each count is (within 15 %, out of), over limb-frames (a limb-frame
    agrees when the scan is within 15 % at every end measured; a limb the scan refuses does not) or ends.

    by_measurer : {1: ..., 2: ...} limb-frames against each measurer alone, with per drawing ``drawings``
    measurers : ends both measured where they agree with each other (the measurement's own spread)
    consensus_ends, consensus_limbs : where the two agree, the scan against their mean
    ratio : the scan's median half-width over the consensus'
    """

    by_measurer: dict[int, tuple[int, int]]
    drawings: dict[int, dict[str, tuple[int, int]]]
    measurers: tuple[int, int]
    consensus_ends: tuple[int, int]
    consensus_limbs: tuple[int, int]
    ratio: float


def _near(w: float | None, h: float) -> bool:
    return w is not None and abs(w - h) <= TOLERANCE * h


def hand_agreement(scans: dict) -> HandAgreement:
    """The counts of :class:`HandAgreement` for ``scans`` ({(drawing, limb): LimbScan})."""
    def widths(key):
        s = scans.get(key)
        return (None, None) if s is None or s.half_widths is None else s.half_widths

    by: dict[int, list[int]] = {1: [0, 0], 2: [0, 0]}
    drawings: dict[int, dict[str, list[int]]] = {1: {}, 2: {}}
    pair = [0, 0]
    ends = [0, 0]
    limbs = [0, 0]
    ratios = []
    for key in HAND_1:
        w = widths(key)
        name = "Watercolor-Man" if key[0].endswith(".jpg") else key[0]
        for m, hand in ((1, HAND_1[key]), (2, half_widths_2(key))):
            measured = [(wi, h) for wi, h in zip(w, hand) if h is not None]
            if measured:
                ok = all(_near(wi, h) for wi, h in measured)
                by[m][0] += ok
                by[m][1] += 1
                d = drawings[m].setdefault(name, [0, 0])
                d[0] += ok
                d[1] += 1
        agreed = []
        for wi, h1, h2 in zip(w, HAND_1[key], half_widths_2(key)):
            if h1 is None or h2 is None:
                continue
            pair[1] += 1
            if abs(h1 - h2) <= TOLERANCE * max(h1, h2):
                pair[0] += 1
                agreed.append((wi, 0.5 * (h1 + h2)))
        for wi, c in agreed:
            ends[0] += _near(wi, c)
            ends[1] += 1
            if wi is not None:
                ratios.append(wi / c)
        if agreed:
            limbs[0] += all(_near(wi, c) for wi, c in agreed)
            limbs[1] += 1
    return HandAgreement({m: tuple(v) for m, v in by.items()},
                         {m: {k: tuple(v) for k, v in d.items()} for m, d in drawings.items()},
                         tuple(pair), tuple(ends), tuple(limbs), float(np.median(ratios)) if ratios else float("nan"))
