"""Speed of the motion-library search (issue 9): a 100-frame drawing searched for in all of
../shared/data/mocap/ (20 clips) once indexed, target under 2 s, beside a brute-force DTW at every
start position (the same feature, views and time scales, no lower bound) measured in the same run;
and the search in a library 100 times larger, made by repeating the shared clips in memory, to show
how it scales.

Run from the repository root:  python benchmarks/bench_search.py [--copies 100] [--no-brute]
Timings are the best of several repeats where they are short (the machine is shared and noisy).

Two kinds of large library: exact copies (as the issue asks), where the copies of the best clip fill
the top list at once, so the best-so-far is the best cost and almost every unit is rejected by its
bound; and copies each turned by a random heading, whose costs differ a little (the view grid meets
each at another angle), so the best-so-far is reached later, as in a library with many similar clips.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from celproxy.evaluate.speed import best_of
from celproxy.io.library import load_library
from celproxy.io.mocap import read_clip
from celproxy.prior.search import SEARCH_BAND, SEARCH_SCALES, search_library, search_views
from celproxy.synth import SynthOptions, make_scene

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"


def turned(clip, yaw_deg: float, name: str):
    """A copy of a library clip turned about +Y (its heading moves by the same angle)."""
    a = np.radians(yaw_deg)
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]], dtype=np.float32)
    facing = ((clip.facing + yaw_deg + 180.0) % 360.0 - 180.0).astype(np.float32)
    return dataclasses.replace(clip, name=name, markers=clip.markers @ R.T, facing=facing)


def describe(res) -> str:
    s = res.stats
    return (f"{s.candidates:,} candidates ({s.series} (clip, time scale) series × {s.views} (view, labelling) × starts): "
            f"{s.dtw:,} DTWs run ({s.abandoned:,} abandoned early), {s.pruned / s.candidates:.1%} pruned by the lower "
            f"bounds; {s.units_pruned:,} of {s.units:,} (series, view, labelling) units rejected whole")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--copies", type=int, default=100, help="size of the large library, in copies of the shared one")
    ap.add_argument("--no-brute", action="store_true", help="skip the brute-force baseline (it takes ~20 s)")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as cache:
        t_cold = time.perf_counter()
        lib = load_library(MOCAP, cache_dir=cache)
        t_cold = time.perf_counter() - t_cold
        t_warm, lib2 = best_of(lambda: load_library(MOCAP, cache_dir=cache))
    frames = sum(c.n_frames for c in lib.clips)
    seconds = sum(c.duration for c in lib.clips)
    print(f"library: {len(lib.clips)} clips, {frames:,} frames ({seconds:.0f} s of motion) under {MOCAP}")
    print(f"indexing: {t_cold:.2f} s reading the BVH files ({lib.read} read); {t_warm * 1e3:.0f} ms from the index "
          f"({lib2.reused} entries, {lib2.read} files read)")

    src = read_clip(MOCAP / "cmu-cgspeed" / "cmu_16_11_walk_veer_left.bvh")
    opts = SynthOptions(azimuth=70.0, elevation=10.0, fps=24.0, start=0.2, duration=100 / 24 + 1e-6)
    scene, _ = make_scene(src.markers(), src.profile.markers, src.motion.fps, opts)
    d = scene.drawing
    print(f"drawing: {d.n_frames} frames × {len(d.markers)} markers at {d.fps:g} fps, 16_11 walk seen at azimuth 70°, "
          f"elevation 10°; {len(search_views())} views × 2 labellings, time scales {SEARCH_SCALES}, "
          f"band {SEARCH_BAND:.0%}")

    t_fast, fast = best_of(lambda: search_library(d, lib.clips, top=5))
    print(f"\nsearch, indexed library:   {t_fast * 1e3:8.0f} ms  (target < 2000 ms: {'met' if t_fast < 2 else 'NOT met'})")
    print(f"  {describe(fast)}")
    print("  " + "; ".join(f"{m.rank}. {m.clip} {m.start_frame}-{m.end_frame} cost {m.cost:.3f}" for m in fast.matches))
    t_brute = None
    if not args.no_brute:
        t_brute, brute = best_of(lambda: search_library(d, lib.clips, top=5, prune=False), repeats=1)
        same = [m.clip for m in brute.matches] == [m.clip for m in fast.matches] and np.allclose(
            [m.search_cost for m in brute.matches], [m.search_cost for m in fast.matches])
        print(f"brute force (DTW at every start, same feature): {t_brute * 1e3:8.0f} ms  ({brute.stats.dtw:,} DTWs) "
              f"-> the pruned search is {t_brute / t_fast:.1f}x faster; same ranking: {same}")

    n = args.copies
    copies = [dataclasses.replace(c, name=f"copy{k:03d}/{c.name}") for k in range(n) for c in lib.clips]
    t_big, big = best_of(lambda: search_library(d, copies, top=5), repeats=1)
    print(f"\n{n}x library (exact copies, {len(copies):,} clips, {n * frames:,} frames): {t_big:7.2f} s "
          f"= {t_big / t_fast:.0f}x the 1x search")
    print(f"  {describe(big)}")
    rng = np.random.default_rng(0)
    yaws = rng.uniform(-180.0, 180.0, size=n)
    rotated = [turned(c, float(yaws[k]), f"copy{k:03d}/{c.name}") for k in range(n) for c in lib.clips]
    t_rot, rot = best_of(lambda: search_library(d, rotated, top=5), repeats=1)
    print(f"{n}x library (copies turned by random headings): {t_rot:7.2f} s = {t_rot / t_fast:.0f}x the 1x search")
    print(f"  {describe(rot)}")
    print("  " + "; ".join(f"{m.rank}. {m.clip} cost {m.cost:.3f}" for m in rot.matches))
    if t_brute is not None:
        print(f"  (brute force at {n}x, extrapolated: {n * t_brute:.0f} s)")


if __name__ == "__main__":
    main()
