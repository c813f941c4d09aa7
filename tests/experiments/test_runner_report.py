"""A tiny suite end to end: trials run, resume skips finished ones, the report shows the tables."""

from __future__ import annotations

import json

import pytest

from letac.errors import DataError
from letac.experiments.report import write_report
from letac.experiments.runner import RunConfig, run_suite
from letac.experiments.suites import Experiment, Suite
from letac.experiments.trial import run_paper_trial


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    suite = Suite("tiny", 3, (Experiment("daily", "hold", ("cracker",), ("pd", "open-loop"), 1),))
    config = RunConfig("tiny", 1, 3, ("pd", "open-loop"), None, None, "test")
    run_dir = tmp_path_factory.mktemp("run")
    results = run_suite(suite, config, run_dir, run_paper_trial, workers=1, progress=False)
    return suite, config, run_dir, results


def test_trials_produce_metrics_traces_and_strips(tiny_run):
    _, _, run_dir, results = tiny_run
    assert [r["spec"]["controller"] for r in results] == ["pd", "open-loop"]
    for r in results:
        m = r["metrics"]
        assert m["failure"] in ("none", "drop", "broken", "force limit", "no grasp")
        assert m["peak_force_n"] > 0.0  # both controllers close on the cracker
        trial_id = f"daily__cracker__{r['spec']['controller']}__00"
        assert (run_dir / "trials" / f"{trial_id}.npz").is_file()
        assert (run_dir / "strips" / f"{trial_id}.png").is_file()


def test_resume_runs_nothing_and_returns_the_same(tiny_run):
    suite, config, run_dir, results = tiny_run

    def must_not_run(*_args):
        raise AssertionError("a finished trial was run again")

    again = run_suite(suite, config, run_dir, must_not_run, workers=1, progress=False)
    assert again == results


def test_other_settings_in_the_same_folder_are_refused(tiny_run):
    suite, config, run_dir, _ = tiny_run
    other = RunConfig("tiny", 1, 4, config.controllers, None, None, "test")
    with pytest.raises(DataError, match="different settings"):
        run_suite(suite, other, run_dir, run_paper_trial, workers=1, progress=False)


def test_report_has_tables_paper_values_and_figures(tiny_run):
    _, config, run_dir, results = tiny_run
    meta = {"suite": "tiny", "controllers": list(config.controllers), "notes_md": "note"}
    summary = write_report(run_dir, results, meta)
    page = (run_dir / "report.html").read_text()
    assert "grip force after stabilisation" in page
    assert "paper: 6.88 ± 1.50 N" in page  # PD on the cracker, from the paper's table
    assert "Where we differ from the paper, and why" in page
    assert page.count("data:image/png;base64,") >= 3  # trace figure + two strips
    data = json.loads((run_dir / "results.json").read_text())
    assert set(data["summary"]["daily"]["cracker"]) == {"pd", "open-loop"}
    assert summary.cells[("daily", "cracker", "pd")].n_trials == 1
    assert "| pd |" in (run_dir / "summary.md").read_text()


def test_force_replaces_a_letac_run_folder_and_refuses_any_other(tmp_path):
    suite = Suite("tiny", 3, (Experiment("daily", "hold", ("cracker",), ("pd",), 1),))
    config = RunConfig("tiny", 1, 3, ("pd",), None, None, "test")

    def stub(spec, _config, _run_dir):
        return {"spec": {"trial_id": spec.trial_id}, "metrics": {}}

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("my notes")
    with pytest.raises(DataError, match="not a letac run folder"):
        run_suite(suite, config, mine, stub, workers=1, progress=False, force=True)
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]

    run = tmp_path / "run"
    run_suite(suite, config, run, stub, workers=1, progress=False)
    (run / "trials" / "stale.json").write_text("{}")
    again = run_suite(suite, config, run, stub, workers=1, progress=False, force=True)
    assert [r["spec"]["trial_id"] for r in again] == ["daily__cracker__pd__00"]
    assert not (run / "trials" / "stale.json").exists()  # the old run folder was replaced


def test_report_reads_without_the_code(tiny_run):
    """Settings as a table (not a JSON dump), the terms explained once, figures with captions,
    and the drop/breakage ticks stored for the curves' marks."""
    import html

    import numpy as np

    from letac.experiments.report import TERMS_TEXT

    _, config, run_dir, results = tiny_run
    meta = {"suite": "tiny", "controllers": list(config.controllers), "seed": 3, "checkpoint": None}
    write_report(run_dir, results, meta)
    page = (run_dir / "report.html").read_text()
    assert "<h2>Settings</h2>" in page and "<th>base seed (--seed)</th><td>3</td>" in page
    assert "<th>controllers</th><td>pd, open-loop</td>" in page
    assert '{"suite"' not in page
    assert page.count(html.escape(TERMS_TEXT)) == 1
    assert "daily, cracker: gripper width (top) and the simulator&#x27;s true grip force" in page
    assert "daily, cracker, pd, trial 00: tactile frames at" in page
    with np.load(run_dir / "trials" / "daily__cracker__pd__00.npz") as tr:
        assert tr["dropped"].dtype == bool and tr["dropped"].shape == tr["time_s"].shape
        dropped = results[0]["metrics"]["failure"] == "drop"
        assert bool(tr["dropped"].any()) == dropped


def test_strips_have_one_size_and_four_tiles(tiny_run):
    import cv2

    _, _, run_dir, _ = tiny_run
    shapes = {cv2.imread(str(p)).shape for p in (run_dir / "strips").glob("*.png")}
    assert len(shapes) == 1
    height, width, _ = shapes.pop()
    assert height == 150 + 22 and width > 4 * height  # four tiles (4:3 frames) side by side
