"""Data-parallel training through torch.distributed (gloo on CPU)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest_helpers import make_synthetic_dataset, split_half, tiny_train_config, write_authors_folder

from letac.config import dump_toml
from letac.learning.checkpoint import load_checkpoint
from letac.learning.training import train


def test_ddp_code_path_with_one_gloo_process(tmp_path: Path) -> None:
    """Quick check: a world of one through DistributedDataParallel equals plain training."""
    ds = make_synthetic_dataset(n_trials=8, frames_per_trial=4)
    cfg = tiny_train_config(epochs=2)
    plain = train(ds, tmp_path / "plain", cfg, progress=False, split=split_half(ds))
    torch.distributed.init_process_group(
        "gloo", init_method=f"file://{tmp_path / 'store'}", rank=0, world_size=1
    )
    try:
        ddp = train(ds, tmp_path / "ddp", cfg, progress=False, split=split_half(ds))
    finally:
        torch.distributed.destroy_process_group()
    a, b = load_checkpoint(plain.last_path).state_dict, load_checkpoint(ddp.last_path).state_dict
    for name in a:
        torch.testing.assert_close(a[name], b[name], rtol=1e-5, atol=1e-6)


@pytest.mark.slow
def test_torchrun_two_cpu_processes(tmp_path: Path) -> None:
    """`torchrun --nproc_per_node 2 letac train` on a tiny folder: one run, both ranks in step."""
    torchrun = shutil.which("torchrun", path=str(Path(sys.executable).parent)) or shutil.which("torchrun")
    letac = shutil.which("letac", path=str(Path(sys.executable).parent))
    if torchrun is None or letac is None:
        pytest.skip("torchrun or the letac script is not on PATH")
    data = write_authors_folder(tmp_path / "data", n_trials=6)
    config = tmp_path / "train.toml"
    config.write_text(dump_toml(tiny_train_config(epochs=15, val_fraction=0.34, batch_size=16)))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [
            torchrun,
            "--standalone",
            "--nproc_per_node",
            "2",
            letac,
            "train",
            "--data",
            str(data),
            "--out",
            str(tmp_path / "run"),
            "--config",
            str(config),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=240,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout[proc.stdout.index("{") :])
    ckpt = load_checkpoint(tmp_path / "run" / "last.pt")
    assert ckpt.info["world_size"] == 2
    history = json.loads((tmp_path / "run" / "history.json").read_text())
    assert history[-1]["train_loss_mm2"] < history[0]["train_loss_mm2"]
    assert summary["epochs_run"] == 15
