"""What celproxy promises about the user's files (docs/promises.md): an output folder never eats an input
or a user's file, concurrent runs take turns, and a killed run leaves nothing half-written."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import MOCAP, needs_mocap

from celproxy.cli import main
from celproxy.errors import InputError
from celproxy.io.outdir import MARKER_FILE, foreign_files, lock_path, output_folder


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture()
def scene(sample_dir, tmp_path):
    out = tmp_path / "scene"
    r = run("synth", sample_dir / "truth_walk_12_01.bvh", "--duration", 0.5, "--size", 160, 120, "-o", out)
    assert r.exit_code == 0, r.output
    return out


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# ------------------------------------------------------------------ 1. an output folder never holds an input

@pytest.mark.parametrize("where", ["same", "parent", "images"])
def test_solve_refuses_an_output_folder_that_holds_its_input(scene, sample_dir, where):
    before = _tree(scene)
    out = {"same": scene, "parent": scene.parent, "images": scene / "frames"}[where]
    r = run("solve", scene / "drawing.json", "--prior", sample_dir / "prior_walk_06_01.bvh", "-o", out)
    assert r.exit_code == 2, r.output
    assert "input of this command" in r.output and len(r.output.strip().splitlines()) == 1
    assert _tree(scene) == before  # drawing.json, frames/ and truth.json are all still there, unchanged


def test_output_inside_an_input_folder_is_refused(sample_dir, tmp_path):
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "walk.bvh").write_bytes((sample_dir / "prior_walk_06_01.bvh").read_bytes())
    r = run("solve", sample_dir / "drawing.json", "--prior", lib, "-o", lib / "out")
    assert r.exit_code == 2 and "inside an input folder" in r.output, r.output
    assert sorted(p.name for p in lib.iterdir()) == ["walk.bvh"]


def test_synth_refuses_to_write_over_its_clip(sample_dir, tmp_path):
    clip = tmp_path / "c" / "clip.bvh"
    clip.parent.mkdir()
    clip.write_bytes((sample_dir / "truth_walk_12_01.bvh").read_bytes())
    r = run("synth", clip, "--duration", 0.25, "-o", clip.parent)
    assert r.exit_code == 2 and "input of this command" in r.output
    assert [p.name for p in clip.parent.iterdir()] == ["clip.bvh"]


# --------------------------------------------------- 2. a user's file in an earlier output folder is never lost

def test_a_users_file_in_an_output_folder_is_refused_then_replaced_with_force(scene, sample_dir):
    (scene / "my_notes.txt").write_text("mine")
    (scene / "frames" / "extra.png").write_bytes(b"also mine")
    args = ["synth", sample_dir / "truth_walk_12_01.bvh", "--duration", 0.25, "--size", 160, 120, "-o", scene]
    r = run(*args)
    assert r.exit_code == 2 and "my_notes.txt" in r.output and "frames/extra.png" in r.output, r.output
    assert "--force" in r.output and (scene / "my_notes.txt").read_text() == "mine"
    assert foreign_files(scene) == ["frames/extra.png", "my_notes.txt"]
    r = run(*args, "--force")
    assert r.exit_code == 0, r.output
    assert not (scene / "my_notes.txt").exists() and len(list((scene / "frames").iterdir())) == 6


def test_the_marker_lists_what_celproxy_wrote(scene):
    doc = json.loads((scene / MARKER_FILE).read_text())
    assert doc["format"] == "celproxy.output" and doc["version"] == 1
    assert {"drawing.json", "camera.json", "truth.json", "frames/0001.png"} <= set(doc["files"])
    assert foreign_files(scene) == []


def test_an_old_marker_still_means_celproxy_wrote_the_folder(tmp_path):
    out = tmp_path / "old"
    out.mkdir()
    (out / MARKER_FILE).write_text("written by celproxy; this folder may be replaced by a later run\n")
    (out / "proxy.json").write_text("{}")
    with output_folder(out) as tmp:
        (tmp / "a.txt").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == [MARKER_FILE, "a.txt"]


# ----------------------------------------------------------------- 3. concurrent writers take turns

_WRITER = textwrap.dedent("""
    import sys, time
    from celproxy.io.outdir import output_folder
    out, tag = sys.argv[1], sys.argv[2]
    for k in range(8):
        with output_folder(out) as tmp:
            for i in range(20):
                (tmp / f"f{i}.txt").write_text(f"{tag} {k}")
            time.sleep(0.01)
