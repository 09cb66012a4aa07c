"""The ``celproxy`` command line: paths → io → numeric core → io. Thin on purpose."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Callable

import click
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from . import __version__
from .errors import CelproxyError, InputError, Interrupted

console = Console(stderr=True, highlight=False)
out = Console(highlight=False, soft_wrap=True)


def _progress(description: str) -> Callable:
    """A ``progress(iterable, total=N)`` wrapper showing a rich progress bar on stderr."""

    def wrap(it, total=None):
        with Progress(TextColumn(description), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                      TimeRemainingColumn(), console=console, transient=True) as prog:
            task = prog.add_task(description, total=total)
            for item in it:
                yield item
                prog.advance(task)

    return wrap


def _error_line(msg: str) -> None:
    """Print ``error: MSG`` on stderr as one plain line (the message is text, never rich markup)."""
    from rich.markup import escape

    one = " ".join(str(msg).split())  # one line, whatever the message holds
    console.print(f"[bold red]error:[/] {escape(one)}", markup=True, highlight=False, soft_wrap=True)


def _raise_interrupted(signum, _frame) -> None:
    raise Interrupted(signum)


class _Group(click.Group):
    """Turns celproxy's errors into one line and exit code 2 (tracebacks with ``--debug``); SIGINT and
    SIGTERM into one line and exit code 130 or 143, after every clean-up ran."""

    def invoke(self, ctx: click.Context) -> Any:
        import signal

        previous = signal.signal(signal.SIGTERM, _raise_interrupted)
        try:
            return super().invoke(ctx)
        except (CelproxyError, OSError) as exc:
            if ctx.obj and ctx.obj.get("debug"):
                raise
            _error_line(_describe(exc))
            ctx.exit(2)
        except (KeyboardInterrupt, Interrupted) as exc:
            signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
            _error_line(f"interrupted by {signal.Signals(signum).name}; nothing half-written was left behind")
            ctx.exit(128 + int(signum))
        finally:
            signal.signal(signal.SIGTERM, previous)


def _describe(exc: BaseException) -> str:
    """The message of a celproxy error, or of an OS error with the file it concerns."""
    if isinstance(exc, CelproxyError):
        return str(exc)
    files = [f for f in (getattr(exc, "filename", None), getattr(exc, "filename2", None)) if f]
    what = exc.strerror or str(exc)
    return f"{' -> '.join(map(str, files))}: {what}" if files else f"{type(exc).__name__}: {what}"


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.option("--allow-outside-images", is_flag=True,
              help="Let drawings name images outside their own folder (absolute paths, ../).")
@click.version_option(__version__, prog_name="celproxy")
@click.pass_context
def main(ctx: click.Context, debug: bool, allow_outside_images: bool) -> None:
    """3D proxies for hand-drawn characters (Jain et al., ACM TOG 2012).

    Attachment points, collision volumes and a skeleton for a drawn sequence, from 2D markers, a
    motion-capture prior and a guess of the artist's camera.
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug
    if allow_outside_images:
        from .io.drawing_json import ALLOW_OUTSIDE_IMAGES

        ALLOW_OUTSIDE_IMAGES.set(True)


# ------------------------------------------------------------------------------------------ info

def _print_info(d: dict) -> None:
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


@main.command()
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table.")
@click.option("--markers-map", type=click.Path(path_type=Path), help="JSON/YAML {marker: joint} overrides for the rig.")
def info(file: Path, as_json: bool, markers_map: Path | None) -> None:
    """Describe a BVH clip, a drawing or a camera file.

    For BVH: frames, fps, duration, joints, units, up axis, the marker profile detected and which
    canonical markers it maps. For a drawing: frames, markers, visibility counts, image size.
    """
    from .io.describe import describe_file

    d = describe_file(file, str(markers_map) if markers_map else None)
    if as_json:
        out.print_json(json.dumps(d))
    else:
        _print_info(d)


# ---------------------------------------------------------------------------------------- import

