"""Choosing the motion prior automatically: searching a motion-capture library (issue 9).

Ranking criteria on the real data (../shared/data/mocap, 20 clips):

- a synthetic drawing of 3 s of cmu-cgspeed 12_01 (walk) at azimuth 70°, elevation 10° ranks that clip
  first, its frame range overlapping the true one by more than half, at the true view (±15°, ±10°);
- without that clip in the library, the best match is a walk by another subject (so every jump, hop
  and dance ranks below a walk);
- Watercolor-Man (charactergan): its keyframes in the artist's animation order
  (``animation_list.txt``) at 12 fps: the top 3 are walks, seen from the character's right side
  (its right limbs are the near ones in ``keypoints_layers.csv``). In the importer's file-name order
  consecutive keyframes alternate between the two half-steps, which no clip does at any rate: the
  ranking of that order means nothing, so it is not asserted.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import DATA, MOCAP, ROOT, needs_mocap

from celproxy.core.drawing import DrawnSequence
from celproxy.core.view import facing_track, facing_yaw
from celproxy.errors import InputError
from celproxy.io import library as library_module
from celproxy.io import mocap as mocap_module
from celproxy.io.drawing_json import read_drawing
from celproxy.io.library import INDEX_DIRNAME, default_cache_dir, find_bvh, load_library
from celproxy.io.mocap import read_clip
from celproxy.prior import search as search_module
from celproxy.prior.search import PriorMatch, search_library
from celproxy.synth import SynthOptions, make_scene

SAMPLE = ROOT / "src" / "celproxy" / "data" / "sample"

WALKS = {"cmu-cgspeed/cmu_12_01_walk.bvh", "cmu-cgspeed/cmu_16_11_walk_veer_left.bvh",
         "cmu-cgspeed/cmu_131_01_mj_start_walk_stop.bvh", "cmu-cc/cmu_07_03_walk.bvh",
         "cmu-cc/cmu_07_12_brisk_walk.bvh", "cmu-cc/cmu_06_01_walk.bvh"}
JUMPS_DANCES = {"cmu-cgspeed/cmu_01_01_forward_jumps.bvh", "cmu-cc/cmu_02_04_jump_balance.bvh",
                "animated-drawings/fair1/jumping.bvh", "animated-drawings/cmu1/jumping_jacks.bvh",
                "cmu-cgspeed/cmu_131_03_mj_start_hop_stop.bvh", "cmu-cc/cmu_05_02_pirouette.bvh",
                "cmu-cc/cmu_05_10_glissade_attitude.bvh", "cmu-cc/cmu_05_11_sidesteps_pirouette.bvh",
                "cmu-cc/cmu_05_14_attitude_arabesque.bvh", "animated-drawings/rokoko/jesse_dance.bvh"}
WALK_12_01 = "cmu-cgspeed/cmu_12_01_walk.bvh"


def _wrap(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def _check_ranking(res) -> None:
    costs = [m.cost for m in res.matches]
    assert costs == sorted(costs)
    assert [m.rank for m in res.matches] == list(range(1, len(res.matches) + 1))
    assert len({m.clip for m in res.matches}) == len(res.matches)  # one segment per clip
    assert all(isinstance(m, PriorMatch) and m.start_frame <= m.end_frame for m in res.matches)


# ---------------------------------------------------------------------------------------------
# the shared library
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def shared_library(tmp_path_factory):
    if not MOCAP.exists():
        pytest.skip("shared motion capture not found")
    lib = load_library(MOCAP, cache_dir=tmp_path_factory.mktemp("index"))
    assert len(lib.clips) == 20 and lib.read == 20 and not lib.notes
    return lib


@pytest.fixture(scope="module")
def walk_drawing():
    """3 s of 12_01 drawn at 24 fps, azimuth 70°, elevation 10°, and the file frames it shows."""
    clip = read_clip(MOCAP / WALK_12_01)
    opts = SynthOptions(azimuth=70.0, elevation=10.0, fps=24.0, start=0.5, duration=3.0)
    scene, _ = make_scene(clip.markers(), clip.profile.markers, clip.motion.fps, opts)
    frames = scene.clip_frames + clip.first_frame
    return scene.drawing, (float(frames[0]), float(frames[-1]))


@needs_mocap
def test_segment_of_a_clip_ranks_first(shared_library, walk_drawing):
    drawing, (t0, t1) = walk_drawing
    res = search_library(drawing, shared_library.clips, top=5)
    _check_ranking(res)
    best = res.best
    assert best.clip == WALK_12_01
    overlap = min(best.end_frame, t1) - max(best.start_frame, t0)
    assert overlap > 0.5 * (t1 - t0), (best, t0, t1)
    assert not best.mirrored and abs(_wrap(best.azimuth - 70.0)) <= 15.0 and abs(best.elevation - 10.0) <= 10.0, best
    # the lower bounds did most of the work
    assert res.stats.dtw < 0.1 * res.stats.candidates
    assert any("07_12" in n and "shorter than the drawing" in n for n in res.notes)  # 2.2 s < 3 s


@needs_mocap
def test_same_action_by_another_subject_ranks_above_other_actions(shared_library, walk_drawing):
    drawing, _ = walk_drawing
    others = [c for c in shared_library.clips if c.name != WALK_12_01]
    res = search_library(drawing, others, top=5)
    _check_ranking(res)
    assert res.best.clip in WALKS and res.best.clip != WALK_12_01, res.best
    ranks = {m.clip: m.rank for m in res.matches}
    first_other = min((ranks[c] for c in JUMPS_DANCES if c in ranks), default=len(res.matches) + 1)
    assert res.best.rank < first_other


def _watercolor_man(fps: float = 12.0) -> DrawnSequence:
    from celproxy.io.importers import IMPORTERS

    folder = DATA / "drawn" / "charactergan" / "Watercolor-Man"
    seq = IMPORTERS["charactergan"](folder).sequence  # the artist's order of animation_list.txt
    return DrawnSequence(seq.markers, seq.points, seq.image_size, fps)


@needs_mocap
def test_watercolor_man_ranks_walks_first(shared_library):
    if not (DATA / "drawn" / "charactergan" / "Watercolor-Man").exists():
        pytest.skip("Watercolor-Man not found")
    res = search_library(_watercolor_man(), shared_library.clips, top=5)
    _check_ranking(res)
    assert [m.clip in WALKS for m in res.matches[:3]] == [True] * 3, [m.clip for m in res.matches]
    assert abs(_wrap(res.best.azimuth + 90.0)) <= 30.0, res.best  # its right side faces the camera


@needs_mocap
def test_pruned_search_is_the_brute_force(shared_library, walk_drawing):
    """With one segment per clip, pruning changes nothing but the work done."""
    names = ("cmu-cc/cmu_07_12_brisk_walk.bvh", "cmu-cc/cmu_06_09_sideways_dribble.bvh",
             "cmu-cc/cmu_02_04_jump_balance.bvh", "animated-drawings/cmu1/jumping_jacks.bvh")
    clips = [shared_library.clip(n) for n in names]
    clip = read_clip(MOCAP / "cmu-cc" / "cmu_07_03_walk.bvh")
    scene, _ = make_scene(clip.markers(), clip.profile.markers, clip.motion.fps,
                          SynthOptions(azimuth=-40.0, elevation=5.0, fps=12.0, start=0.5, duration=1.5))
    kw = dict(top=4, azimuths=6, elevations=(0.0, 20.0), refine=False)
    fast = search_library(scene.drawing, clips, **kw)
    slow = search_library(scene.drawing, clips, prune=False, **kw)
    assert [m.clip for m in fast.matches] == [m.clip for m in slow.matches]
    np.testing.assert_allclose([m.cost for m in fast.matches], [m.cost for m in slow.matches], rtol=1e-9)
    assert slow.stats.dtw == slow.stats.candidates == fast.stats.candidates
    assert fast.stats.dtw < slow.stats.dtw / 2


@needs_mocap
def test_several_segments_per_clip(shared_library):
    clip = read_clip(MOCAP / WALK_12_01)
    scene, _ = make_scene(clip.markers(), clip.profile.markers, clip.motion.fps,
                          SynthOptions(azimuth=90.0, elevation=0.0, fps=12.0, start=0.5, duration=1.5))
    clips = [shared_library.clip(n) for n in (WALK_12_01, "cmu-cgspeed/cmu_131_01_mj_start_walk_stop.bvh")]
    res = search_library(scene.drawing, clips, top=4, per_clip=2, refine=False)
    assert len(res.matches) == 4
    for name in {m.clip for m in res.matches}:
        segs = [m for m in res.matches if m.clip == name]
        assert len(segs) == 2
        a, b = segs
        shared = min(a.end_frame, b.end_frame) - max(a.start_frame, b.start_frame)
        assert shared <= 0.5 * min(a.end_frame - a.start_frame, b.end_frame - b.start_frame) + 1


# ---------------------------------------------------------------------------------------------
# the numeric pieces
# ---------------------------------------------------------------------------------------------


def test_band_max_and_diagonal_sums():
    rng = np.random.default_rng(3)
    g = rng.normal(size=(7, 30)).astype(np.float32)
    for r in (1, 2, 3, 5):
        want = np.array([[g[i, max(j - r, 0):j + r + 1].max() for j in range(30)] for i in range(7)])
        np.testing.assert_array_equal(search_module._band_max(g, r), want)
    want = np.array([sum(g[i, s + i] for i in range(7)) for s in range(30 - 7 + 1)])
    np.testing.assert_allclose(search_module._diagonal_sums(np.ascontiguousarray(g), 7), want, rtol=1e-5)


def test_lower_bound_never_exceeds_the_dtw():
    """The per-start bound, computed the search's way, against the banded DTW at every start."""
    from celproxy.prior.timewarp import normalised_pose

    rng = np.random.default_rng(5)
    F, K, N, r = 20, 6, 80, 3
    q = normalised_pose(rng.normal(size=(F, K, 2))).reshape(F, 2 * K)
    c = normalised_pose(np.cumsum(rng.normal(scale=0.2, size=(N, K, 2)), axis=0)).reshape(N, 2 * K)
    g = (q @ c.T).astype(np.float32)
    lb = 2.0 * F * K - 2.0 * search_module._diagonal_sums(search_module._band_max(g, r), F) - search_module._LB_SLACK * F * K
    for s in range(N - F + 1):
        d = search_module._dtw(np.ascontiguousarray(q), np.ascontiguousarray(c[s:s + F]), r + 1)
        assert np.sqrt(max(lb[s], 0.0)) <= d + 1e-9


