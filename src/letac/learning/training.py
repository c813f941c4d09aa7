"""End-to-end training of the LeTac-MPC model (paper Sec. III-C) on any grasp data set.

What one run does (``train``):

1. Split the data set by trial (``letac.datasets.split_by_trial``, seeded), keep the frames with a
   usable label, and decode every frame once into a uint8 cache at the model resolution.
2. AdamW (no weight decay on biases, norms and the layer's A_f, L_f), linear warm-up then cosine
   decay of the learning rate per step, gradient-norm clipping, and after every step
   ``MPCLayer.project_parameters`` so L_f stays lower-triangular under decoupled weight decay.
3. After every epoch: validation metrics (terminal MAE in mm on measured contact frames), a
   checkpoint ``last.pt`` with the full training state (for ``--resume``) and ``best.pt`` when the
   validation error improved; early stopping after ``patience_epochs`` epochs without improvement.

Determinism: every epoch re-seeds torch's global generator (dropout) and a private generator
(shuffling, augmentation) from (seed, epoch), so a run resumed after epoch k ends with the same
weights as an uninterrupted one, and equal seeds give equal weights on the same machine and
thread count.

Data parallel: launched under ``torchrun`` the caller initialises ``torch.distributed`` (gloo on
CPU, nccl on CUDA); each rank trains on a disjoint slice of every epoch's permutation through
``DistributedDataParallel``, every rank evaluates the whole validation split (so all take the same
early-stopping decision) and only rank 0 writes files.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import torch
from torch import nn

from letac.config import atomic_write_bytes, atomic_write_text, dump_toml, require, to_mapping
from letac.datasets.records import GraspDataset
from letac.errors import CheckpointError, DataError
from letac.learning.checkpoint import load_checkpoint, save_checkpoint
from letac.learning.data import FrameTensors, build_frame_tensors, select_frames
from letac.learning.evaluation import offline_metrics, predict_trajectories
from letac.learning.loss import LossConfig, letac_loss
from letac.learning.model import LeTacModel, ModelConfig
from letac.learning.preprocessing import augment_batch, uint8_batch_to_float

__all__ = [
    "CURVES_PNG",
    "TrainConfig",
    "TrainResult",
    "init_distributed_from_env",
    "plot_history",
    "selection_metric",
    "shutdown_distributed",
    "train",
]


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on besides the data (saved as ``config.toml`` in the run).

    ``lr`` is the peak learning rate (after ``warmup_epochs``), decayed by a cosine to
    ``lr * min_lr_ratio`` at ``epochs``; ``patience_epochs`` 0 disables early stopping;
    ``label_kinds`` selects the training frames (the offline metrics always use measured contact
    frames); ``contact_frames_only`` also drops contact-trial frames that show no contact
    (:func:`letac.learning.data.select_frames`; training and validation alike); ``num_threads`` 0
    keeps torch's default.
    """

    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    epochs: int = 24
    batch_size: int = 64
    lr: float = 2e-3
    weight_decay: float = 0.01
    warmup_epochs: float = 1.0
    schedule: Literal["cosine", "constant"] = "cosine"
    min_lr_ratio: float = 0.02
    grad_clip_norm: float = 10.0
    patience_epochs: int = 8
    val_fraction: float = 0.2
    seed: int = 0
    label_kinds: tuple[str, ...] = ("measured", "pseudo", "empty")
    contact_frames_only: bool = False
    eval_batch_size: int = 256
    num_threads: int = 0

    def __post_init__(self) -> None:
        require(self.epochs >= 1, f"epochs must be >= 1, got {self.epochs}")
        require(self.batch_size >= 2, f"batch_size must be >= 2 (BatchNorm), got {self.batch_size}")
        require(self.lr > 0.0, f"lr must be > 0, got {self.lr}")
        require(self.weight_decay >= 0.0, "weight_decay must be >= 0")
        require(self.warmup_epochs >= 0.0, "warmup_epochs must be >= 0")
        require(0.0 <= self.min_lr_ratio <= 1.0, "min_lr_ratio must be in [0, 1]")
        require(self.grad_clip_norm > 0.0, "grad_clip_norm must be > 0")
        require(self.patience_epochs >= 0, "patience_epochs must be >= 0")
        require(0.0 < self.val_fraction < 1.0, f"val_fraction must be in (0, 1), got {self.val_fraction}")
        allowed = {"measured", "pseudo", "empty"}
        require(
            len(self.label_kinds) > 0 and set(self.label_kinds) <= allowed,
            f"label_kinds must be a non-empty subset of {sorted(allowed)}, got {list(self.label_kinds)}",
        )
        require(self.eval_batch_size >= 1, "eval_batch_size must be >= 1")
        require(self.num_threads >= 0, "num_threads must be >= 0")


