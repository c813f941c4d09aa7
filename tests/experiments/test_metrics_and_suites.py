"""Metrics against hand-computed closed forms; suites give controller-independent seeds."""

from __future__ import annotations

import numpy as np
import pytest

from letac.errors import ConfigError, InputError
from letac.experiments.metrics import FailureKind, compute_metrics
from letac.experiments.report import summarise
from letac.experiments.suites import build_suite, trial_seed


def ramp_then_hold(n: int = 600, dt: float = 1 / 60):
    t = np.arange(n) * dt
    width = np.where(t < 2.0, 30.0 - 5.0 * t, 20.0)  # closes at 5 mm/s for 2 s, then holds
    force = np.where(t < 1.0, 0.0, np.where(t < 2.0, 6.0 * (t - 1.0), 6.0))
    return t, width, force


def test_settled_force_is_the_hold_force():
    t, w, f = ramp_then_hold()
    m = compute_metrics(t, w, f, force_limit_n=80.0, dropped=False, broken=False, slip_mm=0.0)
    assert m.success and m.failure is FailureKind.NONE
    assert m.force_mean_n == pytest.approx(6.0, abs=0.05)
    assert m.force_std_n < 0.2
    assert m.settle_time_s == pytest.approx(2.0, abs=2 / 60)
    assert m.contact_time_s == pytest.approx(1.0 + 0.3 / 6.0, abs=2 / 60)
    assert m.peak_force_n == pytest.approx(6.0)


def test_failures_have_precedence():
    t, w, f = ramp_then_hold()
    kw = {"force_limit_n": 80.0, "slip_mm": 3.0}
    assert compute_metrics(t, w, f, dropped=True, broken=True, **kw).failure is FailureKind.BROKEN
    assert compute_metrics(t, w, f, dropped=True, broken=False, **kw).failure is FailureKind.DROP
    limit = compute_metrics(t, w, f * 20, dropped=False, broken=False, **kw)
    assert limit.failure is FailureKind.FORCE_LIMIT and not limit.success
    none = compute_metrics(t, w, f * 0, dropped=False, broken=False, **kw)
    assert none.failure is FailureKind.NO_GRASP


def test_bad_series_are_refused():
    with pytest.raises(InputError, match="same length"):
        compute_metrics(
            np.arange(3.0), np.zeros(2), np.zeros(3), force_limit_n=80, dropped=False, broken=False, slip_mm=0
        )
    with pytest.raises(InputError, match="increasing"):
        compute_metrics(
            np.zeros(3), np.zeros(3), np.zeros(3), force_limit_n=80, dropped=False, broken=False, slip_mm=0
        )


def test_seeds_do_not_depend_on_controller_and_differ_by_trial():
    suite = build_suite("paper", trials=3, seed=7)
    by_key: dict[tuple[str, str, int], set[int]] = {}
    for spec in suite.trials():
        by_key.setdefault((spec.experiment, spec.object_name, spec.trial_index), set()).add(spec.seed)
    assert all(len(seeds) == 1 for seeds in by_key.values())
    assert len({next(iter(s)) for s in by_key.values()}) == len(by_key)
    assert trial_seed(7, "daily", "tomato", 0) != trial_seed(8, "daily", "tomato", 0)
    with pytest.raises(ConfigError, match="unknown suite"):
        build_suite("nope")


def test_narrowed_suites_keep_the_whole_suites_trials():
    whole = {t.trial_id: t for t in build_suite("paper", trials=2, seed=7).trials()}
    narrow = build_suite(
        "paper", trials=2, seed=7, experiments=("daily", "shaking"), objects=("tomato", "box_of_beads")
    )
    assert [e.name for e in narrow.experiments] == ["daily", "shaking"]
    assert [e.objects for e in narrow.experiments] == [("box_of_beads", "tomato"), ("box_of_beads",)]
    assert all(whole[t.trial_id] == t for t in narrow.trials())
    assert len(narrow.trials()) == 2 * 4 * 3
    with pytest.raises(ConfigError, match=r"--experiments: no experiment 'dialy'.*choose from daily"):
        build_suite("paper", experiments=("dialy",))
    with pytest.raises(ConfigError, match="--objects: 'screwdriver' is in none"):
        build_suite("paper", experiments=("daily",), objects=("screwdriver",))


def test_demo_sizes_are_the_documented_ones():
    from letac.cli.evaluate_cmds import SUITE_HELP
    from letac.experiments.suites import DEMO_DAILY_TRIALS, DEMO_MAX_TRIALS, describe_suite

    demo = build_suite("demo", trials=10, controllers=("pd",))
    sizes = {e.name: e.trials for e in demo.experiments}
    assert sizes == {"daily": DEMO_DAILY_TRIALS, "shaking": DEMO_MAX_TRIALS, "collision": DEMO_MAX_TRIALS}
    assert f"objects {DEMO_DAILY_TRIALS} trial each" in SUITE_HELP
    assert f"min(--trials, {DEMO_MAX_TRIALS})" in SUITE_HELP
    line = describe_suite(demo)
    assert line.startswith(f"demo suite, {len(demo.trials())} trials (daily: ")
    assert "shaking: 1 object x 1 controller x 2 trials" in line


def test_summary_pools_successful_trials_and_counts_failures():
    def trial(ctrl, mean, std, ok=True, failure="none"):
        return {
            "spec": {"experiment": "daily", "object_name": "tomato", "controller": ctrl},
            "metrics": {"success": ok, "failure": failure, "force_mean_n": mean, "force_std_n": std},
        }

    trials = [
        trial("pd", 4.0, 1.0),
        trial("pd", 6.0, 1.0),
        trial("pd", None, None, False, "drop"),
        trial("mpc", 3.0, 0.5),
    ]
    s = summarise(trials, ("mpc", "pd"))
    cell = s.cells[("daily", "tomato", "pd")]
    assert (cell.n_trials, cell.n_success, cell.failures) == (3, 2, {"drop": 1})
    assert cell.force_mean_n == pytest.approx(5.0)
    assert cell.force_std_n == pytest.approx(np.sqrt(1.0 + 1.0))  # within 1 N, between-trial 1 N
    assert s.lowest_force_controller("daily", "tomato") == "mpc"


def test_the_report_names_the_models_training_data() -> None:
    """The notes say which data the LeTac-MPC model learnt from (its own record), so a report of
    the real-data model does not claim it was trained in simulation."""
    from letac.experiments.evaluate import checkpoint_note
    from letac.learning.runtime import shipped_checkpoint

    real = checkpoint_note(shipped_checkpoint("letac-real-dev"))
    sim = checkpoint_note(shipped_checkpoint("letac-sim-blocks"))
    assert "letac-real-dev.pt" in real and "letac-real-dev" in real.split("trained with", 1)[1]
    assert "letac-sim-blocks.pt" in sim and "letac-real-dev" not in sim
    assert checkpoint_note(None) == ""
