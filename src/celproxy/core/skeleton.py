"""The skeleton: joint names, a ``parents`` array and rest offsets (metres)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Skeleton"]


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint hierarchy.

    Attributes
    ----------
    names : tuple of str, (J,)
        Joint names, unique. End sites are joints too (named ``<parent>_end``).
    parents : (J,) int
        Index of each joint's parent, -1 for the root. Parents come before children.
    offsets : (J, 3) float, metres
        Rest translation of each joint from its parent, in the parent's frame.
    end_sites : (J,) bool
        True for end sites: leaves that carry no rotation of their own.
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    end_sites: np.ndarray

    def __post_init__(self) -> None:
        parents = np.asarray(self.parents, dtype=np.int64)
        offsets = np.asarray(self.offsets, dtype=float)
        ends = np.asarray(self.end_sites, dtype=bool)
        J = len(self.names)
        if parents.shape != (J,) or offsets.shape != (J, 3) or ends.shape != (J,):
            raise ValueError(
                f"Skeleton arrays must be (J,), (J, 3), (J,) with J={J}; got parents {parents.shape}, "
                f"offsets {offsets.shape}, end_sites {ends.shape}"
            )
        if J == 0 or parents[0] != -1:
            raise ValueError("Skeleton: joint 0 must be the root (parent -1)")
        if np.any(parents[1:] >= np.arange(1, J)) or np.any(parents[1:] < 0):
            raise ValueError("Skeleton: every non-root joint's parent must come before it")
        if len(set(self.names)) != J:
            raise ValueError("Skeleton: joint names must be unique")
        for a in (parents, offsets, ends):
            a.setflags(write=False)
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "end_sites", ends)

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def children(self, j: int) -> list[int]:
        return [int(k) for k in np.flatnonzero(self.parents == j)]

    def bone_lengths(self) -> np.ndarray:
        """(J,) float, metres: length of the bone from each joint's parent to it (0 for the root)."""
        lengths = np.linalg.norm(self.offsets, axis=1)
        lengths[0] = 0.0
        return lengths

    def chain_length(self, ancestor: int, descendant: int) -> float:
        """Sum of bone lengths from ``ancestor`` down to ``descendant`` (metres)."""
        lengths = self.bone_lengths()
        total, j = 0.0, descendant
        while j != ancestor:
            if j < 0:
                raise ValueError(f"joint {self.names[descendant]} is not below {self.names[ancestor]}")
            total += lengths[j]
            j = int(self.parents[j])
        return total

    def scaled(self, factor: float) -> Skeleton:
        return Skeleton(self.names, self.parents, self.offsets * factor, self.end_sites)
