"""``letac evaluate`` and ``letac demo`` as library functions: build the suite, run it, report.

Honesty rules (issue 7): object parameters come from the catalogue, controller parameters are the
paper's, no per-object or per-experiment special case exists anywhere; a user's ``--objects-file``
adds held-out objects that run through exactly the same code.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from letac.errors import ConfigError
from letac.experiments.report import SuiteSummary, write_report
from letac.experiments.runner import RunConfig, run_suite
from letac.experiments.suites import build_suite, describe_suite
from letac.experiments.trial import run_paper_trial
from letac.version import code_version

__all__ = ["EvaluationResult", "default_checkpoint", "evaluate"]

NOTES_MD = (
    "Simulated rerun of the paper's Sec. V with letac's GelSight simulator and grasp physics. "
    "Forces are the simulator's true grip force, mean ± std over the trials after the width "
    "settles (or over the second half of the contact when it never settles). Paper values are "
    "from real hardware (Xu & She, T-RO 2024) and are shown for comparison only; nothing was tuned "
    "to match them."
)


def checkpoint_note(ckpt: Path | None) -> str:
    """The report's sentence on the LeTac-MPC model: its file and the command it was trained
    with (from the checkpoint's own record), so a reader sees whether it learnt on real or
    simulated frames."""
    if ckpt is None:
        return ""
    from letac.errors import LetacError
    from letac.learning.checkpoint import load_checkpoint

    try:
        info = load_checkpoint(ckpt).info
    except LetacError:
        return f"The LeTac-MPC checkpoint is {ckpt.name}."
    command = str(info.get("command", "")).strip()
    frames, trials = info.get("n_train_frames"), info.get("n_train_trials")
    size = f" ({trials} trials, {frames} frames)" if frames and trials else ""
    trained = f", trained with `{command}`{size}" if command else ""
    return f"The LeTac-MPC checkpoint is {ckpt.name}{trained}."


class EvaluationResult:
    """What an evaluation produced: the summary, its folder, and the wall time."""

    def __init__(self, summary: SuiteSummary, run_dir: Path, wall_s: float, n_trials: int) -> None:
        self.summary = summary
        self.run_dir = run_dir
        self.wall_s = wall_s
        self.n_trials = n_trials


def default_checkpoint() -> Path:
    """The shipped simulated-data checkpoint (``letac-sim-blocks.pt``)."""
    from letac.learning.runtime import shipped_checkpoint

    return shipped_checkpoint("letac-sim-blocks")


def evaluate(
    *,
    suite_name: str,
    out_dir: Path,
    trials: int = 10,
    seed: int = 0,
    controllers: Sequence[str] | None = None,
    objects_file: Path | None = None,
    sensor_profile: str | None = None,
    experiments: Sequence[str] | None = None,
    objects: Sequence[str] | None = None,
    checkpoint: Path | None = None,
    workers: int = 0,
    ray_address: str | None = None,
    force: bool = False,
    progress: bool = True,
    on_plan: Callable[[str], None] | None = None,
) -> EvaluationResult:
    """Run a suite (resuming a partial run in ``out_dir``) and write its report.

    ``sensor_profile``: render on a real sensor's profile (a profile TOML, or "default" for the
    shipped one); None: the synthetic sensor.
    ``experiments`` / ``objects`` narrow the suite to those experiments / objects (the trials
    kept are identical to the whole suite's, so narrowed runs and whole runs share results).
    ``workers``: 0 = one process per CPU, 1 = serial. ``on_plan`` receives one line saying what
    will run (experiments, objects, controllers, trials) before the first trial starts.
    """
    from letac.control.registry import PAPER_CONTROLLERS
    from letac.runtime.sim_run import load_objects

    ctrls = tuple(controllers) if controllers else PAPER_CONTROLLERS
    unknown = [c for c in ctrls if c not in PAPER_CONTROLLERS]
    if unknown:
        raise ConfigError(f"unknown controller {unknown[0]!r}; choose from {', '.join(PAPER_CONTROLLERS)}")
    if trials < 1:
        raise ConfigError(f"--trials must be >= 1, got {trials}")
    extra: list[str] = []
    if objects_file is not None:
        from letac.physics.objects import load_objects_toml

        extra = sorted(load_objects_toml(objects_file))
    known = load_objects(objects_file)
    suite = build_suite(
        suite_name,
        trials=trials,
        seed=seed,
        controllers=ctrls,
        extra_objects=extra,
        experiments=experiments,
        objects=objects,
    )
    missing = sorted({s.object_name for s in suite.trials()} - set(known))
    if missing:
        raise ConfigError(f"object {missing[0]!r} is not in the catalogue; add it with --objects-file FILE")
    ckpt: Path | None = None
    if "letac" in ctrls:
        ckpt = Path(checkpoint) if checkpoint is not None else default_checkpoint()
        if not ckpt.is_file():
            raise ConfigError(f"checkpoint {ckpt} not found; pass --checkpoint PATH")
    config = RunConfig(
        suite=suite_name,
        trials=trials,
        seed=seed,
        controllers=ctrls,
        checkpoint=str(ckpt.resolve()) if ckpt else None,
        objects_file=str(Path(objects_file).resolve()) if objects_file else None,
        code_version=code_version().removesuffix(".dirty"),
        sensor_profile=sensor_profile
        if sensor_profile in (None, "default")
        else str(Path(str(sensor_profile)).resolve()),
    )
    if on_plan is not None:
        on_plan(describe_suite(suite))
    t0 = time.perf_counter()
    results = run_suite(
        suite,
        config,
        out_dir,
        run_paper_trial,
        workers=workers,
        ray_address=ray_address,
        force=force,
        progress=progress,
    )
    wall = time.perf_counter() - t0
    from letac.runtime.sim_run import make_trajectory

    suite_objects = {s.object_name for s in suite.trials()}
    meta: dict[str, Any] = asdict(config) | {
        "controllers": list(ctrls),
        "experiments": [exp.name for exp in suite.experiments],
        "objects": sorted(suite_objects),
        "notes_md": "\n\n".join(p for p in (NOTES_MD, checkpoint_note(ckpt)) if p),
        "n_trials": len(results),
        "response": _letac_response(ckpt, suite, known, config.sensor_profile) if ckpt is not None else None,
    }
    summary = write_report(
        out_dir,
        results,
        meta,
        objects={name: known[name] for name in suite_objects},
        trajectories={exp.name: make_trajectory(exp.trajectory) for exp in suite.experiments},
    )
    return EvaluationResult(summary, out_dir, wall, len(results))


def _letac_response(
    ckpt: Path, suite: Any, known: dict[str, Any], sensor_profile: str | None
) -> dict[str, Any] | None:
    """The LeTac-MPC model's response (``letac.learning.response.model_response`` at its default
    forces, nominal objects) on the objects of the suite's force-table experiments, on the
    suite's sensor (``sensor_profile``, None: the synthetic one): the evidence the report's
    differences section quotes. None when the suite has no such experiment."""
    from letac.experiments.report import is_success_experiment
    from letac.learning.response import DEFAULT_FORCES_N, model_response
    from letac.runtime.sim_run import profiled_sensor

    names: dict[str, None] = {}
    for exp in suite.experiments:
        if not is_success_experiment(exp.name):
            names.update(dict.fromkeys(exp.objects))
    if not names:
        return None
    sensor = profiled_sensor(sensor_profile, 0) if sensor_profile is not None else None
    table = model_response(ckpt, {name: known[name] for name in names}, DEFAULT_FORCES_N, sensor=sensor)
    return table.to_json_dict()
