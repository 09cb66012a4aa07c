"""The drawn character's height (``--height``): with the camera estimated, the prior's size sets every
depth (the figure's size over its size in pixels, through the focal length); given the character's
height the prior is scaled to it first. The bundled sample draws CMU 12_01 (a subject about 1.42 m by
its ankle–pelvis–head chain) and fits 06_01 on the cmu-cc rig (about 1.86 m)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from celproxy.cli import main
from celproxy.commands.align import prior_at_height, run_align
from celproxy.commands.solve import run_solve
from celproxy.core.markers import figure_height
from celproxy.errors import InputError
from celproxy.io.mocap import read_clip
from celproxy.io.truth_json import read_truth


@pytest.fixture(scope="module")
def truth_height(sample_dir) -> float:
    clip = read_clip(sample_dir / "truth_walk_12_01.bvh")
    return figure_height(clip.markers(), clip.profile.markers)


def _depth_error(alignment_or_proxy_points, camera, truth, names):
    cols = [truth["markers"].index(m) for m in names]
    return float(np.mean(np.abs(camera.depth(alignment_or_proxy_points) - truth["depth"][:, cols])))


def test_height_sets_the_depth_of_an_estimated_camera(sample_dir, truth_height):
    truth = read_truth(sample_dir / "truth.json")
    assert 1.3 < truth_height < 1.55
    own = run_align(sample_dir / "drawing.json", sample_dir / "prior_walk_06_01.bvh").alignment
    err_own = _depth_error(own.prior_points, own.camera, truth, own.markers)
    assert err_own > 1.0  # a 1.86 m actor placed where a 1.42 m character is drawn: 30 % too far
    assert any("the prior's actor's size, about 1.86 m tall" in n and "--height" in n for n in own.notes)
    given = run_align(sample_dir / "drawing.json", sample_dir / "prior_walk_06_01.bvh", height=truth_height).alignment
    err_given = _depth_error(given.prior_points, given.camera, truth, given.markers)
    assert err_given < 0.15 and err_given < 0.1 * err_own
    assert any(n.startswith("the prior scaled x0.76 to a character 1.42 m tall") for n in given.notes)
    # a known camera has the floor to go by: no note about the size there
    known = run_align(sample_dir / "drawing.json", sample_dir / "prior_walk_06_01.bvh",
                      camera_path=sample_dir / "camera.json").alignment
    assert not any("tall" in n for n in known.notes)


def test_solve_at_height_carries_the_size_through_every_level(sample_dir, truth_height, tmp_path):
    """Level 1 on the scaled prior's depths, level 3's skeleton on the scaled rig: its legs the drawn
    character's (the truth's within 10 %), not the actor's."""
    truth = read_truth(sample_dir / "truth.json")
    run = run_solve(sample_dir / "drawing.json", sample_dir / "prior_walk_06_01.bvh", tmp_path / "out",
                    levels=("points", "volumes", "skeleton"), height=truth_height)
    res = run.result
    assert _depth_error(res.proxy.points, res.proxy.camera, truth, res.proxy.markers) < 0.15
    names = res.proxy.markers
    leg = np.linalg.norm(np.diff(res.skeleton.markers[:, [names.index(m) for m in ("l_hip", "l_knee", "l_ankle")]],
                                 axis=1), axis=-1).sum(axis=1)
    clip = read_clip(sample_dir / "truth_walk_12_01.bvh")
    X = clip.markers()
    true_leg = np.median(np.linalg.norm(np.diff(X[:, [clip.profile.markers.index(m) for m in ("l_hip", "l_knee", "l_ankle")]],
                                                axis=1), axis=-1).sum(axis=1))
    assert np.median(leg) == pytest.approx(true_leg, rel=0.10)
    report = (tmp_path / "out" / "report.txt").read_text()
    assert "scaled x0.76" in report


@pytest.mark.parametrize("height", [0.0, -1.7, float("nan"), 40.0])
def test_a_height_that_is_not_a_height_is_refused(sample_dir, height):
    clip = read_clip(sample_dir / "prior_walk_06_01.bvh")
    with pytest.raises(InputError, match="--height"):
        prior_at_height(clip.motion, clip.markers(), clip.profile.markers, height)


def test_cli_height_refused_in_one_line(sample_dir, tmp_path):
    r = CliRunner().invoke(main, ["align", str(sample_dir / "drawing.json"), "--prior", str(sample_dir / "prior_walk_06_01.bvh"),
                                  "--height", "0", "-o", str(tmp_path / "out")])
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1 and "--height" in r.output
    assert not (tmp_path / "out").exists()
