"""Rerun recordings of episodes, read back with Rerun's own .rrd reader (``rerun.chunk.RrdReader``):
which entities were logged and how many times, against the episode's records.

Needs the viz extra (rerun-sdk); those tests skip with the install command where it is absent.
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from letac.errors import DataError, InputError
from letac.runtime.loop import EpisodeRecord
from letac.runtime.records import save_episode
from letac.runtime.sim_run import SimEpisodeSpec, run_sim_episode

SKIP_REASON = "rerun-sdk not installed: `make extras` (or pip install 'letac[viz]')"


def _rerun_installed() -> bool:
    try:
        import rerun  # noqa: F401
    except ImportError:
        return False
    return True


needs_rerun = pytest.mark.skipif(not _rerun_installed(), reason=SKIP_REASON)


def entity_counts(path: Path) -> Counter[str]:
    """Rows per entity path in an .rrd (temporal data only), read with Rerun's RrdReader."""
    from rerun.chunk import RrdReader

    counts: Counter[str] = Counter()
    for chunk in RrdReader(path).stream():
        if not chunk.is_static:
            counts[str(chunk.entity_path).lstrip("/")] += int(chunk.num_rows)
    return counts


def event_texts(path: Path) -> list[str]:
    """The text of every ``events`` entry in an .rrd."""
    from rerun.chunk import RrdReader

    texts: list[str] = []
    for chunk in RrdReader(path).stream():
        if str(chunk.entity_path).lstrip("/") != "events" or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name.endswith(":text"):
                for row in batch.column(name).to_pylist():
                    texts.extend(str(x) for x in (row or []))
    return texts


@pytest.fixture(scope="module")
def live_recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[EpisodeRecord, Path]:
    """The model MPC on a tomato (transport), logged live through run_episode's on_tick."""
    if not _rerun_installed():
        pytest.skip(SKIP_REASON)
    from letac.runtime.rerun_log import RerunLogger, log_outcome

    out = tmp_path_factory.mktemp("rerun") / "live.rrd"
    logger = RerunLogger(out, name="test")
    episode = run_sim_episode(
        SimEpisodeSpec(object_name="tomato", controller="mpc", trajectory="transport"),
        on_tick=logger.log_tick,
    )
    log_outcome(logger, episode)
    assert logger.close() == out
    return episode, out


@needs_rerun
def test_live_recording_logs_every_tick_frame_and_plan(live_recording: tuple[EpisodeRecord, Path]) -> None:
    episode, path = live_recording
    counts = entity_counts(path)
    n_ticks = len(episode.ticks)
    n_frames = len({t.frame_seq for t in episode.ticks if t.frame_seq >= 0})
    n_plans = sum(t.plan is not None for t in episode.ticks)
    assert n_ticks > 100 and n_plans > 100
    for entity in (
        "gripper/width_mm/measured",
        "gripper/width_mm/sent",
        "gripper/width_mm/true",
        "gripper/force_n/measured",
        "gripper/force_n/true",
        "gripper/speed_mm_s/measured",
        "world/slip_mm",
    ):
        assert counts[entity] == n_ticks, entity
    assert counts["tactile/image"] == n_frames
    # markers, arrows and contact wherever perception found the grid (every simulated frame)
    for entity in ("tactile/markers", "tactile/displacement", "tactile/contact"):
        assert counts[entity] == n_frames, entity
    for entity in ("mpc/plan/delta_width_mm", "mpc/plan/speed_mm_s", "gripper/width_mm/plan_end"):
        assert counts[entity] == n_plans, entity
    assert counts["mpc/qp_us"] == n_plans
    assert counts["mpc/status"] >= 1  # the active bounds, at least once when they first change
    texts = event_texts(path)
    assert any(t.startswith("hand-over") for t in texts)
    assert "arm trajectory started" in texts
    assert sum(t.startswith("episode end: ") for t in texts) == 1
    # the arm trajectory's phases: every stroke of the transport trajectory starts and ends
    from letac.runtime.sim_run import make_trajectory

    n = len(make_trajectory("transport").strokes)
    assert sum(t.startswith("arm stroke ") for t in texts) == 2 * n
    from letac.runtime.rerun_log import ENTITY_PATHS

    assert set(counts) <= set(ENTITY_PATHS)


