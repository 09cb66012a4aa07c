"""Run inside Blender (``python tests/blender/usd_probe.py PROXY.usdc OUT.json``).

Imports the USD stage with Blender's own importer (``bpy.ops.wm.usd_import``) and writes, per frame
of the stage and per object under volumes/markers, what Blender shows: a volume's evaluated mesh
vertices in celproxy's world (Blender's Z up turned back to Y up) and a marker's world location.
"""

import json
import sys

import bpy
import numpy as np

usd_path, out_path = sys.argv[1], sys.argv[2]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.usd_import(filepath=usd_path)
sc = bpy.context.scene
Z_TO_Y = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # Blender (x, y, z) → celproxy (x, z, −y)
out = {"frames": {}, "objects": sorted(o.name for o in bpy.data.objects)}
for f in range(sc.frame_start, sc.frame_end + 1):
    sc.frame_set(f)
    dg = bpy.context.evaluated_depsgraph_get()
    row = {}
    for o in bpy.data.objects:
        e = o.evaluated_get(dg)
        if o.type == "MESH":
            m = e.to_mesh()
            v = np.array([(e.matrix_world @ p.co)[:] for p in m.vertices])
            row[o.name] = (v @ Z_TO_Y.T).tolist()
            e.to_mesh_clear()
        else:
            row[o.name] = [list(Z_TO_Y @ np.array(e.matrix_world.translation[:]))]
    out["frames"][str(f)] = row
with open(out_path, "w") as fh:
    json.dump(out, fh)
