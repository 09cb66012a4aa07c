"""BVH motion capture: read any BVH into a :class:`~celproxy.core.motion.Motion`, write one back.

Why a parser of our own: the maintained Python BVH readers (``bvh``, ``bvhio``, ``pymotion``) either
only tokenise, or fix one translation convention, and none reports the line of a bad value. celproxy
must accept every convention seen in real files (data README, "Pitfalls"):

- any rotation channel order, and 3 or 6 channels on any joint (position channels anywhere);
- roots whose position channels add to OFFSET (Reallusion CC exports) and joints whose position
  channels *replace* OFFSET (Rokoko, some MotionBuilder exports). Which one a joint uses is decided
  from the data: if the channels' mean lies near OFFSET they replace it, else they add to it;
- units: converted to metres (guessed from the figure's size, or given);
- up axis: converted to Y up (found from the head-over-ankles direction, or given);
- frame times as given (fps = 1 / Frame Time);
- Euler wrap-around: angles become rotation matrices at once, so 360° jumps vanish; when writing,
  angle tracks are unwrapped.

The writer produces unambiguous files: root OFFSET 0 with absolute positions, one rotation order
for every joint (default ``ZYX``), end sites as ``End Site`` blocks. Files are written atomically.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..config import INPUT_LIMITS
from ..core.motion import Motion, forward_kinematics
from ..core.rigs import match_rig, rest_positions
from ..core.rotations import euler_to_matrix, matrix_to_euler
from ..core.skeleton import Skeleton
from ..core.units import UNITS, axis_name, guess_units, up_axis_rotation
from ..errors import InputError
from .atomic import atomic_write_text
from .jsonfile import check_regular_file

__all__ = ["BvhInfo", "read_bvh", "parse_bvh", "write_bvh", "format_bvh"]

_ROT = {"xrotation": "X", "yrotation": "Y", "zrotation": "Z"}
_POS = {"xposition": 0, "yposition": 1, "zposition": 2}


@dataclass(frozen=True)
class BvhInfo:
    """What was found in a BVH file, and what was done to it on load."""

    source: str
    frame_time: float
    units: str
    metres_per_unit: float
    units_guessed: bool
    up_axis: str
    up_guessed: bool
    translation_modes: dict[str, str] = field(default_factory=dict)
    rotation_orders: dict[str, str] = field(default_factory=dict)
    n_channels: int = 0


@dataclass
class _Joint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str]
    line: int
    end: bool = False


class _Tokens:
    def __init__(self, text: str, source: str) -> None:
        self.source = source
        self.items: list[tuple[str, int]] = []
        self.lines = text.splitlines()
        self.pos = 0
        self.motion_line = None
        for ln, line in enumerate(self.lines, start=1):
            stripped = line.strip()
            if stripped.upper() == "MOTION":
                self.motion_line = ln
                break
            for tok in stripped.replace("{", " { ").replace("}", " } ").split():
                self.items.append((tok, ln))

    def error(self, msg: str, line: int | None = None) -> InputError:
        if line is None:
            line = self.items[self.pos][1] if self.pos < len(self.items) else (self.motion_line or len(self.lines))
        return InputError(msg, source=self.source, line=line)

    def next(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.error(f"unexpected end of the HIERARCHY section; expected {what}")
        tok = self.items[self.pos]
        self.pos += 1
        return tok

    def expect(self, word: str) -> int:
        tok, ln = self.next(repr(word))
        if tok.upper() != word.upper():
            raise self.error(f"expected {word!r}, found {tok!r}", ln)
        return ln

    def number(self, what: str) -> float:
        tok, ln = self.next(what)
        try:
            v = float(tok)
        except ValueError:
            raise self.error(f"expected a number for {what}, found {tok!r}", ln) from None
        if not math.isfinite(v) or abs(v) > INPUT_LIMITS.max_bvh_value:
            raise self.error(f"{what} must be a finite number within ±{INPUT_LIMITS.max_bvh_value:g}, found "
                             f"{tok[:40]!r}", ln)
        return v

    def peek(self) -> str | None:
        return self.items[self.pos][0] if self.pos < len(self.items) else None

    def name(self, what: str) -> tuple[str, int]:
        """A joint's name: the rest of its line up to ``{`` (3ds Max's Biped writes ``Bip01 L Thigh``)."""
        tok, ln = self.next(what)
        parts = [tok]
        while self.pos < len(self.items) and self.items[self.pos][1] == ln and self.items[self.pos][0] != "{":
            parts.append(self.items[self.pos][0])
            self.pos += 1
        return " ".join(parts), ln


def _joint_header(tk: _Tokens, joints: list[_Joint], parent: int, name: str, line: int) -> int:
    """Read a joint's ``{ OFFSET ... CHANNELS ...`` and append it; returns its index."""
    if len(joints) >= INPUT_LIMITS.max_joints:
        raise tk.error(f"more than {INPUT_LIMITS.max_joints} joints; a character rig has far fewer", line)
    tk.expect("{")
    tk.expect("OFFSET")
    off = np.array([tk.number(f"OFFSET {a} of joint {name}") for a in "xyz"])
    idx = len(joints)
    joint = _Joint(name, parent, off, [], line)
    joints.append(joint)
    if (tk.peek() or "").upper() == "CHANNELS":
        tk.next("CHANNELS")
        ntok, nln = tk.next("a channel count")
        try:
            n = int(ntok) if len(ntok) <= 2 else -1
        except ValueError:
            raise tk.error(f"expected a channel count after CHANNELS, found {ntok[:20]!r}", nln) from None
        if n < 0 or n > 6:
            raise tk.error(f"joint {name}: a joint has 0 to 6 channels, found {ntok[:20]}", nln)
        for _ in range(n):
            ch, cln = tk.next("a channel name")
            key = ch.lower()
            if key not in _ROT and key not in _POS:
                raise tk.error(
                    f"joint {name}: unknown channel {ch!r}; expected Xposition, Yposition, Zposition, "
                    "Xrotation, Yrotation or Zrotation", cln,
                )
            if key in (c.lower() for c in joint.channels):
                raise tk.error(f"joint {name}: channel {ch!r} appears twice", cln)
            joint.channels.append(ch)
    return idx


