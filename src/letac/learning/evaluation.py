"""Offline evaluation: predicted terminal width p*_{n+N} against the trial's slip width p_slip.

Metrics (mm), over the *scored* frames (measured label, in contact):
    mae_terminal_mm  mean |p*_{n+N} - p_slip|
    mae_horizon_mm   mean over the horizon k = 1..N of |p*_{n+k} - p_slip|
    rmse_terminal_mm root mean square of p*_{n+N} - p_slip
    per_material     the same per material (the names `letac dataset info` uses), with frame counts
    per_object       the same per object folder, where those differ from the materials
    n_frames         number of scored frames; n_trials their trials
Also ``loss_mm2`` (the training loss over every labelled frame given, scored or not).
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np
import torch

from letac.learning.data import FrameTensors
from letac.learning.loss import LossConfig, letac_loss
from letac.learning.model import LeTacModel
from letac.learning.preprocessing import uint8_batch_to_float

__all__ = ["offline_metrics", "predict_trajectories", "predict_widths"]


@torch.no_grad()
def predict_widths(
    model: LeTacModel,
    images: torch.Tensor,
    width_mm: torch.Tensor,
    velocity_mm_s: torch.Tensor,
    batch_size: int = 256,
) -> torch.Tensor:
    """Predicted widths p* (B, N) in mm for uint8 frames (B, H, W, 3) at the model's resolution
    with their widths p_n and velocities v_n (B,), the model in eval mode (restored after)."""
    was_training = model.training
    model.eval()
    outputs = []
    try:
        for start in range(0, int(images.shape[0]), batch_size):
            stop = min(start + batch_size, int(images.shape[0]))
            batch = uint8_batch_to_float(images[start:stop])
            outputs.append(model(batch, width_mm[start:stop], velocity_mm_s[start:stop]).to(torch.float64))
    finally:
        model.train(was_training)
    return torch.cat(outputs) if outputs else torch.empty(0, model.config.layer.horizon, dtype=torch.float64)


def predict_trajectories(model: LeTacModel, frames: FrameTensors, batch_size: int = 256) -> torch.Tensor:
    """Predicted widths p* (B, N) in mm for every frame of a split (:func:`predict_widths`)."""
    return predict_widths(model, frames.images, frames.width_mm, frames.velocity_mm_s, batch_size)


def offline_metrics(
    predictions_mm: torch.Tensor,
    frames: FrameTensors,
    trial_ids: list[str],
    loss_config: LossConfig | None = None,
) -> dict[str, Any]:
    """Metrics dict (see module docstring); ``trial_ids`` gives each frame's trial (B,)."""
    target = frames.target_mm.to(torch.float64)
    loss = float(letac_loss(predictions_mm, target, loss_config or LossConfig()))
    scored = frames.scored.numpy()
    err = (predictions_mm - target[:, None]).abs().numpy()
    terminal = err[:, -1]
    result: dict[str, Any] = {
        "n_frames": int(scored.sum()),
        "n_frames_labelled": len(frames),
        "n_trials": len({t for t, s in zip(trial_ids, scored, strict=True) if s}),
        "loss_mm2": loss,
        "mae_terminal_mm": float(terminal[scored].mean()) if scored.any() else float("nan"),
        "mae_horizon_mm": float(err[scored].mean()) if scored.any() else float("nan"),
        "rmse_terminal_mm": float(np.sqrt((terminal[scored] ** 2).mean())) if scored.any() else float("nan"),
    }

    def grouped(names: tuple[str, ...]) -> dict[str, dict[str, Any]]:
        by_group: dict[str, list[int]] = defaultdict(list)
        for i, (group, s) in enumerate(zip(names, scored, strict=True)):
            if s:
                by_group[group].append(i)
        return {
            group: {
                "mae_terminal_mm": float(terminal[idx].mean()),
                "mae_horizon_mm": float(err[idx].mean()),
                "n_frames": len(idx),
            }
            for group, idx in sorted(by_group.items())
        }

    materials = frames.materials if len(frames.materials) == len(frames) else frames.groups
    result["per_material"] = grouped(materials)
    if tuple(materials) != tuple(frames.groups):
        result["per_object"] = grouped(frames.groups)
    return result
