"""AnimatedDrawings characters (facebookresearch/AnimatedDrawings ``char_cfg.yaml``).

Read: the YAML that AnimatedDrawings writes beside a character's ``texture.png`` (the drawing) and
``mask.png`` (the figure mask): ``width``, ``height`` and ``skeleton: [{name, loc: [x, y], parent}]``
with pixel locations (origin top-left). The standard 16 joints are root, hip, torso, neck and
left/right shoulder, elbow, hand, hip, knee, foot; ``left``/``right`` are the character's own. One
drawing = one frame. hip → pelvis (root is the same point and is skipped); torso (at shoulder
height) → chest; hand → wrist; foot → ankle. There is no head joint. Other single joints are reported
as unmapped; a character with whole limbs that no marker names (char5's six numbered arms, char6's
four legs) is refused, naming them: celproxy's markers are a humanoid's two arms and two legs, and
which two of six arms are "the" arms is the artist's choice (rename them in a copy of the file).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import yaml

from ...errors import InputError
from ._common import ImportResult, absolute, check_fps, make_result, resolve_image_size, source_file
from ._names import assign_markers, table_lookup

__all__ = ["import_animated_drawings", "JOINTS"]

#: AnimatedDrawings joint name → canonical marker (``root`` is handled apart: it duplicates hip).
JOINTS: dict[str, str] = {
    "hip": "pelvis",
    "torso": "chest",
    "neck": "neck",
    **{f"{side}_{part}": f"{side[0]}_{marker}"
       for side in ("left", "right")
       for part, marker in (("shoulder", "shoulder"), ("elbow", "elbow"), ("hand", "wrist"),
                            ("hip", "hip"), ("knee", "knee"), ("foot", "ankle"))},
}

DEFAULT_FPS = 24.0
#: The markers at the ends of a humanoid's two arms and two legs: without one of them, limbs no
#: marker names mean a different body plan.
HUMANOID_ENDS = ("l_wrist", "r_wrist", "l_ankle", "r_ankle")


def _load(path: Path) -> dict:
    source = str(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError("not UTF-8 text; expected a YAML file", source=source) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        raise InputError(f"malformed YAML: {problem}", source=source,
                         line=None if mark is None else mark.line + 1) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("skeleton"), list) or not doc["skeleton"]:
        raise InputError("expected a mapping with a non-empty 'skeleton' list of {name, loc, parent}",
                         source=source, field="skeleton")
    return doc


def _parents(doc: dict) -> dict[str, str | None]:
    """Joint name → its parent's name (None at the root), as the YAML gives them."""
    return {j["name"]: (j.get("parent") if isinstance(j.get("parent"), str) else None) for j in doc["skeleton"]}


def _unnamed_limbs(parents: dict[str, str | None], named: set[str]) -> list[tuple[str, str | None, int]]:
    """The limbs no marker names: for each leaf joint whose chain up to the first named joint has two or
    more joints, none of them named, ``(leaf, that named joint or None, chain length)``."""
    has_child = {p for p in parents.values() if p is not None}
    out = []
    for leaf in parents:
        if leaf in has_child or leaf in named:
            continue
        chain, j, seen = [leaf], parents[leaf], {leaf}
        while j is not None and j not in named and j in parents and j not in seen:
            chain.append(j)
            seen.add(j)
            j = parents[j]
        if len(chain) >= 2:
            out.append((leaf, j if j in named else None, len(chain)))
    return out


def _joints(doc: dict, source: str) -> tuple[list[str], np.ndarray]:
    """Joint names (K,) and locations (K, 2), pixels."""
    names: list[str] = []
    locs: list[tuple[float, float]] = []
    for i, joint in enumerate(doc["skeleton"]):
        where = f"skeleton[{i}]"
        if not isinstance(joint, dict) or not isinstance(joint.get("name"), str):
            raise InputError("expected {name, loc: [x, y], parent}", source=source, frame=0, field=where)
        name, loc = joint["name"], joint.get("loc")
        if (not isinstance(loc, list) or len(loc) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in loc)):
            raise InputError(f"joint {name!r}: expected loc: [x, y] in pixels, found {loc!r}",
                             source=source, frame=0, field=f"{where}.loc")
        if name in names:
            raise InputError(f"joint {name!r} is listed twice", source=source, frame=0, field=f"{where}.name")
        names.append(name)
        locs.append((float(loc[0]), float(loc[1])))
    return names, np.array(locs)


def _declared_size(doc: dict, source: str) -> tuple[int, int] | None:
    w, h = doc.get("width"), doc.get("height")
    if w is None and h is None:
        return None
    if not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in (w, h)):
        raise InputError(f"width and height must be whole pixels > 0, found {w!r}, {h!r}", source=source, field="width")
    return w, h


def import_animated_drawings(
    src: str | os.PathLike,
    *,
    fps: float | None = None,
    image_size: tuple[int, int] | None = None,
) -> ImportResult:
    """Read an AnimatedDrawings ``char_cfg.yaml`` (or the character folder holding it).

    Parameters
    ----------
    src : path
        The YAML file, or its folder (then ``char_cfg.yaml`` in it).
    fps : float, optional
        Frame rate; default 24.
    image_size : (width, height), optional
        Overrides the size of ``texture.png`` and the YAML's ``width``/``height``.
    """
    path = source_file(src, "char_cfg.yaml", "an AnimatedDrawings")
    source = str(path)
    rate = check_fps(fps, DEFAULT_FPS, source=source)
    doc = _load(path)
    names, locs = _joints(doc, source)
    notes: list[str] = []
    table = dict(JOINTS)
    root_is_hip = False
    if "root" in names:
        root = locs[names.index("root")]
        if "hip" not in names:
            table["root"] = "pelvis"
        elif np.array_equal(root, locs[names.index("hip")]):
            root_is_hip = True
            notes.append("joint 'root' is the same point as 'hip' (→ pelvis); not imported twice")
        else:
            notes.append(f"joint 'root' ({root[0]:g}, {root[1]:g}) is not where 'hip' is; root left unmapped")
    columns, unmapped, clash_notes = assign_markers(names, table_lookup(table))
    if root_is_hip:
        unmapped.remove("root")
    limbs = _unnamed_limbs(_parents(doc), {n for n in names if n not in unmapped})
    missing = sorted(set(HUMANOID_ENDS) - set(columns))
    if limbs and missing:
        where = ", ".join(f"{leaf}" + (f" (on {anchor})" if anchor else "") for leaf, anchor, _ in limbs)
        raise InputError(f"no {', '.join(missing)}, and {len(limbs)} limbs that no celproxy marker names end at "
                         f"{where}: celproxy's markers are a humanoid's two arms and two legs; in a copy of this "
                         "file name the two arms and two legs to use left_/right_shoulder, elbow, hand and hip, "
                         "knee, foot (the other limbs are then left out)", source=source, frame=0, field="skeleton")
    if limbs:
        notes.append(f"{len(limbs)} more limbs left out (they end at {', '.join(leaf for leaf, _, _ in limbs)})")
    texture, mask = path.parent / "texture.png", path.parent / "mask.png"
    image = absolute(texture) if texture.is_file() else None
    segmentation = absolute(mask) if mask.is_file() else None
    declared = _declared_size(doc, source)
    size = resolve_image_size([(0, image, declared), (0, segmentation, declared)], override=image_size, source=source)
    return make_result(source=source, names=names, columns=columns, values=locs[None], image_size=size, fps=rate,
                       images=[image], segmentations=[segmentation], unmapped=unmapped, notes=notes + clash_notes)
