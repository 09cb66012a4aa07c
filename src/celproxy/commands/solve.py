"""``celproxy solve``: the whole chain (time warp, view, camera, the three proxy levels), paths to files.

:func:`run_solve` reads the drawing, chooses the prior from a library folder if given one
(:mod:`.find_prior`), fits it (:func:`.align.run_align`), reads the images for level 2
(:mod:`celproxy.io.images`), solves the levels (:func:`celproxy.pipeline.solve_proxy`) and writes the
output folder as a whole: proxy.json, camera.json, alignment.json, report.json, report.txt, proxy.glb,
proxy.usdc (proxy.usda with ``usd_ascii``), and with the skeleton level skeleton.bvh and skeleton.glb.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ..io.drawing_json import drawing_files, read_drawing
from ..io.images import read_frame_images
from ..io.mocap import read_clip
from ..pipeline import SolveResult, solve_proxy
from .align import run_align, write_align
from .find_prior import choose_prior
from .options import parse_levels, parse_names, parse_pca_dims, parse_weights

__all__ = ["SolveRun", "run_solve", "summary_lines"]


class SolveRun(NamedTuple):
    """What :func:`run_solve` did: the result, the files written (paths in the output folder) and the
    summary's lines (report.txt)."""

    result: SolveResult
    files: list[Path]
    lines: list[str]


def run_solve(drawing_path: Path, prior_path: Path, output: Path, *, view=None, camera_path: Path | None = None,
              levels: str | tuple[str, ...] = ("points", "volumes"), points: str | tuple[str, ...] | None = None,
              focal: float | None = None, band: int | None = None, prior_range: str | None = None,
              markers_map: Path | None = None, weights=None,
              pca_set: tuple[Path, ...] = (), pca_dims: str | int | None = None, force: bool = False,
              usd_ascii: bool = False, confirmed_only: bool = False, height: float | None = None,
              progress: Callable[[str], None] | None = None) -> SolveRun:
    """``celproxy solve``: the whole chain, written into ``output`` (replaced as a whole).

    ``levels``, ``points``: names or comma-separated text; ``weights``: ``SECTION.NAME=VALUE`` overrides;
    ``progress(step)`` is called with a short description as each step starts.
    """
    say = progress or (lambda step: None)
    from ..io.alignment_json import view_to_dict
    from ..io.atomic import atomic_write_json, atomic_write_text
    from ..io.outdir import check_output_folder, output_folder
    from ..io.proxy_json import report_to_dict, write_proxy

    output = Path(output)
    levels = parse_levels(levels)
    points = parse_names(points) if isinstance(points, str) else points
    settings = parse_weights(weights)
    settings = replace(settings, skeleton=replace(settings.skeleton, pca_dims=parse_pca_dims(pca_dims)))
    library = Path(prior_path) if Path(prior_path).is_dir() else None
    drawing = read_drawing(drawing_path)
    drawing = drawing.confirmed_only() if confirmed_only else drawing.with_suggestions()  # suggestions count as drawn
    check_output_folder(output, inputs=[*drawing_files(drawing_path, drawing), prior_path, camera_path, markers_map,
                                        *pca_set], force=force)
    chosen = None
    if library is not None:
        if prior_range is not None:
            raise InputError("--prior-range needs a single clip, not a library folder", field="prior-range")
        say(f"searching {library} for a prior")
        prior_path, prior_range, chosen = choose_prior(drawing_path, prior_path, drawing=drawing)
    say(f"fitting the prior to {drawing.n_frames} frames: time warp, view, camera")
    run = run_align(drawing_path, prior_path, view=view, camera_path=camera_path, focal=focal,
                    band=band, prior_range=prior_range, markers_map=markers_map, weights=settings,
                    extra_inputs=(library, *pca_set), drawing=drawing, height=height)  # the output was checked above
    al, clip, rel = run.alignment, run.clip, run.relative_view
    images = masks = None
    if "volumes" in levels:
        from ..compositing.depth import figure_from_segmentation

        images = read_frame_images(drawing.images, source=str(drawing_path), field="image", size=drawing.image_size)
        # a mask read as composite reads it: its alpha, else what is not its black or white background
        masks = [None if m is None else figure_from_segmentation(m)
                 for m in read_frame_images(drawing.segmentations, source=str(drawing_path), field="segmentation",
                                            size=drawing.image_size)]
    skel_kw = {}
    if "skeleton" in levels:
        cols = [clip.profile.markers.index(m) for m in al.markers]
        sets = []
        for path in pca_set:
            extra = read_clip(path, markers_map=markers_map)
            missing = [m for m in al.markers if m not in extra.profile.markers]
            if missing:
                raise InputError(f"the PCA clip lacks markers {', '.join(missing)}", source=str(path), field="pca-set")
            sets.append(extra.markers()[:, [extra.profile.markers.index(m) for m in al.markers]])
        skel_kw = dict(prior_motion=run.motion, prior_profile=clip.profile, prior_markers=run.markers[:, cols],
                       pca_sets=sets)
    say(f"solving the levels {', '.join(levels)}")
    result = solve_proxy(run.drawing, al, levels=levels, point_markers=points, images=images, masks=masks,
                         settings=settings, **skel_kw)
    # the prior's frames as the file numbers them (a dropped reference pose, --prior-range), as alignment.json
    result = replace(result, proxy=replace(result.proxy, prior_frames=result.proxy.prior_frames + run.first_frame))
    if result.skeleton is not None:
        result = replace(result, proxy=replace(result.proxy, skeleton="skeleton.bvh"))
    view_d = view_to_dict(al, rel)
    report = report_to_dict(result, view=view_d)
    report["drawing"] = str(Path(drawing_path).absolute())  # what `celproxy preview` draws over
    lines = summary_lines(result, rel)
    if run.derived:
        report["derived_markers"] = {m: list(pair) for m, pair in run.derived.items()}
        lines.insert(1, "derived markers (not in the drawing): " + ", ".join(
            f"{m} between {a} and {b}" for m, (a, b) in run.derived.items()))
    if chosen is not None:
        report["prior_search"] = chosen
        lines.insert(0, f"prior chosen from {chosen['library']}: {chosen['clip']} frames {prior_range} "
                        f"(search cost {chosen['cost']:.4f})")
    say(f"writing {output}")
    with output_folder(output, inputs=run.inputs, force=force) as tmp:
        def others() -> list[str]:  # written while a long sequence's USD stage is written aside
            write_proxy(result.proxy, tmp / "proxy.json", prior_file=clip.name, view=view_d, prior_search=chosen)
            # the camera written is the proxy's (the alignment's, over the drawing's frames)
            names = ["proxy.json"] + write_align(replace(run, alignment=replace(al, camera=result.proxy.camera)), tmp)
            atomic_write_json(tmp / "report.json", report)
            atomic_write_text(tmp / "report.txt", "\n".join(lines) + "\n")
            return names + ["report.json", "report.txt"]

        from ..io.exports import write_exports

        written = write_exports(result.proxy, None if result.skeleton is None else result.skeleton.motion, tmp,
                                usd_ascii=usd_ascii, others=others)
    return SolveRun(result, [output / w for w in written], lines)


