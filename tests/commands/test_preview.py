"""celproxy preview (issue 16, item 3): a solve drawn over its drawing, frame by frame."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from celproxy.cli import main
from celproxy.commands.preview import run_preview
from celproxy.commands.solve import run_solve
from celproxy.commands.synth import run_synth
from celproxy.errors import InputError
from celproxy.synth import SynthOptions


@pytest.fixture(scope="module")
def solved(tmp_path_factory, sample_dir):
    root = tmp_path_factory.mktemp("preview")
    run_synth(sample_dir / "truth_walk_12_01.bvh", SynthOptions(duration=0.5, image_size=(256, 192)), root / "scene")
    run_solve(root / "scene" / "drawing.json", sample_dir / "prior_walk_06_01.bvh", root / "solve",
              camera_path=root / "scene" / "camera.json", levels=("points", "volumes", "skeleton"))
    return root


def test_preview_frames_and_video(solved, tmp_path):
    out = tmp_path / "pv"
    r = CliRunner().invoke(main, ["preview", str(solved / "solve"), "-o", str(out), "--video", "gif"])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "preview.json").read_text())
    frames = sorted(out.glob("preview_*.png"))
    assert len(frames) == doc["frames"] == 12 and doc["skeleton"] is True
    assert (out / "preview.gif").stat().st_size > 0
    first = np.asarray(Image.open(frames[0]).convert("RGB")).astype(int)
    # the drawing is there (dark line art) and the overlays too (purple volumes, red level-1 points)
    assert (first.sum(axis=2) < 150).sum() > 100
    purple = (first[..., 0] > 100) & (first[..., 2] > 150) & (first[..., 1] < 140)
    red = (first[..., 0] > 200) & (first[..., 1] < 60) & (first[..., 2] < 60)
    assert purple.sum() > 50 and red.sum() > 20


def test_preview_needs_the_matching_drawing(solved, tmp_path, sample_dir):
    with pytest.raises(InputError, match="the drawing has 48 frames, the proxy 12"):
        run_preview(solved / "solve", tmp_path / "x", drawing=sample_dir / "drawing.json", video="none")
    assert not (tmp_path / "x").exists()
