"""The MPC layer as the paper writes it for qpth (eq. 6): the reference formulation our closed-form
layer (:class:`letac.learning.mpc_layer.MPCLayer`) is tested and benchmarked against.

It builds the QP per forward as an authors'-style layer does: the stacked [f; v] prediction
S-bar, Q-bar = blkdiag(Q, ..., P Q), H = 2 (Q_a-bar + S-bar^T Q-bar S-bar), and passes it to
``qpth.qp.QPFunction`` (qpth is an optional dependency, imported at the first forward). qpth has
no unconstrained mode (an empty G fails), so it gets one inactive dummy row 0 a <= 1 (the
cheapest way; a loose box on a would only slow it down).
"""

from __future__ import annotations

import torch

from letac.learning.mpc_layer import MPCLayer

__all__ = ["QpthMPCLayer"]


class QpthMPCLayer(torch.nn.Module):
    """The same layer formulated for qpth, as in the paper's eq. 6 (the reference of the parity test
    and of ``letac bench mpc-layer``).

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
