"""The ``celproxy`` command line: arguments → :mod:`celproxy.commands` → printed results, errors → exit codes.

Each command's whole step (paths → io → pipeline → files) is one module of :mod:`celproxy.commands`;
defaults and their help come from :mod:`celproxy.config`; what is shown is :mod:`celproxy.cli_display`.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from . import __version__
from . import cli_display as show
from . import cli_options as opt
from .io.importers import IMPORTERS
from .synth import SynthOptions


@click.group(cls=opt.Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.option("--allow-outside-images", is_flag=True, help="Let drawings name images outside their own folder (absolute paths, ../).")
@click.version_option(__version__, prog_name="celproxy")
@click.pass_context
def main(ctx: click.Context, debug: bool, allow_outside_images: bool) -> None:
    """3D proxies for hand-drawn characters (Jain et al., ACM TOG 2012).

    Attachment points, collision volumes and a skeleton for a drawn sequence, from 2D markers, a
    motion-capture prior and a guess of the artist's camera.
    """
    ctx.obj = {"debug": debug}
    if allow_outside_images:
        from .io.drawing_json import ALLOW_OUTSIDE_IMAGES

        token = ALLOW_OUTSIDE_IMAGES.set(True)
        ctx.call_on_close(lambda: ALLOW_OUTSIDE_IMAGES.reset(token))  # in-process callers get it back


@main.command()
@click.argument("file", type=opt.PathArg)
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table.")
@opt.MARKERS_MAP
def info(file: Path, as_json: bool, markers_map: Path | None) -> None:
    """Describe a BVH clip, a drawing or a camera file.

    For BVH: frames, fps, duration, joints, units, up axis, the rig's mapping (marker → joint, and how
    each was found). For a drawing: frames, markers, visibility counts, image size.
    """
    from .io.describe import describe_file

    show.print_info(describe_file(file, str(markers_map) if markers_map else None), as_json)


@main.command("import")
@click.argument("fmt", metavar="FORMAT", type=click.Choice(list(IMPORTERS)))
@click.argument("src", type=opt.PathArg)
@opt.IMPORT
def import_(fmt: str, src: Path, output: Path, image_size, layout, category, force: bool, **options) -> None:
    """Turn annotations from another tool into a celproxy drawing (FORMAT: one of the choices)."""
    from .commands.importing import run_import

    run = run_import(fmt, src, output, force=force, image_size=tuple(image_size) if image_size else None,
                     layout=None if layout == "auto" else layout,
                     category=int(category) if category and category.isdigit() else category, **options)
    show.print_import(run)


@main.command()
@click.argument("clip", type=opt.PathArg)
@opt.SYNTH
def synth(clip: Path, view, output: Path, force: bool, markers_map, image_size, **opts) -> None:
    """Make a synthetic drawn sequence (line art, markers, camera, ground truth) from a BVH clip."""
    from .commands.synth import run_synth

    options = SynthOptions(azimuth=view[0], elevation=view[1], image_size=tuple(image_size), **opts)
    written = run_synth(clip, options, output, markers_map=markers_map, force=force, progress=show.progress_bar("writing frames"))
    show.out.print(f"wrote {output}/: " + ", ".join(p.name for p in written))


@main.command()
@click.argument("drawing", type=opt.PathArg)
@click.option("--prior", "prior_path", type=opt.PathArg, required=True, help="The motion-capture prior (BVH).")
@opt.FIT
@opt.output_option()
def align(drawing: Path, prior_path: Path, output: Path, force: bool, **options) -> None:
    """Fit the motion prior to a drawing: time warp (DTW), the view, and the camera.

    Writes OUTPUT/camera.json (estimated per frame, or the given one) and OUTPUT/alignment.json
    (prior frame per drawn frame, view, registered prior markers, the modified pose x^m).
    """
    from .commands.align import align_command

    run = align_command(drawing, prior_path, output, force=force, **options)
    show.print_alignment(run.alignment, run.relative_view)
    show.out.print(f"wrote {output}/: camera.json, alignment.json")


@main.command()
@click.argument("drawing", type=opt.PathArg)
@click.option("--prior", "prior_path", type=opt.PathArg, required=True,
              help="The motion-capture prior (BVH), or a folder of BVH clips to choose it from (see find-prior).")
@opt.FIT
@opt.LEVELS
@opt.output_option()
def solve(drawing: Path, prior_path: Path, output: Path, **options) -> None:
    """The whole chain: time warp, view, camera, attachment points, collision volumes, skeleton.

    Writes OUTPUT/proxy.json (celproxy.proxy), camera.json, alignment.json, report.json and
    report.txt, and the proxies for 3D tools: proxy.glb (glTF) and proxy.usdc (USD; proxy.usda with --usd-ascii); with the
    skeleton level, skeleton.bvh and skeleton.glb (a glTF skin).
    """
    from .commands.solve import run_solve

    t0 = time.perf_counter()
    with show.console.status("solving") as status:  # shown in a terminal only, and gone when it ends
        run = run_solve(drawing, prior_path, output, progress=lambda text: status.update(f"{text} ({time.perf_counter() - t0:.0f} s)"),
                        **options)
    for line in run.lines:
        show.out.print(line)
    show.out.print(f"wrote {output}/: " + ", ".join(p.name for p in run.files))


@main.command()
@click.argument("drawing", type=opt.PathArg)
@opt.PROPAGATE
def propagate(drawing: Path, output: Path, **options) -> None:
    """Suggest the markers of every frame from a few annotated keyframes.

    The prior is fitted to the keyframes only (time warp, view, camera), placed on every other frame,
    displaced onto the keyframes and refined by tracking in the images. OUTPUT is the drawing with its
    points unchanged and the suggestions stored as not yet confirmed (celproxy.drawing version 2):
    annotate shows them, and solve takes them as drawn unless --confirmed-only.
    """
    from .commands.propagate import run_propagate

    run = run_propagate(drawing, output, **options)
    for note in run.notes:
        show.out.print(f"note: {note}")
    parts = ", ".join(f"{n} {k}" for k, n in run.counts.items() if n)
    show.out.print(f"{run.method}{' with ' + run.prior if run.prior else ''}, from keyframes "
                   f"{', '.join(map(str, run.keyframes))}: {parts or 'nothing to suggest'}")
    show.out.print(f"wrote {output}")


@main.command("find-prior")
@click.argument("drawing", type=opt.PathArg)
@click.argument("library", type=opt.PathArg)
@opt.FIND_PRIOR
def find_prior(drawing: Path, library: Path, top: int, as_json: bool, rebuild_index: bool) -> None:
    """Search a folder of BVH clips for the segments that best match a drawn sequence.

    Subsequence DTW over the drawing's normalised 2D pose, searched over views (and mirrored labels),
    with lower bounds rejecting most candidates cheaply; the library's index (pose data per clip) is
    cached beside it (LIBRARY/.celproxy-index) and rebuilt for files that change.
    """
    from .commands.find_prior import run_find_prior

    show.print_matches(*run_find_prior(drawing, library, top=top, rebuild=rebuild_index), as_json=as_json)


@main.command()
@opt.EVALUATE
def evaluate(output: Path, quick: bool, data_dir: Path | None) -> None:
    """Measure the proxies on real motion capture and a real drawing (the paper's Section 5, robustness
    sweeps, speed) and regenerate OUTPUT/evaluation.md with its figures."""
    from .evaluate import run_evaluation

    res = run_evaluation(output, quick=quick, data_dir=data_dir, progress=lambda line: show.console.print(line))
    show.out.print(f"wrote {res['markdown']} and {len(res['figures'])} figures in {res['seconds']:.0f} s")
    for line in res.get("failures", []):
        show.out.print(f"  note: {line}")


@main.command()
@click.argument("proxy", type=opt.PathArg)
@opt.SIMULATE
@opt.output_option()
def simulate(proxy: Path, recipe: str, samples: int, frames, no_render: bool, output: Path, **options) -> None:
    """A Blender scene driven by the proxies of PROXY (a `celproxy solve` folder or its proxy.json).

    Builds the per-frame camera, the collision volumes (Blender's Collision modifier), the
    attachment points (empties) and a ground, adds the recipe's elements, bakes, and writes
    OUTPUT/scene.blend (open it in Blender to tune it), the render passes OUTPUT/render/
    (beauty PNG, depth EXR, mask PNG per frame; Cycles on the CPU), elements.npz and sim.json.
    """
    from .commands.options import parse_frames
    from .commands.simulate import run_simulate

    prog, update = show.stage_progress()
    with prog:
        res = run_simulate(proxy, recipe, output, samples=samples, render=not no_render, frames=parse_frames(frames),
                           progress=update, **options)
    show.print_simulate(res, samples)


@main.command()
@click.argument("drawing", type=opt.PathArg)
@click.argument("sim_dir", type=opt.PathArg)
@click.option("--video", type=click.Choice(["mp4", "gif", "none"]), default="mp4", show_default=True, help="Also write the frames as a video (H.264 MP4, or a GIF).")
@opt.output_option()
def composite(drawing: Path, sim_dir: Path, video: str, output: Path, force: bool) -> None:
    """Composite SIM_DIR's renders (from `celproxy simulate`) onto DRAWING in correct depth order.

    The drawing's depth comes from its limbs' markers (the proxy's depths interpolated along each
    limb); where an added element is nearer, it covers the drawing, where the drawing is nearer, it
    stays in front. Writes OUTPUT/frame_NNNN.png, composite.mp4 (or .gif) and composite.json.
    """
    from .commands.composite import run_composite

    prog, update = show.stage_progress()
    with prog:
        res = run_composite(drawing, sim_dir, output, video=video, progress=lambda d, n: update("composite", d, n), force=force)
    show.print_composite(res)


@main.command()
@click.argument("shots", type=opt.PathArg)
@opt.BATCH
def batch(shots: Path, output: Path, scheduler: str | None, workers: int) -> None:
    """Run the shots of SHOTS (a TOML shot list) on Dask: each solved, and simulated and composited if it
    says so, into OUTPUT/NAME/; unchanged shots are skipped. Exit 1 when a shot failed. See docs/batch.md."""
    from .commands.batch import run_batch

    prog, update = show.stage_progress()
    with prog:
        res = run_batch(shots, output, scheduler=scheduler, workers=workers, progress=lambda d, n: update("shots", d, n))
    show.print_batch(res)
    sys.exit(1 if res.count("failed") else 0)


@main.command()
@click.argument("solve_dir", type=opt.PathArg)
@opt.PREVIEW
@opt.output_option()
def preview(solve_dir: Path, output: Path, **options) -> None:
    """Draw a solve over its drawing, frame by frame (volumes, skeleton by side, errors, a 3D view): PNGs and a video."""
    from .commands.preview import run_preview

    prog, update = show.stage_progress()
    with prog:
        res = run_preview(solve_dir, output, progress=lambda d, n: update("preview", d, n), **options)
    show.out.print(f"wrote {output}/: {len(res.frames)} frames ({res.seconds_per_frame:.2f} s/frame)"
                   + (f", {res.video.name}" if res.video else ""))


@main.command()
@opt.output_option(default=Path("celproxy-demo"))
def demo(output: Path, force: bool) -> None:
    """Run everything celproxy can do on the bundled sample (a synthetic drawn CMU walk and a CMU walk prior)."""
    from .commands.demo import run_demo

    run_demo(output, show.out, show.progress_bar, force=force)


from .annotate.cli import annotate  # noqa: E402  (the web app's command lives with the app)

main.add_command(annotate)
if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
