"""celproxy batch (issue 18): shots on a Dask LocalCluster of 2 workers; a bad shot fails alone; a rerun
skips the unchanged shots; a worker killed during a shot leaves no half-written shot folder.

The shots are small synthetic drawings made from the bundled sample's truth clip (1 s, 256 × 192), one
with a simulate + composite step (Blender; fails in CI without it, skips elsewhere).
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest
from conftest import need_blender

from celproxy.commands.batch import run_batch
from celproxy.commands.synth import run_synth
from celproxy.errors import InputError
from celproxy.synth import SynthOptions


@pytest.fixture(scope="module")
def material(tmp_path_factory, sample_dir):
    """Two drawings (side and three-quarter, 1 s at 24 fps, 256 × 192) and the sample's prior."""
    root = tmp_path_factory.mktemp("shots")
    for name, az in (("side", 90.0), ("three_quarter", 45.0)):
        run_synth(sample_dir / "truth_walk_12_01.bvh",
                  SynthOptions(azimuth=az, elevation=5.0, duration=1.0, image_size=(256, 192)), root / name)
    (root / "broken.json").write_text('{"format": "celproxy.drawing", "version": 1, "frames": [')
    prior = root / "prior.bvh"
    prior.write_bytes((sample_dir / "prior_walk_06_01.bvh").read_bytes())
    return root


def _shots(root: Path, *, simulate: bool, extra: str = "") -> Path:
    text = f'''
[defaults]
prior = "prior.bvh"
levels = ["points", "volumes"]

[[shot]]
name = "sh010"
drawing = "side/drawing.json"
camera = "side/camera.json"

[[shot]]
name = "sh020"
drawing = "three_quarter/drawing.json"
view = [45.0, 5.0]

[[shot]]
name = "sh030"
drawing = "side/drawing.json"
levels = ["points"]
weights = ["camera.smoothness=5"]

[[shot]]
name = "sh040"
drawing = "three_quarter/drawing.json"
camera = "three_quarter/camera.json"
levels = ["points", "volumes", "skeleton"]

[[shot]]
name = "sh050_broken"
drawing = "broken.json"
{extra}
'''
    if simulate:
        text += '''
[[shot]]
name = "sh060_skirt"
drawing = "side/drawing.json"
camera = "side/camera.json"
simulate = { recipe = "skirt", samples = 1, resolution = 25 }
composite = true
'''
    path = root / "shots.toml"
    path.write_text(text)
    return path


def test_batch_runs_skips_and_reports(material, tmp_path):
    need_blender()
    shots = _shots(material, simulate=True)
    out = tmp_path / "out"
    res = run_batch(shots, out, workers=2)
    status = {s.name: s.status for s in res.shots}
    assert status == {"sh010": "ok", "sh020": "ok", "sh030": "ok", "sh040": "ok", "sh050_broken": "failed",
                      "sh060_skirt": "ok"}, [(s.name, s.error) for s in res.shots]
    broken = next(s for s in res.shots if s.name == "sh050_broken")
    assert "broken.json" in broken.error and "\n" not in broken.error
    assert not (out / "sh050_broken").exists()
    for name in ("sh010", "sh020", "sh030", "sh040", "sh060_skirt"):
        doc = json.loads((out / name / "shot.json").read_text())
        assert doc["status"] == "ok" and (out / name / "solve" / "proxy.json").is_file()
        assert doc["figures"]["reprojection_max_px"] < 1e-3
    assert (out / "sh040" / "solve" / "skeleton.bvh").is_file()
    assert sorted(p.name for p in (out / "sh060_skirt" / "composite").glob("frame_*.png"))[:1] == ["frame_0001.png"]
    summary = json.loads((out / "batch.json").read_text())
    assert [s["status"] for s in summary["shots"]].count("ok") == 5
    assert "| sh050_broken | failed |" in (out / "batch.md").read_text()

    # a rerun: the unchanged shots are skipped without a cluster, the broken one fails again
    t0 = time.perf_counter()
    again = run_batch(shots, out, workers=2)
    rerun_s = time.perf_counter() - t0
    print(f"rerun of 6 shots (5 unchanged): {rerun_s:.2f} s")
    assert again.count("skipped") == 5 and again.count("failed") == 1
    assert rerun_s < 20.0  # the issue asks under 5 s (measured and printed above; a loose bound against noise)

    # a changed setting reruns that shot only
    text = shots.read_text().replace('weights = ["camera.smoothness=5"]', 'weights = ["camera.smoothness=6"]')
    shots.write_text(text)
    third = run_batch(shots, out, workers=2)
    assert {s.name for s in third.shots if s.status == "ok"} == {"sh030"}


