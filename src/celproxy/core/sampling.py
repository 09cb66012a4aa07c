"""Sampling an array of frames at fractional frames: one linear interpolation for every sequence."""

from __future__ import annotations

import numpy as np

__all__ = ["frame_weights", "sample_frames"]


def frame_weights(frames: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For fractional ``frames`` (F,) of an n-frame sequence (clamped to [0, n − 1]): the frames below
    and above (F,) int and the weight (F,) of the one above.

    >>> [a.tolist() for a in frame_weights(np.array([0.25, 2.0, 9.0]), 3)]
    [[0, 2, 2], [1, 2, 2], [0.25, 0.0, 0.0]]
    """
    t = np.clip(np.asarray(frames, float), 0, n - 1)
    lo = np.floor(t).astype(int)
    hi = np.minimum(lo + 1, n - 1)
    return lo, hi, t - lo


def sample_frames(values: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """``values`` (N, ...) at fractional ``frames`` (F,), linear between frames and held at the ends:
    (F, ...).

    >>> sample_frames(np.array([[0.0], [10.0]]), np.array([0.5, 3.0])).tolist()
    [[5.0], [10.0]]
    """
    values = np.asarray(values)
    lo, hi, w = frame_weights(frames, values.shape[0])
    w = w.reshape((-1,) + (1,) * (values.ndim - 1))
    return (1 - w) * values[lo] + w * values[hi]
