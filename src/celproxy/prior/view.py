"""The orthographic first guess of the artist's view (paper §3.1.3), found automatically.

Beyond the paper: instead of asking the user to turn the prior until it matches the drawing, search
azimuth × elevation (and the mirrored prior) for the view whose orthographic projection of the
time-aligned prior best matches the drawing, scoring each view by its DTW alignment cost.

The mirrored prior is mirrored *geometrically* (:func:`reflect_prior`): the clip reflected across a
vertical plane, its left and right markers swapped, so that its left arm is still on its left side — the
same performance done with the other hand. (Swapping the labels alone would put the prior's left arm
on its right side: a body no one can have, whose depths are wrong.) Its views are in the reflected
world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import WARP_SETTINGS, WarpSettings
from ..core.camera import view_rotation
from ..core.markers import mirror_name
from ..core.view import wrap_degrees
from .timewarp import TimeWarp, time_warp

__all__ = ["ViewCandidate", "ViewEstimate", "mirror_permutation", "reflect_prior", "REFLECTION", "view_cost",
           "search_view"]

#: The reflection of a mirrored prior: across the world's vertical plane x = 0 (any vertical plane
#: gives the same prior up to a turn about +Y and a shift, which the registration and the view find).
REFLECTION: np.ndarray = np.diag([-1.0, 1.0, 1.0])

#: A runner-up is reported when its cost is within this factor of the best's and it lies at least
#: :data:`DISTINCT_AZIMUTH` degrees away (or is the other labelling): the front/back ambiguity.
CLOSE_FACTOR: float = 1.25
DISTINCT_AZIMUTH: float = 45.0


@dataclass(frozen=True)
class ViewCandidate:
    """A view in the prior's world: azimuth about +Y, elevation (degrees); ``mirrored``: of the prior
    mirrored geometrically (:func:`reflect_prior`; the azimuth is then in the reflected world)."""

    azimuth: float
    elevation: float
    mirrored: bool
    cost: float


@dataclass(frozen=True, eq=False)
class ViewEstimate:
    """The view search's result: the best view and its time warp, a close runner-up (or None), the
    number of views evaluated, and the best view and warp of each labelling searched (``per_labelling``:
    {mirrored: (ViewCandidate, TimeWarp)}; a walk and its mirror match half a stride apart, so each
    labelling has its own timing)."""

    best: ViewCandidate
    runner_up: ViewCandidate | None
    warp: TimeWarp
    evaluated: int
    per_labelling: dict[bool, tuple[ViewCandidate, TimeWarp]]


def mirror_permutation(names: tuple[str, ...]) -> np.ndarray:
    """Column permutation that swaps every ``l_`` marker with its ``r_`` twin (when both are present)."""
    idx = {n: i for i, n in enumerate(names)}
    return np.array([idx.get(mirror_name(n), i) for i, n in enumerate(names)])


def reflect_prior(markers: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """The prior mirrored geometrically: x → −x, then every ``l_`` column swapped with its ``r_`` twin.

    markers : (..., M, 3) float, metres, columns named by ``names``. Returns the same shape.
    """
    return (np.asarray(markers) * np.diag(REFLECTION))[..., mirror_permutation(names), :]


def view_cost(drawn, drawn_fps, prior3d, prior_fps, azimuth, elevation, mirrored, names, band=None,
              settings: WarpSettings = WARP_SETTINGS) -> tuple[float, TimeWarp]:
    """DTW cost of the drawing against the prior (mirrored: :func:`reflect_prior`) seen from (azimuth, elevation)."""
    R = view_rotation(azimuth, elevation)
    p = reflect_prior(prior3d, names) if mirrored else prior3d
    warp = time_warp(drawn, drawn_fps, p @ R[:2].T, prior_fps, band=band, settings=settings)
    return warp.cost, warp


def _azimuth_gap(a: float, b: float) -> float:
    return abs(wrap_degrees(a - b))


def search_view(
    drawn: np.ndarray,
    drawn_fps: float,
    prior3d: np.ndarray,
    prior_fps: float,
    names: tuple[str, ...],
    *,
    azimuth_step: float = 15.0,
    elevations: tuple[float, ...] = (-10.0, 0.0, 10.0, 20.0, 35.0),
    mirror: bool = True,
    band: int | None = None,
    warp_settings: WarpSettings = WARP_SETTINGS,
) -> ViewEstimate:
    """Find the orthographic view of the prior that best matches the drawing.

    Parameters
    ----------
    drawn : (F, M, 2) float, pixels, NaN where missing
    prior3d : (N, M, 3) float, metres: the prior's markers in the same columns (its own world)
    names : (M,) marker names of the columns
    azimuth_step : coarse azimuth grid step, degrees; the best cell is then refined to a third of it.
    elevations : the elevations searched, degrees; the best cell is refined by half their smallest step.
        A single one (a known camera's, :func:`celproxy.pipeline.camera_elevation`) is kept as it is:
        only the azimuth is searched.

    Returns
    -------
    ViewEstimate: the best view, a close runner-up if any, and the time warp under the best view.
    """
    cands: list[ViewCandidate] = []
    warps: dict[tuple, TimeWarp] = {}

    def evaluate(az, el, mir):
        az = wrap_degrees(az)
        cost, warp = view_cost(drawn, drawn_fps, prior3d, prior_fps, az, el, mir, names, band, warp_settings)
        c = ViewCandidate(float(az), float(el), mir, float(cost))
        cands.append(c)
        warps[(c.azimuth, c.elevation, mir)] = warp
        return c

    mirrors = (False, True) if mirror else (False,)
    for az in np.arange(-180.0, 180.0, azimuth_step):
        for el in elevations:
            for mir in mirrors:
                evaluate(az, el, mir)
    # refine around the best coarse cell, and around the best of the other labelling
    els = sorted(elevations)
    el_moves = (-min(np.diff(els)) / 2, 0.0, min(np.diff(els)) / 2) if len(els) > 1 else (0.0,)
    for mir in mirrors:
        seed = min((c for c in cands if c.mirrored == mir), key=lambda c: c.cost)
        for daz in np.arange(-azimuth_step, azimuth_step + 1e-9, azimuth_step / 3):
            for del_ in el_moves:
                if daz == 0 and del_ == 0:
                    continue
                evaluate(seed.azimuth + daz, float(np.clip(seed.elevation + del_, -60, 80)), mir)
    best = min(cands, key=lambda c: c.cost)
    rivals = [c for c in cands if c.mirrored != best.mirrored or _azimuth_gap(c.azimuth, best.azimuth) >= DISTINCT_AZIMUTH]
    runner = min(rivals, key=lambda c: c.cost) if rivals else None
    if runner is not None and runner.cost > CLOSE_FACTOR * best.cost:
        runner = None
    per = {}
    for mir in mirrors:
        c = min((c for c in cands if c.mirrored == mir), key=lambda c: c.cost)
        per[mir] = (c, warps[(c.azimuth, c.elevation, mir)])
    return ViewEstimate(best, runner, warps[(best.azimuth, best.elevation, best.mirrored)], len(cands), per)
