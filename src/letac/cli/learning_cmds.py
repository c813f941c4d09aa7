"""CLI of the learned model: ``letac train``, ``curves``, ``eval-offline``, ``eval-probe`` and ``export``.

Each command parses its options, loads configs and calls one library function in
:mod:`letac.learning`; torch is never imported here (only through letac.learning, inside the commands).
"""

from __future__ import annotations

import json
import os
import shlex
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from letac.cli.main import CliGroups
from letac.cli.options import in_flag_words
from letac.errors import InputError
from letac.outputs import claim_output_files

__all__ = ["register"]


def _code_version() -> str:
    """Package version plus the git commit of the checkout (``letac.version.code_version``)."""
    from letac.version import code_version

    return code_version()


def _print_json(obj: Any) -> None:
    print(json.dumps(obj, indent=2, sort_keys=True, allow_nan=True))


def train_cmd(
    data: Annotated[
        Path, typer.Option("--data", help="Data set folder (letac zarr store or the authors' format).")
    ],
    out: Annotated[Path, typer.Option("--out", help="Run folder for checkpoints, config and logs.")],
    config: Annotated[Path | None, typer.Option("--config", help="TOML file of a TrainConfig.")] = None,
    epochs: Annotated[int | None, typer.Option("--epochs", help="Override the number of epochs.")] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Override the seed (split, init, shuffling).")
    ] = None,
    threads: Annotated[
        int | None, typer.Option("--threads", help="torch CPU threads (0: torch default).")
    ] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in --out from last.pt.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing run in --out.")] = False,
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Show a progress bar.")] = True,
) -> None:
    """Train the LeTac-MPC model end to end (runs under torchrun for data parallelism)."""
    import dataclasses

    from letac.config import from_mapping, load_toml
    from letac.datasets import open_dataset
    from letac.learning.training import TrainConfig, init_distributed_from_env, shutdown_distributed, train

    cfg = from_mapping(TrainConfig, load_toml(config), str(config)) if config is not None else TrainConfig()
    overrides: dict[str, Any] = {}
    if epochs is not None:
        overrides["epochs"] = epochs
    if seed is not None:
        overrides["seed"] = seed
    if threads is not None:
        overrides["num_threads"] = threads
    if overrides:
        with in_flag_words(epochs="--epochs", seed="--seed", num_threads="--threads"):
            cfg = dataclasses.replace(cfg, **overrides)
    distributed = init_distributed_from_env()
    try:
        dataset = open_dataset(data, seed=cfg.seed)
        result = train(
            dataset,
            out,
            cfg,
            resume=resume,
            force=force,
            progress=progress,
            command=shlex.join(["letac", *sys.argv[1:]]),
            code_version=_code_version(),
            log=lambda msg: print(msg, file=sys.stderr, flush=True),
        )
    finally:
        if distributed:
            shutdown_distributed()
    if not distributed or int(os.environ.get("RANK", "0")) == 0:
        best_val = result.best_metrics.get("val", {})
        _print_json(
            {
                "run_dir": str(result.run_dir),
                "best_checkpoint": str(result.best_path),
                # Counted from 1, as the log's "epoch 3/10" and "best (epoch 2)" count; the files
                # (history.json, checkpoint info) keep the 0-based index under "epoch".
                "best_epoch": result.best_epoch + 1,
                "epochs_run": len(result.history),
                "val_mae_terminal_mm": best_val.get("mae_terminal_mm"),
                "val_mae_horizon_mm": best_val.get("mae_horizon_mm"),
                "train_samples_per_s": result.samples_per_s,
            }
        )


