"""`letac sim episode`: writes video, plot and records; refuses a non-empty folder without --force."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from letac.cli.main import main


def _run(args: list[str]) -> int:
    try:
        main(args)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def test_episode_outputs_and_overwrite_guard(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ep"
    args = ["sim", "episode", "--object", "egg", "--trajectory", "hold", "--out", str(out)]
    args += ["--duration", "1.0"]
    assert _run(args) == 0
    for name in ("frames.mp4", "episode.png", "ticks.jsonl", "episode.json", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sim_time_s"] == pytest.approx(1.0, abs=0.05)
    capsys.readouterr()
    assert _run(args) == 2
    assert "--force" in capsys.readouterr().err
    assert _run([*args, "--force", "--gif"]) == 0
    assert (out / "frames.gif").stat().st_size > 0


def test_unknown_object_is_a_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["sim", "episode", "--object", "anvil", "--out", str(tmp_path / "x"), "--duration", "0.1"]
    assert _run(args) == 2
    err = capsys.readouterr().err
    assert "anvil" in err and "--objects" in err


def test_episode_on_the_shipped_sensor_profile(tmp_path: Path) -> None:
    import cv2

    out = tmp_path / "ep"
    args = ["sim", "episode", "--object", "tomato", "--trajectory", "hold", "--out", str(out)]
    assert _run([*args, "--duration", "0.5", "--sensor-profile", "default", "--gif"]) == 0
    gif = cv2.VideoCapture(str(out / "frames.gif"))
    ok, frame = gif.read()
    assert ok and frame.shape[:2] == (224, 224)
