"""``letac bench encoder``: single-frame CPU latency of the runtime encoder beside the eager model,
and optionally the training throughput of the same model config.

The torch work is :mod:`letac.learning.workloads` (torch stays in ``letac.learning``); this module
times it. Units: ms, samples/s.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from letac.learning.model import ModelConfig
from letac.learning.workloads import EncoderWorkload, TrainingStep, torch_threads

__all__ = ["benchmark_encoder", "benchmark_training_step"]


def _timings_ms(fn: Callable[[], object], repeats: int) -> dict[str, float]:
    for _ in range(max(5, repeats // 10)):
        fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    arr = np.asarray(samples)
    return {
        "median_ms": float(np.median(arr)),
        "p99_ms": float(np.percentile(arr, 99)),
        "mean_ms": float(arr.mean()),
    }


def benchmark_training_step(
    model_config: ModelConfig, *, steps: int = 30, batch_size: int = 64, seed: int = 0
) -> dict[str, Any]:
    """Training throughput (samples/s) of ``model_config``: augmentation + forward + backward + AdamW.

    Random uint8 frames at the model resolution; the median over ``steps`` timed steps (after 3
    warm-up steps) is reported, with the step time's p90.
    """
    step = TrainingStep(model_config, batch_size=batch_size, seed=seed)
    times = []
    for k in range(steps + 3):
        t0 = time.perf_counter()
        step()
        if k >= 3:
            times.append(time.perf_counter() - t0)
    step_s = float(np.median(times))
    return {
        "batch_size": batch_size,
        "steps": steps,
        "step_median_ms": 1e3 * step_s,
        "step_p90_ms": 1e3 * float(np.percentile(times, 90)),
        "samples_per_s": batch_size / step_s,
        "augmentation": step.augmentation,
    }


def benchmark_encoder(
    path: str | os.PathLike[str],
    *,
    repeats: int = 300,
    frame_shape: tuple[int, int] = (224, 224),
    num_threads: int = 1,
    seed: int = 0,
    train_steps: int = 0,
) -> dict[str, Any]:
    """Single-frame CPU latency of ``encode`` (resize + TorchScript net), beside the eager model.

    Both variants run in the same process on the same seeded random frame; ``ratio_eager_vs_runtime``
    is eager median / runtime median. ``max_abs_diff`` is the largest difference of their embeddings.
    ``train_steps`` > 0 adds the training throughput of the same model config
    (:func:`benchmark_training_step`).
    """
    with torch_threads(num_threads) as threads:
        work = EncoderWorkload(path, frame_shape, seed)
        runtime_t = _timings_ms(work.runtime_encode, repeats)
        resize_t = _timings_ms(work.resize, repeats)
        result: dict[str, Any] = {
            "model": str(path),
            "encoder_kind": work.model_config.encoder.kind,
            "input_px": list(work.input_px),
            "frame_px": list(frame_shape),
            "torch_threads": threads,
            "repeats": repeats,
            "runtime_encode": runtime_t,
            "resize_only": resize_t,
            "n_parameters": work.n_parameters,
        }
        if train_steps > 0:
            result["training"] = benchmark_training_step(work.model_config, steps=train_steps, seed=seed)
        if work.eager_available:
            eager_t = _timings_ms(work.eager_encode, repeats)
            result["eager_encode"] = eager_t
            result["ratio_eager_vs_runtime"] = eager_t["median_ms"] / runtime_t["median_ms"]
            result["max_abs_diff"] = float(np.abs(work.eager_encode() - work.runtime_encode()).max())
    return result
