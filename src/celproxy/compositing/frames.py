"""One frame's inputs to the compositing, as arrays: the limbs' 2D segments, depths and radii from a proxy,
and render passes brought to the drawing's size (paper §3.5; METHOD.md step 5). Nothing here opens a file."""

from __future__ import annotations

import numpy as np

from ..config import DEFAULT_LIMB_RADII
from ..core.camera import Camera
from ..core.markers import LIMBS

__all__ = ["frame_limbs", "is_uniform_downscale", "upscale_passes"]


def frame_limbs(proxy, drawing, frame: int):
    """The limbs of one frame as arrays, for :func:`~celproxy.compositing.blend.composite`.

    Each limb of :data:`celproxy.core.markers.LIMBS` whose two markers have a 2D position and a depth:
    2D from the drawn markers where drawn, else the proxy's attachment points projected; depth the
    attachment points' camera-space z (``proxy.camera.depth(proxy.points)``); radii from the proxy's
    collision volume of that limb, else :data:`celproxy.config.DEFAULT_LIMB_RADII`.

    Returns
    -------
    names : tuple of str (L,) — the limbs kept.
    segments : (L, 2, 2) float, pixels. depths : (L, 2) float, metres. radii : (L, 2) float, metres.
    focal : float, pixels — the frame's focal length.
    """
    i = frame
    c = 0 if proxy.camera.n_frames == 1 else i
    cam = Camera(proxy.camera.K[c], proxy.camera.R[c], proxy.camera.t[c], proxy.camera.image_size)
    P = proxy.points[i:i + 1]
    z, x = cam.depth(P)[0], cam.project(P)[0]  # (M,) metres, (M, 2) pixels
    pcol = {m: k for k, m in enumerate(proxy.markers)}
    dcol = {m: k for k, m in enumerate(drawing.markers)}
    vols = {v.name: v for v in proxy.volumes}
    vols_by_ends = {(v.start, v.end): v for v in proxy.volumes}

    def where(m):
        if m not in pcol:
            return None, None
        k = pcol[m]
        xy = x[k]
        if m in dcol and np.isfinite(drawing.points[i, dcol[m]]).all():
            xy = drawing.points[i, dcol[m]]
        return xy, z[k]

    names, segs, deps, radii = [], [], [], []
    for limb in LIMBS:
        (a, za), (b, zb) = where(limb.start), where(limb.end)
        if a is None or b is None or not (np.isfinite([*a, *b, za, zb]).all() and za > 0 and zb > 0):
            continue
        vol = vols.get(limb.name) or vols_by_ends.get((limb.start, limb.end))
        r = np.asarray(vol.radius[i], float) if vol is not None else np.full(2, np.nan)
        if not np.isfinite(r).all():
            r = np.asarray(DEFAULT_LIMB_RADII.get(limb.name, (0.05, 0.05)), float)
        names.append(limb.name)
        segs.append([a, b])
        deps.append([za, zb])
        radii.append(r)
    K = cam.K[0]
    focal = 0.5 * (K[0, 0] + K[1, 1])
    return (tuple(names), np.asarray(segs, float).reshape(-1, 2, 2), np.asarray(deps, float).reshape(-1, 2),
            np.asarray(radii, float).reshape(-1, 2), float(focal))


def is_uniform_downscale(render: tuple[int, int], drawing: tuple[int, int]) -> bool:
    """Whether ``render`` (w, h) is ``drawing`` (w, h) scaled by one factor ≤ 1, as Blender rounds it
    (its resolution percentage truncates each side to whole pixels)."""
    (rw, rh), (w, h) = render, drawing
    if not (0 < rw <= w and 0 < rh <= h):
        return False
    s = rw / w
    return abs(rh - h * s) <= 1.0 + 1e-9 and abs(rw / w - rh / h) <= 1.0 / min(rw, rh)


def upscale_passes(beauty: np.ndarray, depth: np.ndarray, eta: np.ndarray | None, size: tuple[int, int]):
    """Render passes made at a fraction of the drawing's size, brought to ``size`` (w, h).

    beauty (h', w', 4) uint8 straight alpha: resized premultiplied (bilinear), so that colour does
    not bleed from transparent pixels; depth (h', w') float32: nearest (a depth is never averaged
    across an edge); eta (h', w') uint8 or None: bilinear.
    """
    from PIL import Image

    w, h = size

    def resize(a: np.ndarray, resample) -> np.ndarray:
        return np.asarray(Image.fromarray(np.ascontiguousarray(a, np.float32), "F").resize((w, h), resample))

    a = beauty[..., 3].astype(np.float32) / 255.0
    rgb = beauty[..., :3].astype(np.float32) / 255.0 * a[..., None]
    a2 = np.clip(resize(a, Image.BILINEAR), 0.0, 1.0)
    rgb2 = np.stack([resize(rgb[..., c], Image.BILINEAR) for c in range(3)], axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        straight = np.where(a2[..., None] > 0, rgb2 / a2[..., None], 0.0)
    beauty2 = np.concatenate([np.clip(np.round(straight * 255), 0, 255), np.round(a2 * 255)[..., None]], axis=-1)
    depth2 = resize(np.where(np.isfinite(depth), depth, np.float32(np.finfo(np.float32).max)), Image.NEAREST)
    depth2 = np.where(depth2 >= np.finfo(np.float32).max, np.inf, depth2).astype(np.float32)
    eta2 = None if eta is None else np.clip(np.round(resize(eta, Image.BILINEAR)), 0, 255).astype(np.uint8)
    return beauty2.astype(np.uint8), depth2, eta2