@main.command("import")
@click.argument("fmt", metavar="FORMAT", type=click.Choice(["coco", "openpose", "charactergan", "animated-drawings", "cvat-video"]))
@click.argument("src", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="The drawing file to write.")
@click.option("--fps", type=float, help="Drawing frame rate (default: the format's usual rate).")
@click.option("--image-size", nargs=2, type=int, metavar="W H", help="Image size, when the source has none.")
@click.option("--layout", type=click.Choice(["auto", "body25", "body25b", "coco18"]), default="auto", show_default=True, help="OpenPose keypoint layout.")
@click.option("--min-confidence", type=float, help="OpenPose: keypoints below this confidence are not visible.")
@click.option("--images-dir", type=click.Path(path_type=Path), help="OpenPose: folder of the frames' images.")
@click.option("--merge-distance", type=float, help="OpenPose: merge a second detection within this fraction of the person's size.")
@click.option("--occluded", type=click.Choice(["keep", "drop"]), help="COCO, CVAT: keep or drop keypoints labelled occluded.")
@click.option("--category", help="COCO: the keypoint category (name or id) when the file has several.")
@click.option("--order", type=click.Choice(["auto", "list", "file"]), help="CharacterGAN: frames in the order of "
              "animation_list.txt (auto: when there is one) or of the file names.")
@click.option("--force", is_flag=True, help="Overwrite OUTPUT even if it is not a celproxy drawing.")
def import_(fmt: str, src: Path, output: Path, fps: float | None, image_size, layout: str,
            min_confidence: float | None, images_dir: Path | None, merge_distance: float | None,
            occluded: str | None, category: str | None, order: str | None, force: bool) -> None:
    """Turn annotations from another tool into a celproxy drawing (FORMAT: coco, openpose, charactergan, animated-drawings,
    cvat-video)."""
    from .io.drawing_json import check_drawing_output, images_outside, write_drawing
    from .io.importers import IMPORTERS

    check_drawing_output(output, inputs=(src, images_dir), force=force)
    opts: dict[str, Any] = {"fps": fps, "image_size": tuple(image_size) if image_size else None}
    openpose_only = {"layout": None if layout == "auto" else layout, "min_confidence": min_confidence,
                     "images_dir": images_dir, "merge_distance": merge_distance}
    coco_only = {"occluded": occluded, "category": int(category) if category and category.isdigit() else category}
    cgan_only = {"order": order}
    if fmt == "cvat-video" and occluded is not None:
        opts["occluded"] = occluded
        coco_only["occluded"] = None
    for name, only, given in (("openpose", openpose_only, fmt == "openpose"), ("coco", coco_only, fmt == "coco"),
                              ("charactergan", cgan_only, fmt == "charactergan")):
        used = {k: v for k, v in only.items() if v is not None}
        if given:
            opts.update(used)
        elif used:
            flags = ", ".join("--" + k.replace("_", "-") for k in used)
            raise InputError(f"{flags}: for {name} only", field=fmt)
    res = IMPORTERS[fmt](src, **opts)
    write_drawing(res.sequence, output)
    seq = res.sequence
    out.print(f"wrote {output}: {seq.n_frames} frames, {len(seq.markers)} markers ({', '.join(seq.markers)}), "
              f"image {seq.image_size[0]}x{seq.image_size[1]}, {seq.fps:g} fps")
    for note in res.notes:
        out.print(f"  note: {note}")
    if res.unmapped:
        out.print(f"  not mapped to a canonical marker: {', '.join(res.unmapped)}")
    outside = images_outside(output, seq)
    if outside:
        out.print(f"  note: {len(outside)} images lie outside {output.absolute().parent} (e.g. {outside[0]}); commands "
                  "that read this drawing need `celproxy --allow-outside-images ...` (or CELPROXY_ALLOW_OUTSIDE_IMAGES=1), "
                  "or write the drawing into the images' folder", markup=False)


# ----------------------------------------------------------------------------------------- synth

