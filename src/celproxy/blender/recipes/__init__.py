"""Simulation recipes: each module here adds elements to a proxy's Blender scene.

A recipe is a module with a one-line ``DESCRIPTION`` and ``build(ctx)``, which receives the
:class:`~celproxy.blender.scene.SceneContext` (camera, collision volumes, attachment-point empties,
ground), adds its objects and appends the ones to render to ``ctx.elements``. It imports ``bpy``
inside ``build`` so that the list of recipes can be read without Blender. Adding a recipe is adding
a file here.
"""

from __future__ import annotations

import importlib
import pkgutil
from types import ModuleType

from ...errors import InputError

__all__ = ["available", "load"]


def available() -> dict[str, str]:
    """Recipe name → its one-line description, for every module in this package."""
    out = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
        if not info.name.startswith("_"):
            out[info.name] = importlib.import_module(f"{__name__}.{info.name}").DESCRIPTION
    return out


def load(name: str) -> ModuleType:
    """The recipe module ``name``; an unknown name is an InputError listing the recipes there are."""
    names = available()
    if name not in names:
        raise InputError(f"unknown recipe {name!r}; recipes: {', '.join(names)}", field="recipe")
    return importlib.import_module(f"{__name__}.{name}")
