"""``celproxy synth CLIP -o OUT``: a synthetic drawn sequence (line art, markers, camera, ground truth)
drawn from a motion-capture clip by :mod:`celproxy.synth`, written by :mod:`celproxy.io.synth_files`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..synth import SynthOptions

__all__ = ["run_synth"]


def run_synth(clip_path: Path, opts: SynthOptions, output: Path, *, markers_map: Path | None = None,
              force: bool = False, progress: Callable | None = None) -> list[Path]:
    """Draw ``clip_path`` as ``opts`` says into ``output`` (replaced as a whole); the files written."""
    from ..io.mocap import read_clip
    from ..io.outdir import check_output_folder
    from ..io.synth_files import write_scene
    from ..synth import make_scene

    inputs = (clip_path, markers_map)
    check_output_folder(output, inputs=inputs, force=force)
    clip = read_clip(clip_path, markers_map=markers_map)
    scene, images = make_scene(clip.markers(), clip.profile.markers, clip.motion.fps, opts)
    return write_scene(scene, images, output, clip.name, progress=progress, inputs=inputs, force=force,
                       first_frame=clip.first_frame)
