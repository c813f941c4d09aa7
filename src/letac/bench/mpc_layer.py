"""Benchmark of the MPC layer: our closed-form solve vs qpth's QPFunction (the authors' approach).

Both solve the same problem (paper eq. 3-4, M = 20, N = 15, float32, CPU) with the same parameters
and inputs, forward plus backward of a loss, in the same process, in interleaved rounds so machine
load hits both alike. The qpth side builds the QP as the paper writes it (eq. 6,
:class:`letac.learning.qpth_layer.QpthMPCLayer`) per forward, as an authors'-style layer does.
The torch work itself is :mod:`letac.learning.workloads` (torch stays in ``letac.learning``);
this module times it.
"""

from __future__ import annotations

import statistics
import time
from typing import Any, Literal

import numpy as np

from letac.errors import ConfigError
from letac.learning.workloads import LayerBatch, seeded_layer_batches, torch_threads, torch_version

__all__ = ["benchmark_mpc_layer"]


def _time_fwd_bwd(batch: LayerBatch, which: Literal["ours", "qpth"], count: int) -> list[float]:
    """``count`` timed forward+backward passes of ``which`` layer, ms (gradients cleared untimed)."""
    samples = []
    for _ in range(count):
        batch.clear_grads()
        start = time.perf_counter_ns()
        batch.forward_backward(which)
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
    with torch_threads(threads):
        config, batches = seeded_layer_batches(batch_sizes, seed)
        out: dict[str, Any] = {
            "embedding_dim": config.embedding_dim,
            "horizon": config.horizon,
            "dtype": "float32",
            "device": "cpu",
            "threads": threads,
            "torch": torch_version(),
            "rounds": rounds,
        }
        for batch in batches:
            b = batch.size
            _time_fwd_bwd(batch, "ours", 20)  # warm-up
            ours: list[float] = []
            theirs: list[float] = []
            if with_qpth:
                _time_fwd_bwd(batch, "qpth", 1)
            for _ in range(rounds):
                ours += _time_fwd_bwd(batch, "ours", ours_per_round)
                if with_qpth:
                    theirs += _time_fwd_bwd(batch, "qpth", qpth_per_round)
            out[f"fwd_bwd_ms_b{b}"] = statistics.median(ours)
            out[f"fwd_bwd_ms_p99_b{b}"] = _p99(ours)
            if with_qpth:
                out[f"qpth_fwd_bwd_ms_b{b}"] = statistics.median(theirs)
                out[f"qpth_fwd_bwd_ms_p99_b{b}"] = _p99(theirs)
                out[f"ratio_vs_qpth_b{b}"] = statistics.median(theirs) / statistics.median(ours)
                out[f"parity_max_abs_mm_b{b}"] = batch.parity_max_abs_mm()
        return out
