"""Shared test fixtures: seeded generators and the path to ../shared (skipped where absent)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DIR = Path(os.environ.get("LETAC_SHARED_DIR", REPO_ROOT.parent / "shared"))
REAL_DEV_DIR = SHARED_DIR / "data" / "letac-real-dev"


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded numpy generator (same numbers every run)."""
    return np.random.default_rng(12345)


@pytest.fixture
def real_dev_dir() -> Path:
    """The authors' real GelSight frames; skips the test where ../shared is absent."""
    if not REAL_DEV_DIR.is_dir():
        pytest.skip(f"real data not found at {REAL_DEV_DIR} (../shared is absent on this checkout)")
    return REAL_DEV_DIR
