"""`letac train`, `letac eval-offline --json`, `letac export` end to end on a tiny authors'-format folder."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest_helpers import write_authors_folder

from letac.cli.main import main
from letac.config import dump_toml
from letac.learning.checkpoint import load_checkpoint
from letac.learning.runtime import load_runtime_model


def run_cli(args: list[str]) -> int:
    """Run ``letac <args>``; returns the exit status (Typer exits via SystemExit)."""
    try:
        main(args)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    from conftest_helpers import tiny_train_config

    base = tmp_path_factory.mktemp("cli")
    data = write_authors_folder(base / "data")
    config = base / "train.toml"
    config.write_text(dump_toml(tiny_train_config(epochs=2, val_fraction=0.34)))
    assert (
        run_cli(
            [
                "train",
                "--data",
                str(data),
                "--out",
                str(base / "run"),
                "--config",
                str(config),
                "--no-progress",
            ]
        )
        == 0
    )
    return data, base / "run"


def test_train_writes_checkpoints_with_provenance(trained_run: tuple[Path, Path]) -> None:
    _, run = trained_run
    ckpt = load_checkpoint(run / "best.pt")
    assert ckpt.info["command"].startswith("letac ")
    assert len(ckpt.info["data_fingerprint"]) >= 16
    assert "val" in ckpt.info["metrics"]
    assert (run / "config.toml").is_file() and (run / "history.json").is_file()
    assert load_checkpoint(run / "last.pt").training_state is not None


def test_eval_offline_json(trained_run: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    data, run = trained_run
    capsys.readouterr()
    assert (
        run_cli(
            [
                "eval-offline",
                "--data",
                str(data),
                "--checkpoint",
                str(run / "best.pt"),
                "--json",
                "--split",
                "val",
            ]
        )
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    for key in ("mae_terminal_mm", "mae_horizon_mm", "per_material", "n_frames", "n_trials"):
        assert key in result
    assert result["n_frames"] > 0 and result["mae_terminal_mm"] >= 0.0
    assert sum(m["n_frames"] for m in result["per_material"].values()) == result["n_frames"]
    assert run_cli(["dataset", "info", str(data), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert set(result["per_material"]) <= set(info["materials"])  # one set of names
    # Default split on the training data: the held-out trials, the same as --split val.
    assert run_cli(["eval-offline", "--data", str(data), "--checkpoint", str(run / "best.pt"), "--json"]) == 0
    default = json.loads(capsys.readouterr().out)
    assert default["split"] == "val" and default["n_frames"] == result["n_frames"]
    assert default["warnings"] == []
    args = ["eval-offline", "--data", str(data), "--checkpoint", str(run / "best.pt"), "--json"]
    assert run_cli([*args, "--split", "all"]) == 0
    captured = capsys.readouterr()
    everything = json.loads(captured.out)
    assert everything["n_frames"] > result["n_frames"]
    assert "scores frames the model was trained on" in captured.err


def test_eval_offline_warns_on_another_frame_size(
    trained_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import cv2

    data, run = trained_run
    other = tmp_path / "bigger"
    import shutil

    shutil.copytree(data, other)
    for jpg in other.rglob("*.jpg"):
        cv2.imwrite(str(jpg), cv2.resize(cv2.imread(str(jpg)), (64, 48)))
    capsys.readouterr()
    assert (
        run_cli(["eval-offline", "--data", str(other), "--checkpoint", str(run / "best.pt"), "--json"]) == 0
    )
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert result["split"] == "all"  # not the training data: every frame is held out
    assert result["training_image_shape"] == [48, 48] and result["image_shape"] == [48, 64]
    assert "the model was trained on 48x48 frames, these are 48x64" in captured.err


def test_export_cli(trained_run: tuple[Path, Path], tmp_path: Path) -> None:
    _, run = trained_run
    out = tmp_path / "runtime.pt"
    assert run_cli(["export", "--checkpoint", str(run / "best.pt"), "--out", str(out)]) == 0
    runtime = load_runtime_model(out)
    assert runtime.encoder.embedding_dim == runtime.a_f.shape[0]
    assert (
        run_cli(["export", "--checkpoint", str(run / "best.pt"), "--out", str(out)]) == 2
    )  # exists, no --force


def test_export_shipped_writes_a_manifest(trained_run: tuple[Path, Path], tmp_path: Path) -> None:
    _, run = trained_run
    out = tmp_path / "shipped.pt"
    code = run_cli(
        [
            "export",
            "--checkpoint",
            str(run / "best.pt"),
            "--out",
            str(out),
            "--kind",
            "shipped",
            "--reproduce",
            "x",
        ]
    )
    assert code == 0
    manifest = json.loads(out.with_suffix(".json").read_text())
    assert manifest["command"] == "x" and manifest["data_fingerprint"]
    assert load_checkpoint(out).training_state is None


def test_train_writes_curves_and_letac_curves_shows_them(
    trained_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import cv2

    _, run = trained_run
    history = json.loads((run / "history.json").read_text())
    png = cv2.imread(str(run / "curves.png"))  # written by train after every epoch
    assert png is not None and png.shape[0] > 100
    capsys.readouterr()
    assert run_cli(["curves", str(run), "--out", str(tmp_path / "c.png")]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [ln.split() for ln in lines[1 : 1 + len(history)]]
    assert [int(r[0]) for r in rows] == list(range(1, len(history) + 1))
    for r, h in zip(rows, history, strict=True):
        assert float(r[2]) == pytest.approx(h["val"]["mae_terminal_mm"], abs=1e-4)
    best_row = next(r for r in rows if "best" in " ".join(r))
    best = load_checkpoint(run / "best.pt")
    assert int(best_row[0]) == best.info["epoch"] + 1  # the table counts epochs as the log does
    assert (tmp_path / "c.png").stat().st_size > 0
    assert run_cli(["curves", str(tmp_path)]) == 2


def test_train_json_counts_epochs_as_its_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import re

    from conftest_helpers import tiny_train_config

    data = write_authors_folder(tmp_path / "data")
    config = tmp_path / "train.toml"
    config.write_text(dump_toml(tiny_train_config(epochs=2, val_fraction=0.34)))
    args = ["train", "--data", str(data), "--out", str(tmp_path / "run"), "--config", str(config)]
    assert run_cli([*args, "--no-progress"]) == 0
    captured = capsys.readouterr()
    logged = re.findall(r"best [\d.]+ mm \(epoch (\d+)\)", captured.err)
    assert logged, captured.err
    assert json.loads(captured.out)["best_epoch"] == int(logged[-1])
