"""Shared test fixtures: seeded generators, the path to ../shared (skipped where absent), the CLI
run in-process, and Ctrl-C on a real ``letac`` subprocess."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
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


def _default_sigint() -> None:
    # A test runner started in the background may have SIGINT ignored; the child must see Ctrl-C.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


CtrlC = Callable[..., tuple[int, str, float]]


@pytest.fixture
def ctrl_c_when() -> CtrlC:
    """:func:`_ctrl_c_when`: Ctrl-C on a real ``letac`` subprocess at a chosen moment."""
    return _ctrl_c_when


def _ctrl_c_when(args: list[str], ready: Callable[[], bool], wait_s: float = 240.0) -> tuple[int, str, float]:
    """Run ``letac ARGS``, send it SIGINT (Ctrl-C) as soon as ``ready()`` holds, and wait for it.

    Returns (exit status, stderr, seconds from the signal to the exit). Fails the test if the
    command ends before ``ready()`` or ``ready()`` does not hold within ``wait_s``.
    """
    proc = subprocess.Popen(
        [sys.executable, "-m", "letac.cli.main", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    deadline = time.monotonic() + wait_s
    while not ready():
        if proc.poll() is not None:
            pytest.fail(
                f"letac {' '.join(args)} ended before it could be interrupted: {proc.communicate()[1]}"
            )
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"letac {' '.join(args)}: not ready to interrupt within {wait_s:.0f} s")
        time.sleep(0.02)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err, time.monotonic() - sent
