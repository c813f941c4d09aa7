"""``letac bench ...``: the performance benchmarks, each printing one JSON object (the measuring
code is :mod:`letac.bench`; ``letac bench all`` runs every one in its own process).

Each command parses its options and calls one function of :mod:`letac.bench`; heavy imports
(torch, solvers, the simulator) happen inside the commands (the CLI imports this module at start).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Annotated, Any

import typer

from letac.cli.main import CliGroups
from letac.cli.options import WorkersOption
from letac.errors import ConfigError, InputError

__all__ = ["ALL_BENCHES", "register"]


#: The benchmarks ``letac bench all`` runs, one after the other so they do not compete for cores.
ALL_BENCHES: tuple[str, ...] = (
    "sim",
    "tactile",
    "mpc-layer",
    "qp",
    "controller",
    "encoder",
    "collect",
    "wsg50",
)


def bench_all_cmd(
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object (always on).")] = True,
    only: Annotated[list[str] | None, typer.Option("--only", help="Run only these benchmarks.")] = None,
    timeout_s: Annotated[float, typer.Option("--timeout-s", help="Limit per benchmark.")] = 900.0,
) -> None:
    """Every benchmark in its own process, sequentially; one JSON object keyed by benchmark."""
    import subprocess
    import sys

    del json_out
    names = tuple(only) if only else ALL_BENCHES
    unknown = [n for n in names if n not in ALL_BENCHES]
    if unknown:
        raise ConfigError(f"unknown benchmark {unknown[0]!r}; choose from {', '.join(ALL_BENCHES)}")
    results: dict[str, Any] = {}
    for name in names:
        cmd = [sys.executable, "-m", "letac.cli.main", "bench", name, "--json"]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            results[name] = {"error": f"timed out after {timeout_s:.0f} s"}
            continue
        if done.returncode != 0:
            tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
            results[name] = {"error": tail}
            continue
        text = done.stdout
        try:
            results[name] = json.loads(text[text.index("{") :])
        except ValueError:
            results[name] = {"error": "no JSON object in the output"}
    print(json.dumps(results, indent=2, sort_keys=True))


def bench_sim(
    as_json: Annotated[
        bool, typer.Option("--json/--no-json", help="One JSON line (default) or indented.")
    ] = True,
    repeats: Annotated[int, typer.Option("--repeats", help="Repeats of each timing (median reported).")] = 5,
) -> None:
    """Simulator speed: renderer frames/s at 240x320 and the episode real-time factor (JSON)."""
    from letac.bench.sim import run_sim_benchmark

    result = run_sim_benchmark(repeats=repeats)
    typer.echo(json.dumps(result) if as_json else json.dumps(result, indent=2))


def bench_tactile(
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object (the default form).")] = True,
    repeats: Annotated[int, typer.Option("--repeats", help="Timing rounds (medians are reported).")] = 5,
    frames_per_contact: Annotated[
        int, typer.Option("--frames-per-contact", help="Frames per simulated grasp ramp.")
    ] = 10,
    accuracy: Annotated[
        bool, typer.Option("--accuracy/--no-accuracy", help="Also measure accuracy against ground truth.")
    ] = True,
) -> None:
    """Latency of the streaming features (markers + contact area + d) on 240x320 frames, and accuracy."""
    from letac.bench.tactile import benchmark_tactile

    if repeats < 1 or frames_per_contact < 1:
        raise ConfigError("bench tactile needs --repeats >= 1 and --frames-per-contact >= 1")
    result = benchmark_tactile(repeats=repeats, frames_per_contact=frames_per_contact, accuracy=accuracy)
    if as_json:
        typer.echo(json.dumps(result))
    else:
        for key, value in result.items():
            typer.echo(f"{key}: {value}")


def bench_mpc_layer(
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object (always JSON).")] = True,
    rounds: Annotated[int, typer.Option("--rounds", help="Interleaved rounds of ours vs qpth.")] = 5,
    ours_per_round: Annotated[
        int, typer.Option("--ours-per-round", help="Our timed passes per round.")
    ] = 100,
    qpth_per_round: Annotated[int, typer.Option("--qpth-per-round", help="qpth timed passes per round.")] = 6,
    no_qpth: Annotated[bool, typer.Option("--no-qpth", help="Skip the qpth baseline.")] = False,
    threads: Annotated[int, typer.Option("--threads", help="torch.set_num_threads for the run.")] = 1,
    seed: Annotated[int, typer.Option("--seed", help="Seed of parameters and inputs.")] = 0,
) -> None:
    """Forward+backward ms of the closed-form MPC layer vs qpth's QPFunction (M=20, N=15, float32 CPU)."""
    del json_out
    try:
        from letac.bench.mpc_layer import benchmark_mpc_layer
    except ImportError as exc:  # torch missing
        raise ConfigError(
            f"bench mpc-layer needs torch ({exc}); install letac with its learning extra"
        ) from None
    if not no_qpth:
        try:
            import qpth  # noqa: F401
        except ImportError:
            raise ConfigError("qpth is not installed; install the bench extra or pass --no-qpth") from None
    result = benchmark_mpc_layer(
        rounds=rounds,
        ours_per_round=ours_per_round,
        qpth_per_round=qpth_per_round,
        with_qpth=not no_qpth,
        threads=threads,
        seed=seed,
    )
    print(json.dumps(result))


