"""Collection on Ray writes the same data set as a serial run (slow; skipped where Ray is absent)."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow


def collect(out, *extra: str) -> None:
    cmd = [
        sys.executable,
        "-m",
        "letac.cli.main",
        "collect",
        "--trials",
        "1",
        "--seed",
        "3",
        "--quiet",
        "--out",
        str(out),
        *extra,
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-400:]


def test_ray_collection_equals_serial(tmp_path):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'letac[ray]'")
    from letac.datasets import open_dataset

    collect(tmp_path / "serial", "--workers", "1")
    collect(tmp_path / "ray", "--ray-address", "local")
    assert open_dataset(tmp_path / "ray").fingerprint() == open_dataset(tmp_path / "serial").fingerprint()
