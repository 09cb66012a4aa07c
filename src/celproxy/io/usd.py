"""The proxy as an animated USD stage, written with usd-core (``pxr``): ``proxy.usdc`` (binary crate,
the default) or ``proxy.usda`` (text, ``solve --usd-ascii``); the two hold the same stage.

Stage: upAxis Y, metersPerUnit 1 (celproxy's world, unchanged), time code i = frame i, with
timeCodesPerSecond = framesPerSecond = fps (so frame i is at i / fps seconds), startTimeCode 0,
endTimeCode F − 1. Every animated attribute has one time sample per frame; an attribute that does not
change over the frames has a default value instead. Prims (defaultPrim ``/proxy``):

- ``/proxy/markers/<name>``: Xform, a translate op (double3, metres) per frame; gaps held at the
  nearest solved frame; a marker never solved gets no prim.
- ``/proxy/volumes/<name>``: Cylinder_1 (axis Y) from the start marker to the end marker: a
  translate op (double3, the axis midpoint) and an orient op (quatf, +Y onto the axis) per frame,
  ``height`` (the axis length), ``radiusBottom`` (r₁, at the start marker) and ``radiusTop`` (r₂, at
  the end marker), metres; plus ``celproxy:start`` and ``celproxy:end`` (strings, the markers).
- ``/proxy/spheres/<marker>``: Sphere, ``radius`` per frame; its translate op is its marker's,
  composed from ``/proxy/markers/<marker>`` by an internal reference (the samples are stored once).
- ``/proxy/camera``: Camera with a 36 mm horizontal aperture: focalLength = f_x / w · 36,
  verticalAperture = focalLength · h / f_y, horizontal/verticalApertureOffset for the principal point
  ((w/2 − c_x) · 36 / w and (c_y − h/2) · verticalAperture / h; USD's +Y is up, OpenCV's y down),
  clippingRange (0.05, 1000) m, and a transform op (matrix) per frame: the camera centre and the
  rotation Rᵀ · diag(1, −1, −1) (USD cameras look down −Z with +Y up).

The root layer's customLayerData holds {"generator": "celproxy", "fps", "markers", "skipped"}.

Speed: the time samples are set on the layer (``Sdf.Layer.SetTimeSample``) inside one
``Sdf.ChangeBlock``, from Vt arrays built from numpy in one call each; usd-core's Python API has no
call that sets a whole time-sample map at once, so one call per sample (about 0.9 µs) is the floor.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from itertools import repeat
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, Vt

from ..proxies.model import Proxy
from .atomic import atomic_path
from .meshes import axis_rotations, camera_to_world, proxy_tracks

__all__ = ["write_proxy_usd", "usd_written_aside", "build_proxy_stage", "camera_lens", "FILM_WIDTH_MM", "USD_FORMATS"]

FILM_WIDTH_MM = 36.0
ZNEAR, ZFAR = 0.05, 1000.0  # metres
#: file suffix → usd-core's file format argument
USD_FORMATS = {".usdc": "usdc", ".usda": "usda", ".usd": "usdc"}


def _name(raw: str, taken: set[str]) -> str:
    """A valid, unique USD prim name for ``raw``."""
    name = Tf.MakeValidIdentifier(raw)
    base, i = name, 1
    while name in taken:
        name, i = f"{base}_{i}", i + 1
    taken.add(name)
    return name


class _Samples:
    """Time samples for one layer: attribute → values, one sample per frame (time code = frame).

    :meth:`set` only records; :meth:`write` sets them all on the layer inside one ``Sdf.ChangeBlock``
    (the stage's own API may not be used inside the block, so the prims are defined first).
    """

    def __init__(self, layer: Sdf.Layer) -> None:
        self.layer = layer
        self.pending: list[tuple[Sdf.Path, object]] = []

    def set(self, attr: Usd.Attribute, values) -> None:
        """``values``: a Vt array (or sequence) of F values; values[i] goes to time code i."""
        self.pending.append((attr.GetPath(), values))

    def write(self) -> None:
        put = self.layer.SetTimeSample
        times = [float(i) for i in range(max((len(v) for _, v in self.pending), default=0))]
        with Sdf.ChangeBlock():
            for path, values in self.pending:
                # the calls driven by map, not a Python loop: 20 % less time per sample (measured)
                deque(map(put, repeat(path), times, values), maxlen=0)
        self.pending.clear()

    def scalars(self, attr: Usd.Attribute, values: np.ndarray) -> None:
        """A default value when ``values`` (F,) is constant, else one sample per frame."""
        values = np.asarray(values, float)
        if np.ptp(values) <= 1e-9 * max(1.0, float(np.abs(values).max())):
            attr.Set(float(values[0]))
        else:
            self.set(attr, values.tolist())


def camera_lens(K: np.ndarray, image_size: tuple[int, int]) -> dict[str, np.ndarray]:
    """USD lens attributes (millimetres) of OpenCV intrinsics K (..., 3, 3) pixels for a (w, h) pixel image."""
    K = np.asarray(K, float)
    w, h = image_size
    fx, fy, cx, cy = K[..., 0, 0], K[..., 1, 1], K[..., 0, 2], K[..., 1, 2]
    focal = fx / w * FILM_WIDTH_MM
    vertical = focal * h / fy
    return {
        "focalLength": focal,
        "horizontalAperture": np.full_like(focal, FILM_WIDTH_MM),
        "verticalAperture": vertical,
        "horizontalApertureOffset": (w / 2.0 - cx) * FILM_WIDTH_MM / w,
        "verticalApertureOffset": (cy - h / 2.0) * vertical / h,
    }


def build_proxy_stage(proxy: Proxy, layer: Sdf.Layer | None = None) -> Usd.Stage:
    """The stage of ``proxy``, as :func:`write_proxy_usd` saves it, on ``layer`` (an empty layer; default
    a new in-memory crate layer)."""
    tr = proxy_tracks(proxy)
    F = tr.times.shape[0]
    if layer is None:
        layer = Sdf.Layer.CreateAnonymous("proxy.usdc")  # crate data in memory: the faster to fill and to save
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(0.0)
    stage.SetEndTimeCode(float(F - 1))
    stage.SetTimeCodesPerSecond(tr.fps)
    stage.SetFramesPerSecond(tr.fps)
    root = UsdGeom.Xform.Define(stage, "/proxy")
    stage.SetDefaultPrim(root.GetPrim())
    layer.customLayerData = {
        "generator": "celproxy",
        "fps": tr.fps,
        "markers": Vt.StringArray(list(proxy.markers)),
        "skipped": Vt.StringArray(list(tr.skipped)),
    }
    samples = _Samples(layer)
    taken: set[str] = set()
    UsdGeom.Scope.Define(stage, "/proxy/markers")
    marker_path: dict[str, str] = {}
    for name, p in tr.markers.items():
        marker_path[name] = f"/proxy/markers/{_name(name, taken)}"
        xf = UsdGeom.Xform.Define(stage, marker_path[name])
        samples.set(xf.AddTranslateOp().GetAttr(), Vt.Vec3dArray.FromNumpy(p))

    if tr.volumes:
        taken = set()
        UsdGeom.Scope.Define(stage, "/proxy/volumes")
        for v in tr.volumes:
            cyl = UsdGeom.Cylinder_1.Define(stage, f"/proxy/volumes/{_name(v.name, taken)}")
            cyl.CreateAxisAttr(UsdGeom.Tokens.y)
            q = axis_rotations(v.b - v.a)  # (F, 4) x, y, z, w
            samples.set(cyl.AddTranslateOp().GetAttr(), Vt.Vec3dArray.FromNumpy((v.a + v.b) / 2.0))
            # GfQuatf's memory is (i, j, k, real): scipy's and glTF's (x, y, z, w) order
            samples.set(cyl.AddOrientOp().GetAttr(), Vt.QuatfArray.FromNumpy(q.astype(np.float32)))
            samples.scalars(cyl.CreateHeightAttr(), np.linalg.norm(v.b - v.a, axis=-1))
            samples.scalars(cyl.CreateRadiusBottomAttr(), v.radius[:, 0])
            samples.scalars(cyl.CreateRadiusTopAttr(), v.radius[:, 1])
            prim = cyl.GetPrim()
            prim.CreateAttribute("celproxy:start", Sdf.ValueTypeNames.String, custom=True).Set(v.start)
            prim.CreateAttribute("celproxy:end", Sdf.ValueTypeNames.String, custom=True).Set(v.end)

    if tr.spheres:
        taken = set()
        UsdGeom.Scope.Define(stage, "/proxy/spheres")
        for s in tr.spheres:
            sph = UsdGeom.Sphere.Define(stage, f"/proxy/spheres/{_name(s.marker, taken)}")
            # its centre is its marker's: the marker prim's translate op, composed in by an internal
            # reference (the samples are stored once; a sixth of the stage's samples at 20 markers)
            sph.GetPrim().GetReferences().AddInternalReference(Sdf.Path(marker_path[s.marker]))
            samples.scalars(sph.CreateRadiusAttr(), s.radius)

    cam = tr.camera
    ucam = UsdGeom.Camera.Define(stage, "/proxy/camera")
    ucam.CreateProjectionAttr(UsdGeom.Tokens.perspective)
    ucam.CreateClippingRangeAttr(Gf.Vec2f(ZNEAR, ZFAR))
    for key, values in camera_lens(cam.K, cam.image_size).items():
        attr = getattr(ucam, f"Create{key[0].upper()}{key[1:]}Attr")()
        samples.scalars(attr, np.broadcast_to(values, (F,)))
    m = np.zeros((F, 4, 4))
    m[:, :3, :3] = np.swapaxes(camera_to_world(cam.R), -1, -2)  # Gf matrices act on row vectors
    m[:, 3, :3] = cam.centers()
    m[:, 3, 3] = 1.0
    samples.set(ucam.AddTransformOp().GetAttr(), Vt.Matrix4dArray.FromNumpy(m))
    samples.write()
    return stage


def write_proxy_usd(proxy: Proxy, path: str | os.PathLike) -> None:
    """Write ``proxy`` to ``path`` as a USD stage, atomically (see the module docstring).

    The suffix chooses the encoding: ``.usdc`` or ``.usd`` binary crate, ``.usda`` text. Raises
    ValueError for another suffix or an inconsistent proxy (nothing is written then).
    """
    path = Path(path)
    fmt = USD_FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise ValueError(f"{path.name}: a USD file ends in {', '.join(USD_FORMATS)}")
    with atomic_path(path, suffix=".usd") as tmp:
        # the layer made on its file and saved there: Export from a layer in memory held a second copy
        # of the crate data while it wrote (measured: 44 MB more at 20,000 frames)
        layer = Sdf.Layer.CreateNew(str(tmp), args={"format": fmt})
        if layer is None:
            raise OSError(f"usd-core could not create {tmp}")
        stage = build_proxy_stage(proxy, layer)  # keep the stage alive while its layer is used
        if not layer.Save():
            raise OSError(f"usd-core could not write {tmp}")
        del stage, layer
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())


def _trim_heap() -> None:
    """Give the heap that this process has freed back to the OS (glibc's ``malloc_trim``; nothing
    elsewhere). glibc keeps freed small blocks for reuse, so after the JSON, glTF and BVH writers'
    temporaries the process stays ~125 MB larger than it needs at 20,000 frames (measured) while the
    USD child reaches its own peak beside it. No library call does this; ctypes reaches libc directly."""
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        trim = libc.malloc_trim
    except (OSError, AttributeError):  # not glibc (macOS, musl): nothing to do
        return
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    trim(0)


@contextmanager
def usd_written_aside(proxy: Proxy, path: str | os.PathLike) -> Iterator[None]:
    """Write ``proxy`` to ``path`` as :func:`write_proxy_usd` does, in a child process, while the
    ``with`` block runs; the block's end waits for it and raises OSError with the child's reason if it
    failed. An exception inside the block stops the child (its file is then not written; the atomic
    write leaves at most its temporary file, in the folder being written).

    Why a process: usd-core holds the GIL while it sets samples and saves, so a thread does not run
    beside Python code (measured: no gain), and the time samples cannot be set in bulk (one call each,
    see the module docstring). On two cores the stage and the other files are then written at once.
    """
    path = Path(path)
    with tempfile.TemporaryDirectory(prefix="celproxy-usd-") as tmp:
        src = Path(tmp) / "proxy.pickle"
        with open(src, "wb") as fh:
            pickle.dump(proxy, fh, protocol=pickle.HIGHEST_PROTOCOL)
        env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
        with subprocess.Popen([sys.executable, "-m", "celproxy.io.usd_job", str(src), str(path)],
                              stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              env=env) as child:
            try:
                yield
            except BaseException:
                child.kill()
                child.communicate()
                raise
            _trim_heap()  # while the child saves (its own peak), this process holds no freed heap
            _, err = child.communicate()
        if child.returncode != 0:
            lines = err.decode("utf-8", "replace").strip().splitlines()
            raise OSError(lines[-1] if lines else f"{path.name}: the USD writer exited with {child.returncode}")
