"""Keypoint names of other tools → canonical markers, and the natural sort of file names.

Free-form names (as CVAT or Label Studio users type them: ``"Left Wrist"``, ``"l_wrist"``,
``"LeftHand"``, ``"left-knee"``, ``"wrist.L"``) go through :func:`alias_marker`: case and separators
do not matter, the side is a ``left``/``l`` or ``right``/``r`` word before or after the body part
(or glued to its front), and the canonical marker names, written as celproxy writes them (``l_hand``,
lower case), map to themselves; ``"R_Hand"`` is a tool's name and means the wrist, as ``"Right
Hand"`` does. Sides are the character's own, as the tools label them.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence

from ...core.markers import MARKERS

__all__ = ["natural_key", "frame_order", "without_upload_prefix", "alias_marker", "table_lookup", "assign_markers"]

#: A lookup turns a source name into (canonical marker, priority) or None; lower priority wins
#: when two source names land on the same marker.
Lookup = Callable[[str], "tuple[str, int] | None"]


def natural_key(text: str) -> tuple:
    """Sort key putting ``frame2`` before ``frame10`` (digit runs compare as numbers, case folded)."""
    return tuple((0, int(t), "") if t.isdigit() else (1, 0, t) for t in re.split(r"(\d+)", text.lower()) if t)


#: Label Studio stores an upload as "<8 hex digits>-<the user's file name>"
_UPLOAD = re.compile(r"^[0-9a-f]{8}-")


def without_upload_prefix(name: str) -> str:
    """``name`` without Label Studio's upload prefix (``"9f2c1a7e-0001.png"`` → ``"0001.png"``)."""
    return _UPLOAD.sub("", name)


def frame_order(names: Sequence[str]) -> list[int]:
    """The indices of file ``names`` in frame order: natural order, by the user's part of the names when
    every one carries Label Studio's upload prefix (the prefixes are random)."""
    base = [n.replace("\\", "/").rsplit("/", 1)[-1] for n in names]
    uploaded = bool(base) and all(_UPLOAD.match(n) for n in base)
    keys = [natural_key(without_upload_prefix(b)) if uploaded else natural_key(n) for n, b in zip(names, base)]
    return sorted(range(len(names)), key=keys.__getitem__)


# Body parts without a side. Priority 0 = the part itself; 1 = a stand-in (the nose for the head).
_CENTRE: dict[str, tuple[str, int]] = {
    "head": ("head", 0), "nose": ("head", 1),
    "neck": ("neck", 0), "upperneck": ("neck", 1),
    "chest": ("chest", 0), "spine": ("spine", 0),
    "pelvis": ("pelvis", 0), "midhip": ("pelvis", 1), "midhips": ("pelvis", 1), "hips": ("pelvis", 1),
    "hipcenter": ("pelvis", 1), "hipcentre": ("pelvis", 1), "centerhip": ("pelvis", 1),
    "centrehip": ("pelvis", 1), "root": ("pelvis", 2), "hip": ("pelvis", 2),
}
# Body parts with a side: the marker's name without ``l_``/``r_``. A tool's "hand" point ends the
# forearm (→ wrist); its "foot" point ends the shin (→ ankle).
_SIDED: dict[str, tuple[str, int]] = {
    "shoulder": ("shoulder", 0), "elbow": ("elbow", 0),
    "wrist": ("wrist", 0), "hand": ("wrist", 1),
    "hip": ("hip", 0), "knee": ("knee", 0),
    "ankle": ("ankle", 0), "foot": ("ankle", 1),
    "toe": ("toe", 0), "bigtoe": ("toe", 0),
}
_SIDES = {"left": "l", "l": "l", "right": "r", "r": "r"}


def _tokens(name: str) -> list[str]:
    """``"LeftBigToe"`` → ``["left", "big", "toe"]``; ``"LWrist"`` → ``["l", "wrist"]``."""
    s = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", name)
    s = re.sub(r"([A-Z])([A-Z][a-z])", r"\1 \2", s)
    return [t for t in re.split(r"[^0-9a-z]+", s.lower()) if t]


def _sided(side: str, part: str) -> tuple[str, int] | None:
    hit = _SIDED.get(part)
    return None if hit is None else (f"{side}_{hit[0]}", hit[1])


def alias_marker(name: str) -> tuple[str, int] | None:
    """The canonical marker a free-form keypoint name stands for, with its priority, or None.

    Eyes, ears, heels, small toes and any name not recognised give None.
    """
    if name.strip() in MARKERS:  # celproxy's own names, as it writes them (lower case)
        return name.strip(), -1
    tok = _tokens(name)
    if not tok:
        return None
    if len(tok) > 1 and tok[0] in _SIDES:
        return _sided(_SIDES[tok[0]], "".join(tok[1:]))
    if len(tok) > 1 and tok[-1] in _SIDES:
        return _sided(_SIDES[tok[-1]], "".join(tok[:-1]))
    joined = "".join(tok)
    if joined in _CENTRE:
        return _CENTRE[joined]
    for prefix in ("left", "right", "l", "r"):
        if joined.startswith(prefix) and joined[len(prefix):] in _SIDED:
            return _sided(_SIDES[prefix], joined[len(prefix):])
    return None


def table_lookup(table: Mapping[str, str | None]) -> Lookup:
    """A lookup from a format's fixed ``{source name: marker or None}`` table."""
    def lookup(name: str) -> tuple[str, int] | None:
        marker = table.get(name)
        return None if marker is None else (marker, 0)
    return lookup


def assign_markers(names: Sequence[str], lookup: Lookup) -> tuple[dict[str, int], list[str], list[str]]:
    """Map each source keypoint to a canonical marker.

    Parameters
    ----------
    names : sequence of str, (K,)
        The source's keypoint names, in its column order.
    lookup : callable
        name → (marker, priority) or None (see :func:`alias_marker`, :func:`table_lookup`).

    Returns
    -------
    columns : dict
        marker → index into ``names``, in canonical marker order.
    unmapped : list of str
        Source names that map to no marker, or whose marker another name took (better priority,
        then first listed).
    notes : list of str
        One remark per such clash.
    """
    best: dict[str, tuple[int, int]] = {}
    unmapped: list[str] = []
    notes: list[str] = []
    for k, name in enumerate(names):
        hit = lookup(name)
        if hit is None:
            unmapped.append(name)
            continue
        marker, prio = hit
        if marker not in best:
            best[marker] = (prio, k)
            continue
        if prio < best[marker][0]:
            dropped, best[marker] = best[marker][1], (prio, k)
        else:
            dropped = k
        kept = best[marker][1]
        unmapped.append(names[dropped])
        notes.append(f"{names[kept]!r} and {names[dropped]!r} both mean {marker}; kept {names[kept]!r}")
    columns = {m: best[m][1] for m in MARKERS if m in best}
    return columns, unmapped, notes
