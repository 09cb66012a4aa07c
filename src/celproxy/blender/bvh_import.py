"""Import a BVH file with Blender's own importer and dump every pose bone's world head per frame.

Run it with an interpreter that has ``bpy`` (Blender as a Python module), in its own process::

    python -m celproxy.blender.bvh_import IN.bvh OUT.json

It starts from an empty factory scene, runs ``bpy.ops.import_anim.bvh`` (``global_scale=1``,
``rotate_mode='NATIVE'``, ``axis_forward='-Z'``, ``axis_up='Y'``, one Blender frame per BVH frame
from frame 1), then for every keyed frame evaluates the scene and writes the head and tail of every
pose bone in world space (the armature object's matrix applied). The importer converts the file's
Y-up world to Blender's Z-up one, (x, y, z)_file → (x, −z, y)_blender — it sets the armature's
matrix_world to that rotation, then applies it (``transform_apply``), so it ends up in the bones'
rest matrices and matrix_world is identity. This script maps back, (x, y, z)_celproxy =
(x, z, −y)_blender, so the positions are in the file's own world (checked on a hand-written
one-bone BVH: root positions and child offsets come back unchanged).

Blender's conventions, as read in its ``io_anim_bvh`` add-on (4.5) and checked: BVH frame i is
Blender frame ``frame_start + i`` (the add-on keeps its own rest pose as an internal frame 0 and
skips it); position channels *replace* OFFSET (location = channels − OFFSET), for the root too;
End Sites get no bone — they set their parent bone's tail; bones shorter than 1 mm are lengthened
(their tails move, their heads stay).

Output JSON::

    {"blender_version": "4.5.15 LTS",
     "frames": [1, 2, ...],                  # Blender frame numbers; BVH frame i is frames[i]
     "scene_fps": 120.0,                     # fps / fps_base after the importer set it
     "scene_frame_range": [start, end],
     "bones": {name: [[x, y, z], ...]},      # world heads, one per frame
     "tails": {name: [[x, y, z], ...]}}      # world tails, one per frame

This module imports ``bpy`` inside :func:`main` only: importing it elsewhere does not load Blender.
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["main", "import_and_sample"]


def _to_celproxy(v) -> list[float]:
    """celproxy (Y up) coordinates of a Blender world (Z up) point, for axis_up='Y', axis_forward='-Z'."""
    x, y, z = float(v[0]), float(v[1]), float(v[2])
    return [x, z, -y]


def import_and_sample(bvh_path: str) -> dict:
    """Import ``bvh_path`` into a fresh Blender scene and sample every pose bone (see the module docstring)."""
    import bpy  # noqa: PLC0415 — only in the Blender subprocess

    bpy.ops.wm.read_factory_settings(use_empty=True)
    res = bpy.ops.import_anim.bvh(
        filepath=str(bvh_path),
        target="ARMATURE",
        global_scale=1.0,
        frame_start=1,
        use_fps_scale=False,
        update_scene_fps=True,
        update_scene_duration=True,
        use_cyclic=False,
        rotate_mode="NATIVE",
        axis_forward="-Z",
        axis_up="Y",
    )
    if "FINISHED" not in res:
        raise RuntimeError(f"Blender's BVH importer returned {sorted(res)} for {bvh_path}")
    arms = [ob for ob in bpy.context.scene.objects if ob.type == "ARMATURE"]
    if len(arms) != 1:
        raise RuntimeError(f"expected one armature after the BVH import, found {len(arms)}")
    arm = arms[0]
    action = arm.animation_data.action if arm.animation_data else None
    scene = bpy.context.scene
    if action is not None:
        start, end = (int(round(f)) for f in action.frame_range)
    else:  # a single-frame file: no keys
        start = end = scene.frame_start
    frames = list(range(start, end + 1))
    names = [pb.name for pb in arm.pose.bones]
    heads: dict[str, list] = {n: [] for n in names}
    tails: dict[str, list] = {n: [] for n in names}
    for f in frames:
        scene.frame_set(f)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        ev = arm.evaluated_get(depsgraph)
        M = ev.matrix_world
        for pb in ev.pose.bones:
            heads[pb.name].append(_to_celproxy(M @ pb.head))
            tails[pb.name].append(_to_celproxy(M @ pb.tail))
    return {
        "blender_version": bpy.app.version_string,
        "source": str(bvh_path),
        "frames": frames,
        "scene_fps": scene.render.fps / scene.render.fps_base,
        "scene_frame_range": [scene.frame_start, scene.frame_end],
        "armature_matrix_world": [list(map(float, row)) for row in arm.matrix_world],
        "bones": heads,
        "tails": tails,
    }


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m celproxy.blender.bvh_import IN.bvh OUT.json", file=sys.stderr)
        return 2
    src, out = argv
    if not Path(src).is_file():
        print(f"{src}: no such BVH file", file=sys.stderr)
        return 2
    import json  # noqa: PLC0415

    from ..io.atomic import atomic_write_text  # noqa: PLC0415

    data = import_and_sample(src)
    atomic_write_text(out, json.dumps(data, allow_nan=False) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
