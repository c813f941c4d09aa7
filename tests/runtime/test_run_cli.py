"""`letac run --sim` and `letac bench controller` end to end (short episodes, few ticks)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from letac.cli.main import main


def _cli(args: list[str]) -> int:
    """Run the CLI; the exit status (Typer exits 0 by SystemExit on success)."""
    try:
        main(args)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def test_letac_run_sim_writes_records_plot_and_video(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ep"
    args = ["run", "--sim", "--object", "screwdriver", "--controller", "mpc", "--trajectory", "hold"]
    args += ["--out", str(out), "--duration", "1.0", "--seed", "3"]
    assert _cli(args) == 0
    for name in ("ticks.jsonl", "episode.json", "plot.png", "tactile.mp4"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "episode.json").read_text())
    assert summary["controller"] == "mpc" and summary["ticks"] == 60 and summary["seed"] == 3
    assert summary["object"] == "screwdriver" and "final_status" in summary
    rows = (out / "ticks.jsonl").read_text().splitlines()
    assert len(rows) == 60 and "slip_mm" in json.loads(rows[-1])["world"]
    assert "wrote" in capsys.readouterr().out
    assert _cli(args) == 2  # refuses to overwrite
    assert _cli([*args[:-4], "--duration", "0.2", "--force", "--no-video"]) == 0


def test_letac_run_letac_without_checkpoint_names_the_flag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from letac.bench.controller import DEFAULT_CHECKPOINT

    if DEFAULT_CHECKPOINT.is_file():
        pytest.skip("the shipped checkpoint exists")
    assert (
        _cli(["run", "--sim", "--object", "egg", "--controller", "letac", "--out", str(tmp_path / "x")]) == 2
    )
    assert "--checkpoint" in capsys.readouterr().err


def test_letac_run_letac_with_the_stand_in(tmp_path: Path) -> None:
    out = tmp_path / "ep"
    args = ["run", "--sim", "--object", "egg", "--controller", "letac", "--checkpoint", "standin"]
    assert _cli([*args, "--trajectory", "hold", "--duration", "0.8", "--out", str(out), "--no-video"]) == 0
    assert json.loads((out / "episode.json").read_text())["ticks"] == 20  # 25 Hz


def test_the_readme_run_says_how_it_ended(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The README's `letac run` example: the first line of the summary is the outcome, and it is
    the one the records show (first tick with the object dropped or broken, and its phase)."""
    out = tmp_path / "run"
    args = ["run", "--sim", "--object", "tomato", "--controller", "letac", "--trajectory", "shake"]
    assert _cli([*args, "--out", str(out), "--no-video"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    meta = json.loads((out / "episode.json").read_text())
    rows = [json.loads(r) for r in (out / "ticks.jsonl").read_text().splitlines()]
    failed = [r for r in rows if r["world"]["dropped"] > 0.5 or r["world"]["broken"] > 0.5]
    if not failed:
        assert first == "held: no drop or breakage"
        return
    t = failed[0]["time_s"]
    verb = "dropped" if failed[0]["world"]["dropped"] > 0.5 else "broke"
    release, start = meta["release_time_s"], meta["trajectory_start_s"]
    phase = (
        "closing"
        if t < release
        else "hand-over"
        if start is None or t < start
        else "shake"
        if t < start + meta["trajectory_duration_s"]
        else "settling"
    )
    assert first == f"FAILED: {verb} at t = {t:.1f} s ({phase})"
    assert (out / "plot.png").stat().st_size > 0
