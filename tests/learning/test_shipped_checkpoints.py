"""The checkpoints shipped in the package: manifests agree, runtime loads, real frames give sane output."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from letac.learning.checkpoint import file_sha256, load_checkpoint, manifest_path
from letac.learning.runtime import load_runtime_model

CHECKPOINT_DIR = Path(__file__).resolve().parents[2] / "src" / "letac" / "checkpoints"
NAMES = ("letac-real-dev", "letac-sim-blocks")


def _path(name: str) -> Path:
    path = CHECKPOINT_DIR / f"{name}.pt"
    if not path.is_file():
        pytest.skip(f"{path.name} is not shipped in this checkout")
    return path


@pytest.mark.parametrize("name", NAMES)
def test_shipped_checkpoint_has_a_matching_manifest(name: str) -> None:
    path = _path(name)
    manifest = json.loads(manifest_path(path).read_text())
    assert manifest["file_sha256"] == file_sha256(path)
    for key in ("command", "data_fingerprint", "metrics", "code_version"):
        assert manifest[key], key
    ckpt = load_checkpoint(path)
    assert ckpt.training_state is None  # slim
    assert ckpt.info["data_fingerprint"] == manifest["data_fingerprint"]
    assert path.stat().st_size < 5_000_000


@pytest.mark.parametrize("name", NAMES)
def test_shipped_runtime_model_encodes_frames(name: str, rng: np.random.Generator) -> None:
    runtime = load_runtime_model(_path(name))
    f = runtime.encoder.encode(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8))
    assert f.shape == (runtime.layer_config.embedding_dim,) and np.all(np.isfinite(f))
    assert runtime.a_f.shape == f.shape and runtime.l_f.shape == (f.size, f.size)


@pytest.mark.shared
def test_real_checkpoint_on_a_few_real_trials(real_dev_dir: Path) -> None:
    """Prediction error of the shipped real-data model on a handful of its validation trials."""
    from letac.datasets import open_dataset, split_by_trial
    from letac.learning.model import LeTacModel
    from letac.learning.offline import evaluate_model_on_dataset

    ckpt = load_checkpoint(_path("letac-real-dev"))
    seed = int(ckpt.info["seed"])
    dataset = open_dataset(real_dev_dir, seed=seed)
    _, val = split_by_trial(dataset, val_fraction=0.2, seed=seed)
    trials = sorted(
        {dataset.records[i].trial_id for i in val if dataset.records[i].label_kind == "measured"}
    )[:12]
    chosen = [i for i in val if dataset.records[i].trial_id in set(trials)]
    model = LeTacModel(ckpt.model_config)
    model.load_state_dict(ckpt.state_dict)
    result = evaluate_model_on_dataset(model, dataset, chosen)
    assert result["n_frames"] > 0
    assert result["mae_terminal_mm"] < 0.6  # the per-material constant scores ~0.3 over all trials
