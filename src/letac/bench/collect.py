"""``letac bench collect``: simulated collection speed, process pool against serial, same process.

Both runs collect the same trials (same config and seed) into temporary stores, so their output is
identical (checked) and only the execution differs; the pool's wall time includes starting its
workers. Medians over ``repeats``. Because other processes may share the cores, the CPU time the
trials consumed is measured too: ``frames_per_cpu_s`` (one core's throughput) and
``projected_frames_per_s`` (that times the pool's workers, capped at the CPUs) say what the machine
does when it is not shared; ``cpu_share`` (CPU seconds per wall second per worker) shows how much
of the cores the run actually got.
"""

from __future__ import annotations

import os
import statistics
import tempfile
from pathlib import Path
from typing import Any

from letac.collect.config import CollectionConfig
from letac.collect.runner import clear_renderer_cache, collect_dataset
from letac.parallel import resolve_workers

__all__ = ["bench_collect"]


def bench_collect(
    *,
    trials_per_object: int = 6,
    workers: int = 0,
    repeats: int = 3,
    frame_shape: tuple[int, int] = (240, 320),
) -> dict[str, Any]:
    """One JSON-ready dict: frames_per_s (pool, median wall), serial figures, CPU-based figures."""
    from letac.datasets import open_dataset

    n_workers = resolve_workers(workers)
    config = CollectionConfig(
        trials_per_object=trials_per_object, frame_height_px=frame_shape[0], frame_width_px=frame_shape[1]
    )
    wall: dict[str, list[float]] = {"serial": [], "pool": []}
    per_cpu: dict[str, list[float]] = {"serial": [], "pool": []}
    share: list[float] = []
    frames = 0
    fingerprints: set[str] = set()
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="letac-bench-collect-") as tmp:
        for r in range(repeats):
            for mode, n in (("serial", 1), ("pool", n_workers)):
                out = Path(tmp) / f"{mode}-{r}"
                clear_renderer_cache()  # serial starts cold, as every pool worker does
                report = collect_dataset(config, out, workers=n)
                frames = report.frames_written
                wall[mode].append(report.frames_per_s)
                per_cpu[mode].append(report.frames_per_cpu_s)
                if mode == "pool":
                    share.append(report.cpu_s / (report.elapsed_s * n))
                fingerprints.add(open_dataset(out).fingerprint())
    pool = statistics.median(wall["pool"])
    serial = statistics.median(wall["serial"])
    cpu_rate = statistics.median(per_cpu["pool"])
    cpus = os.cpu_count() or 1
    return {
        "bench": "collect",
        "frames_per_s": round(pool, 1),
        "serial_frames_per_s": round(serial, 1),
        "speedup_pool_vs_serial": round(pool / serial, 3),
        "frames_per_cpu_s": round(cpu_rate, 1),
        "serial_frames_per_cpu_s": round(statistics.median(per_cpu["serial"]), 1),
        "projected_frames_per_s": round(cpu_rate * min(n_workers, cpus), 1),
        "cpu_share": round(statistics.median(share), 3),
        "pool_frames_per_s_all": [round(x, 1) for x in wall["pool"]],
        "serial_frames_per_s_all": [round(x, 1) for x in wall["serial"]],
        "workers": n_workers,
        "frames_per_run": frames,
        "trials_per_run": len(config.objects) * trials_per_object + config.n_empty_trials,
        "frame_shape": list(frame_shape),
        "repeats": repeats,
        "identical_outputs": len(fingerprints) == 1,
        "target_frames_per_s": 400,
        "load_avg_1min_before": round(load_before, 2),
        "load_avg_1min_after": round(os.getloadavg()[0], 2),
        "cpus": cpus,
    }
