"""Training on a tiny synthetic data set: the loss falls, runs are deterministic, resume is exact."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from conftest_helpers import make_synthetic_dataset, split_half, tiny_train_config

from letac.errors import CheckpointError, DataError
from letac.learning.checkpoint import load_checkpoint
from letac.learning.training import train


def _state(path: Path) -> dict[str, torch.Tensor]:
    return load_checkpoint(path).state_dict


def test_a_few_epochs_lower_the_loss_and_the_error(tmp_path: Path) -> None:
    ds = make_synthetic_dataset()
    result = train(ds, tmp_path / "run", tiny_train_config(epochs=12), progress=False, split=split_half(ds))
    losses = [h["train_loss_mm2"] for h in result.history]
    assert losses[-1] < 0.5 * losses[0]
    first_mae = result.history[0]["val"]["mae_terminal_mm"]
    assert result.best_metrics["val"]["mae_terminal_mm"] < 0.5 * first_mae
    assert result.best_path.is_file() and result.last_path.is_file()
    assert (tmp_path / "run" / "config.toml").is_file()
    assert result.samples_per_s > 0


def test_same_seed_same_weights_other_seed_other_weights(tmp_path: Path) -> None:
    ds = make_synthetic_dataset(n_trials=8, frames_per_trial=6)
    cfg = tiny_train_config(epochs=2)
    a = train(ds, tmp_path / "a", cfg, progress=False, split=split_half(ds))
    b = train(ds, tmp_path / "b", cfg, progress=False, split=split_half(ds))
    c = train(ds, tmp_path / "c", tiny_train_config(epochs=2, seed=1), progress=False, split=split_half(ds))
    sa, sb, sc = _state(a.last_path), _state(b.last_path), _state(c.last_path)
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert not all(torch.equal(sa[k], sc[k]) for k in sa)


def test_resume_continues_to_the_same_weights(tmp_path: Path) -> None:
    ds = make_synthetic_dataset(n_trials=8, frames_per_trial=6)
    split = split_half(ds)
    full = train(ds, tmp_path / "full", tiny_train_config(epochs=3), progress=False, split=split)
    train(
        ds,
        tmp_path / "part",
        tiny_train_config(epochs=3),
        progress=False,
        split=split,
        max_epochs_this_call=2,
    )
    resumed = train(
        ds, tmp_path / "part", tiny_train_config(epochs=3), progress=False, split=split, resume=True
    )
    s_full, s_res = _state(full.last_path), _state(resumed.last_path)
    assert all(torch.equal(s_full[k], s_res[k]) for k in s_full)
    assert len(resumed.history) == 3


def test_existing_run_needs_resume_or_force(tmp_path: Path) -> None:
    ds = make_synthetic_dataset(n_trials=8, frames_per_trial=4)
    cfg = tiny_train_config(epochs=1)
    train(ds, tmp_path / "r", cfg, progress=False, split=split_half(ds))
    with pytest.raises(DataError, match="--resume"):
        train(ds, tmp_path / "r", cfg, progress=False, split=split_half(ds))
    with pytest.raises(CheckpointError, match="nothing to resume"):
        train(ds, tmp_path / "new", cfg, progress=False, split=split_half(ds), resume=True)
    train(ds, tmp_path / "r", cfg, progress=False, split=split_half(ds), force=True)


def test_l_f_stays_lower_triangular_under_weight_decay(tmp_path: Path) -> None:
    ds = make_synthetic_dataset(n_trials=8, frames_per_trial=4)
    result = train(
        ds,
        tmp_path / "r",
        tiny_train_config(epochs=2, weight_decay=0.5),
        progress=False,
        split=split_half(ds),
    )
    l_f = _state(result.last_path)["layer.l_f"]
    assert torch.equal(torch.triu(l_f, diagonal=1), torch.zeros_like(l_f))
