"""A balloon on a string held at a wrist (the paper's stylised walk)."""

from __future__ import annotations

import numpy as np

DESCRIPTION = "a helium balloon on a cloth string held at the right wrist (the left if there is no right)"

#: String length (m), balloon radius (m), how strongly the balloon rises (a fraction of gravity, upwards).
STRING, BALLOON_R = 0.8, 0.13
LIFT = 1.0  # a party balloon: about as much lift as its own weight (held while walking, it still trails)
SEGMENTS = 24
COLOR = (0.85, 0.05, 0.05, 1.0)


def build(ctx) -> None:
    import bpy

    from ..scene import follow_empty, make_material
    from ._common import cloth_settings, colliders, fill_gaps, mesh_object, pin_group

    side = next((s for s in ("r", "l") if f"{s}_wrist" in ctx.names), None)
    if side is None:
        raise ValueError("the balloon needs a wrist marker (r_wrist or l_wrist)")
    w = fill_gaps(ctx.marker(f"{side}_wrist"))
    col = bpy.data.collections.new("balloon")
    ctx.scene.collection.children.link(col)
    # the string: a narrow strip from the hand straight up; the balloon: a sphere of cloth at its top,
    # one mesh, so the sphere rides on the string's end. Negative gravity weight makes it rise.
    half = 0.002
    verts, faces = [], []
    for i in range(SEGMENTS + 1):
        z = STRING * i / SEGMENTS
        verts += [(-half, 0.0, z), (half, 0.0, z)]
    for i in range(SEGMENTS):
        faces.append((2 * i, 2 * i + 1, 2 * i + 3, 2 * i + 2))
    n_u, n_v = 16, 10
    top = np.array([0.0, 0.0, STRING + BALLOON_R])
    ring_ids = []
    for j in range(1, n_v):
        th = np.pi * j / n_v
        ids = []
        for i in range(n_u):
            ph = 2 * np.pi * i / n_u
            ids.append(len(verts))
            verts.append(tuple(top + BALLOON_R * np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])))
        ring_ids.append(ids)
    north, south = len(verts), len(verts) + 1
    verts += [tuple(top + [0, 0, BALLOON_R]), tuple(top - [0, 0, BALLOON_R])]
    for i in range(n_u):
        faces.append((north, ring_ids[0][i], ring_ids[0][(i + 1) % n_u]))
        faces.append((south, ring_ids[-1][(i + 1) % n_u], ring_ids[-1][i]))
    for j in range(n_v - 2):
        for i in range(n_u):
            a, b = ring_ids[j][i], ring_ids[j][(i + 1) % n_u]
            faces.append((a, ring_ids[j + 1][i], ring_ids[j + 1][(i + 1) % n_u], b))
    # tie the string's top to the balloon's south pole
    faces.append((2 * SEGMENTS, 2 * SEGMENTS + 1, south))
    obj = mesh_object(bpy, "balloon", verts, faces, col)
    obj.data.materials.append(make_material("balloon", COLOR, roughness=0.25))
    pin_group(obj, [0, 1])
    obj.parent = follow_empty(ctx, f"{side}_hand_hold", w, None)
    cloth = cloth_settings(obj, ctx.frames, mass=0.02, stiffness=40.0, bending=5.0)
    # the string starts inside the hand's volumes: collide with the trunk and head only
    cloth.collision_settings.collection = colliders(ctx, "balloon_colliders", ("torso", "neck"))
    s = cloth.settings
    s.effector_weights.gravity = -LIFT
    ctx.elements.append(obj)
    ctx.notes.append(f"balloon: radius {BALLOON_R:g} m on a {STRING:g} m string at {side}_wrist")
