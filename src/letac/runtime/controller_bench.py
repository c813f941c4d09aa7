"""``letac bench controller``: per-tick cost of each controller on simulator frames, one core.

For every controller the same sequence of 240x320 frames, rendered by
:class:`letac.tactile.render.GelSightRenderer` from a smooth squeeze-and-shear contact (so marker
tracking follows it as in a grasp), is fed tick by tick. A tick is what the control loop times:
perception (``TactileFeatureStream.update``; not for open loop, which uses no tactile data) plus
``controller.step`` (encoder + QP for LeTac-MPC, QP for the model MPC). The QP's own time is the
solver call as the controller's diagnostics report it (``qp_us``). ``ratio_vs_osqp`` comes from
:mod:`letac.control.perf`, which solves the same QPs with OSQP side by side at equal accuracy.

Run it pinned to one core (``--cpu``); the encoder runs single-threaded.
"""

from __future__ import annotations

import importlib
import os
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.control.registry import make_controller
from letac.interfaces import Controller
from letac.types import GripperState, Observation, TactileFeatures, TactileFrame

__all__ = ["bench_frames", "controller_benchmark", "load_letac_model"]

DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "checkpoints" / "letac-sim-blocks.pt"


def bench_frames(n_frames: int = 200, seed: int = 0) -> tuple[TactileFrame, list[TactileFrame]]:
    """(reference frame, contact frames) from the renderer: one patch squeezed in and out with a
    slowly turning shear, the way a grasp under load looks to the sensor."""
    from letac.tactile.render import GelSightRenderer, benchmark_patches

    renderer = GelSightRenderer()
    base = benchmark_patches(5, seed=seed)[0]
    frames = []
    for k in range(n_frames):
        s = 0.6 + 0.4 * np.sin(2 * np.pi * k / 80.0)
        shear = 0.3 * np.array([np.cos(2 * np.pi * k / 120.0), np.sin(2 * np.pi * k / 120.0)])
        patch = replace(
            base,
            gel_depth_mm=base.gel_depth_mm * s,
            squeeze_mm=base.squeeze_mm * s,
            shear_mm=(float(shear[0]), float(shear[1])),
        )
        frames.append(renderer.render(patch, time_s=k / 60.0, seq=k + 1, with_truth=False))
    return renderer.reference_frame(), frames


def load_letac_model(checkpoint: str | Path | None, reference_image: NDArray[np.uint8]) -> tuple[Any, str]:
    """(model, description): the checkpoint's RuntimeModel (single-threaded), the shipped default
    if ``checkpoint`` is None and it exists, or the stand-in (``checkpoint == "standin"`` or no
    default shipped)."""
    if checkpoint == "standin" or (checkpoint is None and not DEFAULT_CHECKPOINT.is_file()):
        from letac.control.standin import standin_model

        return standin_model(reference_image), "stand-in (not learned: random projection + contrast)"
    from letac.learning.runtime import load_runtime_model

    path = Path(checkpoint) if checkpoint is not None else DEFAULT_CHECKPOINT
    return load_runtime_model(path, num_threads=1), str(path)


def _percentiles(values: list[float]) -> tuple[float, float]:
    arr = np.asarray(values, dtype=np.float64)
    arr = arr[np.isfinite(arr)]
    if arr.size == 0:
        return float("nan"), float("nan")
    return float(np.percentile(arr, 50)), float(np.percentile(arr, 99))


def _run_controller(
    ctrl: Controller, reference: TactileFrame, frames: list[TactileFrame], ticks: int, warmup: int
) -> dict[str, Any]:
    from letac.tactile.features import TactileFeatureStream

    uses_tactile = bool(getattr(ctrl, "uses_tactile", True))
    stream = TactileFeatureStream()
    stream.reset(reference.image)
    dt = 1.0 / ctrl.rate_hz
    width = 35.0
    ctrl.reset(GripperState(0.0, width, 0.0, 0.0), seed=0)
    tick_ms: list[float] = []
    perception_ms: list[float] = []
    qp_us: list[float] = []
    solved = 0
    for k in range(warmup + ticks):
        src = frames[k % len(frames)]
        t = k * dt
        frame = TactileFrame(src.image, t, k + 1)
        # a grasp in progress: touching (5 N), so the baselines have switched their law on
        state = GripperState(t, width, 0.0, 5.0 + 0.5 * np.sin(k / 7.0))
        t0 = time.perf_counter()
        feats: TactileFeatures | None = stream.update(frame.image, t) if uses_tactile else None
        t1 = time.perf_counter()
        cmd = ctrl.step(Observation(t, state, frame, feats))
        t2 = time.perf_counter()
        width = float(np.clip(cmd.width_mm, 5.0, 65.0))
        if k < warmup:
            continue
        tick_ms.append((t2 - t0) * 1e3)
        perception_ms.append((t1 - t0) * 1e3)
        diag = getattr(ctrl, "diagnostics", None)
        if callable(diag):
            q = diag().get("qp_us")
            if q is not None and np.isfinite(q):
                qp_us.append(float(q))
                solved += 1
    p50, p99 = _percentiles(tick_ms)
    out: dict[str, Any] = {
        "tick_ms_p50": p50,
        "tick_ms_p99": p99,
        "perception_ms_p50": _percentiles(perception_ms)[0] if uses_tactile else 0.0,
        "rate_hz": ctrl.rate_hz,
        "ticks": ticks,
    }
    if qp_us:
        q50, q99 = _percentiles(qp_us)
        out.update(qp_us_p50=q50, qp_us_p99=q99, qp_solves=solved)
    return out


def controller_benchmark(
    *,
    checkpoint: str | Path | None = None,
    ticks: int = 2000,
    warmup: int = 100,
    n_frames: int = 200,
    osqp_samples: int = 300,
) -> dict[str, Any]:
    """One JSON-ready object: ``letac``, ``mpc``, ``pd``, ``open-loop`` (tick and QP timings) and
    ``meta`` (encoder used, CPU affinity, frame size, notes)."""
    reference, frames = bench_frames(n_frames)
    model, model_desc = load_letac_model(checkpoint, reference.image)
    result: dict[str, Any] = {}
    controllers: dict[str, Controller] = {
        "letac": make_controller("letac", model=model),
        "mpc": make_controller("mpc"),
        "pd": make_controller("pd"),
        "open-loop": make_controller("open-loop"),
    }
    for name, ctrl in controllers.items():
        result[name] = _run_controller(ctrl, reference, frames, ticks, warmup)
    try:
        perf: Any = importlib.import_module("letac.control.perf")
    except ImportError:
        perf = None
    osqp_note = "letac.control.perf not available; ratio_vs_osqp not measured"
    if perf is not None and hasattr(perf, "compare_with_osqp"):
        for name in ("letac", "mpc"):
            cmp = perf.compare_with_osqp(controllers[name], samples=osqp_samples)
            result[name].update(cmp)
        osqp_note = "OSQP side by side on the same QPs (letac.control.perf)"
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    result["meta"] = {
        "encoder": model_desc,
        "frames": "{}x{} GelSightRenderer, squeeze+shear sequence".format(*frames[0].image.shape[:2]),
        "cpus": affinity,
        "tick": "perception (TactileFeatureStream.update) + controller.step (encoder + QP); "
        "open-loop: step only",
        "osqp": osqp_note,
    }
    return result
