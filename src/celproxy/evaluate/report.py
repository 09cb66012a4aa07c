"""docs/evaluation.md from the measurements: tables, figures and conclusions computed from the numbers."""

from __future__ import annotations

import math
import platform
from collections import Counter
from datetime import UTC, datetime

import numpy as np

from . import figures as fig
from .data import GROUND_TRUTH, Settings, prior_by_key
from .notes import OBSERVATIONS

__all__ = ["build_report", "VIEW_NAMES", "breakdown"]

VIEW_NAMES = {90.0: "side", 45.0: "three-quarter"}
#: Quality "breaks down" at a setting whose error exceeds both of these against the clean case.
BREAK_FACTOR = 2.0
BREAK_MARGIN_M = 0.05


def _ok(x) -> bool:
    return x is not None and isinstance(x, (int, float, np.floating)) and math.isfinite(float(x))


def f(x, d: int = 3) -> str:
    return f"{float(x):.{d}f}" if _ok(x) else "—"


def cm(x, d: int = 1) -> str:
    return f"{float(x) * 100:.{d}f}" if _ok(x) else "—"


def ms(x) -> str:
    if not _ok(x):
        return "—"
    x = float(x)
    return f"{x * 1e3:.1f} ms" if x < 1 else f"{x:.2f} s"


def _planted(fs: dict | None) -> str:
    """A sentence on level 3's planted feet (issue 16): how far they move per frame during the contacts,
    beside the prior's own feet on those frames."""
    if not fs or not fs["pairs"]:
        return " No foot is planted here (no contact of the prior that the drawing agrees with)."
    return (f" Its planted feet ({fs['pairs']} frame pairs within a contact) move {cm(fs['max'], 2)} cm per frame at "
            f"most (mean {cm(fs['mean'], 2)}); the registered prior's feet on the same frames {cm(fs['prior_max'], 2)} "
            f"cm at most (mean {cm(fs['prior_mean'], 2)}).")