@dataclass(frozen=True)
class TrainResult:
    """Outcome of :func:`train`: checkpoint paths, the best validation metrics and the history."""

    run_dir: Path
    best_path: Path
    last_path: Path
    best_epoch: int
    best_metrics: dict[str, Any]
    history: list[dict[str, Any]]
    samples_per_s: float


#: The training-curve plot ``train`` writes into the run folder after every epoch.
CURVES_PNG = "curves.png"


def plot_history(history: list[dict[str, Any]], path: Path) -> Path:
    """Training curves of a run (its ``history.json`` entries) as a PNG, written atomically.

    Top: the mean training loss per epoch (mm^2, log scale). Bottom: the validation error of
    the predicted terminal width (``mae_terminal_mm``) and over the horizon (``mae_horizon_mm``),
    mm, with the best epoch (by the metric training selects on: the one ``best.pt`` holds) marked. Epochs are
    counted from 1, as the log counts them.
    """
    import io

    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    epochs = [int(h["epoch"]) + 1 for h in history]
    loss = [float(h["train_loss_mm2"]) for h in history]
    terminal = [float(h["val"]["mae_terminal_mm"]) for h in history]
    horizon = [float(h["val"]["mae_horizon_mm"]) for h in history]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, constrained_layout=True)
    top.plot(epochs, loss, "o-", ms=3, label="training loss")
    top.set_yscale("log")
    top.set_ylabel("loss (mm$^2$)")
    top.legend(fontsize=8)
    bottom.plot(epochs, terminal, "o-", ms=3, label="validation MAE, terminal width")
    bottom.plot(epochs, horizon, "s--", ms=3, lw=1, label="validation MAE, over the horizon")
    if history:
        k = min(range(len(history)), key=lambda i: selection_metric(history[i]["val"]))
        bottom.plot(
            [epochs[k]], [terminal[k]], "*", ms=12, color="tab:red", label=f"best (epoch {epochs[k]})"
        )
    bottom.set_xlabel("epoch")
    bottom.set_ylabel("error (mm)")
    bottom.legend(fontsize=8)
    fig.suptitle("letac train: loss and validation error per epoch")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path


def _split_indices(dataset: GraspDataset, val_fraction: float, seed: int) -> tuple[list[int], list[int]]:
    from letac.datasets import split_by_trial  # the DATA layer's trial-level split

    train_idx, val_idx = split_by_trial(dataset, val_fraction=val_fraction, seed=seed)
    return list(train_idx), list(val_idx)


def _param_groups(model: LeTacModel, weight_decay: float) -> list[dict[str, Any]]:
    decay, no_decay = [], []
    for name, param in model.named_parameters():
        if not param.requires_grad:
            continue
        if param.ndim <= 1 or name.startswith("layer."):
            no_decay.append(param)
        else:
            decay.append(param)
    return [
        {"params": decay, "weight_decay": weight_decay},
        {"params": no_decay, "weight_decay": 0.0},
    ]


def _lr_factor(config: TrainConfig, step: int, steps_per_epoch: int) -> float:
    warmup = config.warmup_epochs * steps_per_epoch
    if warmup > 0 and step < warmup:
        return (step + 1) / warmup
    if config.schedule == "constant":
        return 1.0
    total = max(1.0, config.epochs * steps_per_epoch - warmup)
    progress = min(1.0, (step - warmup) / total)
    return config.min_lr_ratio + (1.0 - config.min_lr_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))


def _epoch_seed(seed: int, epoch: int) -> int:
    return (seed * 1_000_003 + epoch * 7919 + 17) % (2**62)


def init_distributed_from_env() -> bool:
    """Join the process group torchrun describes (WORLD_SIZE > 1); gloo on CPU, nccl with CUDA.

    Returns True when this process is part of a multi-process run (then call
    :func:`shutdown_distributed` at the end), False for a plain single-process run.
    """
    if int(os.environ.get("WORLD_SIZE", "1")) <= 1:
        return False
    backend = "nccl" if torch.cuda.is_available() else "gloo"
    torch.distributed.init_process_group(backend=backend)
    return True


def shutdown_distributed() -> None:
    """Leave the process group, if one was joined."""
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        torch.distributed.destroy_process_group()


