"""QP benchmarks for the MPC controllers: DAQP (our :class:`~letac.control.qp.QPSolver`) vs OSQP.

Both solvers get the identical sequence of QPs, are timed from Python around the per-tick work each
needs (DAQP: warm-started update + solve on its buffers; OSQP: ``update`` + ``solve``), in
interleaved rounds so machine load hits both alike, and are checked against quadprog. Equal
accuracy: every OSQP solution must agree with quadprog within ``tolerance`` (1e-5 by default, in
the units of the decision variable: mm/s^2, i.e. 1e-7 relative to the 100 mm/s^2 limit; DAQP lands
within ~1e-10). OSQP is given its best shot at that: warm-started and polished, two formulations
(rows scaled to unit norm as DAQP gets them, or the Cholesky change of variables that DAQP makes
internally, which OSQP needs on the model MPC's ill-conditioned H), polish refinement and
termination-check intervals varied, the loosest eps reaching the tolerance, and the fastest such
configuration timed. The report lists every configuration tried.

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
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.control.mpc_problem import DeployedLeTacMPC, DeployedMPCConfig, LayerMPCConfig
from letac.control.qp import QPSolver, solve_box_qp
from letac.errors import ConfigError, SolverError

__all__ = [
    "OSQP_CHECK_TERMINATION",
    "OSQP_EPS_CANDIDATES",
    "OSQP_FORMULATIONS",
    "OSQP_POLISH_REFINE",
    "OSQPConfig",
    "OSQPTickSolver",
    "QPProblemData",
    "benchmark_deployed_qp",
    "compare_qp_solvers",
    "compare_with_osqp",
    "letac_tick_qp",
    "model_mpc_qp_recorder",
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


def letac_tick_qp(
    mpc: DeployedLeTacMPC, f: FloatArray, width_mm: float, speed_mm_s: float, marker_signal: float
) -> QPProblemData:
    """The QP :meth:`DeployedLeTacMPC.solve` solves for one tick's inputs (f, p_n in mm, v_n in
    mm/s, d in px): its linear term, row bounds (copied) and the acceleration box."""
    lower, upper, _ = mpc.bounds(width_mm, speed_mm_s)
    a_max, n = mpc.config.accel_max_mm_s2, mpc.maps.horizon
    return QPProblemData(
        mpc.linear_term(f, speed_mm_s, marker_signal),
        lower.copy(),
        upper.copy(),
        np.full(n, -a_max),
        np.full(n, a_max),
    )


def model_mpc_qp_recorder(problem: Any, sink: Callable[[QPProblemData], None]) -> Callable[[], None]:
    """Make ``problem.qp`` (a ``ModelMPCProblem``'s, which the model MPC calls every tick) hand each
    QP it builds to ``sink`` as well; returns the function that puts the original back."""
    build = problem.qp
    cond = problem.condensed

    def recording_qp(c0_px: float, d_px: float, width_mm: float, speed_mm_s: float) -> Any:
        g, lower, upper = build(c0_px, d_px, width_mm, speed_mm_s)
        sink(QPProblemData(g.copy(), lower.copy(), upper.copy(), cond.input_lower, cond.input_upper))
        return g, lower, upper

    problem.qp = recording_qp

    def undo() -> None:
        problem.qp = build

    return undo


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


#: OSQP tolerances tried (eps_abs = eps_rel), loosest first: with polishing, loose eps can already
#: be exact on ticks where the polish step finds the active set.
OSQP_EPS_CANDIDATES: tuple[float, ...] = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11)
#: How the QP is handed to OSQP: ``scaled`` in x with rows scaled to unit norm (as DAQP gets it);
#: ``cholesky`` in z = L^T x (H = L L^T: P = I, the constraint rows [I; R] L^{-T} scaled to unit
#: norm), the change of variables DAQP makes internally, which cures ADMM's slow convergence on
#: ill-conditioned H (the model MPC's: cond ~7e6).
OSQP_FORMULATIONS: tuple[str, ...] = ("scaled", "cholesky")
#: polish_refine_iter (OSQP default 3) and check_termination (default 25) values tried.
OSQP_POLISH_REFINE: tuple[int, ...] = (3, 20)
OSQP_CHECK_TERMINATION: tuple[int, ...] = (25, 5)


@dataclass(frozen=True)
class OSQPConfig:
    """One OSQP configuration of the search in :func:`compare_qp_solvers` (always warm-started and
    polished; ``max_iter`` large so the tolerance, not the iteration cap, ends each solve)."""

    formulation: str
    eps: float
    polish_refine_iter: int
    check_termination: int

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "formulation": self.formulation,
            "eps": self.eps,
            "polish_refine_iter": self.polish_refine_iter,
            "check_termination": self.check_termination,
        }


class _OSQPProblem:
    """The QP sequence in one OSQP formulation: P, A, the per-tick (q, l, u) and the map back to x.

    Per-tick data are prepared before any timing (as DAQP's are); mapping z back to x happens after
    the timer stops, so the ``cholesky`` formulation costs OSQP nothing extra per tick.
    """

    def __init__(
        self, formulation: str, hessian: FloatArray, rows: FloatArray, problems: Sequence[Any]
    ) -> None:
        import scipy.linalg
        import scipy.sparse as sparse

        n = hessian.shape[0]
        full = np.vstack([np.eye(n), rows])  # simple bounds first, as in QPSolver
        if formulation == "scaled":
            self.to_x: FloatArray | None = None
            p_matrix = hessian
            a_matrix = full
            linear_map = None
        elif formulation == "cholesky":
            factor = np.linalg.cholesky(hessian)  # H = L L^T
            self.to_x = scipy.linalg.solve_triangular(factor, np.eye(n), lower=True).T  # L^{-T}
            p_matrix = np.eye(n)
            a_matrix = full @ self.to_x
            linear_map = self.to_x.T  # q = L^{-1} g
        else:
            raise ConfigError(f"unknown OSQP formulation {formulation!r}; use one of {OSQP_FORMULATIONS}")
        self._norms = np.linalg.norm(a_matrix, axis=1)
        self._linear_map = linear_map
        self.p = sparse.triu(sparse.csc_matrix(p_matrix), format="csc")
        self.a = sparse.csc_matrix(a_matrix / self._norms[:, None])
        self.data = [self.tick_data(pr) for pr in problems]
        self.n = n

    def tick_data(self, pr: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        """OSQP's (q, l, u) for one tick (a :class:`QPProblemData`) in this formulation."""
        q = pr.linear if self._linear_map is None else self._linear_map @ pr.linear
        lower = (np.concatenate([pr.var_lower, pr.row_lower]) / self._norms).clip(-1e30, 1e30)
        upper = (np.concatenate([pr.var_upper, pr.row_upper]) / self._norms).clip(-1e30, 1e30)
        return np.ascontiguousarray(q, dtype=np.float64), lower, upper

    def new_solver(self, config: OSQPConfig | None, index: int = 0) -> Any:
        """A set-up OSQP (``config`` None: OSQP's own defaults) holding tick ``index``'s data."""
        import osqp

        solver = osqp.OSQP()
        q, lo, hi = self.data[index]
        if config is None:
            solver.setup(self.p, q, self.a, lo, hi, verbose=False)
        else:
            solver.setup(
                self.p, q, self.a, lo, hi,
                eps_abs=config.eps, eps_rel=config.eps, polishing=True, warm_starting=True,
                polish_refine_iter=config.polish_refine_iter, check_termination=config.check_termination,
                max_iter=200000, verbose=False,
            )  # fmt: skip
        return solver

    def x_of(self, out: Any) -> FloatArray:
        """The solution in x (NaN when OSQP returned none)."""
        if out.x is None:
            return np.full(self.n, np.nan)
        z = np.asarray(out.x, dtype=np.float64)
        return z if self.to_x is None else self.to_x @ z


class OSQPTickSolver:
    """OSQP in a given configuration for a live sequence of ticks (``letac bench controller`` runs it
    inside the control loop, beside the controller's own DAQP solve): warm-started from its
    previous tick; :meth:`solve` converts the tick's data untimed, times ``update`` + ``solve``.

    ``first`` is any tick of the sequence (OSQP needs data at setup).
    """

    def __init__(
        self, hessian: FloatArray, rows: FloatArray, config: OSQPConfig, first: QPProblemData
    ) -> None:
        self.config = config
        self._form = _OSQPProblem(config.formulation, hessian, rows, [first])
        self._solver = self._form.new_solver(config)

    def solve(self, problem: QPProblemData) -> tuple[FloatArray, float]:
        """(x, microseconds of update + solve) for one tick; x is NaN-filled if OSQP found none."""
        q, lo, hi = self._form.tick_data(problem)
        with _stdout_silenced():
            start = time.perf_counter_ns()
            self._solver.update(q=q, l=lo, u=hi)
            out = self._solver.solve(raise_error=False)
            elapsed_us = (time.perf_counter_ns() - start) * 1e-3
        return self._form.x_of(out), elapsed_us


def _osqp_pass(
    form: _OSQPProblem,
    solver: Any,
    reference: Sequence[FloatArray],
    times_us: list[float],
    run_times_us: list[float] | None = None,
    *,
    abort_us: float = float("inf"),
) -> tuple[float, bool]:
    """Solve every tick with ``solver`` (update + solve timed, from Python); (worst deviation from
    ``reference``, whether the pass was cut short because the median passed ``abort_us``)."""
    worst = 0.0
    start_count = len(times_us)
    with _stdout_silenced():
        for k, ((q, lo, hi), ref) in enumerate(zip(form.data, reference, strict=True)):
            start = time.perf_counter_ns()
            solver.update(q=q, l=lo, u=hi)
            out = solver.solve(raise_error=False)
            times_us.append((time.perf_counter_ns() - start) * 1e-3)
            if run_times_us is not None:
                run_times_us.append(float(out.info.run_time) * 1e6)
            diff = float(np.abs(form.x_of(out) - ref).max())
            worst = max(worst, diff if np.isfinite(diff) else np.inf)
            if k == 19 and statistics.median(times_us[start_count:]) > abort_us:
                return worst, True
    return worst, False


def compare_qp_solvers(
    hessian: FloatArray,
    rows: FloatArray,
    problems: Sequence[QPProblemData],
    *,
    rounds: int = 3,
    osqp_eps: float | None = None,
    tolerance: float = 1e-5,
    setup_per_tick_ticks: int = 200,
    osqp_give_up_us: float = 1000.0,
) -> dict[str, Any]:
    """Time DAQP (our warm-started QPSolver) and OSQP (warm-started, polished, tuned) on ``problems``.

    Both are timed from Python around what each needs per tick once the tick's data (scaled
    bounds, linear term) exist: DAQP's warm-started update + solve on its buffers, OSQP's
    ``update`` + ``solve``; in interleaved rounds (DAQP passes, OSQP pass, ...), so load on the
    machine hits both alike. Both run hot here (tick after tick); inside the control loop every
    solver is slower by a cache-cold penalty (see ``letac bench controller``).

    Equal accuracy, OSQP at its best: every configuration in the grid :data:`OSQP_FORMULATIONS` x
    :data:`OSQP_POLISH_REFINE` x :data:`OSQP_CHECK_TERMINATION` is tried at the eps of
    :data:`OSQP_EPS_CANDIDATES` (or only ``osqp_eps``), loosest first, until all its solutions agree
    with quadprog within ``tolerance``; of the configurations that get there, the fastest (in its
    search pass) is timed. A pass whose median passes ``osqp_give_up_us`` (or 3x the fastest
    accurate one) is cut short: tighter eps only get slower. If no configuration reaches the
    tolerance, the most accurate one is timed and ``accuracy_ok`` is False. (The four fastest
    accurate configurations get a second search pass; the better of their two medians ranks them.)

    Returns ``qp_us_p50``/``_p99`` (DAQP as the controllers call it, :meth:`QPSolver.solve`: the
    tick's bounds scaled and copied in, the warm-started ``daqp.Model`` update and solve; OSQP's
    ``update`` copies its data in too and is timed), ``osqp_us_p50``/``_p99``,
    ``osqp_run_time_us_p50`` (OSQP's own C timer: no Python), ``ratio_vs_osqp`` (OSQP p50 / DAQP
    p50), ``osqp_config`` (the one timed) and ``osqp_search`` (every pass: config, max deviation,
    median us, cut short), ``osqp_setup_per_tick_us_p50`` with ``ratio_vs_osqp_setup_per_tick``
    (OSQP set up afresh every tick, as simple MPC scripts use it, on the first
    ``setup_per_tick_ticks`` ticks), ``osqp_default_us_p50``/``max_abs_diff_osqp_default`` (OSQP's
    own defaults), ``quadprog_us_p50``, ``max_abs_diff_daqp``/``max_abs_diff_osqp`` from quadprog,
    ``accuracy_ok``, ``active_fraction`` (ticks with an active bound).
    """
    if not problems or rounds < 1:
        raise ConfigError("compare_qp_solvers needs at least one problem and rounds >= 1")
    daqp = QPSolver(hessian, rows, simple_bounds=True, warm_start=True)
    ref_x = []
    quadprog_us = []
    for pr in problems:
        lo, hi = pr.var_lower, pr.var_upper
        res = solve_box_qp(hessian, pr.linear, rows, pr.row_lower, pr.row_upper, lo, hi, solver="quadprog")
        quadprog_us.append(res.solve_us)  # loading the data and the quadprog call, no solver set-up
        if res.status != "optimal":
            raise SolverError("compare_qp_solvers: quadprog found a tick infeasible; pass feasible problems")
        ref_x.append(res.x)

    forms = {name: _OSQPProblem(name, hessian, rows, problems) for name in OSQP_FORMULATIONS}
    candidates = OSQP_EPS_CANDIDATES if osqp_eps is None else (osqp_eps,)
    search: list[dict[str, Any]] = []
    accurate: list[tuple[float, OSQPConfig]] = []  # (search-pass median us, config)
    tried: list[tuple[float, OSQPConfig]] = []  # (max deviation, config)
    for name, form in forms.items():
        for refine in OSQP_POLISH_REFINE:
            for check in OSQP_CHECK_TERMINATION:
                for eps in candidates:
                    config = OSQPConfig(name, eps, refine, check)
                    best_us = min((us for us, _ in accurate), default=float("inf"))
                    times: list[float] = []
                    err, cut = _osqp_pass(
                        form,
                        form.new_solver(config),
                        ref_x,
                        times,
                        abort_us=min(osqp_give_up_us, 3 * best_us),
                    )
                    us = statistics.median(times)
                    search.append({**config.as_dict(), "max_abs_diff": err, "us_p50": us, "cut_short": cut})
                    if cut:
                        break
                    tried.append((err, config))
                    if err <= tolerance:
                        accurate.append((us, config))
                        break
    if accurate:
        # one pass is a noisy clock: the four fastest accurate configurations get a second pass
        # each, and the best of both passes decides (never to OSQP's disadvantage)
        finalists = sorted(accurate, key=lambda item: item[0])[:4]
        rescored = []
        for us, config in finalists:
            times = []
            _osqp_pass(forms[config.formulation], forms[config.formulation].new_solver(config), ref_x, times)
            rescored.append((min(us, statistics.median(times)), config))
        chosen = min(rescored, key=lambda item: item[0])[1]
    elif tried:
        chosen = min(tried, key=lambda item: item[0])[1]
    else:  # every pass cut short: time the loosest configuration anyway
        chosen = OSQPConfig(
            OSQP_FORMULATIONS[0], candidates[0], OSQP_POLISH_REFINE[0], OSQP_CHECK_TERMINATION[0]
        )
    form = forms[chosen.formulation]

    daqp_us: list[float] = []
    osqp_us: list[float] = []
    osqp_run_us: list[float] = []
    max_daqp = max_osqp = 0.0
    iterations: list[int] = []
    for _ in range(rounds):
        # as the controllers call it: QPSolver.solve with the tick's unscaled bounds, warm-started
        for pr, ref in zip(problems, ref_x, strict=True):
            start = time.perf_counter_ns()
            res = daqp.solve(pr.linear, pr.row_lower, pr.row_upper, pr.var_lower, pr.var_upper)
            daqp_us.append((time.perf_counter_ns() - start) * 1e-3)
            iterations.append(res.iterations)
            max_daqp = max(max_daqp, float(np.abs(res.x - ref).max()))
        # a fresh OSQP each round (set up untimed): every round repeats the accuracy-checked pass
        err, _ = _osqp_pass(form, form.new_solver(chosen), ref_x, osqp_us, osqp_run_us)
        max_osqp = max(max_osqp, err)
    default_us: list[float] = []
    scaled = forms["scaled"]
    max_default, _ = _osqp_pass(scaled, scaled.new_solver(None), ref_x, default_us)
    setup_us: list[float] = []
    with _stdout_silenced():
        for index in range(min(setup_per_tick_ticks, len(problems))):
            start = time.perf_counter_ns()
            form.new_solver(chosen, index).solve(raise_error=False)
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
        "osqp_us_p50": osqp_p50,
        "osqp_us_p99": _percentile(osqp_us, 99),
        "osqp_run_time_us_p50": statistics.median(osqp_run_us),
        "ratio_vs_osqp": osqp_p50 / qp_p50,
        "osqp_setup_per_tick_us_p50": setup_p50,
        "ratio_vs_osqp_setup_per_tick": setup_p50 / qp_p50,
        "quadprog_us_p50": statistics.median(quadprog_us),
        "max_abs_diff_daqp": max_daqp,
        "max_abs_diff_osqp": max_osqp,
        "tolerance": tolerance,
        "accuracy_ok": bool(max_daqp <= tolerance and max_osqp <= tolerance),
        "osqp_eps": chosen.eps,
        "osqp_config": chosen.as_dict(),
        "osqp_search": search,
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
            problems.append(letac_tick_qp(mpc, f, width, speed, marker))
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
