"""The LeTac-MPC training loss (paper Sec. III-C, DESIGN.md section 3).

Symbols (paper -> code -> unit):
    p*_{n+1..n+N} -> ``pred_mm`` (B, N)    -> mm   predicted widths from the MPC layer
    p_slip        -> ``target_mm`` (B,)    -> mm   the trial's slip width
    P~            -> ``terminal_weight``   -> 1    extra weight of the terminal step
    D             -> mean squared error    -> mm^2

Paper (``weighting = "paper"``, our default):
    l = D(p*, p_slip 1_N) + P~ D(p*_{n+N}, p_slip)
      = mean_k (p*_k - p_slip)^2 + P~ (p*_{n+N} - p_slip)^2         (averaged over the batch)

Authors' code (``weighting = "authors_code"``): ``mse(out, y) + mse(3 y_N, 3 out_N)``, i.e. the
terminal term is scaled by P~^2 = 9 instead of P~, weighting the last step about 136 times each
other step for N = 15 (46 times with the paper's equation).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch

from letac.config import require
from letac.errors import InputError

__all__ = ["LossConfig", "letac_loss"]


@dataclass(frozen=True)
class LossConfig:
    """Loss weighting: ``terminal_weight`` is the paper's P~ (3); ``weighting`` picks the form."""

    terminal_weight: float = 3.0
    weighting: Literal["paper", "authors_code"] = "paper"

    def __post_init__(self) -> None:
        require(self.terminal_weight >= 0.0, f"loss.terminal_weight must be >= 0, got {self.terminal_weight}")


def letac_loss(
    pred_mm: torch.Tensor, target_mm: torch.Tensor, config: LossConfig, weight: torch.Tensor | None = None
) -> torch.Tensor:
    """Scalar loss in mm^2 of predicted trajectories ``pred_mm`` (B, N) against ``target_mm`` (B,).

    ``weight`` (B,), optional: per-sample weights (normalised by their sum), e.g. to give the
    frames of under-represented materials more say.
    """
    if pred_mm.ndim != 2 or target_mm.shape != pred_mm.shape[:1]:
        raise InputError(
            f"loss expects pred (B, N) and target (B,), got {tuple(pred_mm.shape)}, {tuple(target_mm.shape)}"
        )
    err = pred_mm - target_mm.unsqueeze(1)
    per_step = (err**2).mean(dim=1)
    terminal = err[:, -1] ** 2
    scale = config.terminal_weight if config.weighting == "paper" else config.terminal_weight**2
    per_sample = per_step + scale * terminal
    if weight is None:
        return per_sample.mean()
    return (per_sample * weight).sum() / weight.sum().clamp_min(1e-12)
