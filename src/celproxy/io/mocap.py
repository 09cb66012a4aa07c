"""A motion-capture clip as celproxy uses it: the motion, what was found on load, and its markers."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..core.markers import ResolvedProfile, detect_profile
from ..core.motion import Motion, is_reference_frame
from ..errors import InputError
from .bvh import BvhInfo, read_bvh
from .jsonfile import load_json

__all__ = ["MocapClip", "read_clip", "read_markers_map"]


@dataclass(frozen=True, eq=False)
class MocapClip:
    """A BVH clip with its rig's marker profile resolved.

    ``first_frame`` is the file frame that ``motion``'s frame 0 is (1 when the file's frame 0 was a
    reference pose and was dropped).
    """

    motion: Motion
    info: BvhInfo
    profile: ResolvedProfile
    first_frame: int = 0

    @property
    def name(self) -> str:
        return Path(self.info.source).name

    def markers(self) -> np.ndarray:
        """(F, M, 3) float, metres: the canonical markers in ``profile.markers`` order."""
        return self.motion.markers(self.profile)


def read_markers_map(path: str | os.PathLike) -> dict[str, str]:
    """Read a ``--markers-map`` file: JSON or YAML ``{marker: joint name}``."""
    p = Path(path)
    if p.suffix.lower() in (".yaml", ".yml"):
        if not p.exists():
            raise InputError("file does not exist", source=str(path))
        try:
            doc = yaml.safe_load(p.read_text(encoding="utf-8"))
        except yaml.YAMLError as exc:
            line = getattr(getattr(exc, "problem_mark", None), "line", None)
            raise InputError("malformed YAML", source=str(path), line=None if line is None else line + 1) from None
    else:
        doc = load_json(path)
    if not isinstance(doc, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in doc.items()):
        raise InputError("expected an object {canonical marker: joint name}", source=str(path))
    return dict(doc)


def read_clip(
    path: str | os.PathLike,
    *,
    markers_map: str | os.PathLike | dict[str, str] | None = None,
    units: str = "auto",
    up: str = "auto",
    drop_reference_frame: bool = True,
) -> MocapClip:
    """Read a BVH clip and map its rig onto the canonical markers (profiles chosen from joint names).

    With ``drop_reference_frame``, a frame 0 that is a T-pose or bind pose (the motion jumps from it
    to frame 1, see :func:`~celproxy.core.motion.is_reference_frame`) is left out.
    """
    mapping = read_markers_map(markers_map) if isinstance(markers_map, (str, os.PathLike)) else markers_map
    motion, info = read_bvh(path, units=units, up=up, markers_map=mapping)
    profile = detect_profile(motion.skeleton.names, override=mapping, source=str(path))
    first = 0
    if drop_reference_frame and is_reference_frame(motion.markers(profile)):
        motion, first = motion.slice(1), 1
    return MocapClip(motion, info, profile, first)
