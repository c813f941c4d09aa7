"""``letac bench collect``: simulated collection speed, process pool against serial, same process.

Both runs collect the same trials (same config and seed) into temporary stores, so their output is
identical and only the execution differs; the pool time includes starting its workers. Medians over
``repeats``; the machine's load is reported beside them because other processes share the cores.
"""

from __future__ import annotations

import os
import statistics
import tempfile
from pathlib import Path
from typing import Any

from letac.collect.config import CollectionConfig
from letac.collect.runner import _default_workers, collect_dataset

__all__ = ["bench_collect"]


def bench_collect(
    *,
    trials_per_object: int = 6,
    workers: int = 0,
    repeats: int = 3,
    frame_shape: tuple[int, int] = (240, 320),
) -> dict[str, Any]:
    """One JSON-ready dict: frames_per_s (pool, median), serial_frames_per_s, speedup, details."""
    n_workers = workers if workers > 0 else _default_workers()
    config = CollectionConfig(
        trials_per_object=trials_per_object, frame_height_px=frame_shape[0], frame_width_px=frame_shape[1]
    )
    pool_rates: list[float] = []
    serial_rates: list[float] = []
    frames = 0
    fingerprints: set[str] = set()
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="letac-bench-collect-") as tmp:
        for r in range(repeats):
            for mode, n in (("serial", 1), ("pool", n_workers)):
                out = Path(tmp) / f"{mode}-{r}"
                report = collect_dataset(config, out, workers=n)
                frames = report.frames_written
                (serial_rates if mode == "serial" else pool_rates).append(report.frames_per_s)
                from letac.datasets import open_dataset

                fingerprints.add(open_dataset(out).fingerprint())
    pool = statistics.median(pool_rates)
    serial = statistics.median(serial_rates)
    return {
        "bench": "collect",
        "frames_per_s": round(pool, 1),
        "serial_frames_per_s": round(serial, 1),
        "speedup_pool_vs_serial": round(pool / serial, 3),
        "pool_frames_per_s_all": [round(x, 1) for x in pool_rates],
        "serial_frames_per_s_all": [round(x, 1) for x in serial_rates],
        "workers": n_workers,
        "frames_per_run": frames,
        "trials_per_run": len(config.objects) * trials_per_object + config.n_empty_trials,
        "frame_shape": list(frame_shape),
        "repeats": repeats,
        "identical_outputs": len(fingerprints) == 1,
        "target_frames_per_s": 400,
        "load_avg_1min_before": round(load_before, 2),
        "load_avg_1min_after": round(os.getloadavg()[0], 2),
        "cpus": os.cpu_count(),
    }
