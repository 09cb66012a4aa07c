from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
MOCAP = DATA / "mocap"


def all_bvh() -> list[Path]:
    return sorted(MOCAP.rglob("*.bvh")) if MOCAP.exists() else []


@pytest.fixture(scope="session")
def data_dir() -> Path:
    if not DATA.exists():
        pytest.skip(f"shared data not found at {DATA}")
    return DATA


@pytest.fixture(scope="session")
def sample_dir() -> Path:
    from celproxy.demo import sample_dir

    return sample_dir()