""")


def test_concurrent_writers_take_turns_and_leave_nothing_behind(tmp_path):
    out = tmp_path / "out"
    procs = [subprocess.Popen([sys.executable, "-c", _WRITER, str(out), str(t)], stderr=subprocess.PIPE, text=True)
             for t in range(3)]
    errs = [p.communicate(timeout=120)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], errs
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no .out.* temporaries, no .out.old.*, no lock
    contents = {p.read_text() for p in out.glob("f*.txt")}
    assert len(contents) == 1 and len(list(out.glob("f*.txt"))) == 20  # one writer's whole output
    assert not lock_path(out).exists()


def test_a_failed_replace_puts_the_earlier_output_back(tmp_path, monkeypatch):
    out = tmp_path / "out"
    with output_folder(out) as tmp:
        (tmp / "a.txt").write_text("first")
    real = os.replace
    calls = []

    def failing(src, dst):
        calls.append((src, dst))
        if len(calls) == 2:  # the new folder onto the path
            raise OSError(28, "No space left on device", str(dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", failing)
    with pytest.raises(OSError):
        with output_folder(out) as tmp:
            (tmp / "a.txt").write_text("second")
    monkeypatch.undo()
    assert (out / "a.txt").read_text() == "first" and sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_an_error_inside_leaves_no_temporary(tmp_path):
    with pytest.raises(InputError):
        with output_folder(tmp_path / "out") as tmp:
            (tmp / "x").write_text("half")
            raise InputError("boom")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------- 4. SIGTERM and SIGINT: clean up, one line, 143 / 130

@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_the_write_cleans_up_and_exits_with_one_line(sample_dir, tmp_path, sig):
    out = tmp_path / "scene"
    cmd = [sys.executable, "-m", "celproxy.cli", "synth", str(sample_dir / "truth_walk_12_01.bvh"), "--size", "900", "700",
           "-o", str(out)]
    # SIGINT at its default in the child: a shell starts a background job with SIGINT ignored, and a
    # process that inherits that keeps ignoring it (Python then installs no KeyboardInterrupt handler)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not any((p / "frames").exists() for p in tmp_path.glob(".scene.*")):
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    time.sleep(0.2)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, (stdout, stderr)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: interrupted by " + signal.Signals(sig).name), stderr
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------ import writes a drawing file, never a user's file

def test_import_never_overwrites_its_source_or_a_users_file(tmp_path):
    coco = tmp_path / "ann.json"
    coco.write_text(json.dumps({
        "images": [{"id": 1, "file_name": "a.png", "width": 100, "height": 80}],
        "annotations": [{"image_id": 1, "category_id": 1, "keypoints": [10, 10, 2] * 17, "num_keypoints": 17}],
        "categories": [{"id": 1, "name": "person", "keypoints": [
            "nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder", "left_elbow",
            "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee", "right_knee",
            "left_ankle", "right_ankle"]}]}))
    before = coco.read_bytes()
    r = run("import", "coco", coco, "-o", coco)
    assert r.exit_code == 2 and "input of this command" in r.output and coco.read_bytes() == before, r.output
    notes = tmp_path / "notes.json"
    notes.write_text('{"mine": true}')
    r = run("import", "coco", coco, "-o", notes)
    assert r.exit_code == 2 and "not a celproxy drawing" in r.output and notes.read_text() == '{"mine": true}'
    r = run("import", "coco", coco, "-o", tmp_path / "d.json")
    assert r.exit_code == 0, r.output
    assert run("import", "coco", coco, "-o", tmp_path / "d.json").exit_code == 0  # its own drawing is replaced
    assert run("import", "coco", coco, "-o", notes, "--force").exit_code == 0


# ------------------------------------------- 6-11. every bad input: one plain line, exit 2, nothing written

def _drawing_doc(sample_dir) -> dict:
    return json.loads((sample_dir / "drawing.json").read_text())


def _bvh_chain(n: int) -> str:
    t = "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n"
    t += "".join(f"JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n" for i in range(1, n))
    return t + "}\n" * n + "MOTION\nFrames: 1\nFrame Time: 0.01\n" + " ".join(["0"] * 3 * n) + "\n"


def _one_joint_bvh(value: str = "0", frames: int = 2) -> str:
    return ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n"
            f"MOTION\nFrames: {frames}\nFrame Time: 0.01\n" + f"0 {value} 0\n" * frames)


def _hostile_drawing(sample_dir, tmp_path, change) -> Path:
    text = change(_drawing_doc(sample_dir))
    p = tmp_path / "d.json"
    p.write_text(text if isinstance(text, str) else json.dumps(text))
    for d in ("frames",):
        if not (tmp_path / d).exists():
            (tmp_path / d).symlink_to(sample_dir / d)
    return p


def _set(path, value):
    def change(doc):
        node = doc
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
        return json.dumps(doc).replace('"__BIG__"', "1" + "0" * 400)
    return change


HOSTILE_DRAWINGS = {
    "400-digit coordinate": (_set(["frames", 3, "points", "pelvis", 0], "__BIG__"), "401 digits"),
    "400-digit fps": (_set(["fps"], "__BIG__"), "401 digits"),
    "400-digit image size": (_set(["image_size", 0], "__BIG__"), "401 digits"),
    "5000-digit number": (lambda d: json.dumps(d).replace('"fps": 24.0', '"fps": 1' + "0" * 5000), "5001 digits"),
    "100,000 [": (lambda d: "[" * 100_000, "nested 100000 levels"),
    "fps 1e300": (_set(["fps"], 1e300), "expected a frame rate"),
    "fps 1e-300": (_set(["fps"], 1e-300), "expected a frame rate"),
    "fps 1e999": (lambda d: json.dumps(d).replace('"fps": 24.0', '"fps": 1e999'), "expected a finite number"),
    "absolute image": (_set(["frames", 2, "image"], "/etc/passwd"), "is an absolute path"),
    "image outside": (_set(["frames", 2, "image"], "../../etc/passwd"), "leaves the drawing's folder"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE_DRAWINGS))
def test_hostile_drawings_get_one_line(sample_dir, tmp_path, case):
    change, expected = HOSTILE_DRAWINGS[case]
    d = _hostile_drawing(sample_dir, tmp_path, change)
    for args in (["info", d], ["solve", d, "--prior", sample_dir / "prior_walk_06_01.bvh", "-o", tmp_path / "out"]):
        r = run(*args)
        lines = r.output.strip().splitlines()
        assert r.exit_code == 2 and len(lines) == 1 and lines[0].startswith("error: "), (case, r.output)
        assert expected in lines[0] and str(d) in lines[0], (case, lines[0])
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("case, text, expected", [
    ("3000 nested joints", _bvh_chain(3000), "more than 1000 joints"),
    ("500 nested joints", _bvh_chain(500), "unknown rig"),
    ("a value of 1e308", _one_joint_bvh("1e308"), "not a finite number within"),
    ("a 400-digit frame count", _one_joint_bvh().replace("Frames: 2", "Frames: " + "9" * 400), "expected 1 to 10^12"),
])
def test_hostile_bvh_get_one_line(sample_dir, tmp_path, case, text, expected):
    p = tmp_path / "clip.bvh"
    p.write_text(text)
    commands = [["synth", p, "-o", tmp_path / "out"]] + ([["info", p]] if "rig" not in expected else [])
    for args in commands:
        r = subprocess.run([sys.executable, "-m", "celproxy.cli", *map(str, args)], capture_output=True, text=True,
                           timeout=120)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and expected in lines[0], (case, r.stderr)
        assert "Traceback" not in r.stderr and "Warning" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_a_one_frame_prior_is_named_not_the_range(sample_dir, tmp_path):
    src = (sample_dir / "prior_walk_06_01.bvh").read_text()
    head, motion = src.split("MOTION", 1)
    lines = motion.strip().splitlines()
    p = tmp_path / "one.bvh"
    p.write_text(head + "MOTION\nFrames: 1\n" + lines[1] + "\n" + lines[2] + "\n")
    r = run("solve", sample_dir / "drawing.json", "--prior", p, "-o", tmp_path / "out")
    assert r.exit_code == 2 and "prior-range" not in r.output and "needs at least 2" in r.output, r.output


def test_find_prior_skips_a_fifo(sample_dir, tmp_path):
    lib = tmp_path / "lib"
    lib.mkdir()
    os.mkfifo(lib / "stuck.bvh")
    (lib / "walk.bvh").write_bytes((sample_dir / "prior_walk_06_01.bvh").read_bytes())
    r = subprocess.run([sys.executable, "-m", "celproxy.cli", "find-prior", str(sample_dir / "drawing.json"), str(lib),
                        "--top", "1"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "stuck.bvh: not a regular file" in r.stdout, r.stdout + r.stderr
    r = subprocess.run([sys.executable, "-m", "celproxy.cli", "info", str(lib / "stuck.bvh")], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "not a regular file" in r.stderr


def test_a_camera_for_other_images_is_refused_and_a_far_one_warned(sample_dir, tmp_path):
    cam = json.loads((sample_dir / "camera.json").read_text())
    cam["image_size"] = [100, 100]
    (tmp_path / "small.json").write_text(json.dumps(cam))
    r = run("solve", sample_dir / "drawing.json", "--prior", sample_dir / "prior_walk_06_01.bvh", "--camera",
            tmp_path / "small.json", "-o", tmp_path / "out")
    assert r.exit_code == 2 and "the camera is for 100x100 images" in r.output and "field 'image_size'" in r.output
    assert not (tmp_path / "out").exists()


def test_depth_check_reports_a_character_behind_or_far_from_the_camera():
    import numpy as np

    from celproxy.core.camera import Camera, intrinsics
    from celproxy.pipeline import depth_check

    K = intrinsics(700.0, (640, 480))
    cam = Camera(K[None], np.eye(3)[None], np.zeros((1, 3)), (640, 480))
    body = np.array([[[0.0, -0.9, 0.0], [0.0, 0.8, 0.0], [0.3, 0.0, 0.0]]])  # 1.7 m tall
    drawn = cam.project(body + [0, 0, 5.0])  # drawn as seen from 5 m
    assert depth_check(drawn, body + [0, 0, 5.0], cam) == []
    far = depth_check(drawn, body * 1.0 + [0, 0, 7200.0], cam)
    assert len(far) == 1 and "7200.00 m from the camera" in far[0] and "implies about 5.00 m" in far[0]
    behind = depth_check(drawn, body + [0, 0, -100.0], cam)
    assert len(behind) == 1 and "behind the camera" in behind[0]


def test_depth_check_is_quiet_on_the_truth_seen_from_above():
    """A standing figure seen from steeply above is short in the image because it is foreshortened: the
    true points under the true camera give no warning at any elevation (its spread across the view)."""
    import numpy as np

    from celproxy.core.camera import Camera, intrinsics, look_at
    from celproxy.pipeline import depth_check

    body = np.array([[[0.0, 0.0, 0.0], [0.0, 1.7, 0.0], [0.3, 1.4, 0.0], [-0.3, 1.4, 0.0], [0.0, 1.0, 0.25]]])
    K = intrinsics(900.0, (640, 480))
    for el in (0, 45, 70, 85, 90):
        e = np.radians(el)
        eye = np.array([0.0, 0.85, 0.0]) + 3.0 * np.array([0.0, np.sin(e), np.cos(e)]) + [0.0, 0.0, 1e-3]
        R, t = look_at(eye, np.array([0.0, 0.85, 0.0]))
        cam = Camera(K[None], R[None], t[None], (640, 480))
        assert depth_check(cam.project(body), body, cam) == [], el
    # still said when the figure is far from where the drawing puts it
    far = depth_check(cam.project(body), body + 5.0 * (np.array([0.0, 0.85, 0.0]) - eye), cam)  # 15 m farther
    assert len(far) == 1 and "implies about" in far[0]


def test_messages_keep_their_brackets(tmp_path):
    p = tmp_path / "d.json"
    p.write_text(json.dumps({"format": "celproxy.drawing", "version": 1, "image_size": [10, 10], "fps": 24,
                             "markers": ["pelvis"], "frames": [{"points": {"pelvis": [1, 2, 3]}}]}))
    r = run("info", p)
    assert r.exit_code == 2 and "expected [x, y]" in r.output, r.output


def test_disk_full_names_the_file(tmp_path, monkeypatch):
    from celproxy.io.atomic import atomic_write_text

    def full(fd):  # a full disk shows when the data is flushed, with no file name
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError) as exc:
        atomic_write_text(tmp_path / "x.json", "{}" * 10_000)
    monkeypatch.undo()
    assert exc.value.filename == str(tmp_path / "x.json") and list(tmp_path.iterdir()) == []


def test_a_solve_reports_its_steps(sample_dir, tmp_path):
    from celproxy.commands.solve import run_solve

    steps: list[str] = []
    run_solve(sample_dir / "drawing.json", sample_dir / "prior_walk_06_01.bvh", tmp_path / "out", progress=steps.append)
    assert [s.split()[0] for s in steps] == ["fitting", "solving", "writing"], steps


def test_an_input_reached_through_a_link_in_the_output_folder_is_refused(scene, sample_dir, tmp_path):
    """The prior given as a link inside the output folder: replacing the folder would take the link, a
    file celproxy did not write, with it (--force or not)."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "prior.bvh").symlink_to(sample_dir / "prior_walk_06_01.bvh")
    r = run("solve", scene / "drawing.json", "--prior", out / "prior.bvh", "-o", out, "--force")
    assert r.exit_code == 2 and "input of this command" in r.output, r.output
    assert (out / "prior.bvh").is_symlink()


@needs_mocap
def test_proxy_prior_frames_are_the_files_frames(tmp_path):
    """proxy.json numbers the prior's frames as the file does, as alignment.json does: CMU 12_01's frame
    0 is a reference pose that celproxy drops, and --prior-range counts from the file's start too."""
    clip = MOCAP / "cmu-cgspeed" / "cmu_12_01_walk.bvh"
    scene = tmp_path / "scene"
    assert run("synth", clip, "--duration", 0.5, "--size", 160, 120, "-o", scene).exit_code == 0
    for extra in ((), ("--prior-range", "100:400")):
        out = tmp_path / f"solved{len(extra)}"
        r = run("solve", scene / "drawing.json", "--prior", clip, "--camera",
                scene / "camera.json", "--levels", "points", "-o", out, *extra)
        assert r.exit_code == 0, r.output
        proxy = json.loads((out / "proxy.json").read_text())["prior_frames"]
        alignment = json.loads((out / "alignment.json").read_text())["prior_frames"]
        assert proxy == alignment and min(proxy) >= (100 if extra else 1)
    truth = json.loads((scene / "truth.json").read_text())["clip_frames"]
    assert min(truth) >= 1  # the synthetic drawing's own truth, in the file's numbers too
