"""Level 3 on Watercolor-Man (issue 16): the paper's closed form (x^m, the prior's bone lengths) beside
the skeleton in the drawing's proportions (celproxy.proxies.drawn_skeleton), on the same alignment.

Run:  python benchmarks/bench_drawn_skeleton.py [--order artist|file] [--data DIR] [PRIOR_KEY ...]

The drawing: CharacterGAN's Watercolor-Man (painted walk, profile, 250 × 250), imported in the
artist's order (``animation_list.txt``), pelvis and neck derived as in the evaluation; the prior: the
shared CMU walk with the lowest time-warp cost of those given (default 06_01, 07_12, 07_03, 12_01),
view searched and camera estimated. Printed: the skeleton's reprojection RMS over the drawn joints
(its forward kinematics, projected with the estimated camera), the largest change of a bone's length
over the frames, and how far the planted feet move per frame during the contacts found from the
prior, beside the prior's own foot slide on the same frames.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from celproxy.config import SETTINGS
from celproxy.evaluate.data import default_data_dir, load_clip, prior_by_key
from celproxy.evaluate.drawn import DRAWN_FOLDER, add_derived_markers
from celproxy.io.images import read_frame_images
from celproxy.io.importers import IMPORTERS
from celproxy.pipeline import align_prior, solve_proxy
from celproxy.proxies.drawn_skeleton import foot_slide


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--order", choices=("artist", "file"), default="artist")
    ap.add_argument("--data", type=Path, default=None)
    ap.add_argument("priors", nargs="*", default=["06_01", "07_12", "07_03", "12_01"])
    a = ap.parse_args()
    data = a.data or default_data_dir()
    imp = IMPORTERS["charactergan"](Path(data) / DRAWN_FOLDER, **({} if a.order == "artist" else {"order": "file"}))
    seq, _ = add_derived_markers(imp.sequence)
    best = None
    for key in a.priors:
        clip = load_clip(str(Path(data) / "mocap" / prior_by_key(key).path))
        al = align_prior(seq, clip.markers(), clip.profile.markers, clip.motion.fps)
        print(f"prior {key}: time-warp cost {al.warp.cost:.3f}, prior reprojection {al.rms_px:.1f} px")
        if best is None or al.warp.cost < best[0].warp.cost:
            best = (al, clip, key)
    al, clip, key = best
    cols = [clip.profile.markers.index(m) for m in al.markers]
    images = read_frame_images(seq.images)
    cam = al.camera.frames(seq.n_frames)
    drawn = seq.points[:, [seq.markers.index(m) for m in al.markers]]
    print(f"kept {key}; {seq.n_frames} frames ({a.order} order), {len(al.markers)} markers")
    for follow in (False, True):
        st = replace(SETTINGS, skeleton=replace(SETTINGS.skeleton, follow_drawing=follow))
        t0 = time.perf_counter()
        res = solve_proxy(seq, al, levels=("points", "skeleton"), images=images, prior_motion=clip.motion,
                          prior_profile=clip.profile, prior_markers=clip.markers()[:, cols], settings=st)
        dt = time.perf_counter() - t0
        sk = res.skeleton
        e = np.linalg.norm(cam.project(sk.markers) - drawn, axis=-1)
        per = np.sqrt(np.nanmean(e ** 2, axis=0))
        m = sk.motion
        pos = m.joint_positions()
        child = np.arange(1, m.skeleton.n_joints)
        spread = np.ptp(np.linalg.norm(pos[:, child] - pos[:, m.skeleton.parents[child]], axis=-1), axis=0).max()
        name = "drawing's proportions" if follow else "paper's closed form"
        print(f"{name:>22}: reprojection RMS {np.sqrt(np.nanmean(e ** 2)):.2f} px over the drawn joints "
              f"(worst {al.markers[int(np.nanargmax(per))]} {np.nanmax(per):.1f} px); bone lengths constant to "
              f"{spread:.1e} m; solve {dt:.2f} s")
        if sk.contacts is not None:
            s, p = foot_slide(sk.markers, sk.contacts), foot_slide(al.prior_points, sk.contacts)
            print(f"{'':>22}  planted feet: {s['pairs']} contact frame pairs, move {s['max'] * 100:.2f} cm/frame at most "
                  f"(mean {s['mean'] * 100:.2f}); the prior's own feet there {p['max'] * 100:.2f} cm/frame at most")
            lengths = ", ".join(f"{al.markers[x]}-{al.markers[y]} {v:.3f}" for (x, y), v in sk.lengths.lengths.items())
            print(f"{'':>22}  bone lengths from the drawing (m): {lengths}")


if __name__ == "__main__":
    main()
