"""Trials on Ray give the same results as the serial run (slow; skipped where Ray is absent)."""

from __future__ import annotations

import pytest

from letac.experiments.runner import RunConfig, run_suite
from letac.experiments.suites import Experiment, Suite
from letac.experiments.trial import run_paper_trial

pytestmark = pytest.mark.slow


def test_ray_run_equals_serial_run(tmp_path):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'letac[ray]'")
    suite = Suite("tiny", 11, (Experiment("daily", "hold", ("egg", "cracker"), ("open-loop",), 1),))
    config = RunConfig("tiny", 1, 11, ("open-loop",), None, None, "test")
    serial = run_suite(suite, config, tmp_path / "serial", run_paper_trial, workers=1, progress=False)
    on_ray = run_suite(suite, config, tmp_path / "ray", run_paper_trial, ray_address="local", progress=False)
    strip = [{k: r[k] for k in ("spec", "metrics")} for r in serial]
    assert [{k: r[k] for k in ("spec", "metrics")} for r in on_ray] == strip
