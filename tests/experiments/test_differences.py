"""The report's differences from the paper: which cells, and evidence that follows the data."""

from __future__ import annotations

import math

import pytest

from letac.experiments.differences import find_differences, hold_force_n, paper_lowest_force_tally
from letac.experiments.report import differences_markdown, summarise
from letac.physics import trajectories
from letac.physics.objects import load_catalogue

G = 9.81


def _trial(
    exp: str, obj: str, ctrl: str, i: int, *, success: bool, failure: str = "none", force: float = 3.0
):
    return {
        "spec": {"experiment": exp, "object_name": obj, "controller": ctrl, "trial_index": i},
        "metrics": {
            "success": success,
            "failure": "none" if success else failure,
            "force_mean_n": force if success else None,
            "force_std_n": 0.1 if success else None,
            "peak_force_n": force + 1.0,
            "slip_mm": 0.0 if success else 12.0,
            "settled": True,
        },
    }


def _response(obj: str, travel: list[float], visible: list[float]) -> dict:
    return {
        "forces_n": [0.5, 2.0, 8.0],
        "travel_mm": {obj: travel},
        "visible_fraction": {obj: visible},
        "visible_min_fraction": 0.002,
    }


def test_hold_force_without_arm_motion_is_weight_over_friction():
    obj = load_catalogue()["tomato"]
    expected = (obj.mass_kg + obj.contents_mass_kg) * G / (obj.mu_gel + obj.mu_dummy)
    assert hold_force_n(obj, trajectories.hold(1.0)) == pytest.approx(expected, rel=1e-12)


def test_hold_force_of_transport_lies_between_its_closed_form_bounds():
    # |g - a| lies between g - |a|max and g + |a|max (triangle inequality)
    obj = load_catalogue()["avocado"]
    traj = trajectories.transport()
    _, a_peak = traj.peaks()
    scale = (obj.mass_kg + obj.contents_mass_kg) / (obj.mu_gel + obj.mu_dummy)
    f = hold_force_n(obj, traj)
    assert scale * G < f <= scale * (G + a_peak) * (1 + 1e-9)


def test_paper_tally_counts_the_egg_as_pd_lowest():
    # the paper's LeTac-MPC is lowest on 9 of 10 objects; on the egg PD is (4.53 N < 5.43 N)
    assert paper_lowest_force_tally() == (9, 10)


def test_a_drop_where_the_paper_holds_is_reported_with_the_models_opening():
    trials = [_trial("daily", "cracker", "letac", i, success=False, failure="drop") for i in range(3)]
    summary = summarise(trials, ("letac",))
    objects = load_catalogue()
    diffs = find_differences(
        summary,
        trials,
        objects=objects,
        trajectories={"daily": trajectories.transport()},
        response=_response("cracker", [2.2, 2.3, 3.0], [0.8, 0.8, 0.9]),
    )
    assert len(diffs) == 1
    d = diffs[0]
    assert (d.kind, d.ours, d.paper) == ("fails where the paper holds", "drop 3/3", "4.44 ± 1.30 N")
    text = " ".join(d.evidence)
    assert "median peak grip force 4.0 N" in text and "median slip 12.00 mm" in text
    assert "predicts opening (+2.20 mm) at 0.5 N" in text
    assert f"breaks at {objects['cracker'].damage_force_n:.1f} N" in text
    assert "no visible contact" not in text


def test_an_invisible_object_squeezed_hard_is_reported_as_an_empty_pad():
    trials = [_trial("daily", "bagel", "letac", i, success=True, force=20.0) for i in range(2)]
    summary = summarise(trials, ("letac",))
    diffs = find_differences(
        summary, trials, response=_response("bagel", [-0.9, -0.9, -0.9], [0.0, 0.0, 0.001])
    )
    assert [d.kind for d in diffs] == ["holds at a much higher force"]  # 20 N vs the paper's 5.32 N
    text = " ".join(diffs[0].evidence)
    assert "no visible contact on it at 0.5-8 N" in text
    assert "closing at every force up to 8 N" in text


def test_matching_cells_and_close_success_counts_are_not_reported():
    trials = [_trial("daily", "avocado", "letac", i, success=True, force=6.0) for i in range(2)]
    trials += [_trial("shaking", "box_of_beads", "letac", i, success=i < 9) for i in range(10)]
    summary = summarise(trials, ("letac",))
    assert find_differences(summary, trials) == []  # 6 N vs 5.53 N; 9/10 vs the paper's 8/10


def test_a_success_count_far_from_the_papers_is_reported_and_rendered():
    trials = [
        _trial("collision", "screwdriver", "letac", i, success=i < 2, failure="drop") for i in range(10)
    ]
    summary = summarise(trials, ("letac",))
    obj = load_catalogue()["screwdriver"]
    diffs = find_differences(
        summary, trials, objects={"screwdriver": obj}, trajectories={"collision": trajectories.collision()}
    )
    assert [(d.kind, d.ours, d.paper) for d in diffs] == [("fewer successes", "2/10", "10/10")]
    text = " ".join(diffs[0].evidence)
    assert "the obstacle's push comes on top" in text
    assert "settled at 3.00 N" in text
    md = differences_markdown(summary, diffs)
    assert "collision / screwdriver / letac" in md and "Gaps of the simulator" in md
    assert not math.isnan(hold_force_n(obj, trajectories.collision()))
