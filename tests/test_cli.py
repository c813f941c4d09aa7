"""The console entry point: help lists the groups; bad input exits 2 with one line."""

from __future__ import annotations

import subprocess
import sys


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "letac.cli.main", *args], capture_output=True, text=True, timeout=120
    )


def test_help_lists_groups():
    out = run_cli("--help")
    assert out.returncode == 0
    for group in ("sim", "bench", "tactile", "dataset"):
        assert group in out.stdout


def test_unknown_command_exits_2():
    out = run_cli("no-such-command")
    assert out.returncode == 2


def test_version_is_the_code_version_the_manifests_record():
    from letac.version import code_version

    out = run_cli("--version")
    assert out.returncode == 0
    assert out.stdout.strip() == f"letac {code_version()}"
