"""Rigid-body balls on the floor, kicked by the feet (the paper's stylised walk)."""

from __future__ import annotations

import numpy as np

DESCRIPTION = "rigid-body balls on the floor in the feet's path, kicked by the feet's cylinders"

#: Number of balls, their radius (m) and mass (kg).
COUNT, RADIUS, MASS = 3, 0.09, 0.3
COLORS = [(0.9, 0.35, 0.05, 1.0), (0.1, 0.55, 0.2, 1.0), (0.15, 0.3, 0.85, 1.0)]
FEET = ("l_foot", "r_foot", "l_shin", "r_shin")


def build(ctx) -> None:
    import bpy

    from ..scene import make_material
    from ._common import fill_gaps

    feet = [f for f in ("l_toe", "r_toe", "l_ankle", "r_ankle") if f in ctx.names]
    if not feet:
        raise ValueError("the balls need foot markers (toes or ankles)")
    bpy.ops.rigidbody.world_add()
    world = ctx.scene.rigidbody_world
    world.point_cache.frame_start, world.point_cache.frame_end = 1, ctx.frames
    world.substeps_per_frame = 20
    world.solver_iterations = 20

    # the feet (and shins) push the balls: animated (kinematic) rigid bodies with their deforming mesh
    for name in FEET:
        if name not in ctx.volumes:
            continue
        obj = ctx.volumes[name]
        with bpy.context.temp_override(object=obj, active_object=obj, selected_objects=[obj], scene=ctx.scene):
            bpy.ops.rigidbody.object_add(type="PASSIVE")
        obj.rigid_body.kinematic = True
        obj.rigid_body.collision_shape = "CONVEX_HULL"
        obj.rigid_body.mesh_source = "DEFORM"
        obj.rigid_body.use_deform = True
    with bpy.context.temp_override(object=ctx.ground, active_object=ctx.ground, selected_objects=[ctx.ground], scene=ctx.scene):
        bpy.ops.rigidbody.object_add(type="PASSIVE")
    ctx.ground.rigid_body.collision_shape = "BOX"

    # where the feet will pass: a toe at the frames it swings fastest (spread over the clip), on the floor
    tracks = {m: fill_gaps(ctx.marker(m)) for m in feet}
    speed = {m: np.r_[0.0, np.linalg.norm(np.diff(t[:, :2], axis=0), axis=1)] for m, t in tracks.items()}
    spots = []
    for k in range(COUNT):
        m = feet[k % len(feet)]
        # in the middle 80 % of the clip, so each ball is reached and has time to roll
        lo = int((0.1 + 0.8 * k / COUNT) * ctx.frames)
        hi = max(lo + 1, int((0.1 + 0.8 * (k + 1) / COUNT) * ctx.frames))
        f = lo + int(np.argmax(speed[m][lo:hi]))
        at = tracks[m][f].copy()
        at[2] = ctx.floor + RADIUS
        # not where a foot already is in frame 1 (a ball must not start inside a volume)
        if min(np.linalg.norm(t[0] - at) for t in tracks.values()) > RADIUS + 0.1:
            spots.append((at, f))
    col = bpy.data.collections.new("balls")
    ctx.scene.collection.children.link(col)
    import bmesh

    for k, (at, f) in enumerate(spots):
        mesh = bpy.data.meshes.new(f"ball_{k}")
        bm = bmesh.new()
        bmesh.ops.create_uvsphere(bm, u_segments=24, v_segments=12, radius=RADIUS)
        bm.to_mesh(mesh)
        bm.free()
        ball = bpy.data.objects.new(f"ball_{k}", mesh)
        ball.location = at.tolist()
        col.objects.link(ball)
        for p in mesh.polygons:
            p.use_smooth = True
        ball.data.materials.append(make_material(f"ball_{k}", COLORS[k % len(COLORS)], roughness=0.4))
        with bpy.context.temp_override(object=ball, active_object=ball, selected_objects=[ball], scene=ctx.scene):
            bpy.ops.rigidbody.object_add(type="ACTIVE")
        ball.rigid_body.collision_shape = "SPHERE"
        ball.rigid_body.mass = MASS
        ball.rigid_body.friction = 0.6
        ball.rigid_body.restitution = 0.5
        ctx.elements.append(ball)
    ctx.notes.append(f"balls: {len(spots)} balls of radius {RADIUS:g} m where a foot passes at frames "
                     f"{', '.join(str(f) for _, f in spots)}")
