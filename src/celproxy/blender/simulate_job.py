"""Inside Blender: build a proxy's scene, add a recipe, bake, save, render raw passes.

Run as ``python -m celproxy.blender.simulate_job JOB.json`` by :func:`celproxy.blender.run_simulation`
(a subprocess: ``bpy`` loads Blender's libraries, so the calling process never imports it). JOB.json
holds ``proxy`` (path of proxy.json), ``recipe``, ``out`` (a folder), ``samples``, ``render``
(true/false), ``render_frames`` (0-based drawn frames, or null for all), ``resolution`` (percent
of the drawing's size). Writes into ``out``:
``scene.blend`` (baked), ``elements.npz`` (per element, (F, V, 3) vertex positions in celproxy's
world, metres), ``raw/frame_NNNN.exr`` (multilayer: Combined RGBA linear premultiplied, Depth Z),
and ``job_result.json`` (timings, notes, element names, floor height).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np


def progress(stage: str, done: int, total: int) -> None:
    """Tell the parent process how far the job is (see celproxy.blender.PROGRESS_PREFIX)."""
    print(f"@@celproxy {stage} {done} {total}", flush=True)


def element_vertices(ctx, last: int) -> dict[str, np.ndarray]:
    """Per element object, its evaluated vertices at frames 1..``last``, (last, V, 3) in celproxy's world."""
    import bpy

    from .convert import from_blender

    out: dict[str, list] = {o.name: [] for o in ctx.elements if o.type == "MESH"}
    for f in range(1, last + 1):
        ctx.scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        for o in ctx.elements:
            if o.name not in out:
                continue
            ev = o.evaluated_get(dg)
            me = ev.to_mesh()
            co = np.empty(len(me.vertices) * 3)
            me.vertices.foreach_get("co", co)
            M = np.array(ev.matrix_world)
            out[o.name].append(from_blender(co.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]))
            ev.to_mesh_clear()
    return {k: np.asarray(v, np.float32) for k, v in out.items()}


def bake(ctx, last: int) -> float:
    """Bake every simulation of the scene (cloth, rigid bodies) over Blender frames 1..``last``; returns
    seconds. A simulation is causal: frame k needs every frame before it, so the bake starts at 1 and
    ends at the last frame rendered, not at the end of the shot."""
    import bpy

    caches = [m.point_cache for o in ctx.scene.objects for m in o.modifiers if hasattr(m, "point_cache")]
    rbw = ctx.scene.rigidbody_world
    if rbw is not None:
        caches.append(rbw.point_cache)
    for cache in caches:
        cache.frame_end = min(cache.frame_end, last)
    t0 = time.perf_counter()
    ctx.scene.frame_set(1)
    with bpy.context.temp_override(scene=ctx.scene):
        bpy.ops.ptcache.bake_all(bake=True)
    return time.perf_counter() - t0


def main(job_path: str) -> None:
    import bpy

    from ..io.proxy_json import read_proxy
    from .recipes import load
    from .scene import build_scene

    job = json.loads(Path(job_path).read_text(encoding="utf-8"))
    out = Path(job["out"])
    proxy = read_proxy(job["proxy"])
    t0 = time.perf_counter()
    ctx = build_scene(proxy, samples=int(job.get("samples", 16)), resolution_percent=int(job.get("resolution", 100)))
    try:
        load(job["recipe"]).build(ctx)
    except ValueError as exc:  # the recipe cannot work with this proxy (a marker missing, ...)
        from . import RECIPE_FAILED

        (out / "job_result.json").write_text(json.dumps({"error": str(exc)}), encoding="utf-8")
        sys.exit(RECIPE_FAILED)
    build_s = time.perf_counter() - t0
    frames = job.get("render_frames")
    # what is rendered is what is baked: up to the last frame rendered (all frames without a selection)
    last = ctx.frames if frames is None or not job.get("render", True) else max(frames) + 1
    progress("bake", 0, last)
    bake_s = bake(ctx, last)
    progress("bake", last, last)
    bpy.ops.wm.save_as_mainfile(filepath=str(out / "scene.blend"), compress=True)
    np.savez_compressed(out / "elements.npz", **element_vertices(ctx, last))

    render_s: list[float] = []
    if job.get("render", True):
        sc = ctx.scene
        sc.view_layers[0].use_pass_z = True
        settings = sc.render.image_settings
        settings.file_format = "OPEN_EXR_MULTILAYER"
        settings.color_depth = "32"
        settings.exr_codec = "ZIP"
        (out / "raw").mkdir(exist_ok=True)
        todo = list(range(ctx.frames) if frames is None else frames)
        for n, i in enumerate(todo):
            progress("render", n, len(todo))
            t = time.perf_counter()
            sc.frame_set(i + 1)
            sc.render.filepath = str(out / "raw" / f"frame_{i + 1:04d}.exr")
            bpy.ops.render.render(write_still=True)
            render_s.append(time.perf_counter() - t)
        progress("render", len(todo), len(todo))
    result = {
        "frames": ctx.frames,
        "baked_frames": last,
        "elements": [o.name for o in ctx.elements],
        "floor_blender_z": ctx.floor,
        "notes": ctx.notes,
        "build_s": build_s,
        "bake_s": bake_s,
        "render_s": render_s,
        "blender": bpy.app.version_string,
    }
    (out / "job_result.json").write_text(json.dumps(result, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main(sys.argv[1])
