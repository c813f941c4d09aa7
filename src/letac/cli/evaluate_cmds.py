"""``letac evaluate`` (the paper's experiments) and ``letac demo`` (a reduced suite, < 5 min)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from letac.cli.main import CliGroups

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


def evaluate_cmd(
    out: Annotated[Path, typer.Option("--out", help="Run folder (resumed if it holds the same run).")],
    suite: Annotated[str, typer.Option("--suite", help="paper | demo")] = "paper",
    trials: Annotated[int, typer.Option("--trials", help="Trials per object and controller.")] = 10,
    controllers: Annotated[
        list[str] | None, typer.Option("--controllers", help="Subset of letac, mpc, pd, open-loop.")
    ] = None,
    objects: Annotated[Path | None, typer.Option("--objects", help="TOML file of extra objects.")] = None,
    checkpoint: Annotated[Path | None, typer.Option("--checkpoint", help="LeTac-MPC checkpoint.")] = None,
    workers: Annotated[
        int | None, typer.Option("--workers", help="Process-pool size (default: cores).")
    ] = None,
    ray_address: Annotated[str | None, typer.Option("--ray-address", help="Run trials on Ray.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Base seed of the trial randomisation.")] = 0,
    force: Annotated[bool, typer.Option("--force", help="Delete an existing run folder first.")] = False,
) -> None:
    """Run the paper's experiments in simulation and write results.json, summary.md, report.html."""
    from letac.bench.evaluate import evaluate

    result = evaluate(
        suite_name=suite,
        out_dir=out,
        trials=trials,
        seed=seed,
        controllers=controllers,
        objects_file=objects,
        checkpoint=checkpoint,
        workers=workers,
        ray_address=ray_address,
        force=force,
    )
    print_tables(result.summary)
    typer.echo(f"{result.n_trials} trials in {result.wall_s:.0f} s; report: {out / 'report.html'}")


def demo_cmd(
    out: Annotated[Path, typer.Option("--out", help="Run folder.")] = Path("runs/demo"),
    full: Annotated[bool, typer.Option("--full", help="The whole paper suite (10 trials).")] = False,
    workers: Annotated[int | None, typer.Option("--workers", help="Process-pool size.")] = None,
    force: Annotated[bool, typer.Option("--force", help="Start over in --out.")] = False,
) -> None:
    """The demo: the shipped simulated-data checkpoint on a reduced suite, tables and a report."""
    from letac.bench.evaluate import evaluate

    result = evaluate(
        suite_name="paper" if full else "demo",
        out_dir=out,
        trials=10 if full else 2,
        workers=workers,
        force=force,
    )
    print_tables(result.summary)
    typer.echo(
        f"{result.n_trials} trials in {result.wall_s:.0f} s; report: {(out / 'report.html').resolve()}"
    )


def register(groups: CliGroups) -> None:
    """Add ``evaluate`` and ``demo``."""
    groups.root.command("evaluate")(evaluate_cmd)
    groups.root.command("demo")(demo_cmd)
