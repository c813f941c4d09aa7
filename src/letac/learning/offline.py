"""``letac eval-offline``: load a checkpoint, evaluate it on a data folder (optionally one side of the split).

The split is the same seeded trial-level split the training used (seed and validation fraction
default to the ones recorded in the checkpoint), and the data set is opened with that seed so the
velocity inputs of the authors' format are the same draws as in training.
"""

from __future__ import annotations

import json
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
    split: Literal["auto", "all", "val", "train"] | str = "auto",
    seed: int | None = None,
    val_fraction: float | None = None,
    opener: Callable[..., GraspDataset] | None = None,
) -> dict[str, Any]:
    """Metrics dict of ``checkpoint`` on ``data`` (see :mod:`letac.learning.evaluation`).

    ``split="auto"``: the frames the model did not train on. On the data set it was trained on
    (same fingerprint as the checkpoint records) that is the held-out validation side of the
    training split; on any other data set, all of it. ``result["split"]`` says which was used and
    ``result["warnings"]`` lists what may make the numbers misleading (scoring training frames,
    frames of another size than the training frames).
    """
    from letac.datasets import open_dataset, split_by_trial

    ckpt = load_checkpoint(checkpoint)
    train_cfg = ckpt.info.get("train_config", {}) if isinstance(ckpt.info.get("train_config"), dict) else {}
    used_seed = int(seed if seed is not None else ckpt.info.get("seed", 0))
    used_fraction = float(val_fraction if val_fraction is not None else train_cfg.get("val_fraction", 0.2))
    dataset = (opener or open_dataset)(data, seed=used_seed)
    fingerprint = dataset.fingerprint()
    trained_on_it = fingerprint == ckpt.info.get("data_fingerprint")
    used_split = ("val" if trained_on_it else "all") if split == "auto" else split
    warnings: list[str] = []
    if trained_on_it and used_split != "val":
        warnings.append(
            f"--split {used_split} scores frames the model was trained on; --split val (the default "
            "on this data set) scores only the held-out trials"
        )
    trained_shape = training_image_shape(ckpt.info, Path(checkpoint))
    shape = tuple(int(v) for v in dataset.image_shape)
    if trained_shape is not None and tuple(trained_shape) != shape:
        warnings.append(
            f"the model was trained on {trained_shape[0]}x{trained_shape[1]} frames, these are "
            f"{shape[0]}x{shape[1]} (resized to its {ckpt.model_config.preprocess.height_px}x"
            f"{ckpt.model_config.preprocess.width_px} input); expect its accuracy not to carry over"
        )
    model = ckpt.eval_model()
    indices: list[int] | None = None
    if used_split != "all":
        train_idx, val_idx = split_by_trial(dataset, val_fraction=used_fraction, seed=used_seed)
        indices = val_idx if used_split == "val" else train_idx
    with torch.no_grad():
        result = evaluate_model_on_dataset(model, dataset, indices)
    result.update(
        {
            "checkpoint": str(Path(checkpoint)),
            "data": str(Path(data)),
            "split": used_split,
            "seed": used_seed,
            "val_fraction": used_fraction,
            "data_fingerprint": fingerprint,
            "checkpoint_data_fingerprint": ckpt.info.get("data_fingerprint"),
            "checkpoint_epoch": ckpt.info.get("epoch"),
            "image_shape": list(shape),
            "training_image_shape": list(trained_shape) if trained_shape is not None else None,
            "warnings": warnings,
        }
    )
    return result


def training_image_shape(info: dict[str, Any], checkpoint: Path) -> tuple[int, int] | None:
    """(H, W) of the frames a checkpoint was trained on: recorded by ``letac train`` in the
    checkpoint (``image_shape``), else in its manifest (``training_image_shape``, for checkpoints
    from before that), else None."""
    shape = info.get("image_shape")
    if shape is None:
        from letac.learning.checkpoint import manifest_path

        try:
            shape = json.loads(manifest_path(checkpoint).read_text()).get("training_image_shape")
        except (OSError, ValueError, AttributeError):
            shape = None
    if isinstance(shape, list | tuple) and len(shape) >= 2:
        return int(shape[0]), int(shape[1])
    return None
