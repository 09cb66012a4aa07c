from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests"
FIXTURES = TESTS / "fixtures"
DATA = ROOT.parent / "shared" / "data"
MOCAP = DATA / "mocap"
DRAWN = DATA / "drawn"

#: Marks one test that reads ``../shared/data`` (it skips where that is absent); tests that need only
#: the bundled sample, or nothing, are never marked.
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared data not found at {DATA}")
needs_mocap = pytest.mark.skipif(not MOCAP.is_dir(), reason=f"shared motion capture not found at {MOCAP}")


def need_blender():
    """Skip without bpy, except under CI, where its absence fails."""
    from celproxy.blender import blender_available

    if not blender_available():
        if os.environ.get("CI"):
            pytest.fail("bpy (Blender as a Python module) is required in CI: pip install -e '.[blender]'")
        pytest.skip("bpy (Blender as a Python module) is not installed: pip install -e '.[blender]'")


def all_bvh() -> list[Path]:
    return sorted(MOCAP.rglob("*.bvh")) if MOCAP.exists() else []


@pytest.fixture(scope="session")
def data_dir() -> Path:
    if not DATA.exists():
        pytest.skip(f"shared data not found at {DATA}")
    return DATA


@pytest.fixture(scope="session")
def sample_dir() -> Path:
    from celproxy.commands.demo import sample_dir

    return sample_dir()


def _validator_missing() -> str | None:
    """Why the Khronos glTF validator cannot run here, or None when it can."""
    if shutil.which("node") is None:
        return "node is not on PATH"
    if not (ROOT / "node_modules" / "gltf-validator" / "package.json").exists():
        return "node_modules/gltf-validator is missing (run `npm ci` in the repository root)"
    return None


def run_gltf_validator(path: Path) -> dict:
    """The Khronos validator's summary of a .glb; skips when it is not installed, except under CI,
    where it fails (CI installs it with `npm ci`)."""
    why = _validator_missing()
    if why is not None:
        if os.environ.get("CI"):
            pytest.fail(f"the Khronos glTF validator is required in CI: {why}")
        pytest.skip(f"Khronos glTF validator not available: {why}")
    script = ROOT / "tests" / "gltf_validate.mjs"
    res = subprocess.run([shutil.which("node"), str(script), str(path)], capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


@pytest.fixture(scope="session")
def truth_clip():
    """CMU 07_03 walk on the CC_Base rig: the ground truth of the project-then-recover tests."""
    if not MOCAP.exists():
        pytest.skip("shared motion capture not found")
    from celproxy.io.mocap import read_clip

    return read_clip(MOCAP / "cmu-cc" / "cmu_07_03_walk.bvh")


@pytest.fixture(scope="session")
def other_walk():
    """CMU 07_12 brisk walk (another style, the same rig): a prior that is not the truth."""
    if not MOCAP.exists():
        pytest.skip("shared motion capture not found")
    from celproxy.io.mocap import read_clip

    return read_clip(MOCAP / "cmu-cc" / "cmu_07_12_brisk_walk.bvh")


@pytest.fixture
def outside_drawing(tmp_path, sample_dir) -> tuple[Path, Path]:
    """The sample's drawing written into ``tmp_path/work`` with its images in ``tmp_path/frames``,
    outside the drawing's folder; frame 1's image is a link (``tmp_path/link.png``). Returns (the
    drawing file, the frames folder)."""
    import dataclasses

    from celproxy.io.drawing_json import read_drawing, write_drawing

    frames = tmp_path / "frames"
    shutil.copytree(sample_dir / "frames", frames)
    work = tmp_path / "work"
    work.mkdir()
    seq = read_drawing(sample_dir / "drawing.json")
    images = [str(frames / Path(p).name) for p in seq.images]
    os.symlink(images[1], tmp_path / "link.png")
    images[1] = str(tmp_path / "link.png")
    write_drawing(dataclasses.replace(seq, images=tuple(images)), work / "drawing.json")
    return work / "drawing.json", frames
