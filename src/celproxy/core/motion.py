"""A motion: a skeleton animated by per-frame root translation and local joint rotations."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .markers import ResolvedProfile
from .skeleton import Skeleton

__all__ = ["Motion", "forward_kinematics", "is_reference_frame"]


def forward_kinematics(
    skeleton: Skeleton,
    root_translation: np.ndarray,
    rotations: np.ndarray,
    joint_translations: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """World positions and orientations of every joint, vectorised over frames.

    Parameters
    ----------
    skeleton : Skeleton
    root_translation : (F, 3) float, metres
        World position of the root joint.
    rotations : (F, J, 3, 3) float
        Local rotation of each joint relative to its parent (the root's is relative to the world).
    joint_translations : (F, J, 3) float, metres, optional
        Per-frame local translations that replace ``skeleton.offsets`` (joints with position channels).

    Returns
    -------
    positions : (F, J, 3) float, metres
    orientations : (F, J, 3, 3) float
    """
    F, J = rotations.shape[:2]
    pos = np.zeros((F, J, 3))
    ori = np.zeros((F, J, 3, 3))
    pos[:, 0] = root_translation
    ori[:, 0] = rotations[:, 0]
    offsets = skeleton.offsets
    for j in range(1, J):
        p = skeleton.parents[j]
        off = offsets[j] if joint_translations is None else joint_translations[:, j]
        pos[:, j] = pos[:, p] + np.einsum("fab,fb->fa", ori[:, p], np.broadcast_to(off, (F, 3)))
        ori[:, j] = ori[:, p] @ rotations[:, j]
    return pos, ori


@dataclass(frozen=True, eq=False)
class Motion:
    """A motion-capture clip in world coordinates (right-handed, Y up, metres).

    Attributes
    ----------
    fps : float
        Frames per second (1 / the BVH frame time).
    skeleton : Skeleton
    root_translation : (F, 3) float, metres
    rotations : (F, J, 3, 3) float
        Local joint rotations (end sites: identity).
    joint_translations : (F, J, 3) float or None
        Per-frame local translations replacing the rest offsets, for rigs that animate them.
    """

    fps: float
    skeleton: Skeleton
    root_translation: np.ndarray
    rotations: np.ndarray
    joint_translations: np.ndarray | None = None

    def __post_init__(self) -> None:
        F = np.asarray(self.root_translation).shape[0]
        J = self.skeleton.n_joints
        rt = np.asarray(self.root_translation, dtype=float)
        rot = np.asarray(self.rotations, dtype=float)
        if rt.shape != (F, 3) or rot.shape != (F, J, 3, 3):
            raise ValueError(
                f"Motion: expected root_translation (F, 3) and rotations (F, {J}, 3, 3); "
                f"got {rt.shape} and {rot.shape}"
            )
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise ValueError(f"Motion: fps must be positive, got {self.fps}")
        jt = self.joint_translations
        if jt is not None:
            jt = np.asarray(jt, dtype=float)
            if jt.shape != (F, J, 3):
                raise ValueError(f"Motion: joint_translations must be (F, {J}, 3), got {jt.shape}")
            jt.setflags(write=False)
        for a in (rt, rot):
            a.setflags(write=False)
        object.__setattr__(self, "root_translation", rt)
        object.__setattr__(self, "rotations", rot)
        object.__setattr__(self, "joint_translations", jt)
        object.__setattr__(self, "_fk", None)

    @property
    def n_frames(self) -> int:
        return self.root_translation.shape[0]

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the end of the last (frames / fps)."""
        return self.n_frames / self.fps

    def _forward(self) -> tuple[np.ndarray, np.ndarray]:
        if self._fk is None or self._fk[1] is None:
            pos, ori = forward_kinematics(
                self.skeleton, self.root_translation, self.rotations, self.joint_translations
            )
            pos.setflags(write=False)
            ori.setflags(write=False)
            object.__setattr__(self, "_fk", (pos, ori))
        return self._fk

    def with_positions(self, positions: np.ndarray) -> Motion:
        """This motion, its joints' world positions (F, J, 3) given, as :func:`forward_kinematics`
        would compute them (for a caller that computed them on the way, such as the level-3 joint
        angles: at 20,000 frames a second pass costs 0.2 s); the orientations are computed when asked."""
        if positions.shape != (self.n_frames, self.skeleton.n_joints, 3):
            raise ValueError("joint positions of another shape than the motion's")
        positions.setflags(write=False)
        object.__setattr__(self, "_fk", (positions, None))
        return self

    def known_positions(self) -> np.ndarray | None:
        """The joints' world positions (F, J, 3) where already computed or given, else None (computes
        nothing)."""
        return None if self._fk is None else self._fk[0]

    def joint_positions(self) -> np.ndarray:
        """(F, J, 3) float, metres: world position of every joint (cached)."""
        return self._fk[0] if self._fk is not None else self._forward()[0]

    def joint_orientations(self) -> np.ndarray:
        """(F, J, 3, 3) float: world orientation of every joint (cached)."""
        return self._forward()[1]

    def markers(self, profile: ResolvedProfile) -> np.ndarray:
        """(F, M, 3) float, metres: canonical marker positions, in ``profile.markers`` order."""
        return self.joint_positions()[:, list(profile.joints)]

    def scaled(self, factor: float) -> Motion:
        """The same motion performed by a figure ``factor`` times the size: every length (the rest offsets,
        the root's path, any animated translations) times ``factor``, the rotations kept; its joints'
        positions are this motion's times ``factor``."""
        jt = None if self.joint_translations is None else self.joint_translations * factor
        out = Motion(self.fps, replace(self.skeleton, offsets=self.skeleton.offsets * factor),
                     self.root_translation * factor, self.rotations, jt)
        known = self.known_positions()
        return out if known is None else out.with_positions(known * factor)

    def slice(self, start: int, stop: int | None = None, step: int = 1) -> Motion:
        """Frames ``start:stop:step`` as a new motion (fps divided by ``step``)."""
        sl = slice(start, stop, step)
        jt = None if self.joint_translations is None else self.joint_translations[sl]
        return Motion(self.fps / step, self.skeleton, self.root_translation[sl], self.rotations[sl], jt)


#: Frame 0 is taken for a reference (bind or T-) pose when markers move between frames 0 and 1 by
#: more than this many times the clip's median frame-to-frame motion, and by at least
#: :data:`REFERENCE_JUMP_MIN` metres.
REFERENCE_JUMP_FACTOR: float = 10.0
REFERENCE_JUMP_MIN: float = 0.1


def is_reference_frame(positions: np.ndarray) -> bool:
    """Whether frame 0 of a clip is a reference pose rather than part of the motion.

    Many exports put a T-pose or bind pose in frame 0, often at the origin (CMU cgspeed 12_01, the
    CMU-on-CC_Base 07_03): the motion jumps from it to frame 1.

    positions : (F, J, 3) float, metres (joints or markers)
    """
    if positions.shape[0] < 3:
        return False
    step = np.linalg.norm(np.diff(positions, axis=0), axis=-1).max(axis=1)  # (F-1,) largest joint move
    first, rest = step[0], np.median(step[1:])
    return bool(first > REFERENCE_JUMP_MIN and first > REFERENCE_JUMP_FACTOR * max(rest, 1e-6))


_SIDE_TOKENS = (("Left", "Right"), ("left", "right"), ("LEFT", "RIGHT"), ("L", "R"), ("l", "r"))


def _swap_side(name: str) -> str:
    """A joint name with its side token swapped (``LeftArm`` ↔ ``RightArm``, ``Hand_L`` ↔ ``Hand_R``,
    ``upperarm_l`` ↔ ``upperarm_r``, ``DEF-thigh.L`` ↔ ``DEF-thigh.R``, ``Bip01 L Foot`` ↔ ``Bip01 R Foot``);
    a central joint is returned as it is. Long tokens anywhere; one-letter tokens only between
    separators or at the name's ends, so ``Spine`` or ``Neck`` stay."""
    import re

    for a, b in _SIDE_TOKENS[:3]:
        if a in name or b in name:
            return re.sub(f"{a}|{b}", lambda m: b if m.group(0) == a else a, name)
    for a, b in _SIDE_TOKENS[3:]:
        pat = rf"(?:(?<=[\s_.:\-])|^)({a}|{b})(?=[\s_.:\-]|$)"
        if re.search(pat, name):
            return re.sub(pat, lambda m: b if m.group(1) == a else a, name)
    # a leading L or R before a capital: cgspeed's LHipJoint, RThumb
    m = re.match(r"^([LR])(?=[A-Z])", name)
    if m:
        return ("R" if m.group(1) == "L" else "L") + name[1:]
    return name


def mirror_pairs(skeleton: Skeleton) -> np.ndarray | None:
    """For every joint the index of its left/right twin (itself when central), or None when the
    hierarchy is not symmetric under that pairing (a twin missing, or twins whose parents are not twins)."""
    idx = {n: i for i, n in enumerate(skeleton.names)}
    pairs = np.array([idx.get(_swap_side(n), -1) for n in skeleton.names])
    if (pairs < 0).any():
        return None
    par = skeleton.parents
    for j in range(len(pairs)):
        pj = par[pairs[j]]
        if (par[j] < 0) != (pj < 0) or (par[j] >= 0 and pairs[par[j]] != pj):
            return None
    return pairs


def mirror_motion(motion: Motion) -> tuple[Motion, bool]:
    """The motion mirrored geometrically: reflected across the vertical plane x = 0, every left joint
    animated as its right twin (and back), so that FK gives x'_j = S x_{twin(j)} with S = diag(−1, 1, 1).

    The skeleton's offsets become S · offset_{twin}, the local rotations S R_{twin} S, the root S · root.
    Returns (the motion, True), or, when the rig's left and right joints cannot be paired by name
    (:func:`mirror_pairs`), (the motion reflected with every joint its own twin, False): its geometry
    is the mirrored performance's, but a joint named left then moves on the right.
    """
    sk = motion.skeleton
    pairs = mirror_pairs(sk)
    paired = pairs is not None and bool((pairs != np.arange(sk.n_joints)).any())
    if not paired:
        pairs = np.arange(sk.n_joints)
    S = np.diag([-1.0, 1.0, 1.0])
    skel = Skeleton(sk.names, sk.parents, sk.offsets[pairs] @ S, sk.end_sites[pairs])
    rot = S @ motion.rotations[:, pairs] @ S
    jt = None if motion.joint_translations is None else motion.joint_translations[:, pairs] @ S
    return Motion(motion.fps, skel, motion.root_translation @ S, rot, jt), paired