def curves_cmd(
    run: Annotated[Path, typer.Argument(help="A `letac train` run folder (holds history.json).")],
    out: Annotated[
        Path | None, typer.Option("--out", help="PNG to write (default: RUN/curves.png, redrawn).")
    ] = None,
) -> None:
    """Training curves of a run: a table of loss and validation error per epoch, and the plot."""
    from letac.errors import DataError
    from letac.learning.training import CURVES_PNG, plot_history, selection_metric

    path = run / "history.json"
    try:
        history = json.loads(path.read_text())
    except FileNotFoundError:
        raise DataError(f"{path} not found; give a run folder written by `letac train`") from None
    except ValueError:
        raise DataError(f"{path} is not valid JSON; the run folder is damaged") from None
    if not history:
        raise DataError(f"{path} holds no epoch yet; wait for the first epoch to finish")
    best = min(range(len(history)), key=lambda i: selection_metric(history[i]["val"]))
    print(f"{'epoch':>5}  {'train loss mm^2':>15}  {'val MAE terminal mm':>19}  {'val MAE horizon mm':>18}")
    for i, h in enumerate(history):
        mark = "  <- best (best.pt)" if i == best else ""
        print(
            f"{int(h['epoch']) + 1:>5}  {h['train_loss_mm2']:>15.4f}  {h['val']['mae_terminal_mm']:>19.4f}"
            f"  {h['val']['mae_horizon_mm']:>18.4f}{mark}"
        )
    print(f"plot: {plot_history(history, out if out is not None else run / CURVES_PNG)}")


