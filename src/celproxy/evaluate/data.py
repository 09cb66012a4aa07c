"""Where the evaluation's data lives, what it uses of it, and the settings of the full and quick runs."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import celproxy

from ..errors import InputError

__all__ = ["Prior", "GROUND_TRUTH", "PRIORS", "DRAWN_FOLDER", "DRAWN_PRIORS", "SPEED_DRAWING", "SPEED_PRIOR",
           "Settings", "FULL", "QUICK", "default_data_dir", "resolve_data_dir", "load_clip"]


@dataclass(frozen=True)
class Prior:
    """A motion-capture clip used as motion prior: ``path`` relative to ``<data>/mocap``."""

    key: str
    path: str
    label: str
    kind: str  # walk, curved, shuffle, hop, jump


#: The captured walk that is drawn (projected) and serves as ground truth.
GROUND_TRUTH = Prior("07_03", "cmu-cc/cmu_07_03_walk.bvh", "07_03 walk (ground truth)", "walk")

#: The motion priors of the depth study (paper Fig. 19), in the order of the report.
PRIORS: tuple[Prior, ...] = (
    Prior("06_01", "cmu-cc/cmu_06_01_walk.bvh", "06_01 walk, another subject", "walk"),
    Prior("07_12", "cmu-cc/cmu_07_12_brisk_walk.bvh", "07_12 brisk walk, same subject", "walk"),
    Prior("16_11", "cmu-cgspeed/cmu_16_11_walk_veer_left.bvh", "16_11 curved walk (veers left; cgspeed rig)", "curved"),
    Prior("06_09", "cmu-cc/cmu_06_09_sideways_dribble.bvh", "06_09 side shuffle (sideways dribble)", "shuffle"),
    Prior("131_03", "cmu-cgspeed/cmu_131_03_mj_start_hop_stop.bvh", "131_03 start-hop-stop (cgspeed rig)", "hop"),
    Prior("02_04", "cmu-cc/cmu_02_04_jump_balance.bvh", "02_04 jump in place", "jump"),
)

#: The real drawn walk and the CMU walks tried as its prior (the one with the lowest time-warp cost is kept).
DRAWN_FOLDER = "drawn/charactergan/Watercolor-Man"
DRAWN_PRIORS: tuple[Prior, ...] = (
    Prior("06_01", "cmu-cc/cmu_06_01_walk.bvh", "06_01 walk", "walk"),
    Prior("07_12", "cmu-cc/cmu_07_12_brisk_walk.bvh", "07_12 brisk walk", "walk"),
    Prior("07_03", "cmu-cc/cmu_07_03_walk.bvh", "07_03 walk", "walk"),
    Prior("12_01", "cmu-cgspeed/cmu_12_01_walk.bvh", "12_01 walk (cgspeed rig)", "walk"),
)

#: The speed benchmark's drawing and prior: the pair of benchmarks/bench_prior.py (20 markers, a
#: 600-frame prior), tiled to the frame counts asked for.
SPEED_DRAWING = "cmu-cgspeed/cmu_01_01_forward_jumps.bvh"
SPEED_PRIOR = "cmu-cgspeed/cmu_131_03_mj_start_hop_stop.bvh"


@dataclass(frozen=True)
class Settings:
    """What one run measures. Views are azimuths relative to the character (90 = its left side)."""

    quick: bool
    duration: float  # seconds drawn
    fps: float
    elevation: float
    views: tuple[float, ...]
    priors: tuple[str, ...]
    sweep_prior: str
    noise_px: tuple[float, ...]
    squash: tuple[float, ...]
    missing: tuple[float, ...]
    hidden_frames: int
    focal_factors: tuple[float, ...]
    twos: bool
    pca_dims: tuple[int | None, ...]
    descriptor_priors: tuple[str, ...]
    drawn_priors: tuple[str, ...]
    speed_sizes: tuple[int, ...]
    #: a per-frame baseline is measured on at most this many frames and scaled linearly beyond
    baseline_frames: int
    workers: int = 2
    #: run each depth case a second time without the view given (the view searched), as `solve` does then
    rerun_search: bool = True
    #: the prior × truth matrix (evaluate.matrix): truths (None: all of matrix.TRUTHS), priors (None:
    #: every shared clip), views, camera modes
    matrix_truths: tuple[str, ...] | None = None
    matrix_priors: tuple[str, ...] | None = None
    matrix_views: tuple[float, ...] = (90.0, 45.0)
    matrix_modes: tuple[str, ...] = ("known", "estimated", "height")


FULL = Settings(
    quick=False, duration=2.0, fps=24.0, elevation=5.0, views=(90.0, 45.0),
    priors=tuple(p.key for p in PRIORS), sweep_prior="07_12",
    noise_px=(0.0, 1.0, 2.0, 3.0, 5.0), squash=(0.0, 0.05, 0.1, 0.2), missing=(0.0, 0.1, 0.2, 0.3),
    hidden_frames=10, focal_factors=(0.5, 0.75, 1.0, 1.5, 2.0), twos=True,
    pca_dims=(5, 10, 20, 40, None), descriptor_priors=("06_01", "07_12"),
    drawn_priors=tuple(p.key for p in DRAWN_PRIORS), speed_sizes=(200, 2000, 20000), baseline_frames=200,
)

QUICK = Settings(
    quick=True, duration=1.0, fps=24.0, elevation=5.0, views=(90.0,),
    priors=("07_12", "06_01"), sweep_prior="07_12",
    noise_px=(0.0, 5.0), squash=(0.0, 0.2), missing=(0.0, 0.3),
    hidden_frames=10, focal_factors=(1.0, 2.0), twos=True,
    pca_dims=(5, 20, None), descriptor_priors=("07_12",),
    drawn_priors=("07_12", "07_03"), speed_sizes=(200,), baseline_frames=20, rerun_search=False,
    matrix_truths=("cmu-cc/cmu_07_03_walk.bvh",), matrix_priors=("cmu-cc/cmu_06_01_walk.bvh",
                                                                 "cmu-cgspeed/cmu_131_03_mj_start_hop_stop.bvh"),
    matrix_views=(90.0,), matrix_modes=("known",),
)


def default_data_dir() -> Path:
    """``<checkout>/../shared/data``: beside the repository that holds this package."""
    return Path(celproxy.__file__).resolve().parents[2].parent / "shared" / "data"


def required_files(settings: Settings) -> list[str]:
    keys = set(settings.priors) | {settings.sweep_prior} | set(settings.descriptor_priors)
    files = [f"mocap/{GROUND_TRUTH.path}"] + [f"mocap/{p.path}" for p in PRIORS if p.key in keys]
    files += [f"mocap/{p.path}" for p in DRAWN_PRIORS if p.key in settings.drawn_priors]
    files += [f"{DRAWN_FOLDER}/keypoints.csv", f"mocap/{SPEED_DRAWING}", f"mocap/{SPEED_PRIOR}"]
    return sorted(set(files))


def resolve_data_dir(data_dir: Path | str | None, settings: Settings) -> Path:
    """The data folder, checked to hold every file the run reads (an :class:`InputError` if not)."""
    root = Path(data_dir) if data_dir is not None else default_data_dir()
    if not root.is_dir():
        raise InputError("the shared data folder does not exist; pass data_dir (it holds mocap/ and drawn/)",
                         source=str(root))
    missing = [f for f in required_files(settings) if not (root / f).is_file()]
    if missing:
        raise InputError(f"the shared data lacks {len(missing)} file(s) the evaluation reads: {', '.join(missing)}",
                         source=str(root))
    return root


@lru_cache(maxsize=16)
def load_clip(path: str):
    """A motion clip, read once per process."""
    from ..io.mocap import read_clip

    return read_clip(path)


def prior_by_key(key: str) -> Prior:
    for p in PRIORS + DRAWN_PRIORS + (GROUND_TRUTH,):
        if p.key == key:
            return p
    raise KeyError(key)
