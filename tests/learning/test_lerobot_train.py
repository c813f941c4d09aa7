"""`letac train` from a LeRobot dataset: the authors'-format folder imported, exported as LeRobot
(`letac dataset export --format lerobot`), imported back (`letac dataset import --format lerobot`),
trained on for an epoch; the imported store's training records equal the original's."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from conftest_helpers import tiny_train_config, write_authors_folder

from letac.config import dump_toml
from letac.datasets.store import ZarrGraspDataset
from letac.learning.checkpoint import load_checkpoint


def test_train_from_an_imported_lerobot_dataset(tmp_path: Path, run_cli: Callable[[list[str]], int]) -> None:
    authors = write_authors_folder(tmp_path / "authors")
    store = tmp_path / "store"
    assert run_cli(["dataset", "import-letac", str(authors), str(store)]) == 0
    lerobot = tmp_path / "lerobot"
    assert run_cli(["dataset", "export", "--format", "lerobot", str(store), str(lerobot), "--fps", "10"]) == 0
    assert (lerobot / "meta" / "info.json").is_file()
    back = tmp_path / "back"
    assert run_cli(["dataset", "import", "--format", "lerobot", str(lerobot), str(back)]) == 0
    original, imported = ZarrGraspDataset(store), ZarrGraspDataset(back)
    assert [repr(r) for r in imported.records] == [repr(r) for r in original.records]
    config = tmp_path / "train.toml"
    config.write_text(dump_toml(tiny_train_config(epochs=1, val_fraction=0.34)))
    run = tmp_path / "run"
    args = ["train", "--data", str(back), "--out", str(run), "--config", str(config), "--no-progress"]
    assert run_cli(args) == 0
    ckpt = load_checkpoint(run / "best.pt")
    assert ckpt.info["data_fingerprint"] == imported.fingerprint()
    assert "val" in ckpt.info["metrics"]
