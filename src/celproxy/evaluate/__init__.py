"""The evaluation: how good the proxies are and how fast (``celproxy evaluate``).

:func:`run_evaluation` reproduces the paper's Section 5 on real motion capture (depth from the prior,
Fig. 19; the pose descriptor, Fig. 22; the subspace size, Fig. 23), sweeps the input's faults, runs the
whole chain on a real drawn walk, times every stage beside its baseline, and writes
``OUT/evaluation.md`` with its figures in ``OUT/figures/``.

Modules: :mod:`.data` (what is read, the full and quick settings), :mod:`.accuracy` (one drawing and
one prior through the chain, errors against the truth), :mod:`.drawn` (Watercolor-Man), :mod:`.speed`
(the benchmark, also ``python -m celproxy.evaluate.speed``), :mod:`.figures` (matplotlib, Agg),
:mod:`.report` (the markdown).
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path

from ..errors import CelproxyError
from .data import FULL, QUICK, Settings, default_data_dir, prior_by_key, resolve_data_dir

__all__ = ["run_evaluation", "measure", "write_report", "default_data_dir", "build_cases", "FULL", "QUICK"]

#: The names of the figures this package writes (an earlier run's that this run did not make are removed).
FIGURE_PREFIXES = ("depth_", "descriptor", "subspace", "sweep_", "drawn_", "speed")

#: Rough seconds per case by the prior's kind (the longest are started first).
_COST = {"hop": 45.0, "jump": 40.0, "shuffle": 8.0, "curved": 12.0, "walk": 6.0}


def build_cases(S: Settings):
    """The accuracy cases of a run: (depth cases, sweep cases)."""
    from ..config import SKELETON_WEIGHTS
    from .accuracy import Case

    common = dict(duration=S.duration, fps=S.fps, elevation=S.elevation, rerun_search=S.rerun_search)
    head = SKELETON_WEIGHTS.pca_dims
    dims = (head,) + tuple(p for p in S.pca_dims if p != head)
    depth = []
    for v in S.views:
        for key in S.priors:
            pca = dims if (v == 90.0 and key in S.descriptor_priors) else (head,)
            depth.append(Case("depth", key, v, key, pca_dims=pca, **common))
    sw = []
    p, v = S.sweep_prior, 90.0
    sw += [Case("noise", p, v, n, noise_px=n, **common) for n in S.noise_px if n > 0]
    sw += [Case("squash", p, v, a, squash=a, **common) for a in S.squash if a > 0]
    sw += [Case("missing", p, v, m, missing=m, **common) for m in S.missing if m > 0]
    if S.hidden_frames:
        sw.append(Case("hidden", p, v, S.hidden_frames, hide_frames=S.hidden_frames, **common))
    sw += [Case("focal", p, v, k, focal_factor=k, **common) for k in S.focal_factors]
    if S.twos:
        sw.append(Case("twos", p, v, "twos", on_twos=True, **common))
    return depth, sw


def _cost(case) -> float:
    c = _COST.get(prior_by_key(case.prior).kind, 8.0)
    return c * (1.5 if case.view == 90.0 else 1.0)


def run_evaluation(out_dir: Path, *, quick: bool = False, data_dir: Path | None = None,
                   progress: Callable[[str], None] | None = None, workers: int | None = None) -> dict:
    """Measure, and write ``out_dir/evaluation.md`` and ``out_dir/figures/*.png``.

    Parameters
    ----------
    out_dir : the folder to write (created if needed; e.g. the repository's ``docs``)
    quick : a short run (fewer priors, settings and frame counts; under a minute) — what the tests use
    data_dir : the shared data folder (holds ``mocap/`` and ``drawn/``); default ``../shared/data``
        beside the repository. An :class:`~celproxy.errors.InputError` when it, or a file it needs, is absent.
    progress : called with a line of text as the run goes
    workers : processes for the accuracy cases (default: 2, or 1 on a one-core machine)

    Returns
    -------
    dict: ``seconds``, ``markdown`` (path), ``figures`` (paths), ``failures`` (lines) and the key
    numbers of each section (``depth``, ``descriptor``, ``subspace``, ``sweeps``, ``drawn``, ``speed``).
    """
    t_start = time.perf_counter()
    if importlib.util.find_spec("matplotlib") is None:  # checked before minutes of measuring
        raise CelproxyError("celproxy evaluate draws its figures with matplotlib: pip install matplotlib")
    S = QUICK if quick else FULL
    n_workers = workers if workers is not None else max(1, min(S.workers, os.cpu_count() or 1))
    S = replace(S, workers=n_workers)
    data = resolve_data_dir(data_dir, S)
    say = progress or (lambda _m: None)
    measured = measure(S, data, say)
    return write_report(Path(out_dir), S, measured, t_start, say)


def measure(S: Settings, data: Path, say: Callable[[str], None]) -> dict:
    """Every measurement of a run: ``depth`` {(view, prior): case result}, ``sweeps`` {group: [(setting,
    result)]}, ``drawn`` (the real drawing), ``speed`` (rows), ``accuracy_seconds``."""
    from .accuracy import run_case
    from .drawn import run_drawn
    from .speed import run_speed

    t_start = time.perf_counter()
    depth_cases, sweep_cases = build_cases(S)
    cases = sorted(depth_cases + sweep_cases, key=_cost, reverse=True)
    results: dict = {}
    drawn = None
    n_workers = S.workers
    say(f"evaluate: {len(cases)} accuracy cases and the real drawing on {n_workers} worker(s)")
    if n_workers > 1:
        with ProcessPoolExecutor(max_workers=n_workers, mp_context=get_context("spawn")) as pool:
            futs = {pool.submit(run_drawn, str(data), S.drawn_priors): "drawn"}
            futs.update({pool.submit(run_case, c, str(data)): c for c in cases})
            for k, fut in enumerate(as_completed(futs), 1):
                key = futs[fut]
                try:
                    res = fut.result()
                except Exception as exc:  # a worker that died
                    res = {"case": key, "error": f"{type(exc).__name__}: {exc}"}
                if key == "drawn":
                    drawn = res
                else:
                    results[key] = res
                secs = res.get("seconds", {}).get("total") if key != "drawn" else None
                say(f"  [{k}/{len(futs)}] {'Watercolor-Man' if key == 'drawn' else key.name}"
                    f"{f' ({secs:.0f} s)' if secs else ''}{' FAILED: ' + res['error'] if res.get('error') else ''}")
        # a pool that broke (a worker killed, or a caller's script without a __main__ guard under spawn):
        # what it could not run is run here instead
        lost = [c for c, r in results.items() if "BrokenProcessPool" in str(r.get("error", ""))]
        if lost or drawn is None or "BrokenProcessPool" in str(drawn.get("error", "")):
            say(f"evaluate: the worker pool broke; running {len(lost)} case(s) here")
            if drawn is None or "BrokenProcessPool" in str(drawn.get("error", "")):
                drawn = None
            for c in lost:
                del results[c]
    if drawn is None:
        drawn = run_drawn(str(data), S.drawn_priors)
        say("  Watercolor-Man" + (f" FAILED: {drawn['error']}" if drawn.get("error") else ""))
    todo = [c for c in cases if c not in results]
    for k, c in enumerate(todo, 1):
        results[c] = run_case(c, str(data))
        say(f"  [{k}/{len(todo)}] {c.name}" + (f" FAILED: {results[c]['error']}" if results[c].get("error") else ""))
    t_acc = time.perf_counter() - t_start
    say(f"evaluate: accuracy done in {t_acc:.0f} s; speed benchmark for {', '.join(map(str, S.speed_sizes))} frames")
    from .matrix import TRUTHS, run_matrix

    t_mat = time.perf_counter()
    matrix = {mode: run_matrix(str(data), mode, S.matrix_truths or TRUTHS, S.matrix_priors, S.matrix_views,
                               workers=S.workers, say=say) for mode in S.matrix_modes}
    say(f"evaluate: prior x truth matrix done in {time.perf_counter() - t_mat:.0f} s")
    speed = run_speed(S.speed_sizes, data, S.baseline_frames, progress=say)
    from .effort import run_effort

    say("evaluate: annotation effort (markers suggested from keyframes)")
    effort = run_effort(data, held_out=not S.quick)
    depth = {(c.view, c.prior): results[c] for c in depth_cases if c in results}
    sweeps: dict = {}
    for c in sweep_cases:
        sweeps.setdefault(c.group, []).append((c.setting, results[c]))
    return {"depth": depth, "sweeps": sweeps, "drawn": drawn, "speed": speed, "accuracy_seconds": t_acc,
            "matrix": matrix, "effort": effort}


def write_report(out_dir: Path, S: Settings, measured: dict, t_start: float, say: Callable[[str], None]) -> dict:
    """The document and figures from :func:`measure`'s results, written into ``out_dir``."""
    from .report import build_report

    elapsed = time.perf_counter() - t_start
    command = "celproxy evaluate -o docs" + (" --quick" if S.quick else "")
    md, figs, summary = build_report(S, measured["depth"], measured["sweeps"], measured["drawn"], measured["speed"],
                                     elapsed, command, matrix=measured.get("matrix"), effort=measured.get("effort"))
    written = _write(out_dir, md, figs)
    summary["markdown"] = str(out_dir / "evaluation.md")
    summary["figures"] = [str(p) for p in written]
    summary["failures"] = [line[2:] for line in md.split("## What went wrong on the way", 1)[-1].splitlines()
                           if line.startswith("- ")]
    summary["seconds"] = time.perf_counter() - t_start
    summary["accuracy_seconds"] = measured["accuracy_seconds"]
    say(f"evaluate: wrote {summary['markdown']} and {len(written)} figures in {summary['seconds']:.0f} s")
    return summary


def _write(out_dir: Path, markdown: str, figures: dict[str, bytes]) -> list[Path]:
    """Write everything into a temporary folder beside ``out_dir``, then move each file into place
    (a failure before the move leaves the old document and figures as they were)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".evaluation-", dir=out_dir))
    try:
        (tmp / "figures").mkdir()
        for name, data in figures.items():
            (tmp / "figures" / name).write_bytes(data)
        (tmp / "evaluation.md").write_text(markdown, encoding="utf-8")
        fig_dir = out_dir / "figures"
        fig_dir.mkdir(exist_ok=True)
        written = []
        for name in sorted(figures):
            os.replace(tmp / "figures" / name, fig_dir / name)
            written.append(fig_dir / name)
        os.replace(tmp / "evaluation.md", out_dir / "evaluation.md")
        for old in fig_dir.glob("*.png"):  # figures of an earlier run that this one did not make
            if old.name not in figures and old.name.startswith(FIGURE_PREFIXES):
                old.unlink()
        return written
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
