"""The scene generator: drawn sequences made from a motion-capture clip and a camera.

It is the ground truth of most of celproxy's tests ("project, then recover", as kornia's
``generate_scene``): a clip is resampled at a drawing frame rate (optionally on twos), optionally
squashed and stretched limb by limb, seen by a pinhole camera (static, or tracking the character),
projected to 2D markers (optionally with noise), and drawn as line art — limbs as outlined tapered
shapes of plausible thickness and a head, on white, nearer limbs over farther ones.

Everything here takes and returns arrays (and PIL images); writing the files is ``io.synth_files``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from PIL import Image, ImageDraw
from scipy.ndimage import gaussian_filter1d

from .config import DEFAULT_LIMB_RADII
from .core.camera import Camera, intrinsics, view_rotation
from .core.drawing import DrawnSequence
from .core.markers import LIMBS, MARKER_PARENT, Limb
from .core.sampling import sample_frames
from .core.view import facing_yaw, world_azimuth
from .errors import InputError

__all__ = [
    "SynthOptions",
    "SynthScene",
    "LIMB_RADII",
    "HEAD_RADIUS",
    "resample_markers",
    "squash_and_stretch",
    "synth_camera",
    "make_scene",
    "render_line_art",
]

#: Drawn half-widths of each limb at its (start, end) marker, metres (the defaults of level 2).
LIMB_RADII: dict[str, tuple[float, float]] = DEFAULT_LIMB_RADII
#: Radius of the drawn head, metres; its centre lies this far beyond the head marker, from the neck.
HEAD_RADIUS: float = 0.11
HEAD_CENTRE_OFFSET: float = 0.05


@dataclass(frozen=True)
class SynthOptions:
    """How to draw a clip.

    azimuth, elevation : degrees. The view *relative to the character's facing at the first drawn
        frame*: azimuth 0 looks at its front, 90 at its left side, 180 at its back; positive elevation
        looks down on it.
    fps : drawing frame rate. on_twos : hold every drawing for two frames.
    start : seconds into the clip of the first drawn frame. duration : seconds drawn (None: to the end).
    image_size : (width, height) pixels. focal : pixels (None: 1.4 × width, a 50 mm lens on 35 mm).
    tracking : the camera follows the character's root (smoothed) instead of standing still.
    noise_px : standard deviation of Gaussian noise added to the 2D markers, pixels.
    squash : amplitude of squash and stretch, a fraction of limb length (0.2 = ±20 %).
    seed : random seed for noise and squash phases.
    line_width : outline width, pixels.
    """

    azimuth: float = 90.0
    elevation: float = 0.0
    fps: float = 24.0
    on_twos: bool = False
    start: float = 0.0
    duration: float | None = None
    image_size: tuple[int, int] = (640, 480)
    focal: float | None = None
    tracking: bool = False
    noise_px: float = 0.0
    squash: float = 0.0
    seed: int = 0
    line_width: float = 2.0
    margin: float = 0.12


@dataclass(frozen=True, eq=False)
class SynthScene:
    """A generated drawn sequence with its ground truth.

    drawing : the 2D markers (what a user would annotate), with noise if asked.
    camera : the per-frame (or static) camera that drew it.
    points3d : (F, M, 3) float, metres: ground-truth 3D markers (after squash and stretch).
    depth : (F, M) float, metres: their camera-space depth.
    clip_frames : (F,) float: the (fractional) clip frame each drawn frame shows.
    view : (azimuth, elevation) relative to the character, degrees; world_azimuth : degrees.
    radii : limb name → (r1, r2) metres, the drawn half-widths.
    """

    drawing: DrawnSequence
    camera: Camera
    points3d: np.ndarray
    depth: np.ndarray
    clip_frames: np.ndarray
    view: tuple[float, float]
    world_azimuth: float
    radii: dict[str, tuple[float, float]] = field(default_factory=dict)


def resample_markers(markers: np.ndarray, clip_fps: float, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Marker positions at arbitrary times by linear interpolation between clip frames.

    Parameters
    ----------
    markers : (N, M, 3) float
    clip_fps : float
    times : (F,) float, seconds from the clip's first frame

    Returns
    -------
    resampled : (F, M, 3) float
    frames : (F,) float, the fractional clip frame of each time
    """
    s = np.clip(np.asarray(times, float) * clip_fps, 0, markers.shape[0] - 1)
    return sample_frames(markers, s), s