def _synth_options(view, fps, twos, start, duration, size, focal, tracking, noise, squash, seed):
    from .synth import SynthOptions

    return SynthOptions(azimuth=view[0], elevation=view[1], fps=fps, on_twos=twos, start=start,
                        duration=duration, image_size=tuple(size), focal=focal, tracking=tracking,
                        noise_px=noise, squash=squash, seed=seed)


def _run_synth(clip_path: Path, opts, output: Path, markers_map: Path | None = None, force: bool = False) -> list[Path]:
    from .io.mocap import read_clip
    from .io.outdir import check_output_folder
    from .io.synth_files import write_scene
    from .synth import make_scene

    inputs = (clip_path, markers_map)
    check_output_folder(output, inputs=inputs, force=force)
    clip = read_clip(clip_path, markers_map=markers_map)
    scene, images = make_scene(clip.markers(), clip.profile.markers, clip.motion.fps, opts)
    return write_scene(scene, images, output, clip.name, progress=_progress("writing frames"), inputs=inputs, force=force)


@main.command()
@click.argument("clip", type=click.Path(path_type=Path))
@click.option("--view", nargs=2, type=float, default=(90.0, 0.0), show_default=True, metavar="AZ EL",
              help="Degrees, relative to the character: azimuth 0 front, 90 its left side; elevation looks down.")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="Output folder (replaced if celproxy wrote it).")
@click.option("--force", is_flag=True, help="Replace the output folder even if it holds files celproxy did not write.")
@click.option("--fps", type=float, default=24.0, show_default=True, help="Drawing frame rate.")
@click.option("--twos", is_flag=True, help="Animate on twos: hold each drawing two frames.")
@click.option("--start", type=float, default=0.0, show_default=True, help="Seconds into the clip.")
@click.option("--duration", type=float, help="Seconds to draw (default: to the end).")
@click.option("--size", nargs=2, type=int, default=(640, 480), show_default=True, metavar="W H", help="Image size, pixels.")
@click.option("--focal", type=float, help="Focal length, pixels (default 1.4 × width).")
@click.option("--tracking", is_flag=True, help="The camera follows the character.")
@click.option("--noise", type=float, default=0.0, show_default=True, help="Marker noise, pixels (std).")
@click.option("--squash", type=float, default=0.0, show_default=True, help="Squash and stretch of limbs, fraction (0.2 = ±20%).")
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed.")
@click.option("--markers-map", type=click.Path(path_type=Path), help="JSON/YAML {marker: joint} overrides for the rig.")
def synth(clip: Path, view, output: Path, force: bool, fps, twos, start, duration, size, focal, tracking, noise, squash,
          seed, markers_map) -> None:
    """Make a synthetic drawn sequence (line art, markers, camera, ground truth) from a BVH clip."""
    opts = _synth_options(view, fps, twos, start, duration, size, focal, tracking, noise, squash, seed)
    written = _run_synth(clip, opts, output, markers_map, force=force)
    out.print(f"wrote {output}/: " + ", ".join(p.name for p in written))


# ----------------------------------------------------------------------------------------- align

@main.command()
@click.argument("drawing", type=click.Path(path_type=Path))
@click.option("--prior", "prior_path", type=click.Path(path_type=Path), required=True, help="The motion-capture prior (BVH).")
@click.option("--view", nargs=2, type=float, metavar="AZ EL", help="The artist's view relative to the character (degrees); searched when not given.")
@click.option("--camera", "camera_path", type=click.Path(path_type=Path), help="A known camera (celproxy.camera): register the prior under it instead of estimating one.")
@click.option("--focal", type=float, help="Focal length for camera estimation, pixels (default 1.4 × width).")
@click.option("--band", type=int, help="Sakoe-Chiba band of the time warp, drawn frames.")
@click.option("--prior-range", metavar="START:END", help="Use only these frames of the clip (file frames, END exclusive).")
@click.option("--markers-map", type=click.Path(path_type=Path), help="JSON/YAML {marker: joint} overrides for the rig.")
@click.option("--weight", "weights", multiple=True, metavar="NAME=VALUE",
              help="Override a weight of celproxy.config (e.g. smoothness=0.01, window=2, slide_smoothness=50).")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="Output folder (replaced if celproxy wrote it).")
