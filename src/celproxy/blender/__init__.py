"""Blender (the ``bpy`` Python module), always in a subprocess.

The modules that import ``bpy`` run as scripts in their own process: :mod:`.bvh_import` (Blender's
BVH importer, to check our skeletons) and :mod:`.simulate_job` (which uses :mod:`.scene` and the
:mod:`.recipes` to build, bake and render a proxy's scene). Nothing else in celproxy imports
``bpy``, and this ``__init__`` does not either: ``bpy`` is heavy, loads Blender's own libraries and
pins ``numpy<2``, so the calling process starts a subprocess (:func:`run_bvh_import`,
:func:`run_simulation_job`) and reads its JSON. :mod:`.convert` (numpy only) maps celproxy's world
and cameras to Blender's. ``bpy`` is an optional dependency; :func:`blender_available` says whether
it is installed without importing it.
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

from ..errors import BlenderError, InputError

__all__ = ["blender_available", "run_bvh_import", "run_simulation_job", "BlenderError"]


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


#: The simulation job's exit status when the recipe cannot be built for this proxy (it says why).
RECIPE_FAILED = 3
#: Lines the simulation job prints to report progress: ``@@celproxy <stage> <done> <total>``.
PROGRESS_PREFIX = "@@celproxy "


def run_simulation_job(job: dict[str, Any], workdir: str | os.PathLike, timeout: float = 3600,
                       on_progress=None) -> dict[str, Any]:
    """Run :mod:`celproxy.blender.simulate_job` on ``job`` in a Blender subprocess; return its result.

    ``job`` is written to ``workdir/job.json``; the job writes its outputs into ``job["out"]``.
    ``on_progress(stage, done, total)`` is called for each progress line the job prints. Raises
    BlenderError (with the end of Blender's output) when ``bpy`` is missing or the job fails.
    """
    if not blender_available():
        raise BlenderError(f"the bpy module (Blender as a Python module) is not installed for {sys.executable}; "
                           "install celproxy[blender] (Python 3.11)")
    workdir = Path(workdir)
    job_path = workdir / "job.json"
    job_path.write_text(json.dumps(job, indent=2), encoding="utf-8")
    cmd = [sys.executable, "-u", "-m", "celproxy.blender.simulate_job", str(job_path)]
    tail: list[str] = []
    import threading

    with subprocess.Popen(cmd, cwd=workdir, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          errors="replace") as proc:
        timer = threading.Timer(timeout, proc.kill)  # a watchdog: Blender may hang without printing
        timer.start()
        try:
            for line in proc.stdout:  # type: ignore[union-attr]
                if line.startswith(PROGRESS_PREFIX):
                    stage, done, total = line[len(PROGRESS_PREFIX):].split()
                    if on_progress is not None:
                        on_progress(stage, int(done), int(total))
                else:
                    tail = (tail + [line])[-60:]
            rc = proc.wait()
        finally:
            timed_out = not timer.is_alive() and proc.returncode is not None and proc.returncode < 0
            timer.cancel()
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    if timed_out:
        raise BlenderError(f"the Blender simulation timed out after {timeout} s; its output ended:\n{''.join(tail)[-4000:]}")
    result = Path(job["out"]) / "job_result.json"
    if rc == RECIPE_FAILED and result.exists():
        raise InputError(f"recipe {job.get('recipe')!r}: {json.loads(result.read_text(encoding='utf-8'))['error']}",
                         source=str(job.get("proxy")))
    if rc != 0 or not result.exists():
        raise BlenderError(f"the Blender simulation failed (exit status {rc}); its output ended:\n{''.join(tail)[-4000:]}")
    return json.loads(result.read_text(encoding="utf-8"))
