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
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from ..config import DEFAULT_LIMB_RADII
from ..core.camera import Camera
from ..core.markers import LIMBS
from ..errors import InputError
from ..io.atomic import dumps_json
from ..io.drawing_json import drawing_files, read_drawing
from ..io.exr import read_depth_exr
from ..io.outdir import check_output_folder, output_folder
from ..io.proxy_json import read_proxy
from ..io.sim_json import SimRun, check_sim_files, read_sim
from ..io.video import VIDEO_KINDS, VideoUnavailable, write_video
from .blend import composite
from .depth import COMPOSITE_SETTINGS, CompositeSettings, limb_half_widths

__all__ = ["CompositeResult", "run_composite", "frame_limbs", "VIDEO_CHOICES"]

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


def _read_image(path: str, *, source: str, frame: int, field: str) -> np.ndarray:
    """An image file as an array: (H, W) / (H, W, 2|3|4) uint8, or (H, W) uint16 for 16-bit gray."""
    from PIL import Image, UnidentifiedImageError

    if not Path(path).is_file():
        raise InputError(f"the image {path} does not exist", source=source, frame=frame, field=field)
    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            if mode in ("I;16", "I;16B", "I;16L"):
                return np.asarray(im, dtype=np.uint16)
            if mode in ("I", "F"):
                a = np.asarray(im, dtype=np.float64)
                top = a.max() if a.max() > 255 else 255.0
                return np.clip(a / top, 0, 1).astype(np.float32)
            if mode == "P":
                im = im.convert("RGBA" if "transparency" in im.info else "RGB")
            elif mode == "PA":
                im = im.convert("RGBA")
            elif mode == "1":
                im = im.convert("L")
            elif mode not in ("L", "LA", "RGB", "RGBA"):
                im = im.convert("RGBA" if "A" in mode or "transparency" in im.info else "RGB")
            elif mode in ("L", "RGB") and "transparency" in im.info:
                im = im.convert("LA" if mode == "L" else "RGBA")
            return np.asarray(im)
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"not a readable image ({exc})", source=path, frame=frame, field=field) from None


def _size_of(a: np.ndarray) -> tuple[int, int]:
    return (a.shape[1], a.shape[0])


def frame_limbs(proxy, drawing, frame: int):
    """The limbs of one frame as arrays, for :func:`~celproxy.compositing.blend.composite`.

    Each limb of :data:`celproxy.core.markers.LIMBS` whose two markers have a 2D position and a depth:
    2D from the drawn markers where drawn, else the proxy's attachment points projected; depth the
    attachment points' camera-space z (``proxy.camera.depth(proxy.points)``); radii from the proxy's
    collision volume of that limb, else :data:`celproxy.config.DEFAULT_LIMB_RADII`.

    Returns
    -------
    names : tuple of str (L,) — the limbs kept.
    segments : (L, 2, 2) float, pixels. depths : (L, 2) float, metres. radii : (L, 2) float, metres.
    focal : float, pixels — the frame's focal length.
    """
    i = frame
    c = 0 if proxy.camera.n_frames == 1 else i
    cam = Camera(proxy.camera.K[c], proxy.camera.R[c], proxy.camera.t[c], proxy.camera.image_size)
    P = proxy.points[i:i + 1]
    z, x = cam.depth(P)[0], cam.project(P)[0]  # (M,) metres, (M, 2) pixels
    pcol = {m: k for k, m in enumerate(proxy.markers)}
    dcol = {m: k for k, m in enumerate(drawing.markers)}
    vols = {v.name: v for v in proxy.volumes}
    vols_by_ends = {(v.start, v.end): v for v in proxy.volumes}

    def where(m):
        if m not in pcol:
            return None, None
        k = pcol[m]
        xy = x[k]
        if m in dcol and np.isfinite(drawing.points[i, dcol[m]]).all():
            xy = drawing.points[i, dcol[m]]
        return xy, z[k]

    names, segs, deps, radii = [], [], [], []
    for limb in LIMBS:
        (a, za), (b, zb) = where(limb.start), where(limb.end)
        if a is None or b is None or not (np.isfinite([*a, *b, za, zb]).all() and za > 0 and zb > 0):
            continue
        vol = vols.get(limb.name) or vols_by_ends.get((limb.start, limb.end))
        r = np.asarray(vol.radius[i], float) if vol is not None else np.full(2, np.nan)
        if not np.isfinite(r).all():
            r = np.asarray(DEFAULT_LIMB_RADII.get(limb.name, (0.05, 0.05)), float)
        names.append(limb.name)
        segs.append([a, b])
        deps.append([za, zb])
        radii.append(r)
    K = cam.K[0]
    focal = 0.5 * (K[0, 0] + K[1, 1])
    return (tuple(names), np.asarray(segs, float).reshape(-1, 2, 2), np.asarray(deps, float).reshape(-1, 2),
            np.asarray(radii, float).reshape(-1, 2), float(focal))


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