def squash_and_stretch(points: np.ndarray, names: tuple[str, ...], amount: float, times: np.ndarray,
                       rng: np.random.Generator, period: float = 1.0) -> np.ndarray:
    """Scale each limb's length over time, ``1 + amount·sin(2π t / period + φ_limb)``, from the pelvis out.

    Parameters
    ----------
    points : (F, M, 3) float
    names : the columns' marker names
    amount : fraction of limb length (0.2 = ±20 %)
    times : (F,) float, seconds

    Returns
    -------
    (F, M, 3) float: each marker moved so its link to its parent is scaled, descendants following.
    """
    if amount == 0:
        return points.copy()
    idx = {n: i for i, n in enumerate(names)}
    out = points.copy()
    order = sorted(names, key=_depth_in_tree)
    for n in order:
        p = MARKER_PARENT[n]
        while p is not None and p not in idx:
            p = MARKER_PARENT[p]
        if p is None:
            continue
        phase = rng.uniform(0, 2 * np.pi)
        s = 1.0 + amount * np.sin(2 * np.pi * np.asarray(times) / period + phase)
        # original link vector, applied to the (already moved) parent
        link = points[:, idx[n]] - points[:, idx[p]]
        out[:, idx[n]] = out[:, idx[p]] + s[:, None] * link
        # descendants keep their original links to this marker: handled as they come in order
    return out


def _depth_in_tree(name: str) -> int:
    d, p = 0, MARKER_PARENT[name]
    while p is not None:
        d, p = d + 1, MARKER_PARENT[p]
    return d


def synth_camera(points: np.ndarray, world_azimuth: float, elevation: float, image_size: tuple[int, int],
                 focal: float, tracking: bool, margin: float, fps: float) -> Camera:
    """A camera that frames the markers: static (the whole path in view) or tracking the root.

    Parameters
    ----------
    points : (F, M, 3) float, metres (column 0 is treated as the root when tracking)
    """
    R = view_rotation(world_azimuth, elevation)
    back = -R[2]
    w, h = image_size
    usable_w, usable_h = w * (1 - 2 * margin), h * (1 - 2 * margin)
    F = points.shape[0]
    if tracking:
        root = points[:, 0]
        sigma = max(fps * 0.25, 1.0)
        centre = gaussian_filter1d(root, sigma, axis=0, mode="nearest") if F > 1 else root.copy()
        centre[:, 1] = points[..., 1].mean()
        rel = points - centre[:, None, :]
        xy = rel @ R[:2].T
        extent_x = np.ptp(xy[..., 0], axis=1).max()
        extent_y = np.ptp(xy[..., 1], axis=1).max()
        # centre each frame on the figure's vertical middle, on its root sideways
        targets = centre
    else:
        flat = points.reshape(-1, 3)
        xy = flat @ R[:2].T
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        extent_x, extent_y = hi - lo
        mid = 0.5 * (lo + hi)
        zc = (flat @ R[2]).mean()
        targets = (R.T @ np.array([mid[0], mid[1], zc]))[None]
    depth_pad = np.ptp(points.reshape(-1, 3) @ R[2]) / 2 if not tracking else 0.5
    dist = focal * max(extent_x / usable_w, extent_y / usable_h) + depth_pad
    dist = max(dist, 1.0)
    eyes = targets + dist * back
    Rs = np.broadcast_to(R, (eyes.shape[0], 3, 3))
    ts = -np.einsum("ab,fb->fa", R, eyes)
    K = intrinsics(focal, image_size)
    return Camera(np.broadcast_to(K, (eyes.shape[0], 3, 3)), Rs, ts, image_size)


