"""The shot list of ``celproxy batch`` (TOML), read into :class:`Shot` records.

A file holds optional ``[defaults]`` and one ``[[shot]]`` table per shot; a shot's keys override the
defaults. Paths are relative to the TOML file's folder. Keys (docs/formats.md, "celproxy batch shot list"):

``name`` (the shot's output folder; letters, digits, ``-``, ``_``, ``.``), ``drawing`` (a celproxy
drawing), ``prior`` (a BVH clip or a library folder), ``camera`` (a celproxy camera) or ``view``
([azimuth, elevation], relative to the character), ``focal`` (pixels), ``height`` (the drawn character's standing height, metres), ``levels`` (of points, volumes,
skeleton), ``prior_range`` ("START:END"), ``weights`` (["SECTION.NAME=VALUE", …]), ``simulate`` (a
table: ``recipe``, ``samples``, ``resolution``) and ``composite`` (true: composite the renders onto the
drawing; needs ``simulate``).
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config import COMMAND_DEFAULTS, INPUT_LIMITS
from ..errors import InputError
from .jsonfile import check_regular_file

__all__ = ["Shot", "SimulateStep", "read_shots", "SHOT_KEYS"]

SHOT_KEYS = ("name", "drawing", "prior", "camera", "view", "focal", "height", "levels", "prior_range", "weights", "simulate",
             "composite")
_SIMULATE_KEYS = ("recipe", "samples", "resolution")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")
#: shot names that are the batch's own files in the output folder
RESERVED_NAMES = ("batch.json", "batch.md")


@dataclass(frozen=True)
class SimulateStep:
    """A shot's simulation: the recipe, Cycles samples per pixel, render size (percent)."""

    recipe: str
    samples: int = COMMAND_DEFAULTS.samples
    resolution: int = COMMAND_DEFAULTS.resolution


@dataclass(frozen=True)
class Shot:
    """One shot of a batch (paths absolute)."""

    name: str
    drawing: Path
    prior: Path
    camera: Path | None = None
    view: tuple[float, float] | None = None
    focal: float | None = None
    height: float | None = None
    levels: tuple[str, ...] = ("points", "volumes")
    prior_range: str | None = None
    weights: tuple[str, ...] = ()
    simulate: SimulateStep | None = None
    composite: bool = False
    #: Where it was listed, for messages: ``shot[i]``.
    where: str = field(default="", compare=False)

    def settings(self) -> dict[str, Any]:
        """Everything but the paths' contents that decides the shot's result (for its content hash)."""
        return {"levels": list(self.levels), "view": None if self.view is None else list(self.view),
                "focal": self.focal, "height": self.height, "prior_range": self.prior_range, "weights": list(self.weights),
                "simulate": None if self.simulate is None else [self.simulate.recipe, self.simulate.samples,
                                                                 self.simulate.resolution],
                "composite": self.composite, "camera": self.camera is not None}


def _path(value, base: Path, src: str, where: str) -> Path:
    if not isinstance(value, str) or not value:
        raise InputError(f"expected a path (a string), found {value!r}", source=src, field=where)
    p = Path(value).expanduser()
    return p if p.is_absolute() else (base / p)


def _number(value, src: str, where: str, kind=float, low=None):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (kind is int and not isinstance(value, int)):
        raise InputError(f"expected {'a whole number' if kind is int else 'a number'}, found {value!r}", source=src,
                         field=where)
    if not math.isfinite(value):  # TOML has nan and inf
        raise InputError(f"expected a finite number, found {value!r}", source=src, field=where)
    if low is not None and value < low:
        raise InputError(f"expected at least {low}, found {value!r}", source=src, field=where)
    return kind(value)


