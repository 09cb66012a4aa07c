"""``celproxy annotate`` in a real browser: Debian's chromium driven by playwright-core (node).

Skips when node, ``node_modules/playwright-core`` or chromium are missing, except under CI, where
it fails. The browser script is ``tests/browser/annotate_e2e.mjs``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import pytest
from conftest import ROOT

SCRIPT = ROOT / "tests" / "browser" / "annotate_e2e.mjs"
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
SCREENSHOT_COPY = Path("/tmp/annotate-review.png")


def _browser_missing() -> str | None:
    if shutil.which("node") is None:
        return "node is not on PATH"
    if not (ROOT / "node_modules" / "playwright-core" / "package.json").exists():
        return "node_modules/playwright-core is missing (run `npm ci` in the repository root)"
    if not Path(CHROMIUM).exists():
        return f"chromium not found at {CHROMIUM} (set CHROMIUM)"
    return None


@pytest.fixture
def browser_tools():
    why = _browser_missing()
    if why is not None:
        if os.environ.get("CI"):
            pytest.fail(f"the browser test is required in CI: {why}")
        pytest.skip(f"browser test tools not available: {why}")


@contextmanager
def serve(args: list[str], cwd: Path):
    """``python -m celproxy ARGS`` serving on a free port; yields its URL, and stops it afterwards."""
    proc = subprocess.Popen([sys.executable, "-m", "celproxy", *args, "--port", "0", "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd)
    try:
        line = proc.stdout.readline()  # printed once the socket listens
        if "http://127.0.0.1:" not in line:
            proc.kill()
            _, err = proc.communicate(timeout=10)
            pytest.fail(f"the server did not start: {line!r} {err}")
        yield line.split(" at ", 1)[1].split()[0]
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


@pytest.fixture
def served_sample(tmp_path, sample_dir):
    """The bundled sample copied to a temporary folder, served by ``celproxy annotate``."""
    work = tmp_path / "sample"
    shutil.copytree(sample_dir, work)
    with serve(["annotate", str(work / "drawing.json"), "--prior", str(work / "prior_walk_06_01.bvh")], tmp_path) as url:
        yield url, work


def test_annotate_in_browser(browser_tools, served_sample, tmp_path, sample_dir):
    url, work = served_sample
    shots = tmp_path / "shots"
    shots.mkdir()
    res = subprocess.run([shutil.which("node"), str(SCRIPT), url, str(shots)], capture_output=True, text=True,
                         timeout=150, cwd=ROOT)
    assert res.stdout.strip(), res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["console"] == [], f"browser problems: {out['console']}\n{res.stderr}"
    assert res.returncode == 0, res.stderr

    original = json.loads((sample_dir / "drawing.json").read_text())
    saved = json.loads((work / "drawing.json").read_text())
    assert saved["format"] == "celproxy.drawing" and saved["markers"] == original["markers"]

    # the click: frame 0's current marker at the clicked pixel (image coordinates, 3 decimals)
    placed = out["expected"]["placed"]
    assert placed["frame"] == 0 and placed["marker"] == "pelvis"
    got = saved["frames"][0]["points"]["pelvis"]
    assert got == pytest.approx([round(v, 3) for v in placed["xy"]], abs=1.5e-3)
    assert got != pytest.approx(original["frames"][0]["points"]["pelvis"], abs=1.0)
    # clicked near (100, 300) in image pixels: the transform maps it back within a screen pixel
    scale = out["transform"]["scale"]
    assert got == pytest.approx([100.0, 300.0], abs=0.5 / scale + 1e-6)

    # copy forward: frame 1 is frame 0 (as edited) except the dragged head
    dragged = out["expected"]["dragged"]
    f0, f1 = saved["frames"][0]["points"], saved["frames"][1]["points"]
    for m, p in f0.items():
        if m != "head":
            assert f1[m] == p, m
    assert dragged["from"] == pytest.approx(f0["head"])
    assert f1["head"] == pytest.approx([round(v, 3) for v in dragged["xy"]], abs=1.5e-3)
    assert f1["head"] == pytest.approx([300.0, 60.0], abs=0.5 / scale + 1e-6)
    # the scan's boxes on frame 2, saved; its markers untouched
    f2 = saved["frames"][2]
    assert f2["points"] == original["frames"][2]["points"]
    assert f2.get("boxes") and f2["boxes"] == out["boxes"]
    assert all(len(q) == 4 for q in f2["boxes"].values())
    # everything else untouched, images kept
    for i in range(3, len(original["frames"])):
        assert saved["frames"][i] == original["frames"][i]
    assert [f["image"] for f in saved["frames"]] == [f["image"] for f in original["frames"]]
    # what the page showed after the reload is the file
    assert out["after_reload"]["placed"] == got and out["after_reload"]["dragged"] == f1["head"]

    # the solve ran from the page, into the output folder, and the review had its proxies
    assert (work / "celproxy-out" / "proxy.glb").exists()
    assert out["review"] == {"markers": 21, "volumes": 14, "frames": len(original["frames"]), "overlay": True}
    shot = shots / "review.png"
    assert shot.stat().st_size > 10_000
    shutil.copyfile(shot, SCREENSHOT_COPY)
    # nothing written outside the drawing, the output folder (and no sidecar: no view was stored)
    assert sorted(p.name for p in work.iterdir()) == sorted([p.name for p in sample_dir.iterdir()] + ["celproxy-out"])


def test_the_page_refuses_a_lost_update(browser_tools, served_sample):
    """Another program changes the drawing while the page is open: the page's save is refused with a
    message offering reload or overwrite, the other program's file stays, and overwrite writes the page's."""
    url, work = served_sample
    script = ROOT / "tests" / "browser" / "conflict_e2e.mjs"
    res = subprocess.run([shutil.which("node"), str(script), url, str(work / "drawing.json")], capture_output=True,
                         text=True, timeout=120, cwd=ROOT)
    assert res.stdout.strip(), res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert res.returncode == 0, out
    assert "another program changed the file" in out["message"] and "reload" in out["message"]
    assert out["saveState"] == "error" and out["onDiskAfterRefusal"] == [11, 22]
    assert out["conflictHidden"] is True
    saved = json.loads((work / "drawing.json").read_text())
    assert saved["frames"][0]["points"]["pelvis"] == pytest.approx(out["pagePelvis0"], abs=1e-3)  # the page's drawing
    assert saved["frames"][5]["points"]["pelvis"] != [11, 22]


def test_images_outside_the_folder_show_in_the_page(browser_tools, outside_drawing, tmp_path):
    """A drawing written outside its images' folder, opened with --allow-outside-images: frame 0's image
    (listed, outside) loads; frame 1's (a listed link) is refused and the page says why (issue 17)."""
    drawing, _ = outside_drawing
    with serve(["--allow-outside-images", "annotate", str(drawing)], tmp_path) as url:
        res = subprocess.run([shutil.which("node"), str(ROOT / "tests" / "browser" / "outside_e2e.mjs"), url],
                             capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert res.stdout.strip(), res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out.get("error") is None, out
    first, second = out["frames"]
    assert first["ready"] and first["width"] == 512, out
    assert not second["ready"] and second["failed"] == "it is a link", out
    # the refused image is not a console error: the page says it in the canvas instead
    assert out["console"] == [], out


def test_keyframes_clicked_then_suggested_and_a_frame_accepted(browser_tools, sample_dir, tmp_path):
    """The sample with every 4th frame annotated except frame 44: the page places frame 44's 21 markers
    by clicking, suggests (G), and accepts frame 2 (Enter); the saved drawing holds frame 44 as clicked,
    frame 2's accepted markers as confirmed and frame 3's as suggestions (issue 17)."""
    work = tmp_path / "served"
    shutil.copytree(sample_dir, work)
    doc = json.loads((work / "drawing.json").read_text())
    truth = {m: p for m, p in doc["frames"][44]["points"].items() if p is not None}
    for i, fr in enumerate(doc["frames"]):
        if i % 4 or i == 44:
            fr["points"] = {}
    (work / "drawing.json").write_text(json.dumps(doc))
    args = json.dumps({"frame": 44, "accept": 2, "points": truth})
    with serve(["annotate", str(work / "drawing.json"), "--prior", str(work / "prior_walk_06_01.bvh")], tmp_path) as url:
        res = subprocess.run([shutil.which("node"), str(ROOT / "tests" / "browser" / "suggest_e2e.mjs"), url, args],
                             capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert res.stdout.strip(), res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out.get("error") is None and out["console"] == [], out
    saved = json.loads((work / "drawing.json").read_text())
    assert saved["version"] == 2
    f44 = saved["frames"][44]["points"]
    assert set(f44) == set(truth)
    for m, p in out["clicked"].items():
        assert f44[m] == pytest.approx(p, abs=0.6), m  # where it was clicked (screen pixels → image)
    f2, f3 = saved["frames"][2], saved["frames"][3]
    assert len(f2["points"]) == 21 and not f2.get("suggested")
    assert not f3["points"] and len(f3["suggested"]) == 21
    assert all(s["source"] in ("prior", "tracked", "interpolated") for s in f3["suggested"].values())
    assert set(out["status"]) == {"suggested"}  # frame 3 in the page