def _dist_info() -> tuple[int, int]:
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        return torch.distributed.get_rank(), torch.distributed.get_world_size()
    return 0, 1


def selection_metric(metrics: dict[str, Any]) -> float:
    """The validation number ``best.pt`` is chosen by (lower is better): the terminal MAE in mm,
    or the root of the loss where no frame is scored."""
    mae = metrics.get("mae_terminal_mm", float("nan"))
    return float(mae) if math.isfinite(mae) else math.sqrt(max(0.0, float(metrics["loss_mm2"])))


class _ProgressReporter:
    """Rich progress bar (rank 0, when enabled) or nothing."""

    def __init__(self, enabled: bool, epochs: int) -> None:
        self.progress: Any = None
        if enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self.progress = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.fields[status]}"),
                console=Console(stderr=True),
            )
            self.progress.start()
            self.epochs_task = self.progress.add_task("epochs", total=epochs, status="")
            self.steps_task = self.progress.add_task("steps", total=1, status="")

    def cache(self, done: int, total: int, label: str) -> None:
        if self.progress is not None:
            self.progress.update(self.steps_task, description=f"decode {label}", completed=done, total=total)

    def start_epoch(self, epoch: int, steps: int) -> None:
        if self.progress is not None:
            self.progress.update(self.steps_task, description=f"epoch {epoch + 1}", completed=0, total=steps)

    def step(self, loss: float) -> None:
        if self.progress is not None:
            self.progress.update(self.steps_task, advance=1, status=f"loss {loss:.4f} mm^2")

    def end_epoch(self, epoch: int, status: str) -> None:
        if self.progress is not None:
            self.progress.update(self.epochs_task, completed=epoch + 1, status=status)

    def log(self, message: str, fallback: Callable[[str], None]) -> None:
        """Print above the bar when it is shown, else through ``fallback``."""
        if self.progress is not None:
            self.progress.console.print(message, markup=False, highlight=False)
        else:
            fallback(message)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()


def _tensorboard_writer(run_dir: Path) -> Any:
    try:
        from torch.utils.tensorboard import SummaryWriter
    except Exception:  # the optional 'tensorboard' extra is not installed
        return None
    return SummaryWriter(log_dir=str(run_dir / "tensorboard"))


def train(
    dataset: GraspDataset,
    run_dir: str | Path,
    config: TrainConfig,
    *,
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
    split: tuple[Sequence[int], Sequence[int]] | None = None,
    command: str = "",
    code_version: str = "",
    log: Callable[[str], None] | None = None,
    max_epochs_this_call: int | None = None,
) -> TrainResult:
    """Train a model on ``dataset`` into ``run_dir`` (see the module docstring).

    ``split`` (train, val frame indices) overrides the seeded trial split; ``resume`` continues from
    ``run_dir/last.pt``; an existing run is refused unless ``resume`` or ``force``.
    ``max_epochs_this_call`` stops after that many epochs of this call (the schedule still spans
    ``config.epochs``), so a long run can be done in slices with ``resume``.
    """
    run = Path(run_dir)
    rank, world = _dist_info()
    is_main = rank == 0
    plain_say: Callable[[str], None] = log if (log is not None and is_main) else (lambda _msg: None)
    last_path, best_path = run / "last.pt", run / "best.pt"
    if not resume and last_path.exists() and not force:
        raise DataError(
            f"{run} already holds a training run; pass --resume to continue it or --force to overwrite"
        )
    if resume and not last_path.exists():
        raise CheckpointError(
            f"nothing to resume: {last_path} does not exist; drop --resume to start a new run"
        )
    if config.num_threads > 0:
        torch.set_num_threads(config.num_threads)

    fingerprint = dataset.fingerprint()
    train_all, val_all = (
        split if split is not None else _split_indices(dataset, config.val_fraction, config.seed)
    )
    records = dataset.records
    only = config.contact_frames_only
    train_idx = select_frames(records, train_all, config.label_kinds, contact_frames_only=only)
    val_idx = select_frames(records, val_all, ("measured", "pseudo", "empty"), contact_frames_only=only)
    if not train_idx or not val_idx:
        raise DataError(
            f"the split left {len(train_idx)} training and {len(val_idx)} validation frames with labels; "
            "use a data set with more labelled trials or another val_fraction"
        )
    train_trials = sorted({records[i].trial_id for i in train_idx})
    val_trial_of_frame = [records[i].trial_id for i in val_idx]
    plain_say(
        f"split: {len(train_idx)} training frames ({len(train_trials)} trials), "
        f"{len(val_idx)} validation frames"
    )

    reporter = _ProgressReporter(progress and is_main, config.epochs)

    def say(message: str) -> None:
        reporter.log(message, plain_say)

    try:
        pre = config.model.preprocess
        t0 = time.perf_counter()
        train_frames = build_frame_tensors(
            dataset, train_idx, pre, on_progress=lambda d, t: reporter.cache(d, t, "train")
        )
        val_frames = build_frame_tensors(
            dataset, val_idx, pre, on_progress=lambda d, t: reporter.cache(d, t, "val")
        )
        say(f"decoded {len(train_frames) + len(val_frames)} frames in {time.perf_counter() - t0:.1f} s")
        return _train_loop(
            config,
            run,
            train_frames,
            val_frames,
            val_trial_of_frame,
            fingerprint,
            resume=resume,
            reporter=reporter,
            rank=rank,
            world=world,
            say=say,
            info_base={
                "command": command,
                "code_version": code_version,
                "data_fingerprint": fingerprint,
                "image_shape": [int(v) for v in dataset.image_shape],  # (H, W) of the training frames
                "seed": config.seed,
                "n_train_frames": len(train_idx),
                "n_val_frames": len(val_idx),
                "n_train_trials": len(train_trials),
                "world_size": world,
                "train_config": to_mapping(config),
            },
            paths=(last_path, best_path),
            max_epochs_this_call=max_epochs_this_call,
        )
    finally:
        reporter.close()


