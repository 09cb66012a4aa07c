"""Pinhole cameras (OpenCV axes) and the orthographic view of the paper.

Conventions: x right, y down, z forward; a world point X (Y up, metres) projects as
``x ~ K (R X + t)`` with R, t world→camera. Pixels have their origin at the image's top-left.
"Depth" is camera-space z (metres).

Views: the orthographic first guess (paper §3.1.3) is given by azimuth and elevation (degrees, roll
zero). Azimuth turns the camera about the world's +Y axis: at azimuth 0 the camera looks along −Z
(it sits on the +Z side); at azimuth 90 it sits on the +X side, looking along −X. Elevation lifts it:
positive elevation looks down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Camera",
    "view_rotation",
    "look_at",
    "orthographic_project",
    "intrinsics",
]


def intrinsics(focal: float, image_size: tuple[int, int], principal: tuple[float, float] | None = None) -> np.ndarray:
    """K = [[f, 0, cx], [0, f, cy], [0, 0, 1]]; principal point at the image centre by default."""
    w, h = image_size
    cx, cy = principal if principal is not None else (w / 2.0, h / 2.0)
    return np.array([[focal, 0.0, cx], [0.0, focal, cy], [0.0, 0.0, 1.0]])


def view_rotation(azimuth: float, elevation: float) -> np.ndarray:
    """World→camera rotation (3, 3) of a camera at ``azimuth``, ``elevation`` (degrees), roll 0.

    Rows are the camera's x (right), y (down) and z (forward) axes in world coordinates. The first
    two rows are the paper's orthographic projection R₂ₓ₃.
    """
    az, el = np.deg2rad(azimuth), np.deg2rad(elevation)
    back = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])  # camera position dir
    forward = -back
    right = np.array([np.cos(az), 0.0, -np.sin(az)])
    down = np.cross(forward, right)
    return np.stack([right, down, forward])


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = np.array([0.0, 1.0, 0.0])) -> tuple[np.ndarray, np.ndarray]:
    """R, t (world→camera) of a camera at ``eye`` looking at ``target``, roll 0 about ``up``."""
    eye = np.asarray(eye, float)
    forward = np.asarray(target, float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    n = np.linalg.norm(right)
    if n < 1e-9:
        raise ValueError("look_at: the view direction is parallel to the up axis")
    right /= n
    down = np.cross(forward, right)
    R = np.stack([right, down, forward])
    return R, -R @ eye


def orthographic_project(X: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Orthographic projection x = R₂ₓ₃ X.

    Parameters
    ----------
    X : (..., 3) float, metres
    R : (3, 3) or (2, 3) float
        A view rotation; its first two rows are used.

    Returns
    -------
    x : (..., 2) float, metres in the image plane (x right, y down).
    """
    return np.asarray(X) @ np.asarray(R)[:2].T


@dataclass(frozen=True, eq=False)
class Camera:
    """Per-frame pinhole cameras.

    Attributes
    ----------
    K : (F, 3, 3) float
        Intrinsics (pixels).
    R : (F, 3, 3) float
        World→camera rotations.
    t : (F, 3) float, metres
        World→camera translations.
    image_size : (int, int)
        (width, height) in pixels.

    A static camera has F = 1 and applies to every frame.
    """

    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    image_size: tuple[int, int]

    def __post_init__(self) -> None:
        K = np.array(self.K, dtype=float)
        R = np.array(self.R, dtype=float)
        t = np.array(self.t, dtype=float)
        if K.ndim == 2:
            K, R, t = K[None], R[None], t[None]
        F = K.shape[0]
        if K.shape != (F, 3, 3) or R.shape != (F, 3, 3) or t.shape != (F, 3):
            raise ValueError(f"Camera: expected K (F,3,3), R (F,3,3), t (F,3); got {K.shape}, {R.shape}, {t.shape}")
        if F == 0:
            raise ValueError("Camera: no frames")
        for a in (K, R, t):
            if not np.isfinite(a).all():
                raise ValueError("Camera: K, R and t must be finite")
            a.setflags(write=False)
        w, h = (int(v) for v in self.image_size)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "image_size", (w, h))

    @property
    def n_frames(self) -> int:
        return self.K.shape[0]

    @property
    def is_static(self) -> bool:
        return self.n_frames == 1

    def _per_frame(self, a: np.ndarray, F: int) -> np.ndarray:
        if a.shape[0] == F:
            return a
        if a.shape[0] == 1:
            return np.broadcast_to(a, (F,) + a.shape[1:])
        raise ValueError(f"Camera has {a.shape[0]} frames; cannot apply it to {F}")

    def frames(self, F: int) -> Camera:
        """This camera with exactly F frames (a static one repeated)."""
        return Camera(self._per_frame(self.K, F), self._per_frame(self.R, F), self._per_frame(self.t, F), self.image_size)

    def projection_matrices(self, F: int | None = None) -> np.ndarray:
        """(F, 3, 4) float: M_i = K_i [R_i | t_i]."""
        F = self.n_frames if F is None else F
        K, R, t = (self._per_frame(a, F) for a in (self.K, self.R, self.t))
        return K @ np.concatenate([R, t[..., None]], axis=-1)

    def to_camera(self, X: np.ndarray) -> np.ndarray:
        """World points (F, N, 3) → camera-space points (F, N, 3), metres."""
        X = np.asarray(X, float)
        F = X.shape[0]
        R, t = self._per_frame(self.R, F), self._per_frame(self.t, F)
        return np.einsum("fab,fnb->fna", R, X) + t[:, None, :]

    def depth(self, X: np.ndarray) -> np.ndarray:
        """(F, N) float, metres: camera-space z of world points X (F, N, 3)."""
        return self.to_camera(X)[..., 2]

    def project(self, X: np.ndarray) -> np.ndarray:
        """World points (F, N, 3) → pixels (F, N, 2). Points behind the camera give NaN."""
        Xc = self.to_camera(X)
        F = Xc.shape[0]
        K = self._per_frame(self.K, F)
        h = np.einsum("fab,fnb->fna", K, Xc)
        z = h[..., 2:3]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(z > 0, h[..., :2] / z, np.nan)
        return x

    def back_project(self, x: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixels (F, N, 2) at camera-space depths (F, N) → world points (F, N, 3)."""
        x = np.asarray(x, float)
        depth = np.asarray(depth, float)
        F = x.shape[0]
        K, R, t = (self._per_frame(a, F) for a in (self.K, self.R, self.t))
        hom = np.concatenate([x, np.ones(x.shape[:-1] + (1,))], axis=-1)
        K_inv = np.linalg.inv(K) if K.shape[0] == 1 or np.ptp(K, axis=0).any() else np.linalg.inv(K[:1])
        rays = np.einsum("fab,fnb->fna", np.broadcast_to(K_inv, K.shape), hom)  # z component 1
        Xc = rays * depth[..., None]
        return np.einsum("fba,fnb->fna", R, Xc - t[:, None, :])

    def centers(self) -> np.ndarray:
        """(F, 3) float, metres: camera centres in the world, C = −Rᵀ t."""
        return -np.einsum("fba,fb->fa", self.R, self.t)
