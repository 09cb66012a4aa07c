"""Time-aligning the motion prior to the drawing by dynamic time warping (paper §3.1.2; METHOD.md step 1).

The feature both sides share is the 2D pose, normalised: per frame, the markers minus their centroid,
divided by their RMS radius (translation- and scale-free, so a drawing's pixels compare with a
projected prior's metres). The prior is resampled to twice the drawing's rate before warping, so clips
at 30–120 fps and drawings at 12 or 24 fps (on ones or twos) meet on one time base.

Missing markers: a marker drawn in fewer than :data:`FEATURE_MIN_VISIBLE` of the frames is left out of
the feature (on both sides); one drawn in most frames has its gaps bridged by linear interpolation
over time. (dtaidistance, the C-backed DTW used here, takes whole feature vectors, not a masked cost.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dtaidistance import dtw

from ..config import WARP_SETTINGS, WarpSettings
from ..core.sampling import sample_frames
from ..errors import EstimationError

__all__ = ["TimeWarp", "FEATURE_MIN_VISIBLE", "PRIOR_OVERSAMPLING", "feature_columns", "normalised_pose",
           "fill_gaps", "resample", "time_warp", "warp_path", "pose_distances", "steps_for", "smooth_times",
           "sample_prior"]

#: A marker enters the DTW feature when it is drawn in at least this fraction of the frames drawn.
FEATURE_MIN_VISIBLE: float = 0.5
#: The prior is resampled to this many samples per drawn frame before warping.
PRIOR_OVERSAMPLING: int = 2


@dataclass(frozen=True, eq=False)
class TimeWarp:
    """One prior frame per drawn frame.

    prior_frames : (F,) int — frame of the prior clip shown by each drawn frame (monotone).
    prior_times : (F,) float — the same as fractional clip frames (before rounding).
    cost : float — RMS distance between matched normalised poses (0 = identical; ~0.1 is close).
    path : (P, 2) int — the DTW path (drawn frame, resampled prior sample).
    columns : (K,) int — the marker columns that made the feature.
    """

    prior_frames: np.ndarray
    prior_times: np.ndarray
    cost: float
    path: np.ndarray
    columns: np.ndarray


def feature_columns(visible: np.ndarray, min_fraction: float = FEATURE_MIN_VISIBLE) -> np.ndarray:
    """Columns of markers drawn in at least ``min_fraction`` of the frames drawn (those with any marker:
    a blank frame, an in-between not annotated, counts against no marker). ``visible``: (F, M) bool."""
    drawn = visible.any(axis=1)
    if not drawn.any():
        return np.zeros(0, int)
    return np.flatnonzero(visible[drawn].mean(axis=0) >= min_fraction)


def fill_gaps(points: np.ndarray) -> np.ndarray:
    """Bridge NaN gaps of each marker by linear interpolation over frames (held at the ends).

    points : (F, M, D) float (2D markers, 3D points) → the same shape. A marker missing in every frame
    stays NaN.
    """
    out = np.array(points, dtype=float)
    F = out.shape[0]
    t = np.arange(F)
    for m in range(out.shape[1]):
        ok = ~np.isnan(out[:, m]).any(axis=-1)
        if ok.all() or not ok.any():
            continue
        for c in range(out.shape[2]):
            out[:, m, c] = np.interp(t, t[ok], out[ok, m, c])
    return out


def normalised_pose(points: np.ndarray) -> np.ndarray:
    """Per frame: markers minus their centroid, over their RMS radius.

    points : (..., K, 2) float, no NaN → (..., K, 2) float, dimensionless.
    """
    c = points - points.mean(axis=-2, keepdims=True)
    r = np.sqrt((c ** 2).sum(axis=-1).mean(axis=-1))[..., None, None]
    return c / np.maximum(r, 1e-12)


def resample(points: np.ndarray, fps: float, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear resampling of (N, ...) frames at ``fps`` to ``rate`` samples per second.

    Returns the samples and their fractional source frames.
    """
    N = points.shape[0]
    n = max(int(np.floor((N - 1) / fps * rate)) + 1, 1)
    s = np.minimum(np.arange(n) * fps / rate, N - 1)
    return sample_frames(points, s), s


def steps_for(settings: WarpSettings = WARP_SETTINGS, oversampling: int = PRIOR_OVERSAMPLING) -> tuple[int, int]:
    """(min, max) prior samples a drawn frame may advance, for prior samples ``oversampling`` per drawn frame."""
    lo = 0 if settings.allow_hold else max(int(np.floor(settings.min_speed * oversampling)), 1)
    hi = max(int(np.ceil(settings.max_speed * oversampling)), lo + 1)
    return lo, hi


