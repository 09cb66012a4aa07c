"""Level 2 on the shared real drawings: the share of limb-frames whose radius is measured (scanned or from a
box) rather than interpolated or a default (issue 16), with the one-sided scan and without it (the
baseline, measured in the same run).

Run:  python benchmarks/bench_radii.py [--data ../shared/data]

Each drawing is imported as a user would (Watercolor-Man in the artist's order and in file order,
AnimatedDrawings char1-char4), solved with levels points and volumes against CMU 07_03 (a walk) with the
camera estimated, and its volumes' radius sources counted.

Then the limb scan's half-widths beside widths measured by hand on Watercolor-Man (HAND below) and on
char1-char4 (HAND_CHARACTERS; measured after the scan's settings were chosen on Watercolor-Man): the share
within 15 % of the hand value, and the scan's median ratio to it. Last, the bundled sample, synthetic line art
whose radii are known: the share measured and the scan's ratio to the truth.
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
# Hand measurements (2026-12-16), AnimatedDrawings char1-char4 (one drawing each, its char_cfg.yaml joints), read
# the same way on strips across each limb at t = 0.275 and 0.725 (±75 px, ±160 px for the torso; 3-4x zoom, a
# tick every 5 px), the full width halved. Line art (char1, char2, char4): from the middle of the outline stroke
# on one side to its middle on the other (char1's marker stroke is about 15 px wide). Filled (char3): where the
# figure ends, paint or its pencil outline. None: the station lies along a stroke (a shoulder line, a fist, a
# foot), the limb is drawn as one line, or it is hidden (char2's thighs under the skirt).
HAND_CHARACTERS = {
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
#: keypoints.csv's joint names -> celproxy's markers
CG_NAMES = {"Head": "head"} | {f"{side}-{part}": p + m for side, p in (("Left", "l_"), ("Right", "r_"))
                               for part, m in (("Shoulder", "shoulder"), ("Elbow", "elbow"), ("Hand", "wrist"),
                                               ("Hip", "hip"), ("Knee", "knee"), ("Foot", "ankle"))}


def _agreement(scans: dict, hand: dict, key) -> list[tuple[bool, list[float]]]:
    """Per hand-measured limb of one drawing: (within 15 % of the hand width at every measured end, the
    ratios scan / hand there); a limb the scan refuses counts as outside."""
    out = []
    for k, widths in hand.items():
        if k[0] != key:
            continue
        s = scans.get(k[1])
        hw = None if s is None else s.half_widths
        pairs = [] if hw is None else [(w, h) for w, h in zip(hw, widths) if h is not None]
        out.append((bool(pairs) and all(abs(w - h) <= 0.15 * h for w, h in pairs), [w / h for w, h in pairs]))
    return out


def hand_comparison(data: Path) -> dict[str, list[tuple[bool, list[float]]]]:
    """{drawing: [(within 15 %, ratios)] per hand-measured limb-frame}: the scan as the pipeline runs it
    (with the segmentation mask where the drawing has one)."""
    import numpy as np

    from celproxy.io.images import read_frame_images
    from celproxy.proxies.scan import scan_limbs

    folder = data / "drawn" / "charactergan" / "Watercolor-Man"
    with open(folder / "keypoints.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    out: dict[str, list] = {"Watercolor-Man": []}
    for frame in sorted({f for f, _ in HAND}):
        pts = {CG_NAMES[r[0]]: (float(r[1]), float(r[2])) for r in rows if r[3] == frame and r[0] in CG_NAMES}
        (image,) = read_frame_images([folder / frame])
        out["Watercolor-Man"] += _agreement({s.limb: s for s in scan_limbs(image, pts)}, HAND, frame)
    for key in sorted({c for c, _ in HAND_CHARACTERS}):
        seq = IMPORTERS["animated-drawings"](data / "drawn" / "animated-drawings" / "characters" / key).sequence
        (image,), (mask,) = read_frame_images(seq.images), read_frame_images(seq.segmentations)
        pts = {m: seq.points[0, j] for j, m in enumerate(seq.markers) if np.isfinite(seq.points[0, j]).all()}
        scans = {s.limb: s for s in scan_limbs(image, pts, mask=(mask[..., 0] if mask.ndim == 3 else mask) > 0)}
        out[key] = _agreement(scans, HAND_CHARACTERS, key)
    return out


def sample_truth() -> tuple[int, int, list[float]]:
    """The bundled sample (synthetic line art of CMU 12_01, whose limbs are drawn at known radii, outline
    centred on the contour): (limb-frames measured, limb-frames scanned, the scan's half-width over the
    true one at each measured end)."""
    import numpy as np

    from celproxy.commands.demo import sample_dir
    from celproxy.core.markers import LIMBS
    from celproxy.io.camera_json import read_camera
    from celproxy.io.drawing_json import read_drawing
    from celproxy.io.truth_json import read_truth
    from celproxy.proxies.scan import scan_limbs
    from celproxy.synth import LIMB_RADII

    root = sample_dir()
    seq = read_drawing(root / "drawing.json")
    images = read_frame_images(seq.images)
    truth = read_truth(root / "truth.json")
    focal = read_camera(root / "camera.json", n_frames=seq.n_frames).frames(seq.n_frames).K[:, 0, 0]
    limbs = {lb.name: lb for lb in LIMBS}
    measured = scanned = 0
    ratios = []
    for i in range(seq.n_frames):
        pts = {m: seq.points[i, k] for k, m in enumerate(seq.markers) if np.isfinite(seq.points[i, k]).all()}
        for sc in scan_limbs(images[i], pts):
            if sc.limb not in LIMB_RADII:
                continue
            scanned += 1
            if sc.half_widths is None:
                continue
            measured += 1
            lb = limbs[sc.limb]
            ra, rb = (focal[i] * r / truth["depth"][i, truth["markers"].index(m)]
                      for r, m in zip(LIMB_RADII[sc.limb], (lb.start, lb.end)))
            ratios += [w / (ra + t * (rb - ra)) for t, w in zip(sc.stations, sc.half_widths)]
    return measured, scanned, ratios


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
    import numpy as np

    print("\nThe scan beside the widths measured by hand: limb-frames within 15 % at every measured end, and the "
          "scan's half-width over the hand's (median over the ends)")
    every = []
    for key, rows in hand_comparison(args.data).items():
        every += rows
        ok, ratios = sum(r[0] for r in rows), [x for r in rows for x in r[1]]
        print(f"  {key:16s} {ok:3d}/{len(rows):<3d} ({100 * ok / len(rows):3.0f} %)  {np.median(ratios):.2f}x")
    ok, ratios = sum(r[0] for r in every), [x for r in every for x in r[1]]
    print(f"  {'all':16s} {ok:3d}/{len(every):<3d} ({100 * ok / len(every):3.0f} %)  {np.median(ratios):.2f}x")
    measured, scanned, ratios = sample_truth()
    r = np.array(ratios)
    print(f"\nThe bundled sample (synthetic line art, true radii known): {measured}/{scanned} limb-frames measured; "
          f"at {100 * np.mean(np.abs(r - 1) <= 0.15):.0f} % of the measured ends within 15 % of the true half-width, "
          f"{np.median(r):.2f}x it (median; 10th-90th percentile {np.percentile(r, 10):.2f}-{np.percentile(r, 90):.2f}x)")


if __name__ == "__main__":
    main()
