"""How closely the level-3 rig (its joint angles on the prior's hierarchy) follows its own solved markers,
and how well it reprojects, on cells of the prior × truth matrix (camera known).

    python benchmarks/bench_skeleton_fk.py [--priors cmu-cc/cmu_05_14_attitude_arabesque.bvh,...]

Per cell (a shared walk drawn as truth, side and three-quarter view, as ``celproxy evaluate`` §7): the
skeleton's reprojection RMS over the drawn markers (px), its root-relative error to the truth (m, beside
level 1's), and the largest distance between the rig's markers (forward kinematics) and the solved
level-3 markers (m). Printed per cell and as means, with ``--directions`` also beside the branching
joints turned by the directions to their children only (the turn before this benchmark's change), in
the same run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from celproxy.evaluate.matrix import TRUTHS, VIEWS, draw_truth
from celproxy.io.mocap import read_clip
from celproxy.pipeline import align_prior, solve_proxy

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def cells(priors: list[str]) -> list[dict]:
    out = []
    for prior in priors:
        p = read_clip(DATA / "mocap" / prior)
        for truth in TRUTHS:
            if truth == prior:
                continue
            t = read_clip(DATA / "mocap" / truth)
            for view in VIEWS:
                sc = draw_truth(str(DATA), truth, view, clip=t)
                d = sc.drawing
                with threadpool_limits(1):
                    al = align_prior(d, p.markers(), p.profile.markers, p.motion.fps, camera=sc.camera)
                    cols = [p.profile.markers.index(m) for m in al.markers]
                    res = solve_proxy(d, al, levels=("points", "skeleton"), prior_motion=p.motion,
                                      prior_profile=p.profile, prior_markers=p.markers()[:, cols])
                dc = [d.markers.index(m) for m in al.markers]
                truth3d = sc.points3d[:, dc]
                fk, solved, l1 = res.skeleton.markers, res.skeleton.solved, res.proxy.points
                root = al.markers.index("pelvis")

                def rel(X):
                    return X - X[:, root:root + 1]

                uv = sc.camera.frames(d.n_frames).project(fk)
                out.append({
                    "cell": f"{Path(prior).stem[:14]} on {Path(truth).stem[:10]}@{view:.0f}",
                    "reprojection_px": float(np.sqrt(np.nanmean(((uv - d.points[:, dc]) ** 2).sum(-1)))),
                    "root_relative_m": float(np.linalg.norm(rel(fk) - rel(truth3d), axis=-1).mean()),
                    "level1_root_relative_m": float(np.linalg.norm(rel(l1) - rel(truth3d), axis=-1).mean()),
                    "rig_off_solved_m": float(np.linalg.norm(fk - solved, axis=-1).max()),
                })
    return out


def summary(rows: list[dict]) -> str:
    keys = ("reprojection_px", "root_relative_m", "rig_off_solved_m")
    mean = {k: np.mean([r[k] for r in rows]) for k in keys}
    return (f"mean over {len(rows)} cells: reprojection {mean['reprojection_px']:.2f} px, root-relative "
            f"{mean['root_relative_m'] * 100:.2f} cm (level 1 {np.mean([r['level1_root_relative_m'] for r in rows]) * 100:.2f}), "
            f"rig off its solved markers {mean['rig_off_solved_m'] * 100:.1f} cm per cell "
            f"(worst {max(r['rig_off_solved_m'] for r in rows) * 100:.1f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--priors", default="cmu-cc/cmu_05_14_attitude_arabesque.bvh,cmu-cc/cmu_07_12_brisk_walk.bvh")
    ap.add_argument("--directions", action="store_true", help="also run the turn by directions, as before")
    a = ap.parse_args()
    priors = a.priors.split(",")
    rows = cells(priors)
    for r in rows:
        print(f"{r['cell']:<34} reprojection {r['reprojection_px']:5.2f} px  root-relative "
              f"{r['root_relative_m'] * 100:5.2f} cm  rig off solved {r['rig_off_solved_m'] * 100:4.1f} cm")
    print("reach turn:", summary(rows))
    if a.directions:
        import celproxy.proxies.skeleton as sk

        sk._turn_to_reach = lambda v, u, aimed: sk._align(v, u)
        print("directions only:", summary(cells(priors)))


if __name__ == "__main__":
    main()
