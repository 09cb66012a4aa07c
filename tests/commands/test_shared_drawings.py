"""Every shared drawing with joints, as a user brings it (issue 14): import → solve (points, volumes,
skeleton) → simulate (skirt, scarves) → composite, through the CLI, with no hand edit.

Watercolor-Man (CharacterGAN) in the artist's order of ``animation_list.txt`` and in file order, and
AnimatedDrawings char1–char4, each a photographed drawing saved as opaque RGBA. char5 (six arms) and
char6 (four legs, no arms) are refused at import with one line naming the limbs; char5 with two of its
arms renamed in a copy of its file is handled.

Reads ``../shared/data`` (each test skips without it) and runs Blender (fails in CI without it).
Renders are small (4 samples, half size) to keep the run to about a minute.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import DATA, need_blender
from PIL import Image

from celproxy.cli import main

DRAWN = DATA / "drawn"
PRIOR = DATA / "mocap" / "cmu-cc" / "cmu_07_03_walk.bvh"
SOURCES = {
    "watercolor-list": ("charactergan", DRAWN / "charactergan" / "Watercolor-Man", ["--order", "list"]),
    "watercolor-file": ("charactergan", DRAWN / "charactergan" / "Watercolor-Man", ["--order", "file"]),
    **{f"char{i}": ("animated-drawings", DRAWN / "animated-drawings" / "characters" / f"char{i}", [])
       for i in range(1, 5)},
}


def need_data():
    if not DRAWN.exists() or not PRIOR.exists():
        pytest.skip(f"shared drawings or motion capture not found under {DATA}")


def cli(*args: str):
    """Run celproxy (images outside the drawing's folder allowed: the drawings are written to tmp)."""
    r = CliRunner().invoke(main, ["--allow-outside-images", *map(str, args)], catch_exceptions=False)
    return r


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_drawing_through_the_whole_chain(name, tmp_path):
    need_data()
    need_blender()
    fmt, src, extra = SOURCES[name]
    drawing = tmp_path / "drawing.json"
    r = cli("import", fmt, src, "-o", drawing, *extra)
    assert r.exit_code == 0, r.output
    n_frames = len(json.loads(drawing.read_text())["frames"])

    r = cli("solve", drawing, "--prior", PRIOR, "--levels", "points,volumes,skeleton", "-o", tmp_path / "solve")
    assert r.exit_code == 0, r.output
    report = json.loads((tmp_path / "solve" / "report.json").read_text())
    assert report["reprojection"]["max_px"] < 1e-3  # level 1 is exact in the image
    for f in ("skeleton.bvh", "skeleton.glb", "proxy.glb"):
        assert (tmp_path / "solve" / f).stat().st_size > 0

    for recipe in ("skirt", "scarves"):
        sim, comp = tmp_path / f"sim_{recipe}", tmp_path / f"comp_{recipe}"
        r = cli("simulate", tmp_path / "solve", "--recipe", recipe, "--samples", "4", "--resolution", "50",
                "-o", sim)
        assert r.exit_code == 0, r.output
        r = cli("composite", drawing, sim, "--video", "none", "-o", comp)
        assert r.exit_code == 0, r.output
        frames = sorted(comp.glob("frame_*.png"))
        assert len(frames) == n_frames
        # the element shows: some composited pixels differ from the drawing, and where the render is
        # empty the drawing comes through exactly
        seq = json.loads(drawing.read_text())
        img0 = drawing.parent / seq["frames"][0]["image"]
        drawn = np.asarray(Image.open(img0).convert("RGB"), np.int16)
        out = np.asarray(Image.open(frames[0]).convert("RGB"), np.int16)
        beauty = Image.open(sorted((sim / "render").glob("beauty_*.png"))[0])
        alpha = np.asarray(beauty.resize((drawn.shape[1], drawn.shape[0]), Image.Resampling.BILINEAR))[..., 3]
        empty = alpha == 0
        assert empty.any() and (~empty).sum() > 50, f"{recipe}: the render shows nothing"
        assert np.abs(out - drawn)[empty].max() <= 1, f"{recipe}: the drawing changed where nothing was added"
        assert (np.abs(out - drawn).max(axis=2) > 8).sum() > 50, f"{recipe}: the element is not visible"


@pytest.mark.parametrize("char, limbs", [("char5", "right_hand1"), ("char6", "right_foot_b")])
def test_other_body_plans_refused_with_one_line(char, limbs, tmp_path):
    need_data()
    out = tmp_path / "d.json"
    r = cli("import", "animated-drawings", DRAWN / "animated-drawings" / "characters" / char, "-o", out)
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "char_cfg.yaml" in lines[0] and "field 'skeleton'" in lines[0] and limbs in lines[0]
    assert not out.exists()


def test_six_arms_handled_once_two_are_named(tmp_path):
    """char5 with its first pair of arms renamed to the standard names imports (the other four arms
    left out, said so) and solves."""
    need_data()
    src = tmp_path / "char5"
    shutil.copytree(DRAWN / "animated-drawings" / "characters" / "char5", src)
    cfg = src / "char_cfg.yaml"
    text = cfg.read_text()
    for side in ("left", "right"):
        for part in ("shoulder", "elbow", "hand"):
            text = text.replace(f"{side}_{part}1\n", f"{side}_{part}\n")
    cfg.write_text(text)
    r = cli("import", "animated-drawings", src, "-o", src / "drawing.json")
    assert r.exit_code == 0, r.output
    assert "4 more limbs left out" in r.output
    r = cli("solve", src / "drawing.json", "--prior", PRIOR, "-o", tmp_path / "solve")
    assert r.exit_code == 0, r.output
