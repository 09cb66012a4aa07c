"""Tasks: one user-facing job each, from paths to results (io → pipeline). The CLI and the demo call these."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from .config import CAMERA_WEIGHTS, REGISTRATION_WEIGHTS, SKELETON_WEIGHTS, CameraWeights, RegistrationWeights
from .errors import InputError
from .io.camera_json import read_camera
from .io.drawing_json import drawing_files, read_drawing
from .io.mocap import read_clip
from .pipeline import align_prior
from .synth import facing_yaw

__all__ = ["parse_range", "parse_weights", "run_align", "load_images", "run_solve", "summary_lines", "run_find_prior",
           "choose_prior"]


def parse_range(text: str | None) -> tuple[int, int | None]:
    if not text:
        return 0, None
    try:
        a, b = text.split(":")
        start = int(a) if a.strip() else 0
        stop = int(b) if b.strip() else None
    except ValueError:
        raise InputError(f"expected START:END in clip frames (e.g. 120:480), got {text!r}", field="prior-range") from None
    if start < 0 or (stop is not None and stop <= start + 1):
        raise InputError(f"the range {text!r} holds fewer than two frames", field="prior-range")
    return start, stop


def parse_weights(items: tuple[str, ...] | list[str] | None) -> tuple[CameraWeights, RegistrationWeights]:
    """``NAME=VALUE`` overrides of :class:`CameraWeights` and :class:`RegistrationWeights` fields."""
    cam, reg = {}, {}
    cam_fields = {f.name: f.type for f in fields(CameraWeights)}
    reg_fields = {f.name: f.type for f in fields(RegistrationWeights)}
    for item in items or ():
        name, sep, value = item.partition("=")
        name = name.strip().replace("-", "_")
        target = cam if name in cam_fields else reg if name in reg_fields else None
        if not sep or target is None:
            raise InputError(
                f"expected NAME=VALUE with NAME one of {', '.join(list(cam_fields) + list(reg_fields))}; got {item!r}",
                field="weight",
            )
        kind = (cam_fields | reg_fields)[name]
        try:
            target[name] = value if kind in ("str", str) else (int(value) if kind in ("int", int) else float(value))
        except ValueError:
            raise InputError(f"{name}: expected a number, got {value!r}", field="weight") from None
    return replace(CAMERA_WEIGHTS, **cam), replace(REGISTRATION_WEIGHTS, **reg)


def run_align(drawing_path: Path, prior_path: Path, *, view=None, camera_path: Path | None = None,
              focal: float | None = None, band: int | None = None, prior_range: str | None = None,
              markers_map: Path | None = None, weights: tuple[str, ...] | None = None,
              output: Path | None = None, extra_inputs: tuple = (), force: bool = False):
    """Load, align (pipeline.align_prior), and return an :class:`AlignRun`.

    ``output``: the folder the caller will write; checked against every input (``extra_inputs`` too)
    before the fit, so a run that could not write its result fails at once.
    """
    from .io.outdir import check_output_folder

    from .core.drawing import with_derived_markers

    cam_w, reg_w = parse_weights(weights)
    drawing = read_drawing(drawing_path)
    inputs = [*drawing_files(drawing_path, drawing), prior_path, camera_path, markers_map, *extra_inputs]
    drawing, derived = with_derived_markers(drawing)
    if output is not None:
        check_output_folder(output, inputs=inputs, force=force)
    clip = read_clip(prior_path, markers_map=markers_map)
    start, stop = parse_range(prior_range)
    start_in_clip = max(start - clip.first_frame, 0)
    stop_in_clip = None if stop is None else stop - clip.first_frame
    if clip.motion.n_frames < 2:
        raise InputError(f"the clip has {clip.motion.n_frames} frame; a motion prior needs at least 2",
                         source=str(prior_path), field="Frames")
    if start_in_clip >= clip.motion.n_frames - 1:
        raise InputError(f"--prior-range starts past the clip's {clip.motion.n_frames} frames", field="prior-range")
    motion = clip.motion.slice(start_in_clip, stop_in_clip)
    markers = motion.markers(clip.profile)
    camera = read_camera(camera_path, n_frames=drawing.n_frames) if camera_path else None
    if camera is not None and tuple(camera.image_size) != tuple(drawing.image_size):
        raise InputError(f"the camera is for {camera.image_size[0]}x{camera.image_size[1]} images but the drawing "
                         f"{drawing_path} is {drawing.image_size[0]}x{drawing.image_size[1]}", source=str(camera_path),
                         field="image_size")
    yaw = facing_yaw(markers[0], clip.profile.markers)
    world_view = None if view is None else ((view[0] + yaw + 180.0) % 360.0 - 180.0, view[1])
    al = align_prior(drawing, markers, clip.profile.markers, motion.fps,
                     view=world_view, camera=camera, focal=focal, band=band,
                     camera_weights=cam_w, registration_weights=reg_w)
    # a mirrored prior's view is in the reflected world, where the character faces −yaw
    facing = -yaw if al.mirrored else yaw
    rel = ((al.view[0] - facing + 180.0) % 360.0 - 180.0, al.view[1])
    return AlignRun(al, clip, motion, markers, rel, clip.first_frame + start_in_clip, tuple(inputs), drawing, derived)


@dataclass(frozen=True, eq=False)
class AlignRun:
    """What ``run_align`` found: the alignment, the clip, the part of it used (``motion``, its
    ``markers`` (N, M, 3) in ``clip.profile.markers`` order), the view relative to the character,
    and the file frame the used part starts at."""

    alignment: object
    clip: object
    motion: object
    markers: object
    relative_view: tuple[float, float]
    first_frame: int
    #: Every file and folder the run read (the drawing, its images, the prior, the camera, the map).
    inputs: tuple = ()
    #: The drawing as fitted: the file's, with the markers it lacks derived where its others define them.
    drawing: object = None
    #: {derived marker: the two drawn markers it is the midpoint of} (core.drawing.DERIVED_MARKERS).
    derived: dict = field(default_factory=dict)



def load_images(paths) -> list:
    """Per frame, the image as an array (H, W) or (H, W, 3|4) uint8, or None where there is no file."""
    import numpy as np
    from PIL import Image

    out = []
    for p in paths:
        if p is None or not Path(p).exists():
            out.append(None)
            continue
        with Image.open(p) as im:
            out.append(np.asarray(im.convert("RGBA") if im.mode in ("RGBA", "LA", "P") else
                                  (im.convert("L") if im.mode in ("L", "1", "I", "I;16") else im.convert("RGB"))))
    return out


def parse_pca_dims(value: str | int | None) -> int | None:
    """``--pca-dims``: a whole number of dimensions, or ``all`` (the full space). None: the default."""
    if value is None:
        return SKELETON_WEIGHTS.pca_dims
    if isinstance(value, str) and value.strip().lower() == "all":
        return None
    try:
        n = int(value)
    except (TypeError, ValueError):
        raise InputError(f"expected a whole number or 'all', got {value!r}", field="pca-dims") from None
    if n < 1:
        raise InputError(f"expected at least 1 dimension, got {n}", field="pca-dims")
    return n


def run_solve(drawing_path: Path, prior_path: Path, output: Path, *, view=None, camera_path: Path | None = None,
              levels: tuple[str, ...] = ("points", "volumes"), points: tuple[str, ...] | None = None,
              focal: float | None = None, band: int | None = None, prior_range: str | None = None,
              markers_map: Path | None = None, weights: tuple[str, ...] | None = None,
              pca_set: tuple[Path, ...] = (), pca_dims: str | int | None = None, force: bool = False,
              progress=None) -> tuple:
    """``celproxy solve``: the whole chain, written into ``output`` (replaced as a whole).

    ``progress(step)`` is called with a short description as each step starts. Returns (SolveResult, the
    files written, the summary's lines).
    """
    say = progress or (lambda step: None)
    import numpy as np

    from .io.alignment_json import view_to_dict, write_alignment
    from .io.atomic import atomic_write_json, atomic_write_text
    from .io.camera_json import write_camera
    from .io.outdir import check_output_folder, output_folder
    from .io.proxy_json import report_to_dict, write_proxy
    from .pipeline import LEVELS, solve_proxy

    bad = [lv for lv in levels if lv not in LEVELS]
    if bad or not levels:
        raise InputError(f"unknown level(s) {', '.join(bad) or '(none)'}; expected points, volumes or skeleton", field="levels")
    library = Path(prior_path) if Path(prior_path).is_dir() else None
    drawing = read_drawing(drawing_path)
    check_output_folder(output, inputs=[*drawing_files(drawing_path, drawing), prior_path, camera_path, markers_map,
                                        *pca_set], force=force)
    chosen = None
    if library is not None:
        if prior_range is not None:
            raise InputError("--prior-range needs a single clip, not a library folder", field="prior-range")
        say(f"searching {library} for a prior")
        prior_path, prior_range, chosen = choose_prior(drawing_path, prior_path)
    if "volumes" in levels and "points" not in levels:
        levels = ("points",) + tuple(levels)  # the volumes' axes are the attachment points
    say(f"fitting the prior to {drawing.n_frames} frames: time warp, view, camera")
    run = run_align(drawing_path, prior_path, view=view, camera_path=camera_path, focal=focal,
                    band=band, prior_range=prior_range, markers_map=markers_map, weights=weights,
                    extra_inputs=(library, *pca_set))  # the output was checked above, before the search
    al, clip, rel, first = run.alignment, run.clip, run.relative_view, run.first_frame
    images = masks = None
    if "volumes" in levels:
        images = load_images(drawing.images)
        masks = [None if m is None else (np.asarray(m)[..., 0] if np.asarray(m).ndim == 3 else np.asarray(m)) > 0
                 for m in load_images(drawing.segmentations)]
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
                       pca_sets=sets, skeleton_weights=replace(SKELETON_WEIGHTS, pca_dims=parse_pca_dims(pca_dims)))
    say(f"solving the levels {', '.join(levels)}")
    result = solve_proxy(run.drawing, al, levels=tuple(levels), point_markers=points, images=images, masks=masks,
                         **skel_kw)
    if result.skeleton is not None:
        result = replace(result, proxy=replace(result.proxy, skeleton="skeleton.bvh"))
    view_d = view_to_dict(al, rel)
    report = report_to_dict(result, view=view_d)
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
    written = ["proxy.json", "camera.json", "alignment.json", "report.json", "report.txt"]
    with output_folder(output, inputs=run.inputs, force=force) as tmp:
        write_proxy(result.proxy, tmp / "proxy.json", prior_file=clip.name, view=view_d, prior_search=chosen)
        write_camera(result.proxy.camera, tmp / "camera.json")
        write_alignment(al, tmp / "alignment.json", prior_file=clip.name, first_frame=first, relative_view=rel)
        atomic_write_json(tmp / "report.json", report)
        atomic_write_text(tmp / "report.txt", "\n".join(lines) + "\n")
        from .io.gltf import write_proxy_glb
        from .io.usd import write_proxy_usda

        write_proxy_glb(result.proxy, tmp / "proxy.glb")
        write_proxy_usda(result.proxy, tmp / "proxy.usda")
        written += ["proxy.glb", "proxy.usda"]
        if result.skeleton is not None:
            from .io.bvh import write_bvh
            from .io.gltf_skin import write_skeleton_glb

            write_bvh(result.skeleton.motion, tmp / "skeleton.bvh")
            write_skeleton_glb(result.skeleton.motion, tmp / "skeleton.glb")
            written += ["skeleton.bvh", "skeleton.glb"]
    return result, [output / w for w in written], lines


def summary_lines(result, rel) -> list[str]:
    """A short text summary of a solve."""
    import numpy as np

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
        lines.append(f"skeleton: {sk.motion.skeleton.n_joints} joints on the prior's hierarchy, PCA {sk.subspace.basis.shape[1]} "
                     f"dimensions ({sk.subspace.explained:.1%} of the set's variance); joints within {gap.max() * 100:.1f} cm "
                     "of the solved markers")
    if p.volumes:
        src = [s for v in p.volumes for s in v.source]
        lines.append(f"collision volumes: {len(p.volumes)} cylinders, {len(p.spheres)} spheres; radii from "
                     + ", ".join(f"{k} {src.count(k)}" for k in ("box", "scan", "interpolated", "default") if src.count(k)))
    lines += [f"warning: {w}" for w in result.warnings]
    return lines


def run_find_prior(drawing_path: Path, library: Path, *, top: int = 5, rebuild: bool = False):
    """``celproxy find-prior``: (the library, the ranked :class:`~celproxy.prior.search.SearchResult`)."""
    from .io.library import load_library
    from .prior.search import search_library

    if top < 1:
        raise InputError(f"--top must be at least 1, got {top}", field="top")
    drawing = read_drawing(drawing_path)
    lib = load_library(library, rebuild=rebuild)
    return lib, search_library(drawing, lib.clips, top=top)


def choose_prior(drawing_path: Path, library: Path) -> tuple[Path, str, dict]:
    """The best clip of a library for a drawing: (its path, a --prior-range around the match, the match)."""
    lib, res = run_find_prior(drawing_path, library, top=1)
    m = res.best
    clip = lib.clip(m.clip)
    pad = max((m.end_frame - m.start_frame) // 4, 1)
    last = clip.first_frame + clip.n_frames
    prior_range = f"{max(m.start_frame - pad, clip.first_frame)}:{min(m.end_frame + 1 + pad, last)}"
    return Path(m.path), prior_range, {"library": str(lib.root), **m.to_dict()}
