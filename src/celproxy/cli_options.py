"""The ``celproxy`` command line's shared options: output folders, the prior fit, importers, the scene generator.

Defaults and their help text come from :mod:`celproxy.config` (and :class:`celproxy.synth.SynthOptions`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from .cli_display import error_line
from .config import COMMAND_DEFAULTS, DEFAULT_FOCAL_FACTOR, SETTINGS
from .errors import CelproxyError, Interrupted, describe_error
from .synth import SynthOptions

__all__ = ["PathArg", "options", "output_option", "MARKERS_MAP", "FIT", "IMPORT", "SYNTH", "SIMULATE", "LEVELS", "BATCH", "EVALUATE", "FIND_PRIOR", "PROPAGATE", "PREVIEW", "Group"]

PathArg = click.Path(path_type=Path)


class _Finite(click.ParamType):
    """A float that is finite: click's FLOAT takes "nan" and "inf", which no focal length or view is."""

    name = "number"

    def convert(self, value, param, ctx):
        v = click.FLOAT.convert(value, param, ctx)
        if v != v or v in (float("inf"), float("-inf")):
            self.fail(f"expected a finite number, found {value!r}", param, ctx)
        return v


FINITE = _Finite()
_SYNTH = SynthOptions()


def options(*decorators):
    """One decorator applying ``decorators`` in the order written (the first is the first option)."""

    def apply(f):
        for d in reversed(decorators):
            f = d(f)
        return f
    return apply


def output_option(default: Path | None = None):
    """-o/--output and --force: a folder celproxy writes as a whole."""
    o = (click.option("-o", "--output", type=PathArg, default=default, show_default=True, help="Output folder (replaced if celproxy wrote it).")
         if default else click.option("-o", "--output", type=PathArg, required=True, help="Output folder (replaced if celproxy wrote it)."))
    return options(o, click.option("--force", is_flag=True, help="Replace the output folder even if it holds files celproxy did not write."))


MARKERS_MAP = click.option("--markers-map", type=PathArg, help="JSON/YAML {marker: joint} overrides for the rig.")
FOCAL_HELP = f"Focal length for camera estimation, pixels (default {DEFAULT_FOCAL_FACTOR:g} × width)."
FIT = options(
    click.option("--view", nargs=2, type=FINITE, metavar="AZ EL", help="The artist's view relative to the character (degrees); searched when not given."),
    click.option("--camera", "camera_path", type=PathArg, help="A known camera (celproxy.camera): the prior is registered under it; else a camera is estimated."),
    click.option("--focal", type=FINITE, help=FOCAL_HELP),
    click.option("--height", type=FINITE, metavar="METRES",
                 help="The drawn character's standing height: the prior is scaled to it (else it keeps its actor's size, "
                      "which sets every depth when the camera is estimated)."),
    click.option("--band", type=int, help="Sakoe-Chiba band of the time warp, drawn frames."),
    click.option("--prior-range", metavar="START:END", help="Use only these frames of the clip (file frames, END exclusive)."),
    MARKERS_MAP,
    click.option("--weight", "weights", multiple=True, metavar="SECTION.NAME=VALUE",
                 help="Override a weight of celproxy.config (sections: " + ", ".join(SETTINGS.__dataclass_fields__) + "; e.g. camera.smoothness=2)."),
    click.option("--confirmed-only", is_flag=True, help="Leave out the drawing's suggested markers (celproxy propagate) that no one confirmed."),
)


IMPORT = options(
    click.option("-o", "--output", type=PathArg, required=True, help="The drawing file to write."),
    click.option("--fps", type=FINITE, help="Drawing frame rate (default: the format's usual rate)."),
    click.option("--image-size", nargs=2, type=int, metavar="W H", help="Image size, when the source has none."),
    click.option("--layout", type=click.Choice(["auto", "body25", "body25b", "coco18"]), help="OpenPose keypoint layout (default: auto)."),
    click.option("--min-confidence", type=FINITE, help="OpenPose: keypoints below this confidence are not visible."),
    click.option("--images-dir", type=PathArg, help="OpenPose, Label Studio: folder of the frames' images."),
    click.option("--merge-distance", type=FINITE, help="OpenPose: merge a second detection within this fraction of the person's size."),
    click.option("--occluded", type=click.Choice(["keep", "drop"]), help="COCO, CVAT: keep or drop keypoints labelled occluded."),
    click.option("--category", help="COCO: the keypoint category (name or id) when the file has several."),
    click.option("--order", type=click.Choice(["auto", "list", "file"]), help="CharacterGAN: frames in the order of animation_list.txt (auto: when there is one) or of the file names."),
    click.option("--force", is_flag=True, help="Overwrite OUTPUT even if it is not a celproxy drawing."),
)

SYNTH = options(
    click.option("--view", nargs=2, type=FINITE, default=(_SYNTH.azimuth, _SYNTH.elevation), show_default=True, metavar="AZ EL",
                  help="Degrees, relative to the character: azimuth 0 front, 90 its left side; elevation looks down."),
    output_option(),
    click.option("--fps", type=FINITE, default=_SYNTH.fps, show_default=True, help="Drawing frame rate."),
    click.option("--twos", "on_twos", is_flag=True, help="Animate on twos: hold each drawing two frames."),
    click.option("--start", type=FINITE, default=_SYNTH.start, show_default=True, help="Seconds into the clip."),
    click.option("--duration", type=FINITE, help="Seconds to draw (default: to the end)."),
    click.option("--size", "image_size", nargs=2, type=int, default=_SYNTH.image_size, show_default=True, metavar="W H", help="Image size, pixels."),
    click.option("--focal", type=FINITE, help=f"Focal length, pixels (default {DEFAULT_FOCAL_FACTOR:g} × width)."),
    click.option("--tracking", is_flag=True, help="The camera follows the character."),
    click.option("--noise", "noise_px", type=FINITE, default=_SYNTH.noise_px, show_default=True, help="Marker noise, pixels (std)."),
    click.option("--squash", type=FINITE, default=_SYNTH.squash, show_default=True, help="Squash and stretch of limbs, fraction (0.2 = ±20%)."),
    click.option("--seed", type=int, default=_SYNTH.seed, show_default=True, help="Random seed."),
    MARKERS_MAP,
)


