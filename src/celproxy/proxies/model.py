"""The proxies as data: what the solves produce and what the exporters write."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.camera import Camera

__all__ = ["Volume", "Sphere", "Proxy"]


@dataclass(frozen=True, eq=False)
class Volume:
    """A tapered cylinder along a limb (paper §3.4.2).

    name : limb name (``l_forearm``); start, end : its markers (``l_elbow``, ``l_wrist``).
    radius : (F, 2) float, metres — r₁ at ``start``, r₂ at ``end``, per frame (NaN where unknown).
    source : (F,) str — where the radii came from: ``"box"`` (the drawing's quadrilateral),
        ``"scan"`` (found in the image), ``"borrowed"`` (one end found in the image, the other borrowed
        from it), ``"interpolated"`` (over time, from other frames) or ``"default"``.
    """

    name: str
    start: str
    end: str
    radius: np.ndarray
    source: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class Sphere:
    """A sphere at a joint with its limb's radius: marker name, radius (F,) metres."""

    marker: str
    radius: np.ndarray


@dataclass(frozen=True, eq=False)
class Proxy:
    """Everything ``celproxy solve`` produces for one drawn sequence.

    markers : (M,) marker names. fps : drawing frame rate. image_size : (w, h) pixels.
    camera : per-frame camera (F frames), OpenCV conventions.
    points : (F, M, 3) float, world metres (Y up): the attachment points; NaN where not solved.
    filled : (F, M) bool: True where the marker was not drawn and its point comes from the prior and
        the smoothness term alone.
    prior_frames : (F,) int: the prior's frame per drawn frame.
    volumes, spheres : the collision volumes (empty when level 2 did not run).
    skeleton : file name of the level-3 BVH, when it ran.
    """

    markers: tuple[str, ...]
    fps: float
    image_size: tuple[int, int]
    camera: Camera
    points: np.ndarray
    filled: np.ndarray
    prior_frames: np.ndarray
    volumes: tuple[Volume, ...] = ()
    spheres: tuple[Sphere, ...] = ()
    skeleton: str | None = None
    extras: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return self.points.shape[0]

    def point(self, marker: str) -> np.ndarray:
        """(F, 3) trajectory of one marker."""
        return self.points[:, self.markers.index(marker)]
