"""``letac bench controller``: per-tick cost of each controller on simulator frames, one core.

For every controller the same sequence of 240x320 frames, rendered by
:class:`letac.tactile.render.GelSightRenderer` from a smooth squeeze-and-shear contact (so marker
tracking follows it as in a grasp), is fed tick by tick. A tick is what the control loop times:
perception (``TactileFeatureStream.update``; not for open loop, which uses no tactile data) plus
``controller.step`` (encoder + QP for LeTac-MPC, QP for the model MPC). The QP's own time is the
solver call as the controller's diagnostics report it (``qp_us``). ``ratio_vs_osqp`` comes from
:mod:`letac.bench.qp`, which solves the same QPs with OSQP side by side at equal accuracy.

Run it pinned to one core (``--cpu``); the encoder runs single-threaded. ``tick_ms_*`` is wall
time (what a real-time loop lives with, inflated when other processes share the core);
``tick_cpu_ms_*`` the thread's CPU time over the same span (what the tick itself costs).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.control.registry import make_controller
from letac.interfaces import Controller, ReferenceController
from letac.types import GripperState, Observation, TactileFeatures, TactileFrame

__all__ = ["bench_frames", "controller_benchmark", "load_letac_model"]

DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "checkpoints" / "letac-sim-blocks.pt"


def bench_frames(n_frames: int = 200, seed: int = 0) -> tuple[TactileFrame, list[TactileFrame]]:
    """(reference frame, contact frames) from the renderer: one patch squeezed in and out with a
    slowly turning shear, the way a grasp under load looks to the sensor."""
    from letac.bench.render import benchmark_patches
    from letac.tactile.render import GelSightRenderer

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
    if ``checkpoint`` is None and it exists, ``"untrained"``: the default learned architecture
    (compact CNN, TorchScript, random weights, A_f/L_f of the stand-in) to time the real
    encoder's cost before a checkpoint exists, or the stand-in (``"standin"``, or no default
    shipped)."""
    if checkpoint == "untrained":
        return _untrained_model(reference_image), "untrained default encoder (compact CNN, TorchScript)"
    if checkpoint == "standin" or (checkpoint is None and not DEFAULT_CHECKPOINT.is_file()):
        from letac.control.standin import standin_model

        return standin_model(reference_image), "stand-in (not learned: random projection + contrast)"
    from letac.learning.runtime import load_runtime_model

    path = Path(checkpoint) if checkpoint is not None else DEFAULT_CHECKPOINT
    return load_runtime_model(path, num_threads=1), str(path)


