"""Checks against Blender, run as the ``bpy`` Python module in a subprocess.

This package's :mod:`~celproxy.blender.bvh_import` imports ``bpy`` (Blender as a Python module) —
but only when it runs as a script, in its own process. Nothing else in celproxy imports ``bpy``,
and this ``__init__`` does not either: ``bpy`` is heavy, loads Blender's own libraries, and pins
``numpy<2``, so the calling process only starts a subprocess (:func:`run_bvh_import`) and reads its
JSON. ``bpy`` is an optional dependency; :func:`blender_available` says whether it is installed
without importing it.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["blender_available", "run_bvh_import", "BlenderError"]


class BlenderError(RuntimeError):
    """The Blender subprocess failed (its exit status and stderr are in the message)."""


def blender_available() -> bool:
    """Whether the ``bpy`` module can be imported by this interpreter (found, not imported)."""
    try:
        return importlib.util.find_spec("bpy") is not None
    except (ImportError, ValueError):
        return False


def run_bvh_import(bvh_path: str | os.PathLike, timeout: float = 300) -> dict[str, Any]:
    """Import ``bvh_path`` with Blender's own BVH importer, in a subprocess, and return what it saw.

    Runs ``sys.executable -m celproxy.blender.bvh_import BVH OUT.json`` and returns the parsed JSON
    (see :mod:`celproxy.blender.bvh_import` for its keys: ``frames``, ``bones``, ``tails``, ...), with
    positions in celproxy's world (Y up, metres as written in the file).

    Raises BlenderError when ``bpy`` is not installed, when the subprocess fails or times out, or
    when it writes no JSON; the message carries the subprocess's stderr.
    """
    bvh_path = Path(bvh_path)
    if not blender_available():
        raise BlenderError(f"the bpy module (Blender as a Python module) is not installed for {sys.executable}")
    with tempfile.TemporaryDirectory(prefix="celproxy-blender-") as tmp:
        out = Path(tmp) / "bones.json"
        cmd = [sys.executable, "-m", "celproxy.blender.bvh_import", str(bvh_path.resolve()), str(out)]
        try:
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=tmp)
        except subprocess.TimeoutExpired as exc:
            err = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else (exc.stderr or "")
            raise BlenderError(f"Blender BVH import of {bvh_path} timed out after {timeout} s; stderr:\n{err[-4000:]}") from None
        if res.returncode != 0:
            raise BlenderError(
                f"Blender BVH import of {bvh_path} failed with exit status {res.returncode}; stderr:\n{res.stderr[-4000:]}"
            )
        if not out.exists():
            raise BlenderError(f"Blender BVH import of {bvh_path} wrote no JSON; stderr:\n{res.stderr[-4000:]}")
        return json.loads(out.read_text(encoding="utf-8"))
