"""Frames to a video file: H.264 MP4 (imageio-ffmpeg's bundled ffmpeg) or an animated GIF (Pillow).

Frames are ``(H, W, 3)`` uint8 RGB arrays, all of one size. An MP4 needs even dimensions (yuv420p):
odd ones are padded by one row or column repeating the last (the picture is never scaled).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import VideoUnavailable

__all__ = ["VIDEO_KINDS", "VideoUnavailable", "write_video", "ffmpeg_available"]

VIDEO_KINDS: tuple[str, ...] = ("mp4", "gif")


def ffmpeg_available() -> str | None:
    """The ffmpeg executable imageio-ffmpeg would use, or None when there is none."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:
        return None


def _check(frame: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    a = np.asarray(frame)
    if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8:
        raise ValueError(f"video frames must be (H, W, 3) uint8; got {a.shape} {a.dtype}")
    if size is not None and a.shape[:2] != size:
        raise ValueError(f"video frames must all be {size[1]}x{size[0]}; got {a.shape[1]}x{a.shape[0]}")
    return a


def _pad_even(a: np.ndarray) -> np.ndarray:
    h, w = a.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return a
    return np.pad(a, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def write_video(frames: Iterable[np.ndarray], path: str | os.PathLike, fps: float, kind: str = "mp4") -> Path:
    """Write ``frames`` to ``path`` as ``kind`` (``"mp4"`` or ``"gif"``); return the path.

    Parameters
    ----------
    frames : iterable of (H, W, 3) uint8
        RGB frames, all of one size; iterated once.
    path : the file to write (its suffix is not changed).
    fps : frames per second (> 0).
    kind : ``"mp4"`` (H.264, yuv420p) or ``"gif"``.

    Raises
    ------
    VideoUnavailable
        ``kind == "mp4"`` and no ffmpeg can be found (the caller may fall back to a GIF).
    ValueError
        Bad frames, no frames, an unknown kind or fps <= 0.
    """
    if kind not in VIDEO_KINDS:
        raise ValueError(f"unknown video kind {kind!r}; expected one of {', '.join(VIDEO_KINDS)}")
    if not (fps > 0):
        raise ValueError(f"fps must be > 0, got {fps}")
    path = Path(path)
    if kind == "gif":
        return _write_gif(frames, path, fps)
    exe = ffmpeg_available()
    if exe is None:
        raise VideoUnavailable("no ffmpeg found (imageio-ffmpeg is not installed or has no bundled binary)")
    import imageio_ffmpeg

    it = iter(frames)
    try:
        first = _check(next(it), None)
    except StopIteration:
        raise ValueError("no frames to write") from None
    size = first.shape[:2]
    padded = _pad_even(first)
    writer = imageio_ffmpeg.write_frames(
        str(path), (padded.shape[1], padded.shape[0]), pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
        fps=float(fps), codec="libx264", quality=None, macro_block_size=1, ffmpeg_log_level="error",
        output_params=["-crf", "18", "-movflags", "+faststart"],
    )
    writer.send(None)  # start ffmpeg
    try:
        writer.send(np.ascontiguousarray(padded))
        for frame in it:
            writer.send(np.ascontiguousarray(_pad_even(_check(frame, size))))
    finally:
        writer.close()
    return path


def _write_gif(frames: Iterable[np.ndarray], path: Path, fps: float) -> Path:
    from PIL import Image

    images = []
    size = None
    for frame in frames:
        a = _check(frame, size)
        size = a.shape[:2]
        images.append(Image.fromarray(a, "RGB").quantize(256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE))
    if not images:
        raise ValueError("no frames to write")
    duration = max(20, int(round(1000.0 / fps)))  # milliseconds; most viewers treat < 20 ms as slow
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0,
                   optimize=False, disposal=1)
    return path
