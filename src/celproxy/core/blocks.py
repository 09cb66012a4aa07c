"""Frame blocks: a long sequence processed FRAME_BLOCK frames at a time (each block's arrays stay in
cache, its temporaries small), on up to FRAME_THREADS threads where the blocks are independent.

numpy lets go of the interpreter lock inside its array operations, so two threads over the blocks of
level 3 run about 1.3× faster on 2 cores (measured at 20,000 frames). Fewer threads where the process
is told so (``OMP_NUM_THREADS``, which Dask's workers set to 1) or has fewer cores.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TypeVar

from ..config import FRAME_BLOCK, FRAME_THREADS

__all__ = ["frame_blocks", "map_blocks", "block_threads"]

T = TypeVar("T")


def frame_blocks(n_frames: int) -> list[slice]:
    """The blocks of FRAME_BLOCK frames covering ``n_frames`` (the last one shorter)."""
    return [slice(lo, min(lo + FRAME_BLOCK, n_frames)) for lo in range(0, n_frames, FRAME_BLOCK)]


def block_threads() -> int:
    """Threads for independent frame blocks: FRAME_THREADS, at most ``OMP_NUM_THREADS`` and the cores
    this process may use."""
    n = FRAME_THREADS
    try:
        n = min(n, int(os.environ.get("OMP_NUM_THREADS", n)))
    except ValueError:
        pass
    if hasattr(os, "sched_getaffinity"):
        n = min(n, len(os.sched_getaffinity(0)))
    return max(1, n)


def map_blocks(fn: Callable[[slice], T], n_frames: int) -> list[T]:
    """``fn(block)`` for every frame block, in order; on :func:`block_threads` threads when there are
    several blocks. ``fn`` must only write to its own block's frames."""
    blocks = frame_blocks(n_frames)
    threads = block_threads()
    if len(blocks) < 2 or threads < 2:
        return [fn(b) for b in blocks]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(threads) as ex:
        return list(ex.map(fn, blocks))
