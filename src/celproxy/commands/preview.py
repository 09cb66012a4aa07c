"""``celproxy preview SOLVE_DIR -o DIR``: what a solve gives, drawn over every drawn frame
(:mod:`celproxy.preview`), as PNG frames and a video.

Reads SOLVE_DIR's ``proxy.json``, its ``skeleton.bvh`` when level 3 was solved, and the drawing the solve
read (``report.json``'s ``drawing``, or ``drawing=``); writes ``DIR/preview_NNNN.png`` (NNNN = drawn
frame + 1), ``preview.mp4`` (or ``.gif``) and ``preview.json``, all at once.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.proxy_json import find_proxy

__all__ = ["PreviewResult", "run_preview"]


@dataclass(frozen=True)
class PreviewResult:
    """What :func:`run_preview` wrote: the frames, the video (or None), seconds per frame."""

    out_dir: Path
    frames: tuple[Path, ...]
    video: Path | None
    seconds_per_frame: float


def run_preview(solve_dir: str | os.PathLike, out_dir: str | os.PathLike, *, drawing: str | os.PathLike | None = None,
                video: str = "mp4", force: bool = False,
                progress: Callable[[int, int], None] | None = None) -> PreviewResult:
    """Draw the solve in ``solve_dir`` over its drawing into ``out_dir`` (replaced as a whole)."""
    from PIL import Image

    from ..core.camera import Camera
    from ..io.atomic import atomic_write_json
    from ..io.drawing_json import drawing_files, read_drawing
    from ..io.images import read_image
    from ..io.jsonfile import load_json
    from ..io.mocap import read_clip
    from ..io.outdir import output_folder
    from ..io.proxy_json import read_proxy
    from ..io.video import VIDEO_KINDS, VideoUnavailable, write_video
    from ..preview import preview_frame

    if video not in VIDEO_KINDS + ("none",):
        raise InputError(f"expected one of {', '.join(VIDEO_KINDS + ('none',))}, got {video!r}", field="video")
    src = find_proxy(solve_dir)
    proxy = read_proxy(src)
    report_file = src.parent / "report.json"
    if drawing is None:
        report = load_json(report_file) if report_file.is_file() else {}
        drawing = report.get("drawing")
        if not drawing:
            raise InputError("the solve does not say which drawing it read (a solve before celproxy recorded "
                             "it); give the drawing with --drawing", source=str(report_file), field="drawing")
    drawing = Path(drawing)
    seq = read_drawing(drawing)
    F = proxy.n_frames
    if seq.n_frames != F:
        raise InputError(f"the drawing has {seq.n_frames} frames, the proxy {F}", source=str(drawing), field="frames")
    names = proxy.markers
    dcols = {m: k for k, m in enumerate(seq.markers)}
    drawn = np.full((F, len(names), 2), np.nan)
    for k, m in enumerate(names):
        if m in dcols:
            drawn[:, k] = seq.points[:, dcols[m]]
    skeleton = None
    skel_file = src.parent / "skeleton.bvh"
    if proxy.skeleton and skel_file.is_file():
        clip = read_clip(skel_file, units="m", up="+y", drop_reference_frame=False)
        have = [m for m in names if m in clip.profile.markers]
        if len(have) == len(names) and clip.motion.n_frames == F:
            skeleton = clip.markers()[:, [clip.profile.markers.index(m) for m in names]]
    cam = proxy.camera.frames(F)
    inputs = [src, skel_file, *drawing_files(drawing, seq)]
    t0 = time.perf_counter()
    written: list[Path] = []
    with output_folder(out_dir, inputs=inputs, force=force) as tmp:
        pictures = []
        for i in range(F):
            image = None if seq.images[i] is None else read_image(seq.images[i], source=str(drawing), frame=i,
                                                                   size=seq.image_size)
            one = Camera(cam.K[i:i + 1], cam.R[i:i + 1], cam.t[i:i + 1], cam.image_size)
            vols = [(v.name, v.start, v.end, v.radius[i]) for v in proxy.volumes]
            pic = preview_frame(image, names, drawn[i], proxy.points[i], one, vols,
                                None if skeleton is None else skeleton[i], title=f"frame {i}")
            name = f"preview_{i + 1:04d}.png"
            Image.fromarray(pic).save(tmp / name)
            written.append(Path(out_dir) / name)
            pictures.append(tmp / name)
            if progress:
                progress(i + 1, F)
        per_frame = (time.perf_counter() - t0) / max(F, 1)
        made = None
        if video != "none":
            from ..io.images import read_rgb_frames

            try:
                made = write_video(read_rgb_frames(pictures), tmp / f"preview.{video}", proxy.fps, video)
            except VideoUnavailable:
                made = write_video(read_rgb_frames(pictures), tmp / "preview.gif", proxy.fps, "gif")
        atomic_write_json(tmp / "preview.json", {"format": "celproxy.preview", "version": 1, "solve": str(src.parent),
                                                 "drawing": str(drawing), "frames": F, "skeleton": skeleton is not None,
                                                 "seconds_per_frame": per_frame})
    return PreviewResult(Path(out_dir), tuple(written), None if made is None else Path(out_dir) / made.name, per_frame)
