"""Where a suite run differs from the paper, with the measured evidence of why.

The report must say where our results differ from the paper's and why. This module finds the
differences cell by cell (:func:`find_differences`) and attaches evidence measured in this run or
in the simulator, never a guess:

* from the cell's trials: the failure kinds, the median peak grip force, the median slip;
* from the object: the grip force the experiment's arm motion needs to hold it,
  F_hold = max_t |m (g - a(t))| / (mu_g + mu_d) (the world's stick condition, contents counted as
  shell mass), and its damage limit;
* for LeTac-MPC on a force-table experiment, when the run measured it: the model's response on
  the object (:func:`letac.learning.response.model_response`): whether the sensor showed the
  contact at each force, and the predicted terminal travel there (< 0 closes, > 0 opens).

Symbols (code name -> unit):

============  ====================  ==========================================================
symbol        code name             meaning
============  ====================  ==========================================================
F_hold        ``hold_force_n``      N, grip force the trajectory's peak load needs (stick)
m             ``mass_kg``           kg, shell mass plus contents (they load the shell)
a(t)          ``state_xz``          m/s^2, arm acceleration in the pad plane (x, z)
mu_g + mu_d   ``mu_gel + mu_dummy`` -, static friction of the gel and the dummy finger
F_peak        ``peak_force_n``      N, median over the failed trials of each trial's peak force
travel        ``travel_mm``         mm, predicted terminal travel of the model at a force
============  ====================  ==========================================================
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from letac.experiments.paper_reference import PAPER_DAILY_FORCE, PAPER_SUCCESS
from letac.physics.objects import ObjectSpec

__all__ = [
    "FORCE_RATIO_REPORTED",
    "KNOWN_GAPS_MD",
    "Difference",
    "find_differences",
    "hold_force_n",
    "lowest_force_tally",
    "paper_lowest_force_tally",
]

GRAVITY_M_S2 = 9.81

#: What the simulator does not model that the differences point to, and what would close each
#: gap (docs/experiments.md has the measurements behind them). Shown under the differences.
KNOWN_GAPS_MD = (
    "Gaps of the simulator and the model that the evidence above points to, and what would close "
    "them (docs/experiments.md has the measurements): (1) a flat face larger than the pad presses "
    "the gel uniformly, so the rendered frame shows no slope and no visible contact; a model of the "
    "membrane (coating micro-texture flattening, marker spreading under uniform pressure) would "
    "make such contacts visible. (2) In the collision the obstacle's strike pushes the handle along "
    "the pads, and its catalogue taper then loosens a low-force grasp within 80 ms, before a 25 Hz "
    "controller can re-close; the object's turn in the grasp is modelled but stays within 3 degrees. "
    "A measured handle profile and the paper's obstacle geometry would show whether the real "
    "strike turns the handle instead. (3) The LeTac-MPC model learnt from the four training "
    "blocks only (see the notes above for its data); objects whose frames it has not seen get "
    "answers learnt on blocks (training on more shapes, see docs/training.md, changes which objects "
    "hold). (4) The box's contents are eight 7 mm beads (an estimate) whose blows spread over its "
    "walls, so a 6-7 N open-loop grip carries them through the shaking; the real box's contents "
    "(how many beads, how loose) would decide."
)


@dataclass(frozen=True, slots=True)
class Difference:
    """One cell where our result differs in kind from the paper's, with evidence sentences."""

    experiment: str
    object_name: str
    controller: str
    ours: str
    paper: str
    kind: str
    evidence: tuple[str, ...]

    def to_json(self) -> dict[str, Any]:
        """Plain JSON types."""
        return {
            "experiment": self.experiment,
            "object": self.object_name,
            "controller": self.controller,
            "ours": self.ours,
            "paper": self.paper,
            "kind": self.kind,
            "evidence": list(self.evidence),
        }


