"""The proxy as an animated glTF 2.0 binary (.glb), written with pygltflib.

Units and axes: glTF's own — right-handed, Y up, metres, like celproxy's world — so positions are
written unchanged. Frame i is keyframe i at i / fps seconds, every track LINEAR with one keyframe
per frame. Nodes (all roots of the one scene):

- ``marker_<name>``: an empty node whose translation follows the marker (gaps held at the nearest
  solved frame; a marker never solved gets no node).
- ``volume_<name>``: the unit cylinder (+Y, y ∈ [0, 1], radius 1, capped, with normals) and one morph
  target that moves its top ring out by its unit radial directions. translation = the start marker,
  rotation = the shortest arc turning +Y onto end − start (the previous one kept where the axis has
  no length), scale = (r₁, |end − start|, r₁), morph weight w = r₂ / r₁ − 1, so the top radius is r₂.
  r₁ = 0 is written as a tiny epsilon (``meshes.EPS_RADIUS``).
- ``sphere_<marker>``: a unit UV sphere, translation = the marker, uniform scale = the radius.
- ``camera``: a perspective camera (yfov = 2 atan(h / 2 f_y), aspectRatio = w / h from frame 0's K and
  the image size; znear 0.05 m, zfar 1000 m) whose node follows the camera centre, rotated by
  Rᵀ · diag(1, −1, −1) (glTF cameras look down −Z with +Y up, OpenCV's down +Z with y down).
  glTF cannot animate the field of view nor shift the principal point: a zoom or an off-centre
  principal point is recorded only in the camera's extras.

``asset.extras`` holds {"generator": "celproxy", "fps", "markers", "skipped", "n_frames"}.
"""

from __future__ import annotations

import os

import numpy as np
import pygltflib as gl
from scipy.spatial.transform import Rotation

from ..proxies.model import Proxy
from .atomic import atomic_write_bytes
from .meshes import axis_frames, camera_to_world, continuous_quaternions, proxy_tracks, unit_cylinder, unit_sphere

__all__ = ["write_proxy_glb", "build_proxy_gltf", "ZNEAR", "ZFAR", "CYLINDER_SEGMENTS"]

ZNEAR = 0.05  # metres
ZFAR = 1000.0  # metres
CYLINDER_SEGMENTS = 16
SPHERE_RINGS, SPHERE_SEGMENTS = 12, 24


class _Builder:
    """One binary buffer, one buffer view per accessor (4-byte aligned), float32 / uint16 / uint32."""

    def __init__(self) -> None:
        self.gltf = gl.GLTF2(asset=gl.Asset(generator="celproxy", version="2.0"))
        self.blob = bytearray()

    def _view(self, data: bytes, target: int | None) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        view = gl.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data))
        if target is not None:
            view.target = target
        self.blob += data
        self.gltf.bufferViews.append(view)
        return len(self.gltf.bufferViews) - 1

    def floats(self, values: np.ndarray, kind: str, *, target: int | None = None, bounds: bool = False) -> int:
        """An accessor of float32 ``values`` (N,) for SCALAR or (N, k) for VEC3/VEC4; with min/max if ``bounds``."""
        a = np.ascontiguousarray(values, dtype=np.float32)
        if not np.isfinite(a).all():
            raise ValueError("glTF export: a non-finite value reached an accessor")
        acc = gl.Accessor(
            bufferView=self._view(a.tobytes(), target),
            componentType=gl.FLOAT,
            count=int(a.shape[0]),
            type=kind,
        )
        if bounds:
            flat = a.reshape(a.shape[0], -1)
            acc.min = [float(v) for v in flat.min(axis=0)]
            acc.max = [float(v) for v in flat.max(axis=0)]
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def indices(self, triangles: np.ndarray, n_vertices: int) -> int:
        small = n_vertices < 65535
        a = np.ascontiguousarray(np.asarray(triangles).reshape(-1), dtype=np.uint16 if small else np.uint32)
        acc = gl.Accessor(
            bufferView=self._view(a.tobytes(), gl.ELEMENT_ARRAY_BUFFER),
            componentType=gl.UNSIGNED_SHORT if small else gl.UNSIGNED_INT,
            count=int(a.size),
            type=gl.SCALAR,
        )
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def material(self, name: str, rgba: tuple[float, float, float, float]) -> int:
        self.gltf.materials.append(
            gl.Material(
                name=name,
                pbrMetallicRoughness=gl.PbrMetallicRoughness(baseColorFactor=list(rgba), metallicFactor=0.0, roughnessFactor=0.8),
                alphaMode=gl.BLEND if rgba[3] < 1.0 else gl.OPAQUE,
                doubleSided=False,
            )
        )
        return len(self.gltf.materials) - 1

    def node(self, node: gl.Node) -> int:
        self.gltf.nodes.append(node)
        return len(self.gltf.nodes) - 1