def test_facing_track_is_facing_yaw():
    clip = read_clip(SAMPLE / "truth_walk_12_01.bvh")
    m = clip.markers()
    track = facing_track(m, clip.profile.markers)
    for f in (0, 100, 250):
        assert track[f] == pytest.approx(facing_yaw(m[f], clip.profile.markers), abs=1e-6)
    assert np.isnan(facing_track(m[:, :3], clip.profile.markers[:3])).all()  # no hips, no shoulders


def _sample_clips():
    return [library_module.index_clip(read_clip(SAMPLE / n), n, SAMPLE / n)
            for n in ("prior_walk_06_01.bvh", "truth_walk_12_01.bvh")]


def test_search_input_errors():
    clips = _sample_clips()
    d = read_drawing(SAMPLE / "drawing.json")
    few = DrawnSequence(d.markers[:3], d.points[:, :3], d.image_size, d.fps)
    with pytest.raises(InputError, match="only 3 marker"):
        search_library(few, clips)
    with pytest.raises(InputError, match="at least 1"):
        search_library(d, clips, top=0)
    with pytest.raises(InputError, match="no clips"):
        search_library(d, [])
    short = [dataclasses.replace(c, markers=c.markers[:20], facing=c.facing[:20]) for c in clips]
    with pytest.raises(InputError, match="shorter than the drawing"):
        search_library(d, short)


