"""What a solve gives, drawn over the drawing: one picture per frame (arrays in, an RGB array out).

Left, the drawn frame with the proxies reprojected by the frame's camera: the collision volumes'
outlines (purple), the level-3 skeleton's limbs coloured by side (the side nearer the camera orange, the
far side blue, the centre green), its joints coloured by their distance to the drawn markers (green
under 3 px, yellow under 10 px, red beyond), the level-1 points (red +) and the drawn markers (black).
Right, the proxies in 3D from a second viewpoint (the camera turned 90° about the character, up kept):
limb axes drawn as thick as their volumes, the skeleton, and the camera's viewing direction. Rendered
with matplotlib (Agg), so it needs no display.
"""

from __future__ import annotations

import io
import math

import numpy as np

from .core.images import as_float_image, over_white
from .core.markers import LIMBS

__all__ = ["ERROR_BANDS_PX", "capsule_outline", "preview_frame"]

#: Joint colours by distance to the drawn marker: green below the first, yellow below the second, red.
ERROR_BANDS_PX = (3.0, 10.0)


def capsule_outline(a: np.ndarray, b: np.ndarray, ra: float, rb: float, n: int = 10) -> np.ndarray:
    """2D outline (K, 2) of a tapered capsule between image points a and b with radii ra, rb (pixels)."""
    d = b - a
    L = float(np.hypot(*d))
    if not (np.isfinite(L) and L > 1e-6):
        t = np.linspace(0, 2 * np.pi, 2 * n)
        return a + ra * np.stack([np.cos(t), np.sin(t)], -1)
    ang = math.atan2(d[1], d[0])
    t1 = np.linspace(ang + np.pi / 2, ang + 3 * np.pi / 2, n)
    t2 = np.linspace(ang - np.pi / 2, ang + np.pi / 2, n)
    arc_a = a + ra * np.stack([np.cos(t1), np.sin(t1)], -1)
    arc_b = b + rb * np.stack([np.cos(t2), np.sin(t2)], -1)
    return np.concatenate([arc_a, arc_b, arc_a[:1]])


def _error_colour(e: float) -> str:
    if not np.isfinite(e):
        return "#999999"
    return "#2ca02c" if e < ERROR_BANDS_PX[0] else "#e6b800" if e < ERROR_BANDS_PX[1] else "#d62728"


