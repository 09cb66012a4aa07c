"""Rebuild the bundled sample in src/celproxy/data/sample/ from ../shared/data (run from the repo root).

The sample: a synthetic drawn walk made by celproxy's own scene generator from CMU 12_01 (walk,
cgspeed MotionBuilder rig), and a *different* CMU clip, 06_01 (walk, another subject, on the
Reallusion CC_Base rig) as its motion prior. Both clips are trimmed and rewritten in metres, Y up.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from celproxy.commands.demo import SAMPLE_SYNTH  # noqa: E402
from celproxy.io.bvh import write_bvh  # noqa: E402
from celproxy.io.mocap import read_clip  # noqa: E402
from celproxy.io.synth_files import write_scene  # noqa: E402
from celproxy.synth import make_scene  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "mocap"
OUT = ROOT / "src" / "celproxy" / "data" / "sample"


def main() -> None:
    truth = read_clip(DATA / "cmu-cgspeed" / "cmu_12_01_walk.bvh")
    prior = read_clip(DATA / "cmu-cc" / "cmu_06_01_walk.bvh")
    # 12_01 frame 0 is a T-pose (data README): start at frame 1; keep 2.5 s.
    truth_m = truth.motion.slice(1, 1 + int(2.5 * truth.motion.fps))
    prior_m = prior.motion.slice(0, int(3.0 * prior.motion.fps))
    tmp = OUT.parent / ".sample-build"
    shutil.rmtree(tmp, ignore_errors=True)
    scene_dir = tmp / "scene"
    tmp.mkdir(parents=True)
    write_bvh(truth_m, tmp / "truth_walk_12_01.bvh", precision=5)
    write_bvh(prior_m, tmp / "prior_walk_06_01.bvh", precision=5)
    clip = read_clip(tmp / "truth_walk_12_01.bvh")
    scene, images = make_scene(clip.markers(), clip.profile.markers, clip.motion.fps, SAMPLE_SYNTH)
    write_scene(scene, images, scene_dir, clip.name)
    keep = {"ACKNOWLEDGMENT.md"}
    for p in list(OUT.iterdir()) if OUT.exists() else []:
        if p.name not in keep:
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    OUT.mkdir(parents=True, exist_ok=True)
    for p in scene_dir.iterdir():
        if p.name != ".celproxy-output":
            shutil.move(str(p), OUT / p.name)
    for p in tmp.glob("*.bvh"):
        shutil.move(str(p), OUT / p.name)
    shutil.rmtree(tmp)
    print(json.dumps(sorted(p.name for p in OUT.iterdir())))


if __name__ == "__main__":
    main()
