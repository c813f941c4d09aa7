"""QPSolver (DAQP + row scaling + warm start) against quadprog called directly; MPC condensing
against an independent full-state KKT solve."""

from __future__ import annotations

import numpy as np
import pytest
import quadprog
from numpy.typing import NDArray

from letac.control.condensing import condense_linear_mpc
from letac.control.qp import QPSolver, solve_box_qp
from letac.errors import InputError

FloatArray = NDArray[np.float64]


def quadprog_reference(
    hessian: FloatArray,
    linear: FloatArray,
    rows: FloatArray,
    row_lower: FloatArray,
    row_upper: FloatArray,
    var_lower: FloatArray,
    var_upper: FloatArray,
) -> FloatArray:
    """quadprog on the problem written out independently of QPSolver (rows scaled to unit norm here
    too: quadprog itself reports badly scaled, nearly degenerate rows as inconsistent)."""
    n = hessian.shape[0]
    norms = np.linalg.norm(rows, axis=1)
    rows, row_lower, row_upper = rows / norms[:, None], row_lower / norms, row_upper / norms
    c = np.hstack([np.eye(n), -np.eye(n), rows.T, -rows.T])
    b = np.concatenate([var_lower, -var_upper, row_lower, -row_upper])
    keep = np.isfinite(b)
    return np.asarray(quadprog.solve_qp(hessian, -linear, c[:, keep], b[keep], 0)[0])


