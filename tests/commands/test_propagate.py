"""``celproxy propagate``: markers suggested from keyframes (the bundled sample: a 48-frame walk drawn
from 12_01, the prior another subject's walk, 06_01), and its one-line refusals."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from celproxy.cli import main
from celproxy.io.drawing_json import read_drawing
from celproxy.prior.suggest import leave_one_out, suggest_markers


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def keyed(sample_dir, tmp_path_factory):
    """A copy of the sample whose drawing keeps the markers of every 4th frame only (and the last)."""
    tmp = tmp_path_factory.mktemp("propagate")
    shutil.copytree(sample_dir / "frames", tmp / "frames")
    doc = json.loads((sample_dir / "drawing.json").read_text())
    full = read_drawing(sample_dir / "drawing.json").points
    keys = [i for i in range(len(doc["frames"])) if i % 4 == 0 or i == len(doc["frames"]) - 1]
    for i, fr in enumerate(doc["frames"]):
        if i not in keys:
            fr["points"] = {}
    (tmp / "keys.json").write_text(json.dumps(doc))
    shutil.copy(sample_dir / "prior_walk_06_01.bvh", tmp / "prior.bvh")
    return tmp, full, np.array(keys)


@pytest.mark.parametrize("method", ["interpolation", "prior", "prior+tracking"])
def test_suggestions_fill_every_frame_and_are_stored_unconfirmed(keyed, method):
    tmp, full, keys = keyed
    out = tmp / f"{method}.json"
    r = run("propagate", tmp / "keys.json", "--prior", tmp / "prior.bvh", "--method", method, "-o", out)
    assert r.exit_code == 0, r.output
    seq = read_drawing(out)
    doc = json.loads(out.read_text())
    assert doc["version"] == 2
    assert seq.visible[keys].all() and not seq.visible[np.setdiff1d(np.arange(seq.n_frames), keys)].any()
    np.testing.assert_allclose(seq.points[keys], full[keys], atol=1e-3)  # the keyframes are untouched
    others = np.setdiff1d(np.arange(seq.n_frames), keys)
    assert seq.suggested.present[others].all()
    sources = {doc["frames"][f]["suggested"][m]["source"] for f in others for m in doc["frames"][f]["suggested"]}
    assert sources <= {"interpolated", "prior", "tracked"}
    if method == "prior+tracking":
        assert "tracked" in sources
    err = np.linalg.norm(seq.suggested.points[others] - full[others], axis=-1)  # against the drawn markers
    assert np.median(err) < 3.0, f"{method}: median {np.median(err):.2f} px from the drawing"
    merged = seq.with_suggestions()
    assert merged.visible.all()


def test_the_prior_beats_interpolation_on_a_walk(keyed):
    """Keyframes every 8th frame: the prior displaced onto them is nearer the drawn markers than the
    chord between keyframes (a walk's feet swing on arcs)."""
    tmp, full, _ = keyed
    F = full.shape[0]
    keys = np.zeros(F, bool)
    keys[::8] = True
    keys[-1] = True
    res = {}
    for method in ("interpolation", "prior"):
        out = tmp / f"every8-{method}.json"
        r = run("propagate", tmp / "keys.json", "--prior", tmp / "prior.bvh", "--keyframes",
                ",".join(map(str, np.flatnonzero(keys))), "--method", method, "-o", out)
        assert r.exit_code == 0, r.output
        s = read_drawing(out).suggested.points[~keys]
        res[method] = float(np.mean(np.linalg.norm(s - full[~keys], axis=-1) <= 4.0))
    assert res["prior"] > res["interpolation"], res


def test_leave_one_out_prefers_interpolation_when_the_prior_is_wrong():
    """A marker moving on a straight line at constant speed: interpolation predicts the left-out
    keyframes exactly; a prior that wobbles does not, so the prior is not used for it."""
    F = 17
    t = np.arange(F, dtype=float)
    drawn = np.stack([10 + 2 * t, 20 + t], axis=-1)[:, None, :]
    prior = drawn + np.stack([5 * np.sin(t), 5 * np.cos(1.3 * t)], axis=-1)[:, None, :]
    keys = np.zeros(F, bool)
    keys[::4] = True
    e_int, e_pri = leave_one_out(np.where(keys[:, None, None], drawn, np.nan), keys, prior)
    assert e_int[0] < 1e-9 < e_pri[0]
    s = suggest_markers(np.where(keys[:, None, None], drawn, np.nan), keys, prior_px=prior, method="prior")
    np.testing.assert_allclose(s.points, drawn, atol=1e-9)
    assert (s.source[~keys] == 1).all()  # interpolated


def test_refusals_are_one_line_and_write_nothing(keyed, tmp_path):
    tmp, _, _ = keyed
    doc = json.loads((tmp / "keys.json").read_text())
    none = json.loads(json.dumps(doc))
    for fr in none["frames"]:
        fr["points"] = {}
    one = json.loads(json.dumps(none))
    one["frames"][3]["points"] = doc["frames"][0]["points"]
    cases = {"none.json": (none, "no frame has all of its markers"), "one.json": (one, "at least two keyframes")}
    for name, (d, match) in cases.items():
        (tmp_path / name).write_text(json.dumps(d))
        out = tmp_path / f"out-{name}"
        r = run("propagate", tmp_path / name, "--prior", tmp / "prior.bvh", "-o", out)
        assert r.exit_code == 2 and match in r.output and len(r.output.strip().splitlines()) == 1, r.output
        assert not out.exists()
    # a drawing that shares fewer than 4 markers with any prior (it has 3), and a prior rig that maps too few
    few = json.loads(json.dumps(doc))
    few["markers"] = ["pelvis", "head", "l_wrist"]
    for fr in few["frames"]:
        fr["points"] = {m: p for m, p in fr["points"].items() if m in few["markers"]}
    (tmp_path / "few.json").write_text(json.dumps(few))
    out = tmp_path / "out-few.json"
    r = run("propagate", tmp_path / "few.json", "--prior", tmp / "prior.bvh", "--keyframes", "0,4,8", "-o", out)
    assert r.exit_code == 2 and "shows 3 markers; a keyframe needs at least 4" in r.output, r.output
    assert len(r.output.strip().splitlines()) == 1 and not out.exists()
    tiny = tmp_path / "tiny.bvh"
    tiny.write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
                    "Yrotation\n JOINT Head\n {\n  OFFSET 0 60 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n"
                    "  {\n   OFFSET 0 10 0\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.033333\n0 90 0 0 0 0 0 0 0\n"
                    "0 90 0 0 0 0 0 0 0\n")
    r = run("propagate", tmp / "keys.json", "--prior", tiny, "-o", out)
    assert r.exit_code == 2 and "could not map markers" in r.output and len(r.output.strip().splitlines()) == 1, r.output
    assert not out.exists()
    r = run("propagate", tmp / "keys.json", "--prior", tmp / "prior.bvh", "--keyframes", "0,99", "-o", out)
    assert r.exit_code == 2 and "frame 99" in r.output and not out.exists()


