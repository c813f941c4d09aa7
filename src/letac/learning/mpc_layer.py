"""The differentiable MPC layer of LeTac-MPC (paper Sec. III-B, eq. 3-4), solved exactly in closed form.

The problem is defined once in :mod:`letac.control.mpc_problem` (numpy); this module re-expresses the
same H and g in torch (from the same prediction maps, registered as buffers) so autograd can
differentiate through them, and tests tie the two together.

Symbol table (paper -> code -> unit): f_n -> ``f`` (B, M) embedding; p_n -> ``p`` (B,) mm;
v_n -> ``v`` (B,) mm/s; A_f -> ``a_f`` (M,); L_f -> ``l_f`` (M, M), only its lower triangle is used
and kept (masked); Q_f = L_f L_f^T + eps I; alpha = A_f^T Q_f A_f; beta = A_f^T Q_f f_n;
Q_v, Q_a, P -> ``q_v``, ``q_a``, ``p_terminal``; a* -> accelerations (B, N) mm/s^2; p* -> widths
(B, N) mm.

Why closed form: v is scalar, so the cost depends on the learned parameters only through alpha
(shared by the batch) and beta (one number per sample). The (N, N) Hessian
H = 2 (Q_a I + alpha S_s^T W S_s + Q_v S_v^T W S_v) is SPD for any A_f, L_f (Theorem 1: H >= 2 Q_a I),
so one Cholesky factorisation and one triangular solve with all B right-hand sides give the exact
optimum (tested from tiny to huge parameter scales); autograd differentiates
through ``torch.linalg.cholesky`` and ``torch.cholesky_solve``.
"""

from __future__ import annotations

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from letac.control.mpc_problem import LayerMPCConfig, horizon_maps
from letac.errors import InputError

__all__ = ["MPCLayer"]


