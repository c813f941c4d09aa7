"""CLI benchmarks of the MPC pieces: ``letac bench mpc-layer`` and ``letac bench qp``.

Each prints one JSON object (medians and p99s, with the baseline run side by side in the same
process). Heavy imports (torch, solvers) happen inside the commands.
"""

from __future__ import annotations

import json
from typing import Annotated

import typer

from letac.cli.main import CliGroups
from letac.errors import ConfigError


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
        from letac.learning.perf_layer import benchmark_mpc_layer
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
    from letac.control.perf import benchmark_deployed_qp

    del json_out
    if ticks < 1 or rounds < 1 or not tolerance > 0:
        raise ConfigError("bench qp needs --ticks >= 1, --rounds >= 1 and --tolerance > 0")
    print(json.dumps(benchmark_deployed_qp(n_ticks=ticks, seed=seed, rounds=rounds, tolerance=tolerance)))


def register(groups: CliGroups) -> None:
    """Add ``bench mpc-layer`` and ``bench qp``."""
    groups.bench.command("mpc-layer")(bench_mpc_layer)
    groups.bench.command("qp")(bench_qp)
