"""Markers suggested between keyframes: the drawn keyframes interpolated, the fitted prior's projection
displaced onto them, and the prior's suggestion refined by tracking in the images (``celproxy
propagate``; arrays only, no files).

- **interpolated**: per marker, linear between the keyframes that show it (held before the first and
  after the last). The baseline every other method is measured against.
- **prior**: the projection of the prior fitted to the keyframes, p(f), plus the keyframes' offsets
  d(k) = x(k) − p(k) interpolated linearly in between (motion displacement mapping, Witkin & Popović
  1995): exact on the keyframes, and between them the prior's own motion (a leg's arc, not a chord).
- **tracked**: pyramidal Lucas–Kanade (OpenCV) from the keyframe before and the keyframe after, each
  started at the prior's suggestion; kept where the forward–backward check holds and the track stays
  within a gate of the prior's suggestion (the prior says where the marker can be). Where both
  keyframes track, the two are blended by time; a marker no track keeps stays the prior's.

Per marker, the keyframes weigh the prior against interpolation: each inner keyframe is predicted from
the keyframes on either side by both (:func:`leave_one_out`). A marker the prior predicts worse is
interpolated (the prior's motion does not fit it: another activity, or a bad fit); elsewhere the two are
fused by inverse variance (their left-out errors), and a track is fused with that suggestion the same way
against the tracker's own expected error (:attr:`~celproxy.config.SuggestSettings.track_px`): with dense
keyframes the suggestion stays nearly as it is, with sparse ones the track takes over.

Confidence (0 to 1) of each suggestion: for the prior, how much the keyframe offsets around it differ
(``exp(−|d(k₁) − d(k₂)| / c)``, c = :attr:`~celproxy.config.SuggestSettings.confidence_px`); for a
track, how well the two tracks (or the track and the prior) agree; interpolated suggestions take how
far the marker moves between its keyframes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..config import SUGGEST_SETTINGS, SuggestSettings
from ..core.drawing import SUGGESTION_SOURCES

__all__ = ["interpolate_keys", "displace_prior", "leave_one_out", "track_from_keys", "suggest_markers", "MarkerSuggestions",
           "METHODS"]

#: The methods of :func:`suggest_markers`, each adding to the one before.
METHODS: tuple[str, ...] = ("interpolation", "prior", "prior+tracking")
INTERPOLATED, PRIOR, TRACKED = (SUGGESTION_SOURCES.index(s) for s in ("interpolated", "prior", "tracked"))


@dataclass(frozen=True, eq=False)
class MarkerSuggestions:
    """points (F, M, 2) pixels (NaN where nothing could be suggested), source (F, M) codes of
    :data:`~celproxy.core.drawing.SUGGESTION_SOURCES`, confidence (F, M) in [0, 1]. Keyframes hold
    the drawn points with source 0."""

    points: np.ndarray
    source: np.ndarray
    confidence: np.ndarray


def _bracket(F: int, known: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each frame, the known frames before and after it (the nearest one at the ends) and the
    weight of the one after: lo, hi (F,) int, w (F,) float. ``known``: sorted frame indices, ≥ 1."""
    f = np.arange(F)
    pos = np.searchsorted(known, f, side="right")
    lo = known[np.clip(pos - 1, 0, len(known) - 1)]
    hi = known[np.clip(pos, 0, len(known) - 1)]
    lo = np.where(f < known[0], known[0], lo)
    span = hi - lo
    w = np.where(span > 0, (f - lo) / np.maximum(span, 1), 0.0)
    return lo, hi, w