def make_scene(markers: np.ndarray, names: tuple[str, ...], clip_fps: float, opts: SynthOptions) -> tuple[SynthScene, list[Image.Image]]:
    """Draw a clip's markers as a synthetic hand-drawn sequence.

    Parameters
    ----------
    markers : (N, M, 3) float, metres: the clip's canonical markers (world, Y up).
    names : (M,) marker names; must include pelvis (column order is kept).
    clip_fps : the clip's frame rate.

    Returns
    -------
    scene : SynthScene
    images : list of F line-art frames (PIL, mode "L")
    """
    if "pelvis" not in names:
        raise InputError("the clip's markers must include the pelvis", field="markers")
    clip_len = markers.shape[0] / clip_fps
    if not (0 <= opts.start < clip_len):
        raise InputError(f"start {opts.start:g} s lies outside the clip (0 to {clip_len:.2f} s)", field="start")
    dur = clip_len - opts.start if opts.duration is None else min(opts.duration, clip_len - opts.start)
    F = int(np.floor(dur * opts.fps + 1e-9))
    if F < 1:
        raise InputError(f"a duration of {dur:g} s gives no frame at {opts.fps:g} fps", field="duration")
    k = np.arange(F)
    held = (k // 2) * 2 if opts.on_twos else k
    times = opts.start + held / opts.fps
    order = [names.index("pelvis")] + [i for i in range(len(names)) if names[i] != "pelvis"]
    pts, frames = resample_markers(markers, clip_fps, times)
    rng = np.random.default_rng(opts.seed)
    pts = squash_and_stretch(pts, names, opts.squash, times, rng)
    focal = opts.focal if opts.focal is not None else 1.4 * opts.image_size[0]
    yaw = facing_yaw(pts[0], names)
    world_az = world_azimuth(opts.azimuth, yaw)
    cam = synth_camera(pts[:, order], world_az, opts.elevation, opts.image_size, focal, opts.tracking, opts.margin, opts.fps)
    cam_f = cam.frames(F)
    x = cam_f.project(pts)
    depth = cam_f.depth(pts)
    if not np.isfinite(x).all() or (depth <= 0).any():
        raise InputError("the camera ended up behind part of the figure; choose another view", field="view")
    clean = x.copy()
    if opts.noise_px > 0:
        x = x + rng.normal(0.0, opts.noise_px, size=x.shape)
    images = [render_line_art(clean[i], depth[i], names, cam_f.K[i, 0, 0], opts.image_size, opts.line_width) for i in range(F)]
    drawing = DrawnSequence(names, x, opts.image_size, opts.fps)
    scene = SynthScene(drawing, cam, pts, depth, frames, (opts.azimuth, opts.elevation), world_az,
                       {l.name: LIMB_RADII[l.name] for l in LIMBS if l.start in names and l.end in names})
    return scene, images


def _capsule(draw: ImageDraw.ImageDraw, a: np.ndarray, b: np.ndarray, ra: float, rb: float, fill: int) -> None:
    """A tapered capsule: discs at both ends joined by their outer tangents (here: the perpendicular quad)."""
    d = b - a
    n = np.linalg.norm(d)
    for c, r in ((a, ra), (b, rb)):
        draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=fill)
    if n < 1e-6:
        return
    u = d / n
    perp = np.array([-u[1], u[0]])
    quad = [a + perp * ra, b + perp * rb, b - perp * rb, a - perp * ra]
    draw.polygon([tuple(map(float, q)) for q in quad], fill=fill)


def render_line_art(points: np.ndarray, depth: np.ndarray, names: tuple[str, ...], focal: float,
                    image_size: tuple[int, int], line_width: float = 2.0, supersample: int = 3) -> Image.Image:
    """Draw one pose as line art: outlined tapered limbs and a head, far to near, on white.

    Parameters
    ----------
    points : (M, 2) float, pixels
    depth : (M,) float, metres (camera-space z)
    names : (M,) marker names
    focal : focal length, pixels (to turn the radii in metres into pixels)
    image_size : (width, height)

    Returns
    -------
    PIL.Image, mode "L": black lines on white.
    """
    w, h = image_size
    s = supersample
    img = Image.new("L", (w * s, h * s), 255)
    draw = ImageDraw.Draw(img)
    idx = {n: i for i, n in enumerate(names)}
    items: list[tuple[float, object]] = []
    for limb in LIMBS:
        if limb.start in idx and limb.end in idx:
            ia, ib = idx[limb.start], idx[limb.end]
            items.append((0.5 * (depth[ia] + depth[ib]), limb))
    if "head" in idx:
        items.append((depth[idx["head"]] - 1e-3, "head"))
    lw = line_width * s
    for _, item in sorted(items, key=lambda t: -t[0]):
        if item == "head":
            ih = idx["head"]
            c = points[ih] * s
            if "neck" in idx:
                d = points[ih] - points[idx["neck"]]
                n = np.linalg.norm(d)
                if n > 1e-6:
                    c = (points[ih] + d / n * focal * HEAD_CENTRE_OFFSET / depth[ih]) * s
            r = focal * HEAD_RADIUS / depth[ih] * s
            draw.ellipse([c[0] - r - lw, c[1] - r - lw, c[0] + r + lw, c[1] + r + lw], fill=0)
            draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=255)
            continue
        limb: Limb = item
        ia, ib = idx[limb.start], idx[limb.end]
        r1, r2 = LIMB_RADII[limb.name]
        pa, pb = points[ia] * s, points[ib] * s
        ra, rb = focal * r1 / depth[ia] * s, focal * r2 / depth[ib] * s
        _capsule(draw, pa, pb, ra + 0.5 * lw, rb + 0.5 * lw, 0)  # the outline centred on the limb's contour
        _capsule(draw, pa, pb, ra - 0.5 * lw, rb - 0.5 * lw, 255)
    return img.resize((w, h), Image.LANCZOS)
