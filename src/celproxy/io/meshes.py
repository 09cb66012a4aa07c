"""Meshes and per-frame tracks shared by the exporters (glTF, USD): arrays only, no files.

Conventions: world right-handed, Y up, metres; quaternions (x, y, z, w), scalar last, as glTF and
scipy write them; rotation matrices act on column vectors. Triangles and polygons wind
counter-clockwise seen from outside (outward normals by the right-hand rule), as both glTF and USD
(``orientation = "rightHanded"``) expect.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "CylinderMesh",
    "unit_cylinder",
    "unit_sphere",
    "hold",
    "axis_rotations",
    "axis_frames",
    "camera_to_world",
    "continuous_quaternions",
    "proxy_tracks",
    "ProxyTracks",
    "VolumeTrack",
    "SphereTrack",
    "EPS_RADIUS",
]

#: Radius used in place of r₁ = 0 (metres), so that the glTF scale and the taper ratio stay finite.
EPS_RADIUS = 1e-6
#: Axis length (metres) below which a volume's axis has no direction: its previous rotation is kept.
EPS_LENGTH = 1e-9
#: OpenCV camera axes (x right, y down, z forward) → glTF/USD camera axes (x right, y up, looks down −z).
CV_TO_GL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True, eq=False)
class CylinderMesh:
    """The unit cylinder of :func:`unit_cylinder`.

    positions, normals : (V, 3) float; triangles : (T, 3) int.
    top_delta : (V, 3) float — the morph target: the top ring's unit radial directions, zero elsewhere.
    """

    positions: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    top_delta: np.ndarray


def _ring(segments: int) -> np.ndarray:
    """(S, 3) unit radial directions (sin θ, 0, cos θ), θ = 2πk/S: counter-clockwise about +Y."""
    theta = 2.0 * np.pi * np.arange(segments) / segments
    return np.stack([np.sin(theta), np.zeros(segments), np.cos(theta)], axis=-1)


def unit_cylinder(segments: int = 16) -> CylinderMesh:
    """A capped cylinder along +Y from y = 0 to y = 1, radius 1 at both ends, with hard cap edges.

    Vertices (V = 4S + 2): the side's bottom and top rings (radial normals), the caps' bottom and top
    rings (normals −Y, +Y) and the two cap centres. Scaling x, z by r₁ and y by the axis length and
    adding w × ``top_delta`` (w = r₂/r₁ − 1) gives the tapered cylinder of radii r₁ (y = 0), r₂ (y = 1).
    """
    if segments < 3:
        raise ValueError("unit_cylinder: at least 3 segments")
    S = segments
    ring = _ring(S)
    up = np.array([0.0, 1.0, 0.0])
    side_b, side_t = ring.copy(), ring + up
    cap_b, cap_t = ring.copy(), ring + up
    positions = np.concatenate([side_b, side_t, cap_b, cap_t, [np.zeros(3), up]])
    normals = np.concatenate([ring, ring, np.tile(-up, (S, 1)), np.tile(up, (S, 1)), [-up, up]])
    k = np.arange(S)
    k1 = (k + 1) % S
    sb, st, cb, ct, c_b, c_t = 0, S, 2 * S, 3 * S, 4 * S, 4 * S + 1
    tris = [
        np.stack([sb + k, sb + k1, st + k1], axis=-1),
        np.stack([sb + k, st + k1, st + k], axis=-1),
        np.stack([np.full(S, c_t), ct + k, ct + k1], axis=-1),
        np.stack([np.full(S, c_b), cb + k1, cb + k], axis=-1),
    ]
    top_delta = np.zeros_like(positions)
    top_delta[st : st + S] = ring
    top_delta[ct : ct + S] = ring
    return CylinderMesh(positions, normals, np.concatenate(tris).astype(np.int64), top_delta)


def unit_sphere(rings: int = 12, segments: int = 24) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A UV sphere of radius 1 at the origin: (positions (V, 3), normals (V, 3), triangles (T, 3)).

    One vertex per pole (no degenerate triangles); ``rings`` latitude bands, ``segments`` longitudes.
    """
    if rings < 2 or segments < 3:
        raise ValueError("unit_sphere: at least 2 rings and 3 segments")
    phi = np.pi * np.arange(1, rings) / rings  # polar angle from +Y, interior rings only
    ring = _ring(segments)
    body = (np.sin(phi)[:, None, None] * ring[None] + np.cos(phi)[:, None, None] * np.array([0.0, 1.0, 0.0])).reshape(-1, 3)
    positions = np.concatenate([[[0.0, 1.0, 0.0]], body, [[0.0, -1.0, 0.0]]])
    S = segments
    k = np.arange(S)
    k1 = (k + 1) % S
    top, bottom = 0, positions.shape[0] - 1
    tris = [np.stack([np.full(S, top), 1 + k, 1 + k1], axis=-1)]  # around the north pole
    for i in range(rings - 2):
        a, b = 1 + i * S, 1 + (i + 1) * S  # ring a above ring b
        tris.append(np.stack([a + k, b + k1, a + k1], axis=-1))
        tris.append(np.stack([a + k, b + k, b + k1], axis=-1))
    last = 1 + (rings - 2) * S
    tris.append(np.stack([np.full(S, bottom), last + k1, last + k], axis=-1))
    return positions, positions.copy(), np.concatenate(tris).astype(np.int64)