def _parse_hierarchy(tk: _Tokens, joints: list[_Joint], name: str, line: int) -> None:
    """The root joint and everything under it, read with an explicit stack (a hostile file nests
    thousands of joints deep; recursion would reach Python's limit)."""
    stack = [_joint_header(tk, joints, -1, name, line)]
    while stack:
        idx = stack[-1]
        name = joints[idx].name
        tok, ln = tk.next("JOINT, End Site or '}'")
        up = tok.upper()
        if up == "}":
            stack.pop()
        elif up == "JOINT":
            child, cln = tk.name("a joint name")
            stack.append(_joint_header(tk, joints, idx, child, cln))
        elif up == "END":
            tk.expect("Site")
            tk.expect("{")
            tk.expect("OFFSET")
            eoff = np.array([tk.number(f"End Site OFFSET {a} under {name}") for a in "xyz"])
            tk.expect("}")
            joints.append(_Joint(f"{name}_end", idx, eoff, [], ln, end=True))
        else:
            raise tk.error(f"expected JOINT, End Site or '}}' in joint {name}, found {tok[:40]!r}", ln)


def parse_bvh(text: str, source: str = "<bvh>") -> tuple[list[_Joint], np.ndarray, float]:
    """Parse BVH text into joints, the raw channel matrix (frames, channels) and the frame time."""
    tk = _Tokens(text.removeprefix("\ufeff"), source)  # a UTF-8 byte-order mark, as some Windows tools write
    if not tk.items:
        raise InputError("empty file; expected a BVH file starting with HIERARCHY", source=source, line=1)
    tk.expect("HIERARCHY")
    tok, ln = tk.next("ROOT")
    if tok.upper() != "ROOT":
        raise tk.error(f"expected ROOT, found {tok!r}", ln)
    name, ln = tk.name("the root's name")
    joints: list[_Joint] = []
    _parse_hierarchy(tk, joints, name, ln)
    if tk.peek() is not None:
        raise tk.error(f"unexpected {tk.peek()!r} after the root joint (a second ROOT is not supported)")
    if tk.motion_line is None:
        raise InputError("no MOTION section: the file is truncated or not a BVH file", source=source, line=len(tk.lines))
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise InputError(f"joint name {dup!r} appears twice", source=source, field="HIERARCHY")

    lines = tk.lines
    i = tk.motion_line  # index of the line after MOTION (0-based)

    def header(prefix: str, lineno: int) -> str:
        if lineno >= len(lines):
            raise InputError(f"file ends before the {prefix!r} line", source=source, line=lineno + 1)
        s = lines[lineno].strip()
        if not s.lower().startswith(prefix.lower()):
            raise InputError(f"expected {prefix!r}, found {s[:40]!r}", source=source, line=lineno + 1)
        return s[len(prefix):].strip()

    try:
        text_frames = header("Frames:", i)
        n_frames = int(text_frames) if len(text_frames) <= 12 else -1
    except ValueError:
        raise InputError("'Frames:' must be followed by a whole number", source=source, line=i + 1) from None
    try:
        frame_time = float(header("Frame Time:", i + 1))
    except ValueError:
        raise InputError("'Frame Time:' must be followed by a number", source=source, line=i + 2) from None
    if n_frames <= 0:
        raise InputError(f"the file has {text_frames[:20]} frames; expected 1 to 10^12", source=source, line=i + 1)
    if not (math.isfinite(frame_time) and 1.0 / INPUT_LIMITS.max_fps <= frame_time <= 1.0 / INPUT_LIMITS.min_fps):
        raise InputError(f"Frame Time must be from {1.0 / INPUT_LIMITS.max_fps:g} to {1.0 / INPUT_LIMITS.min_fps:g} "
                         f"seconds, found {frame_time:.6g}", source=source, line=i + 2)
    n_ch = sum(len(j.channels) for j in joints)
    first = i + 2
    # blank lines (between frames, at the end) are not frames; each frame's line number kept for errors
    numbered = [(ln, l) for ln, l in enumerate(lines[first:], start=first + 1) if l.strip()]
    data_lines = [l for _, l in numbered]
    line_of = [ln for ln, _ in numbered] + [len(lines) + 1]
    if len(data_lines) < n_frames:
        raise InputError(
            f"truncated: the header promises {n_frames} frames but only {len(data_lines)} follow",
            source=source, line=line_of[len(data_lines) - 1] if data_lines else first,
        )
    if len(data_lines) > n_frames:
        raise InputError(
            f"{len(data_lines) - n_frames} more frame line(s) than the {n_frames} the header promises",
            source=source, line=line_of[n_frames],
        )
    counts = np.fromiter((len(l.split()) for l in data_lines), dtype=np.int64, count=n_frames)
    bad = np.flatnonzero(counts != n_ch)
    if bad.size:
        k = int(bad[0])
        raise InputError(
            f"frame {k} has {counts[k]} values; the hierarchy has {n_ch} channels",
            source=source, line=line_of[k], frame=None,
        )
    try:
        values = np.array(" ".join(data_lines).split(), dtype=float).reshape(n_frames, n_ch)
    except ValueError:
        for k, l in enumerate(data_lines):
            try:
                [float(v) for v in l.split()]
            except ValueError:
                raise InputError(f"frame {k}: a value is not a number", source=source, line=line_of[k]) from None
        raise
    ok = np.isfinite(values) & (np.abs(values) <= INPUT_LIMITS.max_bvh_value)
    if not ok.all():
        k, c = (int(v[0]) for v in np.nonzero(~ok))
        raise InputError(f"frame {k}: value {values[k, c]:.6g} of channel {c} is not a finite number within "
                         f"±{INPUT_LIMITS.max_bvh_value:g}", source=source, line=line_of[k])
    return joints, values, frame_time