class MPCLayer(nn.Module):
    """Unconstrained LeTac MPC layer: (f, p, v) -> predicted widths p*_{n+1..n+N} (mm).

    Learnable: ``a_f`` (M,) and ``l_f`` (M, M), lower-triangular: every use multiplies by a lower
    mask, so the strict upper triangle gets a zero gradient and, starting at zero, stays zero under
    SGD/Adam/AdamW; :meth:`project_parameters` re-zeroes it if anything else writes there.
    ``dtype``/``device`` make parameters and constant buffers in that dtype and on that device
    (the constants straight from their float64 sources: build a float64 layer with
    ``dtype=torch.float64``, since ``.double()`` of a float32 layer keeps float32-rounded
    constants); ``.to()`` moves both; inputs are cast to the parameters' dtype. Works in float32
    and float64 on CPU and CUDA.
    """

    a_f: nn.Parameter
    l_f: nn.Parameter
    lower_mask: torch.Tensor
    width_map: torch.Tensor
    speed_map: torch.Tensor
    step_times_s: torch.Tensor
    hessian_const: torch.Tensor
    travel_gram2: torch.Tensor
    neg_beta_coef: torch.Tensor
    neg_alpha_speed_coef: torch.Tensor
    neg_speed_coef: torch.Tensor
    free_map: torch.Tensor

    def __init__(
        self,
        config: LayerMPCConfig | None = None,
        *,
        dtype: torch.dtype | None = None,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__()
        self.config = config if config is not None else LayerMPCConfig()
        m, n = self.config.embedding_dim, self.config.horizon
        maps = horizon_maps(n, self.config.dt_s, self.config.p_terminal)
        self.a_f = nn.Parameter(torch.empty(m, dtype=dtype, device=device))
        self.l_f = nn.Parameter(torch.empty(m, m, dtype=dtype, device=device))
        constants: dict[str, NDArray[np.float64]] = {
            "lower_mask": np.tril(np.ones((m, m))),
            "width_map": maps.width_map,
            "speed_map": maps.speed_map,
            "step_times_s": maps.dt_s * maps.steps,
            # H = hessian_const + alpha * travel_gram2; -g^T = coef @ [beta; v] (see _qp_t)
            "hessian_const": 2.0 * (self.config.q_a * np.eye(n) + self.config.q_v * maps.speed_gram),
            "travel_gram2": 2.0 * maps.travel_gram,
            "neg_beta_coef": -2.0 * maps.travel_weighted,
            "neg_alpha_speed_coef": -2.0 * maps.travel_step_weighted,
            "neg_speed_coef": -2.0 * self.config.q_v * maps.speed_weighted,
            "free_map": np.stack([np.ones(n), maps.dt_s * maps.steps], axis=1),
        }
        for name, value in constants.items():
            # Buffers (they follow .to()/.cuda()), made from the float64 sources in the layer's own
            # dtype; not persistent: derived from the config, so checkpoints hold only a_f and l_f.
            tensor = torch.tensor(value, dtype=self.a_f.dtype, device=self.a_f.device)
            self.register_buffer(name, tensor, persistent=False)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """a_f ~ N(0, 0.1^2) (torch's global generator: seed it for reproducibility), L_f = I."""
        with torch.no_grad():
            self.a_f.normal_(0.0, 0.1)
            self.l_f.copy_(torch.eye(self.config.embedding_dim, dtype=self.l_f.dtype))

    @torch.no_grad()
    def project_parameters(self) -> None:
        """Zero the strict upper triangle of ``l_f`` in place (call after an optimiser step if the
        optimiser adds terms the masked gradient does not cover, e.g. decoupled weight decay)."""
        self.l_f.mul_(self.lower_mask)

    def embedding_weight_matrix(self) -> torch.Tensor:
        """Q_f = L_f L_f^T + eps I (M, M) from the masked ``l_f``."""
        lower = self.l_f * self.lower_mask
        eye = torch.eye(self.config.embedding_dim, dtype=lower.dtype, device=lower.device)
        return lower @ lower.T + self.config.eps * eye

    def qp_terms(self, f: torch.Tensor, v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The QP 1/2 a^T H a + g^T a: H (N, N) shared by the batch and g (B, N) per sample, as
        :meth:`forward` builds them (:meth:`_qp_t`); the same formulas as
        :func:`letac.control.mpc_problem.layer_hessian` and
        :func:`~letac.control.mpc_problem.layer_linear_term` (parity-tested)."""
        hessian, neg_linear_t = self._qp_t(f, v)
        return hessian, -neg_linear_t.T

    def _qp_t(self, f: torch.Tensor, v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """H (N, N) and -g^T (N, B) in few ops (per-op overhead dominates at N = 15):
        H = 2 (Q_a I + Q_v S_v^T W S_v) + alpha 2 S_s^T W S_s, -g^T = coef @ [beta; v]."""
        cfg = self.config
        lower = self.l_f * self.lower_mask
        qf_af = torch.add(lower @ (lower.T @ self.a_f), self.a_f, alpha=cfg.eps)  # Q_f A_f
        alpha = self.a_f @ qf_af
        beta = f @ qf_af  # (B,)
        hessian = self.hessian_const + alpha * self.travel_gram2
        coef = torch.stack([self.neg_beta_coef, alpha * self.neg_alpha_speed_coef + self.neg_speed_coef], 1)
        return hessian, coef @ torch.stack([beta, v])

    def _solve_accels_t(self, f: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        """Optimal accelerations, transposed (N, B): H^-1 (-g^T) by one Cholesky solve."""
        hessian, neg_linear_t = self._qp_t(f, v)
        return torch.cholesky_solve(neg_linear_t, torch.linalg.cholesky(hessian))

    def plan(
        self, f: torch.Tensor, p: torch.Tensor, v: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Optimal trajectory: widths (B, N) mm, speeds (B, N) mm/s, accelerations (B, N) mm/s^2."""
        f, p, v = self._check_inputs(f, p, v)
        accels = self._solve_accels_t(f, v).T
        widths = p[:, None] + v[:, None] * self.step_times_s + accels @ self.width_map.T
        speeds = v[:, None] + accels @ self.speed_map.T
        return widths, speeds, accels

    def forward(self, f: torch.Tensor, p: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        """Predicted widths p*_{n+1..n+N} (B, N) in mm from f (B, M), p (B,) mm, v (B,) mm/s."""
        f, p, v = self._check_inputs(f, p, v)
        free = self.free_map @ torch.stack([p, v])  # p_n + k dt v_n, (N, B)
        return torch.addmm(free, self.width_map, self._solve_accels_t(f, v)).T

    def _check_inputs(
        self, f: torch.Tensor, p: torch.Tensor, v: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        m = self.config.embedding_dim
        if f.ndim != 2 or f.shape[1] != m:
            raise InputError(f"MPCLayer expects f of shape (B, {m}), got {tuple(f.shape)}")
        batch = f.shape[0]
        if p.shape != (batch,) or v.shape != (batch,):
            raise InputError(
                f"MPCLayer expects p and v of shape ({batch},), got {tuple(p.shape)} and {tuple(v.shape)}"
            )
        dtype = self.a_f.dtype
        if f.dtype != dtype or p.dtype != dtype or v.dtype != dtype:
            return f.to(dtype), p.to(dtype), v.to(dtype)
        return f, p, v
