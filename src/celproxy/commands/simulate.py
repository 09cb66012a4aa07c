"""``celproxy simulate``: a Blender scene driven by the proxies, baked, saved and rendered to passes.

The calling process never imports ``bpy``: :func:`run_simulate` validates the proxy, runs
:mod:`celproxy.blender.simulate_job` in a Blender subprocess, then turns Blender's raw multilayer
EXRs into celproxy's render passes (see ``docs/formats.md``, ``celproxy.sim``):

- ``render/beauty_NNNN.png``: the added elements only, RGBA 8-bit sRGB, straight alpha; the proxies
  are held out (they hide what they occlude and are never seen);
- ``render/depth_NNNN.exr``: camera-space z in metres (channel ``Z``), ``inf`` where nothing is;
- ``render/mask_NNNN.png``: the elements' occlusion ηʳ (their alpha), 8-bit.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..blender.passes import passes_from_raw
from ..config import COMMAND_DEFAULTS
from ..errors import InputError
from ..io.proxy_json import find_proxy

__all__ = ["SimulateResult", "run_simulate"]


@dataclass(frozen=True)
class SimulateResult:
    """What :func:`run_simulate` did. Times in seconds; ``render_s`` per rendered frame; ``baked``: the
    simulation was baked over drawn frames 0..baked-1 (to the last rendered frame)."""

    out: Path
    recipe: str
    frames: int
    baked: int
    rendered: tuple[int, ...]
    elements: tuple[str, ...]
    bake_s: float
    render_s: tuple[float, ...]
    build_s: float
    notes: tuple[str, ...]


def run_simulate(proxy_path: str | os.PathLike, recipe: str, out: str | os.PathLike, *,
                 samples: int = COMMAND_DEFAULTS.samples, resolution: int = COMMAND_DEFAULTS.resolution, render: bool = True,
                 frames: list[int] | None = None,
                 progress: Callable[[str, int, int], None] | None = None, timeout: float = 3600,
                 force: bool = False) -> SimulateResult:
    """Build, bake, save and render the ``recipe``'s scene for the proxy at ``proxy_path`` into ``out``.

    ``frames``: 0-based drawn frames to render (None: all); ``resolution``: the renders' size in percent
    of the drawing's (``celproxy composite`` scales them back up). The folder ``out`` is written as a whole
    (it replaces an earlier celproxy output there, never a user's folder).
    """
    from PIL import Image

    from ..blender import run_simulation_job
    from ..blender.recipes import load
    from ..io.exr import read_exr_channels, write_depth_exr
    from ..io.outdir import check_output_folder, output_folder
    from ..io.proxy_json import read_proxy
    from ..io.sim_json import SimFrame, SimRun, write_sim

    src = find_proxy(proxy_path)
    check_output_folder(out, inputs=[proxy_path, src], force=force)
    proxy = read_proxy(src)
    if not proxy.volumes:
        raise InputError("the proxy has no collision volumes; run `celproxy solve` with the volumes level "
                         "(--levels points,volumes)", source=str(src), field="volumes")
    load(recipe)  # an unknown recipe fails here, before Blender starts
    if samples < 1:
        raise InputError(f"expected at least 1 sample per pixel, got {samples}", field="samples")
    if not 1 <= resolution <= 100:
        raise InputError(f"expected a percentage of the drawing's size from 1 to 100, got {resolution}", field="resolution")
    if frames is not None:
        bad = [f for f in frames if not 0 <= f < proxy.n_frames]
        if bad:
            raise InputError(f"frame {bad[0]} is outside the proxy's {proxy.n_frames} frames (0-based)", field="frames")
        frames = sorted(set(frames))
    W, H = proxy.image_size
    # Blender truncates each side to whole pixels
    RW, RH = W * resolution // 100, H * resolution // 100
    with output_folder(out, inputs=[proxy_path, src], force=force) as tmp:
        shutil.copyfile(src, tmp / "proxy.json")
        job = {"proxy": str(tmp / "proxy.json"), "recipe": recipe, "out": str(tmp), "samples": int(samples),
               "render": bool(render), "render_frames": frames,
               "resolution": int(resolution)}
        res = run_simulation_job(job, tmp, timeout=timeout, on_progress=progress)
        (tmp / "job.json").unlink()
        (tmp / "job_result.json").unlink()
        rendered: list[int] = list(range(proxy.n_frames) if frames is None else frames) if render else []
        passes: list[SimFrame] = []
        t_post = time.perf_counter()
        for i in rendered:
            raw = tmp / "raw" / f"frame_{i + 1:04d}.exr"
            beauty, depth, mask = passes_from_raw(read_exr_channels(raw))
            if beauty.shape[:2] != (RH, RW):
                raise InputError(f"Blender rendered {beauty.shape[1]}x{beauty.shape[0]}, expected {RW}x{RH}", source=str(raw))
            names = {k: f"render/{k}_{i + 1:04d}.{ext}" for k, ext in (("beauty", "png"), ("depth", "exr"), ("mask", "png"))}
            (tmp / "render").mkdir(exist_ok=True)
            Image.fromarray(beauty, "RGBA").save(tmp / names["beauty"])
            Image.fromarray(mask, "L").save(tmp / names["mask"])
            write_depth_exr(tmp / names["depth"], depth)
            passes.append(SimFrame(i, str(tmp / names["beauty"]), str(tmp / names["depth"]), str(tmp / names["mask"])))
        shutil.rmtree(tmp / "raw", ignore_errors=True)
        post_s = time.perf_counter() - t_post
        run = SimRun(
            image_size=(RW, RH), fps=proxy.fps, depth_units="m", proxy=str(tmp / "proxy.json"),
            frames=tuple(passes),
            recipe=recipe, scene=str(tmp / "scene.blend"),
            render={"engine": "CYCLES", "device": "CPU", "samples": int(samples), "resolution_percent": int(resolution),
                    "seconds_per_frame": res["render_s"], "passes_s": post_s},
            bake={"seconds": res["bake_s"], "frames": res["baked_frames"],
                  "seconds_per_frame": res["bake_s"] / res["baked_frames"], "build_s": res["build_s"]},
            extras={"elements_file": "elements.npz", "elements": res["elements"], "blender": res["blender"],
                    "notes": res["notes"]},
        )
        write_sim(run, tmp / "sim.json")
    return SimulateResult(out=Path(out), recipe=recipe, frames=proxy.n_frames, baked=res["baked_frames"],
                          rendered=tuple(rendered),
                          elements=tuple(res["elements"]), bake_s=res["bake_s"], render_s=tuple(res["render_s"]),
                          build_s=res["build_s"], notes=tuple(res["notes"]))
