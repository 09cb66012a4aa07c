"""Level 2 on the shared real drawings: the share of limb-frames whose radius is measured (scanned or from a
box) rather than interpolated or a default (issue 16), with the one-sided scan and without it (the
baseline, measured in the same run).

Run:  python benchmarks/bench_radii.py [--data ../shared/data]

Each drawing is imported as a user would (Watercolor-Man in the artist's order and in file order,
AnimatedDrawings char1-char4), solved with levels points and volumes against CMU 07_03 (a walk) with the
camera estimated, and its volumes' radius sources counted.
"""

from __future__ import annotations

import argparse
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


if __name__ == "__main__":
    main()