def _shot(entry: dict, defaults: dict, base: Path, src: str, where: str) -> Shot:
    d = {**defaults, **entry}
    unknown = sorted(set(d) - set(SHOT_KEYS))
    if unknown:
        raise InputError(f"unknown key(s) {', '.join(unknown)}; expected {', '.join(SHOT_KEYS)}", source=src,
                         field=f"{where}.{unknown[0]}")
    for key in ("name", "drawing", "prior"):
        if key not in d:
            raise InputError(f"the shot has no {key!r}", source=src, field=f"{where}.{key}")
    name = d["name"]
    if not isinstance(name, str) or not _NAME.match(name):
        raise InputError(f"expected a folder name of letters, digits, '-', '_' and '.', found {name!r}", source=src,
                         field=f"{where}.name")
    if name.lower() in RESERVED_NAMES:
        raise InputError(f"{name!r} is the name of the batch's own summary; choose another", source=src,
                         field=f"{where}.name")
    if d.get("camera") is not None and d.get("view") is not None:
        raise InputError("give a camera or a view, not both (a known camera fixes the view)", source=src,
                         field=f"{where}.view")
    view = d.get("view")
    if view is not None:
        if not isinstance(view, list) or len(view) != 2:
            raise InputError(f"expected [azimuth, elevation] in degrees, found {view!r}", source=src, field=f"{where}.view")
        view = tuple(_number(v, src, f"{where}.view") for v in view)
    levels = d.get("levels", ["points", "volumes"])
    if not isinstance(levels, list) or not all(isinstance(x, str) for x in levels):
        raise InputError(f"expected a list of level names, found {levels!r}", source=src, field=f"{where}.levels")
    weights = d.get("weights", [])
    if not isinstance(weights, list) or not all(isinstance(x, str) for x in weights):
        raise InputError(f"expected a list of \"SECTION.NAME=VALUE\", found {weights!r}", source=src, field=f"{where}.weights")
    sim = d.get("simulate")
    step = None
    if sim is not None:
        if not isinstance(sim, dict) or "recipe" not in sim or set(sim) - set(_SIMULATE_KEYS):
            raise InputError(f"expected a table with recipe (and samples, resolution), found {sim!r}", source=src,
                             field=f"{where}.simulate")
        step = SimulateStep(str(sim["recipe"]),
                            _number(sim.get("samples", COMMAND_DEFAULTS.samples), src, f"{where}.simulate.samples", int, 1),
                            _number(sim.get("resolution", COMMAND_DEFAULTS.resolution), src,
                                    f"{where}.simulate.resolution", int, 1))
    composite = d.get("composite", False)
    if not isinstance(composite, bool):
        raise InputError(f"expected true or false, found {composite!r}", source=src, field=f"{where}.composite")
    if composite and step is None:
        raise InputError("composite needs a simulate step", source=src, field=f"{where}.composite")
    prior_range = d.get("prior_range")
    if prior_range is not None and not isinstance(prior_range, str):
        raise InputError(f"expected \"START:END\", found {prior_range!r}", source=src, field=f"{where}.prior_range")
    return Shot(name=name, drawing=_path(d["drawing"], base, src, f"{where}.drawing"),
                prior=_path(d["prior"], base, src, f"{where}.prior"),
                camera=None if d.get("camera") is None else _path(d["camera"], base, src, f"{where}.camera"),
                view=view, focal=None if d.get("focal") is None else _number(d["focal"], src, f"{where}.focal", low=1),
                height=None if d.get("height") is None else _number(d["height"], src, f"{where}.height",
                                                                      low=INPUT_LIMITS.height_range[0]),
                levels=tuple(levels), prior_range=prior_range, weights=tuple(weights), simulate=step,
                composite=composite, where=where)


def read_shots(path: str | os.PathLike) -> tuple[Shot, ...]:
    """The shots of a shot list, validated; an error names the file and the shot's field."""
    p = check_regular_file(path, what="shot list (TOML)", max_bytes=INPUT_LIMITS.max_annotation_bytes)
    src = str(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError("not UTF-8 text; expected a TOML shot list", source=src) from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"malformed TOML: {exc}", source=src) from None
    unknown = sorted(set(doc) - {"defaults", "shot"})
    if unknown:
        raise InputError(f"unknown table(s) {', '.join(unknown)}; expected [defaults] and [[shot]]", source=src,
                         field=unknown[0])
    defaults = doc.get("defaults", {})
    if not isinstance(defaults, dict) or "name" in defaults:
        raise InputError("[defaults] must be a table without a name", source=src, field="defaults")
    entries = doc.get("shot", [])
    if not isinstance(entries, list) or not entries:
        raise InputError("no [[shot]] tables", source=src, field="shot")
    base = p.parent.absolute()
    for i, e in enumerate(entries):
        if not isinstance(e, dict):
            raise InputError(f"expected a [[shot]] table, found {e!r}"[:120], source=src, field=f"shot[{i}]")
    shots = tuple(_shot(e, defaults, base, src, f"shot[{i}]") for i, e in enumerate(entries))
    seen: dict[str, str] = {}
    for s in shots:
        if s.name in seen:
            raise InputError(f"the name {s.name!r} is also {seen[s.name]}'s; each shot needs its own", source=src,
                             field=f"{s.where}.name")
        seen[s.name] = s.where
    return shots
