"""``celproxy batch SHOTS.toml -o OUT_DIR``: a studio's shots, each solved (and simulated, composited) as
one task on a Dask cluster.

Every shot (:mod:`celproxy.io.shots`) becomes ``OUT_DIR/NAME/``: ``solve/`` (what ``celproxy solve``
writes), with a simulate step ``sim/``, with composite ``composite/``, and ``shot.json`` (status, content
hash, times, the figures of its report). A shot folder is written as a whole
(:func:`celproxy.io.outdir.output_folder`): a run killed half-way leaves the finished shots whole and the
others absent.

Resumable: a shot's content hash covers its settings, celproxy's version and the bytes of every input
(the drawing, its images and segmentations, the prior clip or every clip of a library folder, the
camera). A shot whose ``shot.json`` records the same hash and status ``ok`` is skipped, without starting
a cluster when every shot is. Shots that fail before any work (a missing or malformed drawing) are
reported from the client; the others run as Dask tasks: a ``LocalCluster`` of ``workers`` processes
with one thread each, or the scheduler at ``scheduler``. A task whose worker dies is retried by the
scheduler (``distributed.scheduler.allowed-failures``); one that still fails is reported with its one
line, and the other shots go on. The summary: ``OUT_DIR/batch.json`` and ``OUT_DIR/batch.md``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import __version__
from ..config import COMMAND_DEFAULTS
from ..errors import CelproxyError, InputError, Interrupted, describe_error
from ..io.shots import Shot, read_shots

__all__ = ["ShotOutcome", "BatchResult", "shot_inputs", "shot_hash", "run_shot", "run_batch"]

SHOT_FILE = "shot.json"
SHOT_FORMAT = "celproxy.shot"


@dataclass(frozen=True)
class ShotOutcome:
    """One shot's outcome: ``status`` ok, skipped, failed or interrupted; ``error`` its one line; ``seconds`` its run
    (0 when skipped); ``figures`` from its report (reprojection, prior fit, warnings)."""

    name: str
    status: str
    seconds: float = 0.0
    error: str | None = None
    figures: dict | None = None
    hash: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "status": self.status, "seconds": round(self.seconds, 3), "error": self.error,
                "figures": self.figures, "hash": self.hash}


@dataclass(frozen=True)
class BatchResult:
    """What :func:`run_batch` did: per shot its outcome (in the shot list's order), the wall time, where
    the summary went, and leftover temporary folders of killed runs (hidden, ``.NAME.*``)."""

    shots: tuple[ShotOutcome, ...]
    seconds: float
    summary: tuple[Path, Path]
    leftovers: tuple[str, ...] = ()

    def count(self, status: str) -> int:
        return sum(s.status == status for s in self.shots)


def check_shot_values(shot: Shot, shots_file: Path) -> None:
    """Refuse (InputError naming the shot list and ``shot[i].FIELD``) the values that its solve or
    simulation would refuse on a worker: the levels, the weights, the prior range, the recipe."""
    from ..blender.recipes import available
    from ..pipeline import check_levels
    from .options import parse_range, parse_weights

    def refuse(key: str, exc: InputError | None = None, message: str | None = None):
        raise InputError(message or exc.message, source=str(shots_file), field=f"{shot.where}.{key}")

    for key, check in (("levels", lambda: check_levels(shot.levels)), ("weights", lambda: parse_weights(shot.weights)),
                       ("prior_range", lambda: parse_range(shot.prior_range))):
        try:
            check()
        except InputError as exc:
            refuse(key, exc)
    if shot.simulate is not None and shot.simulate.recipe not in available():
        refuse("simulate.recipe", message=f"unknown recipe {shot.simulate.recipe!r}; recipes: {', '.join(available())}")


def shot_inputs(shot: Shot) -> list[Path]:
    """Every file a shot reads, in a fixed order (raises InputError for a missing or bad drawing)."""
    from ..io.drawing_json import drawing_files, read_drawing

    drawing = read_drawing(shot.drawing)
    files = [Path(p) for p in drawing_files(shot.drawing, drawing) if p is not None]
    prior = Path(shot.prior)
    if prior.is_dir():
        from ..io.library import find_bvh

        files += sorted(find_bvh(prior))
    else:
        files.append(prior)
    if shot.camera is not None:
        files.append(Path(shot.camera))
    return files


def shot_hash(shot: Shot, inputs: list[Path] | None = None) -> str:
    """The content hash of a shot: its settings, celproxy's version and its inputs' bytes (SHA-256).
    ``inputs``: :func:`shot_inputs` of the shot when the caller has them."""
    h = hashlib.sha256()
    h.update(json.dumps({"celproxy": __version__, "settings": shot.settings()}, sort_keys=True).encode())
    for f in shot_inputs(shot) if inputs is None else inputs:
        h.update(str(f.name).encode() + b"\0")
        if f.is_file():
            with open(f, "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
        else:
            h.update(b"<missing>")
    return h.hexdigest()


def _recorded(out_dir: Path, name: str) -> dict | None:
    p = out_dir / name / SHOT_FILE
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("format") != SHOT_FORMAT:
        return None
    from ..io.outdir import missing_files

    if missing_files(out_dir / name):  # an output removed since: the shot is done again
        return None
    return doc


def _figures(report: dict) -> dict:
    rep = report.get("reprojection") or {}
    view = report.get("view") or {}
    return {"frames": report.get("frames"), "reprojection_max_px": rep.get("max_px"),
            "prior_reprojection_rms_px": report.get("prior_reprojection_rms_px"),
            "camera_estimated": report.get("camera_estimated"),
            "view": [view.get("azimuth"), view.get("elevation")] if view else None,
            "warnings": len(report.get("warnings") or [])}


def run_shot(shot: Shot, out_dir: str | os.PathLike, digest: str) -> ShotOutcome:
    """Solve one shot (and simulate, composite) into ``out_dir/shot.name`` as a whole. Runs in a worker;
    returns its outcome (a celproxy error is a failed outcome, not an exception)."""
    from threadpoolctl import threadpool_limits

    from ..io.atomic import atomic_write_json
    from ..io.outdir import output_folder
    from .composite import run_composite
    from .simulate import run_simulate
    from .solve import run_solve

    out = Path(out_dir) / shot.name
    t0 = time.perf_counter()
    times: dict[str, float] = {}
    try:
        with threadpool_limits(1), output_folder(out, inputs=shot_inputs(shot)) as tmp:
            t = time.perf_counter()
            run = run_solve(shot.drawing, shot.prior, tmp / "solve", view=shot.view, camera_path=shot.camera,
                            levels=shot.levels, focal=shot.focal, height=shot.height, prior_range=shot.prior_range,
                            weights=shot.weights)
            times["solve"] = time.perf_counter() - t
            if shot.simulate is not None:
                t = time.perf_counter()
                run_simulate(tmp / "solve", shot.simulate.recipe, tmp / "sim", samples=shot.simulate.samples,
                             resolution=shot.simulate.resolution)
                times["simulate"] = time.perf_counter() - t
            if shot.composite:
                t = time.perf_counter()
                run_composite(shot.drawing, tmp / "sim", tmp / "composite", video="mp4")
                times["composite"] = time.perf_counter() - t
            figures = _figures(json.loads((tmp / "solve" / "report.json").read_text(encoding="utf-8")))
            seconds = time.perf_counter() - t0
            atomic_write_json(tmp / SHOT_FILE, {"format": SHOT_FORMAT, "version": 1, "name": shot.name, "status": "ok",
                                                "hash": digest, "celproxy": __version__, "seconds": seconds,
                                                "step_seconds": times, "figures": figures,
                                                "summary": run.lines})
        return ShotOutcome(shot.name, "ok", seconds, None, figures, digest)
    except (CelproxyError, OSError) as exc:
        return ShotOutcome(shot.name, "failed", time.perf_counter() - t0, describe_error(exc), None, digest)


def _summary_md(res: list[ShotOutcome], seconds: float, shots_file: Path) -> str:
    lines = [f"# celproxy batch: {shots_file.name}", "",
             f"{len(res)} shots: {sum(r.status == 'ok' for r in res)} ok, {sum(r.status == 'skipped' for r in res)} "
             f"skipped (unchanged), {sum(r.status == 'failed' for r in res)} failed; {seconds:.1f} s", "",
             "| shot | status | seconds | frames | reprojection max (px) | prior RMS (px) | warnings | error |",
             "|---|---|---|---|---|---|---|---|"]
    for r in res:
        f = r.figures or {}

        def num(v, fmt):
            return "" if v is None else format(v, fmt)

        err = (r.error or "").replace("|", "\\|")
        lines.append(f"| {r.name} | {r.status} | {r.seconds:.1f} | {num(f.get('frames'), 'd')} | "
                     f"{num(f.get('reprojection_max_px'), '.4f')} | {num(f.get('prior_reprojection_rms_px'), '.2f')} | "
                     f"{num(f.get('warnings'), 'd')} | {err} |")
    return "\n".join(lines) + "\n"


def run_batch(shots_file: str | os.PathLike, out_dir: str | os.PathLike, *, scheduler: str | None = None,
              workers: int = COMMAND_DEFAULTS.workers, progress: Callable[[int, int], None] | None = None) -> BatchResult:
    """Run every shot of ``shots_file`` into ``out_dir`` (see the module's docstring).

    ``scheduler``: the address of a running Dask scheduler (``tcp://host:8786``); None starts a
    ``LocalCluster`` of ``workers`` processes, one thread each. ``progress(done, total)`` is called as
    shots finish.
    """
    from ..io.outdir import check_not_input

    t0 = time.perf_counter()
    shots_file = Path(shots_file)
    shots = read_shots(shots_file)
    if workers < 1:
        raise InputError(f"expected at least 1 worker, got {workers}", field="workers")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError("exists and is not a folder; choose another output folder", source=str(out_dir))
    outcomes: dict[str, ShotOutcome] = {}
    todo: list[tuple[Shot, str]] = []
    check_not_input(out_dir, [shots_file])
    for shot in shots:  # the values a worker would refuse, refused here before any work, naming the field
        check_shot_values(shot, shots_file)
    for shot in shots:  # the client's part: hash, skip, or fail before any work
        try:
            inputs = shot_inputs(shot)
        except (CelproxyError, OSError) as exc:
            outcomes[shot.name] = ShotOutcome(shot.name, "failed", 0.0, describe_error(exc))
            continue
        # an output folder that holds or is an input is the batch's mistake, not the shot's: refused at once
        check_not_input(out_dir, inputs)
        try:
            check_not_input(out_dir / shot.name, inputs)
            digest = shot_hash(shot, inputs)
        except (CelproxyError, OSError) as exc:
            outcomes[shot.name] = ShotOutcome(shot.name, "failed", 0.0, describe_error(exc))
            continue
        rec = _recorded(out_dir, shot.name)
        if rec is not None and rec.get("status") == "ok" and rec.get("hash") == digest:
            outcomes[shot.name] = ShotOutcome(shot.name, "skipped", 0.0, None, rec.get("figures"), digest)
        else:
            todo.append((shot, digest))
    done = len(outcomes)
    if progress:
        progress(done, len(shots))
    if todo:
        out_dir.mkdir(parents=True, exist_ok=True)
        from dask.distributed import Client, LocalCluster, as_completed

        before = {p.name for p in out_dir.iterdir()}
        interrupted = False
        cluster = None if scheduler else LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                                      dashboard_address=None)
        try:
            with Client(scheduler or cluster) as client:
                futures = {client.submit(run_shot, shot, str(out_dir.absolute()), digest, key=f"shot-{shot.name}-{digest[:12]}",
                                         pure=False): shot for shot, digest in todo}
                for fut in as_completed(futures):
                    shot = futures[fut]
                    try:
                        outcomes[shot.name] = fut.result()
                    except Exception as exc:  # the task itself failed (a worker died past its retries, a bug)
                        outcomes[shot.name] = ShotOutcome(shot.name, "failed", 0.0,
                                                          f"{type(exc).__name__}: {describe_error(exc)}")
                    done += 1
                    if progress:
                        progress(done, len(shots))
        except (Interrupted, KeyboardInterrupt):  # Ctrl-C, SIGTERM: what finished summarised, the rest interrupted
            interrupted = True
            for shot, _ in todo:
                outcomes.setdefault(shot.name, ShotOutcome(shot.name, "interrupted", 0.0, "the batch was interrupted"))
            raise
        finally:
            if cluster is not None:
                cluster.close()  # its workers are stopped (killed after a grace period) ...
                # ... so the temporary folders this run's shots were writing are nobody's now: removed (a shot
                # outside them is whole or untouched, output_folder's promise)
                names = [shot.name for shot, _ in todo]
                for p in out_dir.iterdir():
                    # (not a ".NAME.old." folder: the earlier output, moved aside during a replace)
                    if (p.name not in before and p.is_dir() and not p.is_symlink()
                            and any(p.name.startswith(f".{n}.") and not p.name.startswith(f".{n}.old.") for n in names)):
                        shutil.rmtree(p, ignore_errors=True)
            if interrupted:
                _write_summary(out_dir, shots_file, [outcomes[s.name] for s in shots], time.perf_counter() - t0,
                               shots)
    ordered = [outcomes[s.name] for s in shots]
    seconds = time.perf_counter() - t0
    leftovers = _write_summary(out_dir, shots_file, ordered, seconds, shots)
    return BatchResult(tuple(ordered), seconds, (out_dir / "batch.json", out_dir / "batch.md"), tuple(leftovers))


def _write_summary(out_dir: Path, shots_file: Path, ordered: list[ShotOutcome], seconds: float,
                   shots: tuple[Shot, ...]) -> list[str]:
    """batch.json and batch.md (atomically); returns the leftover temporary folders of killed runs."""
    from ..io.atomic import atomic_write_json, atomic_write_text

    out_dir.mkdir(parents=True, exist_ok=True)
    leftovers = sorted(p.name for p in out_dir.iterdir()
                       if p.is_dir() and p.name.startswith(".") and any(p.name.startswith(f".{s.name}.") for s in shots))
    atomic_write_json(out_dir / "batch.json", {
        "format": "celproxy.batch", "version": 1, "shots_file": str(shots_file), "celproxy": __version__,
        "seconds": seconds, "shots": [o.to_dict() for o in ordered], "leftover_temporary_folders": leftovers})
    atomic_write_text(out_dir / "batch.md", _summary_md(ordered, seconds, shots_file))
    return leftovers