def smooth_times(times: np.ndarray, half_window: int) -> np.ndarray:
    """A monotone time per drawn frame, its frame-to-frame jitter averaged out.

    The warp picks one prior sample per drawn frame, so consecutive steps jump between the allowed
    sizes; a moving average over ±``half_window`` frames keeps the timing monotone and its speed steady,
    which is what the prior's motion, and a cloth simulated on it, needs. Near the ends the window
    shrinks symmetrically (the first and last frames stay as they are), so a steady timing is unchanged.
    """
    t = np.asarray(times, float)
    if half_window < 1 or len(t) < 3:
        return np.maximum.accumulate(t)
    F = len(t)
    i = np.arange(F)
    h = np.minimum(np.minimum(i, F - 1 - i), half_window)
    c = np.concatenate([[0.0], np.cumsum(t)])
    return np.maximum.accumulate((c[i + h + 1] - c[i - h]) / (2 * h + 1))


def pose_distances(fd: np.ndarray, fp: np.ndarray, squared: bool = False) -> np.ndarray:
    """Euclidean distances between every drawn feature (F, D) and every prior feature (S, D): (F, S)
    (their squares with ``squared``). Computed in place in one (F, S) array (38 MB at 20,000 drawn
    frames; the plain expression made four, and the warp squared its square roots)."""
    d2 = fd @ fp.T
    d2 *= -2.0
    d2 += (fd ** 2).sum(1)[:, None]
    d2 += (fp ** 2).sum(1)[None, :]
    np.maximum(d2, 0.0, out=d2)
    return d2 if squared else np.sqrt(d2, out=d2)


def warp_path(cost: np.ndarray, min_step: int, max_step: int, hold_penalty: float = 0.0) -> tuple[np.ndarray, float]:
    """The cheapest monotone match of every drawn frame to one prior sample, with bounded steps.

    Subsequence DTW with a slope constraint: drawn frame i is matched with sample j_i, where
    j_0 is free (the drawing may start anywhere in the prior), j_i − j_{i−1} ∈ [min_step, max_step], and
    the total Σ cost[i, j_i] (+ ``hold_penalty`` per step of 0) is least; the end is free too.

    Written here because dtaidistance, the DTW library used for the banded warp, has no step
    constraint: its paths may hold either series still for any length, which lets a whole drawing fold
    onto a single prior pose. The recursion is vectorised over the prior samples (F × (max_step −
    min_step + 1) array operations of length S).

    Parameters
    ----------
    cost : (F, S) float, the distance of drawn frame i to prior sample j (inf where not allowed).
    min_step, max_step : int, samples per drawn frame.
    hold_penalty : added for each step of 0 (only when ``min_step`` is 0).

    Returns
    -------
    (j (F,) int, the total cost)
    """
    F, S = cost.shape
    if S < 1 + min_step * (F - 1):
        raise EstimationError(f"time warp: the prior has {S} samples, too few for {F} drawn frames advancing at "
                              f"least {min_step} sample(s) each; use a longer prior or allow holds")
    D = cost[0].astype(float).copy()
    back = np.zeros((F, S), dtype=np.int16)
    n_steps = max_step - min_step + 1
    # predecessor of sample j by step s is j − s: a window over D padded with max_step infinities
    pen = np.zeros(n_steps)
    if min_step == 0:
        pen[0] = hold_penalty
    padded = np.full(S + max_step, np.inf)
    for i in range(1, F):
        padded[max_step:] = D
        # window j holds D[j − max_step .. j]; its entry k is the step s = max_step − k: read k from
        # max_step − min_step down to 0, so that column q is the step min_step + q
        cand = np.lib.stride_tricks.sliding_window_view(padded, max_step + 1)[:S, max_step - min_step::-1] + pen
        q = np.argmin(cand, axis=1)
        D = cand[np.arange(S), q] + cost[i]
        back[i] = q + min_step
    j_end = int(np.argmin(D))
    total = float(D[j_end])
    if not np.isfinite(total):
        raise EstimationError("time warp: no path satisfies the step bounds")
    path = np.empty(F, dtype=int)
    path[-1] = j_end
    for i in range(F - 1, 0, -1):
        path[i - 1] = path[i] - back[i, path[i]]
    return path, total


