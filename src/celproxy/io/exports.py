"""The solve's 3D files, written together: ``proxy.glb``, ``proxy.usdc`` (or ``proxy.usda``) and,
with a skeleton, ``skeleton.bvh`` and ``skeleton.glb`` (docs/formats.md). For a long sequence the USD
stage is written by a child process at the same time as the others
(:func:`celproxy.io.usd.usd_written_aside`; ``OUTPUT_RULES.usd_aside_frames``)."""

from __future__ import annotations

import os
from collections.abc import Callable
from contextlib import nullcontext
from pathlib import Path

from ..config import OUTPUT_RULES
from ..core.motion import Motion
from ..proxies.model import Proxy

__all__ = ["write_exports"]


def write_exports(proxy: Proxy, motion: Motion | None, folder: str | os.PathLike, *, usd_ascii: bool = False,
                  aside: bool | None = None, others: Callable[[], list[str]] | None = None) -> list[str]:
    """Write the 3D files of ``proxy`` (and of the skeleton's ``motion``, if any) into ``folder``, each
    atomically; returns their names, after those ``others()`` returns (a caller's own files, written
    first, while the USD stage is written aside). ``aside``: write the USD stage in a child process
    (default: from ``OUTPUT_RULES.usd_aside_frames`` frames on)."""
    from .bvh import write_bvh
    from .gltf import write_proxy_glb
    from .gltf_skin import write_skeleton_glb
    from .usd import usd_written_aside, write_proxy_usd

    folder = Path(folder)
    usd = "proxy.usda" if usd_ascii else "proxy.usdc"
    if aside is None:
        aside = proxy.n_frames >= OUTPUT_RULES.usd_aside_frames
    written = []
    with usd_written_aside(proxy, folder / usd) if aside else nullcontext():
        if others is not None:
            written += others()
        written += ["proxy.glb", usd]
        write_proxy_glb(proxy, folder / "proxy.glb")
        if motion is not None:
            write_bvh(motion, folder / "skeleton.bvh")
            write_skeleton_glb(motion, folder / "skeleton.glb")
            written += ["skeleton.bvh", "skeleton.glb"]
    if not aside:
        write_proxy_usd(proxy, folder / usd)
    return written
