"""The Blender scene of a proxy: runs inside Blender (imports ``bpy``); see :mod:`celproxy.blender`.

:func:`build_scene` turns a :class:`~celproxy.proxies.model.Proxy` into a scene an artist can open:
the per-frame camera, the collision volumes as animated tapered cylinders and spheres with Blender's
Collision modifier (held out of renders: they hide what they occlude but are never seen), the
attachment points as animated empties, and a ground plane. Recipes (:mod:`celproxy.blender.recipes`)
then add the elements that interact with them. Blender frame ``i + 1`` is drawn frame ``i``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Matrix

from .convert import blender_camera, limb_frames, to_blender

__all__ = ["SceneContext", "build_scene", "keyframe_object", "add_collision", "make_material", "follow_empty"]

#: Vertices around each collision cylinder.
CYLINDER_SEGMENTS = 24
#: Blender's collision settings for the proxies: outer thickness (m) and friction.
COLLISION_THICKNESS = 0.01
COLLISION_FRICTION = 5.0


@dataclass
class SceneContext:
    """What a recipe builds on (Blender objects and the proxy in Blender's coordinates).

    markers : (F, M, 3) Blender world positions of the attachment points (NaN where unsolved).
    names : the marker names (columns of ``markers``). fps : drawing frame rate. frames : F.
    volumes, spheres, empties : Blender objects by limb name / marker name.
    floor : the ground's height (Blender z, metres). elements : the objects a recipe added that
    are rendered and exported (recipes append to it).
    """

    proxy: object
    markers: np.ndarray
    names: tuple[str, ...]
    fps: float
    frames: int
    scene: object
    camera: object
    volumes: dict = field(default_factory=dict)
    spheres: dict = field(default_factory=dict)
    empties: dict = field(default_factory=dict)
    ground: object = None
    floor: float = 0.0
    elements: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    def marker(self, name: str) -> np.ndarray:
        """(F, 3) Blender world trajectory of one marker."""
        return self.markers[:, self.names.index(name)]

    def radius(self, limb: str, end: int = 0) -> np.ndarray:
        """(F,) radius (m) of a volume at its start (end=0) or end (end=1)."""
        for v in self.proxy.volumes:
            if v.name == limb:
                return v.radius[:, end]
        raise KeyError(limb)


def _quaternions(mats: np.ndarray) -> list:
    """Rotation matrices → quaternions with consistent signs (no flips between frames)."""
    out, prev = [], None
    for m in mats:
        q = Matrix(m.tolist()).to_quaternion()
        if prev is not None and prev.dot(q) < 0:
            q.negate()
        out.append(q)
        prev = q
    return out


def keyframe_object(obj, location: np.ndarray | None = None, matrix: np.ndarray | None = None,
                    scale: np.ndarray | None = None) -> None:
    """Keyframe per-frame location (F, 3), rotation (F, 3, 3) and scale (F, 3) at frames 1..F.

    NaN frames are skipped (Blender interpolates over them).
    """
    obj.rotation_mode = "QUATERNION"
    n = len(next(a for a in (location, matrix, scale) if a is not None))
    quats = None
    if matrix is not None:  # NaN frames (skipped below) get the identity, so the signs stay continuous
        quats = _quaternions(np.where(np.isfinite(matrix).all(axis=(1, 2))[:, None, None], matrix, np.eye(3)))
    for i in range(n):
        f = i + 1
        if location is not None and np.isfinite(location[i]).all():
            obj.location = location[i].tolist()
            obj.keyframe_insert("location", frame=f)
        if matrix is not None and np.isfinite(matrix[i]).all():
            obj.rotation_quaternion = quats[i]
            obj.keyframe_insert("rotation_quaternion", frame=f)
        if scale is not None and np.isfinite(scale[i]).all():
            obj.scale = scale[i].tolist()
            obj.keyframe_insert("scale", frame=f)


def make_material(name: str, color: tuple[float, float, float, float], roughness: float = 0.6):
    """A Principled BSDF material of ``color`` (linear RGBA)."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = color
    bsdf.inputs["Roughness"].default_value = roughness
    mat.diffuse_color = color
    return mat


def add_collision(obj, thickness: float = COLLISION_THICKNESS) -> None:
    """Blender's Collision modifier on ``obj`` (cloth and soft bodies collide with it)."""
    obj.modifiers.new("Collision", "COLLISION")
    obj.collision.thickness_outer = thickness
    obj.collision.cloth_friction = COLLISION_FRICTION
    obj.collision.use_culling = False


def _tapered_cylinder(name: str, r1: float, r2: float):
    """A closed unit-length cylinder along local +Z with radii r1 (z = 0) and r2 (z = 1), and two
    shape keys ``radius_from`` / ``radius_to`` that add 1 m of radius per unit to either end."""
    n = CYLINDER_SEGMENTS
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    verts = [(r1 * c, r1 * s, 0.0) for c, s in ring] + [(r2 * c, r2 * s, 1.0) for c, s in ring]
    verts += [(0.0, 0.0, 0.0), (0.0, 0.0, 1.0)]
    faces = [(i, (i + 1) % n, n + (i + 1) % n, n + i) for i in range(n)]
    faces += [(2 * n, (i + 1) % n, i) for i in range(n)] + [(2 * n + 1, n + i, n + (i + 1) % n) for i in range(n)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    obj.shape_key_add(name="Basis", from_mix=False)
    for key_name, offset in (("radius_from", 0), ("radius_to", n)):
        key = obj.shape_key_add(name=key_name, from_mix=False)
        key.slider_min, key.slider_max = -10.0, 10.0
        for i, (c, s) in enumerate(ring):
            v = key.data[offset + i].co
            key.data[offset + i].co = (v[0] + c, v[1] + s, v[2])
    return obj


def follow_empty(ctx: SceneContext, name: str, location: np.ndarray, matrix: np.ndarray | None = None):
    """An empty keyframed along ``location`` (F, 3) (and ``matrix`` (F, 3, 3)): what recipes pin to."""
    emp = bpy.data.objects.new(name, None)
    emp.empty_display_type = "ARROWS"
    emp.empty_display_size = 0.1
    ctx.scene.collection.objects.link(emp)
    keyframe_object(emp, location=location, matrix=matrix)
    return emp


def _collection(scene, name: str):
    col = bpy.data.collections.new(name)
    scene.collection.children.link(col)
    return col


def build_scene(proxy, *, samples: int = 16, resolution_percent: int = 100) -> SceneContext:
    """Empty the current Blender file and build the proxy's scene in it (see the module docstring)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.edit.keyframe_new_interpolation_type = "LINEAR"
    scene = bpy.context.scene
    F = proxy.n_frames
    W, H = proxy.image_size
    fps_int = max(1, int(round(proxy.fps)))
    scene.render.fps, scene.render.fps_base = fps_int, fps_int / proxy.fps
    scene.frame_start, scene.frame_end = 1, F
    scene.render.resolution_x, scene.render.resolution_y = W, H
    scene.render.resolution_percentage = resolution_percent
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.render.film_transparent = True
    scene.view_settings.view_transform = "Standard"
    scene.unit_settings.system = "METRIC"

    # the artist's camera, per frame
    cam = proxy.camera.frames(F)
    bc = blender_camera(cam.K, cam.R, cam.t, (W, H))
    cam_data = bpy.data.cameras.new("camera")
    cam_data.sensor_fit = bc.sensor_fit
    cam_data.sensor_width = cam_data.sensor_height = bc.sensor_mm
    cam_data.clip_start, cam_data.clip_end = 0.01, 1000.0
    cam_obj = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam_obj)
    scene.camera = cam_obj
    keyframe_object(cam_obj, location=bc.location, matrix=bc.matrix)
    for i in range(F):
        cam_data.lens, cam_data.shift_x, cam_data.shift_y = float(bc.lens[i]), float(bc.shift_x[i]), float(bc.shift_y[i])
        for prop in ("lens", "shift_x", "shift_y"):
            cam_data.keyframe_insert(prop, frame=i + 1)

    ctx = SceneContext(proxy=proxy, markers=to_blender(proxy.points), names=tuple(proxy.markers), fps=proxy.fps,
                       frames=F, scene=scene, camera=cam_obj)

    # attachment points (level 1)
    points_col = _collection(scene, "attachment_points")
    for k, name in enumerate(proxy.markers):
        emp = bpy.data.objects.new(f"marker_{name}", None)
        emp.empty_display_type = "SPHERE"
        emp.empty_display_size = 0.02
        points_col.objects.link(emp)
        keyframe_object(emp, location=ctx.markers[:, k])
        ctx.empties[name] = emp

    # collision volumes (level 2): held out of renders, seen by the simulations
    vol_col = _collection(scene, "collision_volumes")
    proxy_mat = make_material("proxy", (0.8, 0.5, 0.3, 0.35))
    for v in proxy.volumes:
        a, b = ctx.marker(v.start), ctx.marker(v.end)
        loc, mat, length = limb_frames(a, b)
        r = np.where(np.isfinite(v.radius), v.radius, np.nanmean(v.radius, axis=0) if np.isfinite(v.radius).any() else 0.05)
        rm = r.mean(axis=0)
        obj = _tapered_cylinder(f"volume_{v.name}", float(rm[0]), float(rm[1]))
        obj.data.materials.append(proxy_mat)
        vol_col.objects.link(obj)
        keyframe_object(obj, location=loc, matrix=mat, scale=np.stack([np.ones(F), np.ones(F), length], axis=1))
        kb = obj.data.shape_keys.key_blocks
        for i in range(F):
            for j, key in enumerate(("radius_from", "radius_to")):
                kb[key].value = float(r[i, j] - rm[j])
                kb[key].keyframe_insert("value", frame=i + 1)
        add_collision(obj)
        obj.is_holdout = True
        ctx.volumes[v.name] = obj
    for s in proxy.spheres:
        r = np.where(np.isfinite(s.radius), s.radius, np.nanmean(s.radius) if np.isfinite(s.radius).any() else 0.05)
        mesh = bpy.data.meshes.new(f"sphere_{s.marker}")
        obj = bpy.data.objects.new(f"sphere_{s.marker}", mesh)
        _uv_sphere(mesh)
        obj.data.materials.append(proxy_mat)
        vol_col.objects.link(obj)
        keyframe_object(obj, location=ctx.marker(s.marker), scale=np.repeat(r[:, None], 3, axis=1))
        add_collision(obj)
        obj.is_holdout = True
        ctx.spheres[s.marker] = obj

    # the ground: the lowest the proxies reach, held out (it hides what is below the floor)
    ctx.floor = _floor_height(ctx)
    mesh = bpy.data.meshes.new("ground")
    ext = 50.0
    mesh.from_pydata([(-ext, -ext, 0), (ext, -ext, 0), (ext, ext, 0), (-ext, ext, 0)], [], [(0, 1, 2, 3)])
    ground = bpy.data.objects.new("ground", mesh)
    ground.location = (0.0, 0.0, ctx.floor)
    scene.collection.objects.link(ground)
    add_collision(ground, thickness=0.005)
    ground.is_holdout = True
    ctx.ground = ground

    # light: a sun from above the camera's side, and a soft grey world
    sun = bpy.data.lights.new("sun", "SUN")
    sun.energy = 3.0
    sun.angle = np.radians(10.0)
    sun_obj = bpy.data.objects.new("sun", sun)
    sun_obj.rotation_euler = (np.radians(40.0), 0.0, np.radians(30.0))
    scene.collection.objects.link(sun_obj)
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.6, 0.6, 0.6, 1.0)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.6
    scene.world = world
    return ctx


def _uv_sphere(mesh, rings: int = 12, segments: int = 24) -> None:
    """A unit UV sphere into ``mesh`` (bmesh's primitive)."""
    import bmesh

    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=segments, v_segments=rings, radius=1.0)
    bm.to_mesh(mesh)
    bm.free()


def _floor_height(ctx: SceneContext) -> float:
    """The lowest point the collision volumes (or, without them, the points) reach over the clip."""
    lows = []
    for v in ctx.proxy.volumes:
        for j, m in enumerate((v.start, v.end)):
            z = ctx.marker(m)[:, 2] - v.radius[:, j]
            lows.append(np.nanmin(z) if np.isfinite(z).any() else np.nan)
    lows = [x for x in lows if np.isfinite(x)]
    if lows:
        return float(min(lows))
    return float(np.nanmin(ctx.markers[..., 2]))
