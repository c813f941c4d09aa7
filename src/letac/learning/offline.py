"""``letac eval-offline``: load a checkpoint, evaluate it on a data folder (optionally one side of the split).

The split is the same seeded trial-level split the training used (seed and validation fraction
default to the ones recorded in the checkpoint), and the data set is opened with that seed so the
velocity inputs of the authors' format are the same draws as in training.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import torch

from letac.datasets.records import GraspDataset
from letac.errors import DataError
from letac.learning.checkpoint import load_checkpoint
from letac.learning.data import build_frame_tensors, select_frames
from letac.learning.evaluation import offline_metrics, predict_trajectories
from letac.learning.model import LeTacModel

__all__ = ["evaluate_checkpoint", "evaluate_model_on_dataset"]


def evaluate_model_on_dataset(
    model: LeTacModel,
    dataset: GraspDataset,
    indices: list[int] | None = None,
    *,
    batch_size: int = 256,
) -> dict[str, Any]:
    """Offline metrics of ``model`` on the labelled frames of ``dataset`` (or of ``indices``)."""
    records = dataset.records
    chosen = select_frames(
        records, indices if indices is not None else range(len(records)), ("measured", "pseudo", "empty")
    )
    if not chosen:
        raise DataError("no labelled frames to evaluate; check the data folder and --split")
    frames = build_frame_tensors(dataset, chosen, model.config.preprocess)
    t0 = time.perf_counter()
    predictions = predict_trajectories(model, frames, batch_size)
    elapsed = time.perf_counter() - t0
    result = offline_metrics(predictions, frames, [records[i].trial_id for i in chosen])
    result["batched_inference_ms_per_frame"] = 1e3 * elapsed / len(chosen)
    return result


def evaluate_checkpoint(
    data: str | os.PathLike[str],
    checkpoint: str | os.PathLike[str],
    *,
    split: Literal["all", "val", "train"] | str = "all",
    seed: int | None = None,
    val_fraction: float | None = None,
    opener: Callable[..., GraspDataset] | None = None,
) -> dict[str, Any]:
    """Metrics dict of ``checkpoint`` on ``data`` (see :mod:`letac.learning.evaluation`)."""
    from letac.datasets import open_dataset, split_by_trial

    ckpt = load_checkpoint(checkpoint)
    train_cfg = ckpt.info.get("train_config", {}) if isinstance(ckpt.info.get("train_config"), dict) else {}
    used_seed = int(seed if seed is not None else ckpt.info.get("seed", 0))
    used_fraction = float(val_fraction if val_fraction is not None else train_cfg.get("val_fraction", 0.2))
    dataset = (opener or open_dataset)(data, seed=used_seed)
    model = LeTacModel(ckpt.model_config)
    model.load_state_dict(ckpt.state_dict)
    model.eval()
    indices: list[int] | None = None
    if split != "all":
        train_idx, val_idx = split_by_trial(dataset, val_fraction=used_fraction, seed=used_seed)
        indices = val_idx if split == "val" else train_idx
    with torch.no_grad():
        result = evaluate_model_on_dataset(model, dataset, indices)
    result.update(
        {
            "checkpoint": str(Path(checkpoint)),
            "data": str(Path(data)),
            "split": split,
            "seed": used_seed,
            "val_fraction": used_fraction,
            "data_fingerprint": dataset.fingerprint(),
            "checkpoint_data_fingerprint": ckpt.info.get("data_fingerprint"),
            "checkpoint_epoch": ckpt.info.get("epoch"),
        }
    )
    return result
