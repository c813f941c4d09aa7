"""``letac bench sim --json``: one JSON object whose figures agree with each other."""

from __future__ import annotations

import json

import pytest

from letac.cli.main import main


def test_bench_sim_prints_consistent_json(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["bench", "sim", "--json", "--repeats", "1"])
    assert info.value.code in (0, None)
    figures = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("render_fps_240x320", "episode_realtime_factor", "episode_realtime_factor_physics_only"):
        assert figures[key] > 0.0
    assert figures["repeats"] == 1
    # the derived figures follow from the measured ones (no timing is asserted: see make bench)
    ratio = figures["episode_realtime_factor"] / figures["episode_realtime_factor_full_render"]
    assert abs(figures["episode_speedup_vs_full_render"] - ratio) < 0.02
    # the per-step render cost follows from the factors: 1/60 s / factor - 1/60 s / physics
    step_ms = 1e3 / 60.0
    expected = (
        step_ms / figures["episode_realtime_factor"]
        - step_ms / figures["episode_realtime_factor_physics_only"]
    )
    # the factors are printed to 2 decimals: their rounding (0.005) moves 1/factor by 0.005/factor^2
    rounding = sum(
        step_ms * 0.005 / figures[k] ** 2
        for k in ("episode_realtime_factor", "episode_realtime_factor_physics_only")
    )
    assert abs(figures["episode_render_ms_per_step"] - expected) < 2e-3 + rounding
    assert 5.0 < figures["episode_sim_s"] < 30.0
