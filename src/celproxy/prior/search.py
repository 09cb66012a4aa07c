"""Choosing the motion prior automatically: search a motion-capture library for the segments that best
match a drawn sequence (issue 9). Arrays in, arrays out; reading the library is ``celproxy.io.library``.

What is compared
----------------
The same feature as the time warp (:mod:`celproxy.prior.timewarp`): per frame, the 2D markers minus
their centroid over their RMS radius, for the markers the drawing annotates in at least half of its
frames and the clip has. The drawing's gaps are bridged; the local cost is the squared distance
between two such poses (summed over markers), and a candidate's cost is the RMS per marker and drawn
frame, ``sqrt(DTW² / (F·K))`` (0 = identical; like :class:`~celproxy.prior.timewarp.TimeWarp`'s cost).

Views: searched, not made invariant. A clip is projected orthographically from a small grid of views
in its own world (:data:`SEARCH_AZIMUTHS` azimuths about +Y × :data:`SEARCH_ELEVATIONS`), and the
drawing is also tried with its left/right labels swapped (the mirrored labelling of
:func:`~celproxy.prior.view.search_view`; swapping the query's columns instead of the clip's gives the
same costs and halves the projections). Why not a view-invariant 2D feature: a drawing is one
projection, and what survives every projection (ordering along the vertical, limb-length ratios,
joint-angle signs) throws away exactly what tells a walk seen from the side from a jump seen from the
front; a view grid keeps the full pose, costs a constant factor (24 views × 2 labellings), and hands the
next step (the view search of ``align_prior``) its starting view. The normalised pose already removes
the drawing's translation and scale.

Rates and tempo: every clip is resampled to the drawing's rate (capped at :data:`SEARCH_MAX_RATE`;
a faster drawing is resampled down to it), times each of :data:`SEARCH_SCALES`, so clips at 30–120 fps
meet on one time base and a clip whose motion runs faster or slower than the drawing still lines up
(uniform scaling plus DTW). The index stores the clips at a fixed rate, so this costs no file access.

Search
------
A candidate is (clip, time scale, view, labelling, start sample s); its cost is the DTW between the
drawing's F poses and the clip's F samples from s, inside a Sakoe-Chiba band of ``r`` =
:data:`SEARCH_BAND` × F frames: subsequence DTW, the drawing matched anywhere inside every clip at
every view. Most candidates are rejected by lower bounds, without a DTW, at two levels:

- a whole (clip, scale, view, labelling) *unit*: every drawn frame is matched to at least one of the
  clip's samples, so ``Σ_i min_j ‖q_i − c_j‖²`` (over all samples j) bounds all of its candidates;
- each start: every row of a banded warping path visits its band, so
  ``LB(s) = Σ_i min_{|j−i| ≤ r} ‖q_i − c_{s+j}‖²`` — LB_Keogh with the envelope taken over whole pose
  vectors instead of per coordinate (tighter).

Both come from matrix products, not loops: the poses have unit RMS radius, so ‖q − c‖² = 2K − 2 q·c,
and q·(R p / ρ) = (q R)·p / ρ, so one BLAS product of the drawing "lifted" to every view against the
clip's centred 3D markers gives every drawn frame's similarity to every sample at every view (ρ, the
projected radius, follows from each frame's 3 × 3 second moment). The band minimum is a running
maximum by doubling and the sum along diagonals a strided view: O(F·N) per unit. Units are taken in
the order of their bound, and inside a unit the starts in the order of theirs; a DTW (dtaidistance's
C code, abandoned early at the bound) runs only while the bound is below the best-so-far: the cost of
the K-th best distinct clip so far, or the clip's own best if that is lower (a segment that does not
improve its clip's entry is not wanted either). The search ends at the first unit whose bound passes
the K-th best. Candidates are held ``top + REFINE_EXTRA`` distinct clips deep. With ``per_clip=1`` the
result is exactly the brute force's (``prune=False`` runs it: a DTW at every candidate).

Refinement
----------
Each candidate kept is searched again at finer views around its coarse one (:data:`REFINE_AZIMUTHS`
× :data:`REFINE_ELEVATIONS` offsets, then half the azimuth step), its start free to move by
:data:`REFINE_MARGIN` of the window (at least :data:`REFINE_SHIFT` s), with its labelling and with the
other one around the mirrored azimuth (for a symmetric motion, e.g. a walk half a cycle on, that is
the same picture with left and right swapped; the coarse grid cannot tell the two apart, finer views
can). The cost is the search's own banded DTW, so the refined costs re-rank the kept candidates on the
same terms. (The open-ended time warp of ``align_prior`` is not used here: without a band it can fold
a whole drawing onto a few nearly still frames of an unrelated clip, a short path with a low mean
cost — 100 drawn frames of a walk onto 6 frames of 01_01 — and re-ranking by it promotes such
matches.) The window gives the frame range (file frames: ``first_frame`` added); the view is reported
relative to the character's heading at the first of those frames (0 = its front, 90 = its left side, as
:class:`~celproxy.synth.SynthOptions`) and in the clip's world (``PriorMatch.view``, what
``align_prior`` takes).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from dtaidistance import dtw_ndim
from numpy.lib.stride_tricks import as_strided

try:  # the C extension itself: dtw_ndim.distance_fast re-checks its settings on every call (~30 µs)
    from dtaidistance import dtw_cc as _dtw_cc
except ImportError:  # pragma: no cover - dtaidistance without its C library
    _dtw_cc = None

from ..config import (  # settings: config
    LB_CELLS,
    MIN_MARKERS,
    REFINE_AZIMUTHS,
    REFINE_ELEVATIONS,
    REFINE_EXTRA,
    REFINE_MARGIN,
    REFINE_SHIFT,
    SEARCH_AZIMUTHS,
    SEARCH_BAND,
    SEARCH_ELEVATIONS,
    SEARCH_MAX_RATE,
    SEARCH_MIN_BAND,
    SEARCH_SCALES,
    SEGMENT_OVERLAP,
)
from ..core.camera import view_rotation
from ..core.drawing import DrawnSequence
from ..core.view import wrap_degrees
from ..errors import InputError
from .timewarp import feature_columns, fill_gaps, normalised_pose, resample
from .view import mirror_permutation

__all__ = [
    "SEARCH_AZIMUTHS", "SEARCH_ELEVATIONS", "SEARCH_BAND", "SEARCH_SCALES", "SEARCH_MAX_RATE",
    "REFINE_EXTRA", "REFINE_AZIMUTHS", "REFINE_ELEVATIONS", "REFINE_MARGIN", "REFINE_SHIFT",
    "SEGMENT_OVERLAP", "LibraryClip", "PriorMatch", "SearchStats", "SearchResult",
    "search_views", "search_library",
]

#: Absolute slack on the float32 squared distances, per marker and drawn frame (keeps the bound safe).
_LB_SLACK: float = 1e-4


@dataclass(frozen=True, eq=False)
class LibraryClip:
    """One clip of a library, as the search uses it (built by ``celproxy.io.library``).

    name : the clip's path relative to the library folder (POSIX separators).
    path : the BVH file.
    markers : (N, M, 3) float32, metres: the canonical markers sampled at ``rate`` (the clip's world).
    names : (M,) their names.
    rate : samples per second of ``markers`` (the index rate).
    fps : the file's frame rate.
    first_frame : the file frame that the clip's frame 0 is (1 when a reference pose was dropped).
    n_frames : frames of the clip from ``first_frame``.
    facing : (N,) float32, degrees: the character's heading per sample (NaN where unknown).
    """

    name: str
    path: str
    markers: np.ndarray
    names: tuple[str, ...]
    rate: float
    fps: float
    first_frame: int
    n_frames: int
    facing: np.ndarray

    @property
    def duration(self) -> float:
        """Seconds covered by ``markers``."""
        return (self.markers.shape[0] - 1) / self.rate

    def file_frame(self, sample: float) -> float:
        """The (fractional) file frame of a fractional index sample."""
        return sample * self.fps / self.rate + self.first_frame


@dataclass(frozen=True)
class PriorMatch:
    """A segment of a library clip that matches the drawing.

    clip, path : the clip's name in the library and its file.
    start_frame, end_frame : file frames (inclusive) that the drawing's first and last frames show.
    azimuth : degrees, the view relative to the character's heading at ``start_frame`` (0 = its front,
        90 = its left side, 180 = its back, as :class:`~celproxy.synth.SynthOptions`), in (-180, 180];
        None when the rig gives no heading (no hips or shoulders).
    elevation : degrees (positive looks down).
    mirrored : the drawing's left/right labels matched the clip's right/left.
    cost : RMS distance between matched normalised poses at the refined view (0 = identical).
    world_azimuth : the view's azimuth in the clip's world (what ``align_prior``'s ``view`` takes).
    search_cost : the coarse (banded DTW, view grid) cost that found it.
    fps : the file's frame rate.
    """

    rank: int
    clip: str
    path: str
    start_frame: int
    end_frame: int
    azimuth: float | None
    elevation: float
    mirrored: bool
    cost: float
    world_azimuth: float
    search_cost: float
    fps: float

    @property
    def view(self) -> tuple[float, float]:
        """(azimuth, elevation) in the clip's world, degrees: ``align_prior``'s ``view``."""
        return (self.world_azimuth, self.elevation)

    def to_dict(self) -> dict[str, Any]:
        return {
            "rank": self.rank, "clip": self.clip, "path": self.path,
            "start_frame": self.start_frame, "end_frame": self.end_frame,
            "azimuth": None if self.azimuth is None else round(self.azimuth, 2),
            "elevation": round(self.elevation, 2), "mirrored": self.mirrored,
            "cost": round(self.cost, 6), "world_azimuth": round(self.world_azimuth, 2),
            "search_cost": round(self.search_cost, 6), "fps": self.fps,
        }


@dataclass(frozen=True)
class SearchStats:
    """How much work the search did.

    clips : clips searched; series : (clip, time scale) pairs; views : coarse views × labellings.
    candidates : (series, view, labelling, start) windows, each a possible DTW.
    dtw : DTWs started (every other candidate was rejected by a lower bound: ``pruned``);
    abandoned : of those, stopped early at the bound.
    units, units_pruned : (series, view, labelling) tried, and those rejected whole by their bound.
    """

    clips: int
    series: int
    views: int
    candidates: int
    dtw: int
    abandoned: int
    units: int
    units_pruned: int
    refined: int

    @property
    def pruned(self) -> int:
        return self.candidates - self.dtw

    def to_dict(self) -> dict[str, int]:
        return {"clips": self.clips, "series": self.series, "views": self.views, "candidates": self.candidates,
                "dtw": self.dtw, "abandoned": self.abandoned, "pruned": self.pruned, "units": self.units,
                "units_pruned": self.units_pruned, "refined": self.refined}


@dataclass(frozen=True)
class SearchResult:
    """The ranked matches (best first), the drawing's markers the feature used, and notes."""

    matches: tuple[PriorMatch, ...]
    markers: tuple[str, ...]
    stats: SearchStats
    notes: tuple[str, ...]

    @property
    def best(self) -> PriorMatch:
        return self.matches[0]

    def to_dict(self) -> dict[str, Any]:
        return {"matches": [m.to_dict() for m in self.matches], "markers": list(self.markers),
                "stats": self.stats.to_dict(), "notes": list(self.notes)}


def search_views(azimuths: int = SEARCH_AZIMUTHS, elevations: Sequence[float] = SEARCH_ELEVATIONS) -> list[tuple[float, float]]:
    """The coarse view grid: (azimuth, elevation) degrees in a clip's world."""
    return [(float(-180.0 + k * 360.0 / azimuths), float(el)) for el in elevations for k in range(azimuths)]


def _circular_mean(deg: np.ndarray) -> float | None:
    deg = deg[np.isfinite(deg)]
    if deg.size == 0:
        return None
    r = np.radians(deg)
    return float(np.degrees(np.arctan2(np.sin(r).mean(), np.cos(r).mean())))


@dataclass(eq=False)
class _Cand:
    cost: float  # normalised (RMS per marker and frame)
    clip: int
    unit: tuple[int, int, int]  # (series, labelling, view)
    start: int  # sample of the scaled series
    t0: float  # clip seconds of the window's first and last samples
    t1: float


class _TopList:
    """The best segments found so far: at most ``per_clip`` non-overlapping ones per clip, ``depth`` in all."""

    def __init__(self, depth: int, per_clip: int) -> None:
        self.depth, self.per_clip = depth, per_clip
        self.by_clip: dict[int, list[_Cand]] = {}
        self.thr = math.inf

    @staticmethod
    def _overlap(a: _Cand, b: _Cand) -> bool:
        shared = min(a.t1, b.t1) - max(a.t0, b.t0)
        return shared > SEGMENT_OVERLAP * min(a.t1 - a.t0, b.t1 - b.t0)

    def bound(self, clip: int) -> float:
        """A candidate of ``clip`` is wanted only below this cost."""
        lst = self.by_clip.get(clip)
        if self.per_clip == 1 and lst:
            return min(self.thr, lst[0].cost)
        return self.thr

    def offer(self, cand: _Cand) -> None:
        lst = self.by_clip.setdefault(cand.clip, [])
        clash = [c for c in lst if self._overlap(c, cand)] if self.per_clip > 1 else list(lst)
        if any(c.cost <= cand.cost for c in clash):
            return
        lst[:] = sorted([c for c in lst if c not in clash] + [cand], key=lambda c: c.cost)[: self.per_clip]
        costs = sorted(c.cost for group in self.by_clip.values() for c in group)
        self.thr = costs[self.depth - 1] if len(costs) >= self.depth else math.inf

    def ranked(self) -> list[_Cand]:
        return sorted((c for lst in self.by_clip.values() for c in lst), key=lambda c: c.cost)[: self.depth]


def _dtw(q: np.ndarray, c: np.ndarray, window: int, max_dist: float = math.inf) -> float:
    """Banded DTW distance (sqrt of the summed squared distances) of two C-contiguous float64 (n, D)
    series; ``inf`` once it must exceed ``max_dist`` (early abandoning)."""
    md = 0.0 if not math.isfinite(max_dist) else max(float(max_dist), 1e-300)
    if _dtw_cc is not None:
        return _dtw_cc.distance_ndim(q, c, window=window, max_dist=md, max_step=0, max_length_diff=0,
                                     penalty=0, psi=0, use_pruning=0, inner_dist=0)
    return dtw_ndim.distance_fast(q, c, window=window, max_dist=md or None)  # pragma: no cover


def _diagonal_sums(m: np.ndarray, F: int) -> np.ndarray:
    """``out[s] = Σ_{i<F} m[i, s + i]`` for a C-contiguous (F, N) array → (N - F + 1,) float64."""
    N = m.shape[1]
    sf, sn = m.strides
    diag = as_strided(m, shape=(F, N - F + 1), strides=(sf + sn, sn), writeable=False)
    return diag.sum(axis=0, dtype=np.float64)


def _band_max(g: np.ndarray, r: int) -> np.ndarray:
    """``out[i, j] = max(g[i, j-r : j+r+1])`` (the band clipped at the ends), by doubling: O(log r) passes."""
    F, N = g.shape
    pad = np.full((F, N + 2 * r), -np.inf, dtype=g.dtype)
    pad[:, r:r + N] = g
    w, k, m = 2 * r + 1, 1, pad
    while 2 * k <= w:
        m = np.maximum(m[:, :-k], m[:, k:])  # m[:, j] = max(pad[:, j : j + 2k])
        k *= 2
    return np.maximum(m[:, :N], m[:, w - k:w - k + N])


@dataclass
class _Query:
    """The drawing's features for one set of shared markers (per labelling: as drawn, mirrored)."""

    names: tuple[str, ...]
    labels: list[np.ndarray]  # (F, 2K) float64 normalised poses
    lifted: np.ndarray  # (L, V, F, 3K) float32: q_i R_v per marker, so that q_i · (R_v p) = lifted_i · p

    @property
    def K(self) -> int:
        return len(self.names)

    @property
    def F(self) -> int:
        return self.labels[0].shape[0]

    @property
    def norm(self) -> float:  # raw DTW (sqrt of summed squares) → cost
        return math.sqrt(self.F * self.K)


@dataclass
class _Series:
    """One clip at one time scale."""

    clip: int
    rate: float  # samples per clip second
    n: int  # samples
    query: _Query
    pcols: list[int]


def _make_query(drawing: DrawnSequence, names: tuple[str, ...], q_rate: float, F: int, mirror: bool,
                rot: np.ndarray) -> _Query:
    K = len(names)
    filled = fill_gaps(drawing.points[:, [drawing.markers.index(n) for n in names]])
    if drawing.fps > q_rate:
        filled, _ = resample(filled, drawing.fps, q_rate)
    poses = [normalised_pose(filled)]
    perm = mirror_permutation(names)
    if mirror and (perm != np.arange(K)).any():
        poses.append(normalised_pose(filled[:, perm]))
    labels = [np.ascontiguousarray(p.reshape(F, 2 * K), dtype=np.float64) for p in poses]
    lifted = np.einsum("lfkd,vdc->lvfkc", np.stack(poses), rot).reshape(len(poses), rot.shape[0], F, 3 * K)
    return _Query(names, labels, np.ascontiguousarray(lifted, dtype=np.float32))


def _series_points(clip: LibraryClip, pcols: list[int], rate: float) -> tuple[np.ndarray, np.ndarray]:
    """The clip's markers at ``rate``, each frame centred on its centroid: (N, K, 3) float32, and each
    frame's second moment Σ_k p pᵀ, (N, 9) float32 (the projected RMS radius at any view follows from it)."""
    pts, _ = resample(np.asarray(clip.markers[:, pcols], dtype=np.float32), clip.rate, rate)
    pts = pts.astype(np.float32)
    pts -= pts.mean(axis=1, keepdims=True)
    moment = (pts.transpose(0, 2, 1) @ pts).reshape(-1, 9)
    return pts, moment


def _radius(moment: np.ndarray, gram: np.ndarray, K: int) -> np.ndarray:
    """RMS radius of the projected frames, (V, N), from their moments (N, 9) and the views' RᵀR (V, 9)."""
    return np.sqrt(np.maximum(gram @ moment.T / K, 1e-24)).astype(np.float32)


def _view_features(pts: np.ndarray, rad: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(N, 2K) float64: the normalised poses of centred markers (N, K, 3) seen through R (2, 3)."""
    f = (pts @ R.T.astype(np.float32)) / rad[:, None, None]
    return np.ascontiguousarray(f.reshape(f.shape[0], -1), dtype=np.float64)


class _PointCache:
    """Centred, resampled markers per series, recomputed on demand (a bounded number kept)."""

    def __init__(self, clips: Sequence[LibraryClip], series: list[_Series], size: int = 512) -> None:
        self.clips, self.series, self.size = clips, series, size
        self.store: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def __call__(self, si: int) -> tuple[np.ndarray, np.ndarray]:
        got = self.store.get(si)
        if got is None:
            s = self.series[si]
            got = _series_points(self.clips[s.clip], s.pcols, s.rate)
            if len(self.store) >= self.size:
                self.store.pop(next(iter(self.store)))
            self.store[si] = got
        return got


def _unit_bounds(series: list[_Series], points: _PointCache, gram: np.ndarray, V: int, L: int) -> np.ndarray:
    """Per (series, labelling, view): a lower bound of the cost of every candidate in it,
    ``sqrt(Σ_i min_j ‖q_i − c_j‖² / (F·K))`` over all of the series' samples j (each drawn frame is
    matched to at least one). (n_series, L, V); inf where a labelling does not apply.

    One matrix product per batch of series gives every distance: the poses have unit RMS radius,
    so ‖q − c‖² = 2K − 2 q·c, and q·(R p / ρ) = (q R)·p / ρ needs no projected features."""
    out = np.full((len(series), L, V), np.inf)
    by_query: dict[int, list[int]] = {}
    for si, s in enumerate(series):
        by_query.setdefault(id(s.query), []).append(si)
    for members in by_query.values():
        query = series[members[0]].query
        F, K, Lq = query.F, query.K, len(query.labels)
        lifted = query.lifted.reshape(Lq * V * F, 3 * K)
        width = max(LB_CELLS // (Lq * V * F), F)
        # pieces of series (long ones split), packed into batches of at most ``width`` samples
        pieces = [(si, a, min(a + width, series[si].n)) for si in members for a in range(0, series[si].n, width)]
        split: dict[int, np.ndarray] = {}
        k = 0
        while k < len(pieces):
            batch, size = [], 0
            while k < len(pieces) and (not batch or size + pieces[k][2] - pieces[k][1] <= width):
                batch.append(pieces[k])
                size += pieces[k][2] - pieces[k][1]
                k += 1
            pts = np.concatenate([points(si)[0][a:b].reshape(b - a, 3 * K) for si, a, b in batch])
            rad = np.concatenate([_radius(points(si)[1][a:b], gram, K) for si, a, b in batch], axis=1)  # (V, Nb)
            g = (lifted @ pts.T).reshape(Lq, V, F, -1)
            g /= rad[None, :, None, :]
            offsets = np.cumsum([0] + [b - a for _, a, b in batch[:-1]])
            best = np.maximum.reduceat(g, offsets, axis=3)  # (Lq, V, F, pieces): best match per drawn frame
            for j, (si, a, b) in enumerate(batch):
                if not (a == 0 and b == series[si].n):  # a piece of a split series
                    prev = split.get(si)
                    split[si] = best[..., j].copy() if prev is None else np.maximum(prev, best[..., j])
                    if b < series[si].n:
                        continue
                    m = split.pop(si)
                else:
                    m = best[..., j]
                lb = 2.0 * F * K - 2.0 * m.sum(axis=-1, dtype=np.float64) - _LB_SLACK * F * K
                out[si, :Lq] = np.sqrt(np.maximum(lb, 0.0)) / query.norm
    return out


def _make_cand(s: _Series, cost: float, unit: tuple[int, int, int], start: int, F: int) -> _Cand:
    return _Cand(cost, s.clip, unit, start, start / s.rate, (start + F - 1) / s.rate)


def search_library(
    drawing: DrawnSequence,
    clips: Sequence[LibraryClip],
    *,
    top: int = 5,
    per_clip: int = 1,
    azimuths: int = SEARCH_AZIMUTHS,
    elevations: Sequence[float] = SEARCH_ELEVATIONS,
    mirror: bool = True,
    band: float = SEARCH_BAND,
    scales: Sequence[float] = SEARCH_SCALES,
    refine: bool = True,
    prune: bool = True,
) -> SearchResult:
    """Rank the segments of ``clips`` that best match ``drawing`` (see the module docstring).

    Parameters
    ----------
    drawing : the drawn sequence (its markers, pixels, NaN where missing, and fps).
    clips : the library (``celproxy.io.library.load_library(...).clips``).
    top : how many matches to return.
    per_clip : at most this many (non-overlapping) segments of one clip among them.
    azimuths, elevations : the coarse view grid. mirror : also try the swapped left/right labelling.
    band : Sakoe-Chiba band, a fraction of the drawing's frames. scales : time scales tried.
    refine : refine the kept candidates' views and starts and re-rank them by the refined cost
        (False: report the coarse search as it is).
    prune : False runs the brute force (a DTW at every candidate, no lower bound): the baseline.

    Returns
    -------
    SearchResult, matches best first.

    Raises
    ------
    InputError
        When the drawing has too few markers or frames, or no clip can be compared with it.
    """
    if top < 1 or per_clip < 1:
        raise InputError(f"top and per_clip must be at least 1, got {top} and {per_clip}", field="top")
    if not clips:
        raise InputError("the library has no clips", field="library")
    if not scales or any(not (sc > 0) for sc in scales):
        raise InputError(f"time scales must be positive, got {tuple(scales)}", field="scales")
    notes: list[str] = []
    visible = ~np.isnan(drawing.points[..., 0])
    drawn_names = tuple(drawing.markers[c] for c in feature_columns(visible))
    if len(drawn_names) < MIN_MARKERS:
        raise InputError(f"the drawing has only {len(drawn_names)} marker(s) drawn in at least half of its frames drawn; "
                         f"the search needs {MIN_MARKERS} or more", field="markers")
    q_rate = min(float(drawing.fps), SEARCH_MAX_RATE)
    F = drawing.points.shape[0]
    if drawing.fps > q_rate:
        F = int(np.floor((F - 1) / drawing.fps * q_rate)) + 1
    if F < 2:
        raise InputError("the drawing needs at least 2 frames to be searched for", field="frames")
    r = int(min(max(round(band * F), SEARCH_MIN_BAND), F - 1))
    views = search_views(azimuths, elevations)
    rot = np.stack([view_rotation(az, el)[:2] for az, el in views])  # (V, 2, 3)
    gram = np.einsum("vdi,vdj->vij", rot, rot).reshape(-1, 9)  # RᵀR per view
    V = len(views)
    toplist = _TopList(top + (REFINE_EXTRA if refine else 0), per_clip)

    # the clips, grouped by the markers they share with the drawing (one group when the rigs agree),
    # at every time scale that fits the drawing in (a series)
    queries: dict[tuple[str, ...], _Query] = {}
    series: list[_Series] = []
    for i, clip in enumerate(clips):
        shared = tuple(n for n in drawn_names if n in clip.names)
        if len(shared) < MIN_MARKERS:
            notes.append(f"{clip.name}: shares only {len(shared)} marker(s) with the drawing; skipped")
            continue
        if shared not in queries:
            queries[shared] = _make_query(drawing, shared, q_rate, F, mirror, rot)
        pcols = [clip.names.index(n) for n in shared]
        fitted = False
        for scale in scales:
            rate = q_rate / scale
            n = max(int(np.floor((clip.markers.shape[0] - 1) / clip.rate * rate)) + 1, 1)  # as resample() makes it
            if n >= F:
                series.append(_Series(i, rate, n, queries[shared], pcols))
                fitted = True
        if not fitted:
            notes.append(f"{clip.name}: {clip.duration:.2f} s, shorter than the drawing at every time scale; skipped")
    if len(queries) > 1:
        notes.append(f"the clips' rigs differ: compared on {len(queries)} different sets of shared markers")
    if not series:
        raise InputError("no clip of the library can be compared with the drawing" + (f" ({notes[-1]})" if notes else ""),
                         field="library")
    L = max(len(q.labels) for q in queries.values())
    units = [(si, li, v) for si, s in enumerate(series) for li in range(len(s.query.labels)) for v in range(V)]
    n_cand = sum((series[si].n - F + 1) for si, _, _ in units)
    n_dtw = n_aband = n_units_pruned = 0
    points = _PointCache(clips, series)

    def unit_features(si: int, v: int) -> tuple[np.ndarray, np.ndarray]:
        pts, moment = points(si)
        rad = _radius(moment, gram[v:v + 1], series[si].query.K)[0]
        return pts, rad

    if not prune:
        for si, li, v in units:
            s = series[si]
            pts, rad = unit_features(si, v)
            feats = _view_features(pts, rad, rot[v])
            q = s.query.labels[li]
            for start in range(s.n - F + 1):
                d = _dtw(q, feats[start:start + F], r + 1)
                n_dtw += 1
                toplist.offer(_make_cand(s, d / s.query.norm, (si, li, v), start, F))
    else:
        lb0 = _unit_bounds(series, points, gram, V, L)
        flat = [(lb0[u], u) for u in units]
        flat.sort(key=lambda t: t[0])
        for k, (lb_unit, (si, li, v)) in enumerate(flat):
            if lb_unit >= toplist.thr:
                n_units_pruned += len(flat) - k
                break
            s = series[si]
            if lb_unit >= toplist.bound(s.clip):
                n_units_pruned += 1
                continue
            query = s.query
            K = query.K
            pts, rad = unit_features(si, v)
            g = (query.lifted[li, v] @ pts.reshape(s.n, 3 * K).T) / rad  # (F, N): q_i · c_j
            lbs = 2.0 * F * K - 2.0 * _diagonal_sums(_band_max(g, r), F) - _LB_SLACK * F * K
            lbn = np.sqrt(np.maximum(lbs, 0.0)) / query.norm
            live = np.flatnonzero(lbn < toplist.bound(s.clip))
            if live.size == 0:
                continue
            feats = _view_features(pts, rad, rot[v])
            q = query.labels[li]
            for start in live[np.argsort(lbn[live], kind="stable")]:
                bound = toplist.bound(s.clip)
                if lbn[start] >= bound:
                    break
                d = _dtw(q, feats[start:start + F], r + 1, bound * query.norm)
                n_dtw += 1
                if not math.isfinite(d):
                    n_aband += 1
                    continue
                toplist.offer(_make_cand(s, d / query.norm, (si, li, v), int(start), F))

    matches: list[PriorMatch] = []
    n_refined = 0
    for c in toplist.ranked():
        si, li, v = c.unit
        s = series[si]
        az, el, mirrored, cost, start = views[v][0], views[v][1], li == 1, c.cost, c.start
        if refine:
            az, el, li, cost, start = _refine(s, points(si), clips[c.clip], li, views[v], cost, c.start, r)
            mirrored = li == 1
            n_refined += 1
        times = np.array([start, start + F - 1]) / s.rate * clips[c.clip].rate  # index samples
        matches.append(_match(clips[c.clip], times, az, el, mirrored, cost, c.cost))
    matches.sort(key=lambda m: m.cost)
    matches = [replace(m, rank=k + 1) for k, m in enumerate(matches[:top])]
    stats = SearchStats(len({s.clip for s in series}), len(series), V * L, n_cand, n_dtw, n_aband,
                        len(units), n_units_pruned, n_refined)
    return SearchResult(tuple(matches), drawn_names, stats, tuple(notes))


def _match(clip: LibraryClip, times: np.ndarray, world_az: float, el: float, mirrored: bool, cost: float,
           search_cost: float) -> PriorMatch:
    """A match from the clip's matched index samples (fractional) and the view in its world."""
    lo, hi = clip.first_frame, clip.first_frame + clip.n_frames - 1
    first = min(max(int(np.floor(clip.file_frame(float(times.min())) + 1e-6)), lo), hi)
    last = min(max(int(np.ceil(clip.file_frame(float(times.max())) - 1e-6)), first), hi)
    # the heading at the first matched frame (the first that has one), as SynthOptions' views are given
    a = int(np.clip(np.rint(times.min()), 0, len(clip.facing) - 1))
    b = int(np.clip(np.ceil(times.max()), a, len(clip.facing) - 1))
    known = np.flatnonzero(np.isfinite(clip.facing[a:b + 1]))
    rel = None if known.size == 0 else wrap_degrees(world_az - float(clip.facing[a + known[0]]))
    return PriorMatch(0, clip.name, clip.path, first, last, rel, float(el), bool(mirrored), float(cost),
                      wrap_degrees(world_az), float(search_cost), float(clip.fps))


def _best_window(q: np.ndarray, pts: np.ndarray, R: np.ndarray, K: int, r: int, bound: float = math.inf,
                 ) -> tuple[float, int]:
    """The best banded-DTW window of the drawing's poses ``q`` (F, 2K) in centred markers ``pts``
    (N, K, 3) seen through R (2, 3), by the same bound as the search: (cost, start), or (bound, -1)."""
    F, N = q.shape[0], pts.shape[0]
    if N < F:
        return bound, -1
    norm = math.sqrt(F * K)
    moment = (pts.transpose(0, 2, 1) @ pts).reshape(-1, 9)
    rad = _radius(moment, (R.T @ R).reshape(1, 9), K)[0]
    lifted = (q.reshape(F, K, 2) @ R).reshape(F, 3 * K).astype(np.float32)
    g = (lifted @ pts.reshape(N, 3 * K).T) / rad
    lbn = np.sqrt(np.maximum(2.0 * F * K - 2.0 * _diagonal_sums(_band_max(g, r), F) - _LB_SLACK * F * K, 0.0)) / norm
    feats = None
    best = (bound, -1)
    for start in np.argsort(lbn, kind="stable"):
        if lbn[start] >= best[0]:
            break
        if feats is None:
            feats = _view_features(pts, rad, R)
        d = _dtw(q, feats[start:start + F], r + 1, best[0] * norm)
        if math.isfinite(d) and d / norm < best[0]:
            best = (d / norm, int(start))
    return best


def _refine(s: _Series, points: tuple[np.ndarray, np.ndarray], clip: LibraryClip, label: int,
            view: tuple[float, float], cost: float, start: int, r: int) -> tuple[float, float, int, float, int]:
    """A kept candidate at finer views: the same banded DTW, its start free within a margin.

    Views around the coarse one (:data:`REFINE_AZIMUTHS` × :data:`REFINE_ELEVATIONS`, then half the
    azimuth step around the best), with the candidate's labelling and, when the drawing has one, the
    other labelling around the mirrored azimuth ``2·heading + 180° − azimuth`` (the same picture with
    left and right swapped for a symmetric motion, half a cycle on: the margin reaches that far).
    Returns (world azimuth, elevation, labelling, cost, start).
    """
    query = s.query
    F, K = query.F, query.K
    margin = max(int(round(REFINE_MARGIN * F)), int(np.ceil(REFINE_SHIFT * s.rate)))
    a, b = max(start - margin, 0), min(start + F + margin, s.n)
    pts = points[0][a:b]
    az0, el0 = view
    seeds = [(az0, label)]
    if len(query.labels) > 1:
        i0, i1 = int(round(a / s.rate * clip.rate)), int(round(b / s.rate * clip.rate))
        heading = _circular_mean(np.asarray(clip.facing[i0:i1 + 1], dtype=float))
        seeds.append((az0 if heading is None else 2.0 * heading + 180.0 - az0, 1 - label))
    best = (cost, az0, el0, label, start)  # the coarse result stands unless a finer view beats it
    step = (REFINE_AZIMUTHS[1] - REFINE_AZIMUTHS[0]) / 2 if len(REFINE_AZIMUTHS) > 1 else 0.0
    for az_seed, li in seeds:
        q = query.labels[li]
        local = (math.inf, az_seed, el0)

        def try_view(az: float, el: float) -> None:
            nonlocal best, local
            c, st = _best_window(q, pts, view_rotation(az, el)[:2], K, r, best[0])
            if st >= 0 and c < local[0]:
                local = (c, az, el)
                if c < best[0]:
                    best = (c, az, el, li, a + st)

        for del_ in REFINE_ELEVATIONS:
            for daz in REFINE_AZIMUTHS:
                try_view(az_seed + daz, float(np.clip(el0 + del_, -60.0, 80.0)))
        if step and math.isfinite(local[0]):
            _, az1, el1 = local
            for daz in (-step, step):
                try_view(az1 + daz, el1)
    cost, az, el, li, start = best
    return wrap_degrees(az), el, li, cost, start
