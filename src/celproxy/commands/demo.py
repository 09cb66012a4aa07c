"""``celproxy demo``: every step celproxy has, run on the bundled sample, with what it wrote."""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np

from ..config import COMMAND_DEFAULTS
from ..core.view import wrap_degrees
from ..synth import SynthOptions

__all__ = ["SAMPLE_SYNTH", "sample_dir", "run_demo"]

#: How the bundled sample drawing was generated (scripts/make_sample.py uses the same).
SAMPLE_SYNTH = SynthOptions(azimuth=90.0, elevation=5.0, fps=24.0, duration=2.0, image_size=(512, 384), seed=0)


def sample_dir() -> Path:
    """The folder of the bundled sample (inside the installed package)."""
    return Path(str(resources.files("celproxy") / "data" / "sample"))


def run_demo(output: Path, console, progress: Callable, force: bool = False) -> dict:
    """Run the demo into ``output`` and print a summary; returns the summary."""
    from ..io.atomic import atomic_write_json
    from ..io.describe import describe_file
    from ..io.drawing_json import read_drawing
    from ..io.mocap import read_clip
    from ..io.outdir import output_folder
    from ..io.synth_files import write_scene
    from ..synth import make_scene
    from .align import run_align, write_align
    from .solve import run_solve

    sample = sample_dir()
    summary: dict = {"sample": str(sample), "steps": []}
    console.print(f"[bold]celproxy demo[/] on the bundled sample in {sample}")

    with output_folder(output, inputs=[sample], force=force) as tmp:
        # 1. the motion prior
        prior = describe_file(sample / "prior_walk_06_01.bvh")
        console.print(f"1. motion prior {Path(prior['file']).name}: {prior['frames']} frames at {prior['fps']:g} fps, "
                      f"{prior['joints']} joints, units {prior['units']}, profile {prior['profile']}")
        summary["steps"].append({"step": "prior", **{k: prior[k] for k in ("frames", "fps", "profile", "units")}})

        # 2. the drawing
        drawing = read_drawing(sample / "drawing.json")
        d = describe_file(sample / "drawing.json")
        console.print(f"2. drawing: {d['frames']} frames at {d['fps']:g} fps, {len(d['markers'])} markers, "
                      f"image {d['image_size'][0]}x{d['image_size'][1]}, {d['images']} images")
        summary["steps"].append({"step": "drawing", "frames": d["frames"], "markers": len(d["markers"])})

        # 3. the scene generator, re-run from the ground-truth clip: it must reproduce the sample
        clip = read_clip(sample / "truth_walk_12_01.bvh")
        scene, images = make_scene(clip.markers(), clip.profile.markers, clip.motion.fps, SAMPLE_SYNTH)
        synth_dir = tmp / "synth"
        write_scene(scene, images, synth_dir, clip.name, progress=progress("drawing frames"))
        diff = float(np.nanmax(np.abs(scene.drawing.points - drawing.points)))
        console.print(f"3. scene generator: re-drew the walk from {clip.name} into synth/ "
                      f"({scene.drawing.n_frames} frames); largest marker difference from the sample: {diff:.3f} px")
        summary["steps"].append({"step": "synth", "frames": scene.drawing.n_frames, "max_marker_difference_px": diff})

        # 4. the motion prior fitted to the drawing: time warp, view found, camera estimated
        from ..io.truth_json import read_truth

        truth = read_truth(sample / "truth.json")
        run = run_align(sample / "drawing.json", sample / "prior_walk_06_01.bvh")
        al, rel = run.alignment, run.relative_view
        align_dir = tmp / "align"
        align_dir.mkdir()
        write_align(run, align_dir)
        view_err = abs(wrap_degrees(rel[0] - truth["view"]["azimuth"]))
        console.print(f"4. prior fitted: view found at azimuth {rel[0]:.1f}° (true {truth['view']['azimuth']:.0f}°), "
                      f"elevation {rel[1]:.1f}° (true {truth['view']['elevation']:.0f}°); camera estimated, prior "
                      f"reprojection RMS {al.rms_px:.2f} px; written to align/")
        summary["steps"].append({"step": "align", "view_found": list(rel), "view_error_deg": view_err,
                                 "mirrored": al.mirrored, "warp_cost": al.warp.cost, "reprojection_rms_px": al.rms_px})

        # 5. all three levels under the sample's camera: attachment points, collision volumes and the
        #    skeleton, exported for 3D tools (glTF, USD, BVH)
        solve_dir = tmp / "solve"
        result, written, _ = run_solve(sample / "drawing.json", sample / "prior_walk_06_01.bvh", solve_dir,
                                       camera_path=sample / "camera.json", levels=("points", "volumes", "skeleton"))
        err = result.reprojection_px
        P = result.proxy.points
        cols = [truth["markers"].index(m) for m in result.proxy.markers]
        depth_err = float(np.mean(np.abs(result.proxy.camera.depth(P) - truth["depth"][:, cols])))
        prior_depth_err = float(np.mean(np.abs(result.proxy.camera.depth(result.alignment.prior_points) - truth["depth"][:, cols])))
        srcs = [s for v in result.proxy.volumes for s in v.source]
        console.print(f"5. proxies: attachment points reproject within {np.nanmax(err):.4f} px; depth error "
                      f"{depth_err:.3f} m (the registered prior's own: {prior_depth_err:.3f} m; the prior's actor, "
                      f"{prior['head_height_m']:.2f} m to the head, registered at {result.alignment.registration.scale:.2f}x); "
                      f"{len(result.proxy.volumes)} collision volumes ({srcs.count('scan')} radii scanned from the "
                      f"line art); a skeleton of {int((~result.skeleton.motion.skeleton.end_sites).sum())} joints on the prior's rig; "
                      f"written to solve/ ({', '.join(p.name for p in written)})")
        summary["steps"].append({"step": "solve", "reprojection_max_px": float(np.nanmax(err)),
                                 "depth_error_m": depth_err, "prior_depth_error_m": prior_depth_err,
                                 "volumes": len(result.proxy.volumes), "warnings": len(result.warnings)})

        # 6. what the proxies are for: a cloth skirt simulated in Blender on the collision volumes,
        #    rendered, and composited back onto the drawing in depth order
        from ..blender import blender_available

        wrote_sim = ""
        if blender_available():
            from .composite import run_composite
            from .simulate import run_simulate

            sim = run_simulate(solve_dir, COMMAND_DEFAULTS.demo_recipe, tmp / "sim", samples=COMMAND_DEFAULTS.samples,
                               progress=lambda stage, d, n: None)
            comp = run_composite(sample / "drawing.json", tmp / "sim", tmp / "composite")
            render_s = float(np.mean(sim.render_s))
            video = Path(output) / "composite" / comp.video.name if comp.video else None
            console.print(f"6. simulated a {COMMAND_DEFAULTS.demo_recipe} in Blender on the collision volumes: bake "
                          f"{sim.bake_s / sim.frames:.3f} s/frame, render {render_s:.2f} s/frame ({COMMAND_DEFAULTS.samples} samples, "
                          f"Cycles CPU); composited onto the drawing in {comp.seconds_per_frame:.3f} s/frame "
                          f"(the drawing behind the {COMMAND_DEFAULTS.demo_recipe} in {sum(comp.behind_pixels)} pixels); video: {video}")
            summary["steps"].append({"step": "simulate", "recipe": COMMAND_DEFAULTS.demo_recipe, "bake_s_per_frame": sim.bake_s / sim.frames,
                                     "render_s_per_frame": render_s, "composite_s_per_frame": comp.seconds_per_frame,
                                     "video": None if video is None else str(video)})
            wrote_sim = ", sim/ (scene.blend, render/, sim.json), composite/ (frame_NNNN.png, " + \
                        (comp.video.name if comp.video else "") + ")"
        else:
            console.print("6. simulation skipped: Blender's bpy module is not installed (pip install -e '.[blender]', "
                          "Python 3.11)")
        # 7. what the user got, to look at: the solve drawn over every frame
        from .preview import run_preview

        pv = run_preview(solve_dir, tmp / "preview", video="mp4")
        console.print(f"7. preview: the proxies and the skeleton drawn over each frame with a 3D view beside it, "
                      f"{pv.seconds_per_frame:.2f} s/frame; written to preview/ (preview_NNNN.png"
                      + (f", {pv.video.name})" if pv.video else ")"))
        summary["steps"].append({"step": "preview", "frames": len(pv.frames), "s_per_frame": pv.seconds_per_frame})

        # 8. less annotation: the markers of every 4th frame kept, the rest suggested from them
        from ..io.drawing_json import write_drawing
        from .propagate import propagate_sequence

        F = drawing.n_frames
        keys = np.unique(np.r_[np.arange(0, F, 4), F - 1])
        kept = np.full(drawing.points.shape, np.nan)
        kept[keys] = drawing.points[keys]
        keyed = replace(drawing, points=kept, boxes={})
        prop_dir = tmp / "propagate"
        shutil.copytree(sample / "frames", prop_dir / "frames")  # the drawing lists its images inside its folder
        t0 = time.perf_counter()
        out, _ = propagate_sequence(keyed, keys, clip=read_clip(sample / "prior_walk_06_01.bvh"), source=str(sample / "drawing.json"))
        t_prop = time.perf_counter() - t0
        images = tuple(str(prop_dir / "frames" / Path(p).name) for p in drawing.images)
        write_drawing(replace(out, images=images), prop_dir / "drawing.json")
        others = np.setdiff1d(np.arange(F), keys)
        err = np.linalg.norm(out.suggested.points[others] - drawing.points[others], axis=-1)
        err = err[np.isfinite(err)]
        console.print(f"8. suggestions: from the markers of {len(keys)} keyframes (every 4th frame), the other "
                      f"{err.size} markers suggested in {t_prop:.1f} s, {100 * np.mean(err <= 4.0):.0f} % within 4 px of the "
                      f"drawn ones (median {np.median(err):.2f} px); written to propagate/drawing.json (not yet confirmed; "
                      f"celproxy annotate shows them)")
        summary["steps"].append({"step": "propagate", "keyframes": len(keys), "suggested": int(err.size),
                                 "within_4px": float(np.mean(err <= 4.0)), "median_px": float(np.median(err))})
        atomic_write_json(tmp / "summary.json", summary)
    console.print(f"wrote {output}/: summary.json, synth/ (drawing.json, camera.json, truth.json, frames/), "
                  "align/ (camera.json, alignment.json), solve/ (proxy.json, proxy.glb, proxy.usdc, skeleton.bvh, skeleton.glb, "
                  "report.json, ...)" + wrote_sim + ", preview/ (preview_NNNN.png, preview.mp4), propagate/ (drawing.json, frames/)")
    return summary