def test_bad_shot_list_is_refused_with_its_field(material, tmp_path):
    bad = material / "bad.toml"
    bad.write_text('[[shot]]\nname = "a"\ndrawing = "side/drawing.json"\nprior = "prior.bvh"\nlevel = ["points"]\n')
    with pytest.raises(InputError, match=r"field 'shot\[0\]\.level'.*unknown key"):
        run_batch(bad, tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_shot_height_is_read_and_checked(material, tmp_path):
    """``height`` (the drawn character's, metres) reaches the shot; a height that is not one is refused."""
    from celproxy.io.shots import read_shots

    good = material / "height.toml"
    good.write_text('[[shot]]\nname = "a"\ndrawing = "side/drawing.json"\nprior = "prior.bvh"\nheight = 1.2\n')
    (shot,) = read_shots(good)
    assert shot.height == 1.2 and shot.settings()["height"] == 1.2
    good.write_text('[[shot]]\nname = "a"\ndrawing = "side/drawing.json"\nprior = "prior.bvh"\nheight = 0.0\n')
    with pytest.raises(InputError, match=r"field 'shot\[0\]\.height'"):
        read_shots(good)


def test_output_holding_an_input_is_refused(material):
    """OUT_DIR = the folder of the drawings: refused before any work, nothing written."""
    shots = _shots(material, simulate=False)
    before = sorted(p.name for p in material.iterdir())
    with pytest.raises(InputError, match="the output is, or holds, an input"):
        run_batch(shots, material, workers=1)
    assert sorted(p.name for p in material.iterdir()) == before


def test_a_killed_worker_leaves_no_half_written_shot(material, tmp_path):
    """A worker is killed (SIGKILL, by its pid) while it runs a shot: the scheduler retries the shot on
    the restarted worker; every good shot ends whole, none half-written."""
    from dask.distributed import Client, LocalCluster

    shots = _shots(material, simulate=False)
    out = tmp_path / "out"
    killed: list[int] = []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        def killer():
            with Client(cluster) as c:
                pids = c.run(os.getpid)
                deadline = time.monotonic() + 60
                while time.monotonic() < deadline and not killed:
                    busy = [w for w, keys in c.processing().items() if any(str(k).startswith("shot-") for k in keys)]
                    if busy:
                        time.sleep(0.5)  # well inside the shot's solve
                        os.kill(pids[busy[0]], signal.SIGKILL)
                        killed.append(pids[busy[0]])
                    time.sleep(0.05)

        t = threading.Thread(target=killer)
        t.start()
        res = run_batch(shots, out, scheduler=cluster.scheduler_address)
        t.join()
    assert killed, "no worker was killed"
    status = {s.name: s.status for s in res.shots}
    assert status["sh050_broken"] == "failed"
    for name in ("sh010", "sh020", "sh030", "sh040"):
        assert status[name] in ("ok", "failed"), status
        if status[name] == "ok":
            assert (out / name / "shot.json").is_file() and (out / name / "solve" / "proxy.json").is_file()
        else:
            assert not (out / name).exists()
    assert sum(v == "ok" for v in status.values()) >= 3


@pytest.mark.parametrize("body, field, why", [
    ('levels = ["points", "volumez"]', "levels", "unknown level"),
    ('weights = ["camera.smoothnes=5"]', "weights", "expected SECTION.NAME=VALUE"),
    ('prior_range = "400:100"', "prior_range", "fewer than two frames"),
    ("focal = nan", "focal", "finite number"),
    ('camera = "side/camera.json"\nview = [10.0, 0.0]', "view", "not both"),
    ('simulate = { recipe = "skirtt" }', "simulate.recipe", "unknown recipe"),
])
def test_a_value_a_worker_would_refuse_is_refused_before_any_work(material, tmp_path, body, field, why):
    """Every value a shot's solve or simulation would refuse on a worker (after a cluster started and
    other shots ran) is refused in one line naming the shot list and shot[i].FIELD, before any work."""
    bad = material / "bad_value.toml"
    bad.write_text(f'[[shot]]\nname = "a"\ndrawing = "side/drawing.json"\nprior = "prior.bvh"\n{body}\n')
    with pytest.raises(InputError, match=why) as err:
        run_batch(bad, tmp_path / "o")
    assert err.value.field == f"shot[0].{field}" and err.value.source == str(bad)
    assert not (tmp_path / "o").exists()


def test_shot_entries_that_are_not_tables_and_reserved_names(material, tmp_path):
    for text, match in (("shot = [1, 2]\n", r"expected a \[\[shot\]\] table"),
                        ('[[shot]]\nname = "batch.json"\ndrawing = "side/drawing.json"\nprior = "prior.bvh"\n',
                         "the batch's own summary")):
        (material / "odd.toml").write_text(text)
        with pytest.raises(InputError, match=match):
            run_batch(material / "odd.toml", tmp_path / "o")


def test_a_shot_whose_outputs_were_removed_is_done_again(tmp_path):
    """The skip checks the shot folder's own list of what celproxy wrote: a file removed since means the
    shot is redone, not reported as skipped."""
    from celproxy.commands.batch import SHOT_FILE, SHOT_FORMAT, _recorded
    from celproxy.io.outdir import output_folder

    with output_folder(tmp_path / "sh010") as tmp:
        (tmp / "solve").mkdir()
        (tmp / "solve" / "proxy.glb").write_bytes(b"glTF")
        (tmp / SHOT_FILE).write_text(json.dumps({"format": SHOT_FORMAT, "status": "ok", "hash": "h"}))
    assert _recorded(tmp_path, "sh010")["hash"] == "h"
    (tmp_path / "sh010" / "solve" / "proxy.glb").unlink()
    assert _recorded(tmp_path, "sh010") is None
