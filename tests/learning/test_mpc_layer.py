"""MPCLayer against an independent full-state KKT solve, finite differences and Theorem 1."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from numpy.typing import NDArray

from letac.control.mpc_problem import (
    LayerMPCConfig,
    embedding_scalars,
    horizon_maps,
    layer_hessian,
    layer_linear_term,
    solve_layer,
)
from letac.errors import InputError
from letac.learning.mpc_layer import MPCLayer


def kkt_reference_widths(
    config: LayerMPCConfig,
    a_f: NDArray[np.float64],
    l_f: NDArray[np.float64],
    f: NDArray[np.float64],
    width_mm: float,
    speed_mm_s: float,
) -> NDArray[np.float64]:
    """Solve paper eq. 3-4 with states as variables: z = [x_1..x_N, a_0..a_{N-1}], x = [f; p; v].

    Built from the paper's state-space form only (no shared code with the library): cost
    sum_k w_k x_k^T Qx x_k + Q_a |a|^2, dynamics as equality constraints, one dense KKT solve.
    """
    m, n, dt = config.embedding_dim, config.horizon, config.dt_s
    nx = m + 2
    lower = np.tril(l_f)
    q_f = lower @ lower.T + config.eps * np.eye(m)
    a_mat = np.eye(nx)
    a_mat[:m, m + 1] = a_f
    a_mat[m, m + 1] = dt
    b_vec = np.zeros(nx)
    b_vec[m] = 0.5 * dt * dt
    b_vec[m + 1] = dt
    q_x = np.zeros((nx, nx))
    q_x[:m, :m] = q_f
    q_x[m + 1, m + 1] = config.q_v
    nz = n * nx + n
    cost = np.zeros((nz, nz))
    for k in range(n):
        weight = config.p_terminal if k == n - 1 else 1.0
        cost[k * nx : (k + 1) * nx, k * nx : (k + 1) * nx] = 2.0 * weight * q_x
    cost[n * nx :, n * nx :] = 2.0 * config.q_a * np.eye(n)
    eq = np.zeros((n * nx, nz))
    rhs = np.zeros(n * nx)
    x0 = np.concatenate([f, [width_mm, speed_mm_s]])
    for k in range(n):
        eq[k * nx : (k + 1) * nx, k * nx : (k + 1) * nx] = np.eye(nx)
        eq[k * nx : (k + 1) * nx, n * nx + k] = -b_vec
        if k == 0:
            rhs[:nx] = a_mat @ x0
        else:
            eq[k * nx : (k + 1) * nx, (k - 1) * nx : k * nx] = -a_mat
    kkt = np.block([[cost, eq.T], [eq, np.zeros((n * nx, n * nx))]])
    sol = np.linalg.solve(kkt, np.concatenate([np.zeros(nz), rhs]))
    return sol[: n * nx].reshape(n, nx)[:, m]


def random_layer(
    rng: np.random.Generator, config: LayerMPCConfig, dtype: torch.dtype = torch.float64
) -> MPCLayer:
    layer = MPCLayer(config, dtype=dtype)
    m = config.embedding_dim
    with torch.no_grad():
        layer.a_f.copy_(torch.from_numpy(rng.normal(0.0, 1.0, m)))
        layer.l_f.copy_(torch.from_numpy(np.tril(rng.normal(0.0, 0.5, (m, m)))))
    return layer


def random_inputs(
    rng: np.random.Generator, batch: int, m: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    f = torch.from_numpy(rng.normal(0.0, 1.0, (batch, m)))
    p = torch.from_numpy(rng.uniform(5.0, 60.0, batch))
    v = torch.from_numpy(rng.uniform(-10.0, 10.0, batch))
    return f, p, v


@pytest.mark.parametrize("seed", range(6))
def test_layer_matches_independent_kkt_solve(seed: int) -> None:
    rng = np.random.default_rng(seed)
    config = LayerMPCConfig(
        embedding_dim=int(rng.integers(1, 12)),
        horizon=int(rng.integers(1, 20)),
        dt_s=float(rng.uniform(0.01, 0.1)),
        q_v=float(rng.uniform(0.5, 300.0)),
        q_a=float(rng.uniform(0.2, 3.0)),
        p_terminal=float(rng.uniform(1.0, 8.0)),
    )
    layer = random_layer(rng, config)
    f, p, v = random_inputs(rng, 5, config.embedding_dim)
    with torch.no_grad():
        out = layer(f, p, v).numpy()
    a_f, l_f = layer.a_f.detach().numpy(), layer.l_f.detach().numpy()
    for i in range(5):
        ref = kkt_reference_widths(config, a_f, l_f, f[i].numpy(), float(p[i]), float(v[i]))
        np.testing.assert_allclose(out[i], ref, rtol=0.0, atol=1e-9)


def test_layer_equals_numpy_definition_exactly() -> None:
    rng = np.random.default_rng(7)
    config = LayerMPCConfig()
    layer = random_layer(rng, config)
    f, p, v = random_inputs(rng, 9, config.embedding_dim)
    a_f, l_f = layer.a_f.detach().numpy(), layer.l_f.detach().numpy()
    with torch.no_grad():
        hessian, linear = layer.qp_terms(f, v)
        out = layer(f, p, v).numpy()
    maps = horizon_maps(config.horizon, config.dt_s, config.p_terminal)
    alpha, beta, _ = embedding_scalars(a_f, l_f, f.numpy(), config.eps)
    np.testing.assert_allclose(
        hessian.numpy(), layer_hessian(alpha, config.q_v, config.q_a, maps), rtol=1e-13
    )
    np.testing.assert_allclose(
        linear.numpy(), layer_linear_term(alpha, beta, v.numpy(), config.q_v, maps), rtol=1e-12, atol=1e-12
    )
    ref = solve_layer(config, a_f, l_f, f.numpy(), p.numpy(), v.numpy())
    np.testing.assert_allclose(out, ref, rtol=0.0, atol=1e-11)


def test_plan_is_consistent_with_forward_and_dynamics() -> None:
    rng = np.random.default_rng(3)
    config = LayerMPCConfig(embedding_dim=6, horizon=8)
    layer = random_layer(rng, config)
    f, p, v = random_inputs(rng, 4, 6)
    with torch.no_grad():
        widths, speeds, accels = layer.plan(f, p, v)
        np.testing.assert_allclose(widths.numpy(), layer(f, p, v).numpy(), atol=1e-12)
    dt = config.dt_s
    prev_p, prev_v = p.numpy().copy(), v.numpy().copy()
    for k in range(config.horizon):
        a = accels[:, k].numpy()
        next_p = prev_p + dt * prev_v + 0.5 * dt * dt * a
        next_v = prev_v + dt * a
        np.testing.assert_allclose(widths[:, k].numpy(), next_p, atol=1e-10)
        np.testing.assert_allclose(speeds[:, k].numpy(), next_v, atol=1e-10)
        prev_p, prev_v = next_p, next_v


def test_gradients_pass_gradcheck() -> None:
    rng = np.random.default_rng(11)
    config = LayerMPCConfig(embedding_dim=4, horizon=5)
    layer = random_layer(rng, config)
    f, p, v = random_inputs(rng, 3, 4)
    a_f = layer.a_f.detach().clone().requires_grad_(True)
    l_f = layer.l_f.detach().clone().requires_grad_(True)
    f.requires_grad_(True)
    p.requires_grad_(True)
    v.requires_grad_(True)

    def fn(
        a_f_: torch.Tensor, l_f_: torch.Tensor, f_: torch.Tensor, p_: torch.Tensor, v_: torch.Tensor
    ) -> torch.Tensor:
        out: torch.Tensor = torch.func.functional_call(layer, {"a_f": a_f_, "l_f": l_f_}, (f_, p_, v_))
        return out

    assert torch.autograd.gradcheck(fn, (a_f, l_f, f, p, v), eps=1e-6, atol=1e-6, rtol=1e-5)


def test_gradient_of_upper_triangle_is_zero_and_stays_lower_after_step() -> None:
    rng = np.random.default_rng(5)
    config = LayerMPCConfig(embedding_dim=6, horizon=6)
    layer = random_layer(rng, config)
    f, p, v = random_inputs(rng, 8, 6)
    optimiser = torch.optim.AdamW(layer.parameters(), lr=0.1, weight_decay=0.01)
    for _ in range(3):
        optimiser.zero_grad()
        loss = ((layer(f, p, v) - 20.0) ** 2).mean()
        loss.backward()
        assert layer.l_f.grad is not None
        assert torch.count_nonzero(torch.triu(layer.l_f.grad, diagonal=1)) == 0
        optimiser.step()
    assert torch.count_nonzero(torch.triu(layer.l_f.detach(), diagonal=1)) == 0


def test_batch_of_one_equals_batch_of_many() -> None:
    rng = np.random.default_rng(2)
    config = LayerMPCConfig()
    layer = random_layer(rng, config)
    f, p, v = random_inputs(rng, 16, config.embedding_dim)
    with torch.no_grad():
        many = layer(f, p, v)
        singles = torch.cat([layer(f[i : i + 1], p[i : i + 1], v[i : i + 1]) for i in range(16)])
    np.testing.assert_allclose(many.numpy(), singles.numpy(), rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("a_scale", [1e-8, 1.0, 1e6])
@pytest.mark.parametrize("l_scale", [1e-6, 1.0, 1e5])
@pytest.mark.parametrize("q_scale", [1e-4, 1.0, 1e4])
def test_theorem_1_spd_and_finite_for_extreme_scales(a_scale: float, l_scale: float, q_scale: float) -> None:
    rng = np.random.default_rng(1)
    config = LayerMPCConfig(q_v=200.0 * q_scale, q_a=1.0 * q_scale, p_terminal=5.0)
    layer = MPCLayer(config, dtype=torch.float64)
    m = config.embedding_dim
    with torch.no_grad():
        layer.a_f.copy_(torch.from_numpy(a_scale * rng.normal(size=m)))
        layer.l_f.copy_(torch.from_numpy(l_scale * np.tril(rng.normal(size=(m, m)))))
    f, p, v = random_inputs(rng, 4, m)
    f.requires_grad_(True)
    hessian, _ = layer.qp_terms(f, v)
    eig = np.linalg.eigvalsh(hessian.detach().numpy())
    assert eig.min() >= 2.0 * config.q_a * (1.0 - 1e-9) - 1e-9 * abs(eig.max())
    out = layer(f, p, v)
    out.sum().backward()
    assert torch.isfinite(out).all()
    assert f.grad is not None and torch.isfinite(f.grad).all()
    assert layer.a_f.grad is not None and torch.isfinite(layer.a_f.grad).all()
    # The optimum is exact even here: zero gradient of the cost at the solution, checked through the
    # numpy definition of the QP (relative to the size of the terms).
    a_f, l_f = layer.a_f.detach().numpy(), layer.l_f.detach().numpy()
    maps = horizon_maps(config.horizon, config.dt_s, config.p_terminal)
    alpha, beta, _ = embedding_scalars(a_f, l_f, f.detach().numpy(), config.eps)
    h_np = layer_hessian(alpha, config.q_v, config.q_a, maps)
    g_np = layer_linear_term(alpha, beta, v.numpy(), config.q_v, maps)
    with torch.no_grad():
        _, _, accels = layer.plan(f, p, v)
    residual = accels.numpy() @ h_np + g_np
    size = np.abs(accels.numpy()) @ np.abs(h_np) + np.abs(g_np)
    assert np.all(np.abs(residual) <= 1e-9 * size + 1e-300)


def test_float32_close_to_float64() -> None:
    rng = np.random.default_rng(4)
    config = LayerMPCConfig()
    layer64 = random_layer(rng, config)
    layer32 = MPCLayer(config)
    layer32.load_state_dict({k: v.float() for k, v in layer64.state_dict().items()})
    f, p, v = random_inputs(rng, 32, config.embedding_dim)
    with torch.no_grad():
        out64 = layer64(f, p, v).numpy()
        out32 = layer32(f.float(), p.float(), v.float()).numpy()
    assert out32.dtype == np.float32
    np.testing.assert_allclose(out32, out64, rtol=0.0, atol=1e-3)


def test_state_dict_holds_only_learned_parameters() -> None:
    layer = MPCLayer(LayerMPCConfig(embedding_dim=3, horizon=4))
    assert set(layer.state_dict()) == {"a_f", "l_f"}


def test_bad_shapes_are_input_errors() -> None:
    layer = MPCLayer(LayerMPCConfig(embedding_dim=3, horizon=4))
    with pytest.raises(InputError):
        layer(torch.zeros(2, 4), torch.zeros(2), torch.zeros(2))
    with pytest.raises(InputError):
        layer(torch.zeros(2, 3), torch.zeros(3), torch.zeros(2))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_matches_cpu() -> None:
    rng = np.random.default_rng(8)
    layer = random_layer(rng, LayerMPCConfig())
    f, p, v = random_inputs(rng, 16, 20)
    with torch.no_grad():
        cpu = layer(f, p, v).numpy()
        gpu = layer.cuda()(f.cuda(), p.cuda(), v.cuda()).cpu().numpy()
    np.testing.assert_allclose(gpu, cpu, rtol=0.0, atol=1e-10)


def test_torch_layer_equals_deployed_controller_with_unit_gains_and_far_limits() -> None:
    """DESIGN.md rule 2, torch side: the trained layer and the real-time QP plan the same widths."""
    from letac.control.mpc_problem import DeployedLeTacMPC, DeployedMPCConfig

    rng = np.random.default_rng(12)
    config = LayerMPCConfig()
    layer = random_layer(rng, config)
    far = DeployedMPCConfig(
        k_v=1.0,
        k_a=1.0,
        k_d=0.0,
        width_min_mm=-1e6,
        width_max_mm=1e6,
        speed_max_mm_s=1e6,
        accel_max_mm_s2=1e6,
    )
    mpc = DeployedLeTacMPC(config, far, layer.a_f.detach().numpy(), layer.l_f.detach().numpy())
    f, p, v = random_inputs(rng, 6, config.embedding_dim)
    with torch.no_grad():
        out = layer(f, p, v).numpy()
    for i in range(6):
        sol = mpc.solve(f[i].numpy(), float(p[i]), float(v[i]), 0.0)
        assert sol.status == "optimal"
        np.testing.assert_allclose(sol.widths_mm, out[i], rtol=0.0, atol=1e-9)


def test_qpth_formulation_of_the_benchmark_solves_the_same_problem() -> None:
    pytest.importorskip("qpth", reason="qpth, the bench baseline, is installed by make venv (--no-deps)")
    from letac.learning.qpth_layer import QpthMPCLayer

    rng = np.random.default_rng(13)
    config = LayerMPCConfig(embedding_dim=6, horizon=6)
    layer = random_layer(rng, config)
    f, p, v = random_inputs(rng, 4, 6)
    with torch.no_grad():
        ours = layer(f, p, v).numpy()
        theirs = QpthMPCLayer(layer)(f, p, v).numpy()
    np.testing.assert_allclose(theirs, ours, atol=1e-4)


def test_constants_are_exact_in_the_layers_dtype_and_follow_to() -> None:
    """Buffers built from the float64 sources in the dtype asked for; .to() moves them with the
    parameters (no private torch hook)."""
    config = LayerMPCConfig(embedding_dim=4, horizon=6)
    maps = horizon_maps(config.horizon, config.dt_s, config.p_terminal)
    layer = MPCLayer(config, dtype=torch.float64)
    assert layer.width_map.dtype == torch.float64
    np.testing.assert_array_equal(layer.width_map.numpy(), maps.width_map)
    np.testing.assert_array_equal(layer.travel_gram2.numpy(), 2.0 * maps.travel_gram)
    single = layer.to(torch.float32)
    assert single.width_map.dtype == single.a_f.dtype == torch.float32
    np.testing.assert_array_equal(single.width_map.numpy(), maps.width_map.astype(np.float32))