class Group(click.Group):
    """Turns celproxy's errors into one line and exit code 2 (tracebacks with ``--debug``); SIGINT and
    SIGTERM into one line and exit code 130 or 143, after every clean-up ran."""

    def invoke(self, ctx: click.Context) -> Any:
        import signal

        previous = signal.signal(signal.SIGTERM, Interrupted.raise_for)
        try:
            return super().invoke(ctx)
        except (CelproxyError, OSError) as exc:
            if ctx.obj and ctx.obj.get("debug"):
                raise
            error_line(describe_error(exc))
            ctx.exit(2)
        except (KeyboardInterrupt, Interrupted) as exc:
            signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
            error_line(f"interrupted by {signal.Signals(signum).name}; nothing half-written was left behind")
            ctx.exit(128 + int(signum))
        finally:
            signal.signal(signal.SIGTERM, previous)


def _recipe_help() -> str:
    from .blender.recipes import available

    return "; ".join(f"{k}: {v}" for k, v in available().items())


SIMULATE = options(
    click.option("--recipe", required=True, help="What to simulate: " + _recipe_help() + "."),
    click.option("--samples", type=int, default=COMMAND_DEFAULTS.samples, show_default=True, help="Cycles samples per pixel."),
    click.option("--resolution", type=int, default=COMMAND_DEFAULTS.resolution, show_default=True, metavar="PERCENT",
                  help="Render at this percentage of the drawing's size (composite scales back up)."),
    click.option("--frames", metavar="A:B", help="Render only drawn frames A..B-1 (0-based); the bake runs from frame 0 to B-1."),
    click.option("--no-render", is_flag=True, help="Bake and save the scene only."),
)

LEVELS = options(
    click.option("--levels", default="points,volumes", show_default=True, help="Comma-separated: points, volumes, skeleton."),
    click.option("--points", help="Comma-separated markers whose attachment points to report (default: all)."),
    click.option("--pca-set", multiple=True, type=PathArg, metavar="CLIP",
                  help="Level 3: more clips of the activity for the PCA subspace (repeatable; the prior is always in it)."),
    click.option("--pca-dims", metavar="P|all", help=f"Level 3: subspace dimensions (default {SETTINGS.skeleton.pca_dims}; 'all': full space)."),
    click.option("--usd-ascii", is_flag=True, help="Write the USD stage as text (proxy.usda) instead of the binary proxy.usdc."),
)

BATCH = options(
    click.option("-o", "--output", type=PathArg, required=True, help="Folder of the shots' outputs, batch.json and batch.md."),
    click.option("--scheduler", metavar="ADDRESS", help="A running Dask scheduler (tcp://host:8786); default: a local cluster."),
    click.option("--workers", type=int, default=COMMAND_DEFAULTS.workers, show_default=True, help="Local cluster: worker processes."),
)

EVALUATE = options(
    click.option("-o", "--output", type=PathArg, default=Path("docs"), show_default=True, help="Folder for evaluation.md and figures/ (the repository's docs/)."),
    click.option("--quick", is_flag=True, help="A short run (fewer priors, settings and frame counts; about a minute)."),
    click.option("--data", "data_dir", type=PathArg, help="The shared data folder (default ../shared/data)."),
)

FIND_PRIOR = options(
    click.option("--top", type=int, default=COMMAND_DEFAULTS.top, show_default=True, help="How many clips to list."),
    click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table."),
    click.option("--rebuild-index", is_flag=True, help="Read every BVH file again (and rewrite the index)."),
)

PROPAGATE = options(
    click.option("--prior", "prior_path", type=PathArg, help="The motion-capture prior (BVH), or a folder of clips to choose it from."),
    click.option("--keyframes", metavar="0,8,16", help="The annotated frames to start from (default: every frame with all of its markers)."),
    click.option("--method", type=click.Choice(["interpolation", "prior", "prior+tracking"]), default="prior+tracking", show_default=True,
                 help="interpolation: between keyframes; prior: the fitted prior displaced onto the keyframes; prior+tracking: refined in the images."),
    click.option("--view", nargs=2, type=FINITE, metavar="AZ EL", help="The artist's view relative to the character (degrees); searched when not given."),
    click.option("--focal", type=FINITE, help=FOCAL_HELP),
    MARKERS_MAP,
    click.option("--weight", "weights", multiple=True, metavar="SECTION.NAME=VALUE", help="Override a weight of celproxy.config (e.g. suggest.lk_window=31)."),
    click.option("-o", "--output", type=PathArg, required=True, help="The drawing file to write (with the suggestions)."),
    click.option("--force", is_flag=True, help="Overwrite the output even if it is not a celproxy drawing."),
)

PREVIEW = options(
    click.option("--drawing", type=PathArg, help="The drawing the solve read (default: the one its report.json names)."),
    click.option("--video", type=click.Choice(["mp4", "gif", "none"]), default="mp4", show_default=True, help="Also write the frames as a video."),
)
