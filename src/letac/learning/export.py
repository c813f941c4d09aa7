"""Export for deployment: a TorchScript runtime file and a slim checkpoint (the encoder's latency
benchmark is :mod:`letac.bench.encoder`).

The runtime file is a ``torch.jit.save`` archive of the frozen embedding net (normalisation +
encoder, eval mode) with an extra file ``letac_runtime.json`` holding the model config, A_f, L_f,
the source checkpoint's SHA-256 and a SHA-256 of that metadata. :func:`load_runtime_model`
reads it (or a checkpoint directly).
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

import torch

from letac.config import atomic_write_bytes
from letac.learning.checkpoint import load_checkpoint, save_checkpoint, write_manifest
from letac.learning.runtime import (
    RUNTIME_FORMAT,
    RUNTIME_META_FILE,
    quiet_torchscript,
    runtime_metadata_sha256,
    script_embedding_net,
)

__all__ = [
    "export_runtime",
    "export_slim_checkpoint",
    "ship_checkpoint",
]


def export_runtime(checkpoint: str | os.PathLike[str], out: str | os.PathLike[str]) -> Path:
    """Write the TorchScript runtime file of ``checkpoint`` to ``out`` (atomically)."""
    ckpt = load_checkpoint(checkpoint)
    model = ckpt.eval_model()
    scripted = script_embedding_net(model)
    meta: dict[str, Any] = {
        "format": RUNTIME_FORMAT,
        "format_version": 1,
        "model_config": ckpt.model_config.to_json(),
        "a_f": model.layer.a_f.detach().to(torch.float64).tolist(),
        "l_f": model.lower_triangular_l_f().to(torch.float64).tolist(),
        "source_checkpoint_sha256": ckpt.sha256,
        "info": {
            k: ckpt.info.get(k) for k in ("command", "code_version", "data_fingerprint", "epoch", "metrics")
        },
    }
    meta["sha256"] = runtime_metadata_sha256(meta)
    buffer = io.BytesIO()
    with quiet_torchscript():
        torch.jit.save(scripted, buffer, _extra_files={RUNTIME_META_FILE: json.dumps(meta, sort_keys=True)})
    atomic_write_bytes(out, buffer.getvalue())
    return Path(out)


def export_slim_checkpoint(checkpoint: str | os.PathLike[str], out: str | os.PathLike[str]) -> Path:
    """Copy of ``checkpoint`` without its training state (what the package ships)."""
    ckpt = load_checkpoint(checkpoint)
    save_checkpoint(out, ckpt.model_config, ckpt.state_dict, ckpt.info)
    return Path(out)


def ship_checkpoint(
    checkpoint: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    reproduce_command: str,
    evaluation: dict[str, Any] | None = None,
    notes: str = "",
    shipped_code_version: str = "",
) -> Path:
    """Slim copy of ``checkpoint`` at ``out`` plus its manifest ``out.json``.

    The manifest records the command that reproduces the training run, the training command
    actually run, the data fingerprint, the validation metrics stored in the checkpoint, an
    optional offline ``evaluation`` (``letac eval-offline --json`` output) and the code version.
    """
    ckpt = load_checkpoint(checkpoint)
    save_checkpoint(out, ckpt.model_config, ckpt.state_dict, ckpt.info)
    write_manifest(
        out,
        {
            "command": reproduce_command,
            "training_command": ckpt.info.get("command", ""),
            "code_version": ckpt.info.get("code_version", ""),
            "shipped_with_code_version": shipped_code_version,
            "data_fingerprint": ckpt.info.get("data_fingerprint", ""),
            "epoch": ckpt.info.get("epoch"),
            "seed": ckpt.info.get("seed"),
            "metrics": {
                "training_validation": ckpt.info.get("metrics", {}),
                "eval_offline": evaluation or {},
            },
            "model_config": json.loads(ckpt.model_config.to_json()),
            "notes": notes,
        },
    )
    for path in (Path(out), Path(out).with_suffix(".json")):
        path.chmod(0o644)  # package data: world-readable (the atomic writer creates 0600 files)
    return Path(out)
