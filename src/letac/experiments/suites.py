"""Experiment suites: which objects, trajectories and controllers, and the seeds of every trial.

The paper's evaluation (Sec. V; DESIGN.md section 7) as data. Every controller of an experiment
gets the SAME trial seeds (the seed depends on suite seed, experiment, object and trial index,
never on the controller), so controllers are compared on identical hand-overs, property jitter and
sensor noise. Held-out objects from a user's ``--objects`` file run through exactly this code.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

from letac.config import require
from letac.errors import ConfigError
from letac.experiments.paper_reference import DAILY_OBJECTS, PAPER_CONTROLLERS

__all__ = [
    "DEMO_DAILY_TRIALS",
    "DEMO_MAX_TRIALS",
    "Experiment",
    "Suite",
    "TrialSpec",
    "build_suite",
    "describe_suite",
    "trial_seed",
]


@dataclass(frozen=True, slots=True)
class Experiment:
    """One experiment: objects x controllers x trials on one arm trajectory.

    An episode lasts the hand-over, the trajectory and a settling time after it (see
    :func:`letac.runtime.sim_run.run_sim_episode`), or ends 0.5 s after a drop or breakage.
    """

    name: str
    trajectory: str
    objects: tuple[str, ...]
    controllers: tuple[str, ...]
    trials: int

    def __post_init__(self) -> None:
        require(self.trials >= 1, f"experiment {self.name}: trials must be >= 1, got {self.trials}")
        require(len(self.objects) > 0 and len(self.controllers) > 0, f"experiment {self.name} is empty")


@dataclass(frozen=True, slots=True)
class TrialSpec:
    """One episode to run. ``trial_id`` names its result file."""

    experiment: str
    trajectory: str
    object_name: str
    controller: str
    trial_index: int
    seed: int

    @property
    def trial_id(self) -> str:
        """Stable file-name-safe id, e.g. ``daily__tomato__pd__03``."""
        return f"{self.experiment}__{self.object_name}__{self.controller}__{self.trial_index:02d}"


@dataclass(frozen=True, slots=True)
class Suite:
    """A named set of experiments with one base seed."""

    name: str
    seed: int
    experiments: tuple[Experiment, ...]

    def trials(self) -> list[TrialSpec]:
        """Every trial of the suite, in a fixed order."""
        out: list[TrialSpec] = []
        for exp in self.experiments:
            for obj in exp.objects:
                for ctrl in exp.controllers:
                    for k in range(exp.trials):
                        out.append(
                            TrialSpec(
                                experiment=exp.name,
                                trajectory=exp.trajectory,
                                object_name=obj,
                                controller=ctrl,
                                trial_index=k,
                                seed=trial_seed(self.seed, exp.name, obj, k),
                            )
                        )
        return out


def trial_seed(base_seed: int, experiment: str, object_name: str, trial_index: int) -> int:
    """Seed of one trial; independent of the controller by construction."""
    digest = hashlib.sha256(f"{base_seed}/{experiment}/{object_name}/{trial_index}".encode()).digest()
    return int.from_bytes(digest[:8], "little") & 0x7FFF_FFFF_FFFF_FFFF


#: Trials per object and controller of the ``demo`` suite: the daily objects once each, the
#: shaking and collision experiments ``min(--trials, DEMO_MAX_TRIALS)`` times (the demo's budget is
#: a few minutes; ``--suite paper`` runs every experiment ``--trials`` times).
DEMO_DAILY_TRIALS = 1
DEMO_MAX_TRIALS = 2


def build_suite(
    name: str,
    *,
    trials: int = 10,
    seed: int = 0,
    controllers: Sequence[str] | None = None,
    extra_objects: Sequence[str] = (),
    experiments: Sequence[str] | None = None,
    objects: Sequence[str] | None = None,
) -> Suite:
    """The ``paper`` suite (Sec. V) or the reduced ``demo`` suite, optionally narrowed.

    ``extra_objects`` (e.g. the objects of a user's ``--objects-file``) are added to the daily
    grasping experiment and run through exactly the same code as the paper's objects.
    ``experiments`` keeps only the named experiments, ``objects`` only the named objects in each
    (an experiment left without objects is dropped); trial seeds do not depend on either, so a
    narrowed run's trials are exactly those of the whole suite.
    """
    ctrls = tuple(controllers) if controllers else PAPER_CONTROLLERS
    daily = tuple(DAILY_OBJECTS) + tuple(o for o in extra_objects if o not in DAILY_OBJECTS)
    chosen: tuple[Experiment, ...]
    if name == "paper":
        chosen = (
            Experiment("daily", "transport", daily, ctrls, trials),
            Experiment("shaking", "shake", ("box_of_beads",), ctrls, trials),
            Experiment("collision", "collision", ("screwdriver",), ctrls, trials),
            Experiment(
                "egg", "transport", ("peeled_egg",), tuple(c for c in ctrls if c == "letac") or ctrls, trials
            ),
        )
    elif name == "demo":
        n = max(1, min(trials, DEMO_MAX_TRIALS))
        chosen = (
            Experiment("daily", "transport", daily, ctrls, DEMO_DAILY_TRIALS),
            Experiment("shaking", "shake", ("box_of_beads",), ctrls, n),
            Experiment("collision", "collision", ("screwdriver",), ctrls, n),
        )
    else:
        raise ConfigError(f"unknown suite {name!r}; use 'paper' or 'demo'")
    if experiments is not None:
        names = [e.name for e in chosen]
        unknown = [e for e in experiments if e not in names]
        if unknown:
            raise ConfigError(
                f"--experiments: no experiment {unknown[0]!r} in the {name} suite; "
                f"choose from {', '.join(names)}"
            )
        chosen = tuple(e for e in chosen if e.name in experiments)
    if objects is not None:
        present = {o for e in chosen for o in e.objects}
        unknown = [o for o in objects if o not in present]
        if unknown:
            raise ConfigError(
                f"--objects: {unknown[0]!r} is in none of the chosen experiments; "
                f"choose from {', '.join(sorted(present))} (or add it with --objects-file)"
            )
        chosen = tuple(
            Experiment(e.name, e.trajectory, kept, e.controllers, e.trials)
            for e in chosen
            if (kept := tuple(o for o in e.objects if o in objects))
        )
    return Suite(name=name, seed=seed, experiments=chosen)


def describe_suite(suite: Suite) -> str:
    """One line of what a suite runs, e.g. ``daily: 10 objects x 2 controllers x 1 trial; ...``."""
    parts = []
    for e in suite.experiments:
        s_obj = "object" if len(e.objects) == 1 else "objects"
        s_ctrl = "controller" if len(e.controllers) == 1 else "controllers"
        s_tr = "trial" if e.trials == 1 else "trials"
        parts.append(
            f"{e.name}: {len(e.objects)} {s_obj} x {len(e.controllers)} {s_ctrl} x {e.trials} {s_tr}"
        )
    return f"{suite.name} suite, {len(suite.trials())} trials ({'; '.join(parts)})"
