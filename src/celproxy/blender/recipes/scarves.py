"""Two scarves pinned at the wrists, colliding with the body (the paper's ballerina)."""

from __future__ import annotations

import numpy as np

DESCRIPTION = "two cloth scarves pinned at the wrists, colliding with the body's cylinders and spheres"

#: Scarf width (m), length as a fraction of the wrist's height above the ground (so it flies, not
#: drags), and mesh resolution (vertices across, along).
WIDTH, LENGTH_OF_REACH = 0.07, 0.7
ACROSS, ALONG = 3, 36
COLORS = {"l": (0.1, 0.25, 0.75, 1.0), "r": (0.9, 0.7, 0.05, 1.0)}


def build(ctx) -> None:
    import bpy

    from ..scene import follow_empty, make_material
    from ._common import cloth_settings, fill_gaps, mesh_object, pin_group, unit

    col = bpy.data.collections.new("scarves")
    ctx.scene.collection.children.link(col)
    made = 0
    for side in ("l", "r"):
        wrist, elbow = f"{side}_wrist", f"{side}_elbow"
        if wrist not in ctx.names or elbow not in ctx.names:
            ctx.notes.append(f"scarves: no {wrist}/{elbow} markers, no scarf on that side")
            continue
        w, e = fill_gaps(ctx.marker(wrist)), fill_gaps(ctx.marker(elbow))
        # a frame at the wrist: z along the forearm, x horizontal across it
        z = unit(w - e)
        x = np.cross(z, np.array([0.0, 0.0, 1.0]))
        small = np.linalg.norm(x, axis=1) < 1e-3
        x[small] = np.cross(z[small], np.array([1.0, 0.0, 0.0]))
        x = unit(x)
        frame = np.stack([x, np.cross(z, x), z], axis=-1)
        # the scarf starts hanging straight down from the wrist in frame 1, expressed in the wrist's frame
        length = LENGTH_OF_REACH * float(np.median(w[:, 2]) - ctx.floor)
        down = frame[0].T @ np.array([0.0, 0.0, -1.0])
        across = frame[0].T @ np.array(x[0])
        verts = [(s - 0.5) * WIDTH * across + (t / (ALONG - 1)) * length * down
                 for t in range(ALONG) for s in np.linspace(0.0, 1.0, ACROSS)]
        faces = [(t * ACROSS + s, t * ACROSS + s + 1, (t + 1) * ACROSS + s + 1, (t + 1) * ACROSS + s)
                 for t in range(ALONG - 1) for s in range(ACROSS - 1)]
        scarf = mesh_object(bpy, f"scarf_{side}", verts, faces, col)
        scarf.data.materials.append(make_material(f"scarf_{side}", COLORS[side], roughness=0.8))
        for p in scarf.data.polygons:
            p.use_smooth = True
        pin_group(scarf, range(ACROSS))
        scarf.parent = follow_empty(ctx, f"{side}_wrist_frame", w, frame)
        # silk-like but not a flag: light, with little air drag at walking speed
        cloth_settings(scarf, ctx.frames, mass=0.1, stiffness=8.0, bending=0.05, air_damping=0.3)
        scarf.modifiers.new("Solidify", "SOLIDIFY").thickness = 0.004
        ctx.elements.append(scarf)
        made += 1
    if not made:
        raise ValueError("the scarves need the wrist and elbow markers")
    ctx.notes.append(f"scarves: {made} scarves of {length:.2f} x {WIDTH:g} m, {ACROSS * ALONG} cloth vertices each")