# ---------------------------------------------------------------------------------------------
# the library folder and its index (the bundled sample clips: no shared data needed)
# ---------------------------------------------------------------------------------------------


@pytest.fixture()
def sample_library(tmp_path) -> Path:
    lib = tmp_path / "lib"
    (lib / "walks").mkdir(parents=True)
    (lib / ".hidden").mkdir()
    shutil.copy(SAMPLE / "truth_walk_12_01.bvh", lib / "walks" / "Truth_12_01.BVH")
    shutil.copy(SAMPLE / "prior_walk_06_01.bvh", lib / "prior_06_01.bvh")
    shutil.copy(SAMPLE / "prior_walk_06_01.bvh", lib / ".hidden" / "skipped.bvh")
    (lib / "broken.bvh").write_text("not a BVH file\n")
    (lib / "notes.txt").write_text("not a clip\n")
    return lib


def _no_reading(monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("a BVH file was read")

    monkeypatch.setattr(library_module, "read_clip", fail)
    monkeypatch.setattr(mocap_module, "read_bvh", fail)


def test_library_index_is_reused(sample_library, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    assert [p.relative_to(sample_library).as_posix() for p in find_bvh(sample_library)] == \
        ["broken.bvh", "prior_06_01.bvh", "walks/Truth_12_01.BVH"]
    first = load_library(sample_library, cache_dir=cache)
    assert [c.name for c in first.clips] == ["prior_06_01.bvh", "walks/Truth_12_01.BVH"]
    assert (first.read, first.reused) == (3, 0)
    assert any(n.startswith("broken.bvh:") and "skipped" in n for n in first.notes)
    assert len(list(cache.glob("*.npz"))) == 3
    c = first.clip("walks/Truth_12_01.BVH")
    assert c.markers.dtype == np.float32 and c.rate == library_module.INDEX_RATE and c.fps == pytest.approx(120.0, rel=1e-4)

    # a second load, and a search, read no BVH file (the broken one included)
    _no_reading(monkeypatch)
    second = load_library(sample_library, cache_dir=cache)
    assert (second.read, second.reused) == (0, 3)
    assert any(n.startswith("broken.bvh:") for n in second.notes)
    for a, b in zip(first.clips, second.clips):
        assert (a.name, a.names, a.fps, a.first_frame, a.n_frames) == (b.name, b.names, b.fps, b.first_frame, b.n_frames)
        np.testing.assert_array_equal(a.markers, b.markers)
        np.testing.assert_array_equal(a.facing, b.facing)
    res = search_library(read_drawing(SAMPLE / "drawing.json"), second.clips, top=2)
    assert res.best.clip == "walks/Truth_12_01.BVH"  # the sample's drawing is drawn from this clip
    assert res.best.path == str(sample_library / "walks" / "Truth_12_01.BVH")
    monkeypatch.undo()

    # a changed file is read again; the others are not
    path = sample_library / "prior_06_01.bvh"
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 5_000_000_000))
    third = load_library(sample_library, cache_dir=cache)
    assert (third.read, third.reused) == (1, 2)

    # a new file is indexed, a removed one's entry dropped
    shutil.copy(SAMPLE / "truth_walk_12_01.bvh", sample_library / "walks" / "again.bvh")
    (sample_library / "broken.bvh").unlink()
    fourth = load_library(sample_library, cache_dir=cache)
    assert (fourth.read, fourth.reused, fourth.removed) == (1, 2, 1)
    assert len(fourth.clips) == 3 and not fourth.notes
    assert len(list(cache.glob("*.npz"))) == 3
    # rebuild reads everything
    assert load_library(sample_library, cache_dir=cache, rebuild=True).read == 3


