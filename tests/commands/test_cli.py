"""The command line: help, info, synth, demo, and one-line errors with exit code 2 that write nothing."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import MOCAP

from celproxy.cli import main


def run(*args, **kw):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False, **kw)


@pytest.mark.parametrize("cmd", [[], ["info"], ["import"], ["synth"], ["demo"]])
def test_help(cmd):
    r = run(*cmd, "--help")
    assert r.exit_code == 0 and "Usage:" in r.output


def test_info_bvh_json(sample_dir):
    r = run("info", sample_dir / "truth_walk_12_01.bvh", "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["kind"] == "bvh" and d["frames"] == 300 and d["fps"] == pytest.approx(120, rel=1e-3)
    assert d["profile"] == "cmu-motionbuilder" and d["markers"]["l_wrist"] == "LeftHand"
    assert d["units"].startswith("m") and d["markers_unmapped"] == []


@pytest.mark.skipif(not MOCAP.exists(), reason="shared data not found")
def test_info_bvh_table():
    r = run("info", MOCAP / "cmu-cgspeed" / "cmu_131_01_mj_start_walk_stop.bvh")
    assert r.exit_code == 0
    assert "cmu-3dsmax" in r.output and "cmu" in r.output and "l_wrist=LeftWrist" in r.output
    d = json.loads(run("info", MOCAP / "cmu-cgspeed" / "cmu_12_01_walk.bvh", "--json").output)
    assert d["frame0_reference_pose"] is True  # its frame 0 is a T-pose (data README)


def test_info_drawing_and_camera(sample_dir):
    d = json.loads(run("info", sample_dir / "drawing.json", "--json").output)
    assert d["kind"] == "drawing" and d["frames"] == 48 and d["image_size"] == [512, 384]
    assert d["visible_frames"]["l_wrist"] == 48 and d["images"] == 48 and d["images_missing"] == 0
    c = json.loads(run("info", sample_dir / "camera.json", "--json").output)
    assert c["kind"] == "camera" and c["static"] is True


def test_synth_writes_a_valid_scene(sample_dir, tmp_path):
    out = tmp_path / "scene"
    r = run("synth", sample_dir / "truth_walk_12_01.bvh", "--view", 45, 10, "-o", out, "--duration", 0.5,
            "--size", 200, 150, "--twos", "--tracking", "--noise", 1)
    assert r.exit_code == 0, r.output
    from celproxy.io.camera_json import read_camera
    from celproxy.io.drawing_json import read_drawing

    seq = read_drawing(out / "drawing.json")
    cam = read_camera(out / "camera.json", n_frames=seq.n_frames)
    assert seq.n_frames == 12 and cam.n_frames == 12
    assert all(Path(p).exists() for p in seq.images)
    truth = json.loads((out / "truth.json").read_text())
    assert truth["format"] == "celproxy.truth" and len(truth["points3d"]) == 12
    # running again replaces the folder celproxy wrote
    r = run("synth", sample_dir / "truth_walk_12_01.bvh", "-o", out, "--duration", 0.25, "--size", 200, 150)
    assert r.exit_code == 0 and len(list((out / "frames").iterdir())) == 6


def test_synth_refuses_a_users_folder(sample_dir, tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    r = CliRunner().invoke(main, ["synth", str(sample_dir / "truth_walk_12_01.bvh"), "-o", str(tmp_path / "mine")])
    assert r.exit_code == 2 and "was not written by celproxy" in r.output
    assert [p.name for p in (tmp_path / "mine").iterdir()] == ["notes.txt"]


def test_demo_runs(tmp_path):
    out = tmp_path / "demo"
    r = run("demo", "-o", out)
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    from celproxy.blender import blender_available

    steps = ["prior", "drawing", "synth", "align", "solve"]
    if blender_available() or os.environ.get("CI"):  # CI installs Blender: the demo must simulate there
        steps.append("simulate")
    steps += ["preview", "propagate"]
    assert [s["step"] for s in summary["steps"]] == steps
    prop = summary["steps"][-1]
    assert prop["suggested"] == 35 * 21 and prop["within_4px"] > 0.9  # 13 keyframes of 48
    from celproxy.io.drawing_json import read_drawing

    sug = read_drawing(out / "propagate" / "drawing.json")  # its images inside its folder
    assert sug.suggested.present.sum() == 35 * 21 and all(Path(p).exists() for p in sug.images)
    assert len(list((out / "preview").glob("preview_*.png"))) == 48
    if "simulate" in steps:
        import imageio_ffmpeg

        video = out / "composite" / "composite.mp4"
        assert summary["steps"][5]["video"] == str(video)
        assert imageio_ffmpeg.count_frames_and_secs(str(video))[0] == 48
        assert len(list((out / "composite").glob("frame_*.png"))) == 48
        assert (out / "sim" / "scene.blend").exists()
    assert summary["steps"][4]["reprojection_max_px"] <= 0.01
    assert (out / "solve" / "proxy.glb").stat().st_size > 1000 and (out / "solve" / "proxy.usdc").exists()
    assert (out / "solve" / "skeleton.bvh").exists() and (out / "solve" / "skeleton.glb").exists()
    assert summary["steps"][3]["view_error_deg"] < 15
    assert summary["steps"][2]["max_marker_difference_px"] <= 0.0005 + 1e-9  # drawing.json keeps 3 decimals
    assert (out / "synth" / "drawing.json").exists()
    from celproxy.io.camera_json import read_camera

    assert read_camera(out / "align" / "camera.json", n_frames=48).n_frames == 48


# --- bad input through the CLI: one line naming file/line/frame/field, exit 2, nothing written ----

def _bad_bvh(tmp_path):
    text = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n"
    p = tmp_path / "truncated.bvh"
    p.write_text(text)
    return p


BAD = {
    "malformed json": ('{"format": "celproxy.drawing", "version": 1,,}', r"d\.json:1: malformed JSON"),
    "wrong format": ('{"format": "celproxy.proxy", "version": 1}', r"d\.json: field 'format': cannot describe format 'celproxy.proxy'"),
    "wrong version": ('{"format": "celproxy.drawing", "version": 7}', r"field 'version': unsupported version 7"),
    "unknown marker": ('{"format": "celproxy.drawing", "version": 1, "image_size": [10, 10], "fps": 12, "markers": ["wrist"], "frames": [{}]}', r"field 'markers': unknown marker name 'wrist'"),
    "nan": ('{"format": "celproxy.drawing", "version": 1, "image_size": [10, 10], "fps": 12, "markers": ["head"], "frames": [{"points": {"head": [NaN, 1]}}]}', r"frame 0: field 'points.head': expected a finite number, found nan"),
    "infinite": ('{"format": "celproxy.drawing", "version": 1, "image_size": [10, 10], "fps": 12, "markers": ["head"], "frames": [{"points": {"head": [1, Infinity]}}]}', r"frame 0: field 'points.head': expected a finite number, found inf"),
    "far outside": ('{"format": "celproxy.drawing", "version": 1, "image_size": [10, 10], "fps": 12, "markers": ["head"], "frames": [{"points": {"head": [1, 1]}}, {"points": {"head": [1, -900]}}]}', r"frame 1: field 'points.head': point \(1, -900\) lies far outside"),
    "empty": ('{"format": "celproxy.drawing", "version": 1, "image_size": [10, 10], "fps": 12, "markers": ["head"], "frames": []}', r"field 'frames': the sequence is empty"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_drawing_via_cli(tmp_path, case):
    text, pattern = BAD[case]
    p = tmp_path / "d.json"
    p.write_text(text)
    r = CliRunner().invoke(main, ["info", str(p)])
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    import re

    assert re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in r.output
    assert sorted(x.name for x in tmp_path.iterdir()) == ["d.json"]


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("truncated", r"truncated\.bvh:10: truncated: the header promises 2 frames but only 1 follow"),
        ("channel", r"bad\.bvh:5: joint Hips: unknown channel 'Qrotation'"),
        ("count", r"bad\.bvh:10: frame 0 has 2 values; the hierarchy has 3 channels"),
    ],
)
def test_bad_bvh_via_cli_writes_nothing(tmp_path, text, pattern):
    if text == "truncated":
        p = _bad_bvh(tmp_path)
    else:
        body = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation %s\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n%s\n"
        p = tmp_path / "bad.bvh"
        p.write_text(body % ("Qrotation", "0 0 0") if text == "channel" else body % ("Yrotation", "0 0"))
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["synth", str(p), "-o", str(out)])
    assert r.exit_code == 2
    import re

    assert re.search(pattern, r.output.strip()), r.output
    assert len(r.output.strip().splitlines()) == 1
    assert not out.exists()
    assert sorted(x.name for x in tmp_path.iterdir()) == [p.name]


def test_path_that_does_not_exist(tmp_path):
    for args in (["info", str(tmp_path / "nope.bvh")], ["synth", str(tmp_path / "nope.bvh"), "-o", str(tmp_path / "o")],
                 ["import", "charactergan", str(tmp_path / "nope.csv"), "-o", str(tmp_path / "d.json")]):
        r = CliRunner().invoke(main, args)
        assert r.exit_code == 2, args
        assert "nope" in r.output and "does not exist" in r.output and "Traceback" not in r.output
    assert list(tmp_path.iterdir()) == []


def test_debug_shows_the_traceback(tmp_path):
    p = tmp_path / "d.json"
    p.write_text("{")
    r = CliRunner().invoke(main, ["--debug", "info", str(p)])
    assert r.exit_code != 0 and r.exception is not None and type(r.exception).__name__ == "InputError"


def test_installed_entry_point(tmp_path):
    exe = shutil.which("celproxy", path=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
    if exe is None:
        pytest.skip("celproxy is not installed as a command")
    p = tmp_path / "d.json"
    p.write_text("[1, 2")
    r = subprocess.run([exe, "info", str(p)], capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == "" and r.stderr.count("\n") == 1 and "malformed JSON" in r.stderr


def test_import_cli_coco_options(tmp_path):
    names = ["nose", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
             "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle"]
    kps = []
    for k in range(len(names)):
        kps += [10.0 + 5 * k, 20.0 + 3 * k, 1 if names[k] == "left_wrist" else 2]
    doc = {"images": [{"id": 1, "file_name": "f1.png", "width": 200, "height": 150}],
           "annotations": [{"id": 1, "image_id": 1, "category_id": 1, "keypoints": kps, "num_keypoints": len(names)}],
           "categories": [{"id": 1, "name": "person", "keypoints": names, "skeleton": []}]}
    src = tmp_path / "coco.json"
    src.write_text(json.dumps(doc))
    for flag, visible in (("keep", True), ("drop", False)):
        out = tmp_path / f"d_{flag}.json"
        r = CliRunner().invoke(main, ["import", "coco", str(src), "-o", str(out), "--occluded", flag])
        assert r.exit_code == 0, r.output
        d = json.loads(out.read_text())
        assert (d["frames"][0]["points"].get("l_wrist") is not None) is visible
    r = CliRunner().invoke(main, ["import", "coco", str(src), "-o", str(tmp_path / "x.json"), "--merge-distance", "0.3"])
    assert r.exit_code == 2 and "--merge-distance: for openpose only" in r.output
