"""``celproxy composite``: the renders of ``celproxy simulate`` composited back onto the drawing.

Reads the drawing (``celproxy.drawing``), the sim folder (``sim.json``, its ``proxy.json`` and
renders), composites every rendered frame (:func:`celproxy.compositing.blend.composite`) and writes,
all at once (:func:`celproxy.io.outdir.output_folder`), ``frame_NNNN.png`` per frame (NNNN = drawn
frame index + 1), ``composite.mp4`` or ``composite.gif`` and ``composite.json``. See
``docs/compositing.md``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..compositing.blend import composite
from ..compositing.depth import COMPOSITE_SETTINGS, CompositeSettings, limb_half_widths
from ..compositing.frames import frame_limbs, is_uniform_downscale, upscale_passes
from ..errors import InputError
from ..io.atomic import dumps_json
from ..io.drawing_json import drawing_files, read_drawing
from ..io.exr import read_depth_exr
from ..io.images import read_image, read_rgb_frames, size_of
from ..io.outdir import check_output_folder, output_folder
from ..io.proxy_json import read_proxy
from ..io.sim_json import SimRun, check_sim_files, read_sim
from ..io.video import VIDEO_KINDS, VideoUnavailable, write_video

__all__ = ["CompositeResult", "run_composite", "VIDEO_CHOICES"]

#: What ``video=`` accepts.
VIDEO_CHOICES: tuple[str, ...] = VIDEO_KINDS + ("none",)


@dataclass(frozen=True)
class CompositeResult:
    """What :func:`run_composite` wrote.

    out_dir : the output folder. frames : the drawn frames composited (0-based), in order.
    images : their ``frame_NNNN.png`` files. video : the video file, or None. video_kind : ``"mp4"``,
    ``"gif"`` or None. eta_sources : per frame, where ηʰ came from (``segmentation`` or ``threshold``).
    behind_pixels : per frame, the number of pixels where the drawing was put behind an element.
    seconds_per_frame : mean time to read, composite and write one frame. notes : remarks (a video
    fallback, limbs without depth).
    """

    out_dir: Path
    frames: tuple[int, ...]
    images: tuple[Path, ...]
    video: Path | None
    video_kind: str | None
    eta_sources: tuple[str, ...]
    behind_pixels: tuple[int, ...]
    seconds_per_frame: float
    notes: tuple[str, ...] = ()


def _drawn_marker_offset(drawing, proxy) -> float:
    """Median distance (px) between the drawing's markers and the proxy's attachment points projected
    through the proxy's cameras, over the markers both have (0 when none are shared)."""
    shared = [m for m in proxy.markers if m in drawing.markers]
    if not shared:
        return 0.0
    P = proxy.points[:, [proxy.markers.index(m) for m in shared]]
    uv = proxy.camera.frames(proxy.n_frames).project(P)
    d = np.linalg.norm(uv - drawing.points[:, [drawing.markers.index(m) for m in shared]], axis=-1)
    d = d[np.isfinite(d)]
    return float(np.median(d)) if d.size else 0.0