def _cylinder_mesh(b: _Builder) -> int:
    m = unit_cylinder(CYLINDER_SEGMENTS)
    V = m.positions.shape[0]
    prim = gl.Primitive(
        attributes=gl.Attributes(
            POSITION=b.floats(m.positions, gl.VEC3, target=gl.ARRAY_BUFFER, bounds=True),
            NORMAL=b.floats(m.normals, gl.VEC3, target=gl.ARRAY_BUFFER),
        ),
        indices=b.indices(m.triangles, V),
        material=b.material("volume", (0.25, 0.55, 0.9, 1.0)),
        mode=gl.TRIANGLES,
    )
    prim.targets = [gl.Attributes(POSITION=b.floats(m.top_delta, gl.VEC3, target=gl.ARRAY_BUFFER, bounds=True))]
    b.gltf.meshes.append(gl.Mesh(name="tapered_cylinder", primitives=[prim], weights=[0.0], extras={"targetNames": ["taper"]}))
    return len(b.gltf.meshes) - 1


def _sphere_mesh(b: _Builder) -> int:
    pos, nrm, tri = unit_sphere(SPHERE_RINGS, SPHERE_SEGMENTS)
    prim = gl.Primitive(
        attributes=gl.Attributes(
            POSITION=b.floats(pos, gl.VEC3, target=gl.ARRAY_BUFFER, bounds=True),
            NORMAL=b.floats(nrm, gl.VEC3, target=gl.ARRAY_BUFFER),
        ),
        indices=b.indices(tri, pos.shape[0]),
        material=b.material("sphere", (0.9, 0.45, 0.2, 1.0)),
        mode=gl.TRIANGLES,
    )
    b.gltf.meshes.append(gl.Mesh(name="sphere", primitives=[prim]))
    return len(b.gltf.meshes) - 1


def _camera_fov(K: np.ndarray, image_size: tuple[int, int]) -> tuple[float, float]:
    """(yfov radians, aspectRatio) from K (3, 3) pixels and (w, h) pixels."""
    w, h = image_size
    return float(2.0 * np.arctan(h / (2.0 * K[1, 1]))), float(w / h)


