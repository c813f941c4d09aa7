"""Run a suite's trials on a process pool (or Ray), resumably, and write the report.

Each finished trial writes ``trials/<trial_id>.json`` (spec + metrics) and ``.npz`` (traces)
atomically; a rerun of the same command skips trials whose JSON exists, so an interrupted run
resumes where it stopped. The resolved run configuration is saved as ``run.json`` and a rerun
with a different configuration into the same folder is refused (use another --out or --force).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from letac.bench.suites import Suite, TrialSpec
from letac.config import atomic_write_text
from letac.errors import ConfigError, DataError
from letac.outputs import claim_output_dir
from letac.ray_cluster import connect_ray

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


def _run_one(fn: TrialFunction, spec: TrialSpec, config: RunConfig, run_dir: Path) -> dict[str, Any]:
    result = fn(spec, config, run_dir)
    atomic_write_text(run_dir / "trials" / f"{spec.trial_id}.json", json.dumps(result, sort_keys=True))
    return result


def run_suite(
    suite: Suite,
    config: RunConfig,
    run_dir: Path,
    trial_fn: TrialFunction,
    *,
    workers: int | None = None,
    ray_address: str | None = None,
    force: bool = False,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run every unfinished trial of ``suite``; return all trial results in suite order."""
    _prepare_dir(run_dir, config, force)
    specs = suite.trials()
    done = load_finished(run_dir)
    todo: Sequence[TrialSpec] = [s for s in specs if s.trial_id not in done]
    n_workers = workers if workers is not None else max(1, (os.cpu_count() or 1))
    if n_workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {n_workers}")

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, disable=not progress, transient=False) as bar:
        task = bar.add_task(f"{suite.name} trials", total=len(specs), completed=len(specs) - len(todo))
        if ray_address is not None:
            _run_ray(todo, config, run_dir, trial_fn, ray_address, done, bar, task)
        elif n_workers == 1 or len(todo) <= 1:
            for spec in todo:
                done[spec.trial_id] = _run_one(trial_fn, spec, config, run_dir)
                bar.advance(task)
        else:
            with ProcessPoolExecutor(max_workers=n_workers) as pool:
                pending: dict[Future[dict[str, Any]], TrialSpec] = {
                    pool.submit(_run_one, trial_fn, s, config, run_dir): s for s in todo
                }
                while pending:
                    finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        spec = pending.pop(fut)
                        done[spec.trial_id] = fut.result()
                        bar.advance(task)
    return [done[s.trial_id] for s in specs]


def _run_ray(
    todo: Sequence[TrialSpec],
    config: RunConfig,
    run_dir: Path,
    trial_fn: TrialFunction,
    address: str,
    done: dict[str, dict[str, Any]],
    bar: Any,
    task: Any,
) -> None:
    ray = connect_ray(address)
    remote = ray.remote(_run_one)
    refs = {remote.remote(trial_fn, s, config, run_dir): s for s in todo}
    while refs:
        ready, _ = ray.wait(list(refs), num_returns=1)
        for ref in ready:
            spec = refs.pop(ref)
            done[spec.trial_id] = ray.get(ref)
            bar.advance(task)
