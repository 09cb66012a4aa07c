"""Level 2 on the shared real drawings: the share of limb-frames whose radius is measured (scanned or from a
box) rather than interpolated or a default (issue 16), with the one-sided scan and without it (the
baseline, measured in the same run).

Run:  python benchmarks/bench_radii.py [--data ../shared/data]

Each drawing is imported as a user would (Watercolor-Man in the artist's order and in file order,
AnimatedDrawings char1-char4), solved with levels points and volumes against CMU 07_03 (a walk) with the
camera estimated, and its volumes' radius sources counted.

Then the limb scan's half-widths beside widths measured by hand on Watercolor-Man and on char1-char4, by
two measurers (celproxy.evaluate.widths: the second blind to the scan and to the first): the share of
limb-frames within 15 % of each, how often the two agree with each other, and the scan against their mean
where they agree. Last, the bundled sample, synthetic line art
whose radii are known: the share measured and the scan's ratio to the truth.
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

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

def sample_truth() -> tuple[int, int, list[float]]:
    """The bundled sample (synthetic line art of CMU 12_01, whose limbs are drawn at known radii, outline
    centred on the contour): (limb-frames measured, limb-frames scanned, the scan's half-width over the
    true one at each measured end)."""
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


def measured_share(drawing_file: Path, prior: Path, one_sided: bool) -> tuple[int, int, int]:
    """(limb-frames measured: scanned or from a box, limb-frames, limb-frames measured at one end and
    borrowed at the other)."""
    settings = replace(SETTINGS, scan=replace(SETTINGS.scan, one_sided=one_sided))
    run = run_align(drawing_file, prior, weights=settings)
    seq = run.drawing
    images = read_frame_images(seq.images)
    masks = [None if m is None else (m[..., 0] if m.ndim == 3 else m) > 0 for m in read_frame_images(seq.segmentations)]
    res = solve_proxy(seq, run.alignment, levels=("points", "volumes"), images=images, masks=masks, settings=settings)
    src = [s for v in res.proxy.volumes for s in v.source]
    return sum(s in ("scan", "box") for s in src), len(src), src.count("borrowed")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data")
    args = ap.parse_args()
    print(f"{'drawing':36s} {'one-sided scan':>16s} {'baseline':>16s}")
    chars = np.zeros((2, 2), int)  # (one-sided, baseline) × (measured, limb-frames) over char1-char4
    with tempfile.TemporaryDirectory() as tmp, allow_outside_images():
        for title, fmt, rel, opts in DRAWINGS:
            seq = IMPORTERS[fmt](args.data / rel, **opts).sequence
            path = Path(tmp) / "drawing.json"
            write_drawing(seq, path)
            new = measured_share(path, args.data / PRIOR, True)
            old = measured_share(path, args.data / PRIOR, False)
            print(f"{title:36s} {new[0]:4d}/{new[1]:<4d} {100 * new[0] / new[1]:4.0f}%  "
                  f"{old[0]:4d}/{old[1]:<4d} {100 * old[0] / old[1]:4.0f}%"
                  + (f"   (one-sided scan: {new[2]} more measured at one end, the other borrowed)" if new[2] else ""))
            if fmt == "animated-drawings":
                chars += [new[:2], old[:2]]
    # each AnimatedDrawings character is one frame of 9 limbs: the share is counted over the four together
    print(f"{'AnimatedDrawings char1-char4 together':36s} {chars[0, 0]:4d}/{chars[0, 1]:<4d} "
          f"{100 * chars[0, 0] / chars[0, 1]:4.0f}%  {chars[1, 0]:4d}/{chars[1, 1]:<4d} {100 * chars[1, 0] / chars[1, 1]:4.0f}%")
    from celproxy.evaluate.widths import hand_agreement, scan_hand_limbs

    agreement = hand_agreement(scan_hand_limbs(args.data))
    print("\nThe scan beside the widths measured by hand: limb-frames within 15 % at every measured end")
    for m, (ok, n) in agreement.by_measurer.items():
        per = ", ".join(f"{k} {a}/{b}" for k, (a, b) in agreement.drawings[m].items())
        print(f"  measurer {m}: {ok:3d}/{n:<3d} ({100 * ok / n:3.0f} %)   {per}")
    ok, n = agreement.measurers
    print(f"  the two measurers within 15 % of each other: {ok}/{n} ends ({100 * ok / n:.0f} %)")
    (e_ok, e_n), (l_ok, l_n) = agreement.consensus_ends, agreement.consensus_limbs
    print(f"  where they agree, the scan within 15 % of their mean: {e_ok}/{e_n} ends ({100 * e_ok / e_n:.0f} %), "
          f"{l_ok}/{l_n} limb-frames ({100 * l_ok / l_n:.0f} %); scan/hand {agreement.ratio:.2f}x (median)")
    measured, scanned, ratios = sample_truth()
    r = np.array(ratios)
    print(f"\nThe bundled sample (synthetic line art, true radii known): {measured}/{scanned} limb-frames measured; "
          f"at {100 * np.mean(np.abs(r - 1) <= 0.15):.0f} % of the measured ends within 15 % of the true half-width, "
          f"{np.median(r):.2f}x it (median; 10th-90th percentile {np.percentile(r, 10):.2f}-{np.percentile(r, 90):.2f}x)")


if __name__ == "__main__":
    main()