@click.option("--force", is_flag=True, help="Replace the output folder even if it holds files celproxy did not write.")
def align(drawing: Path, prior_path: Path, view, camera_path, focal, band, prior_range, markers_map, weights, output: Path,
          force: bool) -> None:
    """Fit the motion prior to a drawing: time warp (DTW), the view, and the camera.

    Writes OUTPUT/camera.json (estimated per frame, or the given one) and OUTPUT/alignment.json
    (prior frame per drawn frame, view, registered prior markers, the modified pose x^m).
    """
    from .io.alignment_json import write_alignment
    from .io.camera_json import write_camera
    from .io.outdir import output_folder
    from .tasks import run_align

    run = run_align(drawing, prior_path, view=view, camera_path=camera_path, focal=focal,
                    band=band, prior_range=prior_range, markers_map=markers_map, weights=weights,
                    output=output, force=force)
    al, clip, rel, first = run.alignment, run.clip, run.relative_view, run.first_frame
    with output_folder(output, inputs=run.inputs, force=force) as tmp:
        write_camera(al.camera, tmp / "camera.json")
        write_alignment(al, tmp / "alignment.json", prior_file=clip.name, first_frame=first, relative_view=rel)
    _print_alignment(al, rel)
    out.print(f"wrote {output}/: camera.json, alignment.json")


@main.command()
@click.argument("drawing", type=click.Path(path_type=Path))
@click.option("--prior", "prior_path", type=click.Path(path_type=Path), required=True,
              help="The motion-capture prior (BVH), or a folder of BVH clips to choose it from (see find-prior).")
@click.option("--camera", "camera_path", type=click.Path(path_type=Path), help="A known camera (celproxy.camera); else it is estimated.")
@click.option("--view", nargs=2, type=float, metavar="AZ EL", help="The artist's view relative to the character (degrees); searched when not given.")
@click.option("--levels", default="points,volumes", show_default=True, help="Comma-separated: points, volumes, skeleton.")
@click.option("--points", "points", help="Comma-separated markers whose attachment points to report (default: all).")
@click.option("--focal", type=float, help="Focal length for camera estimation, pixels (default 1.4 × width).")
@click.option("--band", type=int, help="Sakoe-Chiba band of the time warp, drawn frames.")
@click.option("--prior-range", metavar="START:END", help="Use only these frames of the clip (file frames, END exclusive).")
@click.option("--markers-map", type=click.Path(path_type=Path), help="JSON/YAML {marker: joint} overrides for the rig.")
@click.option("--weight", "weights", multiple=True, metavar="NAME=VALUE", help="Override a weight of celproxy.config.")
@click.option("--pca-set", "pca_set", multiple=True, type=click.Path(path_type=Path), metavar="CLIP",
              help="Level 3: more clips of the activity for the PCA subspace (repeatable; the prior is always in it).")
@click.option("--pca-dims", default=None, metavar="P|all", help="Level 3: subspace dimensions (default 20; 'all': full space).")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="Output folder (replaced if celproxy wrote it).")
@click.option("--force", is_flag=True, help="Replace the output folder even if it holds files celproxy did not write.")
def solve(drawing: Path, prior_path: Path, camera_path, view, levels: str, points, focal, band, prior_range, markers_map,
          weights, pca_set, pca_dims, output: Path, force: bool) -> None:
    """The whole chain: time warp, view, camera, attachment points, collision volumes, skeleton.

    Writes OUTPUT/proxy.json (celproxy.proxy), camera.json, alignment.json, report.json and
    report.txt, and the proxies for 3D tools: proxy.glb (glTF) and proxy.usda (USD); with the
    skeleton level, skeleton.bvh and skeleton.glb (a glTF skin).
    """
    from .tasks import run_solve

    lv = tuple(x.strip() for x in levels.split(",") if x.strip())
    pts = tuple(x.strip() for x in points.split(",") if x.strip()) if points else None
    import time

    t0 = time.perf_counter()
    with console.status("solving") as status:  # shown in a terminal only, and gone when it ends
        def step(text: str) -> None:
            status.update(f"{text} ({time.perf_counter() - t0:.0f} s)")

        _, written, lines = run_solve(drawing, prior_path, output, view=view, camera_path=camera_path, levels=lv,
                                      points=pts, focal=focal, band=band, prior_range=prior_range,
                                      markers_map=markers_map, weights=weights, pca_set=pca_set, pca_dims=pca_dims,
                                      force=force, progress=step)
    for line in lines:
        out.print(line)
    out.print(f"wrote {output}/: " + ", ".join(p.name for p in written))


