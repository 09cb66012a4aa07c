"""The evaluation's figures: matplotlib (Agg), each returned as PNG bytes (small: dpi 90)."""

from __future__ import annotations

import io
import math

import numpy as np

from ..preview import capsule_outline

__all__ = ["png", "depth_per_frame", "depth_summary", "descriptor_plot", "subspace_plot", "sweep_plot",
           "drawn_overlay", "drawn_bones", "drawn_depth", "speed_plot"]

DPI = 90
COLOURS = {"prior": "#888888", "level1": "#d62728", "level3": "#1f77b4"}
LABELS = {"prior": "registered prior", "level1": "level 1 (points)", "level3": "level 3 (skeleton)"}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def png(fig, palette: bool = False) -> bytes:
    """The figure as PNG bytes; ``palette``: 256 colours (for figures with photographs: a third the size)."""
    plt = _plt()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    if not palette:
        return buf.getvalue()
    from PIL import Image

    buf.seek(0)
    with Image.open(buf) as im:
        out = io.BytesIO()
        im.convert("RGB").quantize(256).save(out, format="PNG", optimize=True)
    return out.getvalue()


def depth_per_frame(rows: list[dict], title: str) -> bytes:
    """rows: {"label", "fps", "prior": (F,), "level1": (F,), "level3": (F,)} depth error per frame, metres."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    cmap = plt.get_cmap("tab10")
    for k, r in enumerate(rows):
        t = np.arange(len(r["level1"])) / r["fps"]
        ax.plot(t, r["level1"], color=cmap(k % 10), lw=1.6, label=r["label"])
        ax.plot(t, r["level3"], color=cmap(k % 10), lw=0.9, ls=":")
    ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("mean |z error| per frame (m)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.text(1.01, 0.02, "solid: level 1 (= registered prior)\ndotted: level 3", transform=ax.transAxes, fontsize=7,
            va="bottom")
    return png(fig)


def depth_summary(rows: list[dict], title: str) -> bytes:
    """rows: {"label", "prior": {...}, "level1": {...}, "level3": {...}} with depth, err3d, reproj_rms."""
    plt = _plt()
    metrics = (("depth", "mean |z error| (m)"), ("err3d", "mean 3D marker error (m)"), ("reproj_rms", "reprojection RMS (px)"))
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    n = len(rows)
    x = np.arange(n)
    w = 0.27
    for ax, (key, lab) in zip(axes, metrics):
        for j, lev in enumerate(("prior", "level1", "level3")):
            vals = [r[lev][key] if r.get(lev) else np.nan for r in rows]
            ax.bar(x + (j - 1) * w, vals, w, color=COLOURS[lev], label=LABELS[lev])
        ax.set_xticks(x)
        ax.set_xticklabels([r["short"] for r in rows], rotation=35, ha="right", fontsize=8)
        ax.set_ylabel(lab, fontsize=8)
        if key != "reproj_rms":
            ax.set_yscale("log")
        ax.grid(alpha=0.3, axis="y", which="both")
    axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # not "best": its search is slow, and warns
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return png(fig)


def descriptor_plot(panels: list[dict]) -> bytes:
    """panels: {"title", "markers", "prior": (M,), "level3": (M,), "upper": set, "lower": set} RMS metres."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 5.2), squeeze=False)
    for ax, p in zip(axes[0], panels):
        names = list(p["markers"])
        y = np.arange(len(names))
        ax.barh(y + 0.2, np.asarray(p["prior"]) * 100, 0.4, color=COLOURS["prior"], label=LABELS["prior"])
        ax.barh(y - 0.2, np.asarray(p["level3"]) * 100, 0.4, color=COLOURS["level3"], label=LABELS["level3"])
        for k, m in enumerate(names):
            if m in p["upper"]:
                ax.axhspan(k - 0.5, k + 0.5, color="#ffe9b3", zorder=0)
        ax.set_yticks(y)
        ax.set_yticklabels([f"{m} ({'U' if m in p['upper'] else 'L' if m in p['lower'] else 'root'})" for m in names],
                           fontsize=7)
        ax.invert_yaxis()
        ax.set_xlabel("root-relative RMS 3D error (cm)")
        ax.set_title(p["title"], fontsize=9)
        ax.grid(alpha=0.3, axis="x")
        ax.legend(fontsize=7, loc="lower right")
    fig.text(0.01, 0.005, "shaded rows (U): upper body, retargeted to the drawing by the pose descriptor; L: lower body",
             fontsize=7)
    fig.tight_layout()
    return png(fig)


