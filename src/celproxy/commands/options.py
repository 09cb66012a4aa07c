"""Parsing the values of command options that are more than a number: ranges, levels, weights.

Every parser raises :class:`~celproxy.errors.InputError` naming the option (``field``) on a bad value.
"""

from __future__ import annotations

import typing
from dataclasses import fields, replace

from ..config import SETTINGS, Settings
from ..errors import InputError
from ..pipeline import check_levels

__all__ = ["parse_range", "parse_frames", "parse_levels", "parse_names", "parse_pca_dims", "parse_weights",
           "weight_names"]


def parse_range(text: str | None) -> tuple[int, int | None]:
    """``--prior-range START:END`` (clip frames, END exclusive; either side may be empty) → (start, stop).

    >>> parse_range("120:480"), parse_range(":50"), parse_range(None)
    ((120, 480), (0, 50), (0, None))
    """
    if not text:
        return 0, None
    try:
        a, b = text.split(":")
        start = int(a) if a.strip() else 0
        stop = int(b) if b.strip() else None
    except ValueError:
        raise InputError(f"expected START:END in clip frames (e.g. 120:480), got {text!r}", field="prior-range") from None
    if start < 0 or (stop is not None and stop <= start + 1):
        raise InputError(f"the range {text!r} holds fewer than two frames", field="prior-range")
    return start, stop


def parse_frames(text: str | None) -> list[int] | None:
    """``--frames A:B`` (0-based drawn frames, B exclusive) → [A, …, B−1]; None when not given.

    >>> parse_frames("2:5")
    [2, 3, 4]
    """
    if not text:
        return None
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"expected A:B (0-based, B exclusive), got {text!r}", field="frames") from None
    return list(range(a, b))


def parse_names(text: str | None) -> tuple[str, ...] | None:
    """A comma-separated list (``--points``) → names; None when not given.

    >>> parse_names(" l_wrist, r_wrist ,")
    ('l_wrist', 'r_wrist')
    """
    return tuple(x.strip() for x in text.split(",") if x.strip()) if text else None


def parse_levels(levels: str | typing.Iterable[str]) -> tuple[str, ...]:
    """``--levels`` (comma-separated, or names) → the levels (:data:`celproxy.pipeline.LEVELS`), with ``points`` added
    where ``volumes`` is asked for (the volumes' axes are the attachment points).

    >>> parse_levels("volumes,skeleton")
    ('points', 'volumes', 'skeleton')
    """
    items = (parse_names(levels) if isinstance(levels, str) else tuple(levels)) or ()
    check_levels(items)
    if "volumes" in items and "points" not in items:
        items = ("points",) + tuple(items)
    return tuple(items)


def parse_pca_dims(value: str | int | None) -> int | None:
    """``--pca-dims``: a whole number of dimensions, or ``all`` (None: the full space). Not given: the
    default of :class:`~celproxy.config.SkeletonWeights`.

    >>> parse_pca_dims("all") is None, parse_pca_dims("8")
    (True, 8)
    """
    if value is None:
        return SETTINGS.skeleton.pca_dims
    if isinstance(value, str) and value.strip().lower() == "all":
        return None
    try:
        n = int(value)
    except (TypeError, ValueError):
        raise InputError(f"expected a whole number or 'all', got {value!r}", field="pca-dims") from None
    if n < 1:
        raise InputError(f"expected at least 1 dimension, got {n}", field="pca-dims")
    return n


def _fields(section: str) -> dict[str, object]:
    """{field name: its type} of one section of :class:`~celproxy.config.Settings`."""
    cls = type(getattr(SETTINGS, section))
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in fields(cls)}


def weight_names() -> list[str]:
    """Every ``SECTION.NAME`` that ``--weight`` accepts."""
    return [f"{s.name}.{n}" for s in fields(Settings) for n in _fields(s.name)]


def _convert(value: str, kind, item: str):
    origin = typing.get_origin(kind)
    args = [a for a in typing.get_args(kind) if a is not type(None)]
    if origin is typing.Union or (origin is not None and type(None) in typing.get_args(kind)):
        if value.strip().lower() == "none":
            return None
        kind = args[0]
        origin = typing.get_origin(kind)
    if origin is tuple:
        parts = [p for p in value.replace(",", " ").split()]
        inner = typing.get_args(kind)
        kinds = [inner[0]] * len(parts) if len(inner) == 2 and inner[1] is Ellipsis else list(inner)
        if len(kinds) != len(parts):
            raise ValueError(f"{len(kinds)} comma-separated values")
        return tuple(_convert(p, k, item) for p, k in zip(parts, kinds))
    if kind is bool:
        if value.strip().lower() in ("1", "true", "yes", "on"):
            return True
        if value.strip().lower() in ("0", "false", "no", "off"):
            return False
        raise ValueError("true or false")
    if kind is int:
        try:
            return int(value)
        except ValueError:
            raise ValueError("a whole number") from None
    if kind is float:
        try:
            return float(value)
        except ValueError:
            raise ValueError("a number") from None
    if kind is str:
        return value
    raise ValueError(f"a {kind}")


def parse_weights(items: typing.Iterable[str] | None, base: Settings = SETTINGS) -> Settings:
    """``--weight SECTION.NAME=VALUE`` overrides → :class:`~celproxy.config.Settings`.

    SECTION is a field of :class:`~celproxy.config.Settings` (``camera``, ``registration``, ``warp``,
    ``points``, ``scan``, ``skeleton``) and NAME one of its dataclass's fields; a bare NAME is taken
    when exactly one section has it. An unknown or ambiguous name is refused with the valid ones.

    >>> parse_weights(["camera.smoothness=2", "slide_smoothness=50"]).camera.smoothness
    2.0
    """
    changes: dict[str, dict[str, object]] = {}
    sections = [f.name for f in fields(Settings)]
    for item in items or ():
        name, sep, value = item.partition("=")
        name = name.strip().replace("-", "_")
        section, dot, key = name.rpartition(".")
        if not dot:
            owners = [s for s in sections if key in _fields(s)]
            if len(owners) > 1:
                raise InputError(f"{key!r} is in {', '.join(owners)}; write {owners[0]}.{key}=VALUE", field="weight")
            section = owners[0] if owners else ""
        if not sep or section not in sections or key not in _fields(section):
            raise InputError(f"expected SECTION.NAME=VALUE with SECTION.NAME one of {', '.join(weight_names())}; "
                             f"got {item!r}", field="weight")
        try:
            changes.setdefault(section, {})[key] = _convert(value, _fields(section)[key], item)
        except ValueError as exc:
            raise InputError(f"{section}.{key}: expected {exc}, got {value!r}", field="weight") from None
    out = base
    for section, kv in changes.items():
        try:
            out = replace(out, **{section: replace(getattr(out, section), **kv)})
        except InputError as exc:  # a section's own check (ScanSettings validates its ranges)
            raise InputError(f"{section}: {exc.message}", field="weight") from None
    return out
