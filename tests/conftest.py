"""Shared test fixtures: seeded generators, the path to ../shared (skipped where absent), the CLI
run in-process."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DIR = Path(os.environ.get("LETAC_SHARED_DIR", REPO_ROOT.parent / "shared"))
REAL_DEV_DIR = SHARED_DIR / "data" / "letac-real-dev"


def _run_cli(args: list[str]) -> int:
    """Run ``letac <args>`` in this process; returns the exit status (Typer exits via SystemExit)."""
    from letac.cli.main import main

    try:
        main(args)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


@pytest.fixture(scope="session")
def run_cli() -> Callable[[list[str]], int]:
    """``run_cli(["dataset", "info", ...])``: the CLI in-process, returning its exit status."""
    return _run_cli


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


@pytest.fixture
def letac_cli() -> Callable[[list[str]], int]:
    """Runs ``letac ARGS`` in this process and returns the exit status (Typer ends a successful
    command with SystemExit(0); a LetacError gives 2), so capsys sees its output."""
    from letac.cli.main import main

    def run(args: list[str]) -> int:
        try:
            main(args)
        except SystemExit as exc:
            return int(exc.code or 0)
        return 0

    return run
