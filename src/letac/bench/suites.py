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

from letac.bench.paper_reference import DAILY_OBJECTS, PAPER_CONTROLLERS
from letac.config import require
from letac.errors import ConfigError

__all__ = ["Experiment", "Suite", "TrialSpec", "build_suite", "trial_seed"]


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


def build_suite(
    name: str,
    *,
    trials: int = 10,
    seed: int = 0,
    controllers: Sequence[str] | None = None,
    extra_objects: Sequence[str] = (),
) -> Suite:
    """The ``paper`` suite (Sec. V) or the reduced ``demo`` suite.

    ``extra_objects`` (e.g. the objects of a user's ``--objects`` file) are added to the daily
    grasping experiment and run through exactly the same code as the paper's objects.
    """
    ctrls = tuple(controllers) if controllers else PAPER_CONTROLLERS
    daily = tuple(DAILY_OBJECTS) + tuple(o for o in extra_objects if o not in DAILY_OBJECTS)
    experiments: tuple[Experiment, ...]
    if name == "paper":
        experiments = (
            Experiment("daily", "transport", daily, ctrls, trials),
            Experiment("shaking", "shake", ("box_of_beads",), ctrls, trials),
            Experiment("collision", "collision", ("screwdriver",), ctrls, trials),
            Experiment(
                "egg", "transport", ("peeled_egg",), tuple(c for c in ctrls if c == "letac") or ctrls, trials
            ),
        )
    elif name == "demo":
        n = max(1, min(trials, 2))
        experiments = (
            Experiment("daily", "transport", daily, ctrls, 1),
            Experiment("shaking", "shake", ("box_of_beads",), ctrls, n),
            Experiment("collision", "collision", ("screwdriver",), ctrls, n),
        )
    else:
        raise ConfigError(f"unknown suite {name!r}; use 'paper' or 'demo'")
    return Suite(name=name, seed=seed, experiments=experiments)