def build_proxy_gltf(proxy: Proxy) -> gl.GLTF2:
    """The glTF document of ``proxy`` (its binary blob set), as :func:`write_proxy_glb` saves it."""
    tr = proxy_tracks(proxy)
    F = tr.times.shape[0]
    b = _Builder()
    channels: list[gl.AnimationChannel] = []
    samplers: list[gl.AnimationSampler] = []
    time = b.floats(tr.times, gl.SCALAR, bounds=True)

    def animate(node: int, path: str, values: np.ndarray, kind: str) -> None:
        samplers.append(gl.AnimationSampler(input=time, output=b.floats(values, kind), interpolation="LINEAR"))
        channels.append(gl.AnimationChannel(sampler=len(samplers) - 1, target=gl.AnimationChannelTarget(node=node, path=path)))

    roots: list[int] = []
    for name, p in tr.markers.items():
        n = b.node(gl.Node(name=f"marker_{name}", translation=[float(v) for v in p[0]], extras={"kind": "marker", "marker": name}))
        animate(n, "translation", p, gl.VEC3)
        roots.append(n)

    if tr.volumes:
        cyl = _cylinder_mesh(b)
        for v in tr.volumes:
            fr = axis_frames(v.a, v.b, v.radius[:, 0], v.radius[:, 1])
            n = b.node(
                gl.Node(
                    name=f"volume_{v.name}",
                    mesh=cyl,
                    translation=[float(x) for x in fr["translation"][0]],
                    rotation=[float(x) for x in fr["rotation"][0]],
                    scale=[float(x) for x in fr["scale"][0]],
                    extras={"kind": "volume", "start": v.start, "end": v.end},
                )
            )
            animate(n, "translation", fr["translation"], gl.VEC3)
            animate(n, "rotation", fr["rotation"], gl.VEC4)
            animate(n, "scale", fr["scale"], gl.VEC3)
            animate(n, "weights", fr["weight"], gl.SCALAR)
            roots.append(n)

    if tr.spheres:
        sph = _sphere_mesh(b)
        for s in tr.spheres:
            scale = np.repeat(s.radius[:, None], 3, axis=1)
            n = b.node(
                gl.Node(
                    name=f"sphere_{s.marker}",
                    mesh=sph,
                    translation=[float(x) for x in s.center[0]],
                    scale=[float(x) for x in scale[0]],
                    extras={"kind": "sphere", "marker": s.marker},
                )
            )
            animate(n, "translation", s.center, gl.VEC3)
            animate(n, "scale", scale, gl.VEC3)
            roots.append(n)

    cam = tr.camera
    yfov, aspect = _camera_fov(cam.K[0], cam.image_size)
    K = np.asarray(cam.K)
    cam_extras = {
        "opencv_K_frame0": K[0].tolist(),
        "image_size": list(cam.image_size),
        "focal_varies": bool(np.ptp(K[:, 0, 0]) > 1e-9 or np.ptp(K[:, 1, 1]) > 1e-9),
    }
    b.gltf.cameras.append(
        gl.Camera(
            name="camera",
            type=gl.PERSPECTIVE,
            perspective=gl.Perspective(yfov=yfov, aspectRatio=aspect, znear=ZNEAR, zfar=ZFAR),
            extras=cam_extras,
        )
    )
    centers = cam.centers()
    quats = continuous_quaternions(Rotation.from_matrix(camera_to_world(cam.R)).as_quat())
    n = b.node(
        gl.Node(
            name="camera",
            camera=0,
            translation=[float(x) for x in centers[0]],
            rotation=[float(x) for x in quats[0]],
            extras={"kind": "camera"},
        )
    )
    animate(n, "translation", centers, gl.VEC3)
    animate(n, "rotation", quats, gl.VEC4)
    roots.append(n)

    g = b.gltf
    g.animations.append(gl.Animation(name="proxy", samplers=samplers, channels=channels))
    g.scenes.append(gl.Scene(name="proxy", nodes=roots))
    g.scene = 0
    g.asset.extras = {
        "generator": "celproxy",
        "fps": tr.fps,
        "n_frames": F,
        "markers": list(proxy.markers),
        "skipped": list(tr.skipped),
    }
    g.buffers.append(gl.Buffer(byteLength=len(b.blob)))
    g.set_binary_blob(bytes(b.blob))
    return g


def write_proxy_glb(proxy: Proxy, path: str | os.PathLike) -> None:
    """Write ``proxy`` to ``path`` as a binary glTF (.glb), atomically (see the module docstring).

    Raises ValueError for an inconsistent proxy (nothing is written then).
    """
    g = build_proxy_gltf(proxy)
    atomic_write_bytes(path, b"".join(g.save_to_bytes()))