def read_bvh(
    path: str | os.PathLike,
    *,
    units: str = "auto",
    up: str = "auto",
    translation: str = "auto",
    markers_map: Mapping[str, str] | None = None,
) -> tuple[Motion, BvhInfo]:
    """Read a BVH file as a motion in metres, Y up.

    Parameters
    ----------
    path : path
    units : ``"auto"`` or one of :data:`~celproxy.core.units.UNITS` (``"cm"``, ``"cmu"``, ...)
    up : ``"auto"`` or ``"+y"``, ``"+z"``, ...
    translation : ``"auto"``, ``"add"`` or ``"replace"``
        How position channels combine with OFFSET.
    markers_map : mapping, optional
        Extra ``{marker: joint}`` entries used to find the head and ankles when guessing.
    """
    source = str(path)
    p = check_regular_file(path, what=".bvh file", max_bytes=INPUT_LIMITS.max_bvh_bytes)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", source=source) from None
    joints, values, frame_time = parse_bvh(text, source)
    return _build_motion(joints, values, frame_time, source, units, up, translation, markers_map)


def _build_motion(joints, values, frame_time, source, units, up, translation, markers_map):
    F = values.shape[0]
    J = len(joints)
    rot_local = np.broadcast_to(np.eye(3), (F, J, 3, 3)).copy()
    offsets = np.stack([j.offset for j in joints])
    trans = np.broadcast_to(offsets, (F, J, 3)).copy()
    modes: dict[str, str] = {}
    orders: dict[str, str] = {}
    col = 0
    animated_translation = False
    if translation not in ("auto", "add", "replace"):
        raise InputError(f"translation must be auto, add or replace; got {translation!r}", source=source)
    for k, j in enumerate(joints):
        n = len(j.channels)
        block = values[:, col:col + n]
        col += n
        keys = [c.lower() for c in j.channels]
        rot_cols = [i for i, c in enumerate(keys) if c in _ROT]
        pos_cols = [i for i, c in enumerate(keys) if c in _POS]
        if rot_cols:
            order = "".join(_ROT[keys[i]] for i in rot_cols)
            orders[j.name] = order
            if len(rot_cols) == 3:
                rot_local[:, k] = euler_to_matrix(block[:, rot_cols], order)
            else:  # fewer than three rotation channels: compose what there is
                R = np.broadcast_to(np.eye(3), (F, 3, 3)).copy()
                for i in rot_cols:
                    R = R @ _axis_rotation(_ROT[keys[i]], block[:, i])
                rot_local[:, k] = R
        if pos_cols:
            ch = np.zeros((F, 3))
            for i in pos_cols:
                ch[:, _POS[keys[i]]] = block[:, i]
            mode = translation
            if mode == "auto":
                o = j.offset
                on = np.linalg.norm(o)
                if on < 1e-9:
                    mode = "add"
                else:
                    s = float(np.median(ch @ (o / on))) / on
                    mode = "replace" if s > 0.5 else "add"
            modes[j.name] = mode
            trans[:, k] = ch if mode == "replace" else j.offset + ch
            if k != 0:
                animated_translation = True

    skel_raw = Skeleton(
        tuple(j.name for j in joints),
        np.array([j.parent for j in joints]),
        offsets,
        np.array([j.end for j in joints]),
    )
    jt = trans if animated_translation else None
    raw_pos, _ = forward_kinematics(skel_raw, trans[:, 0], rot_local, jt)

    # Guess units and up axis from the figure, through the rig match (names and structure, the rest
    # pose then frame 0) when the rig is a humanoid.
    try:
        up_hint = None if up == "auto" else up_axis_rotation(up.lower()).T @ np.array([0.0, 1.0, 0.0])
    except ValueError:
        up_hint = None
    try:
        poses = np.stack([rest_positions(skel_raw.parents, offsets), raw_pos[0]])
        prof = match_rig(skel_raw.names, skel_raw.parents, poses, markers_map, end_sites=skel_raw.end_sites,
                         up=up_hint, source=source)
    except InputError:
        prof = None
    if prof is not None:
        head = raw_pos[:, prof.joint_of("head")]
        ankles = 0.5 * (raw_pos[:, prof.joint_of("l_ankle")] + raw_pos[:, prof.joint_of("r_ankle")])
        up_vec = np.median(head - ankles, axis=0)
        pelvis = prof.joint_of("pelvis")
        try:
            height = skel_raw.chain_length(pelvis, prof.joint_of("head")) + 0.5 * (
                skel_raw.chain_length(pelvis, prof.joint_of("l_ankle"))
                + skel_raw.chain_length(pelvis, prof.joint_of("r_ankle"))
            )
        except ValueError as exc:  # a mapping (a markers map's, or the rules') that is not a body
            raise InputError(f"{exc}: the head and the ankles must hang below the pelvis (`celproxy info` shows "
                             "which joint carries each marker; --markers-map sets them)", source=source,
                             field="joints") from None
    else:
        up_vec = np.array([0.0, 1.0, 0.0])
        # the two longest root-to-leaf chains: about the height (or the arm span)
        leaves = [k for k in range(J) if not np.any(skel_raw.parents == k)]
        chains = sorted((skel_raw.chain_length(0, k) for k in leaves), reverse=True)
        height = sum(chains[:2]) * 0.85
    if units == "auto":
        unit_name, scale = guess_units(height)
        units_guessed = True
    else:
        if units not in UNITS:
            raise InputError(f"unknown units {units!r}; expected one of {', '.join(UNITS)}", source=source, field="units")
        unit_name, scale, units_guessed = units, UNITS[units], False
    if up == "auto":
        up_name = axis_name(up_vec) if prof is not None else "+y"
        up_guessed = True
    else:
        up_name, up_guessed = up.lower(), False
    try:
        C = up_axis_rotation(up_name)
    except ValueError as exc:
        raise InputError(str(exc), source=source, field="up") from None

    root_t = (trans[:, 0] * scale) @ C.T
    rot_local[:, 0] = C @ rot_local[:, 0]
    offsets_m = offsets * scale
    offsets_m[0] = 0.0
    skel = Skeleton(skel_raw.names, skel_raw.parents, offsets_m, skel_raw.end_sites)
    if jt is not None:
        jt = jt * scale
        jt[:, 0] = 0.0
    motion = Motion(1.0 / frame_time, skel, root_t, rot_local, jt)
    info = BvhInfo(
        source=source,
        frame_time=frame_time,
        units=unit_name,
        metres_per_unit=scale,
        units_guessed=units_guessed,
        up_axis=up_name,
        up_guessed=up_guessed,
        translation_modes=modes,
        rotation_orders=orders,
        n_channels=values.shape[1],
    )
    return motion, info