def preview_frame(image, names, drawn, points, camera, volumes=(), skeleton=None, title: str = "",
                  dpi: int = 100) -> np.ndarray:
    """One frame's preview as an (H, W, 3) uint8 picture.

    Parameters
    ----------
    image : (h, w[, 3|4]) array or None — the drawn frame.
    names : (M,) marker names; drawn : (M, 2) px, NaN where not drawn; points : (M, 3) world metres,
        the attachment points (level 1).
    camera : a one-frame :class:`~celproxy.core.camera.Camera`.
    volumes : the proxy's volumes (``name``, ``start``, ``end``, ``radius`` (2,) metres this frame).
    skeleton : (M, 3) world metres, the level-3 markers in ``names`` columns, or None.
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    idx = {m: k for k, m in enumerate(names)}
    x1 = camera.project(points[None])[0]
    z1 = camera.depth(points[None])[0]
    f = float(camera.K[0, 0, 0])
    fig = plt.figure(figsize=(9.0, 4.5), dpi=dpi)
    ax = fig.add_subplot(1, 2, 1)
    ax.axis("off")
    w, h = camera.image_size
    if image is not None:
        # as the numeric code reads it (any bit depth, alpha over white), shown at its true values
        shown = over_white(as_float_image(image))
        shown = shown[..., 0] if shown.shape[2] == 1 else shown
        ax.imshow(shown, cmap="gray" if shown.ndim == 2 else None, vmin=0.0, vmax=1.0,
                  extent=(-0.5, w - 0.5, h - 0.5, -0.5))
    for name, start, end, radius in volumes:
        if start in idx and end in idx:
            a, b = idx[start], idx[end]
            ra, rb = f * radius[0] / z1[a], f * radius[1] / z1[b]
            if np.isfinite([ra, rb, *x1[a], *x1[b]]).all():
                o = capsule_outline(x1[a], x1[b], ra, rb)
                ax.plot(o[:, 0], o[:, 1], color="#9467bd", lw=0.8, alpha=0.9)
    if skeleton is not None:
        xs = camera.project(skeleton[None])[0]
        zs = camera.depth(skeleton[None])[0]
        for limb in LIMBS:
            if limb.start in idx and limb.end in idx:
                a, b = idx[limb.start], idx[limb.end]
                side = limb.name[:2]
                other = {"l_": "r_", "r_": "l_"}.get(side)
                colour = "#2ca02c"
                if other and other + limb.name[2:] in {lb.name for lb in LIMBS}:
                    mate = next(lb for lb in LIMBS if lb.name == other + limb.name[2:])
                    if mate.end in idx:
                        colour = "#ff7f0e" if zs[b] < zs[idx[mate.end]] else "#1f77b4"
                ax.plot(xs[[a, b], 0], xs[[a, b], 1], color=colour, lw=2.0, alpha=0.9)
        err = np.linalg.norm(xs - drawn, axis=-1)
        for k in range(len(names)):
            if np.isfinite(xs[k]).all():
                ax.plot(*xs[k], "o", ms=4, color=_error_colour(err[k]), mec="black", mew=0.3)
    ax.plot(drawn[:, 0], drawn[:, 1], ".", ms=4, color="black")
    ax.plot(x1[:, 0], x1[:, 1], "+", ms=6, color="red", mew=1.0)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_title(title, fontsize=8)

    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    P = points
    for name, start, end, radius in volumes:
        if start in idx and end in idx:
            a, b = idx[start], idx[end]
            ax3.plot(P[[a, b], 0], P[[a, b], 2], P[[a, b], 1], color="#9467bd", alpha=0.5,
                     lw=max(1.0, 60 * float(np.nanmean(radius))))
    if skeleton is not None:
        for limb in LIMBS:
            if limb.start in idx and limb.end in idx:
                a, b = idx[limb.start], idx[limb.end]
                ax3.plot(skeleton[[a, b], 0], skeleton[[a, b], 2], skeleton[[a, b], 1], color="#ff7f0e", lw=1.2)
    ax3.scatter(P[:, 0], P[:, 2], P[:, 1], s=6, color="red")
    c = camera.centers()[0]
    look = camera.R[0, 2]  # the camera's forward axis in the world
    ctr = np.nanmean(P, axis=0)
    ax3.quiver(ctr[0] - look[0], ctr[2] - look[2], ctr[1] - look[1], 0.6 * look[0], 0.6 * look[2], 0.6 * look[1],
               color="black", lw=1.0)
    span = float(np.nanmax(np.ptp(P, axis=0))) * 0.6 + 0.2
    ax3.set_xlim(ctr[0] - span, ctr[0] + span)
    ax3.set_ylim(ctr[2] - span, ctr[2] + span)
    ax3.set_zlim(ctr[1] - span, ctr[1] + span)
    az = math.degrees(math.atan2(c[0] - ctr[0], c[2] - ctr[2]))
    ax3.view_init(elev=10, azim=-az)  # the camera turned 90° about the character (matplotlib's azimuth)
    ax3.set_xlabel("x", fontsize=7)
    ax3.set_ylabel("z", fontsize=7)
    ax3.set_zlabel("y (up)", fontsize=7)
    ax3.tick_params(labelsize=6)
    ax3.set_title("proxies from the side (arrow: the camera's view)", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    from PIL import Image

    buf.seek(0)
    with Image.open(buf) as im:
        return np.asarray(im.convert("RGB"))
