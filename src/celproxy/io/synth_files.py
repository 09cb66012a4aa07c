"""Writing a generated scene: frames as PNG, ``drawing.json``, ``camera.json``, ``truth.json``."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

from PIL import Image

from ..synth import SynthScene
from .camera_json import write_camera
from .drawing_json import write_drawing
from .outdir import output_folder
from .truth_json import write_truth

__all__ = ["write_scene"]


def write_scene(scene: SynthScene, images: Sequence[Image.Image], out_dir: str | os.PathLike, clip: str,
                progress: Callable | None = None, inputs: Sequence = (), force: bool = False,
                first_frame: int = 0) -> list[Path]:
    """Write a scene into ``out_dir`` (replaced as a whole). Returns the files written, relative.
    ``first_frame``: the file frame the clip's frame 0 is (the truth's clip frames are the file's)."""
    out_dir = Path(out_dir)
    written: list[Path] = []
    with output_folder(out_dir, inputs=inputs, force=force) as tmp:
        (tmp / "frames").mkdir()
        names = [f"frames/{i + 1:04d}.png" for i in range(len(images))]
        it = zip(names, images)
        for name, img in (progress(it, total=len(names)) if progress else it):
            img.save(tmp / name, optimize=True)
        drawing = replace(scene.drawing, images=tuple(str(tmp / n) for n in names))
        write_drawing(drawing, tmp / "drawing.json")
        write_camera(scene.camera, tmp / "camera.json")
        write_truth(scene, clip, tmp / "truth.json", first_frame)
        written = [Path("drawing.json"), Path("camera.json"), Path("truth.json"), Path("frames")]
    return [out_dir / w for w in written]
