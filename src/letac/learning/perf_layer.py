"""Benchmark of the MPC layer: our closed-form solve vs qpth's QPFunction (the authors' approach).

Both solve the same problem (paper eq. 3-4, M = 20, N = 15, float32, CPU) with the same parameters
and inputs, forward plus backward of a loss, in the same process, in interleaved rounds so machine
load hits both alike. The qpth side builds the QP as the paper writes it (eq. 6: the stacked
[f; v] prediction S-bar, Q-bar = blkdiag(Q, ..., P Q), H = 2 (Q_a-bar + S-bar^T Q-bar S-bar)) per
forward, as an authors'-style layer does, and passes it to ``qpth.qp.QPFunction``. qpth has no
unconstrained mode (an empty G fails), so it gets one inactive dummy row 0 a <= 1 (the cheapest
way; a loose box on a would only slow it down).
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np
import torch

from letac.control.mpc_problem import LayerMPCConfig
from letac.errors import ConfigError
from letac.learning.mpc_layer import MPCLayer

__all__ = ["QpthMPCLayer", "benchmark_mpc_layer"]


class QpthMPCLayer(torch.nn.Module):
    """The same layer formulated for qpth, as in the paper's eq. 6 (reference for the benchmark).

    Shares ``a_f`` and ``l_f`` with the :class:`MPCLayer` it is built from.
    """

    def __init__(self, layer: MPCLayer) -> None:
        super().__init__()
        self.layer = layer
        cfg = layer.config
        self.config = cfg
        n = cfg.horizon
        dtype = layer.a_f.dtype
        self.register_buffer("dummy_g", torch.zeros(1, n, dtype=dtype), persistent=False)
        self.register_buffer("dummy_h", torch.ones(1, dtype=dtype), persistent=False)

    def forward(self, f: torch.Tensor, p: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        """Predicted widths (B, N) mm, solved by qpth's batched interior-point method."""
        from qpth.qp import QPFunction

        cfg = self.config
        m, n, dt = cfg.embedding_dim, cfg.horizon, cfg.dt_s
        layer = self.layer
        dtype, device = layer.a_f.dtype, layer.a_f.device
        lower = layer.l_f * layer.lower_mask
        q_f = lower @ lower.T + cfg.eps * torch.eye(m, dtype=dtype, device=device)
        # state z = [f; v]: A = [[I, A_f], [0, 1]], B = [0; dt]
        a_mat = torch.eye(m + 1, dtype=dtype, device=device)
        a_mat = a_mat + torch.cat(
            [
                torch.cat([torch.zeros(m, m, dtype=dtype, device=device), layer.a_f[:, None]], 1),
                torch.zeros(1, m + 1, dtype=dtype, device=device),
            ],
            0,
        )
        b_vec = torch.zeros(m + 1, 1, dtype=dtype, device=device)
        b_vec[m, 0] = dt
        powers = [torch.eye(m + 1, dtype=dtype, device=device)]
        for _ in range(n):
            powers.append(a_mat @ powers[-1])
        s_bar = torch.zeros(n * (m + 1), n, dtype=dtype, device=device)
        for row in range(n):
            for col in range(row + 1):
                s_bar[row * (m + 1) : (row + 1) * (m + 1), col : col + 1] = powers[row - col] @ b_vec
        t_bar = torch.cat(powers[1:], 0)  # free response [A; A^2; ...; A^N]
        q_blk = torch.block_diag(q_f, torch.tensor([[cfg.q_v]], dtype=dtype, device=device))
        q_bar = torch.block_diag(*([q_blk] * (n - 1) + [cfg.p_terminal * q_blk]))
        hessian = 2.0 * (cfg.q_a * torch.eye(n, dtype=dtype, device=device) + s_bar.T @ q_bar @ s_bar)
        z0 = torch.cat([f, v[:, None]], 1)  # (B, M+1)
        linear = 2.0 * (z0 @ t_bar.T) @ q_bar @ s_bar  # (B, N)
        empty = torch.empty(0, dtype=dtype, device=device)
        accels = QPFunction(verbose=-1)(hessian, linear, self.dummy_g, self.dummy_h, empty, empty)
        return p[:, None] + v[:, None] * layer.step_times_s + accels @ layer.width_map.T