@needs_rerun
def test_view_of_a_run_folder_logs_the_same_entities(
    live_recording: tuple[EpisodeRecord, Path], tmp_path: Path
) -> None:
    """`letac view RUN_DIR` on the records + video of the same episode gives the same counts."""
    from letac.runtime.media import write_frames_video
    from letac.runtime.rerun_view import view_run_folder

    episode, live = live_recording
    again = run_sim_episode(SimEpisodeSpec(object_name="tomato", controller="mpc", trajectory="transport"))
    assert [t.width_mm for t in again.ticks] == [t.width_mm for t in episode.ticks]  # deterministic
    save_episode(again, tmp_path)
    write_frames_video(again.frames, tmp_path / "tactile.mp4", fps=30.0)
    result = view_run_folder(tmp_path)
    assert result.rrd_path == tmp_path / "recording.rrd"
    assert result.ticks == len(episode.ticks) and result.frames == len(again.frames)
    viewed, logged = entity_counts(result.rrd_path), entity_counts(live)
    for entity in logged:
        if entity.startswith(("tactile/markers", "tactile/displacement", "tactile/contact")):
            # perception runs on the decoded video here: allow a few frames it could not track
            assert abs(viewed[entity] - logged[entity]) <= 0.02 * logged[entity], entity
        else:
            assert viewed[entity] == logged[entity], entity
    with pytest.raises(DataError, match="--force"):
        view_run_folder(tmp_path)


@needs_rerun
def test_view_refuses_what_it_cannot_show(tmp_path: Path) -> None:
    from letac.cli.main import main
    from letac.runtime.rerun_log import open_recording
    from letac.runtime.rerun_view import view_run_folder

    with pytest.raises(DataError, match="neither an episode folder"):
        view_run_folder(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(["view", str(tmp_path)])
    assert exc.value.code == 2
    (tmp_path / "run.json").write_text("{}")
    (tmp_path / "trials").mkdir()
    with pytest.raises(InputError, match="--trial"):
        view_run_folder(tmp_path)
    with pytest.raises(InputError, match=r"FILE\.rrd"):
        open_recording("somewhere.txt", name="x")


def test_missing_rerun_names_the_install_command(monkeypatch: pytest.MonkeyPatch) -> None:
    from letac.runtime.rerun_log import import_rerun

    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(DataError, match=r"letac\[viz\]"):
        import_rerun()


@needs_rerun
def test_view_of_an_evaluate_trial_resimulates_it(tmp_path: Path) -> None:
    """`letac view RUN --trial ID` on a (tiny) evaluate run: the trial is simulated again from its
    spec, matches the width trace the run saved, and is logged tick by tick."""
    from letac.experiments.runner import RunConfig, run_suite
    from letac.experiments.suites import Experiment, Suite
    from letac.experiments.trial import run_paper_trial
    from letac.runtime.rerun_view import view_run_folder

    suite = Suite("tiny", 3, (Experiment("daily", "hold", ("cracker",), ("pd",), 1),))
    config = RunConfig("tiny", 1, 3, ("pd",), None, None, "test")
    run_suite(suite, config, tmp_path, run_paper_trial, workers=1, progress=False)
    trial = "daily__cracker__pd__00"
    with pytest.raises(DataError, match="no such trial"):
        view_run_folder(tmp_path, trial="daily__cracker__pd__07")
    result = view_run_folder(tmp_path, trial=trial)
    assert result.reproduced is True
    assert result.rrd_path == tmp_path / "views" / f"{trial}.rrd"
    with np.load(tmp_path / "trials" / f"{trial}.npz") as saved:
        n_ticks = len(saved["width_mm"])
    counts = entity_counts(result.rrd_path)
    assert result.ticks == n_ticks == counts["gripper/width_mm/measured"]
    assert counts["tactile/image"] == result.frames > 0
    assert "mpc/plan/delta_width_mm" not in counts  # PD does not plan
    assert any(t.startswith("re-simulated: the width trace matches") for t in event_texts(result.rrd_path))


@needs_rerun
def test_rerun_option_of_run_and_sim_episode(tmp_path: Path, run_cli) -> None:
    """`letac run --sim --rerun FILE` and `letac sim episode --rerun FILE` log every tick they record."""
    run_rrd, ep_rrd = tmp_path / "run.rrd", tmp_path / "ep.rrd"
    args = ["run", "--sim", "--object", "tomato", "--controller", "mpc", "--duration", "0.5", "--no-video"]
    assert run_cli([*args, "--out", str(tmp_path / "run"), "--rerun", str(run_rrd)]) == 0
    sim = ["sim", "episode", "--object", "bagel", "--duration", "0.5", "--out", str(tmp_path / "ep")]
    assert run_cli([*sim, "--rerun", str(ep_rrd)]) == 0
    for rrd, folder in ((run_rrd, "run"), (ep_rrd, "ep")):
        ticks = (tmp_path / folder / "ticks.jsonl").read_text().splitlines()
        counts = entity_counts(rrd)
        assert counts["gripper/width_mm/measured"] == len(ticks) == 30, folder
        assert counts["tactile/image"] == 30, folder
    assert run_cli([*args, "--out", str(tmp_path / "run2"), "--rerun", str(run_rrd)]) == 2  # exists
    assert run_cli([*args, "--out", str(tmp_path / "run3"), "--rerun", "nowhere.txt"]) == 2