@main.command("find-prior")
@click.argument("drawing", type=click.Path(path_type=Path))
@click.argument("library", type=click.Path(path_type=Path))
@click.option("--top", type=int, default=5, show_default=True, help="How many clips to list.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table.")
@click.option("--rebuild-index", is_flag=True, help="Read every BVH file again (and rewrite the index).")
def find_prior(drawing: Path, library: Path, top: int, as_json: bool, rebuild_index: bool) -> None:
    """Search a folder of BVH clips for the segments that best match a drawn sequence.

    Subsequence DTW over the drawing's normalised 2D pose, searched over views (and mirrored labels),
    with lower bounds rejecting most candidates cheaply; the library's index (pose data per clip) is
    cached beside it (LIBRARY/.celproxy-index) and rebuilt for files that change.
    """
    from .tasks import run_find_prior

    lib, res = run_find_prior(drawing, library, top=top, rebuild=rebuild_index)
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


def _print_alignment(al, rel) -> None:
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


# -------------------------------------------------------------------------------------- evaluate

@main.command()
@click.option("-o", "--output", type=click.Path(path_type=Path), default=Path("docs"), show_default=True,
              help="Folder for evaluation.md and figures/ (the repository's docs/).")
@click.option("--quick", is_flag=True, help="A short run (fewer priors, settings and frame counts; about a minute).")
@click.option("--data", "data_dir", type=click.Path(path_type=Path), help="The shared data folder (default ../shared/data).")
def evaluate(output: Path, quick: bool, data_dir: Path | None) -> None:
    """Measure the proxies on real motion capture and a real drawing (the paper's Section 5, robustness
    sweeps, speed) and regenerate OUTPUT/evaluation.md with its figures."""
    from .evaluate import run_evaluation

    res = run_evaluation(output, quick=quick, data_dir=data_dir, progress=lambda line: console.print(line))
    out.print(f"wrote {res['markdown']} and {len(res['figures'])} figures in {res['seconds']:.0f} s")
    for line in res.get("failures", []):
        out.print(f"  note: {line}")


# ------------------------------------------------------------------------------ simulate, composite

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


def _stage_progress():
    """A progress display for ``(stage, done, total)`` callbacks: (the context manager, the callback)."""
    lazy = _LazyProgress()
    tasks: dict[str, Any] = {}

    def update(stage: str, done: int, total: int) -> None:
        lazy.start()
        if stage not in tasks:
            tasks[stage] = lazy.prog.add_task(stage, total=total)
        lazy.prog.update(tasks[stage], completed=done, total=total)

    return lazy, update


def _recipe_help() -> str:
    from .blender.recipes import available

    return "; ".join(f"{k}: {v}" for k, v in available().items())


@main.command()
@click.argument("proxy", type=click.Path(path_type=Path))
@click.option("--recipe", required=True, help="What to simulate: " + _recipe_help() + ".")
@click.option("--samples", type=int, default=16, show_default=True, help="Cycles samples per pixel.")
@click.option("--resolution", type=int, default=100, show_default=True, metavar="PERCENT",
              help="Render at this percentage of the drawing's size (composite scales back up).")