def eval_offline_cmd(
    data: Annotated[Path, typer.Option("--data", help="Data set folder to evaluate on.")],
    checkpoint: Annotated[
        Path, typer.Option("--checkpoint", help="Checkpoint (.pt) written by letac train.")
    ],
    split: Annotated[
        str,
        typer.Option(
            "--split",
            help="auto (default): the held-out trials on the training data set, all of any other; "
            "or all | val | train of the seeded trial split.",
        ),
    ] = "auto",
    seed: Annotated[
        int | None, typer.Option("--seed", help="Split and data seed (default: the checkpoint's).")
    ] = None,
    val_fraction: Annotated[
        float | None, typer.Option("--val-fraction", help="Validation fraction (default: the checkpoint's).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Offline accuracy of a checkpoint: |p*_{n+N} - p_slip| over labelled contact frames."""
    from letac.datasets import open_dataset
    from letac.learning.offline import evaluate_checkpoint

    if split not in ("auto", "all", "val", "train"):
        raise InputError(f"--split must be auto, all, val or train, got {split!r}")
    result = evaluate_checkpoint(
        data, checkpoint, split=split, seed=seed, val_fraction=val_fraction, opener=open_dataset
    )
    for warning in result["warnings"]:
        print(f"letac: warning: {warning}", file=sys.stderr)
    if as_json:
        _print_json(result)
        return
    print(f"{checkpoint}: {result['n_frames']} frames of {result['n_trials']} trials ({result['split']})")
    print(
        f"  mae_terminal_mm {result['mae_terminal_mm']:.4f}   mae_horizon_mm {result['mae_horizon_mm']:.4f}"
    )
    for name, m in result["per_material"].items():
        print(f"  {name:16s} {m['mae_terminal_mm']:.4f} mm  ({m['n_frames']} frames)")


def eval_probe_cmd(
    data: Annotated[
        Path, typer.Option("--data", help="Data set folder with no-contact and labelled frames.")
    ],
    checkpoint: Annotated[
        Path, typer.Option("--checkpoint", help="Checkpoint (.pt) written by letac train.")
    ],
    frames: Annotated[int, typer.Option("--frames", help="Labelled contact frames per material.")] = 40,
    sigma_px: Annotated[
        float, typer.Option("--sigma-px", help="Gaussian (px) splitting a frame into smooth and fine parts.")
    ] = 4.0,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the frame sample.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """What a checkpoint reads: its predicted travel on contact frames, on their smooth and fine
    parts, on their marker motion and shading apart, and on their contact signal in grey and
    mirrored, against the labels."""
    from letac.learning.probe import ProbeOptions, cue_probe

    result = cue_probe(data, checkpoint, ProbeOptions(frames, sigma_px, seed))
    if as_json:
        _print_json(result)
        return
    print(
        f"{checkpoint} on {data} (sigma {sigma_px:g} px): mean predicted travel, mm "
        "(in brackets: its correlation with the truth)"
    )
    parts: tuple[tuple[str, str], ...] = (
        ("frame", "original"),
        ("smooth", "low_only"),
        ("fine", "high_only"),
        ("markers", "markers_only"),
        ("shading", "shading_only"),
        ("grey", "grey"),
        ("mirrored", "mirrored"),
    )
    print(
        f"  {'material':16s} {'frames':>6s} {'truth':>7s} "
        + " ".join(f"{label:>14s}" for label, _ in parts)
        + f" {'no contact':>10s}"
    )

    def cell(m: dict[str, Any], key: str) -> str:
        mean, corr = m[f"{key}_mm"], m[f"{key}_corr"]
        if mean is None:
            return "-"
        return f"{mean:+6.2f} ({'  -  ' if corr is None else f'{corr:+.2f}'})"

    for name, m in result["materials"].items():
        print(
            f"  {name:16s} {m['frames']:6d} {m['truth_travel_mm']:+7.2f} "
            + " ".join(f"{cell(m, key):>14s}" for _, key in parts)
            + f" {m['no_contact_mm']:+10.2f}"
        )
        if m["frames_tracked"] < m["frames"]:
            print(
                f"  {'':16s} markers and shading over the {m['frames_tracked']} frames whose markers "
                "were tracked"
            )


def export_cmd(
    checkpoint: Annotated[
        Path, typer.Option("--checkpoint", help="Checkpoint (.pt) written by letac train.")
    ],
    out: Annotated[Path, typer.Option("--out", help="Output file.")],
    kind: Annotated[
        str,
        typer.Option(
            "--kind",
            help="torchscript: runtime encoder file; slim: checkpoint without training state; "
            "shipped: slim checkpoint plus a manifest <out>.json.",
        ),
    ] = "torchscript",
    eval_json: Annotated[
        Path | None,
        typer.Option("--eval-json", help="(shipped) eval-offline JSON to record in the manifest."),
    ] = None,
    reproduce: Annotated[
        str, typer.Option("--reproduce", help="(shipped) command that reproduces the run.")
    ] = "",
    notes: Annotated[str, typer.Option("--notes", help="(shipped) free text for the manifest.")] = "",
    force: Annotated[bool, typer.Option("--force", help="Overwrite --out if it exists.")] = False,
) -> None:
    """Export the runtime encoder (TorchScript), a slim checkpoint, or a shipped checkpoint + manifest."""
    from letac.learning.checkpoint import manifest_path
    from letac.learning.export import export_runtime, export_slim_checkpoint, ship_checkpoint

    claim_output_files(out, *([manifest_path(out)] if kind == "shipped" else []), force=force)
    if kind == "torchscript":
        export_runtime(checkpoint, out)
    elif kind == "slim":
        export_slim_checkpoint(checkpoint, out)
    elif kind == "shipped":
        if not reproduce:
            raise InputError(
                "--kind shipped needs --reproduce 'letac train ...' (the command for the manifest)"
            )
        evaluation = json.loads(eval_json.read_text()) if eval_json is not None else None
        ship_checkpoint(
            checkpoint,
            out,
            reproduce_command=reproduce,
            evaluation=evaluation,
            notes=notes,
            shipped_code_version=_code_version(),
        )
    else:
        raise InputError(f"--kind must be torchscript, slim or shipped, got {kind!r}")
    print(str(out))


def register(groups: CliGroups) -> None:
    """Add ``train``, ``curves``, ``eval-offline`` and ``export``."""
    groups.root.command("train")(train_cmd)
    groups.root.command("curves")(curves_cmd)
    groups.root.command("eval-offline")(eval_offline_cmd)
    groups.root.command("eval-probe")(eval_probe_cmd)
    groups.root.command("export")(export_cmd)