def _untrained_model(reference_image: NDArray[np.uint8]) -> Any:
    """The default learned architecture with random weights (timing only). torch is imported by
    letac.learning, not here (layering); one intra-op thread via OMP_NUM_THREADS when torch is
    not loaded yet (the CLI's case)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from letac.control.standin import StandInModel, standin_model
    from letac.learning.model import LeTacModel, ModelConfig
    from letac.learning.runtime import TorchScriptEncoder, script_embedding_net

    config = ModelConfig()
    encoder = TorchScriptEncoder(
        script_embedding_net(LeTacModel(config)), config.preprocess, config.encoder.embedding_dim
    )
    base = standin_model(reference_image)
    return StandInModel(encoder=encoder, a_f=base.a_f, l_f=base.l_f, layer_config=base.layer_config)  # type: ignore[arg-type]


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

    uses_tactile = ctrl.uses_tactile
    stream = TactileFeatureStream()
    stream.reset(reference.image)
    if isinstance(ctrl, ReferenceController):
        ctrl.set_reference(reference.image)
    dt = 1.0 / ctrl.rate_hz
    width = 35.0
    ctrl.reset(GripperState(0.0, width, 0.0, 0.0), seed=0)
    tick_ms: list[float] = []
    tick_cpu_ms: list[float] = []
    perception_ms: list[float] = []
    qp_us: list[float] = []
    encode_ms: list[float] = []
    solved = 0
    for k in range(warmup + ticks):
        src = frames[k % len(frames)]
        t = k * dt
        frame = TactileFrame(src.image, t, k + 1)
        # a grasp in progress: touching (5 N), so the baselines have switched their law on
        state = GripperState(t, width, 0.0, 5.0 + 0.5 * np.sin(k / 7.0))
        c0 = time.thread_time()
        t0 = time.perf_counter()
        feats: TactileFeatures | None = stream.update(frame.image, t) if uses_tactile else None
        t1 = time.perf_counter()
        cmd = ctrl.step(Observation(t, state, frame, feats))
        t2 = time.perf_counter()
        c2 = time.thread_time()
        width = float(np.clip(cmd.width_mm, 5.0, 65.0))
        if k < warmup:
            continue
        tick_ms.append((t2 - t0) * 1e3)
        tick_cpu_ms.append((c2 - c0) * 1e3)
        perception_ms.append((t1 - t0) * 1e3)
        info = ctrl.diagnostics()
        e = info.get("encode_ms")
        if isinstance(e, float) and np.isfinite(e):
            encode_ms.append(e)
        q = info.get("qp_us")
        if isinstance(q, float) and np.isfinite(q):
            qp_us.append(q)
            solved += 1
    p50, p99 = _percentiles(tick_ms)
    out: dict[str, Any] = {
        "tick_ms_p50": p50,
        "tick_ms_p99": p99,
        "tick_cpu_ms_p50": _percentiles(tick_cpu_ms)[0],
        "tick_cpu_ms_p99": _percentiles(tick_cpu_ms)[1],
        "perception_ms_p50": _percentiles(perception_ms)[0] if uses_tactile else 0.0,
        "rate_hz": ctrl.rate_hz,
        "ticks": ticks,
    }
    if encode_ms:
        out["encode_ms_p50"], out["encode_ms_p99"] = _percentiles(encode_ms)
    if qp_us:
        q50, q99 = _percentiles(qp_us)
        out.update(qp_us_p50=q50, qp_us_p99=q99, qp_solves=solved)
    return out


Captured = tuple[NDArray[np.float64], NDArray[np.float64], list[Any]]


def _capture_letac(ctrl: Any) -> Callable[[], Captured]:
    """Record the inputs of every DeployedLeTacMPC.solve the controller makes; the returned
    function turns them into the QPs (letac.bench.qp.QPProblemData) actually solved."""
    from letac.bench.qp import letac_tick_qp

    mpc = ctrl.mpc
    inputs: list[tuple[NDArray[np.float64], float, float, float]] = []
    solve = mpc.solve

    def recording_solve(f: Any, width_mm: float, speed_mm_s: float, marker_signal: float) -> Any:
        inputs.append(
            (np.array(f, dtype=np.float64), float(width_mm), float(speed_mm_s), float(marker_signal))
        )
        return solve(f, width_mm, speed_mm_s, marker_signal)

    mpc.solve = recording_solve

    def problems() -> Captured:
        mpc.solve = solve
        return mpc.hessian, mpc.rows, [letac_tick_qp(mpc, f, w, v, d) for f, w, v, d in inputs]

    return problems


def _capture_model_mpc(ctrl: Any) -> Callable[[], Captured]:
    """Record the QPs the model MPC builds (its ``problem.qp``) during the run."""
    from letac.bench.qp import model_mpc_qp_recorder

    problem = ctrl.problem
    seen: list[Any] = []
    undo = model_mpc_qp_recorder(problem, seen.append)

    def problems() -> Captured:
        undo()
        return problem.hessian, problem.rows, seen

    return problems


class _InLoopOSQP:
    """OSQP solving every QP the controller solves, right after it, inside the running loop (so under
    the same cache-cold conditions as the controller's own DAQP call): update + solve timed."""

    def __init__(self, solver: Any) -> None:
        self.solver = solver
        self.osqp_us: list[float] = []
        self.max_abs_diff = 0.0

    def check(self, problem: Any, accels: NDArray[np.float64]) -> None:
        x, us = self.solver.solve(problem)
        self.osqp_us.append(us)
        diff = float(np.abs(x - accels).max())
        self.max_abs_diff = max(self.max_abs_diff, diff if np.isfinite(diff) else float("inf"))


def _attach_osqp(name: str, ctrl: Any, shadow: _InLoopOSQP) -> Callable[[], None]:
    """Wrap the controller's MPC solve so every tick's QP is also solved by ``shadow``; returns the
    function that undoes the wrapping."""
    from letac.bench.qp import letac_tick_qp, model_mpc_qp_recorder

    if name == "letac":
        mpc = ctrl.mpc
        solve = mpc.solve

        def letac_solve(f: Any, width_mm: float, speed_mm_s: float, marker_signal: float) -> Any:
            sol = solve(f, width_mm, speed_mm_s, marker_signal)
            if sol.status == "optimal":
                problem = letac_tick_qp(mpc, f, float(width_mm), float(speed_mm_s), float(marker_signal))
                shadow.check(problem, sol.accels_mm_s2)
            return sol

        mpc.solve = letac_solve

        def undo_letac() -> None:
            mpc.solve = solve

        return undo_letac
    last: list[Any] = []

    def keep_last(problem: Any) -> None:
        last[:] = [problem]

    undo_recorder = model_mpc_qp_recorder(ctrl.problem, keep_last)
    model_solve = ctrl.solve

    def mpc_solve(c0_px: float, d_px: float, width_mm: float, speed_mm_s: float) -> Any:
        sol = model_solve(c0_px, d_px, width_mm, speed_mm_s)
        shadow.check(last[0], sol.accels_mm_s2)
        return sol

    ctrl.solve = mpc_solve

    def undo_mpc() -> None:
        undo_recorder()
        del ctrl.solve  # back to the class's method

    return undo_mpc


def controller_benchmark(
    *,
    checkpoint: str | Path | None = None,
    ticks: int = 2000,
    warmup: int = 100,
    n_frames: int = 200,
    osqp_samples: int = 300,
    in_loop_osqp: bool = True,
) -> dict[str, Any]:
    """One JSON-ready object: ``letac``, ``mpc``, ``pd``, ``open-loop`` (tick and QP timings) and
    ``meta`` (encoder used, CPU affinity, frame size, notes). ``in_loop_osqp`` reruns the two MPC
    loops with OSQP beside DAQP on every tick (``ratio_vs_osqp_in_loop``)."""
    from letac.bench.qp import OSQPConfig, OSQPTickSolver, compare_qp_solvers

    reference, frames = bench_frames(n_frames)
    model, model_desc = load_letac_model(checkpoint, reference.image)
    result: dict[str, Any] = {}
    controllers: dict[str, Controller] = {
        "letac": make_controller("letac", model=model),
        "mpc": make_controller("mpc"),
        "pd": make_controller("pd"),
        "open-loop": make_controller("open-loop"),
    }
    capture = {"letac": _capture_letac(controllers["letac"]), "mpc": _capture_model_mpc(controllers["mpc"])}
    for name, ctrl in controllers.items():
        result[name] = _run_controller(ctrl, reference, frames, ticks, warmup)
    captured: dict[str, Captured] = {name: cap() for name, cap in capture.items()}
    for name in ("letac", "mpc"):
        hessian, rows, problems = captured[name]
        if not problems:
            continue
        cmp = compare_qp_solvers(hessian, rows, problems[:osqp_samples], rounds=3)
        row = result[name]
        row["ratio_vs_osqp"] = cmp["ratio_vs_osqp"]
        row["osqp_us_p50"] = cmp["osqp_us_p50"]
        row["osqp_run_time_us_p50"] = cmp["osqp_run_time_us_p50"]
        row["qp_us_p50_side_by_side"] = cmp["qp_us_p50"]
        row["qp_us_p99_side_by_side"] = cmp["qp_us_p99"]
        row["osqp_eps"] = cmp["osqp_eps"]
        row["osqp_config"] = cmp["osqp_config"]
        row["osqp_accuracy_ok"] = cmp["accuracy_ok"]
        row["max_abs_diff_daqp"] = cmp["max_abs_diff_daqp"]
        row["max_abs_diff_osqp"] = cmp["max_abs_diff_osqp"]
        row["active_fraction"] = cmp["active_fraction"]
        if in_loop_osqp:
            # the same loop again, OSQP (the configuration just chosen) solving each tick's QP
            # right after the controller's DAQP call: both paying the in-loop cache-cold cost
            shadow = _InLoopOSQP(OSQPTickSolver(hessian, rows, OSQPConfig(**cmp["osqp_config"]), problems[0]))
            undo = _attach_osqp(name, controllers[name], shadow)
            try:
                rerun = _run_controller(controllers[name], reference, frames, ticks, warmup)
            finally:
                undo()
            osqp_us = shadow.osqp_us[-rerun.get("qp_solves", 0) :] if rerun.get("qp_solves") else []
            if osqp_us and "qp_us_p50" in rerun:
                o50, o99 = _percentiles(osqp_us)
                row["in_loop_qp_us_p50"] = rerun["qp_us_p50"]
                row["in_loop_osqp_us_p50"] = o50
                row["in_loop_osqp_us_p99"] = o99
                row["ratio_vs_osqp_in_loop"] = o50 / rerun["qp_us_p50"]
                row["in_loop_max_abs_diff_osqp"] = shadow.max_abs_diff
    osqp_note = (
        "ratio_vs_osqp: OSQP and DAQP side by side on the QPs of the timed ticks, both hot (tick after "
        "tick; letac.bench.qp.compare_qp_solvers: OSQP warm-started, polished, best of a "
        "formulation/eps/refinement grid at equal accuracy, osqp_config). qp_us_* is the solver "
        "call inside the loop, slower than side by side because perception and the encoder evict "
        "the solver's code and data from the caches between ticks; ratio_vs_osqp_in_loop reruns the "
        "loop with OSQP solving each tick's QP right after the controller's DAQP call"
    )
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