def _validate(drawing_path: Path, sim_dir: Path, out_dir: Path):
    if not sim_dir.exists():
        raise InputError("the simulation folder does not exist (write it with `celproxy simulate`)", source=str(sim_dir))
    drawing = read_drawing(drawing_path)
    sim = read_sim(sim_dir / "sim.json") if sim_dir.is_dir() else read_sim(sim_dir)
    src = sim.source
    if not sim.frames:
        raise InputError("the simulation rendered no frames (it was run with --no-render); render it with "
                         "`celproxy simulate` first", source=src, field="frames")
    check_sim_files(sim)
    proxy = read_proxy(sim.proxy)
    if drawing.n_frames != proxy.n_frames:
        raise InputError(f"the drawing has {drawing.n_frames} frames but the proxy {sim.proxy} has {proxy.n_frames}; "
                         "the sim must be built from this drawing's proxy", source=str(drawing_path), field="frames")
    w, h = drawing.image_size
    if tuple(sim.image_size) != (w, h) and not is_uniform_downscale(tuple(sim.image_size), (w, h)):
        raise InputError(f"the renders are {sim.image_size[0]}x{sim.image_size[1]} but the drawing {drawing_path} is "
                         f"{w}x{h}; render at the drawing's size or a uniform fraction of it (simulate --resolution)",
                         source=src, field="image_size")
    if tuple(proxy.image_size) != (w, h):
        raise InputError(f"the proxy is for {proxy.image_size[0]}x{proxy.image_size[1]} images but the drawing is {w}x{h}",
                         source=sim.proxy, field="image_size")
    # the attachment points lie on the drawn markers (level 1 is exact in the image): a drawing whose markers
    # lie elsewhere is another shot's, however many frames it has
    off = _drawn_marker_offset(drawing, proxy)
    if off > COMPOSITE_SETTINGS.same_drawing_px:
        raise InputError(f"this is not the drawing the proxy {sim.proxy} was solved from: its markers lie {off:.0f} px "
                         "(median) from the proxy's attachment points", source=str(drawing_path), field="points")
    for k, fr in enumerate(sim.frames):
        if fr.frame >= drawing.n_frames:
            raise InputError(f"frame index {fr.frame} is outside the drawing {drawing_path}, which has "
                             f"{drawing.n_frames} frames (0..{drawing.n_frames - 1})", source=src, frame=fr.frame,
                             field=f"frames[{k}].frame")
        img = drawing.images[fr.frame]
        if img is None:
            raise InputError("this frame has no image; compositing needs the drawn frame", source=str(drawing_path),
                             frame=fr.frame, field="image")
        for key, p in (("image", img), ("segmentation", drawing.segmentations[fr.frame])):
            if p is not None and not Path(p).is_file():
                raise InputError(f"the {key} file {p} does not exist", source=str(drawing_path), frame=fr.frame, field=key)
    return drawing, sim, proxy


def _composite_one(drawing, sim: SimRun, proxy, k: int, settings: CompositeSettings, drawing_path: str):
    fr = sim.frames[k]
    i = fr.frame
    src = sim.source
    w, h = drawing.image_size
    image = read_image(drawing.images[i], source=drawing_path, frame=i, field="image")
    if size_of(image) != (w, h):
        raise InputError(f"the image {drawing.images[i]} is {size_of(image)[0]}x{size_of(image)[1]}, expected "
                         f"{w}x{h} (the drawing's image_size)", source=drawing_path, frame=i, field="image")
    seg = None
    if drawing.segmentations[i] is not None:
        seg = read_image(drawing.segmentations[i], source=drawing_path, frame=i, field="segmentation")
        if size_of(seg) != (w, h):
            raise InputError(f"the segmentation {drawing.segmentations[i]} is {size_of(seg)[0]}x{size_of(seg)[1]}, "
                             f"expected {w}x{h}", source=drawing_path, frame=i, field="segmentation")
    fld = f"frames[{k}]"
    rw, rh = sim.image_size  # the renders' size: the drawing's, or a uniform fraction of it
    beauty = read_image(fr.beauty, source=src, frame=i, field=f"{fld}.beauty")
    if size_of(beauty) != (rw, rh):
        raise InputError(f"the render {fr.beauty} is {size_of(beauty)[0]}x{size_of(beauty)[1]} but the renders are "
                         f"{rw}x{rh} (sim.json's image_size)", source=src, frame=i, field=f"{fld}.beauty")
    if beauty.ndim != 3 or beauty.shape[2] not in (2, 4):
        raise InputError(f"the beauty pass {fr.beauty} has no alpha channel; expected RGBA (straight alpha)",
                         source=src, frame=i, field=f"{fld}.beauty")
    if beauty.shape[2] == 2:
        beauty = np.concatenate([np.repeat(beauty[..., :1], 3, axis=2), beauty[..., 1:]], axis=2)
    try:
        depth_r = read_depth_exr(fr.depth, shape=(rh, rw))
    except InputError as exc:
        raise exc.with_context(frame=i, field=f"{fld}.depth") from None
    eta_r = None
    if fr.mask is not None:
        mask = read_image(fr.mask, source=src, frame=i, field=f"{fld}.mask")
        if size_of(mask) != (rw, rh):
            raise InputError(f"the mask {fr.mask} is {size_of(mask)[0]}x{size_of(mask)[1]}, expected {rw}x{rh}",
                             source=src, frame=i, field=f"{fld}.mask")
        eta_r = mask if mask.ndim == 2 else mask[..., 0]
    if (rw, rh) != (w, h):
        beauty, depth_r, eta_r = upscale_passes(beauty, depth_r, eta_r, (w, h))
    names, segs, deps, radii, focal = frame_limbs(proxy, drawing, i)
    hw = limb_half_widths(radii, deps, focal, settings)
    return names, composite(image, segs, deps, beauty, depth_r, eta_r=eta_r, segmentation=seg, half_widths=hw,
                            depth_scale=sim.depth_scale, settings=settings)