def _loss(widths: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The paper's loss shape: L2 over the horizon plus 3 x L2 of the terminal width."""
    return ((widths - target[:, None]) ** 2).mean() + 3.0 * ((widths[:, -1] - target) ** 2).mean()


def _time_fwd_bwd(
    module: torch.nn.Module,
    params: list[torch.Tensor],
    f: torch.Tensor,
    p: torch.Tensor,
    v: torch.Tensor,
    target: torch.Tensor,
    count: int,
) -> list[float]:
    samples = []
    for _ in range(count):
        for t in [*params, f]:
            t.grad = None
        start = time.perf_counter_ns()
        loss = _loss(module(f, p, v), target)
        loss.backward()
        samples.append((time.perf_counter_ns() - start) * 1e-6)
    return samples


def _p99(samples: list[float]) -> float:
    return float(np.percentile(np.asarray(samples), 99))


def benchmark_mpc_layer(
    *,
    batch_sizes: tuple[int, ...] = (32, 256),
    rounds: int = 5,
    ours_per_round: int = 100,
    qpth_per_round: int = 6,
    with_qpth: bool = True,
    threads: int = 1,
    seed: int = 0,
) -> dict[str, Any]:
    """Median/p99 forward+backward times (ms) of our layer and of qpth on the same problems.

    Keys: ``fwd_bwd_ms_b{B}``, ``fwd_bwd_ms_p99_b{B}`` (ours), ``qpth_fwd_bwd_ms_b{B}``,
    ``qpth_fwd_bwd_ms_p99_b{B}``, ``ratio_vs_qpth_b{B}`` (qpth median / ours),
    ``parity_max_abs_mm_b{B}`` (max |ours - qpth| of the predicted widths, float32), plus the setup.
    """
    if rounds < 1 or ours_per_round < 1 or qpth_per_round < 1 or threads < 1:
        raise ConfigError("benchmark_mpc_layer: rounds, counts and threads must be >= 1")
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        torch.manual_seed(seed)
        rng = np.random.default_rng(seed)
        config = LayerMPCConfig()
        m = config.embedding_dim
        layer = MPCLayer(config).float()
        with torch.no_grad():
            layer.a_f.copy_(torch.from_numpy(rng.normal(0.0, 0.3, m)))
            layer.l_f.copy_(torch.from_numpy(np.tril(rng.normal(0.0, 0.3, (m, m)))))
        qpth_layer = QpthMPCLayer(layer)
        params: list[torch.Tensor] = [layer.a_f, layer.l_f]
        out: dict[str, Any] = {
            "embedding_dim": m,
            "horizon": config.horizon,
            "dtype": "float32",
            "device": "cpu",
            "threads": threads,
            "torch": torch.__version__,
            "rounds": rounds,
        }
        for batch in batch_sizes:
            f = torch.from_numpy(rng.normal(0.0, 1.0, (batch, m)).astype(np.float32)).requires_grad_(True)
            p = torch.from_numpy(rng.uniform(10.0, 60.0, batch).astype(np.float32))
            v = torch.from_numpy(rng.uniform(-5.0, 5.0, batch).astype(np.float32))
            target = torch.from_numpy(rng.uniform(15.0, 40.0, batch).astype(np.float32))
            _time_fwd_bwd(layer, params, f, p, v, target, 20)  # warm-up
            ours: list[float] = []
            theirs: list[float] = []
            if with_qpth:
                _time_fwd_bwd(qpth_layer, params, f, p, v, target, 1)
            for _ in range(rounds):
                ours += _time_fwd_bwd(layer, params, f, p, v, target, ours_per_round)
                if with_qpth:
                    theirs += _time_fwd_bwd(qpth_layer, params, f, p, v, target, qpth_per_round)
            out[f"fwd_bwd_ms_b{batch}"] = statistics.median(ours)
            out[f"fwd_bwd_ms_p99_b{batch}"] = _p99(ours)
            if with_qpth:
                out[f"qpth_fwd_bwd_ms_b{batch}"] = statistics.median(theirs)
                out[f"qpth_fwd_bwd_ms_p99_b{batch}"] = _p99(theirs)
                out[f"ratio_vs_qpth_b{batch}"] = statistics.median(theirs) / statistics.median(ours)
                with torch.no_grad():
                    diff = (layer(f, p, v) - qpth_layer(f, p, v)).abs().max()
                out[f"parity_max_abs_mm_b{batch}"] = float(diff)
        return out
    finally:
        torch.set_num_threads(previous_threads)
