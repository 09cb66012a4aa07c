"""Level 2 on the shared real drawings: the share of limb-frames whose radius is measured (scanned or from a
box) rather than interpolated or a default (issue 16), with the one-sided scan and without it (the
baseline, measured in the same run).

Run:  python benchmarks/bench_radii.py [--data ../shared/data]

Each drawing is imported as a user would (Watercolor-Man in the artist's order and in file order,
AnimatedDrawings char1-char4), solved with levels points and volumes against CMU 07_03 (a walk) with the
camera estimated, and its volumes' radius sources counted.

Then the limb scan's half-widths beside widths measured by hand on Watercolor-Man (HAND below): the share
within 15 % of the hand value, and the scan's median ratio to it.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from dataclasses import replace
from pathlib import Path

from celproxy.commands.align import run_align
from celproxy.config import SETTINGS
from celproxy.io.drawing_json import allow_outside_images, write_drawing
from celproxy.io.images import read_frame_images
from celproxy.io.importers import IMPORTERS
from celproxy.pipeline import solve_proxy

DRAWINGS = [("Watercolor-Man (artist's order)", "charactergan", "drawn/charactergan/Watercolor-Man", {"order": "list"}),
            ("Watercolor-Man (file order)", "charactergan", "drawn/charactergan/Watercolor-Man", {"order": "file"})] + [
    (f"AnimatedDrawings char{i}", "animated-drawings", f"drawn/animated-drawings/characters/char{i}", {}) for i in range(1, 5)]
PRIOR = "mocap/cmu-cc/cmu_07_03_walk.bvh"

# Hand measurements (2026-12-15), Watercolor-Man as keyframed in keypoints.csv. For each limb A→B, the image
# sampled along the normal through t = 0.275 and t = 0.725 of the segment (the scan's mean station positions
# near A and near B), ±50 px at 4× nearest-pixel zoom, 6 px tall, with a tick every pixel's 5 px; the edges read
# by eye where the paint visibly ends (its faint halo left out); the full width halved, pixels. None: not
# measurable there (the arm over the shirt, the marker line beside the limb, the other leg merged with it).
N = None
HAND = {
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
}
#: keypoints.csv's joint names -> celproxy's markers
CG_NAMES = {"Head": "head"} | {f"{side}-{part}": p + m for side, p in (("Left", "l_"), ("Right", "r_"))
                               for part, m in (("Shoulder", "shoulder"), ("Elbow", "elbow"), ("Hand", "wrist"),
                                               ("Hip", "hip"), ("Knee", "knee"), ("Foot", "ankle"))}


def hand_comparison(data: Path) -> tuple[int, int, float]:
    """(limb-frames within 15 % of the hand width at every measured end, limb-frames, the median ratio scan /
    hand over the measured ends); a limb the scan refuses counts as outside."""
    import numpy as np
    from PIL import Image

    from celproxy.proxies.scan import scan_limbs

    folder = data / "drawn" / "charactergan" / "Watercolor-Man"
    with open(folder / "keypoints.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    ok, ratios = 0, []
    for frame in sorted({f for f, _ in HAND}):
        pts = {CG_NAMES[r[0]]: (float(r[1]), float(r[2])) for r in rows if r[3] == frame and r[0] in CG_NAMES}
        scans = {s.limb: s for s in scan_limbs(np.asarray(Image.open(folder / frame)), pts)}
        for (f, limb), hand in HAND.items():
            if f != frame:
                continue
            hw = scans[limb].half_widths if limb in scans else None
            pairs = [] if hw is None else [(w, h) for w, h in zip(hw, hand) if h is not None]
            ratios += [w / h for w, h in pairs]
            ok += bool(pairs) and all(abs(w - h) <= 0.15 * h for w, h in pairs)
    return ok, len(HAND), float(np.median(ratios))


def measured_share(drawing_file: Path, prior: Path, one_sided: bool) -> tuple[int, int]:
    settings = replace(SETTINGS, scan=replace(SETTINGS.scan, one_sided=one_sided))
    run = run_align(drawing_file, prior, weights=settings)
    seq = run.drawing
    images = read_frame_images(seq.images)
    masks = [None if m is None else (m[..., 0] if m.ndim == 3 else m) > 0 for m in read_frame_images(seq.segmentations)]
    res = solve_proxy(seq, run.alignment, levels=("points", "volumes"), images=images, masks=masks, settings=settings)
    src = [s for v in res.proxy.volumes for s in v.source]
    return sum(s in ("scan", "box") for s in src), len(src)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data")
    args = ap.parse_args()
    print(f"{'drawing':36s} {'one-sided scan':>16s} {'baseline':>16s}")
    with tempfile.TemporaryDirectory() as tmp, allow_outside_images():
        for title, fmt, rel, opts in DRAWINGS:
            seq = IMPORTERS[fmt](args.data / rel, **opts).sequence
            path = Path(tmp) / "drawing.json"
            write_drawing(seq, path)
            new = measured_share(path, args.data / PRIOR, True)
            old = measured_share(path, args.data / PRIOR, False)
            print(f"{title:36s} {new[0]:4d}/{new[1]:<4d} {100 * new[0] / new[1]:4.0f}%  "
                  f"{old[0]:4d}/{old[1]:<4d} {100 * old[0] / old[1]:4.0f}%")
    ok, n, ratio = hand_comparison(args.data)
    print(f"Watercolor-Man, scan beside the hand widths: {ok}/{n} limb-frames within 15 % ({100 * ok / n:.0f} %); "
          f"the scan's half-width is {ratio:.2f}x the hand's (median)")


if __name__ == "__main__":
    main()