def _per_marker(values: np.ndarray, keys_drawn: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear interpolation of values (F, M, 2) from the frames where ``keys_drawn`` (F, M) holds, per
    marker; also the values at the bracketing keyframes (lo, hi: (F, M, 2)). NaN for a marker with none."""
    F, M = keys_drawn.shape
    out = np.full(values.shape, np.nan)
    lo_v, hi_v = np.full(values.shape, np.nan), np.full(values.shape, np.nan)
    for m in range(M):
        known = np.flatnonzero(keys_drawn[:, m])
        if known.size == 0:
            continue
        lo, hi, w = _bracket(F, known)
        lo_v[:, m], hi_v[:, m] = values[lo, m], values[hi, m]
        out[:, m] = (1 - w)[:, None] * values[lo, m] + w[:, None] * values[hi, m]
    return out, lo_v, hi_v


def interpolate_keys(drawn: np.ndarray, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """drawn (F, M, 2) px, NaN where not drawn; keys (F,) bool, the keyframes. Returns the markers
    linearly interpolated between the keyframes that show each (F, M, 2), and how far each moves between
    those two keyframes (F, M) px (0 on the keyframes)."""
    on = keys[:, None] & np.isfinite(drawn[..., 0])
    x, lo, hi = _per_marker(np.where(on[..., None], drawn, 0.0), on)
    return x, np.where(on, 0.0, np.linalg.norm(hi - lo, axis=-1))


def displace_prior(prior_px: np.ndarray, drawn: np.ndarray, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The prior's projection (F, M, 2) px displaced onto the keyframes: p(f) + the keyframe offsets
    x(k) − p(k) interpolated. Returns it and the change of offset between the bracketing keyframes
    (F, M) px. NaN where the prior or the marker's keyframes are missing."""
    on = keys[:, None] & np.isfinite(drawn[..., 0]) & np.isfinite(prior_px[..., 0])
    d, lo, hi = _per_marker(np.where(on[..., None], drawn - prior_px, 0.0), on)
    return prior_px + d, np.where(on, 0.0, np.linalg.norm(hi - lo, axis=-1))


def _lk(a: np.ndarray, b: np.ndarray, pa: np.ndarray, guess: np.ndarray, s: SuggestSettings) -> tuple[np.ndarray, np.ndarray]:
    """Track points pa (N, 2) from image a to image b (uint8), started at ``guess``; returns the tracks
    (N, 2) and their forward–backward error (N,) px (inf where OpenCV lost them)."""
    import cv2  # OpenCV's pyramidal Lucas–Kanade: the maintained implementation

    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, s.lk_iterations, 0.01)
    kw = dict(winSize=(s.lk_window, s.lk_window), maxLevel=s.lk_levels, criteria=crit,
              flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
    p0 = pa.astype(np.float32).reshape(-1, 1, 2)
    p1, st1, _ = cv2.calcOpticalFlowPyrLK(a, b, p0, guess.astype(np.float32).reshape(-1, 1, 2).copy(), **kw)
    back, st2, _ = cv2.calcOpticalFlowPyrLK(b, a, p1, p0.copy(), **kw)
    fb = np.linalg.norm(back.reshape(-1, 2) - pa, axis=-1)
    ok = (st1.ravel() == 1) & (st2.ravel() == 1) & np.isfinite(fb)
    return p1.reshape(-1, 2).astype(float), np.where(ok, fb, np.inf)


def track_from_keys(image: Callable[[int], np.ndarray | None], drawn: np.ndarray, keys: np.ndarray,
                    guess: np.ndarray, image_size: tuple[int, int],
                    settings: SuggestSettings = SUGGEST_SETTINGS, gate_px: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each non-key frame's markers tracked from the keyframe before and the one after.

    image(f) → (H, W) uint8 grayscale, or None where the frame has no image; drawn (F, M, 2) px; keys
    (F,) bool; guess (F, M, 2) px, where each track starts (the suggestion before tracking); gate_px (M,) how
    far a track may leave it (default and at most ``gate_fraction`` of the image diagonal). Returns the
    tracks (F, M, 2) px (NaN where none was kept) and their confidence (F, M).
    """
    F, M = drawn.shape[:2]
    key_idx = np.flatnonzero(keys)
    gate = np.full(M, settings.gate_fraction * float(np.hypot(*image_size)))
    if gate_px is not None:
        gate = np.minimum(gate, np.where(np.isfinite(gate_px), gate_px, gate))
    out = np.full((F, M, 2), np.nan)
    conf = np.zeros((F, M))
    cache: dict[int, np.ndarray | None] = {}

    def img(f):
        if f not in cache:
            cache[f] = image(f)
        return cache[f]

    for f in np.flatnonzero(~keys):
        tracks, weights = [], []
        for k in (key_idx[key_idx < f][-1:], key_idx[key_idx > f][:1]):
            if k.size == 0:
                continue
            k = int(k[0])
            a, b = img(k), img(f)
            m = np.isfinite(drawn[k, :, 0]) & np.isfinite(guess[f, :, 0])
            if a is None or b is None or not m.any():
                continue
            t = np.full((M, 2), np.nan)
            fb = np.full(M, np.inf)
            t[m], fb[m] = _lk(a, b, drawn[k, m], guess[f, m], settings)
            good = (fb <= settings.forward_backward_px) & (np.linalg.norm(t - guess[f], axis=-1) <= gate)
            tracks.append(np.where(good[:, None], t, np.nan))
            weights.append(1.0 / abs(f - k))
        if not tracks:
            continue
        T = np.stack(tracks)  # (n, M, 2), n = 1 or 2
        Wt = np.array(weights)[:, None] * np.isfinite(T[..., 0])
        has = Wt.sum(axis=0) > 0
        blend = np.nansum(T * Wt[..., None], axis=0) / np.maximum(Wt.sum(axis=0), 1e-12)[:, None]
        out[f, has] = blend[has]
        spread = np.linalg.norm(blend - guess[f], axis=-1)
        if len(tracks) == 2:  # where both keyframes' tracks hold, their disagreement
            both = np.isfinite(T[0, :, 0]) & np.isfinite(T[1, :, 0])
            spread = np.where(both, np.linalg.norm(T[0] - T[1], axis=-1), spread)
        conf[f, has] = np.exp(-spread[has] / settings.confidence_px)
    return out, conf


def leave_one_out(drawn: np.ndarray, keys: np.ndarray, prior_px: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """How well interpolation and the displaced prior predict each marker's inner keyframes from the
    keyframes on either side (each left out in turn): RMS errors (M,) px of both (NaN where a marker has
    fewer than three keyframes, or no prior)."""
    F, M = drawn.shape[:2]
    e_int, e_pri = np.full(M, np.nan), np.full(M, np.nan)
    for m in range(M):
        k = np.flatnonzero(keys & np.isfinite(drawn[:, m, 0]))
        if len(k) < 3:
            continue
        a, b, c = k[:-2], k[1:-1], k[2:]
        w = ((b - a) / (c - a))[:, None]
        x = drawn[:, m]
        e_int[m] = np.sqrt(np.mean(np.sum(((1 - w) * x[a] + w * x[c] - x[b]) ** 2, axis=-1)))
        if prior_px is not None and np.isfinite(prior_px[k, m, 0]).all():
            d = x - prior_px[:, m]
            guess = prior_px[b, m] + (1 - w) * d[a] + w * d[c]
            e_pri[m] = np.sqrt(np.mean(np.sum((guess - x[b]) ** 2, axis=-1)))
    return e_int, e_pri


def suggest_markers(drawn: np.ndarray, keys: np.ndarray, *, prior_px: np.ndarray | None = None,
                    image: Callable[[int], np.ndarray | None] | None = None, image_size: Sequence[int] = (1, 1),
                    method: str = "prior+tracking", settings: SuggestSettings = SUGGEST_SETTINGS) -> MarkerSuggestions:
    """The suggested markers of every frame that is not a keyframe (and of the keyframes' missing markers).

    drawn : (F, M, 2) px, NaN where not drawn (only the keyframes' points are used); keys : (F,) bool.
    prior_px : (F, M, 2) px, the fitted prior's projection (NaN for markers it lacks), needed by
    ``prior`` and ``prior+tracking``; image(f) : a frame's grayscale image (uint8) for tracking.
    method : one of :data:`METHODS`. A marker the prior lacks is interpolated; where tracking keeps
    nothing, the prior's suggestion stays.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    c = settings.confidence_px
    x, moved = interpolate_keys(drawn, keys)
    source = np.where(np.isfinite(x[..., 0]), INTERPOLATED, 0)
    conf = np.exp(-moved / (4 * c))
    if method != "interpolation":
        if prior_px is None:
            raise ValueError(f"method {method!r} needs the prior's projection")
        xp, change = displace_prior(prior_px, drawn, keys)
        e_int, e_pri = leave_one_out(drawn, keys, prior_px)
        worse = e_pri > e_int  # the keyframes left out say interpolation predicts this marker better
        use = np.isfinite(xp[..., 0]) & ~worse[None, :]
        e_base = np.where(worse, e_int, e_pri)
        # where the prior is used, it is fused with interpolation by inverse variance (their left-out
        # errors): the two err differently, so the blend beats either where both are close
        # (with fewer than three keyframes there is no left-out error: the prior is taken as it is)
        known = np.isfinite(e_int) & np.isfinite(e_pri)
        vi, vp = (np.where(known, e, 1.0) ** 2 for e in (e_int, e_pri))
        wp = np.where(known, vi / np.maximum(vi + vp, 1e-12), 1.0)[None, :, None]
        e_base = np.where(worse, e_int, np.where(known, np.sqrt(vi * vp / np.maximum(vi + vp, 1e-12)), np.nan))
        xp = np.where(np.isfinite(x), wp * xp + (1 - wp) * x, xp)
        x = np.where(use[..., None], xp, x)
        source = np.where(use, PRIOR, source)
        conf = np.where(use, np.exp(-change / c), conf)
        if method == "prior+tracking" and image is not None:
            # a track may move the suggestion by about as much as the suggestion is expected to be off
            gate = np.maximum(settings.gate_min_px, settings.gate_loo * e_base)
            xt, ct = track_from_keys(image, drawn, keys, x, tuple(image_size), settings, gate)
            got = np.isfinite(xt[..., 0])
            # fused by inverse variance: the suggestion's expected error (its left-out keyframes') against
            # the tracker's (track_px): dense keyframes keep the suggestion, sparse ones the track
            vb = np.where(np.isfinite(e_base), e_base, 0.0)[None, :, None] ** 2
            wt = np.where(np.isfinite(e_base)[None, :, None], vb / (vb + settings.track_px ** 2), 1.0)  # unknown: the track
            x = np.where(got[..., None], wt * np.nan_to_num(xt) + (1 - wt) * x, x)
            source = np.where(got, TRACKED, source)
            conf = np.where(got, np.maximum(ct, conf), conf)
    on = keys[:, None] & np.isfinite(drawn[..., 0])
    x = np.where(on[..., None], drawn, x)
    source = np.where(on, 0, source)
    conf = np.where(on, 1.0, np.where(source > 0, conf, 0.0))
    return MarkerSuggestions(x, source.astype(np.int8), conf)
