"""``letac bench controller`` on a few ticks: every reported key is there and consistent, the OSQP
comparison ran at equal accuracy (tolerance met, in the timed pass and inside the loop), DAQP's
direct C path was used where it can be. No timing is asserted (the bench reports timings)."""

from __future__ import annotations

import math

import pytest


@pytest.fixture(scope="module")
def report() -> dict:
    from letac.bench.controller import controller_benchmark

    return controller_benchmark(checkpoint="standin", ticks=40, warmup=5, n_frames=10, osqp_samples=30)


def test_every_controller_reports_tick_times(report: dict) -> None:
    for name in ("letac", "mpc", "pd", "open-loop"):
        row = report[name]
        assert row["ticks"] == 40
        assert 0.0 < row["tick_ms_p50"] <= row["tick_ms_p99"]


@pytest.mark.parametrize("name", ["letac", "mpc"])
def test_mpcs_compare_with_osqp_at_equal_accuracy(report: dict, name: str) -> None:
    row = report[name]
    assert row["qp_solves"] == 40
    assert row["osqp_accuracy_ok"] is True
    assert row["max_abs_diff_daqp"] < 1e-8
    assert row["max_abs_diff_osqp"] <= 1e-5
    assert row["osqp_config"]["formulation"] in ("scaled", "cholesky")
    assert row["osqp_config"]["eps"] == row["osqp_eps"]
    for key in ("ratio_vs_osqp", "osqp_us_p50", "qp_us_p50_side_by_side", "ratio_vs_osqp_in_loop"):
        assert math.isfinite(row[key]) and row[key] > 0.0
    assert row["ratio_vs_osqp"] == pytest.approx(row["osqp_us_p50"] / row["qp_us_p50_side_by_side"])
    assert row["ratio_vs_osqp_in_loop"] == pytest.approx(
        row["in_loop_osqp_us_p50"] / row["in_loop_qp_us_p50"]
    )
    # OSQP inside the loop, in the chosen configuration, agrees with the controller's own solutions
    assert row["in_loop_max_abs_diff_osqp"] <= 1e-4


def test_controller_benchmark_reports_every_controller() -> None:
    from letac.bench.controller import controller_benchmark

    r = controller_benchmark(checkpoint="standin", ticks=30, warmup=5, n_frames=20, osqp_samples=20)
    for name in ("letac", "mpc", "pd", "open-loop"):
        assert r[name]["tick_ms_p50"] > 0 and r[name]["tick_ms_p99"] >= r[name]["tick_ms_p50"]
    for name in ("letac", "mpc"):
        assert {"qp_us_p50", "qp_us_p99", "ratio_vs_osqp"} <= set(r[name])
        assert r[name]["max_abs_diff_daqp"] < 1e-8
    assert "stand-in" in r["meta"]["encoder"]