def time_warp(
    drawn: np.ndarray,
    drawn_fps: float,
    prior2d: np.ndarray,
    prior_fps: float,
    *,
    band: int | None = None,
    columns: np.ndarray | None = None,
    open_ends: bool = True,
    settings: WarpSettings = WARP_SETTINGS,
) -> TimeWarp:
    """Align a projected prior to the drawing.

    Parameters
    ----------
    drawn : (F, M, 2) float
        The drawing's markers (pixels), NaN where missing.
    drawn_fps : float
    prior2d : (N, M, 2) float
        The prior's markers in the same columns, projected to the image plane (any unit), at its own rate.
    prior_fps : float
    band : int, optional
        Sakoe-Chiba band: the warp may stray at most this many drawn frames from the diagonal
        (beyond the lengths' difference). A band ties the prior's first and last frames to the
        drawing's (the diagonal needs both ends), so it turns ``open_ends`` off: restrict the prior
        to the drawing's stretch of motion first. None: unconstrained.
    columns : (K,) int, optional
        Marker columns for the feature; default :func:`feature_columns` of the drawing.
    open_ends : bool
        The drawing may match any stretch of the prior (its start and end are free): the slope-
        constrained subsequence warp of :func:`warp_path` (each drawn frame advances the prior by
        ``settings.min_speed`` to ``max_speed`` of its own pace). False: the whole prior is matched to
        the whole drawing (dtaidistance's DTW).
    settings : WarpSettings

    Returns
    -------
    TimeWarp
    """
    F, M = drawn.shape[:2]
    if prior2d.shape[1:] != (M, 2):
        raise ValueError(f"prior2d must be (N, {M}, 2) like the drawing's columns; got {prior2d.shape}")
    if columns is None:
        columns = feature_columns(~np.isnan(drawn[..., 0]))
    if len(columns) < 3:
        raise EstimationError(
            f"time warp: only {len(columns)} marker(s) are drawn in at least {FEATURE_MIN_VISIBLE:.0%} of "
            "the frames drawn; need 3 or more to compare poses"
        )
    d = fill_gaps(drawn[:, columns])
    rate = drawn_fps * PRIOR_OVERSAMPLING
    p, src = resample(prior2d[:, columns], prior_fps, rate)
    fd = normalised_pose(d).reshape(F, -1)
    fp = normalised_pose(p).reshape(p.shape[0], -1)
    kw = {}
    if band is not None:
        open_ends = False
    if open_ends:
        lo, hi = steps_for(settings)
        if fp.shape[0] >= 1 + lo * (F - 1):
            j, total = warp_path(pose_distances(fd, fp, squared=True), lo, hi, settings.hold_penalty ** 2)
            times = smooth_times(src[j], settings.smoothing)
            path = np.stack([np.arange(F), j], axis=1)
            return TimeWarp(np.rint(times).astype(int), times, float(np.sqrt(total / (F * len(columns)))), path,
                            np.asarray(columns))
        # a prior shorter than the drawing at its slowest pace: match it whole (with holds)
        open_ends = False
    if band is not None:
        # dtaidistance's window is in samples of the longer series, around the stretched diagonal
        kw["window"] = int(max(band, 1) * PRIOR_OVERSAMPLING + abs(fp.shape[0] - F))
    # the path traced back in dtaidistance's C, in its low-memory (Hirschberg) form: its Python best_path
    # over the (F, S) matrix of warping paths took a quarter of the warp's time at 20,000 frames, and
    # that 38 MB matrix made each cell slower than at 2,000 frames (cache); the path is the same
    # (checked on the speed benchmark's drawing, with and without a band). That form does not return
    # the distance: it is summed along the path (dtaidistance's: the root of the squared differences).
    fd, fp = np.ascontiguousarray(fd, dtype=np.double), np.ascontiguousarray(fp, dtype=np.double)
    path = np.array(dtw.warping_path_fast(fd, fp, use_lowmem=True, **kw), dtype=int).reshape(-1, 2)
    if len(path) == 0 or path[-1, 0] != F - 1 or path[-1, 1] != len(fp) - 1:
        raise EstimationError("time warp: no warping path fits in the band; widen --band")
    dist = float(np.sqrt(((fd[path[:, 0]] - fp[path[:, 1]]) ** 2).sum()))
    # one prior time per drawn frame: the mean of the samples it is matched with (monotone)
    sums = np.bincount(path[:, 0], weights=src[path[:, 1]], minlength=F)
    counts = np.bincount(path[:, 0], minlength=F)
    times = sums / np.maximum(counts, 1)
    times = np.maximum.accumulate(times)
    cost = float(dist / np.sqrt(len(path) * len(columns)))
    return TimeWarp(np.rint(times).astype(int), times, cost, path, np.asarray(columns))


def sample_prior(markers: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The time-aligned prior: its markers at fractional clip frames (:func:`~celproxy.core.sampling.sample_frames`).
    (N, M, 3) → (F, M, 3)."""
    return sample_frames(markers, times)
