"""Run inside Blender (``python tests/blender/camera_probe.py PROXY.json OUT.json FRAME...``).

Builds the proxy's scene with celproxy.blender.scene, hides the proxies, puts a small emissive
sphere at every level-1 point of each given frame (object index = marker index + 1), renders with
Cycles through the exported camera and writes, per frame and marker, the sphere's centroid in
celproxy pixel coordinates (continuous: pixel (i, j) covers [i, i+1) x [j, j+1)) to OUT.json.
"""

import json
import sys
import tempfile
from pathlib import Path

import bpy
import numpy as np

from celproxy.blender.convert import to_blender
from celproxy.blender.scene import build_scene
from celproxy.io.exr import read_exr_channels
from celproxy.io.proxy_json import read_proxy

PROBE_PX = 2.5  # sphere radius on screen, pixels

proxy_path, out_path, frames = sys.argv[1], sys.argv[2], [int(f) for f in sys.argv[3:]]
proxy = read_proxy(proxy_path)
ctx = build_scene(proxy, samples=64)
for ob in list(ctx.volumes.values()) + list(ctx.spheres.values()) + [ctx.ground]:
    ob.hide_render = True
sc = ctx.scene
sc.view_layers[0].use_pass_object_index = True
sc.render.image_settings.file_format = "OPEN_EXR_MULTILAYER"
sc.render.image_settings.color_depth = "32"
mat = bpy.data.materials.new("probe")
mat.use_nodes = True
nodes = mat.node_tree.nodes
nodes.clear()
em = nodes.new("ShaderNodeEmission")
outn = nodes.new("ShaderNodeOutputMaterial")
mat.node_tree.links.new(em.outputs[0], outn.inputs[0])
cam = proxy.camera.frames(proxy.n_frames)
depth = cam.depth(proxy.points)
result = {}
with tempfile.TemporaryDirectory() as tmp:
    for f in frames:
        probes = []
        for k, name in enumerate(proxy.markers):
            if not np.isfinite(proxy.points[f, k]).all():
                continue
            mesh = bpy.data.meshes.new(f"probe_{name}")
            import bmesh

            bm = bmesh.new()
            bmesh.ops.create_uvsphere(bm, u_segments=16, v_segments=8, radius=PROBE_PX * depth[f, k] / cam.K[f, 0, 0])
            bm.to_mesh(mesh)
            bm.free()
            ob = bpy.data.objects.new(f"probe_{name}", mesh)
            ob.data.materials.append(mat)
            ob.location = to_blender(proxy.points[f, k]).tolist()
            ob.pass_index = k + 1
            sc.collection.objects.link(ob)
            probes.append(ob)
        sc.frame_set(f + 1)
        sc.render.filepath = str(Path(tmp) / f"f{f}.exr")
        bpy.ops.render.render(write_still=True)
        ch = read_exr_channels(sc.render.filepath)
        A = next(v for k, v in ch.items() if k.endswith("Combined.A"))
        idx = np.rint(next(v for k, v in ch.items() if k.endswith("IndexOB.X"))).astype(int)
        cents = {}
        for k, name in enumerate(proxy.markers):
            ys, xs = np.nonzero(idx == k + 1)
            if len(xs):
                w = A[ys, xs]
                cents[name] = [float((xs * w).sum() / w.sum() + 0.5), float((ys * w).sum() / w.sum() + 0.5), int(len(xs))]
        result[str(f)] = cents
        for ob in probes:
            bpy.data.objects.remove(ob)
Path(out_path).write_text(json.dumps(result), encoding="utf-8")