def _axis_rotation(axis: str, degrees: np.ndarray) -> np.ndarray:
    a = np.deg2rad(degrees)
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    if axis == "X":
        rows = [[o, z, z], [z, c, -s], [z, s, c]]
    elif axis == "Y":
        rows = [[c, z, s], [z, o, z], [-s, z, c]]
    else:
        rows = [[c, -s, z], [s, c, z], [z, z, o]]
    return np.stack([np.stack(r, -1) for r in rows], -2)


def format_bvh(motion: Motion, *, order: str = "ZYX", precision: int = 6, scale: float = 1.0) -> str:
    """BVH text for a motion.

    Parameters
    ----------
    motion : Motion
    order : str
        Rotation channel order of every joint (intrinsic, as in the file), e.g. ``"ZYX"``.
    precision : int
        Decimals written.
    scale : float
        File units per metre (1 writes metres, 100 centimetres).
    """
    order = order.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise ValueError(f"order must be a permutation of XYZ, got {order!r}")
    skel = motion.skeleton
    J = skel.n_joints
    F = motion.n_frames
    rot_names = [f"{a}rotation" for a in order]
    has_pos = np.zeros(J, dtype=bool)
    has_pos[0] = True
    if motion.joint_translations is not None:
        varying = np.ptp(motion.joint_translations, axis=0).max(axis=1) > 1e-9
        varying |= np.abs(motion.joint_translations[0] - skel.offsets).max(axis=1) > 1e-9
        has_pos |= varying & ~skel.end_sites
    fmt = f"{{:.{precision}f}}"
    out: list[str] = ["HIERARCHY"]
    columns: list[np.ndarray] = []

    def emit(j: int, depth: int) -> None:
        ind = "\t" * depth
        if skel.end_sites[j]:
            out.append(f"{ind}End Site")
            out.append(f"{ind}{{")
            out.append(f"{ind}\tOFFSET " + " ".join(fmt.format(v * scale) for v in skel.offsets[j]))
            out.append(f"{ind}}}")
            return
        out.append(("ROOT " if j == 0 else f"{ind}JOINT ") + skel.names[j])
        out.append(f"{ind}{{")
        out.append(f"{ind}\tOFFSET " + " ".join(fmt.format(v * scale) for v in skel.offsets[j]))
        chans = (["Xposition", "Yposition", "Zposition"] if has_pos[j] else []) + rot_names
        out.append(f"{ind}\tCHANNELS {len(chans)} " + " ".join(chans))
        if has_pos[j]:
            pos = motion.root_translation if j == 0 else motion.joint_translations[:, j]
            columns.append(pos * scale)
        columns.append(matrix_to_euler(motion.rotations[:, j], order, unwrap_axis=0))
        kids = skel.children(j)
        for c in kids:
            emit(c, depth + 1)
        if not kids:  # a leaf joint with channels still needs an End Site
            out.append(f"{ind}\tEnd Site")
            out.append(f"{ind}\t{{")
            out.append(f"{ind}\t\tOFFSET 0 0 0")
            out.append(f"{ind}\t}}")
        out.append(f"{ind}}}")

    emit(0, 0)
    out.append("MOTION")
    out.append(f"Frames: {F}")
    out.append(f"Frame Time: {1.0 / motion.fps:.8f}")
    data = np.concatenate(columns, axis=1)
    data[np.abs(data) < 0.5 * 10.0 ** -precision] = 0.0
    row_fmt = " ".join([f"%.{precision}f"] * data.shape[1])  # one format per row: ×3 faster than per value
    rows = [row_fmt % tuple(row) for row in data.tolist()]
    return "\n".join(out + rows) + "\n"


def write_bvh(motion: Motion, path: str | os.PathLike, **kwargs) -> None:
    """Write ``motion`` to ``path`` as BVH, atomically. See :func:`format_bvh` for options."""
    atomic_write_text(path, format_bvh(motion, **kwargs))
