"""Level 2: collision volumes (paper §3.4.2; METHOD.md step 4b).

For a limb between markers A and B, the axis runs from X_A to X_B (level 1). Its radii come from the
limb's drawn thickness: the quadrilateral p1 p2 p3 p4 around the drawn limb (p1, p4 at A; p2, p3 at B)
— from the drawing file when given, else from the scan of the image (:mod:`celproxy.proxies.scan`) —
is back-projected so that each corner lands on its image point at the depth of the nearer marker
(P1, P4 at A's depth; P2, P3 at B's): the closed-form solution of the input-match and depth rows.
Then r₁ = ‖P1 − P4‖ / 2 and r₂ = ‖P2 − P3‖ / 2, per frame. Frames with no quadrilateral take the
limb's radii interpolated over time from the frames that have one; a limb with none anywhere takes
the default radii (:data:`celproxy.config.DEFAULT_LIMB_RADII`). Each joint gets a sphere with the
largest radius of the limb ends that meet there.
"""

from __future__ import annotations

import numpy as np

from ..config import DEFAULT_LIMB_RADII
from ..core.camera import Camera
from ..core.markers import LIMBS, Limb
from .model import Sphere, Volume

__all__ = ["back_project_quads", "solve_volumes"]


def back_project_quads(quads: np.ndarray, depth_a: np.ndarray, depth_b: np.ndarray, camera: Camera) -> np.ndarray:
    """World corners of limb quadrilaterals, each at the depth of its nearer marker.

    Parameters
    ----------
    quads : (F, 4, 2) float, pixels: p1 p2 p3 p4 (NaN where none)
    depth_a, depth_b : (F,) float, metres: camera-space depth of the limb's markers A and B
    camera : Camera with F frames (or one)

    Returns
    -------
    (F, 4, 3) float, world metres.
    """
    depth = np.stack([depth_a, depth_b, depth_b, depth_a], axis=1)
    return camera.frames(quads.shape[0]).back_project(quads, depth)


def solve_volumes(
    points: np.ndarray,
    names: tuple[str, ...],
    camera: Camera,
    quads: dict[str, np.ndarray],
    *,
    limbs: tuple[Limb, ...] = LIMBS,
    defaults: dict[str, tuple[float, float]] = DEFAULT_LIMB_RADII,
    scale: float = 1.0,
) -> tuple[tuple[Volume, ...], tuple[Sphere, ...]]:
    """Tapered cylinders along the limbs and spheres at the joints.

    Parameters
    ----------
    points : (F, M, 3) float, world metres: the attachment points (level 1)
    names : (M,) their marker names
    camera : Camera with F frames (or one)
    quads : limb name → ((F, 4, 2) float pixels, NaN where none; (F,) str sources: "box", "scan", or
        "borrowed": one end measured, the other borrowed from it, used only where no frame of the limb
        is "box" or "scan")
    defaults : limb → default (r1, r2) metres, for limbs with no quadrilateral in any frame
    scale : factor applied to the default radii (e.g. the prior figure's size over an adult's)

    Returns
    -------
    volumes, spheres
    """
    F = points.shape[0]
    idx = {n: i for i, n in enumerate(names)}
    cam = camera.frames(F)
    volumes: list[Volume] = []
    for limb in limbs:
        if limb.start not in idx or limb.end not in idx:
            continue
        a, b = points[:, idx[limb.start]], points[:, idx[limb.end]]
        radius = np.full((F, 2), np.nan)
        source = ["default"] * F
        if limb.name in quads:
            q, src = quads[limb.name]
            ok = ~np.isnan(q).any(axis=(1, 2))
            whole = ok & np.isin(np.asarray(src), ("box", "scan"))
            if whole.any():  # one end borrowed from the other only where no frame measures both
                ok = whole
            if ok.any():
                za = cam.depth(a[:, None])[:, 0]
                zb = cam.depth(b[:, None])[:, 0]
                P = back_project_quads(np.where(ok[:, None, None], q, 0.0), za, zb, cam)
                r = np.stack([np.linalg.norm(P[:, 0] - P[:, 3], axis=-1), np.linalg.norm(P[:, 1] - P[:, 2], axis=-1)], -1) / 2
                radius[ok] = r[ok]
                for i in np.flatnonzero(ok):
                    source[i] = src[i]
                missing = np.flatnonzero(~ok)
                if missing.size:
                    good = np.flatnonzero(ok)
                    for c in range(2):
                        radius[missing, c] = np.interp(missing, good, radius[good, c])
                    for i in missing:
                        source[i] = "interpolated"
        if np.isnan(radius).any():
            radius[:] = np.asarray(defaults.get(limb.name, (0.04, 0.04))) * scale
        volumes.append(Volume(limb.name, limb.start, limb.end, radius, tuple(source)))
    spheres: list[Sphere] = []
    joint_radii: dict[str, list[np.ndarray]] = {}
    for v in volumes:
        joint_radii.setdefault(v.start, []).append(v.radius[:, 0])
        joint_radii.setdefault(v.end, []).append(v.radius[:, 1])
    for m in names:
        if m in joint_radii:
            spheres.append(Sphere(m, np.max(np.stack(joint_radii[m]), axis=0)))
    return tuple(volumes), tuple(spheres)
