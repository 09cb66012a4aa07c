"""celproxy's world and cameras in Blender's terms (numpy only; no ``bpy`` here).

celproxy's world is Y up (right-handed, metres); Blender's is Z up. A point ``(x, y, z)`` in
celproxy is ``(x, -z, y)`` in Blender (the same map glTF importers use).

Cameras: celproxy uses OpenCV's pinhole, ``x ~ K (R X + t)``, the camera's x right, y down, z
forward, pixel coordinates continuous with the image spanning ``[0, W] x [0, H]`` (pixel ``(i, j)``
covers ``[i, i+1) x [j, j+1)``; the default principal point ``(W/2, H/2)`` is the image centre).
A Blender camera looks down its local −Z with +Y up; its sensor spans the larger image side, and
``shift_x``/``shift_y`` move the principal point in units of that side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["TO_BLENDER", "to_blender", "from_blender", "BlenderCamera", "blender_camera", "limb_frames",
           "SENSOR_MM"]

#: celproxy world → Blender world (rows: Blender x, y, z).
TO_BLENDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
#: OpenCV camera axes → Blender camera axes (y and z flip).
_CV_TO_BL_CAM = np.diag([1.0, -1.0, -1.0])
#: The sensor size celproxy gives Blender cameras (the larger side, mm): any value works, as long as
#: the focal length in mm is computed from it; 36 mm is Blender's default.
SENSOR_MM = 36.0
#: Relative difference of fx and fy above which pixels are not square (Blender's camera has one focal length).
_SQUARE_PIXELS = 1e-3


def to_blender(X: np.ndarray) -> np.ndarray:
    """(..., 3) celproxy world points → Blender world points."""
    return np.asarray(X, float) @ TO_BLENDER.T


def from_blender(X: np.ndarray) -> np.ndarray:
    """(..., 3) Blender world points → celproxy world points."""
    return np.asarray(X, float) @ TO_BLENDER


@dataclass(frozen=True, eq=False)
class BlenderCamera:
    """A per-frame camera as Blender sets it (F frames).

    location : (F, 3) Blender world, metres. matrix : (F, 3, 3) camera-to-world rotation (columns:
    the camera's local x, y, z axes in Blender's world). lens : (F,) focal length in mm for a sensor
    of ``sensor_mm`` across the larger image side (``sensor_fit``: 'HORIZONTAL' or 'VERTICAL').
    shift_x, shift_y : (F,) principal-point shift in units of the larger side.
    """

    location: np.ndarray
    matrix: np.ndarray
    lens: np.ndarray
    shift_x: np.ndarray
    shift_y: np.ndarray
    sensor_fit: str
    sensor_mm: float
    image_size: tuple[int, int]


def blender_camera(K: np.ndarray, R: np.ndarray, t: np.ndarray, image_size: tuple[int, int]) -> BlenderCamera:
    """Blender's camera for OpenCV cameras ``K`` (F, 3, 3), ``R`` (F, 3, 3), ``t`` (F, 3).

    Raises InputError for non-square pixels or a skewed K (Blender's camera cannot hold them).
    """
    K, R, t = np.asarray(K, float), np.asarray(R, float), np.asarray(t, float)
    W, H = image_size
    fx, fy = K[:, 0, 0], K[:, 1, 1]
    bad = np.flatnonzero(np.abs(fx - fy) > _SQUARE_PIXELS * fx)
    if bad.size:
        raise InputError(f"the camera's pixels are not square (fx {fx[bad[0]]:g}, fy {fy[bad[0]]:g}); "
                         "Blender's camera has a single focal length", frame=int(bad[0]), field="K")
    if np.any(np.abs(K[:, 0, 1]) > 1e-9):
        raise InputError("the camera has skew (K[0][1] != 0), which Blender's camera cannot hold", field="K")
    side = float(max(W, H))
    f = 0.5 * (fx + fy)
    centre = -np.einsum("fji,fj->fi", R, t)  # −Rᵀ t
    return BlenderCamera(
        location=to_blender(centre),
        matrix=TO_BLENDER @ np.transpose(R, (0, 2, 1)) @ _CV_TO_BL_CAM,
        lens=f * SENSOR_MM / side,
        shift_x=(W / 2.0 - K[:, 0, 2]) / side,
        shift_y=(K[:, 1, 2] - H / 2.0) / side,
        sensor_fit="HORIZONTAL" if W >= H else "VERTICAL",
        sensor_mm=SENSOR_MM,
        image_size=(int(W), int(H)),
    )


def limb_frames(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per frame, the placement of a unit cylinder along the segment ``a`` → ``b``.

    a, b : (F, 3) Blender world points (the limb's two markers). Returns ``location`` (F, 3) = a,
    ``matrix`` (F, 3, 3) rotations whose local +Z points from a to b (local X chosen stably: the
    axis least aligned with the limb, kept continuous over frames), and ``length`` (F,) metres.
    NaN rows (a marker not solved) give NaN outputs.
    """
    d = np.asarray(b, float) - np.asarray(a, float)
    length = np.linalg.norm(d, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = d / length[:, None]
    ref = np.zeros_like(z)
    ref[:, 0] = 1.0
    # a reference axis far from the limb: Blender's world X, or Y where the limb lies along X
    along_x = np.abs(np.nan_to_num(z[:, 0])) > 0.9
    ref[along_x] = [0.0, 1.0, 0.0]
    x = ref - np.sum(ref * z, axis=-1, keepdims=True) * z
    with np.errstate(invalid="ignore", divide="ignore"):
        x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.asarray(a, float).copy(), np.stack([x, y, z], axis=-1), length