def summary_lines(result: SolveResult, rel: tuple[float, float]) -> list[str]:
    """A short text summary of a solve (``rel``: the view relative to the character, degrees)."""
    al = result.alignment
    err = result.reprojection_px
    p = result.proxy
    lines = [
        f"{p.n_frames} frames, {len(p.markers)} markers; view azimuth {rel[0]:.1f}°, elevation {rel[1]:.1f}° "
        f"({'found' if al.view_search is not None else 'given'}{', mirrored' if al.mirrored else ''}); "
        f"camera {'estimated' if al.camera_estimated else 'given'}",
        f"time warp cost {al.warp.cost:.4f}; prior reprojection RMS {al.rms_px:.2f} px",
        f"attachment points: reprojection max {np.nanmax(err):.4f} px over {int(np.isfinite(err).sum())} drawn markers; "
        f"{int(p.filled.sum())} filled",
    ]
    if result.skeleton is not None:
        sk = result.skeleton
        gap = np.linalg.norm(sk.markers - sk.solved, axis=-1)
        if sk.lengths is not None:  # the drawing's proportions
            planted = int((sk.contacts >= 0).sum())
            lines.append(f"skeleton: {sk.motion.skeleton.n_joints} joints on the prior's hierarchy, its bones scaled to the "
                         f"drawing's {len(sk.lengths.lengths)} segment lengths; {planted} planted foot-frames; joints within "
                         f"{gap.max() * 100:.1f} cm of the solved markers")
        else:
            lines.append(f"skeleton: {sk.motion.skeleton.n_joints} joints on the prior's hierarchy, PCA {sk.subspace.basis.shape[1]} "
                         f"dimensions ({sk.subspace.explained:.1%} of the set's variance); joints within {gap.max() * 100:.1f} cm "
                         "of the solved markers")
    if p.volumes:
        src = [s for v in p.volumes for s in v.source]
        lines.append(f"collision volumes: {len(p.volumes)} cylinders, {len(p.spheres)} spheres; radii from "
                     + ", ".join(f"{k} {src.count(k)}" for k in ("box", "scan", "borrowed", "interpolated", "default") if src.count(k)))
    lines += [f"warning: {w}" for w in result.warnings]
    return lines


