"""Run a suite's trials on a process pool (or Ray), resumably, and write the report.

Each finished trial writes ``trials/<trial_id>.json`` (spec + metrics) and ``.npz`` (traces)
atomically; a rerun of the same command skips trials whose JSON exists, so an interrupted run
resumes where it stopped. The resolved run configuration is saved as ``run.json`` and a rerun
with a different configuration into the same folder is refused (use another --out or --force).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from letac.config import atomic_write_text
from letac.errors import DataError, RunInterrupted
from letac.experiments.suites import Suite, TrialSpec
from letac.outputs import claim_output_dir
from letac.parallel import resolve_workers, run_jobs

__all__ = ["RunConfig", "is_run_dir", "load_finished", "run_suite"]


@dataclass(frozen=True, slots=True)
class RunConfig:
    """Everything that determines a suite run's results (saved as run.json)."""

    suite: str
    trials: int
    seed: int
    controllers: tuple[str, ...]
    checkpoint: str | None
    objects_file: str | None
    code_version: str
    sensor_profile: str | None = None


TrialFunction = Callable[[TrialSpec, RunConfig, Path], dict[str, Any]]


def load_finished(run_dir: Path) -> dict[str, dict[str, Any]]:
    """Results of the trials already finished in ``run_dir``, keyed by trial id."""
    out: dict[str, dict[str, Any]] = {}
    trial_dir = run_dir / "trials"
    if not trial_dir.is_dir():
        return out
    for path in sorted(trial_dir.glob("*.json")):
        try:
            out[path.stem] = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # a torn file cannot exist (atomic writes) but be safe: rerun that trial
    return out


def is_run_dir(path: Path) -> bool:
    """Whether ``path`` is a suite run folder letac made: its ``run.json`` is a saved
    :class:`RunConfig` (a JSON object with at least the fields ``suite`` and ``code_version``)."""
    try:
        saved = json.loads((path / "run.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(saved, dict) and {"suite", "code_version"} <= saved.keys()


def _prepare_dir(run_dir: Path, config: RunConfig, force: bool) -> None:
    cfg_path = run_dir / "run.json"
    wanted = json.loads(json.dumps(asdict(config)))
    if claim_output_dir(run_dir, force=force, is_ours=is_run_dir, what="letac run folder"):
        have = json.loads(cfg_path.read_text())
        if have != wanted:
            diff = sorted(k for k in wanted if have.get(k) != wanted[k])
            raise DataError(
                f"{run_dir} holds a run with different settings ({', '.join(diff)}); "
                "use another --out, the same settings to resume, or --force to start over"
            )
    (run_dir / "trials").mkdir(parents=True, exist_ok=True)
    (run_dir / "strips").mkdir(parents=True, exist_ok=True)
    atomic_write_text(cfg_path, json.dumps(wanted, indent=1, sort_keys=True))


def _run_one(job: tuple[TrialFunction, TrialSpec, RunConfig, Path]) -> dict[str, Any]:
    """Worker entry point: run one trial, then write its JSON (the mark of a finished trial)."""
    fn, spec, config, run_dir = job
    result = fn(spec, config, run_dir)
    atomic_write_text(run_dir / "trials" / f"{spec.trial_id}.json", json.dumps(result, sort_keys=True))
    return result


def run_suite(
    suite: Suite,
    config: RunConfig,
    run_dir: Path,
    trial_fn: TrialFunction,
    *,
    workers: int = 0,
    ray_address: str | None = None,
    force: bool = False,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run every unfinished trial of ``suite``; return all trial results in suite order.

    ``workers``: as ``--workers`` everywhere (:func:`letac.parallel.resolve_workers`: 0 = one
    per CPU, 1 = serial).

    On Ctrl-C the queued trials are cancelled and those in flight ended (letac.parallel), and
    :class:`~letac.errors.RunInterrupted` says how many trials are done; rerunning the same
    call resumes from them.
    """
    n_workers = resolve_workers(workers)
    _prepare_dir(run_dir, config, force)
    specs = suite.trials()
    done = load_finished(run_dir)
    todo: Sequence[TrialSpec] = [s for s in specs if s.trial_id not in done]

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, disable=not progress, transient=False) as bar:
        task = bar.add_task(f"{suite.name} trials", total=len(specs), completed=len(specs) - len(todo))

        def finished(job: tuple[TrialFunction, TrialSpec, RunConfig, Path], result: dict[str, Any]) -> None:
            done[job[1].trial_id] = result
            bar.advance(task)

        jobs = [(trial_fn, s, config, run_dir) for s in todo]
        try:
            run_jobs(_run_one, jobs, finished, workers=n_workers, ray_address=ray_address)
        except KeyboardInterrupt:
            bar.stop()
            # Counted on disk: a worker may have written its trial before its result came back.
            on_disk = load_finished(run_dir)
            n_done = sum(1 for s in specs if s.trial_id in on_disk)
            raise RunInterrupted(
                f"{n_done} of {len(specs)} trials done; rerun the same command to resume"
            ) from None
    return [done[s.trial_id] for s in specs]