def run_composite(
    drawing_path: str | os.PathLike,
    sim_dir: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    video: str = "mp4",
    progress: Callable[[int, int], None] | None = None,
    settings: CompositeSettings = COMPOSITE_SETTINGS,
    force: bool = False,
) -> CompositeResult:
    """Composite the renders in ``sim_dir`` onto the drawing ``drawing_path``, into ``out_dir``.

    Parameters
    ----------
    drawing_path : the ``celproxy.drawing`` file (its frames' images are needed).
    sim_dir : the folder ``celproxy simulate`` wrote (``sim.json`` and its renders), or its ``sim.json``.
    out_dir : the output folder: created, or replaced when celproxy wrote it; written all at once.
    video : ``"mp4"`` (falls back to ``"gif"`` with a note when there is no ffmpeg), ``"gif"`` or ``"none"``.
    progress : called as ``progress(done, total)`` after each frame.

    Raises
    ------
    InputError
        A missing or malformed file, a frame outside the drawing, renders of another size; the message
        names the file, the frame and the field.
    """
    if video not in VIDEO_CHOICES:
        raise ValueError(f"video must be one of {', '.join(VIDEO_CHOICES)}; got {video!r}")
    drawing_path, sim_dir, out_dir = Path(drawing_path), Path(sim_dir), Path(out_dir)
    check_output_folder(out_dir, inputs=[drawing_path, sim_dir], force=force)
    drawing, sim, proxy = _validate(drawing_path, sim_dir, out_dir)
    inputs = [*drawing_files(drawing_path, drawing), sim_dir, Path(sim.source), sim.proxy]
    n = len(sim.frames)
    notes: list[str] = []
    records = []
    times = []
    with output_folder(out_dir, inputs=inputs, force=force) as tmp:
        files = []
        for k, fr in enumerate(sim.frames):
            t0 = time.perf_counter()
            names, res = _composite_one(drawing, sim, proxy, k, settings, str(drawing_path))
            name = f"frame_{fr.frame + 1:04d}.png"
            _save_png(res.image, tmp / name)
            dt = time.perf_counter() - t0
            times.append(dt)
            files.append(name)
            if not names:
                notes.append(f"frame {fr.frame}: no limb has both markers' 2D position and depth; "
                             "the drawing stays in front of everything")
            records.append({
                "frame": fr.frame, "image": name, "eta_source": res.drawing.source,
                "limbs": list(names),
                "figure_pixels": int(res.drawing.eta.sum()),
                "behind_pixels": int(res.behind.sum()),
                "seconds": round(dt, 4),
            })
            if progress is not None:
                progress(k + 1, n)
        video_path, video_kind = None, None
        if video != "none":
            kind = video
            try:
                write_video(read_rgb_frames([tmp / f for f in files]), tmp / f"composite.{kind}", sim.fps, kind)
            except VideoUnavailable as exc:
                notes.append(f"mp4 not written ({exc}); wrote composite.gif instead")
                kind = "gif"
                write_video(read_rgb_frames([tmp / f for f in files]), tmp / "composite.gif", sim.fps, kind)
            video_kind, video_path = kind, out_dir / f"composite.{kind}"
        spf = float(np.mean(times)) if times else 0.0
        doc = {
            "format": "celproxy.composite", "version": 1,
            "drawing": str(drawing_path.absolute()), "sim": str(Path(sim.source).absolute()),
            "image_size": list(drawing.image_size), "fps": sim.fps, "depth_units": sim.depth_units,
            "frames": records,
            "video": None if video_kind is None else f"composite.{video_kind}",
            "seconds_per_frame": round(spf, 4),
            "settings": {k: getattr(settings, k) for k in settings.__dataclass_fields__},
            "notes": notes,
        }
        (tmp / "composite.json").write_text(dumps_json(doc), encoding="utf-8")
    return CompositeResult(
        out_dir=out_dir, frames=sim.frame_indices, images=tuple(out_dir / f for f in files), video=video_path,
        video_kind=video_kind, eta_sources=tuple(r["eta_source"] for r in records),
        behind_pixels=tuple(r["behind_pixels"] for r in records), seconds_per_frame=spf, notes=tuple(notes),
    )


def _save_png(image: np.ndarray, path: Path) -> None:
    from PIL import Image

    Image.fromarray(image, "RGB").save(path, format="PNG", compress_level=1)
