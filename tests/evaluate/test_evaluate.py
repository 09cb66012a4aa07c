"""`celproxy evaluate`: the quick run writes every section of docs/evaluation.md and its figures."""

from __future__ import annotations

import os
import re
import struct

import numpy as np
import pytest
from conftest import DATA

from celproxy.errors import InputError

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SECTIONS = (
    "# Evaluation",
    "## 1. Depth from the prior (paper Fig. 19)",
    "## 2. The pose descriptor (paper Fig. 22)",
    "## 3. Subspace size (paper Fig. 23)",
    "## 4. Robustness sweeps",
    "## 5. Real drawings: Watercolor-Man",
    "## 6. Speed",
    "## What went wrong on the way",
)


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_MAGIC and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    if not DATA.exists():
        pytest.skip(f"shared data not found at {DATA}")
    pytest.importorskip("matplotlib")
    from celproxy.evaluate import run_evaluation

    out = tmp_path_factory.mktemp("evaluation")
    lines: list[str] = []
    summary = run_evaluation(out, quick=True, progress=lines.append)
    return out, summary, lines


def test_quick_run_writes_every_section_and_figure(quick_run):
    out, summary, lines = quick_run
    md = (out / "evaluation.md").read_text(encoding="utf-8")
    for heading in SECTIONS:
        assert heading in md, heading
    links = re.findall(r"!\[[^\]]*\]\((figures/[^)]+\.png)\)", md)
    assert len(links) >= 10
    for rel in links:
        data = (out / rel).read_bytes()
        w, h = png_size(data)
        assert 100 < w < 3000 and 100 < h < 3000, rel
    for name in ("depth_per_frame_side.png", "descriptor.png", "subspace.png", "sweep_noise.png", "sweep_focal.png",
                 "drawn_overlay.png", "speed.png"):
        assert f"figures/{name}" in links
    assert sorted(summary["figures"]) == sorted(str(out / rel) for rel in set(links))
    # quick mode takes about a minute; the bound only catches a hang (a shared 2-core machine can triple it)
    assert summary["seconds"] < 400
    assert not list(out.glob(".evaluation-*"))  # the temporary folder is gone
    assert any("speed" in line for line in lines)


def test_quick_run_measures_what_it_reports(quick_run):
    out, summary, _ = quick_run
    md = (out / "evaluation.md").read_text(encoding="utf-8")
    # the depth study's numbers are finite and the walks' depth errors are decimetres, not metres
    depth = summary["depth"]["side"]
    assert depth and all(np.isfinite(v) and v < 1.0 for v in depth.values())
    assert "*Walk priors best*" in md
    # every sweep gives a verdict; the real drawing gives its view and reprojection
    for group in ("noise", "squash", "missing", "hidden", "focal", "twos"):
        assert group in summary["sweeps"]
    assert md.count("Quality holds") + md.count("breaks down at") >= 6
    drawn = summary["drawn"]
    assert 45 < abs(drawn["view"][0]) < 135  # a profile
    assert np.isfinite(drawn["reproj_level3_px"])
    assert "| 200 | level 1 |" in md and "ratio" in md


def test_missing_data_is_an_input_error(tmp_path):
    from celproxy.evaluate import run_evaluation

    with pytest.raises(InputError, match="shared data"):
        run_evaluation(tmp_path / "out", quick=True, data_dir=tmp_path / "nowhere")
    (tmp_path / "empty" / "mocap").mkdir(parents=True)
    with pytest.raises(InputError, match="lacks"):
        run_evaluation(tmp_path / "out", quick=True, data_dir=tmp_path / "empty")
    assert not (tmp_path / "out").exists()


def test_breakdown_rule():
    from celproxy.evaluate.report import breakdown

    def r(e1, e3):
        return {"level1": {"err3d": e1, "rootrel_rms": e1}, "level3": {"rootrel_rms": e3}}

    clean = r(0.10, 0.05)
    assert breakdown(clean, [(1, r(0.12, 0.06)), (2, r(0.19, 0.06))]) == (None, "")
    at, why = breakdown(clean, [(1, r(0.12, 0.06)), (2, r(0.21, 0.06)), (3, r(0.5, 0.5))])
    assert at == 2 and "level-1" in why
    at, why = breakdown(clean, [(1, {"error": "EstimationError: no"})])
    assert at == 1 and "failed" in why


def test_tree_peak_counts_a_child_process_beside_this_one():
    """The speed benchmark's memory of this process and its children together: a child that holds
    200 MB for a moment raises the sampled peak by about that much against a child that holds nothing
    (so neither this process's own size nor a fork's shared pages count twice). The median of three
    pairs: this process's own share of pages it shares with others changes when one of them ends (a
    pair once read −218 MB in a full clean-clone run, which passed twice before and after on the same code)."""
    import subprocess
    import sys

    from celproxy.evaluate.speed import TreePeak, _tree_rss_mb

    if not _tree_rss_mb(os.getpid()):
        pytest.skip("needs Linux's /proc")

    def peak(mb: int) -> float:
        code = f"import time; b = bytearray({mb} * 2**20); b[::4096] = b'x' * len(b[::4096]); time.sleep(0.5)"
        with TreePeak() as tree:
            subprocess.run([sys.executable, "-c", code], check=True)
        return tree.peak_mb

    extra = float(np.median([peak(200) - peak(0) for _ in range(3)]))
    assert 150 < extra < 260, extra


def test_depth_study_reports_the_chain_without_the_view_given():
    """Fig. 19's column beside the given view: `solve --camera C` with the view searched, as the chain runs it
    (a known camera's elevation, both labellings registered), its depth error measured, not skipped."""
    if not DATA.exists():
        pytest.skip(f"shared data not found at {DATA}")
    from dataclasses import replace

    from celproxy.evaluate.accuracy import Case, _run_case
    from celproxy.evaluate.data import QUICK
    from celproxy.evaluate.report import _depth_section

    S = replace(QUICK, priors=("06_09",), rerun_search=True)
    r = _run_case(Case("depth", "06_09", 90.0, "06_09", duration=S.duration, elevation=S.elevation), str(DATA))
    sv = r["search"]
    print({k: v for k, v in sv.items() if k != "prior"}, sv["prior"]["depth"], r["prior"]["depth"])
    assert abs(sv["view"][1] - S.elevation) < 3.0  # the camera's elevation, not a searched one
    assert sv["agrees"] == (not sv["mirrored"] and abs((sv["view"][0] - 90.0 + 180) % 360 - 180) <= 20.0)
    assert 0.0 < sv["prior"]["depth"] < 1.0
    md = "\n".join(_depth_section(S, {(90.0, "06_09"): r}, {}, {}))
    row = next(line for line in md.splitlines() if line.startswith("| 06_09"))
    assert f"{sv['view'][0]:.0f}°, {sv['view'][1]:.0f}°" in row and f"{sv['prior']['depth']:.3f}" in row
    assert ("Without the view given, the chain ends on the true view" in md) == sv["agrees"]