def is_uniform_downscale(render: tuple[int, int], drawing: tuple[int, int]) -> bool:
    """Whether ``render`` (w, h) is ``drawing`` (w, h) scaled by one factor ≤ 1, as Blender rounds it
    (its resolution percentage truncates each side to whole pixels)."""
    (rw, rh), (w, h) = render, drawing
    if not (0 < rw <= w and 0 < rh <= h):
        return False
    s = rw / w
    return abs(rh - h * s) <= 1.0 + 1e-9 and abs(rw / w - rh / h) <= 1.0 / min(rw, rh)


def upscale_passes(beauty: np.ndarray, depth: np.ndarray, eta: np.ndarray | None, size: tuple[int, int]):
    """Render passes made at a fraction of the drawing's size, brought to ``size`` (w, h).

    beauty (h', w', 4) uint8 straight alpha: resized premultiplied (bilinear), so that colour does
    not bleed from transparent pixels; depth (h', w') float32: nearest (a depth is never averaged
    across an edge); eta (h', w') uint8 or None: bilinear.
    """
    from PIL import Image

    w, h = size

    def resize(a: np.ndarray, resample) -> np.ndarray:
        return np.asarray(Image.fromarray(np.ascontiguousarray(a, np.float32), "F").resize((w, h), resample))

    a = beauty[..., 3].astype(np.float32) / 255.0
    rgb = beauty[..., :3].astype(np.float32) / 255.0 * a[..., None]
    a2 = np.clip(resize(a, Image.BILINEAR), 0.0, 1.0)
    rgb2 = np.stack([resize(rgb[..., c], Image.BILINEAR) for c in range(3)], axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        straight = np.where(a2[..., None] > 0, rgb2 / a2[..., None], 0.0)
    beauty2 = np.concatenate([np.clip(np.round(straight * 255), 0, 255), np.round(a2 * 255)[..., None]], axis=-1)
    depth2 = resize(np.where(np.isfinite(depth), depth, np.float32(np.finfo(np.float32).max)), Image.NEAREST)
    depth2 = np.where(depth2 >= np.finfo(np.float32).max, np.inf, depth2).astype(np.float32)
    eta2 = None if eta is None else np.clip(np.round(resize(eta, Image.BILINEAR)), 0, 255).astype(np.uint8)
    return beauty2.astype(np.uint8), depth2, eta2


def _composite_one(drawing, sim: SimRun, proxy, k: int, settings: CompositeSettings, drawing_path: str):
    fr = sim.frames[k]
    i = fr.frame
    src = sim.source
    w, h = drawing.image_size
    image = _read_image(drawing.images[i], source=drawing_path, frame=i, field="image")
    if _size_of(image) != (w, h):
        raise InputError(f"the image {drawing.images[i]} is {_size_of(image)[0]}x{_size_of(image)[1]}, expected "
                         f"{w}x{h} (the drawing's image_size)", source=drawing_path, frame=i, field="image")
    seg = None
    if drawing.segmentations[i] is not None:
        seg = _read_image(drawing.segmentations[i], source=drawing_path, frame=i, field="segmentation")
        if _size_of(seg) != (w, h):
            raise InputError(f"the segmentation {drawing.segmentations[i]} is {_size_of(seg)[0]}x{_size_of(seg)[1]}, "
                             f"expected {w}x{h}", source=drawing_path, frame=i, field="segmentation")
    fld = f"frames[{k}]"
    rw, rh = sim.image_size  # the renders' size: the drawing's, or a uniform fraction of it
    beauty = _read_image(fr.beauty, source=src, frame=i, field=f"{fld}.beauty")
    if _size_of(beauty) != (rw, rh):
        raise InputError(f"the render {fr.beauty} is {_size_of(beauty)[0]}x{_size_of(beauty)[1]} but the renders are "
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
        mask = _read_image(fr.mask, source=src, frame=i, field=f"{fld}.mask")
        if _size_of(mask) != (rw, rh):
            raise InputError(f"the mask {fr.mask} is {_size_of(mask)[0]}x{_size_of(mask)[1]}, expected {rw}x{rh}",
                             source=src, frame=i, field=f"{fld}.mask")
        eta_r = mask if mask.ndim == 2 else mask[..., 0]
    if (rw, rh) != (w, h):
        beauty, depth_r, eta_r = upscale_passes(beauty, depth_r, eta_r, (w, h))
    names, segs, deps, radii, focal = frame_limbs(proxy, drawing, i)
    hw = limb_half_widths(radii, deps, focal, settings)
    return names, composite(image, segs, deps, beauty, depth_r, eta_r=eta_r, segmentation=seg, half_widths=hw,
                            depth_scale=sim.depth_scale, settings=settings)


def _png_frames(paths) -> Iterator[np.ndarray]:
    from PIL import Image

    for p in paths:
        with Image.open(p) as im:
            yield np.asarray(im.convert("RGB"))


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
                write_video(_png_frames([tmp / f for f in files]), tmp / f"composite.{kind}", sim.fps, kind)
            except VideoUnavailable as exc:
                notes.append(f"mp4 not written ({exc}); wrote composite.gif instead")
                kind = "gif"
                write_video(_png_frames([tmp / f for f in files]), tmp / "composite.gif", sim.fps, kind)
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