def test_library_cache_folder(sample_library, tmp_path, monkeypatch):
    assert default_cache_dir(sample_library) == sample_library / INDEX_DIRNAME
    lib = load_library(sample_library)
    assert lib.cache_dir == sample_library / INDEX_DIRNAME and len(list(lib.cache_dir.glob("*.npz"))) == 3
    again = load_library(sample_library)
    assert again.read == 0  # the index folder itself is not searched for clips
    # a library folder that cannot be written: the user's cache folder
    writable = library_module._writable_dir
    monkeypatch.setattr(library_module, "_writable_dir", lambda p: p.name != INDEX_DIRNAME and writable(p))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    elsewhere = load_library(sample_library)
    assert elsewhere.cache_dir is not None and (tmp_path / "xdg" / "celproxy" / "index") in elsewhere.cache_dir.parents
    assert elsewhere.read == 3


def test_library_errors(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="no BVH files") as exc:
        load_library(empty, cache_dir=tmp_path / "c1")
    assert str(empty) in str(exc.value)
    with pytest.raises(InputError, match="does not exist"):
        load_library(tmp_path / "missing")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "a.bvh").write_text("HIERARCHY\n")
    with pytest.raises(InputError, match="none of the 1 BVH") as exc:
        load_library(bad, cache_dir=tmp_path / "c2")
    assert str(bad) in str(exc.value) and "a.bvh" in str(exc.value)


@needs_mocap
def test_find_prior_and_solve_from_a_library_cli(tmp_path):
    import json
    import shutil

    from click.testing import CliRunner

    from celproxy.cli import main
    from celproxy.commands.demo import sample_dir

    lib = tmp_path / "lib"
    lib.mkdir()
    for rel in ("cmu-cc/cmu_06_01_walk.bvh", "cmu-cc/cmu_02_04_jump_balance.bvh", "cmu-cc/cmu_05_02_pirouette.bvh"):
        shutil.copy(MOCAP / rel, lib)
    drawing = sample_dir() / "drawing.json"
    r = CliRunner().invoke(main, ["find-prior", str(drawing), str(lib), "--top", "3", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["matches"][0]["clip"] == "cmu_06_01_walk.bvh"  # the only walk ranks first
    assert len(doc["matches"]) == 3
    out = tmp_path / "solve"
    r = CliRunner().invoke(main, ["solve", str(drawing), "--prior", str(lib), "--camera", str(sample_dir() / "camera.json"),
                                  "--levels", "points", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "prior chosen from" in r.output
    proxy = json.loads((out / "proxy.json").read_text())
    assert proxy["prior"] == "cmu_06_01_walk.bvh" and proxy["prior_search"]["clip"] == "cmu_06_01_walk.bvh"
    r = CliRunner().invoke(main, ["find-prior", str(drawing), str(tmp_path / "empty")])
    assert r.exit_code == 2 and "empty" in r.output