def hold(values: np.ndarray) -> tuple[np.ndarray, bool]:
    """Fill non-finite frames with the nearest finite frame (ties: the earlier one).

    values : (F, ...) float; a frame counts as known when all its entries are finite.
    Returns (filled (F, ...), any_known); when no frame is known the input is returned unchanged.
    """
    values = np.asarray(values, float)
    F = values.shape[0]
    ok = np.isfinite(values.reshape(F, -1)).all(axis=1)
    if not ok.any():
        return values.copy(), False
    known = np.flatnonzero(ok)
    pos = np.searchsorted(known, np.arange(F))
    left = known[np.clip(pos - 1, 0, known.size - 1)]
    right = known[np.clip(pos, 0, known.size - 1)]
    frames = np.arange(F)
    nearest = np.where(np.abs(frames - left) <= np.abs(right - frames), left, right)
    nearest = np.where(ok, frames, nearest)
    return values[nearest], True


def _shortest_arcs(d: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (x, y, z, w) turning +Y onto the unit vectors d (N, 3)."""
    c = d[:, 1]  # cos of the angle between +Y and d
    q = np.stack([d[:, 2], np.zeros_like(c), -d[:, 0], 1.0 + c], axis=-1)  # (+Y × d, 1 + cos)
    q[c < -1.0 + 1e-12] = [1.0, 0.0, 0.0, 0.0]  # d = −Y: half turn about X
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def axis_rotations(axis: np.ndarray) -> np.ndarray:
    """(F, 4) unit quaternions (x, y, z, w) turning +Y onto each frame's ``axis`` (F, 3) (shortest arc).

    A frame whose axis is shorter than 1 nm (or not finite) keeps the previous frame's rotation (the
    first such frames take the next good one's; identity when no frame has a direction). Successive
    quaternions are kept in one hemisphere so that interpolating them takes the short way.
    """
    axis = np.asarray(axis, float)
    F = axis.shape[0]
    length = np.linalg.norm(axis, axis=-1)
    good = np.isfinite(length) & (length > EPS_LENGTH)
    if not good.any():
        return np.tile([0.0, 0.0, 0.0, 1.0], (F, 1))
    q = _shortest_arcs(axis[good] / length[good, None])
    # frame f takes the last good frame at or before it (the first good one before any)
    last = np.maximum.accumulate(np.where(good, np.arange(F), -1))
    rank = np.cumsum(good) - 1  # index into q of the last good frame at or before f
    q = q[np.where(last >= 0, rank, 0)]
    return continuous_quaternions(q)


def axis_frames(a: np.ndarray, b: np.ndarray, r1: np.ndarray, r2: np.ndarray) -> dict[str, np.ndarray]:
    """The transform of the unit cylinder onto a volume, per frame.

    a, b : (F, 3) metres, the axis ends; r1, r2 : (F,) metres, finite.
    Returns translation (F, 3) = a, rotation (F, 4) quaternions (+Y → b − a), scale (F, 3) =
    (r₁', |b − a|, r₁') with r₁' = max(r₁, EPS_RADIUS), and weight (F,) = r₂ / r₁' − 1.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    r1e = np.maximum(np.asarray(r1, float), EPS_RADIUS)
    length = np.linalg.norm(b - a, axis=-1)
    scale = np.stack([r1e, length, r1e], axis=-1)
    return {
        "translation": a,
        "rotation": axis_rotations(b - a),
        "scale": scale,
        "weight": np.asarray(r2, float) / r1e - 1.0,
    }


def camera_to_world(R: np.ndarray) -> np.ndarray:
    """(F, 3, 3): the world rotation of a glTF/USD camera (looks down −Z, +Y up) from OpenCV R (world→camera).

    Rᵀ · diag(1, −1, −1): camera→world, with the y and z axes flipped.
    """
    return np.swapaxes(np.asarray(R, float), -1, -2) @ CV_TO_GL


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """(F, 4) unit quaternions with each one's sign chosen so that q_i · q_{i−1} ≥ 0.

    The sign of frame i is the product of the signs of q_k · q_{k−1} for k ≤ i (a running product,
    no loop over the frames).
    """
    q = np.array(q, float)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    if q.shape[0] < 2:
        return q
    step = np.where(np.einsum("fi,fi->f", q[1:], q[:-1]) < 0.0, -1.0, 1.0)
    sign = np.concatenate([[1.0], np.cumprod(step)])
    return q * sign[:, None]


@dataclass(frozen=True, eq=False)
class VolumeTrack:
    """A volume ready to export: a, b (F, 3) metres (the held axis ends), radius (F, 2) metres (held)."""

    name: str
    start: str
    end: str
    a: np.ndarray
    b: np.ndarray
    radius: np.ndarray


@dataclass(frozen=True, eq=False)
class SphereTrack:
    """A sphere ready to export: center (F, 3) metres (the held marker), radius (F,) metres (held)."""

    marker: str
    center: np.ndarray
    radius: np.ndarray


@dataclass(frozen=True, eq=False)
class ProxyTracks:
    """What the exporters write, with every gap held and nothing NaN.

    times : (F,) seconds, frame i at i / fps. markers : name → (F, 3) metres, for the markers solved
    in at least one frame (in ``proxy.markers`` order). skipped : the markers, volumes and spheres left
    out because they were never solved (their names). camera : ``proxy.camera`` with F frames.
    """

    fps: float
    times: np.ndarray
    markers: dict[str, np.ndarray]
    volumes: tuple[VolumeTrack, ...]
    spheres: tuple[SphereTrack, ...]
    camera: object
    skipped: tuple[str, ...]


def _radii(values: np.ndarray, what: str, F: int) -> tuple[np.ndarray, bool]:
    r = np.asarray(values, float)
    if r.shape[0] != F:
        raise ValueError(f"{what}: radius has {r.shape[0]} frames, the proxy {F}")
    if (r[np.isfinite(r)] < 0).any():
        raise ValueError(f"{what}: negative radius")
    return hold(r)


def proxy_tracks(proxy) -> ProxyTracks:
    """Hold every track of ``proxy`` (a :class:`celproxy.proxies.model.Proxy`) over its gaps.

    A marker's NaN frames take its nearest solved frame; a marker never solved is skipped, and so are
    the volumes and spheres that need it or whose radius is never known. Raises ValueError for a
    volume or sphere naming a marker that is not in ``proxy.markers``, a track with the wrong number
    of frames or a non-positive fps.
    """
    points = np.asarray(proxy.points, float)
    F = points.shape[0]
    M = len(proxy.markers)
    if points.shape != (F, M, 3) or F == 0:
        raise ValueError(f"proxy: points must be (F ≥ 1, {M}, 3), got {points.shape}")
    fps = float(proxy.fps)
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"proxy: fps must be positive, got {proxy.fps}")
    markers: dict[str, np.ndarray] = {}
    skipped: list[str] = []
    for m, name in enumerate(proxy.markers):
        p, ok = hold(points[:, m])
        if ok:
            markers[name] = p
        else:
            skipped.append(f"marker_{name}")

    def need(owner: str, marker: str) -> bool:
        if marker not in proxy.markers:
            raise ValueError(f"{owner}: marker {marker!r} is not one of the proxy's markers")
        return marker in markers

    volumes = []
    for v in proxy.volumes:
        what = f"volume {v.name}"
        radius, ok = _radii(v.radius, what, F)
        if radius.shape != (F, 2):
            raise ValueError(f"{what}: radius must be (F, 2), got {radius.shape}")
        if need(what, v.start) and need(what, v.end) and ok:
            volumes.append(VolumeTrack(v.name, v.start, v.end, markers[v.start], markers[v.end], radius))
        else:
            skipped.append(f"volume_{v.name}")
    spheres = []
    for s in proxy.spheres:
        what = f"sphere {s.marker}"
        radius, ok = _radii(s.radius, what, F)
        if radius.shape != (F,):
            raise ValueError(f"{what}: radius must be (F,), got {radius.shape}")
        if need(what, s.marker) and ok:
            spheres.append(SphereTrack(s.marker, markers[s.marker], radius))
        else:
            skipped.append(f"sphere_{s.marker}")
    return ProxyTracks(
        fps=fps,
        times=np.arange(F) / fps,
        markers=markers,
        volumes=tuple(volumes),
        spheres=tuple(spheres),
        camera=proxy.camera.frames(F),
        skipped=tuple(skipped),
    )