def bench_qp(
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object (always JSON).")] = True,
    ticks: Annotated[int, typer.Option("--ticks", help="Realistic LeTac-MPC ticks to solve.")] = 2000,
    rounds: Annotated[int, typer.Option("--rounds", help="Interleaved rounds of DAQP vs OSQP.")] = 3,
    tolerance: Annotated[
        float, typer.Option("--tolerance", help="Max |x - quadprog| both solvers must meet (mm/s^2).")
    ] = 1e-5,
    seed: Annotated[
        int, typer.Option("--seed", help="Seed of the tick sequence and stand-in parameters.")
    ] = 0,
) -> None:
    """Deployed LeTac-MPC QP: DAQP (warm start, row scaling) vs OSQP at equal accuracy, same ticks."""
    from letac.bench.qp import benchmark_deployed_qp

    del json_out
    if ticks < 1 or rounds < 1 or not tolerance > 0:
        raise ConfigError("bench qp needs --ticks >= 1, --rounds >= 1 and --tolerance > 0")
    print(json.dumps(benchmark_deployed_qp(n_ticks=ticks, seed=seed, rounds=rounds, tolerance=tolerance)))


def bench_controller(
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object (always on).")] = True,
    checkpoint: Annotated[
        str | None, typer.Option(help="Model for letac (default: shipped checkpoint, else the stand-in).")
    ] = None,
    ticks: Annotated[int, typer.Option(help="Timed ticks per controller.")] = 2000,
    cpu: Annotated[int | None, typer.Option(help="Pin the process to this CPU core.")] = 1,
) -> None:
    """Per-tick time (perception + encoder + QP) of letac, mpc, pd and open-loop on simulator
    frames, QP times, and the ratio to OSQP on the same QPs; one JSON object."""
    del json_out
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {cpu})
        except OSError as exc:
            raise ConfigError(f"cannot pin to CPU {cpu} ({exc}); pass --cpu with an existing core") from None
    from letac.bench.controller import controller_benchmark
    from letac.runtime.records import json_ready

    result = controller_benchmark(checkpoint=checkpoint, ticks=ticks)
    print(json.dumps(json_ready(result)))


def bench_encoder_cmd(
    checkpoint: Annotated[
        Path | None,
        typer.Option("--checkpoint", help="Checkpoint or runtime file (default: letac-real-dev.pt)."),
    ] = None,
    repeats: Annotated[int, typer.Option("--repeats", help="Timed encodes per variant.")] = 300,
    height_px: Annotated[int, typer.Option("--height", help="Raw frame height.")] = 224,
    width_px: Annotated[int, typer.Option("--width", help="Raw frame width.")] = 224,
    threads: Annotated[int, typer.Option("--threads", help="torch CPU threads.")] = 1,
    train_steps: Annotated[
        int, typer.Option("--train-steps", help="Also time this many training steps (batch 64); 0: skip.")
    ] = 20,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = True,
) -> None:
    """Single-image CPU latency of the runtime encoder (TorchScript vs eager), one JSON object."""
    from letac.bench.encoder import benchmark_encoder
    from letac.learning.runtime import shipped_checkpoint

    path = checkpoint if checkpoint is not None else shipped_checkpoint("letac-real-dev")
    result = benchmark_encoder(
        path, repeats=repeats, frame_shape=(height_px, width_px), num_threads=threads, train_steps=train_steps
    )
    del as_json
    print(json.dumps(result, indent=2, sort_keys=True, allow_nan=True))


def bench_collect(
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object (always JSON).")] = True,
    trials: Annotated[int, typer.Option("--trials", help="Trials per object in the timed run.")] = 6,
    workers: WorkersOption = 0,
    repeats: Annotated[int, typer.Option("--repeats", help="Timed repeats (median reported).")] = 3,
) -> None:
    """frames_per_s of simulated collection with the process pool vs serial, same process."""
    from letac.bench.collect import bench_collect as run_bench

    del json_out
    print(json.dumps(run_bench(trials_per_object=trials, workers=workers, repeats=repeats)))


def bench_wsg50(
    json_output: bool = typer.Option(False, "--json", help="Print one JSON object (the default output too)."),
    goals: int = typer.Option(2000, "--goals", help="Script-mode goals timed one by one."),
    stream_s: float = typer.Option(2.0, "--stream-s", help="Seconds of streaming per stream measurement."),
    stream_target_hz: float = typer.Option(250.0, "--stream-hz", help="Target rate of the goal stream."),
    in_process: bool = typer.Option(False, "--in-process", help="Run the simulated server as a thread."),
) -> None:
    """Loopback round trip and sustained script-mode stream rate against the simulated WSG 50."""
    from letac.bench.wsg50 import WSG50BenchConfig, run_wsg50_bench

    if goals < 10 or stream_s <= 0 or stream_target_hz <= 0:
        raise InputError("need --goals >= 10, --stream-s > 0 and --stream-hz > 0")
    del json_output  # the output is always one JSON object
    result = run_wsg50_bench(
        WSG50BenchConfig(
            goals=goals, stream_s=stream_s, stream_target_hz=stream_target_hz, server_in_process=in_process
        )
    )
    typer.echo(json.dumps(result))


def register(groups: CliGroups) -> None:
    """Add ``letac bench all``, ``sim``, ``tactile``, ``mpc-layer``, ``qp``, ``controller``,
    ``encoder``, ``collect`` and ``wsg50``."""
    groups.bench.command("all")(bench_all_cmd)
    groups.bench.command("sim")(bench_sim)
    groups.bench.command("tactile")(bench_tactile)
    groups.bench.command("mpc-layer")(bench_mpc_layer)
    groups.bench.command("qp")(bench_qp)
    groups.bench.command("controller")(bench_controller)
    groups.bench.command("encoder")(bench_encoder_cmd)
    groups.bench.command("collect")(bench_collect)
    groups.bench.command("wsg50")(bench_wsg50)