def test_solve_takes_suggestions_as_drawn_unless_confirmed_only(keyed):
    tmp, _, _ = keyed
    sug = tmp / "for-solve.json"
    assert run("propagate", tmp / "keys.json", "--prior", tmp / "prior.bvh", "-o", sug).exit_code == 0
    r = run("solve", sug, "--prior", tmp / "prior.bvh", "--levels", "points", "-o", tmp / "solved")
    assert r.exit_code == 0, r.output
    report = json.loads((tmp / "solved" / "report.json").read_text())
    drawn = report["reprojection"]["per_marker"]["l_wrist"]["drawn_frames"]
    assert drawn == 48
    r = run("solve", sug, "--confirmed-only", "--prior", tmp / "prior.bvh", "--levels", "points", "-o", tmp / "solved2")
    # 13 of 48 frames drawn (the keyframes): the time warp takes them (a blank frame counts against no
    # marker), but a camera cannot be estimated for the in-betweens, which show nothing
    assert r.exit_code == 2 and "camera estimation: frame" in r.output and "0 drawn marker(s)" in r.output


def test_the_keyframe_fit_places_the_prior_as_the_alignment_does_on_the_keyframes(sample_dir):
    """fit_keyframes: on the keyframes, the prior's projection is the keyframe alignment's own
    (its cameras and its prior points), so the displacement is measured against what was fitted."""
    from celproxy.io.mocap import read_clip
    from celproxy.pipeline import fit_keyframes

    seq = read_drawing(sample_dir / "drawing.json")
    clip = read_clip(sample_dir / "prior_walk_06_01.bvh")
    keys = np.arange(0, seq.n_frames, 4)
    fit = fit_keyframes(seq, keys, clip.markers(), clip.profile.markers, clip.motion.fps)
    al = fit.alignment
    cols = [seq.markers.index(m) for m in al.markers]
    want = al.camera.frames(len(keys)).project(al.prior_points)
    np.testing.assert_allclose(fit.prior_px[keys][:, cols], want, atol=1e-6)
    assert np.isfinite(fit.prior_px).all() and fit.camera.n_frames == seq.n_frames
    assert np.all(np.diff(fit.prior_times) >= 0)


def test_two_keyframes_and_a_library_folder(keyed, tmp_path):
    """Two keyframes (no keyframe to leave out: the prior is taken as it is, and tracks as they are)
    give a suggestion everywhere, none NaN; a folder of clips as --prior is searched with the keyframes."""
    tmp, full, _ = keyed
    out = tmp / "two.json"  # beside the images it lists
    r = run("propagate", tmp / "keys.json", "--prior", tmp / "prior.bvh", "--keyframes", "0,47", "-o", out)
    assert r.exit_code == 0, r.output
    s = read_drawing(out)
    free = ~s.visible  # the other annotated frames keep their points, confirmed
    assert (s.suggested.present == free).all() and free.sum() > 500
    assert np.isfinite(s.suggested.points[free]).all()
    lib = tmp_path / "lib"
    lib.mkdir()
    shutil.copy(tmp / "prior.bvh", lib / "walk.bvh")
    r = run("propagate", tmp / "keys.json", "--prior", lib, "-o", tmp / "lib.json")
    assert r.exit_code == 0 and "walk.bvh" in r.output, r.output
