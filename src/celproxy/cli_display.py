"""What the ``celproxy`` command line shows: progress bars, tables and the summary lines of results.

Only :mod:`celproxy.cli` uses this; nothing here computes or writes files.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

__all__ = ["console", "out", "progress_bar", "stage_progress", "error_line", "print_info", "print_alignment",
           "print_matches", "print_import", "print_simulate", "print_composite",
           "print_batch"]

#: Progress and errors go to stderr; results to stdout.
console = Console(stderr=True, highlight=False)
out = Console(highlight=False, soft_wrap=True)


def progress_bar(description: str) -> Callable:
    """A ``progress(iterable, total=N)`` wrapper showing a rich progress bar on stderr."""

    def wrap(it, total=None):
        with Progress(TextColumn(description), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                      TimeRemainingColumn(), console=console, transient=True) as prog:
            task = prog.add_task(description, total=total)
            for item in it:
                yield item
                prog.advance(task)

    return wrap


class _LazyProgress:
    """A rich progress display that appears with the first update (an error before any work prints
    its one line alone); a context manager."""

    def __init__(self) -> None:
        self.prog = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                             TimeRemainingColumn(), console=console, transient=True)
        self.started = False

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        if self.started:
            self.prog.stop()

    def start(self) -> None:
        if not self.started:
            self.prog.start()
            self.started = True


def stage_progress():
    """A progress display for ``(stage, done, total)`` callbacks: (the context manager, the callback)."""
    lazy = _LazyProgress()
    tasks: dict[str, Any] = {}

    def update(stage: str, done: int, total: int) -> None:
        lazy.start()
        if stage not in tasks:
            tasks[stage] = lazy.prog.add_task(stage, total=total)
        lazy.prog.update(tasks[stage], completed=done, total=total)

    return lazy, update


def error_line(msg: str) -> None:
    """Print ``error: MSG`` on stderr as one plain line (the message is text, never rich markup)."""
    from rich.markup import escape

    one = " ".join(str(msg).split())  # one line, whatever the message holds
    console.print(f"[bold red]error:[/] {escape(one)}", markup=True, highlight=False, soft_wrap=True)


def print_info(d: dict, as_json: bool = False) -> None:
    """``celproxy info``: a two-column table (or JSON) of a file's description."""
    if as_json:
        out.print_json(json.dumps(d))
        return
    table = Table(show_header=False, box=None, pad_edge=False)
    table.add_column(style="bold")
    table.add_column()
    for k, v in d.items():
        if isinstance(v, dict):
            v = ", ".join(f"{a}={b}" for a, b in v.items()) or "-"
        elif isinstance(v, list):
            v = ", ".join(map(str, v)) or "-"
        table.add_row(k.replace("_", " "), str(v))
    out.print(table)


def print_alignment(al, rel) -> None:
    """``celproxy align``: the view, the time warp and the camera of a fit."""
    s = al.view_search
    how = "found" if s is not None else "given"
    mir = ", mirrored" if al.mirrored else ""
    line = f"view ({how}): azimuth {rel[0]:.1f}°, elevation {rel[1]:.1f}° relative to the character{mir}"
    if s is not None:
        line += f"; score {s.best.cost:.4f} over {s.evaluated} views"
        if s.runner_up is not None:
            r = s.runner_up
            line += (f"; close runner-up: azimuth {rel[0] + (r.azimuth - s.best.azimuth):.1f}°, elevation {r.elevation:.1f}°"
                     f"{', mirrored' if r.mirrored else ''} (score {r.cost:.4f})")
    out.print(line)
    out.print(f"time warp: prior frames {al.warp.prior_frames[0]}..{al.warp.prior_frames[-1]}, cost {al.warp.cost:.4f}")
    kind = "estimated per frame" if al.camera_estimated else "given; prior registered under it"
    out.print(f"camera {kind}: reprojection RMS {al.rms_px:.2f} px")
    for n in al.notes:
        out.print(f"  note: {n}")


