"""Length units and up axes of motion-capture files, and how to guess them.

BVH files do not say their units or their up axis. celproxy converts every clip to metres, Y up, on
load. The unit is guessed from the figure's size (the leg-plus-trunk chain of a standing adult is about
:data:`REFERENCE_HEIGHT` metres from ankle to head joint) unless the user names it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["UNITS", "CHAIN_OF_STATURE", "REFERENCE_HEIGHT", "PLAUSIBLE_RATIO", "guess_units", "up_axis_rotation", "axis_name"]

#: Length of one file unit in metres.
UNITS: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "inch": 0.0254,
    "cmu": 0.05644,  # CMU cgspeed conversions: inches / 0.45
    "dm": 0.1,
}

#: The ankle → pelvis → head-joint chain of a standing figure over its height (an adult's proportion,
#: Drillis & Contini's segment lengths: thigh 0.245, shank 0.246, hip to the base of the neck 0.32 and on
#: to the head joint 0.05 of the height).
CHAIN_OF_STATURE: float = 0.85

#: Ankle → pelvis → head-joint chain length of an adult, metres (about 0.85 × standing height).
REFERENCE_HEIGHT: float = 1.45


#: A guessed unit is accepted when it makes the figure this close to the reference (ratio).
PLAUSIBLE_RATIO: tuple[float, float] = (0.75, 1.35)


def guess_units(height: float) -> tuple[str, float]:
    """The unit that makes a figure whose ankle–head chain is ``height`` file units about 1.45 m.

    When no known unit makes the figure plausibly adult-sized (within :data:`PLAUSIBLE_RATIO` of
    :data:`REFERENCE_HEIGHT`), the file's unit is taken as unknown and the figure is scaled to the
    reference size; the unit is then reported as ``"nominal"``.

    Returns
    -------
    name : str
    metres_per_unit : float
    """
    if not np.isfinite(height) or height <= 0:
        return "m", 1.0
    name, scale = min(UNITS.items(), key=lambda kv: abs(np.log(height * kv[1] / REFERENCE_HEIGHT)))
    ratio = height * scale / REFERENCE_HEIGHT
    if PLAUSIBLE_RATIO[0] <= ratio <= PLAUSIBLE_RATIO[1]:
        return name, scale
    return "nominal", REFERENCE_HEIGHT / height


_AXES = {"+x": (0, 1), "-x": (0, -1), "+y": (1, 1), "-y": (1, -1), "+z": (2, 1), "-z": (2, -1)}


def axis_name(vec: np.ndarray) -> str:
    """The signed coordinate axis nearest a direction: ``"+y"``, ``"-z"``, ..."""
    k = int(np.argmax(np.abs(vec)))
    return ("+" if vec[k] >= 0 else "-") + "xyz"[k]


def up_axis_rotation(up: str) -> np.ndarray:
    """(3, 3) proper rotation that maps the file's up axis (``"+z"``, ...) onto +Y."""
    up = up.lower()
    if up not in _AXES:
        raise ValueError(f"up axis must be one of {', '.join(_AXES)}; got {up!r}")
    c = {
        "+y": np.eye(3),
        "-y": np.diag([1.0, -1.0, -1.0]),
        "+z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
        "-z": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
        "+x": np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]),
        "-x": np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]]),
    }[up]
    return c
