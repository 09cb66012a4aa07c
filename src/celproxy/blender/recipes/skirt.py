"""A cloth skirt on the hips, colliding with the legs (the paper's twirling girl and jumping jacks)."""

from __future__ import annotations

import numpy as np

DESCRIPTION = "a cloth skirt pinned at the waist, colliding with the legs' cylinders"

#: Skirt shape: rings from waist to hem, vertices around, length as a fraction of the thigh, and the
#: flare (hem radius / waist radius) at least.
RINGS, AROUND = 14, 40
LENGTH_OF_THIGH = 0.95
FLARE = 1.5
#: Clearance (m) between the skirt and the thighs' cylinders in the first frame.
CLEARANCE = 0.03
COLOR = (0.55, 0.08, 0.12, 1.0)
#: The volumes the skirt collides with.
LEGS = ("l_thigh", "r_thigh", "l_shin", "r_shin", "l_foot", "r_foot")


def build(ctx) -> None:
    import bpy

    from ..scene import follow_empty, make_material
    from ._common import body_frame, cloth_settings, colliders, fill_gaps, mesh_object, pin_group

    need = ("pelvis", "l_hip", "r_hip", "neck", "l_knee", "r_knee")
    missing = [m for m in need if m not in ctx.names]
    if missing:
        raise ValueError(f"the skirt needs the markers {', '.join(missing)}")
    pelvis, lhip, rhip, neck = (fill_gaps(ctx.marker(m)) for m in ("pelvis", "l_hip", "r_hip", "neck"))
    lknee, rknee = fill_gaps(ctx.marker("l_knee")), fill_gaps(ctx.marker("r_knee"))
    frame = body_frame(pelvis, lhip, rhip, neck)
    thigh_r = [np.nanmean(ctx.radius(n, 0)) if n in ctx.volumes else 0.07 for n in ("l_thigh", "r_thigh")]
    half_hips = 0.5 * float(np.median(np.linalg.norm(lhip - rhip, axis=1)))
    thigh_len = float(np.median(np.linalg.norm(np.concatenate([lknee - lhip, rknee - rhip]), axis=1)))
    waist_r = half_hips + max(thigh_r) + CLEARANCE
    waist_up = 0.25 * max(thigh_r)  # the waistband a little above the hip joints
    length = LENGTH_OF_THIGH * thigh_len

    # hem radius: the cone must enclose the thighs in frame 1 with clearance (a skirt must not start
    # inside a leg). Thighs are straight, so checking the knees (at their depth below the waist) suffices.
    hem_r = FLARE * waist_r
    knees = (np.stack([lknee[0], rknee[0]]) - pelvis[0]) @ frame[0]  # in the skirt's frame (columns x, y, z)
    for k in knees:
        depth = waist_up - k[2]
        need = float(np.hypot(k[0], k[1])) + max(thigh_r) + CLEARANCE
        if depth > 1e-3:
            hem_r = max(hem_r, waist_r + (need - waist_r) * length / depth)

    verts, faces = [], []
    for i in range(RINGS):
        s = i / (RINGS - 1)
        r = waist_r + (hem_r - waist_r) * s
        z = waist_up - length * s
        for j in range(AROUND):
            a = 2 * np.pi * j / AROUND
            verts.append((r * np.cos(a), r * np.sin(a), z))
    for i in range(RINGS - 1):
        for j in range(AROUND):
            a, b = i * AROUND + j, i * AROUND + (j + 1) % AROUND
            faces.append((a, b, b + AROUND, a + AROUND))
    col = bpy.data.collections.new("skirt")
    ctx.scene.collection.children.link(col)
    skirt = mesh_object(bpy, "skirt", verts, faces, col)
    skirt.data.materials.append(make_material("skirt", COLOR))
    for p in skirt.data.polygons:
        p.use_smooth = True
    pin_group(skirt, range(AROUND))
    # the waist follows the pelvis and the hips' line; the pinned ring rides on it
    waist = follow_empty(ctx, "waist", pelvis, frame)
    skirt.parent = waist
    cloth = cloth_settings(skirt, ctx.frames, mass=0.12, stiffness=12.0, bending=0.2)
    # the skirt collides with the legs (and the ground); the arms pass outside it
    cloth.collision_settings.collection = colliders(ctx, "skirt_colliders", LEGS)
    skirt.modifiers.new("Subdivision", "SUBSURF").levels = 1
    ctx.elements.append(skirt)
    ctx.notes.append(f"skirt: waist radius {waist_r:.3f} m, hem {hem_r:.3f} m, length {length:.3f} m; "
                     f"{len(verts)} cloth vertices")
