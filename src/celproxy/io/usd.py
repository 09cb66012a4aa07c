"""The proxy as an animated USD stage in text form (.usda), written with usd-core (``pxr``).

Stage: upAxis Y, metersPerUnit 1 (celproxy's world, unchanged), time code i = frame i, with
timeCodesPerSecond = framesPerSecond = fps (so frame i is at i / fps seconds), startTimeCode 0,
endTimeCode F − 1. Every animated attribute has one time sample per frame. Prims (defaultPrim
``/proxy``):

- ``/proxy/markers/<name>``: Xform, a translate op (double3, metres) per frame; gaps held at the
  nearest solved frame; a marker never solved gets no prim.
- ``/proxy/volumes/<name>``: Mesh, a capped tapered cylinder from the start marker (radius r₁) to the
  end marker (r₂), 16 segments: ``points`` (2·16, metres) per frame, ``faceVertexCounts`` and
  ``faceVertexIndices`` constant (16 quads, two 16-gons), subdivisionScheme none, ``extent`` per frame;
  plus ``celproxy:start``, ``celproxy:end`` (strings) and ``celproxy:radius`` (float2 (r₁, r₂) per frame).
- ``/proxy/spheres/<marker>``: Sphere, ``radius`` and a translate op per frame, ``extent`` per frame.
- ``/proxy/camera``: Camera with a 36 mm horizontal aperture: focalLength = f_x / w · 36,
  verticalAperture = focalLength · h / f_y, horizontal/verticalApertureOffset for the principal point
  ((w/2 − c_x) · 36 / w and (c_y − h/2) · verticalAperture / h; USD's +Y is up, OpenCV's y down),
  clippingRange (0.05, 1000) m, and a transform op (matrix) per frame: the camera centre and the
  rotation Rᵀ · diag(1, −1, −1) (USD cameras look down −Z with +Y up). The lens attributes are
  time-sampled only when K changes over the frames.

The root layer's customLayerData holds {"generator": "celproxy", "fps", "markers", "skipped"}.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, Vt
from scipy.spatial.transform import Rotation

from ..proxies.model import Proxy
from .atomic import atomic_path
from .meshes import axis_rotations, camera_to_world, cylinder_polygons, proxy_tracks, tapered_cylinders

__all__ = ["write_proxy_usda", "build_proxy_stage", "FILM_WIDTH_MM", "CYLINDER_SEGMENTS"]

FILM_WIDTH_MM = 36.0
CYLINDER_SEGMENTS = 16
ZNEAR, ZFAR = 0.05, 1000.0  # metres


def _name(raw: str, taken: set[str]) -> str:
    """A valid, unique USD prim name for ``raw``."""
    name = Tf.MakeValidIdentifier(raw)
    base, i = name, 1
    while name in taken:
        name, i = f"{base}_{i}", i + 1
    taken.add(name)
    return name


def _samples(attr: Usd.Attribute, values, convert) -> None:
    """One time sample per frame: values[i] at time code i."""
    for i, v in enumerate(values):
        attr.Set(convert(v), Usd.TimeCode(float(i)))


def _constant_or_samples(attr: Usd.Attribute, values: np.ndarray) -> None:
    """A default value when ``values`` (F,) is constant, else one time sample per frame."""
    values = np.asarray(values, float)
    if np.ptp(values) <= 1e-9 * max(1.0, float(np.abs(values).max())):
        attr.Set(float(values[0]))
    else:
        _samples(attr, values, float)


def _vec3d(v: np.ndarray) -> Gf.Vec3d:
    return Gf.Vec3d(*(float(x) for x in v))


def camera_lens(K: np.ndarray, image_size: tuple[int, int]) -> dict[str, float]:
    """USD lens attributes (millimetres) of OpenCV intrinsics K (3, 3) pixels for a (w, h) pixel image."""
    w, h = image_size
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    focal = fx / w * FILM_WIDTH_MM
    vertical = focal * h / fy
    return {
        "focalLength": float(focal),
        "horizontalAperture": FILM_WIDTH_MM,
        "verticalAperture": float(vertical),
        "horizontalApertureOffset": float((w / 2.0 - cx) * FILM_WIDTH_MM / w),
        "verticalApertureOffset": float((cy - h / 2.0) * vertical / h),
    }


def build_proxy_stage(proxy: Proxy) -> Usd.Stage:
    """The in-memory stage of ``proxy``, as :func:`write_proxy_usda` saves it."""
    tr = proxy_tracks(proxy)
    F = tr.times.shape[0]
    stage = Usd.Stage.CreateInMemory("proxy.usda")
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(0.0)
    stage.SetEndTimeCode(float(F - 1))
    stage.SetTimeCodesPerSecond(tr.fps)
    stage.SetFramesPerSecond(tr.fps)
    root = UsdGeom.Xform.Define(stage, "/proxy")
    stage.SetDefaultPrim(root.GetPrim())
    stage.GetRootLayer().customLayerData = {
        "generator": "celproxy",
        "fps": tr.fps,
        "markers": Vt.StringArray(list(proxy.markers)),
        "skipped": Vt.StringArray(list(tr.skipped)),
    }

    taken: set[str] = set()
    UsdGeom.Scope.Define(stage, "/proxy/markers")
    for name, p in tr.markers.items():
        xf = UsdGeom.Xform.Define(stage, f"/proxy/markers/{_name(name, taken)}")
        _samples(xf.AddTranslateOp(), p, _vec3d)

    if tr.volumes:
        taken = set()
        UsdGeom.Scope.Define(stage, "/proxy/volumes")
        counts, indices = cylinder_polygons(CYLINDER_SEGMENTS)
        for v in tr.volumes:
            mesh = UsdGeom.Mesh.Define(stage, f"/proxy/volumes/{_name(v.name, taken)}")
            mesh.CreateFaceVertexCountsAttr(Vt.IntArray([int(c) for c in counts]))
            mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in indices]))
            mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
            mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
            rot = Rotation.from_quat(axis_rotations(v.b - v.a)).as_matrix()
            pts_attr, ext_attr = mesh.CreatePointsAttr(), mesh.CreateExtentAttr()
            verts = tapered_cylinders(v.a, v.b, v.radius, rot, CYLINDER_SEGMENTS).astype(np.float32)  # (F, 2S, 3)
            ext = np.stack([verts.min(axis=1), verts.max(axis=1)], axis=1)  # (F, 2, 3)
            for i in range(F):
                t = Usd.TimeCode(float(i))
                pts_attr.Set(Vt.Vec3fArray.FromNumpy(verts[i]), t)
                ext_attr.Set(Vt.Vec3fArray.FromNumpy(ext[i]), t)
            prim = mesh.GetPrim()
            prim.CreateAttribute("celproxy:start", Sdf.ValueTypeNames.String, custom=True).Set(v.start)
            prim.CreateAttribute("celproxy:end", Sdf.ValueTypeNames.String, custom=True).Set(v.end)
            _samples(
                prim.CreateAttribute("celproxy:radius", Sdf.ValueTypeNames.Float2, custom=True),
                v.radius,
                lambda r: Gf.Vec2f(float(r[0]), float(r[1])),
            )

    if tr.spheres:
        taken = set()
        UsdGeom.Scope.Define(stage, "/proxy/spheres")
        for s in tr.spheres:
            sph = UsdGeom.Sphere.Define(stage, f"/proxy/spheres/{_name(s.marker, taken)}")
            _samples(sph.AddTranslateOp(), s.center, _vec3d)
            _samples(sph.CreateRadiusAttr(), s.radius, float)
            ext = (np.asarray(s.radius, np.float32)[:, None, None] * np.array([[-1.0] * 3, [1.0] * 3], np.float32))
            _samples(sph.CreateExtentAttr(), ext, Vt.Vec3fArray.FromNumpy)

    cam = tr.camera
    ucam = UsdGeom.Camera.Define(stage, "/proxy/camera")
    ucam.CreateProjectionAttr(UsdGeom.Tokens.perspective)
    ucam.CreateClippingRangeAttr(Gf.Vec2f(ZNEAR, ZFAR))
    lens = [camera_lens(K, cam.image_size) for K in np.asarray(cam.K)]
    for key in ("focalLength", "horizontalAperture", "verticalAperture", "horizontalApertureOffset", "verticalApertureOffset"):
        attr = getattr(ucam, f"Create{key[0].upper()}{key[1:]}Attr")()
        _constant_or_samples(attr, np.array([l[key] for l in lens]))
    rot = camera_to_world(cam.R)
    centers = cam.centers()
    op = ucam.AddTransformOp()
    for i in range(F):
        m = np.eye(4)
        m[:3, :3] = rot[i].T  # Gf matrices act on row vectors
        m[3, :3] = centers[i]
        op.Set(Gf.Matrix4d(*(float(x) for x in m.reshape(-1))), Usd.TimeCode(float(i)))
    return stage


def write_proxy_usda(proxy: Proxy, path: str | os.PathLike) -> None:
    """Write ``proxy`` to ``path`` as a text USD stage (.usda), atomically (see the module docstring).

    The stage is exported as usda text whatever ``path``'s suffix (USD reads it as ``.usd`` too).
    Raises ValueError for an inconsistent proxy (nothing is written then).
    """
    stage = build_proxy_stage(proxy)  # keep the stage alive while its layer is used
    text = stage.GetRootLayer().ExportToString()
    with atomic_path(Path(path), suffix=".usda") as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