def print_matches(lib, res, as_json: bool = False) -> None:
    """``celproxy find-prior``: the ranked matches as a table (or JSON), and the notes."""
    if as_json:
        out.print_json(json.dumps({"library": str(lib.root), "index": str(lib.cache_dir) if lib.cache_dir else None,
                                   **res.to_dict(), "library_notes": list(lib.notes)}))
        return
    table = Table(title=f"best matches in {lib.root} ({len(lib.clips)} clips)")
    for col in ("rank", "clip", "frames", "azimuth", "elevation", "mirrored", "cost"):
        table.add_column(col, overflow="fold")
    for m in res.matches:
        az = "?" if m.azimuth is None else f"{m.azimuth:.0f}°"
        table.add_row(str(m.rank), m.clip, f"{m.start_frame}-{m.end_frame}", az, f"{m.elevation:.0f}°",
                      "yes" if m.mirrored else "", f"{m.cost:.4f}")
    out.print(table)
    for n in list(lib.notes) + list(res.notes):
        out.print(f"  note: {n}")


def print_import(run) -> None:
    """``celproxy import``: what was written, the importer's notes, and images outside the drawing's folder."""
    seq = run.sequence
    out.print(f"wrote {run.output}: {seq.n_frames} frames, {len(seq.markers)} markers ({', '.join(seq.markers)}), "
              f"image {seq.image_size[0]}x{seq.image_size[1]}, {seq.fps:g} fps")
    for note in run.notes:
        out.print(f"  note: {note}")
    if run.unmapped:
        out.print(f"  not mapped to a canonical marker: {', '.join(run.unmapped)}")
    if run.outside:
        out.print(f"  note: {len(run.outside)} images lie outside {run.output.absolute().parent} (e.g. {run.outside[0]}); "
                  "commands that read this drawing need `celproxy --allow-outside-images ...` (or "
                  "CELPROXY_ALLOW_OUTSIDE_IMAGES=1), or write the drawing into the images' folder", markup=False)


def print_simulate(res, samples: int) -> None:
    """``celproxy simulate``: the recipe's notes, bake and render times, the files."""
    for note in res.notes:
        out.print(note)
    r = (f", render {sum(res.render_s) / len(res.render_s):.2f} s/frame ({len(res.rendered)} frames, {samples} samples)"
         if res.render_s else "")
    out.print(f"{res.recipe}: {res.frames} frames, {res.baked} baked; bake {res.bake_s / res.baked:.3f} s/frame{r}")
    out.print(f"wrote {res.out}/: scene.blend, sim.json, elements.npz, proxy.json" + (", render/" if res.rendered else ""))


def print_composite(res) -> None:
    """``celproxy composite``: the notes, the time per frame, the pixels put behind, the files."""
    for note in res.notes:
        out.print(note)
    out.print(f"composited {len(res.frames)} frames in {res.seconds_per_frame:.3f} s/frame; the drawing is behind an "
              f"element in {sum(res.behind_pixels)} pixels over the clip")
    out.print(f"wrote {res.out_dir}/: frame_NNNN.png, composite.json" + (f", {res.video.name}" if res.video else ""))


def print_batch(res) -> None:
    """``celproxy batch``: one line per shot, the counts, the summary files."""
    for s in res.shots:
        f = s.figures or {}
        what = (f"reprojection max {f['reprojection_max_px']:.4f} px, prior RMS {f['prior_reprojection_rms_px']:.2f} px"
                if s.status != "failed" and f.get("reprojection_max_px") is not None else (s.error or ""))
        out.print(f"{s.name}: {s.status} ({s.seconds:.1f} s) {what}", markup=False)
    out.print(f"{len(res.shots)} shots: {res.count('ok')} ok, {res.count('skipped')} skipped (unchanged), "
              f"{res.count('failed')} failed in {res.seconds:.1f} s; wrote {res.summary[0]} and {res.summary[1]}")
    if res.leftovers:
        out.print(f"  note: temporary folders of killed runs remain: {', '.join(res.leftovers)} (safe to remove "
                  "when no batch is running)")
