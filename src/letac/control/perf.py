"""QP benchmarks for the MPC controllers: DAQP (our :class:`~letac.control.qp.QPSolver`) vs OSQP.

Both solvers get the identical sequence of QPs (same H, rows, linear terms and bounds, rows scaled
to unit norm for both), are timed around the same work (update the data + solve, from Python), in
interleaved rounds so machine load hits both alike, and are checked against quadprog: equal
accuracy means OSQP runs with tight tolerances and solution polishing (``eps_abs = eps_rel``,
``polishing=True``), with the loosest eps at which every OSQP solution agrees with quadprog within
``tolerance`` (1e-5 by default, in the units of the decision variable: mm/s^2 for the LeTac QP,
i.e. 1e-7 relative to the 100 mm/s^2 limit; on these ticks OSQP misses 1e-6 now and then even at
eps 1e-10, while DAQP lands within ~1e-11). The report says how far each solver got.

:func:`benchmark_deployed_qp` produces a seeded sequence of realistic LeTac-MPC ticks (a closed loop
of the deployed controller on a synthetic grasp: closing from open, contact, load changes, marker
signal) and compares the solvers on it; :func:`compare_qp_solvers` does the comparison for any
problem sequence (the model-based MPC's, for example).
"""

from __future__ import annotations

import contextlib
import os
import statistics
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.control.mpc_problem import DeployedLeTacMPC, DeployedMPCConfig, LayerMPCConfig
from letac.control.qp import QPSolver
from letac.errors import ConfigError, SolverError

__all__ = [
    "OSQP_EPS_CANDIDATES",
    "QPProblemData",
    "benchmark_deployed_qp",
    "compare_qp_solvers",
    "compare_with_osqp",
    "realistic_letac_problems",
    "realistic_model_mpc_problems",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, eq=False)
class QPProblemData:
    """One tick's QP data for a fixed (H, rows): min 1/2 x^T H x + linear^T x, bounds as in QPSolver."""

    linear: FloatArray
    row_lower: FloatArray
    row_upper: FloatArray
    var_lower: FloatArray
    var_upper: FloatArray