def hold_force_n(obj: ObjectSpec, trajectory: Any, dt_s: float = 1e-3) -> float:
    """F_hold (N): the smallest grip force at which the object sticks through the whole arm
    motion (``trajectory`` has ``duration_s`` and ``state_xz``), gravity included."""
    mass = obj.mass_kg + obj.contents_mass_kg
    mu = obj.mu_gel + obj.mu_dummy
    peak = mass * GRAVITY_M_S2
    n = max(1, math.ceil(trajectory.duration_s / dt_s))
    for i in range(n + 1):
        _, _, _, _, ax, az = trajectory.state_xz(i * dt_s)
        peak = max(peak, mass * math.hypot(ax, GRAVITY_M_S2 + az))
    return peak / mu


def paper_lowest_force_tally() -> tuple[int, int]:
    """(objects where the paper's LeTac-MPC has the lowest force among the controllers that
    held, objects in the paper's table)."""
    objects = list(PAPER_DAILY_FORCE["letac"])
    wins = 0
    for obj in objects:
        held: dict[str, float] = {}
        for ctrl, cells in PAPER_DAILY_FORCE.items():
            mean = cells[obj].mean_n if obj in cells else None
            if mean is not None:
                held[ctrl] = mean
        if held and min(held, key=held.__getitem__) == "letac":
            wins += 1
    return wins, len(objects)


def lowest_force_tally(summary: Any, experiment: str = "daily") -> tuple[int, int]:
    """(objects where our LeTac-MPC has the lowest force among controllers that held every
    trial, objects of the experiment)."""
    objects = summary.objects(experiment)
    wins = sum(1 for obj in objects if summary.lowest_force_controller(experiment, obj) == "letac")
    return wins, len(objects)


def _trial_evidence(trials: Sequence[Mapping[str, Any]]) -> list[str]:
    failed = [t["metrics"] for t in trials if not t["metrics"]["success"]]
    if not failed:
        return []
    peak = statistics.median(m["peak_force_n"] for m in failed)
    slip = statistics.median(m["slip_mm"] for m in failed)
    return [f"failed trials: median peak grip force {peak:.1f} N, median slip {slip:.2f} mm"]


def _object_evidence(obj: ObjectSpec | None, hold_n: float | None, trajectory: Any, cell: Any) -> list[str]:
    if obj is None:
        return []
    out = []
    if hold_n is not None:
        pushed = getattr(trajectory, "obstacle_height_m", None) is not None
        out.append(
            f"holding it through this arm motion needs F_hold = {hold_n:.2f} N"
            + (" (gravity and arm acceleration; the obstacle's push comes on top)" if pushed else "")
        )
        if cell.failures.get("drop") and cell.n_success and math.isfinite(cell.force_mean_n):
            out.append(
                f"the trials that held settled at {cell.force_mean_n:.2f} N = "
                f"{cell.force_mean_n / hold_n:.1f} x F_hold"
            )
    if obj.damage_force_n is not None:
        out.append(f"it breaks at {obj.damage_force_n:.1f} N")
    elif obj.damage_deformation_mm is not None:
        out.append(f"it breaks at {obj.damage_deformation_mm:.1f} mm of compression")
    return out


def _response_evidence(response: Mapping[str, Any], obj: str, hold_n: float | None) -> list[str]:
    """Sentences from a ``ResponseTable.to_json_dict()`` row of ``obj``."""
    if obj not in response.get("travel_mm", {}):
        return []
    forces = [float(f) for f in response["forces_n"]]
    travel = [float(t) for t in response["travel_mm"][obj]]
    visible = [float(v) for v in response["visible_fraction"][obj]]
    threshold = float(response.get("visible_min_fraction", 0.0))
    span = f"{forces[0]:g}-{forces[-1]:g} N"
    out = []
    if all(v <= threshold for v in visible):
        out.append(
            f"the simulated sensor shows no visible contact on it at {span} (largest visible "
            f"fraction {100 * max(visible):.2f} % <= {100 * threshold:.2f} %): the model answers "
            "an empty pad"
        )
    if travel[0] > 0.0:
        out.append(
            f"the model predicts opening (+{travel[0]:.2f} mm) at {forces[0]:g} N: it lets go at first touch"
        )
    elif all(t < 0.0 for t in travel):
        out.append(
            f"the model predicts closing at every force up to {forces[-1]:g} N "
            f"({travel[-1]:.2f} mm there): it does not stop on this object"
        )
    else:
        i = next(k for k, t in enumerate(travel) if t >= 0.0)
        crossing = f"between {forces[i - 1]:g} and {forces[i]:g} N"
        sentence = f"the model's predicted travel crosses zero {crossing} (where it would settle)"
        if hold_n is not None and forces[i] <= hold_n:
            sentence += f", at or below F_hold = {hold_n:.2f} N"
        out.append(sentence)
    return out