def random_feasible_problem(
    rng: np.random.Generator,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    n = int(rng.integers(2, 20))
    m = int(rng.integers(0, 2 * n))
    root = rng.normal(size=(n, n))
    hessian = root @ root.T + 0.1 * np.eye(n)
    rows = rng.normal(size=(m, n)) * rng.choice([1e-3, 1.0, 30.0], size=(m, 1))  # badly scaled rows
    interior = rng.normal(size=n)  # a feasible point; bounds hug it so many constraints are active
    # At most n // 2 rows pass through the interior point (more would make the problem degenerate).
    slack_lo = rng.choice([0.05, 1.0, np.inf], size=m)
    slack_hi = rng.choice([0.05, 1.0, np.inf], size=m)
    tight = rng.permutation(m)[: n // 2]
    slack_lo[tight[::2]] = 0.0
    slack_hi[tight[1::2]] = 0.0
    row_value = rows @ interior
    row_lower = row_value - slack_lo * np.abs(row_value).clip(1e-3)
    row_upper = row_value + slack_hi * np.abs(row_value).clip(1e-3)
    var_lower = interior - rng.choice([0.01, 0.5, np.inf], size=n)
    var_upper = interior + rng.choice([0.01, 0.5, np.inf], size=n)
    linear = rng.normal(size=n) * 10.0
    return hessian, linear, rows, row_lower, row_upper, var_lower, var_upper


@pytest.mark.parametrize("seed", range(40))
def test_daqp_equals_quadprog_and_satisfies_bounds(seed: int) -> None:
    rng = np.random.default_rng(seed)
    hessian, linear, rows, row_lower, row_upper, var_lower, var_upper = random_feasible_problem(rng)
    result = QPSolver(hessian, rows).solve(linear, row_lower, row_upper, var_lower, var_upper)
    assert result.status == "optimal"
    ref = quadprog_reference(hessian, linear, rows, row_lower, row_upper, var_lower, var_upper)
    np.testing.assert_allclose(result.x, ref, rtol=0.0, atol=1e-8 * max(1.0, np.abs(ref).max()))
    norms = np.linalg.norm(rows, axis=1)
    assert np.all(rows @ result.x >= row_lower - 1e-9 * norms)
    assert np.all(rows @ result.x <= row_upper + 1e-9 * norms)
    assert np.all(result.x >= var_lower - 1e-9) and np.all(result.x <= var_upper + 1e-9)
    objective = 0.5 * result.x @ hessian @ result.x + linear @ result.x
    assert result.objective == pytest.approx(objective, rel=1e-9, abs=1e-9)


def test_reset_is_a_cold_start() -> None:
    rng = np.random.default_rng(11)
    hessian, linear, rows, row_lower, row_upper, var_lower, var_upper = random_feasible_problem(rng)
    solver = QPSolver(hessian, rows)
    first = solver.solve(linear, row_lower, row_upper, var_lower, var_upper)
    solver.solve(linear * -3.0, row_lower, row_upper, var_lower, var_upper)
    solver.reset()
    again = solver.solve(linear, row_lower, row_upper, var_lower, var_upper)
    assert again.iterations == first.iterations
    np.testing.assert_array_equal(again.x, first.x)


def test_warm_start_gives_the_cold_start_solutions() -> None:
    rng = np.random.default_rng(99)
    hessian, linear, rows, row_lower, row_upper, var_lower, var_upper = random_feasible_problem(rng)
    warm = QPSolver(hessian, rows, warm_start=True)
    cold = QPSolver(hessian, rows, warm_start=False)
    for _ in range(30):
        g = linear + rng.normal(size=linear.size)
        a = warm.solve(g, row_lower, row_upper, var_lower, var_upper)
        b = cold.solve(g, row_lower, row_upper, var_lower, var_upper)
        assert a.status == b.status == "optimal"
        np.testing.assert_allclose(a.x, b.x, rtol=0.0, atol=1e-9 * max(1.0, np.abs(b.x).max()))


def test_quadprog_path_and_one_off_function_agree() -> None:
    rng = np.random.default_rng(5)
    hessian, linear, rows, row_lower, row_upper, var_lower, var_upper = random_feasible_problem(rng)
    a = solve_box_qp(hessian, linear, rows, row_lower, row_upper, var_lower, var_upper)
    b = solve_box_qp(hessian, linear, rows, row_lower, row_upper, var_lower, var_upper, solver="quadprog")
    assert (a.solver, b.solver) == ("daqp", "quadprog")
    np.testing.assert_allclose(a.x, b.x, atol=1e-8 * max(1.0, np.abs(b.x).max()))


def test_infeasible_problem_reports_status_and_nan() -> None:
    hessian = np.eye(2)
    rows = np.array([[1.0, 1.0]])
    result = QPSolver(hessian, rows).solve(
        np.zeros(2), np.array([5.0]), np.array([6.0]), -np.ones(2), np.ones(2)
    )
    assert result.status == "infeasible"
    assert np.all(np.isnan(result.x))


def test_fallback_to_quadprog_when_daqp_fails() -> None:
    hessian = np.eye(3)
    rows = np.ones((1, 3))
    solver = QPSolver(hessian, rows, warm_start=True, iter_limit=0)
    result = solver.solve(
        np.array([5.0, 5.0, 5.0]), np.array([-1.0]), np.array([1.0]), -np.ones(3), np.ones(3)
    )
    assert result.status == "optimal" and result.solver == "quadprog"
    np.testing.assert_allclose(result.x, -np.ones(3) / 3.0, atol=1e-12)


def test_zero_row_is_refused() -> None:
    with pytest.raises(InputError):
        QPSolver(np.eye(2), np.zeros((1, 2)))


def full_state_mpc_reference(
    a: FloatArray,
    b: FloatArray,
    c: FloatArray,
    q_y: FloatArray,
    r_u: FloatArray,
    horizon: int,
    terminal: float,
    x0: FloatArray,
    ref: FloatArray,
) -> FloatArray:
    """Unconstrained MPC with states as variables (dense KKT), independent of the condensing code."""
    nx, nu = b.shape
    nz = horizon * (nx + nu)
    cost = np.zeros((nz, nz))
    lin = np.zeros(nz)
    for k in range(horizon):
        w = terminal if k == horizon - 1 else 1.0
        sl = slice(k * nx, (k + 1) * nx)
        cost[sl, sl] = 2.0 * w * c.T @ q_y @ c
        lin[sl] = -2.0 * w * c.T @ q_y @ ref
        ul = slice(horizon * nx + k * nu, horizon * nx + (k + 1) * nu)
        cost[ul, ul] = 2.0 * r_u
    eq = np.zeros((horizon * nx, nz))
    rhs = np.zeros(horizon * nx)
    for k in range(horizon):
        eq[k * nx : (k + 1) * nx, k * nx : (k + 1) * nx] = np.eye(nx)
        eq[k * nx : (k + 1) * nx, horizon * nx + k * nu : horizon * nx + (k + 1) * nu] = -b
        if k == 0:
            rhs[:nx] = a @ x0
        else:
            eq[k * nx : (k + 1) * nx, (k - 1) * nx : k * nx] = -a
    kkt = np.block([[cost, eq.T], [eq, np.zeros((horizon * nx, horizon * nx))]])
    sol = np.linalg.solve(kkt, np.concatenate([-lin, rhs]))
    return sol[horizon * nx : nz]


def model_mpc_matrices() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The paper's model-based MPC: x = [c, p, v], c_{n+1} = c_n - K_c v_n dt, y = [c, 0, v]."""
    dt, k_c, q_c, q_d, q_v = 1.0 / 60.0, 36000.0, 36.0, 2.0, 1.0
    a = np.array([[1.0, 0.0, -k_c * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    b = np.array([[0.0], [0.5 * dt * dt], [dt]])
    c = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # -d enters via the reference
    q = np.array([[q_c, q_d * q_c, 0.0], [q_d * q_c, q_d**2 * q_c, 0.0], [0.0, 0.0, q_v]])
    return a, b, c, q


def test_condensed_mpc_equals_full_state_kkt() -> None:
    rng = np.random.default_rng(0)
    for _ in range(5):
        nx, nu, ny, n = (
            int(rng.integers(1, 5)),
            int(rng.integers(1, 3)),
            int(rng.integers(1, 4)),
            int(rng.integers(1, 12)),
        )
        a = np.eye(nx) + 0.1 * rng.normal(size=(nx, nx))
        b = rng.normal(size=(nx, nu))
        c = rng.normal(size=(ny, nx))
        root = rng.normal(size=(ny, ny))
        q = root @ root.T
        r = np.eye(nu) * rng.uniform(0.1, 2.0)
        x0, ref = rng.normal(size=nx), rng.normal(size=ny)
        cond = condense_linear_mpc(a, b, c, q, r, n, terminal_factor=3.0)
        u = np.linalg.solve(cond.hessian, -cond.linear_term(x0, ref))
        np.testing.assert_allclose(u, full_state_mpc_reference(a, b, c, q, r, n, 3.0, x0, ref), atol=1e-9)
    a, b, c, q = model_mpc_matrices()
    cond = condense_linear_mpc(a, b, c, q, np.eye(1), 10, terminal_factor=5.0)
    x0, ref = np.array([400.0, 30.0, -2.0]), np.array([900.0, 50.0, 0.0])
    u = np.linalg.solve(cond.hessian, -cond.linear_term(x0, ref))
    np.testing.assert_allclose(
        u, full_state_mpc_reference(a, b, c, q, np.eye(1), 10, 5.0, x0, ref), rtol=1e-9, atol=1e-9
    )


def test_condensed_mpc_constraints_hold_and_match_quadprog() -> None:
    a, b, c, q = model_mpc_matrices()
    cond = condense_linear_mpc(
        a,
        b,
        c,
        q,
        np.eye(1),
        10,
        terminal_factor=5.0,
        input_lower=-100.0,
        input_upper=100.0,
        state_lower=np.array([-np.inf, 0.0, -15.0]),
        state_upper=np.array([np.inf, 70.0, 15.0]),
    )
    assert cond.rows.shape == (20, 10)
    solver = cond.solver()
    rng = np.random.default_rng(1)
    for _ in range(20):
        x0 = np.array([rng.uniform(0, 1500), rng.uniform(1, 69), rng.uniform(-14, 14)])
        ref = np.array([900.0, rng.uniform(0, 100), 0.0])
        g = cond.linear_term(x0, ref)
        lo, hi = cond.row_bounds(x0)
        result = solver.solve(g, lo, hi, cond.input_lower, cond.input_upper)
        assert result.status == "optimal"
        expected = quadprog_reference(cond.hessian, g, cond.rows, lo, hi, cond.input_lower, cond.input_upper)
        np.testing.assert_allclose(result.x, expected, atol=1e-8 * max(1.0, np.abs(expected).max()))
        states = cond.predict(x0, result.x)
        assert np.all(states[:, 1] >= -1e-9) and np.all(states[:, 1] <= 70 + 1e-9)
        assert np.all(np.abs(states[:, 2]) <= 15 + 1e-9)
        assert np.all(np.abs(result.x) <= 100 + 1e-9)
        # predict() is the plain recursion x_{k+1} = A x_k + B u_k
        x = x0.copy()
        for k in range(10):
            x = a @ x + b[:, 0] * result.x[k]
            np.testing.assert_allclose(states[k], x, rtol=1e-12, atol=1e-9)


def test_problems_without_rows_or_without_any_bounds() -> None:
    """m = 0 (no rows, no simple bounds) and rows-free box QPs: closed-form minimisers."""
    hessian = np.diag([2.0, 4.0])
    linear = np.array([2.0, -4.0])
    free = QPSolver(hessian, np.zeros((0, 2)), simple_bounds=False)
    result = free.solve(linear, np.zeros(0), np.zeros(0))
    assert result.status == "optimal"
    np.testing.assert_allclose(result.x, -linear / np.diag(hessian), atol=1e-12)
    box = QPSolver(hessian, np.zeros((0, 2)), simple_bounds=True)
    result = box.solve(linear, np.zeros(0), np.zeros(0), np.full(2, -0.5), np.full(2, 0.5))
    np.testing.assert_allclose(result.x, [-0.5, 0.5], atol=1e-12)


def test_a_failed_tick_does_not_leak_into_the_next() -> None:
    """A tick with crossed bounds fails (DAQP refuses the update, quadprog finds it inconsistent);
    the next tick is solved from a cold start, equal to a fresh solver's answer, and results do not
    alias the solver's memory."""
    rng = np.random.default_rng(21)
    hessian, linear, rows, row_lower, row_upper, var_lower, var_upper = random_feasible_problem(rng)
    while rows.shape[0] == 0:
        hessian, linear, rows, row_lower, row_upper, var_lower, var_upper = random_feasible_problem(rng)
    solver = QPSolver(hessian, rows)
    first = solver.solve(linear, row_lower, row_upper, var_lower, var_upper)
    kept = first.x.copy()
    lo, hi = row_lower.copy(), row_upper.copy()
    lo[0], hi[0] = hi[0] + 1.0, hi[0]
    bad = solver.solve(linear, lo, hi, var_lower, var_upper)
    assert bad.status == "infeasible" and np.all(np.isnan(bad.x))
    g = linear + rng.normal(size=linear.size)
    after = solver.solve(g, row_lower, row_upper, var_lower, var_upper)
    fresh = QPSolver(hessian, rows).solve(g, row_lower, row_upper, var_lower, var_upper)
    assert after.status == "optimal" and after.iterations == fresh.iterations
    np.testing.assert_array_equal(after.x, fresh.x)
    np.testing.assert_array_equal(first.x, kept)
