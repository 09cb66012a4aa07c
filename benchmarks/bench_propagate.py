"""Annotation effort: markers suggested from keyframes (``celproxy propagate``), each method beside
linear interpolation measured in the same run (the section 7 of ``celproxy evaluate``).

Run:  python benchmarks/bench_propagate.py [--data ../shared/data] [--held-out]

See :mod:`celproxy.evaluate.effort` for the cases.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from celproxy.evaluate.effort import CASES, HELD_OUT, pooled, synthetic, watercolor
from celproxy.prior.suggest import METHODS


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared" / "data")
    ap.add_argument("--held-out", action="store_true", help="The held-out clips instead (and no Watercolor-Man).")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = synthetic(a.data, HELD_OUT if a.held_out else CASES)
    print("Synthetic line art, 48 frames, 512x384, noise 1 px: share of suggested markers within 4 px of the truth")
    print(f"{'drawn':<32} {'prior':<32} {'view':>9} {'every':>5}  " + "  ".join(f"{m:>15}" for m in METHODS) + "  best - interp")
    for (dc, pc, view, step), res in rows.items():
        best = max(res[m][0] for m in METHODS[1:])
        print(f"{dc:<32} {pc:<32} {view[0]:4.0f},{view[1]:3.0f} {step:5d}  "
              + "  ".join(f"{100 * res[m][0]:14.1f}%" for m in METHODS) + f"  {100 * (best - res['interpolation'][0]):+6.1f}")
    print("All synthetic cases pooled (markers within 4 px; clicks left = suggestions farther):")
    for step, res in pooled(rows).items():
        print(f"  keyframe every {step}: " + "; ".join(f"{m} {100 * s:.1f}% ({bad} clicks of {n})" for m, (s, bad, n) in res.items()))
    if a.held_out:
        print(f"({time.perf_counter() - t0:.0f} s)")
        return 0
    w = watercolor(a.data)
    print(f"Watercolor-Man ({w['frames']} painted frames, prior {w['prior']}), keyframes every 2nd frame: share within "
          f"3% of the figure's height ({w['tol_px']:.1f} px of {w['height_px']:.0f} px)")
    for m in METHODS:
        share, bad, n = w["result"][m]
        print(f"  {m:<16} {100 * share:5.1f}%  ({bad} clicks of {n})")
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