@contextlib.contextmanager
def _stdout_silenced() -> Iterator[None]:
    """Send file descriptor 1 to /dev/null (OSQP's C code prints polish notes even when quiet)."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _percentile(samples: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(samples, dtype=np.float64), q))


OSQP_EPS_CANDIDATES: tuple[float, ...] = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11)


def compare_qp_solvers(
    hessian: FloatArray,
    rows: FloatArray,
    problems: Sequence[QPProblemData],
    *,
    rounds: int = 3,
    osqp_eps: float | None = None,
    tolerance: float = 1e-5,
    setup_per_tick_ticks: int = 200,
) -> dict[str, Any]:
    """Time DAQP (warm-started QPSolver) and OSQP (warm-started, polished) on ``problems``.

    Both are timed around the same work: the solver's data update plus its solve, called from
    Python, with the per-tick data (scaled bounds, linear term) prepared before the timer starts.

    Equal accuracy: ``osqp_eps=None`` picks the loosest OSQP tolerance (eps_abs = eps_rel, from
    :data:`OSQP_EPS_CANDIDATES`) whose solutions all agree with quadprog within ``tolerance``
    (DAQP's deviation is reported too). Returns ``qp_us_p50``, ``qp_us_p99``
    (DAQP), ``osqp_us_p50``, ``osqp_us_p99``, ``ratio_vs_osqp`` (OSQP p50 / DAQP p50), and
    ``osqp_setup_per_tick_us_p50`` with ``ratio_vs_osqp_setup_per_tick`` (OSQP set up afresh every
    tick, as simple MPC scripts use it, on the first ``setup_per_tick_ticks`` ticks),
    ``quadprog_us_p50``, the deviations ``max_abs_diff_daqp``/``max_abs_diff_osqp`` from quadprog,
    ``accuracy_ok``, ``active_fraction`` (ticks with an active bound) and the settings used. When no
    eps meets the tolerance (ill-conditioned QPs such as the model MPC's), OSQP runs at the most
    accurate eps tried and ``accuracy_ok`` is False; ``osqp_eps_errors`` lists the error per eps and
    ``osqp_default_us_p50``/``max_abs_diff_osqp_default`` give OSQP at its default settings.
    """
    import osqp
    import scipy.sparse as sparse

    if not problems or rounds < 1:
        raise ConfigError("compare_qp_solvers needs at least one problem and rounds >= 1")
    n = hessian.shape[0]
    daqp = QPSolver(hessian, rows, simple_bounds=True, warm_start=True)
    reference = QPSolver(hessian, rows, simple_bounds=True)
    norms = np.linalg.norm(rows, axis=1)
    a_osqp = sparse.csc_matrix(np.vstack([np.eye(n), rows / norms[:, None]]))
    p_osqp = sparse.triu(sparse.csc_matrix(hessian), format="csc")

    def osqp_bounds(pr: QPProblemData) -> tuple[FloatArray, FloatArray]:
        lower = np.concatenate([pr.var_lower, pr.row_lower / norms]).clip(-1e30, 1e30)
        upper = np.concatenate([pr.var_upper, pr.row_upper / norms]).clip(-1e30, 1e30)
        return lower, upper

    osqp_data = [(pr.linear, *osqp_bounds(pr)) for pr in problems]

    def new_osqp(eps: float, index: int = 0) -> Any:
        solver = osqp.OSQP()
        q, lo, hi = osqp_data[index]
        solver.setup(
            p_osqp, q, a_osqp, lo, hi,
            eps_abs=eps, eps_rel=eps, polishing=True, verbose=False, max_iter=200000, warm_starting=True,
        )  # fmt: skip
        return solver

    ref_x = []
    quadprog_us = []
    for pr in problems:
        start = time.perf_counter_ns()
        res = reference.solve_quadprog(pr.linear, pr.row_lower, pr.row_upper, pr.var_lower, pr.var_upper)
        quadprog_us.append((time.perf_counter_ns() - start) * 1e-3)
        if res.status != "optimal":
            raise SolverError("compare_qp_solvers: quadprog found a tick infeasible; pass feasible problems")
        ref_x.append(res.x)

    def osqp_pass(solver: Any, times: list[float] | None) -> float:
        worst = 0.0
        with _stdout_silenced():
            for (q, lo, hi), ref in zip(osqp_data, ref_x, strict=True):
                start = time.perf_counter_ns()
                solver.update(q=q, l=lo, u=hi)
                out = solver.solve(raise_error=False)
                if times is not None:
                    times.append((time.perf_counter_ns() - start) * 1e-3)
                x = out.x if out.x is not None else np.full(n, np.nan)
                diff = float(np.abs(x - ref).max())
                worst = max(worst, diff if np.isfinite(diff) else np.inf)
        return worst

    candidates = OSQP_EPS_CANDIDATES if osqp_eps is None else (osqp_eps,)
    errors: dict[float, float] = {}
    for eps in candidates:
        errors[eps] = osqp_pass(new_osqp(eps), None)
        if errors[eps] <= tolerance:
            break
    # the loosest eps meeting the tolerance; if none does, the most accurate one tried
    meeting = [eps for eps, err in errors.items() if err <= tolerance]
    chosen = meeting[0] if meeting else min(errors, key=lambda eps: errors[eps])
    default_us: list[float] = []
    default_solver = osqp.OSQP()
    q0, lo0, hi0 = osqp_data[0]
    default_solver.setup(p_osqp, q0, a_osqp, lo0, hi0, verbose=False)  # OSQP's own defaults
    daqp_us: list[float] = []
    osqp_us: list[float] = []
    max_daqp = max_osqp = 0.0
    iterations: list[int] = []
    daqp_data = [
        (pr.linear, *daqp.prepare_bounds(pr.row_lower, pr.row_upper, pr.var_lower, pr.var_upper))
        for pr in problems
    ]
    adapter_us: list[float] = []
    for _ in range(rounds):
        # timed like OSQP below: data prepared beforehand, the warm-started update + solve timed
        for (q, lo, hi), ref in zip(daqp_data, ref_x, strict=True):
            start = time.perf_counter_ns()
            res = daqp.solve_prepared(q, lo, hi)
            daqp_us.append((time.perf_counter_ns() - start) * 1e-3)
            iterations.append(res.iterations)
            max_daqp = max(max_daqp, float(np.abs(res.x - ref).max()))
        for pr, ref in zip(problems, ref_x, strict=True):  # the convenience path, bounds scaled inside
            start = time.perf_counter_ns()
            res = daqp.solve(pr.linear, pr.row_lower, pr.row_upper, pr.var_lower, pr.var_upper)
            adapter_us.append((time.perf_counter_ns() - start) * 1e-3)
            max_daqp = max(max_daqp, float(np.abs(res.x - ref).max()))
        # a fresh OSQP each round (set up untimed): every round repeats the accuracy-checked pass
        max_osqp = max(max_osqp, osqp_pass(new_osqp(chosen), osqp_us))
    max_default = 0.0
    with _stdout_silenced():
        for (q, lo, hi), ref in zip(osqp_data, ref_x, strict=True):
            start = time.perf_counter_ns()
            default_solver.update(q=q, l=lo, u=hi)
            out = default_solver.solve(raise_error=False)
            default_us.append((time.perf_counter_ns() - start) * 1e-3)
            x = out.x if out.x is not None else np.full(n, np.nan)
            diff = float(np.abs(x - ref).max())
            max_default = max(max_default, diff if np.isfinite(diff) else np.inf)
    setup_us: list[float] = []
    with _stdout_silenced():
        for index in range(min(setup_per_tick_ticks, len(problems))):
            start = time.perf_counter_ns()
            new_osqp(chosen, index).solve(raise_error=False)
            setup_us.append((time.perf_counter_ns() - start) * 1e-3)
    active = 0
    for pr, x in zip(problems, ref_x, strict=True):
        r = rows @ x
        slack = 1e-7 * np.maximum(1.0, np.abs(r))
        hit = (
            np.any(r - pr.row_lower <= slack)
            or np.any(pr.row_upper - r <= slack)
            or np.any(x - pr.var_lower <= 1e-7)
            or np.any(pr.var_upper - x <= 1e-7)
        )
        active += int(hit)
    qp_p50 = statistics.median(daqp_us)
    osqp_p50 = statistics.median(osqp_us)
    setup_p50 = statistics.median(setup_us)
    return {
        "qp_us_p50": qp_p50,
        "qp_us_p99": _percentile(daqp_us, 99),
        "qp_adapter_us_p50": statistics.median(adapter_us),
        "osqp_us_p50": osqp_p50,
        "osqp_us_p99": _percentile(osqp_us, 99),
        "ratio_vs_osqp": osqp_p50 / qp_p50,
        "osqp_setup_per_tick_us_p50": setup_p50,
        "ratio_vs_osqp_setup_per_tick": setup_p50 / qp_p50,
        "quadprog_us_p50": statistics.median(quadprog_us),
        "max_abs_diff_daqp": max_daqp,
        "max_abs_diff_osqp": max_osqp,
        "tolerance": tolerance,
        "accuracy_ok": bool(max_daqp <= tolerance and max_osqp <= tolerance),
        "osqp_eps": chosen,
        "osqp_eps_errors": {f"{eps:.0e}": err for eps, err in errors.items()},
        "osqp_default_us_p50": statistics.median(default_us),
        "max_abs_diff_osqp_default": max_default,
        "daqp_iterations_mean": float(np.mean(iterations)),
        "active_fraction": active / len(problems),
        "n_ticks": len(problems),
        "rounds": rounds,
    }


def realistic_letac_problems(
    mpc: DeployedLeTacMPC, *, n_ticks: int = 2000, seed: int = 0, episode_ticks: int = 100
) -> tuple[list[QPProblemData], list[tuple[FloatArray, float, float, float]]]:
    """A seeded closed loop of the deployed controller on a synthetic grasp, as QPs and as inputs.

    Each episode (``episode_ticks`` at 25 Hz) starts open (55-70 mm, at rest), closes on an object
    whose equilibrium width is 15-45 mm (the embedding is f = A_f (p - p_eq) / dt + noise, the
    linear model the layer learns), sees the marker signal rise after contact (0-200 px) and the
    load step up half-way (p_eq shrinks by up to 3 mm). The state follows the plan's first step
    with small noise. Returns the QP of every tick and its (f, width, speed, marker) inputs.
    """
    rng = np.random.default_rng(seed)
    m = mpc.layer_config.embedding_dim
    dt = mpc.maps.dt_s
    a_f = mpc.a_f
    problems: list[QPProblemData] = []
    inputs: list[tuple[FloatArray, float, float, float]] = []
    accel_max = mpc.config.accel_max_mm_s2
    var_lower, var_upper = np.full(mpc.maps.horizon, -accel_max), np.full(mpc.maps.horizon, accel_max)
    while len(problems) < n_ticks:
        width, speed = rng.uniform(55.0, 70.0), 0.0
        p_eq = rng.uniform(15.0, 45.0)
        marker, marker_level = 0.0, rng.uniform(20.0, 200.0)
        residual = rng.normal(0.0, 0.05, m)
        for tick in range(episode_ticks):
            if len(problems) >= n_ticks:
                break
            if tick == episode_ticks // 2:
                p_eq -= rng.uniform(0.0, 3.0)
                marker_level = min(200.0, marker_level * rng.uniform(1.0, 1.5))
            in_contact = width < p_eq + 2.0
            marker = 0.8 * marker + 0.2 * (marker_level if in_contact else 0.0) + rng.normal(0.0, 2.0)
            marker = max(marker, 0.0)
            residual = 0.9 * residual + rng.normal(0.0, 0.02, m)
            f = a_f * (width - p_eq) / dt + residual
            linear = mpc.linear_term(f, speed, marker)
            lower, upper, _ = mpc.bounds(width, speed)
            problems.append(QPProblemData(linear, lower.copy(), upper.copy(), var_lower, var_upper))
            inputs.append((f, width, speed, marker))
            plan = mpc.solve(f, width, speed, marker)
            width = float(plan.widths_mm[0]) + rng.normal(0.0, 0.02)
            speed = float(plan.speeds_mm_s[0]) + rng.normal(0.0, 0.1)
    return problems, inputs


def benchmark_deployed_qp(
    mpc: DeployedLeTacMPC | None = None,
    *,
    n_ticks: int = 2000,
    seed: int = 0,
    rounds: int = 3,
    osqp_eps: float | None = None,
    tolerance: float = 1e-5,
) -> dict[str, Any]:
    """QP figures of the deployed LeTac-MPC on realistic ticks (see :func:`compare_qp_solvers`).

    Without ``mpc``, uses the default configs with seeded stand-in parameters (a_f ~ N(0, 1),
    L_f lower-triangular N(0, 1): alpha ~ 100, which closes from 65 to 25 mm in about 4 s and hits
    the speed limit on the way); pass the controller built from a trained checkpoint to
    measure that one. Adds ``mpc_solve_us_p50``/``_p99`` (the whole DeployedLeTacMPC.solve call:
    linear term, bounds, QP, trajectory) and ``relaxed_fraction``.
    """
    if mpc is None:
        rng = np.random.default_rng(seed)
        layer = LayerMPCConfig()
        m = layer.embedding_dim
        mpc = DeployedLeTacMPC(
            layer, DeployedMPCConfig(), rng.normal(0.0, 1.0, m), np.tril(rng.normal(0.0, 1.0, (m, m)))
        )
    problems, inputs = realistic_letac_problems(mpc, n_ticks=n_ticks, seed=seed)
    out = compare_qp_solvers(
        mpc.hessian, mpc.rows, problems, rounds=rounds, osqp_eps=osqp_eps, tolerance=tolerance
    )
    fresh = DeployedLeTacMPC(mpc.layer_config, mpc.config, mpc.a_f, mpc.l_f)
    solve_us: list[float] = []
    relaxed = 0
    for _ in range(rounds):
        for f, width, speed, marker in inputs:
            sol = fresh.solve(f, width, speed, marker)
            solve_us.append(sol.solve_us)
            relaxed += int(sol.relaxed)
    out["mpc_solve_us_p50"] = statistics.median(solve_us)
    out["mpc_solve_us_p99"] = _percentile(solve_us, 99)
    out["relaxed_fraction"] = relaxed / (rounds * len(inputs))
    return out


def realistic_model_mpc_problems(problem: Any, *, n_ticks: int = 300, seed: int = 0) -> list[QPProblemData]:
    """Seeded ticks of the model-based MPC's QP (``problem``: a ``ModelMPCProblem``: ``qp(c, d, p, v)``,
    ``hessian``, ``rows``, ``condensed``, ``config``), from a closed loop on its own contact model.

    Episodes of 120 ticks start just after contact (c 100-400 px, width 20-60 mm, closing at
    2.5 mm/s); c follows c_{n+1} = c_n - K_c v_n dt with noise, d rises towards 20-100 px and steps
    up half-way; the state follows the plan's first step. Ticks the QP cannot solve are skipped.
    """
    cfg = problem.config
    rng = np.random.default_rng(seed)
    solver = QPSolver(problem.hessian, problem.rows, simple_bounds=True)
    cond = problem.condensed
    dt = cfg.dt_s
    problems: list[QPProblemData] = []
    attempts = 0
    while len(problems) < n_ticks and attempts < 20 * n_ticks:
        c, width, speed = rng.uniform(100.0, 400.0), rng.uniform(20.0, 60.0), -2.5
        d, d_level = 0.0, rng.uniform(20.0, 100.0)
        for tick in range(120):
            attempts += 1
            if len(problems) >= n_ticks:
                break
            if tick == 60:
                d_level *= rng.uniform(1.0, 1.5)
            d = max(0.0, 0.8 * d + 0.2 * d_level + rng.normal(0.0, 2.0))
            g, lower, upper = problem.qp(c, d, width, speed)
            result = solver.solve(g, lower, upper, cond.input_lower, cond.input_upper)
            if result.status != "optimal":
                break
            problems.append(QPProblemData(g, lower.copy(), upper.copy(), cond.input_lower, cond.input_upper))
            accel = float(result.x[0])
            c = max(0.0, c - cfg.k_c_px_per_mm * speed * dt + rng.normal(0.0, 10.0))
            width += dt * speed + 0.5 * dt * dt * accel + rng.normal(0.0, 0.01)
            speed += dt * accel + rng.normal(0.0, 0.05)
    if not problems:
        raise SolverError("realistic_model_mpc_problems: no solvable tick; check the model MPC config")
    return problems


def compare_with_osqp(
    controller: Any, *, samples: int = 300, seed: int = 0, rounds: int = 3, tolerance: float = 1e-5
) -> dict[str, Any]:
    """DAQP vs OSQP figures for a controller's QP (what ``letac bench controller`` reports).

    ``controller`` is the LeTac-MPC controller (has ``mpc``: a :class:`DeployedLeTacMPC`) or the
    model MPC (has ``problem``: a ``ModelMPCProblem``); ``samples`` realistic ticks are generated
    with its own parameters (:func:`realistic_letac_problems` / :func:`realistic_model_mpc_problems`)
    and compared by :func:`compare_qp_solvers`. Keys: ``qp_us_p50``, ``qp_us_p99``, ``osqp_us_p50``,
    ``ratio_vs_osqp`` and the rest of :func:`compare_qp_solvers`' report, prefixed nothing.
    """
    mpc = getattr(controller, "mpc", None)
    if isinstance(mpc, DeployedLeTacMPC):
        letac_problems, _ = realistic_letac_problems(mpc, n_ticks=samples, seed=seed)
        return compare_qp_solvers(mpc.hessian, mpc.rows, letac_problems, rounds=rounds, tolerance=tolerance)
    problem = getattr(controller, "problem", None)
    if problem is not None and hasattr(problem, "qp") and hasattr(problem, "condensed"):
        model_problems = realistic_model_mpc_problems(problem, n_ticks=samples, seed=seed)
        # the model MPC's g is divided by its cost scale; tolerance is on the accelerations either way
        return compare_qp_solvers(
            problem.hessian, problem.rows, model_problems, rounds=rounds, tolerance=tolerance
        )
    raise ConfigError(f"compare_with_osqp: {type(controller).__name__} has no MPC QP to compare")
