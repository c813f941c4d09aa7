"""``letac evaluate`` (the paper's experiments) and ``letac demo`` (a reduced suite, < 5 min)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from letac.cli.main import CliGroups
from letac.cli.options import ObjectsFileOption, SensorProfileOption, WorkersOption, split_names

__all__ = ["print_tables", "register"]


def print_tables(summary: Any) -> None:
    """The force table and success rates in the terminal (rich), ours beside the paper's."""
    from rich.console import Console
    from rich.table import Table

    from letac.bench.paper_reference import PAPER_DAILY_FORCE, PAPER_SUCCESS
    from letac.bench.report import is_success_experiment

    console = Console(width=200)
    for exp in summary.experiments():
        objs = summary.objects(exp)
        if is_success_experiment(exp):
            table = Table(title=f"{exp} ({objs[0]}): successes, ours vs paper")
            for col in ("controller", "ours", "paper", "details"):
                table.add_column(col)
            for ctrl in summary.controllers:
                cell = summary.cells.get((exp, objs[0], ctrl))
                if cell is None:
                    continue
                successes = PAPER_SUCCESS.get(exp, {}).get(ctrl)
                table.add_row(
                    ctrl,
                    f"{cell.n_success}/{cell.n_trials}",
                    "-" if successes is None else f"{successes}/10",
                    cell.text(),
                )
            console.print(table)
            continue
        table = Table(title=f"{exp}: grip force after stabilisation (ours / paper); * = lowest force")
        table.add_column("object")
        for ctrl in summary.controllers:
            table.add_column(ctrl)
        for obj in objs:
            row = [obj]
            best = summary.lowest_force_controller(exp, obj)
            for ctrl in summary.controllers:
                cell = summary.cells.get((exp, obj, ctrl))
                paper = PAPER_DAILY_FORCE.get(ctrl, {}).get(obj)
                ours = cell.text() if cell else "-"
                mark = "*" if best == ctrl else ""
                row.append(f"{mark}{ours}\n[dim]{paper.text() if paper else '-'}[/dim]")
            table.add_row(*row)
        console.print(table)


#: The sizes of the demo suite, as ``letac.bench.suites`` builds it (DEMO_DAILY_TRIALS,
#: DEMO_MAX_TRIALS; tests/bench/test_metrics_and_suites.py ties the two). Literal here so the
#: CLI starts without importing numpy.
SUITE_HELP = (
    "paper: Sec. V, every experiment --trials times per object and controller; demo: the daily "
    "objects 1 trial each, shaking and collision min(--trials, 2) (a few minutes)."
)


def _announce(line: str) -> None:
    typer.echo(f"running the {line}")


def evaluate_cmd(
    out: Annotated[Path, typer.Option("--out", help="Run folder (resumed if it holds the same run).")],
    suite: Annotated[str, typer.Option("--suite", help=SUITE_HELP)] = "paper",
    trials: Annotated[int, typer.Option("--trials", help="Trials per object and controller.")] = 10,
    controllers: Annotated[
        list[str] | None,
        typer.Option(
            "--controllers",
            help="Subset of letac, mpc, pd, open-loop (repeat the option or separate by commas).",
        ),
    ] = None,
    experiments: Annotated[
        list[str] | None,
        typer.Option(
            "--experiments",
            help="Only these experiments (daily, shaking, collision, egg; commas or repeats).",
        ),
    ] = None,
    objects: Annotated[
        list[str] | None,
        typer.Option("--objects", help="Only these objects (catalogue names; commas or repeats)."),
    ] = None,
    objects_file: ObjectsFileOption = None,
    checkpoint: Annotated[Path | None, typer.Option("--checkpoint", help="LeTac-MPC checkpoint.")] = None,
    sensor_profile: SensorProfileOption = None,
    workers: WorkersOption = 0,
    ray_address: Annotated[str | None, typer.Option("--ray-address", help="Run trials on Ray.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Base seed of the trial randomisation.")] = 0,
    force: Annotated[
        bool, typer.Option("--force", help="Replace a letac run folder in --out (never any other folder).")
    ] = False,
) -> None:
    """Run the paper's experiments in simulation and write results.json, summary.md, report.html.

    Objects of --objects-file join the daily experiment; --experiments and --objects narrow the
    suite (its trials and seeds stay those of the whole suite, so a narrowed run resumes into a
    whole one in the same --out only with the same selection)."""
    from letac.bench.evaluate import evaluate

    result = evaluate(
        suite_name=suite,
        out_dir=out,
        trials=trials,
        seed=seed,
        controllers=split_names(controllers, "--controllers"),
        objects_file=objects_file,
        experiments=split_names(experiments, "--experiments"),
        objects=split_names(objects, "--objects"),
        sensor_profile=sensor_profile,
        checkpoint=checkpoint,
        workers=workers,
        ray_address=ray_address,
        force=force,
        on_plan=_announce,
    )
    print_tables(result.summary)
    typer.echo(f"{result.n_trials} trials in {result.wall_s:.0f} s; report: {out / 'report.html'}")


def demo_cmd(
    out: Annotated[Path, typer.Option("--out", help="Run folder.")] = Path("runs/demo"),
    full: Annotated[bool, typer.Option("--full", help="The whole paper suite (10 trials).")] = False,
    workers: WorkersOption = 0,
    force: Annotated[
        bool, typer.Option("--force", help="Replace a letac run folder in --out (never any other folder).")
    ] = False,
) -> None:
    """The demo: the shipped simulated-data checkpoint on a reduced suite, tables and a report.

    The demo suite runs each daily object once and the shaking and collision experiments twice,
    per controller (letac, mpc, pd, open-loop); --full runs the paper suite with 10 trials."""
    from letac.bench.evaluate import evaluate

    result = evaluate(
        suite_name="paper" if full else "demo",
        out_dir=out,
        trials=10 if full else 2,
        workers=workers,
        force=force,
        on_plan=_announce,
    )
    print_tables(result.summary)
    typer.echo(
        f"{result.n_trials} trials in {result.wall_s:.0f} s; report: {(out / 'report.html').resolve()}"
    )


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
    import json
    import subprocess
    import sys

    del json_out
    names = tuple(only) if only else ALL_BENCHES
    unknown = [n for n in names if n not in ALL_BENCHES]
    if unknown:
        from letac.errors import ConfigError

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


def register(groups: CliGroups) -> None:
    """Add ``evaluate``, ``demo`` and ``bench all``."""
    groups.root.command("evaluate")(evaluate_cmd)
    groups.root.command("demo")(demo_cmd)
    groups.bench.command("all")(bench_all_cmd)