def _train_loop(
    config: TrainConfig,
    run: Path,
    train_frames: FrameTensors,
    val_frames: FrameTensors,
    val_trial_of_frame: list[str],
    fingerprint: str,
    *,
    resume: bool,
    reporter: _ProgressReporter,
    rank: int,
    world: int,
    say: Callable[[str], None],
    info_base: dict[str, Any],
    paths: tuple[Path, Path],
    max_epochs_this_call: int | None,
) -> TrainResult:
    last_path, best_path = paths
    is_main = rank == 0
    torch.manual_seed(_epoch_seed(config.seed, -1))
    model = LeTacModel(config.model)
    optimizer = torch.optim.AdamW(_param_groups(model, config.weight_decay), lr=config.lr)
    start_epoch, best_value, best_epoch, bad_epochs = 0, math.inf, -1, 0
    history: list[dict[str, Any]] = []
    best_metrics: dict[str, Any] = {}
    if resume:
        ckpt = load_checkpoint(last_path)
        if ckpt.model_config != config.model:
            raise CheckpointError(
                f"{last_path} was trained with another model config; resume with the same --config"
            )
        if ckpt.info.get("data_fingerprint") != fingerprint:
            raise CheckpointError(
                f"{last_path} was trained on other data (fingerprint differs); resume on the same --data"
            )
        state = ckpt.training_state
        if state is None:
            raise CheckpointError(f"{last_path} has no training state; it cannot be resumed")
        model.load_state_dict(ckpt.state_dict)
        optimizer.load_state_dict(state["optimizer"])
        start_epoch = int(state["epoch"]) + 1
        best_value, best_epoch, bad_epochs = (
            float(state["best_value"]),
            int(state["best_epoch"]),
            int(state["bad_epochs"]),
        )
        history = json.loads(state["history"])
        best_metrics = json.loads(state["best_metrics"])
        say(f"resumed after epoch {start_epoch} from {last_path}")
    if is_main:
        run.mkdir(parents=True, exist_ok=True)
        atomic_write_text(run / "config.toml", dump_toml(config))

    ddp_model: nn.Module = model
    if world > 1:
        ddp_model = nn.parallel.DistributedDataParallel(model)
    writer = _tensorboard_writer(run) if is_main else None

    n_train = len(train_frames)
    per_rank_batch = max(2, config.batch_size // world)
    per_rank_samples = n_train // world
    steps_per_epoch = max(1, per_rank_samples // per_rank_batch)
    throughput: list[float] = []
    stopped_early = False
    try:
        end_epoch = config.epochs
        if max_epochs_this_call is not None:
            end_epoch = min(end_epoch, start_epoch + max_epochs_this_call)
        for epoch in range(start_epoch, end_epoch):
            if config.patience_epochs and bad_epochs >= config.patience_epochs:
                stopped_early = True
                break
            seed = _epoch_seed(config.seed, epoch)
            torch.manual_seed(seed)
            generator = torch.Generator().manual_seed(seed)
            perm = torch.randperm(n_train, generator=generator)
            mine = perm[rank * per_rank_samples : (rank + 1) * per_rank_samples]
            model.train()
            reporter.start_epoch(epoch, steps_per_epoch)
            loss_sum, t_epoch = 0.0, time.perf_counter()
            for step in range(steps_per_epoch):
                global_step = epoch * steps_per_epoch + step
                for group in optimizer.param_groups:
                    group["lr"] = config.lr * _lr_factor(config, global_step, steps_per_epoch)
                idx = mine[step * per_rank_batch : (step + 1) * per_rank_batch]
                if len(idx) < 2:
                    idx = mine[:per_rank_batch]
                images = uint8_batch_to_float(train_frames.images[idx])
                images = augment_batch(
                    images,
                    config.model.preprocess.augment,
                    generator,
                    offset_dn=config.model.preprocess.pixel_offset_dn,
                )
                pred = ddp_model(images, train_frames.width_mm[idx], train_frames.velocity_mm_s[idx])
                loss = letac_loss(pred, train_frames.target_mm[idx], config.loss)
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip_norm)
                optimizer.step()
                model.layer.project_parameters()
                loss_value = float(loss.detach())
                loss_sum += loss_value
                reporter.step(loss_value)
            train_s = time.perf_counter() - t_epoch
            samples_per_s = steps_per_epoch * per_rank_batch * world / max(train_s, 1e-9)
            throughput.append(samples_per_s)
            val = offline_metrics(
                predict_trajectories(model, val_frames, config.eval_batch_size),
                val_frames,
                val_trial_of_frame,
                config.loss,
            )
            value = selection_metric(val)
            improved = value < best_value
            if improved:
                best_value, best_epoch, bad_epochs = value, epoch, 0
            else:
                bad_epochs += 1
            entry = {
                "epoch": epoch,
                "train_loss_mm2": loss_sum / steps_per_epoch,
                "lr": optimizer.param_groups[0]["lr"],
                "train_samples_per_s": samples_per_s,
                "train_s": train_s,
                "val": {k: v for k, v in val.items() if k != "per_material"},
            }
            history.append(entry)
            if improved:
                best_metrics = {"epoch": epoch, "val": val}
            status = (
                f"loss {entry['train_loss_mm2']:.4f} mm^2 | val mae {val['mae_terminal_mm']:.3f} mm "
                f"| best {best_value:.3f} mm (epoch {best_epoch + 1}) | {samples_per_s:.0f} samples/s"
            )
            reporter.end_epoch(epoch, status)
            say(f"epoch {epoch + 1}/{config.epochs}: {status}")
            if is_main:
                info = {
                    **info_base,
                    "epoch": epoch,
                    "metrics": {"val": val, "train_loss_mm2": entry["train_loss_mm2"]},
                }
                if improved:
                    save_checkpoint(best_path, config.model, model.state_dict(), info)
                save_checkpoint(
                    last_path,
                    config.model,
                    model.state_dict(),
                    info,
                    training_state={
                        "optimizer": optimizer.state_dict(),
                        "epoch": epoch,
                        "best_value": best_value,
                        "best_epoch": best_epoch,
                        "bad_epochs": bad_epochs,
                        "history": json.dumps(history),
                        "best_metrics": json.dumps(best_metrics),
                    },
                )
                atomic_write_text(run / "history.json", json.dumps(history, indent=1) + "\n")
                plot_history(history, run / CURVES_PNG)
                if writer is not None:
                    writer.add_scalar("train/loss_mm2", entry["train_loss_mm2"], epoch)
                    writer.add_scalar("train/samples_per_s", samples_per_s, epoch)
                    writer.add_scalar("val/mae_terminal_mm", val["mae_terminal_mm"], epoch)
                    writer.add_scalar("val/mae_horizon_mm", val["mae_horizon_mm"], epoch)
                    writer.add_scalar("val/loss_mm2", val["loss_mm2"], epoch)
                    writer.add_scalar("lr", entry["lr"], epoch)
    finally:
        if writer is not None:
            writer.close()
    if stopped_early:
        say(f"early stop: no validation improvement for {config.patience_epochs} epochs")
    return TrainResult(
        run_dir=run,
        best_path=best_path,
        last_path=last_path,
        best_epoch=best_epoch,
        best_metrics=best_metrics,
        history=history,
        samples_per_s=float(sorted(throughput)[len(throughput) // 2]) if throughput else float("nan"),
    )
