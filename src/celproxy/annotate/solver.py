"""The solve run from the page: ``celproxy.commands.solve.run_solve`` in one background thread at a time."""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path

from ..errors import CelproxyError

__all__ = ["SolveJob"]


class SolveJob:
    """One solve at a time; its state is read by ``GET /api/solve``.

    ``state``: ``idle`` (never run), ``running``, ``done`` or ``failed`` (``error`` says why).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._finished = threading.Event()
        self._finished.set()
        self.state = "idle"
        self.error: str | None = None
        self.lines: list[str] = []
        self.started: float | None = None
        self.seconds: float | None = None
        self.run_id = 0
        self.step: str | None = None

    def status(self) -> dict:
        """``state``, ``error``, the summary ``lines``, ``run`` (a counter), ``seconds`` (when it ended) and,
        while it runs, ``step`` (what it is doing) and ``elapsed`` (seconds so far)."""
        with self._lock:
            running = self.state == "running"
            return {"state": self.state, "error": self.error, "lines": list(self.lines), "run": self.run_id,
                    "seconds": self.seconds, "step": self.step if running else None,
                    "elapsed": time.monotonic() - self.started if running and self.started else None}

    def set_step(self, text: str) -> None:
        """What the running solve is doing now (shown by the page while it polls)."""
        with self._lock:
            self.step = text

    def start(self, work: Callable[[], list[str]]) -> bool:
        """Run ``work`` (returning the summary's lines) in a thread; False when a solve is running."""
        with self._lock:
            if self.state == "running":
                return False
            self.state, self.error, self.lines, self.seconds, self.step = "running", None, [], None, None
            self.run_id += 1
            self.started = time.monotonic()
            self._finished.clear()
        threading.Thread(target=self._run, args=(work,), name="celproxy-solve", daemon=True).start()
        return True

    def _run(self, work: Callable[[], list[str]]) -> None:
        state, error, lines = "done", None, []
        try:
            lines = list(work())
        except CelproxyError as exc:
            state, error = "failed", str(exc)
        except Exception as exc:  # noqa: BLE001 - reported to the page, not swallowed
            state, error = "failed", f"{type(exc).__name__}: {exc}"
            traceback.print_exc()
        with self._lock:
            self.state, self.error, self.lines = state, error, lines
            self.seconds = time.monotonic() - (self.started or time.monotonic())
        self._finished.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until no solve runs (for tests and shutdown); False on timeout."""
        return self._finished.wait(timeout)


def solve_work(drawing_path: Path, prior: Path, out_dir: Path, view: tuple[float, float] | None,
               job: SolveJob | None = None) -> Callable[[], list[str]]:
    def work() -> list[str]:
        from ..commands.solve import run_solve

        _, _, lines = run_solve(drawing_path, prior, out_dir, view=view, levels=("points", "volumes"),
                                progress=None if job is None else job.set_step)
        return lines

    return work
