"""Shared pieces of the recipes: body frames from the attachment points, cloth meshes, pinning."""

from __future__ import annotations

import numpy as np

__all__ = ["body_frame", "unit", "cloth_settings", "pin_group", "mesh_object", "fill_gaps", "colliders"]


def unit(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` scaled to length 1."""
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def fill_gaps(a: np.ndarray) -> np.ndarray:
    """(F, 3) trajectory with NaN frames filled by linear interpolation over time (held at the ends).

    Raises ValueError (the recipe cannot be built) when no frame has the marker.
    """
    from ...prior.timewarp import fill_gaps as fill_tracks

    out = fill_tracks(np.asarray(a, float)[:, None])[:, 0]
    if np.isnan(out).any():
        raise ValueError("no frame has this marker")
    return out


def body_frame(origin: np.ndarray, left: np.ndarray, right: np.ndarray, up_to: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations (columns x, y, z) of a body-attached frame in Blender's world.

    z points from ``origin`` towards ``up_to`` (e.g. pelvis → neck), x from ``right`` to ``left``
    made perpendicular to z, y = z × x (forwards for a character facing −y... whichever way it faces).
    """
    z = unit(up_to - origin)
    x = left - right
    x = unit(x - np.sum(x * z, axis=1, keepdims=True) * z)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def colliders(ctx, name: str, limbs, *, ground: bool = True):
    """A collection of the named limbs' collision volumes (those the proxy has), and the ground: what a
    cloth collides with when only part of the body should touch it."""
    import bpy

    col = bpy.data.collections.new(name)
    for limb in limbs:
        if limb in ctx.volumes:
            col.objects.link(ctx.volumes[limb])
    if ground and ctx.ground is not None:
        col.objects.link(ctx.ground)
    return col


def mesh_object(bpy, name: str, verts, faces, collection):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(map(float, v)) for v in verts], [], [tuple(map(int, f)) for f in faces])
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    collection.objects.link(obj)
    return obj


def pin_group(obj, indices, name: str = "pin"):
    """A vertex group of weight 1 on ``indices``: the cloth's pinned vertices."""
    g = obj.vertex_groups.new(name=name)
    g.add([int(i) for i in indices], 1.0, "REPLACE")
    return g


def cloth_settings(obj, frames: int, *, pin: str | None = "pin", mass: float = 0.15, quality: int = 10,
                   stiffness: float = 10.0, bending: float = 0.5, collision_distance: float = 0.01,
                   air_damping: float = 1.0):
    """A Cloth modifier on ``obj`` simulated over frames 1..F; returns the modifier."""
    mod = obj.modifiers.new("Cloth", "CLOTH")
    s = mod.settings
    s.quality = quality
    s.mass = mass
    s.tension_stiffness = s.compression_stiffness = s.shear_stiffness = stiffness
    s.bending_stiffness = bending
    s.air_damping = air_damping
    if pin:
        s.vertex_group_mass = pin
    c = mod.collision_settings
    c.collision_quality = 5
    c.distance_min = collision_distance
    c.use_self_collision = False
    mod.point_cache.frame_start = 1
    mod.point_cache.frame_end = frames
    return mod
