"""Level 2, :func:`celproxy.proxies.volumes.solve_volumes` (paper §3.4.2), on arrays only."""

from __future__ import annotations

import numpy as np

from celproxy.core.camera import Camera, intrinsics, look_at
from celproxy.proxies.volumes import solve_volumes


def _camera():
    K = intrinsics(800.0, (640, 480))
    R, t = look_at(np.array([0.0, 1.0, 4.0]), np.array([0.0, 1.0, 0.0]))
    return Camera(K[None], R[None], t[None], (640, 480))


def test_radii_from_quadrilaterals_and_defaults():
    """A forearm seen side on, its quadrilateral drawn 2 × r wide at each end (r = 0.05 m at the elbow,
    0.03 m at the wrist): the radii come back; the frame without a quadrilateral is interpolated; a
    limb with no quadrilateral anywhere takes the defaults; each joint's sphere is its largest end."""
    cam = _camera()
    F = 3
    elbow = np.tile([0.0, 1.0, 0.0], (F, 1))
    wrist = np.tile([0.3, 1.0, 0.0], (F, 1))
    shoulder = np.tile([-0.3, 1.0, 0.0], (F, 1))
    points = np.stack([shoulder, elbow, wrist], axis=1)
    names = ("l_shoulder", "l_elbow", "l_wrist")
    up = np.array([0.0, 1.0, 0.0])
    corners = np.stack([elbow + 0.05 * up, wrist + 0.03 * up, wrist - 0.03 * up, elbow - 0.05 * up], axis=1)
    quads = cam.frames(F).project(corners)
    quads[1] = np.nan
    vols, spheres = solve_volumes(points, names, cam, {"l_forearm": (quads, ["box"] * F)},
                                  defaults={"l_upper_arm": (0.06, 0.05)})
    by = {v.name: v for v in vols}
    np.testing.assert_allclose(by["l_forearm"].radius, [[0.05, 0.03]] * F, atol=1e-3)
    assert by["l_forearm"].source == ("box", "interpolated", "box")
    np.testing.assert_allclose(by["l_upper_arm"].radius, [[0.06, 0.05]] * F)
    assert set(by["l_upper_arm"].source) == {"default"}
    elbow_sphere = next(s for s in spheres if s.marker == "l_elbow")
    np.testing.assert_allclose(elbow_sphere.radius, 0.05, atol=1e-3)  # max(0.05 upper-arm end, 0.05 forearm)


def test_borrowed_ends_are_used_only_where_no_frame_is_measured_in_full():
    """A quadrilateral measured at one end and borrowed at the other (source "borrowed") gives the radii
    of a limb never measured in full; next to a frame that was, it is dropped for interpolation."""
    cam = _camera()
    F = 3
    elbow = np.tile([0.0, 1.0, 0.0], (F, 1))
    wrist = np.tile([0.3, 1.0, 0.0], (F, 1))
    points = np.stack([elbow, wrist], axis=1)
    names = ("l_elbow", "l_wrist")
    up = np.array([0.0, 1.0, 0.0])
    whole = cam.frames(F).project(np.stack([elbow + 0.05 * up, wrist + 0.03 * up, wrist - 0.03 * up,
                                            elbow - 0.05 * up], axis=1))
    lent = cam.frames(F).project(np.stack([elbow + 0.05 * up, wrist + 0.05 * up, wrist - 0.05 * up,
                                           elbow - 0.05 * up], axis=1))  # the elbow's width at the wrist
    (alone,), _ = solve_volumes(points, names, cam, {"l_forearm": (lent, ["borrowed"] * F)})
    np.testing.assert_allclose(alone.radius, [[0.05, 0.05]] * F, atol=1e-3)
    assert alone.source == ("borrowed",) * F
    mixed = np.where(np.arange(F)[:, None, None] == 1, whole, lent)
    (beside,), _ = solve_volumes(points, names, cam, {"l_forearm": (mixed, ["borrowed", "scan", "borrowed"])})
    np.testing.assert_allclose(beside.radius, [[0.05, 0.03]] * F, atol=1e-3)
    assert beside.source == ("interpolated", "scan", "interpolated")