def subspace_plot(series: list[dict]) -> bytes:
    """series: {"label", "dims": [P...] (None = all), "rootrel": [...], "upper": [...], "lower": [...]} metres."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.2, 3.5))
    for k, s in enumerate(series):
        xs = np.arange(len(s["dims"]))
        ax.plot(xs, np.asarray(s["rootrel"]) * 100, "o-", label=f"{s['label']}: all markers", color=f"C{k}")
        ax.plot(xs, np.asarray(s["upper"]) * 100, "s--", label=f"{s['label']}: upper body", color=f"C{k}", alpha=0.6)
        ax.plot(xs, np.asarray(s["lower"]) * 100, "^:", label=f"{s['label']}: lower body", color=f"C{k}", alpha=0.6)
        if s.get("prior") is not None:
            ax.axhline(s["prior"] * 100, color=f"C{k}", lw=0.8, alpha=0.5)
    ax.set_xticks(np.arange(len(series[0]["dims"])))
    ax.set_xticklabels(["all" if d is None else str(d) for d in series[0]["dims"]])
    ax.set_xlabel("PCA subspace size P")
    ax.set_ylabel("root-relative RMS error (cm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("level 3 against the subspace size (thin line: the prior)", fontsize=9)
    return png(fig)


def sweep_plot(title: str, xlabel: str, xs: list, metrics: dict[str, list], clean: dict[str, float],
               failed: list, xticklabels: list[str] | None = None) -> bytes:
    """metrics: label → values (metres or px, NaN where failed); clean: label → clean value."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 3.2))
    xpos = np.arange(len(xs)) if xticklabels else np.asarray(xs, float)
    for ax, unit in zip(axes, ("m", "px")):
        for k, (lab, vals) in enumerate(kv for kv in metrics.items() if kv[0].endswith(f"({unit})")):
            ax.plot(xpos, vals, "o-", label=lab, color=f"C{k}")
            if lab in clean and np.isfinite(clean[lab]):
                ax.axhline(clean[lab], color=f"C{k}", ls=":", lw=0.9)
        for x in (xpos[i] for i, f in enumerate(failed) if f):
            ax.axvline(x, color="red", alpha=0.4, lw=6)
        ax.set_xlabel(xlabel)
        if xticklabels:
            ax.set_xticks(xpos)
            ax.set_xticklabels(xticklabels, fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[0].set_ylabel("metres")
    axes[1].set_ylabel("pixels")
    fig.suptitle(title + "  (dotted: the clean case; red band: the chain failed)", fontsize=9)
    fig.tight_layout()
    return png(fig)


def drawn_overlay(images, drawn, names, camera, proxy, skeleton_markers, layers: dict) -> bytes:
    """Every frame with the proxies drawn over it: collision volumes (outlines), the level-3 skeleton
    (near side orange, far side blue), level-1 points (red +) and the drawn markers (black dots)."""
    from ..core.markers import LIMBS

    plt = _plt()
    F = len(images)
    cols = min(F, 5)
    rows = int(math.ceil(F / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 3.3 * rows), squeeze=False)
    pts1 = camera.project(proxy.points)
    pts3 = camera.project(skeleton_markers)
    z1 = camera.depth(proxy.points)
    f = camera.K[:, 0, 0]
    idx = {m: k for k, m in enumerate(names)}

    def side_colour(m):
        lay = layers.get(m)
        return "#ff7f0e" if lay == 2 else "#1f77b4" if lay == 0 else "#2ca02c"

    for i in range(rows * cols):
        ax = axes[i // cols][i % cols]
        ax.axis("off")
        if i >= F:
            continue
        im = images[i]
        if im is not None:
            ax.imshow(im, cmap="gray" if np.asarray(im).ndim == 2 else None)
        for v in proxy.volumes:
            if v.start not in idx or v.end not in idx:
                continue
            a, b = idx[v.start], idx[v.end]
            ra, rb = f[i] * v.radius[i, 0] / z1[i, a], f[i] * v.radius[i, 1] / z1[i, b]
            if np.isfinite(ra) and np.isfinite(rb):
                o = capsule_outline(pts1[i, a], pts1[i, b], ra, rb)
                ax.plot(o[:, 0], o[:, 1], color="#9467bd", lw=0.6, alpha=0.8)
        for limb in LIMBS:
            if limb.start in idx and limb.end in idx:
                a, b = idx[limb.start], idx[limb.end]
                ax.plot(pts3[i, [a, b], 0], pts3[i, [a, b], 1], color=side_colour(limb.end), lw=1.4)
        ax.plot(drawn[i, :, 0], drawn[i, :, 1], "o", ms=3, color="black")
        ax.plot(pts1[i, :, 0], pts1[i, :, 1], "+", ms=5, color="red", mew=0.9)
        if im is not None:
            h, w = np.asarray(im).shape[:2]
            pts = np.concatenate([drawn[i], pts3[i]])
            pts = pts[np.isfinite(pts).all(axis=1)]
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            c, half = (lo + hi) / 2, max(hi - lo) / 2 * 1.25 + 10
            ax.set_xlim(max(c[0] - half, 0), min(c[0] + half, w))
            ax.set_ylim(min(c[1] + half, h), max(c[1] - half, 0))
        ax.set_title(f"frame {i}", fontsize=8)
    fig.suptitle("Watercolor-Man: volumes (purple), skeleton (orange near side, blue far side, green centre), "
                 "level-1 points (red +), drawn markers (black)", fontsize=8)
    fig.tight_layout()
    return png(fig, palette=True)


def drawn_bones(bones: dict) -> bytes:
    """bones: limb → {drawn_cv, level1_cv, level3_cv}: the spread of each limb's length over the frames."""
    plt = _plt()
    limbs = list(bones)
    x = np.arange(len(limbs))
    fig, ax = plt.subplots(figsize=(8, 3.2))
    w = 0.27
    for j, (key, lab, c) in enumerate((("drawn_cv", "drawing (2D, px)", "#555555"),
                                        ("level1_cv", "level 1 points (3D)", COLOURS["level1"]),
                                        ("level3_cv", "level 3 skeleton (3D)", COLOURS["level3"]))):
        ax.bar(x + (j - 1) * w, [bones[l][key] * 100 for l in limbs], w, label=lab, color=c)
    ax.set_xticks(x)
    ax.set_xticklabels(limbs, rotation=35, ha="right", fontsize=8)
    ax.set_ylabel("length spread over frames\n(std / mean, %)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("bone-length consistency on the real drawing", fontsize=9)
    fig.tight_layout()
    return png(fig)


def drawn_depth(depth_series: dict, layers: dict, fps: float) -> bytes:
    """Camera depth over the frames of left/right markers (level 1 solid, level 3 dotted)."""
    plt = _plt()
    parts = [p for p in ("wrist", "knee", "ankle") if f"l_{p}" in depth_series and f"r_{p}" in depth_series]
    fig, axes = plt.subplots(1, max(len(parts), 1), figsize=(3.4 * max(len(parts), 1), 3.0), squeeze=False)
    for ax, p in zip(axes[0], parts):
        for side, c in (("l", "#1f77b4"), ("r", "#ff7f0e")):
            m = f"{side}_{p}"
            z1, z3 = depth_series[m]
            t = np.arange(len(z1))
            lay = {0: "far", 1: "centre", 2: "near"}.get(layers.get(m), "?")
            ax.plot(t, z1, "-", color=c, label=f"{m} (artist: {lay})")
            ax.plot(t, z3, ":", color=c)
        ax.set_xlabel("frame")
        ax.set_ylabel("camera depth (m)")
        ax.set_title(p, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle("depth of the left and right limbs (solid: level 1, dotted: level 3)", fontsize=9)
    fig.tight_layout()
    return png(fig)


def speed_plot(rows: list[dict], stages: list[str]) -> bytes:
    """rows: {"frames", "stages": {stage: {"seconds"}}}: time per stage against the frame count."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    for k, st in enumerate(stages):
        xs, ys = [], []
        for r in rows:
            s = r["stages"].get(st, {})
            if s.get("seconds") is not None:
                xs.append(r["frames"])
                ys.append(s["seconds"])
        if xs:
            ax.plot(xs, ys, "o-", label=st, color=f"C{k}")
    Fs = [r["frames"] for r in rows]
    if len(Fs) > 1:
        ref = np.array([min(Fs), max(Fs)], float)
        ax.plot(ref, 1e-3 * ref / ref[0], "k--", lw=0.7, label="linear (slope 1)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("drawn frames")
    ax.set_ylabel("seconds")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return png(fig)