@click.option("--frames", "frames", metavar="A:B", help="Render only drawn frames A..B-1 (0-based); the bake runs from frame 0 to B-1.")
@click.option("--no-render", is_flag=True, help="Bake and save the scene only.")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="Output folder (replaced if celproxy wrote it).")
@click.option("--force", is_flag=True, help="Replace the output folder even if it holds files celproxy did not write.")
def simulate(proxy: Path, recipe: str, samples: int, resolution: int, frames, no_render: bool, output: Path,
             force: bool) -> None:
    """A Blender scene driven by the proxies of PROXY (a `celproxy solve` folder or its proxy.json).

    Builds the per-frame camera, the collision volumes (Blender's Collision modifier), the
    attachment points (empties) and a ground, adds the recipe's elements, bakes, and writes
    OUTPUT/scene.blend (open it in Blender to tune it), the render passes OUTPUT/render/
    (beauty PNG, depth EXR, mask PNG per frame; Cycles on the CPU), elements.npz and sim.json.
    """
    from .simulate import run_simulate

    sel = None
    if frames:
        try:
            a, b = (int(x) for x in frames.split(":"))
        except ValueError:
            raise InputError(f"expected A:B (0-based, B exclusive), got {frames!r}", field="frames") from None
        sel = list(range(a, b))
    prog, update = _stage_progress()
    with prog:
        res = run_simulate(proxy, recipe, output, samples=samples, resolution=resolution, render=not no_render,
                           frames=sel, progress=update, force=force)
    for note in res.notes:
        out.print(note)
    r = f", render {sum(res.render_s) / len(res.render_s):.2f} s/frame ({len(res.rendered)} frames, {samples} samples)" if res.render_s else ""
    out.print(f"{res.recipe}: {res.frames} frames, {res.baked} baked; bake {res.bake_s / res.baked:.3f} s/frame{r}")
    out.print(f"wrote {output}/: scene.blend, sim.json, elements.npz, proxy.json" + (", render/" if res.rendered else ""))


@main.command()
@click.argument("drawing", type=click.Path(path_type=Path))
@click.argument("sim_dir", type=click.Path(path_type=Path))
@click.option("--video", type=click.Choice(["mp4", "gif", "none"]), default="mp4", show_default=True,
              help="Also write the frames as a video (H.264 MP4, or a GIF).")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="Output folder (replaced if celproxy wrote it).")
@click.option("--force", is_flag=True, help="Replace the output folder even if it holds files celproxy did not write.")
def composite(drawing: Path, sim_dir: Path, video: str, output: Path, force: bool) -> None:
    """Composite SIM_DIR's renders (from `celproxy simulate`) onto DRAWING in correct depth order.

    The drawing's depth comes from its limbs' markers (the proxy's depths interpolated along each
    limb); where an added element is nearer, it covers the drawing, where the drawing is nearer, it
    stays in front. Writes OUTPUT/frame_NNNN.png, composite.mp4 (or .gif) and composite.json.
    """
    from .compositing import run_composite

    prog, update = _stage_progress()
    with prog:
        res = run_composite(drawing, sim_dir, output, video=video, progress=lambda d, n: update("composite", d, n),
                            force=force)
    for note in res.notes:
        out.print(note)
    out.print(f"composited {len(res.frames)} frames in {res.seconds_per_frame:.3f} s/frame; the drawing is behind an "
              f"element in {sum(res.behind_pixels)} pixels over the clip")
    out.print(f"wrote {output}/: frame_NNNN.png, composite.json" + (f", {res.video.name}" if res.video else ""))


# ------------------------------------------------------------------------------------------ demo

@main.command()
@click.option("-o", "--output", type=click.Path(path_type=Path), default=Path("celproxy-demo"), show_default=True,
              help="Output folder (replaced if celproxy wrote it).")
@click.option("--force", is_flag=True, help="Replace the output folder even if it holds files celproxy did not write.")
def demo(output: Path, force: bool) -> None:
    """Run everything celproxy can do on the bundled sample (a synthetic drawn CMU walk and a CMU walk prior)."""
    from .demo import run_demo

    run_demo(output, out, _progress, force=force)


# -------------------------------------------------------------------------------------- annotate

from .annotate.cli import annotate  # noqa: E402  (the web app's command lives with the app)

main.add_command(annotate)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