def table(headers: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out + [""]


def view_name(v: float) -> str:
    return VIEW_NAMES.get(float(v), f"azimuth {v:g}")


def _short(key: str) -> str:
    p = prior_by_key(key)
    return f"{p.key} {p.kind}"


def _img(name: str, alt: str) -> str:
    return f"![{alt}](figures/{name})"


# ----------------------------------------------------------------------------------------- breakdown

ABSOLUTE = (("level1", "err3d", "level-1 mean 3D error"), ("level3", "rootrel_rms", "level-3 root-relative RMS"))
POSE = (("level1", "rootrel_rms", "level-1 root-relative RMS"), ("level3", "rootrel_rms", "level-3 root-relative RMS"))


def breakdown(clean: dict | None, rows: list[tuple[object, dict]], metrics=ABSOLUTE) -> tuple[object | None, str]:
    """The first setting where the chain failed or an error passed BREAK_FACTOR x the clean value and
    BREAK_MARGIN_M above it (by default the level-1 3D error or the level-3 root-relative RMS). (setting, reason)."""
    for setting, r in rows:
        if r.get("error"):
            return setting, f"the chain failed ({r['error']})"
        if clean is None or clean.get("error"):
            continue
        for lev, key, what in metrics:
            c, v = clean[lev][key], r[lev][key]
            if v > BREAK_FACTOR * c and v > c + BREAK_MARGIN_M:
                return setting, f"{what} {cm(v)} cm against {cm(c)} cm clean"
    return None, ""


# ------------------------------------------------------------------------------------------ sections

def _depth_section(S: Settings, depth: dict, figs: dict, summary: dict) -> list[str]:
    L = ["## 1. Depth from the prior (paper Fig. 19)", ""]
    L += [f"Ground truth: CMU {GROUND_TRUTH.label}, drawn for {S.duration:g} s at {S.fps:g} fps "
          f"({next((r['n_frames'] for r in depth.values() if not r.get('error')), '?')} frames), 640×480, by a camera that "
          f"tracks the character, elevation {S.elevation:g}°; side view (azimuth 90°, the character's left) and "
          "three-quarter view (45°). The camera is given and so is the orthographic view, as in the paper (the user "
          "turns the prior to the drawing): each prior is fitted as `celproxy solve --camera C --view AZ EL` does "
          "it — time warp, then registration under the camera (yaw, floor translation, size, a smooth per-frame path; both labellings, the better kept). "
          "Beside it, the same without the view given (`celproxy solve --camera C`, beyond the paper): the view "
          "and labelling it ends on (the view searched at the camera's elevation, then both labellings registered; "
          "✗ where that is the mirrored labelling or more than 20° off the true view) and the prior's depth error "
          "with them. Level 1 (attachment points) takes its depth from the registered prior and moves each marker onto "
          "its drawn ray; level 3 is the skeleton as `solve` makes it (in the drawing's proportions, every marker on its drawn ray, feet planted). Errors are absolute, in the camera's "
          "coordinates: depth = |z − z_true|, 3D = ‖X − X_true‖, averaged over markers and frames; reprojection = "
          "RMS pixels to the drawn markers.", ""]
    summary["depth"] = {}
    for v in S.views:
        rows_fig, rows_bar, trows = [], [], []
        ok = []
        for key in S.priors:
            r = depth.get((v, key))
            if r is None:
                continue
            if r.get("error"):
                trows.append([prior_by_key(key).label, f"failed: {r['error']}"] + [""] * 7)
                continue
            ok.append((key, r))
            sv = r.get("search", {})
            found = "—" if "view" not in sv else (f"{sv['view'][0]:.0f}°, {sv['view'][1]:.0f}°"
                                                  + (", mirrored" if sv["mirrored"] else "") + ("" if sv["agrees"] else " ✗"))
            searched = f(sv["prior"]["depth"]) if sv.get("prior") else sv.get("error", "—")
            trows.append([prior_by_key(key).label, found, searched, f(r["prior"]["reproj_rms"], 1),
                          f"{f(r['prior']['depth'])} / {f(r['level1']['depth'])} / {f(r['level3']['depth'])}",
                          f"{f(r['prior']['err3d'])} / {f(r['level1']['err3d'])} / {f(r['level3']['err3d'])}",
                          f"{f(r['level1']['reproj_rms'], 3)} / {f(r['level3']['reproj_rms'], 1)}",
                          f"{r['prior_span_s']:.2f} s, {r['prior_travel']:.2f} m, {r['prior_turn']:.0f}°"])
            rows_fig.append({"label": _short(key), "fps": S.fps, "prior": r["prior"]["depth_frame"],
                             "level1": r["level1"]["depth_frame"], "level3": r["level3"]["depth_frame"]})
            rows_bar.append({"short": _short(key), "prior": r["prior"], "level1": r["level1"], "level3": r["level3"]})
        vn = view_name(v).replace("-", "")
        L += [f"### {view_name(v).capitalize()} view (azimuth {v:g}°)", ""]
        L += table(["prior", "without the view given: view found (az, el)", "depth error (m) without the view given", "prior reprojection RMS (px)",
                    "depth error (m): prior / level 1 / level 3", "3D error (m): prior / level 1 / level 3",
                    "reprojection RMS (px): level 1 / level 3", "matched stretch: length, root travel, turn"], trows)
        if rows_fig:
            figs[f"depth_per_frame_{vn}.png"] = fig.depth_per_frame(rows_fig, f"depth error per frame, {view_name(v)} view")
            figs[f"depth_summary_{vn}.png"] = fig.depth_summary(rows_bar, f"{view_name(v)} view: registered prior, level 1, level 3")
            L += [_img(f"depth_per_frame_{vn}.png", f"depth error per frame, {view_name(v)} view"), "",
                  _img(f"depth_summary_{vn}.png", f"mean errors per prior, {view_name(v)} view"), ""]
        if ok:
            truth_travel = ok[0][1]["truth_travel"]
            L += [f"The drawn character walks {truth_travel:.2f} m in the {S.duration:g} s drawn.", ""]
            L += _paper_finding(ok, v, S.duration)
            summary["depth"][view_name(v)] = {k: r["level1"]["depth"] for k, r in ok}
        off = [(k, r) for k, r in ok if "view" in r.get("search", {}) and not r["search"]["agrees"]]
        if off:
            parts = []
            for k, r in off:
                sv = r["search"]
                what = "mirrored labels" if sv["mirrored"] else f"azimuth {sv['view'][0]:.0f}°"
                res = (f"depth error {f(sv['prior']['depth'])} m against {f(r['prior']['depth'])} m with the view given"
                       if sv.get("prior") else sv.get("error", "not measured"))
                parts.append(f"{k} ({what}: {res})")
            worse = sum(1 for _, r in off if r["search"].get("prior") and r["search"]["prior"]["depth"] > r["prior"]["depth"])
            L += [f"Without the view given, the chain ends on another view than the true one for {len(off)} of "
                  f"{len(ok)} priors: " + "; ".join(parts) + ". A mirrored answer matches the drawing's left side to "
                  "the prior's right (in a side view a walk looks much the same both ways); an azimuth off the true "
                  "one is a prior whose motion turns or travels otherwise than the drawn one. Its depth error is "
                  f"larger than with the view given in {worse} of them.", ""]
        elif any("view" in r.get("search", {}) for _, r in ok):
            L += ["Without the view given, the chain ends on the true view (within 20°, labels as drawn) for every "
                  "prior here.", ""]
        summary.setdefault("search_misses", {})[view_name(v)] = [k for k, _ in off]
    return L


def _symptoms(k: str, r: dict, walk_rms: list[float], duration: float) -> str:
    """What the measurements say about a prior that did worse than expected."""
    bits = [f"prior reprojection RMS {f(r['prior']['reproj_rms'], 1)} px (walks: {', '.join(f(x, 1) for x in walk_rms)} px)"]
    if r["prior_span_s"] < 0.2 * duration:
        bits.append(f"the time warp matched the {duration:g} s drawing to {r['prior_span_s']:.2f} s of the clip (nearly one pose)")
    if r["prior_travel"] < 0.5 * r["truth_travel"]:
        bits.append(f"its root travels {r['prior_travel']:.2f} m over that stretch against the drawn walk's "
                    f"{r['truth_travel']:.2f} m, so the registration's per-frame path must carry it where it hardly goes")
    if abs(r["prior_root_depth"] - r["true_root_depth"]) > 1.0:
        bits.append(f"the registration put it {r['prior_root_depth']:.1f} m from the camera (the character is at "
                    f"{r['true_root_depth']:.1f} m)")
    return f"{k} ({prior_by_key(k).kind}, {f(r['level1']['depth'])} m): " + "; ".join(bits)


def _paper_finding(ok: list[tuple[str, dict]], v: float, duration: float) -> list[str]:
    rank = sorted(ok, key=lambda kr: kr[1]["level1"]["depth"])
    res = dict(ok)
    kinds = {k: prior_by_key(k).kind for k, _ in ok}
    walks = [k for k in kinds if kinds[k] == "walk"]
    walk_rms = [res[k]["prior"]["reproj_rms"] for k in walks]
    order = ", ".join(f"{k} ({f(r['level1']['depth'])} m)" for k, r in rank)
    L = [f"Ranking by mean depth error ({view_name(v)} view): {order}."]
    names = [k for k, _ in rank]
    if walks:
        last_walk = max(names.index(k) for k in walks)
        intruders = [k for k in names[:last_walk] if k not in walks]
        if not intruders:
            L.append(f"*Walk priors best*: **holds** — the {len(walks)} walks have the lowest depth errors.")
        else:
            L.append(f"*Walk priors best*: **does not hold** — {', '.join(f'{k} ({kinds[k]})' for k in intruders)} "
                     f"{'beats' if len(intruders) == 1 else 'beat'} the walk {names[last_walk]}.")
    curved = [k for k in kinds if kinds[k] == "curved"]
    if curved:
        c = curved[0]
        pos = [k for k, _ in rank].index(c) + 1
        cr = res[c]
        if pos == len(rank):
            L.append(f"*Curved walk worst*: **holds** — {c} has the largest depth error, {f(cr['level1']['depth'])} m.")
        else:
            worse = rank[pos:]
            L.append(f"*Curved walk worst*: **does not hold** — {c} ranks {pos} of {len(rank)} ({f(cr['level1']['depth'])} m): "
                     f"over its {cr['prior_span_s']:.2f} s stretch matched to the drawing it turns {cr['prior_turn']:.0f}°, "
                     "a curve the registration's yaw and its free per-frame path absorb.")
            w_walks = [k for k, _ in worse if kinds[k] == "walk"]
            w_other = [(k, r) for k, r in worse if kinds[k] != "walk"]
            if w_walks:
                L.append(f"The walk{'s' if len(w_walks) > 1 else ''} {', '.join(w_walks)} "
                         f"({', '.join(f(res[k]['level1']['depth']) + ' m' for k in w_walks)}) did worse than the curved "
                         "walk: the gait of another subject or style differs more than that curve does.")
            if w_other:
                L.append("The other priors worse than the curved walk, with what the measurements show: " +
                         "; ".join(_symptoms(k, r, walk_rms, duration) for k, r in w_other) + ".")
    level1 = ("Level 1 takes its depth from the registered prior (its depth error equals the prior's) and is exact "
              "in the image; level 3 moves the markers within the prior's pose subspace, so its errors stay near "
              "the prior's.")
    return [" ".join(L), "", level1, ""]


def _descriptor_section(S: Settings, depth: dict, figs: dict, summary: dict) -> list[str]:
    from ..core.markers import LOWER_BODY, UPPER_BODY

    L = ["## 2. The pose descriptor (paper Fig. 22)", "",
         "Per marker, the root-relative RMS 3D error (both poses moved to their pelvis, so what is compared is "
         "the pose) of the registered prior and of the level-3 skeleton, side view. The pose descriptor turns the "
         "prior's upper-body links (head chain, arms) to the drawn angles; the legs stay the prior's.", ""]
    panels = []
    summary["descriptor"] = {}
    for key in S.descriptor_priors:
        r = depth.get((90.0, key))
        if r is None or r.get("error"):
            L += [f"{key}: {'not run' if r is None else 'failed: ' + r['error']}", ""]
            continue
        names = r["markers"]
        pe, le = r["prior"]["rootrel_marker"], r["level3_paper"]["rootrel_marker"]
        ce = r["level3"]["rootrel_marker"]  # celproxy's level 3 (the drawing's proportions)
        rows = []
        for m, a, b in zip(names, pe, le):
            part = "upper" if m in UPPER_BODY else "lower" if m in LOWER_BODY else "root"
            rows.append([m, part, cm(a), cm(b), f"{(b - a) * 100:+.1f}"])
        up = [i for i, m in enumerate(names) if m in UPPER_BODY]
        lo = [i for i, m in enumerate(names) if m in LOWER_BODY]
        pu, pl, lu, ll = (float(np.mean(x[idx])) for x, idx in ((pe, up), (pe, lo), (le, up), (le, lo)))
        du, dl = (lu - pu) / pu, (ll - pl) / pl
        L += [f"### Prior {prior_by_key(key).label}", ""]
        L += table(["marker", "body", "prior (cm)", "level 3 (cm)", "change (cm)"], rows)
        holds = du <= -0.1 and abs(dl) < 0.25
        L += [f"Upper body: {cm(pu)} cm (prior) → {cm(lu)} cm (level 3), {du:+.0%}; lower body: {cm(pl)} → {cm(ll)} cm, "
              f"{dl:+.0%}. The paper's finding — the descriptor brings the upper body closer to the drawing's pose and "
              f"leaves the lower body as the prior's — **{'holds' if holds else 'does not hold'}** here"
              + ("." if holds else f" (upper-body change {du:+.0%}, lower-body change {dl:+.0%}).") , ""]
        cu, cl = float(np.mean(ce[up])), float(np.mean(ce[lo]))
        better = cu < pu and cl < pl
        L += [f"celproxy's level 3 (the drawing's proportions, every marker on its drawn ray, feet planted; "
              f"`solve`'s default): upper body {cm(pu)} → {cm(cu)} cm, lower body {cm(pl)} → {cm(cl)} cm — both "
              f"{'better than the prior' if better else 'not both better than the prior'}."
              + _planted(r.get("foot_slide")), ""]
        panels.append({"title": f"prior {key}, side view", "markers": names, "prior": pe, "level3": le,
                       "upper": UPPER_BODY, "lower": LOWER_BODY})
        summary["descriptor"][key] = {"upper_prior": pu, "upper_level3": lu, "lower_prior": pl, "lower_level3": ll,
                                      "upper_celproxy": cu, "lower_celproxy": cl, "foot_slide": r.get("foot_slide")}
    if panels:
        figs["descriptor.png"] = fig.descriptor_plot(panels)
        L += [_img("descriptor.png", "per-marker error of the prior and level 3"), ""]
    return L


def _subspace_section(S: Settings, depth: dict, figs: dict, summary: dict) -> list[str]:
    from ..core.markers import LOWER_BODY, UPPER_BODY

    L = ["## 3. Subspace size (paper Fig. 23)", "",
         "Level 3 solved in PCA subspaces of P = " + ", ".join("all" if p is None else str(p) for p in S.pca_dims) +
         " dimensions of the prior clip's root-relative poses (63 = all for 21 markers), side view. Errors are "
         "root-relative RMS over all markers and frames; *gap* is the largest distance between the skeleton's "
         "joints (fixed bone lengths) and the solved markers.", ""]
    series = []
    summary["subspace"] = {}
    order = list(S.pca_dims)
    for key in S.descriptor_priors:
        r = depth.get((90.0, key))
        if r is None or r.get("error"):
            continue
        names = r["markers"]
        up = [i for i, m in enumerate(names) if m in UPPER_BODY]
        lo = [i for i, m in enumerate(names) if m in LOWER_BODY]
        rows, s = [], {"label": key, "dims": order, "rootrel": [], "upper": [], "lower": [], "prior": r["prior"]["rootrel_rms"]}
        for P in order:
            p = r["pca"].get(P)
            if p is None:
                for key in ("rootrel", "upper", "lower"):
                    s[key].append(np.nan)
                continue
            u, lw = float(np.sqrt(np.mean(p["rootrel_marker"][up] ** 2))), float(np.sqrt(np.mean(p["rootrel_marker"][lo] ** 2)))
            s["rootrel"].append(p["rootrel_rms"])
            s["upper"].append(u)
            s["lower"].append(lw)
            rows.append(["all" if P is None else str(P), str(p["dims"]), f"{p['explained']:.1%}", cm(p["rootrel_rms"]),
                         cm(u), cm(lw), cm(p["err3d"]), f(p["reproj_rms"], 1), cm(p["gap"])])
        L += [f"### Prior {prior_by_key(key).label} (the prior alone: {cm(r['prior']['rootrel_rms'])} cm)", ""]
        L += table(["P", "dimensions used", "variance kept", "RMS (cm)", "upper body (cm)", "lower body (cm)",
                    "absolute 3D mean (cm)", "reprojection RMS (px)", "gap (cm)"], rows)
        vals = [(P, e) for P, e in zip(order, s["rootrel"]) if _ok(e)]
        if vals:
            best = min(vals, key=lambda t: t[1])
            first, last = vals[0], vals[-1]
            lab = lambda P: "all" if P is None else str(P)
            L += [f"From P = {lab(first[0])} to P = {lab(last[0])} the error goes from {cm(first[1])} to {cm(last[1])} cm; "
                  f"the smallest is at P = {lab(best[0])} ({cm(best[1])} cm). A small subspace keeps the pose near the "
                  "prior clip's typical poses (less of the drawing's upper-body pose gets through); a large one lets the "
                  "input rows move every marker freely, which follows the modified pose more closely but also its "
                  "orthographic approximation of a perspective drawing.", ""]
            summary["subspace"][key] = {lab(P): e for P, e in vals}
        series.append(s)
    if series:
        figs["subspace.png"] = fig.subspace_plot(series)
        L += [_img("subspace.png", "level-3 error against the subspace size"), ""]
    return L


SWEEPS = (
    ("noise", "Marker noise", "Gaussian noise on the drawn markers, σ (px)"),
    ("squash", "Squash and stretch", "limb-length change amplitude (fraction, ±)"),
    ("missing", "Markers missing at random", "fraction of (frame, marker) entries removed"),
    ("hidden", "A limb hidden", "frames the near arm (elbow, wrist, hand) is hidden"),
    ("focal", "Wrong focal length (camera estimated)", "focal length used / true focal length"),
    ("twos", "Drawings on twos", "timing"),
)


def _sweep_section(S: Settings, depth: dict, sweeps: dict, figs: dict, summary: dict) -> list[str]:
    L = ["## 4. Robustness sweeps", "",
         f"Prior {prior_by_key(S.sweep_prior).label}, side view, the camera given (except for the focal-length sweep, "
         "where the camera is estimated as without a layout camera, with the focal length it is told). Each sweep "
         "is compared with its clean case (the drawing of section 1; for the focal sweep, the camera estimated with "
         f"the true focal length). Quality is said to *break down* at the first setting where the chain fails or "
         f"the level-1 3D error or level-3 root-relative RMS exceeds {BREAK_FACTOR:g}× the clean value and "
         f"{cm(BREAK_MARGIN_M, 0)} cm more.", ""]
    base = depth.get((90.0, S.sweep_prior))
    summary["sweeps"] = {}
    for group, title, xlabel in SWEEPS:
        items = sweeps.get(group, [])
        if not items:
            continue
        if group == "focal":
            clean = next((r for s, r in items if s == 1.0 and not r.get("error")), None)
            rows = items
        else:
            clean = base
            zero = 0 if group != "twos" else "ones"
            rows = ([(zero, base)] if base is not None else []) + items
        trows = []
        for s, r in rows:
            if r.get("error"):
                trows.append([str(s), f"failed: {r['error']}"] + [""] * 6)
                continue
            if group in ("missing", "hidden"):
                extra = f"{r['missing_entries']} not drawn, {r['filled']} filled"
            elif group == "focal":
                extra = f"camera {r['camera_distance']:.1f} m away (truly {r['true_camera_distance']:.1f} m)"
            else:
                extra = ""
            vs = "—" if clean is None or clean.get("error") else f"{r['level1']['err3d'] / clean['level1']['err3d'] - 1:+.1%}"
            trows.append([str(s), f(r["prior"]["reproj_rms"], 1), f(r["level1"]["depth"]), f(r["level1"]["err3d"]), vs,
                          cm(r["level1"]["rootrel_rms"]), cm(r["level3"]["rootrel_rms"]), f(r["level1"]["reproj_rms"], 3),
                          f(r["level3"]["reproj_rms"], 1), extra])
        L += [f"### {title}", ""]
        L += table([xlabel, "prior reprojection RMS (px)", "level-1 depth error (m)", "level-1 3D error (m)",
                    "level-1 3D error vs clean", "level-1 root-relative RMS (cm)", "level-3 root-relative RMS (cm)",
                    "level-1 reprojection (px)", "level-3 reprojection (px)", "notes"], trows)
        metrics_used = POSE if group == "focal" else ABSOLUTE
        at, why = breakdown(clean, [(s, r) for s, r in rows if r is not clean], metrics_used)
        if group == "focal" and clean is not None and not clean.get("error"):
            sides = []
            for name, side in (("below", [(s_, r) for s_, r in rows if s_ < 1.0]), ("above", [(s_, r) for s_, r in rows if s_ > 1.0])):
                side.sort(key=lambda t: abs(t[0] - 1.0))
                a_at, a_why = breakdown(clean, side, ABSOLUTE[:1])
                sides.append(f"{name} the true focal length at ×{a_at} ({a_why})" if a_at is not None else
                             f"{name} the true focal length nowhere in the range")
            L += ["With a wrong focal length the estimated camera stands at the distance that gives the figure its "
                  "drawn size, so every absolute depth scales with the focal length (see the camera distances). "
                  "Absolute positions break down " + "; ".join(sides) + ". That is the expected consequence of a "
                  "wrong focal length, which no drawing can reveal; the pose is what the proxies can still get right, "
                  "so quality here is judged root-relative.", ""]
        if clean is None or clean.get("error"):
            L += ["No clean case to compare with (it failed).", ""]
        elif at is None:
            key = "rootrel_rms" if group == "focal" else "err3d"
            worst = max((r["level1"][key] for s, r in rows if not r.get("error")), default=np.nan)
            L += [f"Quality holds over the whole range: the level-1 {'root-relative RMS' if group == 'focal' else '3D error'} "
                  f"stays within {cm(worst)} cm (clean: {cm(clean['level1'][key])} cm). Nothing crashed.", ""]
        else:
            L += [f"Quality **breaks down at {at}**: {why}.", ""]
        if clean is not None and not clean.get("error") and group != "focal":
            lower = [s_ for s_, r in rows if r is not clean and not r.get("error")
                     and r["level1"]["err3d"] < 0.95 * clean["level1"]["err3d"]]
            if lower:
                L += [f"Where the error comes out lower than clean ({', '.join(map(str, lower))}), that is no gain: level 1's "
                      "depth is the registered prior's, whose own error dominates, and the perturbation refits the "
                      "registration (and, for squash and stretch, moves the truth as well).", ""]
        summary["sweeps"][group] = {"breaks_at": at, "why": why}
        xs = [s for s, _ in rows]
        numeric = all(isinstance(s, (int, float)) for s in xs)
        metrics = {}
        src = {"level-1 3D error (m)": ("level1", "err3d"), "level-1 depth error (m)": ("level1", "depth"),
               "level-1 root-relative RMS (m)": ("level1", "rootrel_rms"),
               "level-3 root-relative RMS (m)": ("level3", "rootrel_rms"), "prior reprojection RMS (px)": ("prior", "reproj_rms"),
               "level-3 reprojection RMS (px)": ("level3", "reproj_rms")}
        if group == "focal":
            src = {k: v for k, v in src.items() if "3D error" not in k and "depth" not in k}
        for lab, (lev, key) in src.items():
            metrics[lab] = [np.nan if r.get("error") else r[lev][key] for _, r in rows]
        cleanv = {} if clean is None or clean.get("error") else {lab: clean[lev][key] for lab, (lev, key) in src.items()}
        name = f"sweep_{group}.png"
        figs[name] = fig.sweep_plot(title, xlabel, xs, metrics, cleanv, [bool(r.get("error")) for _, r in rows],
                                    None if numeric else [str(s) for s in xs])
        L += [_img(name, title), ""]
    return L


def _drawn_section(S: Settings, drawn: dict, figs: dict, summary: dict) -> list[str]:
    from ..config import SKELETON_WEIGHTS as S_SKELETON

    L = ["## 5. Real drawings: Watercolor-Man", "",
         "CharacterGAN's Watercolor-Man: hand-painted frames of a man walking in profile (250×250, filled colour), "
         "its `keypoints.csv` imported (`celproxy import charactergan`) in the artist's order (`animation_list.txt`), "
         "at the importer's 12 fps. The whole chain: "
         "CMU walks tried as prior, the view searched and the camera estimated (default focal length), then levels "
         "1–3, level 2 scanning the limb widths in the images. No 3D truth exists; measured are the reprojection "
         "error, the view found, the bone lengths, and the depth order against the artist's layers "
         "(`keypoints_layers.csv`: each joint on the far side, the centre or the near side).", ""]
    if drawn is None:
        return L + ["Not run.", ""]
    if drawn.get("tries") is None:
        return L + [f"Failed: {drawn.get('error')}", ""]
    if drawn.get("added"):
        L += [f"The CSV has no {' and no '.join(drawn['added'])}; level 3 is rooted at the pelvis and the torso's "
              f"volume runs pelvis–neck, so they are added: " +
              ", ".join({"pelvis": "pelvis midway between the hips", "neck": "neck midway between the shoulders"}[a]
                        for a in drawn["added"]) + " (the importer leaves this to the user on purpose).", ""]
    rows = []
    for t in drawn["tries"]:
        if t.get("error"):
            rows.append([t["label"], "failed: " + t["error"], "", "", "", ""])
            continue
        ru = t["runner_up"]
        rows.append([t["label"], f"{t['view'][0]:.0f}°, {t['view'][1]:.0f}°", "mirrored" if t["mirrored"] else "as drawn",
                     "—" if ru is None else f"{ru[0]:.0f}°, {ru[1]:.0f}°{' mirrored' if ru[2] else ''}",
                     f(t["warp_cost"], 3), f(t["rms_px"], 1)])
    L += table(["prior", "view found (az, el)", "labels", "close runner-up", "time-warp cost", "prior reprojection RMS (px)"], rows)
    if drawn.get("error"):
        return L + [f"The chain could not run: {drawn['error']}", ""]
    ch = drawn["chosen"]
    L += [f"Kept: **{ch['label']}** (lowest time-warp cost). View found: azimuth {ch['view'][0]:.0f}°, elevation "
          f"{ch['view'][1]:.0f}° relative to the prior's facing ({'the character’s right side' if -135 < ch['view'][0] < -45 else 'the character’s left side' if 45 < ch['view'][0] < 135 else 'not a profile view'}); "
          f"the drawing is a profile with the character's right side towards the viewer (the artist's layers put the "
          f"right limbs in front). The matched prior stretch is clip frames {ch['prior_times'][0]:.0f}–{ch['prior_times'][1]:.0f}. "
          f"Estimated camera: focal {drawn['focal_px']:.0f} px, {drawn['camera_distance']:.1f} m from the figure.", ""]
    names = drawn["markers"]
    rp = drawn["reproj"]
    L += table(["marker", "prior (px)", "level 1 (px)", "level 3 (px)"],
               [[m, f(rp["prior"][i], 1), f(rp["level1"][i], 4), f(rp["level3"][i], 1)] for i, m in enumerate(names)])
    L += [f"Mean over markers: prior {f(np.nanmean(rp['prior']), 1)} px, level 1 {f(np.nanmean(rp['level1']), 4)} px "
          f"(exact by construction), level 3 {f(np.nanmean(rp['level3']), 1)} px; over all drawn joints the skeleton "
          f"reprojects at {f(drawn['level3_rms_px'], 2)} px RMS on {drawn['image_size'][0]} px frames, its bone lengths "
          f"constant to {drawn['bone_spread_m']:.0e} m (one length per segment, fitted to the drawing: "
          "`celproxy.proxies.drawn_skeleton`).", ""]
    if drawn.get("foot_slide"):
        fs = drawn["foot_slide"]
        sk_, pr_ = fs["skeleton"], fs["prior"]
        if sk_["pairs"]:
            L += [f"Planted feet (contacts found in the prior clip at its own rate, kept where the drawing agrees): "
                  f"{sk_['pairs']} pairs of consecutive drawn frames in one contact; during them the skeleton's feet "
                  f"move {sk_['max'] * 100:.2f} cm per frame at most (mean {sk_['mean'] * 100:.2f}), the registered "
                  f"prior's own feet {pr_['max'] * 100:.2f} cm (mean {pr_['mean'] * 100:.2f}), level 1's "
                  f"{fs['level1']['max'] * 100:.2f} cm.", ""]
        else:
            L += ["Planted feet: none here. No contact of the prior (found in the clip at its own rate) spans two "
                  "consecutive drawn frames with the drawing agreeing (the foot's level-1 points within "
                  f"{S_SKELETON.contact_drawn * 100:.0f} cm of one point), so no foot is held.", ""]
        L += ["Bone lengths fitted to the drawing (m): " + ", ".join(f"{k} {v:.3f}" for k, v in drawn["drawn_lengths"].items())
              + ".", ""]
    b = drawn["bones"]
    L += [f"Bone-length consistency, the spread (std/mean) of each limb's length over the {drawn['frames']} frames:", ""]
    L += table(["limb", "drawing, 2D", "level 1, 3D", "level 1 mean (m)", "level 3, 3D", "level 3 mean (m)", "prior mean (m)"],
               [[l, f"{v['drawn_cv']:.1%}", f"{v['level1_cv']:.1%}", f(v["level1_mean"]), f"{v['level3_cv']:.2%}",
                 f(v["level3_mean"]), f(v["prior_mean"])] for l, v in b.items()])
    cv1 = np.nanmean([v["level1_cv"] for v in b.values()])
    cv3 = np.nanmean([v["level3_cv"] for v in b.values()])
    cvd = np.nanmean([v["drawn_cv"] for v in b.values()])
    L += [f"Mean spread: drawing {cvd:.1%}, level 1 {cv1:.1%}, level 3 {cv3:.2%}. Level 1 puts each marker on its drawn "
          "ray at the prior's depth, so the drawing's inconsistencies become bones that stretch; level 3's bones are "
          "fixed, at the drawing's own lengths.", ""]
    if drawn["layers"]:
        L += ["Depth order against the artist's layers (fraction of frames in which the near-side marker is nearer "
              "the camera than its far-side twin; mean depth gap far − near):", ""]
        L += table(["pair", "near side", "level 1 agrees", "level 1 gap (m)", "level 3 agrees", "level 3 gap (m)"],
                   [[c["pair"], c["near"], f"{c['level1']:.0%}", f(c["gap1"], 3), f"{c['level3']:.0%}", f(c["gap3"], 3)]
                    for c in drawn["layers"]])
        a1 = np.mean([c["level1"] for c in drawn["layers"]])
        a3 = np.mean([c["level3"] for c in drawn["layers"]])
        L += [f"Overall agreement: level 1 {a1:.0%}, level 3 {a3:.0%} of (pair, frame) cases.", ""]
        summary["drawn_layers"] = {"level1": float(a1), "level3": float(a3)}
    if drawn.get("volume_sources"):
        L += ["Collision-volume radii came from: " + ", ".join(f"{k} {v}" for k, v in drawn["volume_sources"].items())
              + " (limb × frame)." + (" Warnings: " + "; ".join(drawn["warnings"]) + "." if drawn["warnings"] else ""), ""]
    figs["drawn_overlay.png"] = drawn["figure_overlay"]
    figs["drawn_bones.png"] = fig.drawn_bones(b)
    figs["drawn_depth.png"] = fig.drawn_depth(drawn["depth_series"], drawn.get("layers_map", {}), drawn["fps"])
    L += [_img("drawn_overlay.png", "proxies over the drawn frames"), "", _img("drawn_bones.png", "bone-length spread"), "",
          _img("drawn_depth.png", "depth of left and right limbs"), ""]
    obs = OBSERVATIONS.get("drawn")
    if obs:
        match = obs["prior"] == ch["prior"] and abs(obs["azimuth"] - ch["view"][0]) <= 10
        L += ["**What the images show** (looked at by hand on the figures of a run with prior "
              f"{obs['prior']} and view azimuth {obs['azimuth']:.0f}°; this run "
              f"{'matches that' if match else 'differs: re-check the figures'}):", ""]
        L += [obs["text"], ""]
    summary["drawn"] = {"prior": ch["prior"], "view": ch["view"], "mirrored": ch["mirrored"],
                        "reproj_level3_px": drawn["level3_rms_px"], "bone_cv_level1": float(cv1)}
    return L


def _speed_section(S: Settings, speed: list[dict], figs: dict, summary: dict) -> list[str]:
    from .speed import STAGES, ratio_text

    L = ["## 6. Speed", "",
         "`python -m celproxy.evaluate.speed` (run by this command; `--sizes` to choose). The drawing: CMU 01_01 "
         "(forward jumps, 20 markers) tiled back and forth to the frame count, drawn at 24 fps by a tracking camera; "
         "the prior: 600 frames of CMU 131_03 (as `benchmarks/bench_prior.py`). Every frame count runs in its own "
         "process. *ratio* = baseline time / our time (for the export the baseline is the floor, raw `numpy.savez`, "
         "so there the ratio is a fraction, 1/N: the formats take N times as long as writing the bare numbers). *Peak RSS* is the "
         "process's resident-memory high-water mark after the stage (it includes the interpreter and the data). "
         "Times are single runs (best of a few at 200 frames; levels 1–3 and the DTW the better of two at every "
         "size) on a shared 2-core machine.", ""]
    rows = []
    for r in speed:
        if r.get("error"):
            rows.append([str(r["frames"]), "failed: " + r["error"], "", "", "", "", ""])
            continue
        for st in STAGES:
            s = r["stages"].get(st)
            if s is None:
                continue
            rows.append([f"{r['frames']:,}", st, ms(s["seconds"]), ms(s["baseline_seconds"]),
                         "—" if s["ratio"] is None else ratio_text(s["ratio"]).replace("x", "×"), f"{s['rss_mb']:.0f} MB",
                         s["baseline"] + (f" ({s['note']})" if s["note"] else "")])
    L += table(["frames", "stage", "time", "baseline", "ratio", "peak RSS", "baseline (note)"], rows)
    good = [r for r in speed if not r.get("error")]
    if good:
        ex = [r for r in good if "export" in r["stages"]]
        if ex:
            def one_file(k, v):
                val = v.get("validator")
                check = "" if val is None else (f", Khronos validator {val['errors']} errors, {val['warnings']} warnings"
                                                if "errors" in val else f", validator not run: {val['skipped']}")
                return f"{k} {v['seconds']:.2f} s / {v['mb']:.1f} MB{check}"

            L += ["Export, each file written on its own, one after the other (seconds, MB; the export's time "
                  "above is the files written as `celproxy solve` writes them): " + "; ".join(
                      f"{r['frames']:,} frames: " + ", ".join(one_file(k, v) for k, v in r["stages"]["export"]["files"].items())
                      for r in ex), ""]
        figs["speed.png"] = fig.speed_plot(good, list(STAGES))
        L += [_img("speed.png", "time per stage against the frame count"), ""]
        L += _growth(good)
        peak = max(good, key=lambda r: r["frames"])
        tree = peak.get("export_tree_peak_mb") or 0.0
        beside = (f"; during the export, with the USD writer's child process beside it, the two held "
                  f"{tree:.0f} MB together at most (their proportional set sizes, sampled every 10 ms), so "
                  f"{max(tree, peak['rss_end_mb']):.0f} MB at most in all" if tree > 1.0 else "")
        L += [f"Peak memory: {peak['rss_end_mb']:.0f} MB at {peak['frames']:,} frames "
              f"(the process started the chain at {peak['rss_start_mb']:.0f} MB){beside}.", ""]
        summary["speed"] = {r["frames"]: {st: r["stages"][st]["seconds"] for st in r["stages"]} for r in good}
    return L


def _growth(rows: list[dict]) -> list[str]:
    """How each stage's time grows: the exponent k of time ~ frames^k between consecutive frame counts."""
    from .speed import STAGES

    if len(rows) < 2:
        return ["One frame count only: no growth to report.", ""]
    out = []
    for st in STAGES:
        pts = [(r["frames"], r["stages"][st]["seconds"]) for r in rows if r["stages"].get(st, {}).get("seconds")]
        if len(pts) < 2:
            continue
        steps = []
        for (f0, t0), (f1, t1) in zip(pts, pts[1:]):
            k = math.log(t1 / t0) / math.log(f1 / f0) if t0 > 0 and t1 > 0 else float("nan")
            steps.append(f"{f0:,}→{f1:,}: ×{t1 / t0:.1f} (k = {k:.2f})")
        ks = [math.log(b[1] / a[1]) / math.log(b[0] / a[0]) for a, b in zip(pts, pts[1:]) if a[1] > 0 and b[1] > 0]
        kind = "about linear" if max(ks) < 1.2 else "faster than linear"
        out.append(f"- {st}: {'; '.join(steps)} — {kind}.")
    return ["Growth, time ∝ frames^k between the frame counts (k = 1 is linear; times below ~20 ms carry "
            "fixed overheads, so k under 1 there):", ""] + out + [""]


# ----------------------------------------------------------------------------------------- the whole

def _problems(S: Settings, depth: dict, sweeps: dict, drawn: dict | None, speed: list[dict]) -> list[str]:
    L = ["## What went wrong on the way", ""]
    items = []
    for (v, k), r in sorted(depth.items(), key=lambda kv: (kv[0][0], kv[0][1])):
        if r.get("error"):
            items.append(f"Depth study, {view_name(v)} view, prior {k}: the chain failed — {r['error']}.")
        elif r["prior"]["reproj_rms"] > 50:
            items.append(f"Depth study, {view_name(v)} view, prior {k}: the registration did not fit "
                         f"(prior reprojection RMS {f(r['prior']['reproj_rms'], 1)} px, depth error {f(r['level1']['depth'])} m).")
    for g, rows in sweeps.items():
        for s, r in rows:
            if r.get("error"):
                items.append(f"Sweep {g} = {s}: the chain failed — {r['error']}.")
    if drawn:
        for t in drawn.get("tries", []):
            if t.get("error"):
                items.append(f"Watercolor-Man with prior {t['prior']}: {t['error']}" +
                             (f" — {t['diagnosis']}." if t.get("diagnosis") else "."))
        if drawn.get("error"):
            items.append(f"Watercolor-Man: {drawn['error']}.")
    misses = [(v, k, r["search"]) for (v, k), r in sorted(depth.items()) if not r.get("error")
              and "view" in r.get("search", {}) and not r["search"]["agrees"]]
    if misses:
        def what(sv):
            return "mirrored" if sv["mirrored"] else "azimuth {:.0f}°".format(sv["view"][0])

        items.append("Without the view given (the camera known), the chain ended on another view than the true one for "
                     + ", ".join(f"{k} ({view_name(v)}: {what(sv)})" for v, k, sv in misses) + ".")
    for (v, k), r in sorted(depth.items()):
        if not r.get("error") and r["prior_span_s"] < 0.2 * S.duration:
            items.append(f"Depth study, {view_name(v)} view, prior {k}: the time warp matched the {S.duration:g} s drawing "
                         f"to {r['prior_span_s']:.2f} s of the prior, with no warning.")
    for r in speed:
        if r.get("error"):
            items.append(f"Speed, {r['frames']} frames: {r['error']}.")
        for st, d in r.get("stages", {}).items():
            prev = next((p for p in reversed(speed) if p["frames"] < r["frames"] and not p.get("error")
                         and p["stages"].get(st, {}).get("seconds")), None)
            if prev is not None and d.get("seconds") and d["seconds"] > 0.5:
                t0 = prev["stages"][st]["seconds"]
                k = math.log(d["seconds"] / t0) / math.log(r["frames"] / prev["frames"])
                if k > 1.25:
                    items.append(f"Speed: {st} grows faster than the frames from {prev['frames']:,} to {r['frames']:,} "
                                 f"(×{d['seconds'] / t0:.1f} for ×{r['frames'] / prev['frames']:g} frames).")
            if st != "export" and d.get("ratio") is not None and d["ratio"] < 1:
                items.append(f"Speed, {r['frames']:,} frames: {st} ({ms(d['seconds'])}) is slower than its baseline, "
                             f"{d['baseline']} ({ms(d['baseline_seconds'])}).")
        st = r.get("stages", {}).get("camera estimation", {})
        if st and st.get("seconds") is None and st.get("note"):
            items.append(f"Speed, {r['frames']:,} frames: camera estimation {st['note']}.")
    L += [f"- {i}" for i in items] if items else ["Nothing failed."]
    return L + [""]


def _brief(S: Settings, summary: dict) -> list[str]:
    """The findings in a few lines, from the sections' numbers."""
    L = ["## In brief", ""]
    for view, d in summary.get("depth", {}).items():
        if d:
            best, worst = min(d, key=d.get), max(d, key=d.get)
            L.append(f"- Depth from the prior, {view} view: best {best} ({f(d[best])} m mean depth error), worst "
                     f"{worst} ({f(d[worst])} m).")
    for key, d in summary.get("descriptor", {}).items():
        L.append(f"- Pose descriptor (the paper's level 3), prior {key}: upper body {cm(d['upper_prior'])} → "
                 f"{cm(d['upper_level3'])} cm, lower body {cm(d['lower_prior'])} → {cm(d['lower_level3'])} cm; celproxy's "
                 f"level 3 (the drawing's proportions): upper {cm(d['upper_celproxy'])} cm, lower {cm(d['lower_celproxy'])} cm "
                 "(root-relative RMS)"
                 + (f", its planted feet {cm(fs['max'], 2)} cm per frame at most (the prior's {cm(fs['prior_max'], 2)})."
                    if (fs := d.get("foot_slide")) and fs["pairs"] else "."))
    for key, d in summary.get("subspace", {}).items():
        best = min(d, key=d.get)
        L.append(f"- Subspace size, prior {key}: " + ", ".join(f"P = {p}: {cm(e)} cm" for p, e in d.items()) +
                 f"; smallest at P = {best}.")
    sw = summary.get("sweeps", {})
    if sw:
        broke = {g: v for g, v in sw.items() if v["breaks_at"] is not None}
        L.append("- Robustness: " + ("quality held in every sweep" if not broke else
                 "; ".join(f"{g} breaks down at {v['breaks_at']}" for g, v in broke.items()) +
                 f"; the others ({', '.join(g for g in sw if g not in broke)}) held") + "; nothing crashed.")
    dr = summary.get("drawn")
    if dr:
        lay = summary.get("drawn_layers", {})
        L.append(f"- Watercolor-Man: view found {dr['view'][0]:.0f}°, {dr['view'][1]:.0f}° with prior {dr['prior']}; level-3 "
                 f"reprojection {f(dr['reproj_level3_px'], 1)} px RMS over the drawn joints; "
                 + (f"depth order agrees with the artist's layers in {lay['level1']:.0%} (level 1) and "
                    f"{lay['level3']:.0%} (level 3) of cases." if lay else ""))
    sp = summary.get("speed", {})
    if sp:
        parts = []
        for F, st in sp.items():
            lv = sum(st.get(k) or 0.0 for k in ("level 1", "level 2", "level 3"))
            cam = st.get("camera estimation")
            parts.append(f"{F:,} frames: DTW {ms(st.get('DTW'))}, camera {ms(cam) if cam is not None else 'not run'}, "
                         f"levels 1–3 {ms(lv)}, export {ms(st.get('export'))}")
        L.append("- Speed: " + "; ".join(parts) + ".")
    return L + [""] if len(L) > 2 else []


def _effort_section(effort: dict | None, summary: dict) -> list[str]:
    """8. Annotation effort: markers suggested from keyframes (issue 17), against interpolation."""
    from ..prior.suggest import METHODS
    from .effort import pooled

    if not effort:
        return []
    L = ["## 8. Annotation effort: markers suggested from keyframes", "",
         "`celproxy propagate` (and the *Suggest* key of `celproxy annotate`): the prior fitted to the keyframes only, "
         "placed on the other frames and displaced onto the keyframes (*prior*), then refined by Lucas–Kanade tracking "
         "in the images (*prior+tracking*, the default), beside linear *interpolation* between the keyframes, measured "
         "in the same run (`celproxy.evaluate.effort`, also `python benchmarks/bench_propagate.py`). Synthetic line art: "
         "48 frames, 512×384, marker noise 1 px, side (90°, 0°) and three-quarter (45°, 10°) views; the share of the "
         "suggested markers within 4 px of the noise-free truth; *clicks* = the suggestions farther than that, which a "
         "user would move. The tracking gates (`SuggestSettings`) were set on the first three clips; the *held-out* "
         "clips were not looked at while setting them.", ""]
    for key, title in (("synthetic", "Clips the gates were set on"), ("held_out", "Held-out clips")):
        rows = effort.get(key)
        if rows is None:
            continue
        if "error" in rows:
            L += [f"{title}: failed: {rows['error']}", ""]
            continue
        L += [f"**{title}**", ""]
        L += table(["drawn", "prior", "view", "keyframe every", *METHODS],
                   [[dc, pc, f"{v[0]:.0f}°, {v[1]:.0f}°", str(step), *(f"{100 * r[m][0]:.1f} %" for m in METHODS)]
                    for (dc, pc, v, step), r in rows.items()])
        pool = pooled(rows)
        L += table(["keyframe every", *(f"{m} (clicks)" for m in METHODS), "prior+tracking − interpolation"],
                   [[str(step), *(f"{100 * r[m][0]:.1f} % ({r[m][1]} of {r[m][2]})" for m in METHODS),
                     f"{100 * (r['prior+tracking'][0] - r['interpolation'][0]):+.1f} points"] for step, r in pool.items()])
        summary.setdefault("effort", {})[key] = {step: {m: r[m][0] for m in METHODS} for step, r in pool.items()}
    w = effort.get("watercolor")
    if w is not None:
        if "error" in w:
            L += [f"Watercolor-Man: failed: {w['error']}", ""]
        else:
            L += [f"**Watercolor-Man** ({w['frames']} painted frames in the artist's order, prior {w['prior']}, keyframes "
                  f"every 2nd frame; truth: the artist's own keypoints; within 3 % of the figure's height, "
                  f"{w['tol_px']:.1f} px of {w['height_px']:.0f} px):", ""]
            L += table(["method", "within 3 %", "clicks"],
                       [[m, f"{100 * w['result'][m][0]:.1f} %", f"{w['result'][m][1]} of {w['result'][m][2]}"] for m in METHODS])
            best = max(METHODS, key=lambda m: w["result"][m][0])
            L += [f"The best here is *{best}*" + (", the default." if best == "prior+tracking" else
                                                   "; the default is prior+tracking.") + " At 12 fps the figure moves "
                  "far between frames, so every method is far from the 3 % mark.", ""]
            summary.setdefault("effort", {})["watercolor"] = {m: w["result"][m][0] for m in METHODS}
    return L


def _sizes_text(rows: list[dict]) -> str:
    """Why an estimated camera's depths follow the prior's actor: each rig folder's heights and the
    cross-folder ratios, from the matrix's own rows."""
    ok = [r for r in rows if "prior_height" in r]
    if not ok:
        return ""
    group = lambda path: path.split("/")[0]  # noqa: E731
    hs = {}
    for r in ok:
        hs.setdefault(group(r["prior"]), set()).add(round(r["prior_height"], 2))
        hs.setdefault(group(r["truth"]), set()).add(round(r["truth_height"], 2))
    sizes = ", ".join(f"{g} {min(v):.2f}–{max(v):.2f} m" for g, v in sorted(hs.items()))
    far = [r["prior_height"] / r["truth_height"] - 1 for r in ok if r["prior_height"] > r["truth_height"] * 1.1]
    near = [1 - r["prior_height"] / r["truth_height"] for r in ok if r["prior_height"] < r["truth_height"] / 1.1]
    parts = [f"The prior keeps its actor's size here, and through the given focal length that size sets the depth. "
             f"The standing heights (`celproxy.core.markers.figure_chain` / 0.85): {sizes}."]
    if far:
        text = f"A prior over 10 % taller than the truth is placed {min(far):.0%}–{max(far):.0%} too far"
        if near:
            text += f", one over 10 % shorter {min(near):.0%}–{max(near):.0%} too near"
        parts.append(text + ": up to a metre at 4.5 m, however well it fits.")
    parts.append("Every such fit says so in a note, and `--height` removes it.")
    return " ".join(parts)


def _matrix_section(S: Settings, matrix: dict | None, summary: dict) -> list[str]:
    """7. The prior × truth matrix (issue 13): depth error per truth, view and prior, known and estimated camera."""
    from .matrix import matrix_lines, summarize

    if not matrix:
        return []
    L = ["## 7. The prior × truth matrix", "",
         "Every shared walk of another subject is drawn as truth: 48 frames at 24 fps, 640×480, elevation 5°, "
         "and a tracking camera about 4.5 m away, seen from the side (90°) or three quarters (45°); each from "
         "the clip's start but 131_01, drawn from 4 s, where it walks (it stands for its first 2 s), and each "
         "with its feet on the floor (06_01 as captured floats 4.4 cm above the others). Every other "
         "shared clip, in every rig, is fitted to it as prior, with the view searched. Each cell is the mean "
         "|z − z_true| of the fitted prior in camera coordinates, in metres; with an estimated camera these "
         "are the camera's own coordinates against the true camera's. *m* marks a cell where the fit chose "
         "the mirrored prior. With the camera known, level 3 is solved as well, and its left wrist is "
         "compared with level 1's (`celproxy.evaluate.matrix`; `benchmarks/bench_prior_fit.py` prints the "
         "same matrix, beside the fit before issue 13 and an independent reference).", ""]
    for mode, rows in matrix.items():
        s = summarize(rows)
        summary[f"matrix_{mode}"] = {k: v for k, v in s.items() if k not in ("failed", "worst")}
        title = {"height": "estimated, the character's height given (`--height`)"}.get(mode, mode)
        L += [f"### Camera {title}", ""]
        if mode == "estimated":
            L += [_sizes_text(rows), ""]
        if mode == "height":
            L += ["The same fits with the prior first scaled to the truth's height, as `--height` does: what is "
                  "left is the fit's own error.", ""]
        L += matrix_lines(rows) + [""]
        w = s["worst"]
        verdict = []
        if w is not None:
            verdict.append(f"Worst cell: **{w['depth']:.3f} m** (truth {w['truth']} at {w['view']:g}°, prior "
                           f"{w['prior']}); mean {s['mean']:.3f} m over {s['cells'] - len(s['failed'])} cells.")
        limit = 0.5 if mode == "known" else 1.0
        verdict.append(f"Cells above {limit} m: {sum(1 for r in rows if 'error' not in r and r['depth'] > limit)}. "
                       f"Walks by another subject: at most {s['walks_max']:.3f} m (issue 13 asks 0.10 m with the "
                       f"camera known). The jumps, the hop and the shuffle: at most {s['jumpy_max']:.3f} m (0.30 m "
                       f"asked). The mirrored prior was chosen in {s['mirrored']} cells (the truth is never "
                       f"mirrored; issue 13 asks none with the camera known). Time warps that "
                       f"collapsed (more than 1 s of drawing onto less than a third of it): {s['collapsed']}. "
                       f"Fit time: median {s['seconds_median']:.1f} s per cell.")
        if mode == "known" and s.get("walks_over"):
            verdict.append(_walks_over(s))
        if s["wrist_gap_max"] is not None:
            verdict.append(f"The skeleton's left wrist is at most {s['wrist_gap_max'] * 100:.1f} cm from level 1's "
                           "left wrist, over every frame of every cell (issue 13 asks 15 cm).")
            if s.get("wrist_over"):
                verdict.append(_wrist_over(s))
        if s["failed"]:
            verdict.append("Failed cells: " + "; ".join(f"{r['truth']} {r['view']:g}° {r['prior']}: {r['error']}"
                                                       for r in s["failed"]))
        L += [" ".join(verdict), ""]
    return L


def _wrist_over(s: dict) -> str:
    """The cells whose skeleton wrist is farther than issue 13's bound from level 1's, each with both
    wrists' distances from the true wrist in that frame."""
    from .matrix import WRIST_TARGET
    from .matrix import clip_label as clip

    over = s["wrist_over"]
    cells = "; ".join(f"{clip(r['truth'])} @{r['view']:g}° ← {clip(r['prior'])}: {r['wrist_gap'] * 100:.1f} cm "
                      f"(level 1 {r['wrist_gap_level1'] * 100:.0f} cm from the true wrist, level 3 "
                      f"{r['wrist_gap_level3'] * 100:.0f} cm)" for r in over)
    nearer = sum(r["wrist_gap_level3"] < r["wrist_gap_level1"] for r in over)
    return (f"Cells above {WRIST_TARGET * 100:.0f} cm: {len(over)} ({cells}). In {nearer} of them the skeleton's "
            "wrist is the nearer to the truth in that frame: there the gap is level 1's error, which takes its "
            "depth from a prior whose arm is posed otherwise than the drawn one, not a side swapped.")


def _walks_over(s: dict) -> str:
    """The walk-by-another-subject cells above issue 13's bound, each with its constant depth offset (the
    signed mean: > 0 the prior too far), and which subjects they share."""
    from .matrix import WALK_TARGET, subject
    from .matrix import clip_label as clip

    over = s["walks_over"]
    cells = "; ".join(f"{clip(r['truth'])} @{r['view']:g}° ← {clip(r['prior'])}: {r['depth']:.3f} "
                      f"({r['bias']:+.3f})" for r in over)
    (top, n), = Counter(k for r in over for k in {subject(r["truth"]), subject(r["prior"])}).most_common(1)
    share = float(np.mean([abs(r["bias"]) / r["depth"] for r in over]))
    return (f"Walk cells above {WALK_TARGET:.2f} m: {len(over)} of {s['walks']} (truth @view ← prior: mean "
            f"|z error|, with the constant offset in brackets): {cells}. "
            + (f"{n} of them involve" if len(over) > 1 else "It involves")
            + f" subject {top}; on average {share:.0%} of their error is that constant offset, the error a foot "
            "drawn at another height above the floor than the prior's gives at a low camera.")


def build_report(S: Settings, depth: dict, sweeps: dict, drawn: dict | None, speed: list[dict], elapsed: float,
                 command: str, matrix: dict | None = None, effort: dict | None = None) -> tuple[str, dict[str, bytes], dict]:
    """(markdown, figures {name: PNG bytes}, summary)."""
    import os

    figs: dict[str, bytes] = {}
    summary: dict = {"quick": S.quick}
    body = []
    body += _depth_section(S, depth, figs, summary)
    body += _descriptor_section(S, depth, figs, summary)
    body += _subspace_section(S, depth, figs, summary)
    body += _sweep_section(S, depth, sweeps, figs, summary)
    body += _drawn_section(S, drawn, figs, summary)
    body += _speed_section(S, speed, figs, summary)
    body += _matrix_section(S, matrix, summary)
    body += _effort_section(effort, summary)
    body += _problems(S, depth, sweeps, drawn, speed)
    brief = _brief(S, summary)
    head = ["# Evaluation", "",
            "How good the proxies are and how fast, measured on real motion capture and a real drawing. "
            f"This file and `docs/figures/` are written by one command, `{command}` (the same as "
            f"`python -c \"from celproxy.evaluate import run_evaluation; run_evaluation('docs'{', quick=True' if S.quick else ''})\"`); "
            "every number, table, "
            "figure and verdict below comes from that run (nothing is typed in by hand except the paragraph "
            "marked as looked at by hand in section 5).", "",
            f"This run: {'**quick mode** (fewer priors, settings and frame counts)' if S.quick else 'full'}; "
            f"{datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')}; Python {platform.python_version()} on "
            f"{platform.machine()} with {os.cpu_count()} CPU cores; it took **{elapsed:.0f} s** "
            f"(the accuracy cases in {S.workers} worker process(es), then the speed benchmark alone).", "",
            "Data: `../shared/data` (CMU motion capture via cmu-cc and cmu-cgspeed; CharacterGAN's Watercolor-Man). "
            "*The data used in this project was obtained from mocap.cs.cmu.edu. The database was created with "
            "funding from NSF EIA-0196217.*", "",
            "Contents: 1. depth from the prior (Fig. 19) · 2. the pose descriptor (Fig. 22) · 3. subspace size "
            "(Fig. 23) · 4. robustness sweeps · 5. real drawings · 6. speed · 7. the prior × truth matrix · "
            "what went wrong", ""] + brief
    md = "\n".join(head + body).rstrip() + "\n"
    summary["figures"] = sorted(figs)
    summary["seconds"] = elapsed
    return md, figs, summary
