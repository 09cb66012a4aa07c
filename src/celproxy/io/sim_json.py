"""The ``celproxy.sim`` file (v1): what ``celproxy simulate`` rendered, read by ``celproxy composite``.

``SIM_DIR/sim.json`` lists, per drawn frame that was rendered, the beauty pass Υʳ (RGBA PNG, straight
alpha, sRGB), the depth pass Δʳ (one-channel ``Z`` OpenEXR, camera-space z in ``depth_units``, ``inf``
where nothing was rendered) and, optionally, the occlusion ηʳ of the added elements (8-bit gray PNG).
Paths are relative to the sim folder. See ``docs/compositing.md``.

Unknown top-level fields are kept (in :attr:`SimRun.extras`) and written back; unknown fields in a
frame entry are rejected (they are most often typos).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError
from .atomic import atomic_write_json
from .jsonfile import as_fps, as_image_size, check_header, load_json

__all__ = ["FORMAT", "VERSIONS", "DEPTH_UNITS", "SimFrame", "SimRun", "read_sim", "sim_from_dict", "sim_to_dict",
           "write_sim", "check_sim_files"]

FORMAT = "celproxy.sim"
VERSIONS = (1,)
#: Depth units a sim may use, and the factor that turns metres into them.
DEPTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 100.0, "mm": 1000.0}

_FRAME = {"frame", "beauty", "depth", "mask"}
_KNOWN = {"format", "version", "recipe", "scene", "proxy", "image_size", "fps", "depth_units", "frames",
          "render", "bake"}


@dataclass(frozen=True)
class SimFrame:
    """One rendered frame.

    frame : 0-based index of the drawn frame it renders.
    beauty, depth : paths of the beauty PNG and the depth EXR (resolved against the sim folder).
    mask : path of the occlusion PNG ηʳ, or None (then the beauty's alpha is ηʳ).
    """

    frame: int
    beauty: str
    depth: str
    mask: str | None = None


@dataclass(frozen=True)
class SimRun:
    """The contents of a ``sim.json``.

    image_size : (width, height) of the renders, pixels. fps : frame rate.
    depth_units : unit of the depth EXRs (``m``, ``cm`` or ``mm``); :attr:`depth_scale` turns metres
        into it. proxy : path of the proxy file the scene was built from (resolved), scene : the
        Blender file (resolved) or None, recipe : the simulation recipe's name or None.
    frames : the rendered frames, in increasing drawn-frame order.
    render, bake : free-form timing information. extras : other top-level fields, kept as read.
    source : the file read (for messages), or None.
    """

    image_size: tuple[int, int]
    fps: float
    depth_units: str
    proxy: str
    frames: tuple[SimFrame, ...]
    recipe: str | None = None
    scene: str | None = None
    render: dict = field(default_factory=dict)
    bake: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)
    source: str | None = None

    @property
    def depth_scale(self) -> float:
        """Metres → ``depth_units`` (1 for ``m``)."""
        return DEPTH_UNITS[self.depth_units]

    @property
    def frame_indices(self) -> tuple[int, ...]:
        return tuple(f.frame for f in self.frames)


def _path(v: Any, *, base: Path, source: str, field: str, frame: int | None = None, optional: bool = False) -> str | None:
    if v is None and optional:
        return None
    if not isinstance(v, str) or not v:
        raise InputError(f"expected a path (a string, relative to the sim folder), found {v!r}",
                         source=source, frame=frame, field=field)
    return str(Path(v) if os.path.isabs(v) else base / v)


def read_sim(path: str | os.PathLike) -> SimRun:
    """Read and validate ``sim.json`` (a file, or a sim folder that holds one)."""
    p = Path(path)
    if p.is_dir():
        p = p / "sim.json"
    return sim_from_dict(load_json(p), source=str(p), base=p.parent)


def sim_from_dict(doc: Any, *, source: str = "<sim>", base: Path | None = None) -> SimRun:
    """Validate a ``celproxy.sim`` document; paths are resolved against ``base`` (the sim folder)."""
    base = Path(".") if base is None else Path(base)
    check_header(doc, FORMAT, VERSIONS, source)
    size = as_image_size(doc.get("image_size"), source=source)
    fps = as_fps(doc.get("fps"), source=source)
    units = doc.get("depth_units", "m")
    if units not in DEPTH_UNITS:
        raise InputError(f"expected one of {', '.join(repr(u) for u in DEPTH_UNITS)}, found {units!r}",
                         source=source, field="depth_units")
    proxy = _path(doc.get("proxy"), base=base, source=source, field="proxy")
    scene = _path(doc.get("scene"), base=base, source=source, field="scene", optional=True)
    recipe = doc.get("recipe")
    if recipe is not None and not isinstance(recipe, str):
        raise InputError(f"expected the recipe's name (a string), found {recipe!r}", source=source, field="recipe")
    for key in ("render", "bake"):
        if doc.get(key) is not None and not isinstance(doc.get(key), dict):
            raise InputError("expected an object (free-form timing information)", source=source, field=key)
    frames = doc.get("frames")
    if not isinstance(frames, list):  # empty when the scene was only baked (simulate --no-render)
        raise InputError("expected a list of rendered frames {frame, beauty, depth, mask}",
                         source=source, field="frames")
    out: list[SimFrame] = []
    for k, fr in enumerate(frames):
        fld = f"frames[{k}]"
        if not isinstance(fr, dict):
            raise InputError("expected an object {frame, beauty, depth, mask}", source=source, field=fld)
        extra = set(fr) - _FRAME
        if extra:
            raise InputError(f"unknown field(s) {', '.join(sorted(extra))}; expected {', '.join(sorted(_FRAME))}",
                             source=source, field=f"{fld}.{sorted(extra)[0]}")
        idx = fr.get("frame")
        if isinstance(idx, bool) or not isinstance(idx, int) or idx < 0:
            raise InputError(f"expected the 0-based drawn frame index (a whole number >= 0), found {idx!r}",
                             source=source, field=f"{fld}.frame")
        if out and idx <= out[-1].frame:
            raise InputError(f"frame {idx} follows frame {out[-1].frame}; expected increasing frame indices, each once",
                             source=source, frame=idx, field=f"{fld}.frame")
        paths = {key: _path(fr.get(key), base=base, source=source, frame=idx, field=f"{fld}.{key}",
                            optional=(key == "mask"))
                 for key in ("beauty", "depth", "mask")}
        out.append(SimFrame(idx, paths["beauty"], paths["depth"], paths["mask"]))
    return SimRun(
        image_size=(size[0], size[1]), fps=fps, depth_units=units, proxy=proxy, frames=tuple(out),
        recipe=recipe, scene=scene, render=dict(doc.get("render") or {}), bake=dict(doc.get("bake") or {}),
        extras={k: v for k, v in doc.items() if k not in _KNOWN}, source=source,
    )


def check_sim_files(run: SimRun) -> None:
    """Every file a sim names exists (the proxy, and each frame's beauty, depth and mask)."""
    src = run.source or "<sim>"
    if not Path(run.proxy).is_file():
        raise InputError(f"the proxy file {run.proxy} does not exist", source=src, field="proxy")
    for k, fr in enumerate(run.frames):
        for key in ("beauty", "depth", "mask"):
            p = getattr(fr, key)
            if p is not None and not Path(p).is_file():
                raise InputError(f"the {key} file {p} does not exist", source=src, frame=fr.frame,
                                 field=f"frames[{k}].{key}")


def _rel(path: str | None, base: Path) -> str | None:
    if path is None:
        return None
    try:
        return Path(os.path.relpath(Path(path).absolute(), base.absolute())).as_posix()
    except ValueError:  # another drive (Windows)
        return Path(path).as_posix()


def sim_to_dict(run: SimRun, base: str | os.PathLike | None = None) -> dict:
    """The JSON document of ``run``; paths relative to ``base`` (the sim folder, default: as stored)."""
    b = None if base is None else Path(base)

    def rel(p):
        return p if b is None or p is None else _rel(p, b)

    frames = []
    for fr in run.frames:
        d = {"frame": fr.frame, "beauty": rel(fr.beauty), "depth": rel(fr.depth)}
        if fr.mask is not None:
            d["mask"] = rel(fr.mask)
        frames.append(d)
    doc = {
        "format": FORMAT, "version": 1,
        "recipe": run.recipe, "scene": rel(run.scene), "proxy": rel(run.proxy),
        "image_size": list(run.image_size), "fps": run.fps, "depth_units": run.depth_units,
        "frames": frames, "render": dict(run.render), "bake": dict(run.bake),
    }
    for k, v in run.extras.items():
        doc.setdefault(k, v)
    return doc


def write_sim(run: SimRun, path: str | os.PathLike) -> None:
    """Write ``sim.json`` atomically; paths are made relative to its folder."""
    path = Path(path)
    atomic_write_json(path, sim_to_dict(run, path.parent))
