"""``letac bench qp`` and the DAQP vs OSQP comparison behind it and ``letac bench controller``:
consistent figures, and OSQP at equal accuracy (against quadprog) on the ill-conditioned model MPC.
No timing is asserted (the bench reports timings)."""

from __future__ import annotations

import numpy as np

from letac.control.qp import solve_box_qp


def test_qp_benchmark_reports_consistent_figures() -> None:
    from letac.bench.qp import benchmark_deployed_qp

    out = benchmark_deployed_qp(n_ticks=60, rounds=1, seed=3)
    assert out["n_ticks"] == 60
    assert out["max_abs_diff_daqp"] < 1e-8
    assert out["accuracy_ok"] is True
    assert 0.0 < out["active_fraction"] <= 1.0
    for key in ("qp_us_p50", "qp_us_p99", "osqp_us_p50", "ratio_vs_osqp", "mpc_solve_us_p50"):
        assert out[key] > 0.0


def test_osqp_search_is_at_equal_accuracy_on_the_ill_conditioned_model_mpc() -> None:
    """The model MPC's H has cond ~7e6: OSQP on x never reaches 1e-5 of quadprog, on the Cholesky
    variables it does; the search must find that and report every configuration it tried."""
    from letac.bench.qp import (
        OSQPConfig,
        OSQPTickSolver,
        compare_qp_solvers,
        realistic_model_mpc_problems,
    )
    from letac.control.model_mpc import ModelMPCConfig, ModelMPCProblem

    problem = ModelMPCProblem(ModelMPCConfig())
    assert np.linalg.cond(problem.hessian) > 1e6
    ticks = realistic_model_mpc_problems(problem, n_ticks=40, seed=1)
    out = compare_qp_solvers(problem.hessian, problem.rows, ticks, rounds=1)
    assert out["accuracy_ok"] is True
    assert out["max_abs_diff_osqp"] <= out["tolerance"] and out["max_abs_diff_daqp"] < 1e-8
    chosen = out["osqp_config"]
    assert any(
        {k: s[k] for k in chosen} == chosen and s["max_abs_diff"] <= out["tolerance"] and not s["cut_short"]
        for s in out["osqp_search"]
    )
    # the Cholesky formulation really is the problem in other variables: OSQP's answers map back to
    # quadprog's
    tight = OSQPTickSolver(problem.hessian, problem.rows, OSQPConfig("cholesky", 1e-9, 20, 25), ticks[0])
    for pr in ticks[:10]:
        x, _ = tight.solve(pr)
        h, r = problem.hessian, problem.rows
        ref = solve_box_qp(
            h, pr.linear, r, pr.row_lower, pr.row_upper, pr.var_lower, pr.var_upper, solver="quadprog"
        ).x
        np.testing.assert_allclose(x, ref, atol=1e-5)
