"""The numpy MPC definition against direct simulation of the paper's equations, and the deployed
constrained controller against quadprog and (constraints inactive, K = 1) the training layer."""

from __future__ import annotations

import numpy as np
import pytest
import quadprog
from numpy.typing import NDArray

from letac.config import from_mapping
from letac.control.mpc_problem import (
    DeployedLeTacMPC,
    DeployedMPCConfig,
    LayerMPCConfig,
    embedding_scalars,
    horizon_maps,
    layer_hessian,
    layer_linear_term,
    solve_layer,
    trajectory_from_accels,
)
from letac.errors import ConfigError, InputError

FloatArray = NDArray[np.float64]


def simulate(
    a_f: FloatArray, f0: FloatArray, p0: float, v0: float, accels: FloatArray, dt: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Roll the paper's models forward: f_{k+1} = f_k + A_f v_k, [p; v]_{k+1} = A_g [p; v]_k + B_g a_k.

    Returns f_{0..N} (N+1, M), p_{0..N}, v_{0..N}.
    """
    n = accels.size
    f, p, v = [f0], [p0], [v0]
    for k in range(n):
        f.append(f[-1] + a_f * v[-1])
        p.append(p[-1] + dt * v[-1] + 0.5 * dt * dt * accels[k])
        v.append(v[-1] + dt * accels[k])
    return np.array(f), np.array(p), np.array(v)


def deployed_cost(
    cfg: LayerMPCConfig,
    dep: DeployedMPCConfig,
    a_f: FloatArray,
    l_f: FloatArray,
    f0: FloatArray,
    p0: float,
    v0: float,
    d: float,
    accels: FloatArray,
) -> float:
    """Paper eq. 8 evaluated literally (the layer cost of eq. 3 when K_v = K_a = 1, K_d = 0)."""
    q_f = np.tril(l_f) @ np.tril(l_f).T + cfg.eps * np.eye(a_f.size)
    f, _, v = simulate(a_f, f0, p0, v0, accels, cfg.dt_s)
    n = accels.size
    q_v, q_a, kd = dep.k_v * cfg.q_v, dep.k_a * cfg.q_a, dep.k_d
    cost = cfg.p_terminal * (f[n] @ q_f @ f[n] + q_v * (v[n] - kd * d) ** 2)
    for k in range(n):
        cost += f[k] @ q_f @ f[k] + q_v * (v[k] - kd * d) ** 2 + q_a * accels[k] ** 2
    return float(cost)


def random_params(rng: np.random.Generator, m: int) -> tuple[FloatArray, FloatArray]:
    return rng.normal(0.0, 0.3, m), np.tril(rng.normal(0.0, 0.3, (m, m)))


def test_maps_equal_the_recursion() -> None:
    rng = np.random.default_rng(0)
    maps = horizon_maps(9, 0.04, 5.0)
    a_f = rng.normal(size=3)
    accels = rng.normal(size=9) * 50.0
    f, p, v = simulate(a_f, np.zeros(3), 12.0, -3.0, accels, 0.04)
    widths, speeds = trajectory_from_accels(maps, 12.0, -3.0, accels)
    np.testing.assert_allclose(widths, p[1:], atol=1e-12)
    np.testing.assert_allclose(speeds, v[1:], atol=1e-12)
    travel = -3.0 * maps.steps + maps.travel_map @ accels  # s_k, so f_k = f_0 + A_f s_k
    np.testing.assert_allclose(f[1:], travel[:, None] * a_f[None, :], atol=1e-12)


def test_layer_qp_is_the_papers_cost() -> None:
    """1/2 a^T H a + g^T a differs from the literal eq. 3 cost by a constant, for any a."""
    rng = np.random.default_rng(1)
    cfg = LayerMPCConfig(embedding_dim=5, horizon=7)
    unit = DeployedMPCConfig(k_v=1.0, k_a=1.0, k_d=0.0)
    a_f, l_f = random_params(rng, 5)
    f0 = rng.normal(size=5)
    maps = horizon_maps(cfg.horizon, cfg.dt_s, cfg.p_terminal)
    alpha, beta, _ = embedding_scalars(a_f, l_f, f0, cfg.eps)
    h = layer_hessian(alpha, cfg.q_v, cfg.q_a, maps)
    g = layer_linear_term(alpha, beta, -2.0, cfg.q_v, maps)
    offsets = []
    for _ in range(5):
        a = rng.normal(size=7) * 30.0
        offsets.append(deployed_cost(cfg, unit, a_f, l_f, f0, 20.0, -2.0, 0.0, a) - (0.5 * a @ h @ a + g @ a))
    np.testing.assert_allclose(offsets, offsets[0], rtol=1e-9)


def test_deployed_qp_is_the_papers_eq_8_cost() -> None:
    rng = np.random.default_rng(2)
    cfg = LayerMPCConfig(embedding_dim=6, horizon=8)
    dep = DeployedMPCConfig(k_d=-0.03)
    a_f, l_f = random_params(rng, 6)
    mpc = DeployedLeTacMPC(cfg, dep, a_f, l_f)
    f0 = rng.normal(size=6)
    g = mpc.linear_term(f0, 3.0, 120.0)
    offsets = []
    for _ in range(5):
        a = rng.normal(size=8) * 30.0
        literal = deployed_cost(cfg, dep, a_f, l_f, f0, 20.0, 3.0, 120.0, a)
        offsets.append(literal - (0.5 * a @ mpc.hessian @ a + g @ a))
    np.testing.assert_allclose(offsets, offsets[0], rtol=1e-9)


def test_layer_solution_is_stationary() -> None:
    rng = np.random.default_rng(3)
    cfg = LayerMPCConfig()
    a_f, l_f = random_params(rng, 20)
    f = rng.normal(size=(4, 20))
    p, v = rng.uniform(10, 60, 4), rng.uniform(-5, 5, 4)
    widths = solve_layer(cfg, a_f, l_f, f, p, v)
    maps = horizon_maps(cfg.horizon, cfg.dt_s, cfg.p_terminal)
    alpha, beta, _ = embedding_scalars(a_f, l_f, f, cfg.eps)
    # recover a from widths: widths = p + k dt v + T a
    accels = np.linalg.solve(maps.width_map, (widths - p[:, None] - maps.dt_s * maps.steps * v[:, None]).T).T
    grad = accels @ layer_hessian(alpha, cfg.q_v, cfg.q_a, maps) + layer_linear_term(
        alpha, beta, v, cfg.q_v, maps
    )
    assert np.abs(grad).max() < 1e-9


def test_deployed_equals_layer_when_constraints_inactive_and_gains_one() -> None:
    """Parity of DESIGN.md rule 2: K_v = K_a = 1, K_d = 0, limits far away -> the layer's plan."""
    rng = np.random.default_rng(4)
    cfg = LayerMPCConfig()
    dep = DeployedMPCConfig(
        k_v=1.0,
        k_a=1.0,
        k_d=0.0,
        width_min_mm=-1e6,
        width_max_mm=1e6,
        speed_max_mm_s=1e6,
        accel_max_mm_s2=1e6,
    )
    a_f, l_f = random_params(rng, 20)
    mpc = DeployedLeTacMPC(cfg, dep, a_f, l_f)
    for _ in range(10):
        f = rng.normal(size=20)
        p, v, d = rng.uniform(10, 60), rng.uniform(-10, 10), rng.uniform(0, 200)
        sol = mpc.solve(f, p, v, d)
        assert sol.status == "optimal" and not sol.relaxed
        np.testing.assert_allclose(sol.widths_mm, solve_layer(cfg, a_f, l_f, f, p, v), rtol=0.0, atol=1e-9)


def quadprog_deployed(mpc: DeployedLeTacMPC, f: FloatArray, p: float, v: float, d: float) -> FloatArray:
    """The deployed QP handed to quadprog with constraint rows built by simulating unit impulses."""
    cfg, n = mpc.config, mpc.maps.horizon
    dt = mpc.maps.dt_s
    zero = np.zeros(n)
    _, p_free, v_free = simulate(np.zeros(1), np.zeros(1), p, v, zero, dt)
    rows_p, rows_v = np.zeros((n, n)), np.zeros((n, n))
    for i in range(n):
        _, pi, vi = simulate(np.zeros(1), np.zeros(1), 0.0, 0.0, np.eye(n)[i], dt)
        rows_p[:, i], rows_v[:, i] = pi[1:], vi[1:]
    free = np.concatenate([v_free[1:], p_free[1:]])  # response to a = 0
    lo, hi, relaxed = mpc.bounds(p, v)
    if relaxed:  # the loosened limits the controller promises (relative to its free response)
        lo, hi = lo.copy(), hi.copy()
    else:  # the paper's limits, written out here
        lo = np.concatenate([np.full(n, -cfg.speed_max_mm_s), np.full(n, cfg.width_min_mm)]) - free
        hi = np.concatenate([np.full(n, cfg.speed_max_mm_s), np.full(n, cfg.width_max_mm)]) - free
    rows = np.vstack([rows_v, rows_p])
    norms = np.linalg.norm(rows, axis=1)
    a_max = cfg.accel_max_mm_s2
    c = np.hstack([np.eye(n), -np.eye(n), (rows / norms[:, None]).T, -(rows / norms[:, None]).T])
    b = np.concatenate([-a_max * np.ones(n), -a_max * np.ones(n), lo / norms, -hi / norms])
    g = mpc.linear_term(f, v, d)
    return np.asarray(quadprog.solve_qp(mpc.hessian, -g, c, b, 0)[0])


@pytest.mark.parametrize("seed", range(8))
def test_deployed_equals_quadprog_and_respects_limits(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cfg = LayerMPCConfig()
    dep = DeployedMPCConfig()
    a_f, l_f = random_params(rng, 20)
    mpc = DeployedLeTacMPC(cfg, dep, a_f, l_f)
    active_seen = 0
    for _ in range(25):
        p_target = rng.uniform(5, 65)
        p, v, d = rng.uniform(0, 70), rng.uniform(-15, 15), rng.uniform(0, 200)
        f = rng.normal(0, 0.2, 20) + a_f * (p - p_target) / cfg.dt_s  # drives the plan towards p_target
        sol = mpc.solve(f, p, v, d)
        assert sol.status == "optimal"
        expected = quadprog_deployed(mpc, f, p, v, d)
        np.testing.assert_allclose(
            sol.accels_mm_s2, expected, rtol=0.0, atol=1e-8 * max(1.0, np.abs(expected).max())
        )
        assert np.all(np.abs(sol.accels_mm_s2) <= dep.accel_max_mm_s2 + 1e-9)
        if not sol.relaxed:
            assert np.all(sol.widths_mm >= dep.width_min_mm - 1e-9)
            assert np.all(sol.widths_mm <= dep.width_max_mm + 1e-9)
            assert np.all(np.abs(sol.speeds_mm_s) <= dep.speed_max_mm_s + 1e-9)
        active_seen += int(np.any(np.abs(np.abs(sol.accels_mm_s2) - dep.accel_max_mm_s2) < 1e-9))
        active_seen += int(np.any(np.abs(np.abs(sol.speeds_mm_s) - dep.speed_max_mm_s) < 1e-9))
    assert active_seen > 0  # the random states do exercise active constraints


def test_states_outside_the_limits_are_relaxed_and_brought_back() -> None:
    rng = np.random.default_rng(9)
    cfg = LayerMPCConfig()
    dep = DeployedMPCConfig()
    a_f, l_f = random_params(rng, 20)
    mpc = DeployedLeTacMPC(cfg, dep, a_f, l_f)
    for p, v in [(110.0, 0.0), (69.5, 15.0), (0.5, -15.0), (40.0, -40.0), (-3.0, 2.0)]:
        f = rng.normal(size=20)
        sol = mpc.solve(f, p, v, 0.0)
        assert sol.status == "optimal" and sol.relaxed
        assert np.all(np.abs(sol.accels_mm_s2) <= dep.accel_max_mm_s2 + 1e-9)
        expected = quadprog_deployed(mpc, f, p, v, 0.0)
        np.testing.assert_allclose(sol.accels_mm_s2, expected, atol=1e-8 * max(1.0, np.abs(expected).max()))
    wide = mpc.solve(rng.normal(size=20), 110.0, 0.0, 0.0)
    assert np.all(np.diff(wide.widths_mm) < 0)  # closes towards the limit as fast as allowed
    assert wide.speeds_mm_s.min() >= -dep.speed_max_mm_s - 1e-9


def test_marker_signal_tightens() -> None:
    rng = np.random.default_rng(6)
    cfg = LayerMPCConfig()
    a_f, l_f = random_params(rng, 20)
    mpc = DeployedLeTacMPC(cfg, DeployedMPCConfig(), a_f, l_f)
    f = rng.normal(0, 0.1, 20)
    calm = mpc.solve(f, 30.0, 0.0, 0.0)
    loaded = mpc.solve(f, 30.0, 0.0, 200.0)
    assert loaded.widths_mm[-1] < calm.widths_mm[-1]


def test_warm_start_equals_cold_start_over_ticks() -> None:
    rng = np.random.default_rng(7)
    cfg = LayerMPCConfig()
    a_f, l_f = random_params(rng, 20)
    warm = DeployedLeTacMPC(cfg, DeployedMPCConfig(warm_start=True), a_f, l_f)
    cold = DeployedLeTacMPC(cfg, DeployedMPCConfig(warm_start=False), a_f, l_f)
    p, v = 60.0, 0.0
    for _ in range(40):
        f = rng.normal(size=20) + a_f * (p - 25.0) / cfg.dt_s
        a, b = warm.solve(f, p, v, 50.0), cold.solve(f, p, v, 50.0)
        np.testing.assert_allclose(a.widths_mm, b.widths_mm, atol=1e-9)
        p, v = float(a.widths_mm[0]), float(a.speeds_mm_s[0])


def test_non_finite_inputs_are_input_errors() -> None:
    cfg = LayerMPCConfig(embedding_dim=3, horizon=4)
    mpc = DeployedLeTacMPC(cfg, DeployedMPCConfig(), np.ones(3), np.eye(3))
    with pytest.raises(InputError):
        mpc.solve(np.array([np.nan, 0.0, 0.0]), 30.0, 0.0, 0.0)
    with pytest.raises(InputError):
        mpc.solve(np.zeros(3), np.inf, 0.0, 0.0)
    with pytest.raises(InputError):
        DeployedLeTacMPC(cfg, DeployedMPCConfig(), np.ones(4), np.eye(3))


def test_configs_validate_and_load_from_mappings() -> None:
    assert from_mapping(LayerMPCConfig, {"horizon": 10}).horizon == 10
    with pytest.raises(ConfigError):
        LayerMPCConfig(q_a=0.0)
    with pytest.raises(ConfigError):
        DeployedMPCConfig(k_d=0.5)
    with pytest.raises(ConfigError):
        from_mapping(DeployedMPCConfig, {"k_x": 1.0})


def test_fuzzed_states_never_break_the_acceleration_limit() -> None:
    rng = np.random.default_rng(21)
    cfg = LayerMPCConfig()
    dep = DeployedMPCConfig()
    a_f, l_f = random_params(rng, 20)
    mpc = DeployedLeTacMPC(cfg, dep, a_f, l_f)
    statuses = set()
    for _ in range(300):
        f = rng.normal(0.0, 10.0 ** rng.uniform(-2, 3), 20)
        p, v = rng.uniform(-50.0, 200.0), rng.uniform(-100.0, 100.0)
        d = 10.0 ** rng.uniform(-1, 4)
        sol = mpc.solve(f, p, v, d)
        statuses.add(sol.status)
        assert np.all(np.isfinite(sol.widths_mm)) and np.all(np.isfinite(sol.speeds_mm_s))
        assert np.all(np.abs(sol.accels_mm_s2) <= dep.accel_max_mm_s2 + 1e-9)
        # the first planned step moves towards (or stays inside) the width and speed limits
        if p > dep.width_max_mm and v <= 0.0:
            assert sol.widths_mm[0] <= p + 1e-9
        if abs(v) > dep.speed_max_mm_s:
            assert abs(sol.speeds_mm_s[0]) < abs(v)
    assert statuses == {"optimal"}