#: Both held, but our mean force is more than this many times the paper's: reported too.
FORCE_RATIO_REPORTED = 2.0


def _cell_kind(
    ours_ok: bool,
    paper_ok: bool,
    ours_fail: str | None,
    paper_fail: str | None,
    force_ratio: float,
) -> str | None:
    if ours_ok and paper_ok:
        return "holds at a much higher force" if force_ratio > FORCE_RATIO_REPORTED else None
    if not ours_ok and paper_ok:
        return "fails where the paper holds"
    if ours_ok and not paper_ok:
        return "holds where the paper fails"
    if ours_fail != paper_fail:
        return "fails another way"
    return None


def find_differences(
    summary: Any,
    trials: Sequence[Mapping[str, Any]],
    *,
    objects: Mapping[str, ObjectSpec] | None = None,
    trajectories: Mapping[str, Any] | None = None,
    response: Mapping[str, Any] | None = None,
    success_margin: int = 2,
) -> list[Difference]:
    """Cells that differ from the paper, each with its evidence.

    Force-table cells differ when one side held every trial and the other did not, both failed
    in different ways, or both held and ours needed more than :data:`FORCE_RATIO_REPORTED` times
    the paper's force; success experiments differ when the counts are ``success_margin``
    or more apart. ``objects`` (name -> spec) and ``trajectories`` (experiment -> trajectory) add
    the object evidence; ``response`` (``ResponseTable.to_json_dict()`` of the LeTac-MPC model on
    the objects) adds the model's evidence to LeTac-MPC cells.
    """
    by_cell: dict[tuple[str, str, str], list[Mapping[str, Any]]] = {}
    for t in trials:
        s = t["spec"]
        by_cell.setdefault((s["experiment"], s["object_name"], s["controller"]), []).append(t)
    out: list[Difference] = []
    hold_by_object: dict[tuple[str, str], float | None] = {}  # the controllers of a row share it
    for (exp, obj, ctrl), cell in summary.cells.items():
        spec = objects.get(obj) if objects else None
        traj = trajectories.get(exp) if trajectories else None
        if (exp, obj) not in hold_by_object:
            found_hold = hold_force_n(spec, traj) if spec is not None and traj is not None else None
            hold_by_object[(exp, obj)] = found_hold
        hold_n = hold_by_object[(exp, obj)]
        if exp in PAPER_SUCCESS:
            paper_n = PAPER_SUCCESS[exp].get(ctrl)
            if paper_n is None or abs(cell.n_success * 10 / cell.n_trials - paper_n) < success_margin:
                continue
            kind = "fewer successes" if cell.n_success * 10 / cell.n_trials < paper_n else "more successes"
            ours, paper = f"{cell.n_success}/{cell.n_trials}", f"{paper_n}/10"
        else:
            paper_cell = PAPER_DAILY_FORCE.get(ctrl, {}).get(obj)
            if paper_cell is None:
                continue
            ours_fail = max(cell.failures, key=lambda k: cell.failures[k]) if cell.failures else None
            ours_ok = cell.n_success == cell.n_trials
            ratio = cell.force_mean_n / paper_cell.mean_n if paper_cell.mean_n else math.nan
            found = _cell_kind(ours_ok, paper_cell.failure is None, ours_fail, paper_cell.failure, ratio)
            if found is None:
                continue
            kind, ours, paper = found, cell.text(), paper_cell.text()
        evidence = _trial_evidence(by_cell.get((exp, obj, ctrl), []))
        evidence += _object_evidence(spec, hold_n, traj, cell)
        if ctrl == "letac" and response is not None and exp not in PAPER_SUCCESS:
            evidence += _response_evidence(response, obj, hold_n)
        out.append(Difference(exp, obj, ctrl, ours, paper, kind, tuple(evidence)))
    return out
