"""A motion-capture clip as celproxy uses it: the motion, what was found on load, and its markers."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..core.motion import Motion, is_reference_frame
from ..core.rigs import RigMatch, match_rig, rest_positions
from ..core.units import up_axis_rotation
from ..errors import InputError
from .bvh import BvhInfo, read_bvh
from .jsonfile import load_json

__all__ = ["MocapClip", "read_clip", "read_markers_map", "match_motion_rig"]


@dataclass(frozen=True, eq=False)
class MocapClip:
    """A BVH clip with its rig matched onto the canonical markers (``profile``: a
    :class:`~celproxy.core.rigs.RigMatch`, with how each marker was found and any doubts).

    ``first_frame`` is the file frame that ``motion``'s frame 0 is (1 when the file's frame 0 was a
    reference pose and was dropped).
    """

    motion: Motion
    info: BvhInfo
    profile: RigMatch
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


def match_motion_rig(
    motion: Motion, info: BvhInfo, override: dict[str, str] | None = None, *, source: str | None = None
) -> RigMatch:
    """Match a loaded clip's rig (:func:`~celproxy.core.rigs.match_rig`): its names, its rest pose and
    its first frame, both turned Y up as the motion is."""
    skel = motion.skeleton
    C = up_axis_rotation(info.up_axis)
    rest = rest_positions(skel.parents, skel.offsets) @ C.T
    poses = np.stack([rest, motion.joint_positions()[0]])
    return match_rig(skel.names, skel.parents, poses, override, end_sites=skel.end_sites,
                     up=np.array([0.0, 1.0, 0.0]), source=source)


def read_clip(
    path: str | os.PathLike,
    *,
    markers_map: str | os.PathLike | dict[str, str] | None = None,
    units: str = "auto",
    up: str = "auto",
    drop_reference_frame: bool = True,
) -> MocapClip:
    """Read a BVH clip and map its rig onto the canonical markers (:func:`match_motion_rig`: known
    profiles, name rules for any humanoid naming, the skeleton's structure; ``markers_map`` overrides).

    With ``drop_reference_frame``, a frame 0 that is a T-pose or bind pose (the motion jumps from it
    to frame 1, see :func:`~celproxy.core.motion.is_reference_frame`) is left out.
    """
    mapping = read_markers_map(markers_map) if isinstance(markers_map, (str, os.PathLike)) else markers_map
    motion, info = read_bvh(path, units=units, up=up, markers_map=mapping)
    profile = match_motion_rig(motion, info, mapping, source=str(path))
    first = 0
    if drop_reference_frame and is_reference_frame(motion.markers(profile)):
        motion, first = motion.slice(1), 1
    return MocapClip(motion, info, profile, first)
