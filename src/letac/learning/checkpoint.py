"""Checkpoint files: safe to load (``torch.load(weights_only=True)``), self-describing, tamper-evident.

A checkpoint is a ``torch.save`` of a plain dict holding only tensors, strings, numbers and
containers of them:

    format          "letac-checkpoint"          (foreign files lack it and are refused)
    format_version  1
    model_config    JSON text of :class:`~letac.learning.model.ModelConfig`
    info            JSON text: metrics, data fingerprint, command, code version, epoch, ...
    state_dict      {name: tensor} of the model
    sha256          hex SHA-256 over format, version, model_config and every state tensor
                    (name, dtype, shape, bytes), so an edited weight or config is detected
    training_state  (optional, for ``--resume``) optimiser/scheduler state, epoch, history

Shipped checkpoints also have a manifest ``<name>.json`` beside them (:func:`write_manifest`)
holding the SHA-256 of the whole file; :func:`load_checkpoint` checks it when it is present.
Every failure is a :class:`~letac.errors.CheckpointError` naming the fix.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from letac.config import atomic_write_bytes, atomic_write_text
from letac.errors import CheckpointError, ConfigError
from letac.learning.file_kind import unreadable_reason
from letac.learning.model import LeTacModel, ModelConfig

__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_FORMAT_VERSION",
    "Checkpoint",
    "file_sha256",
    "load_checkpoint",
    "manifest_path",
    "not_a_checkpoint",
    "save_checkpoint",
    "unreadable_reason",
    "weights_sha256",
    "write_manifest",
]

CHECKPOINT_FORMAT = "letac-checkpoint"
CHECKPOINT_FORMAT_VERSION = 1


@dataclass(frozen=True, eq=False)
class Checkpoint:
    """A loaded, verified checkpoint."""

    model_config: ModelConfig
    state_dict: dict[str, torch.Tensor]
    info: dict[str, Any]
    sha256: str
    training_state: dict[str, Any] | None = None

    def eval_model(self) -> LeTacModel:
        """The trained model (its config and weights) in eval mode."""
        model = LeTacModel(self.model_config)
        model.load_state_dict(self.state_dict)
        model.eval()
        return model


def weights_sha256(model_config_json: str, state_dict: Mapping[str, torch.Tensor]) -> str:
    """SHA-256 of the format tag, the config text and every tensor (name, dtype, shape, bytes)."""
    digest = hashlib.sha256()
    digest.update(f"{CHECKPOINT_FORMAT}/{CHECKPOINT_FORMAT_VERSION}\n".encode())
    digest.update(model_config_json.encode())
    for name in sorted(state_dict):
        tensor = state_dict[name].detach().cpu().contiguous()
        digest.update(f"\n{name}|{tensor.dtype}|{tuple(tensor.shape)}|".encode())
        if tensor.numel():
            digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def manifest_path(checkpoint_path: str | os.PathLike[str]) -> Path:
    """``foo.pt`` -> ``foo.json`` (the manifest beside a shipped checkpoint)."""
    return Path(checkpoint_path).with_suffix(".json")


def save_checkpoint(
    path: str | os.PathLike[str],
    model_config: ModelConfig,
    state_dict: Mapping[str, torch.Tensor],
    info: Mapping[str, Any],
    training_state: Mapping[str, Any] | None = None,
) -> str:
    """Write a checkpoint atomically (temp file + rename); returns its weights SHA-256."""
    config_json = model_config.to_json()
    tensors = {name: t.detach().cpu().clone() for name, t in state_dict.items()}
    sha = weights_sha256(config_json, tensors)
    payload: dict[str, Any] = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_FORMAT_VERSION,
        "model_config": config_json,
        "info": json.dumps(dict(info), sort_keys=True, default=_json_default),
        "state_dict": tensors,
        "sha256": sha,
    }
    if training_state is not None:
        payload["training_state"] = dict(training_state)
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(path, buffer.getvalue())
    return sha


def _json_default(value: Any) -> Any:
    if isinstance(value, torch.Tensor):
        return value.tolist()
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def not_a_checkpoint(path: Path, why: str) -> CheckpointError:
    """The one message for a file that is not a usable letac model file."""
    return CheckpointError(
        f"not a letac checkpoint ({path}): {why}; use a file written by `letac train` or `letac export`"
    )


def load_checkpoint(path: str | os.PathLike[str], *, verify_manifest: bool = True) -> Checkpoint:
    """Load and verify a checkpoint written by :func:`save_checkpoint`.

    Uses ``torch.load(weights_only=True)`` (no arbitrary code runs); refuses foreign files, files
    whose tensors or config do not match their SHA-256, files that disagree with their manifest,
    and configs this code cannot build.
    """
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"checkpoint {p} not found; check the path or train one with `letac train`")
    if verify_manifest and manifest_path(p).is_file():
        try:
            manifest = json.loads(manifest_path(p).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise CheckpointError(f"manifest {manifest_path(p)} is unreadable ({exc}); restore it") from None
        expected = manifest.get("file_sha256") if isinstance(manifest, dict) else None
        if expected is not None and expected != file_sha256(p):
            raise CheckpointError(
                f"checkpoint {p} does not match the SHA-256 in its manifest (tampered or replaced); "
                "restore it"
            )
    why = unreadable_reason(p)
    if why is not None:
        raise not_a_checkpoint(p, why)
    try:
        payload = torch.load(p, map_location="cpu", weights_only=True)
    except Exception:
        # torch's own text is left out on purpose: it suggests weights_only=False, i.e. letting
        # the file run code, which is never the fix for a file that is not ours.
        raise not_a_checkpoint(p, "a torch file holding more than tensors and plain data") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise not_a_checkpoint(p, f"no '{CHECKPOINT_FORMAT}' format tag")
    version = payload.get("format_version")
    if version != CHECKPOINT_FORMAT_VERSION:
        raise CheckpointError(
            f"{p} has checkpoint format version {version!r}, this letac reads {CHECKPOINT_FORMAT_VERSION}; "
            "retrain or use a matching letac version"
        )
    config_json = payload.get("model_config")
    state = payload.get("state_dict")
    sha = payload.get("sha256")
    if not isinstance(config_json, str) or not isinstance(state, dict) or not isinstance(sha, str):
        raise CheckpointError(f"{p} is missing model_config, state_dict or sha256; the file is damaged")
    if not all(isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()):
        raise CheckpointError(f"{p} has a malformed state_dict; the file is damaged")
    if weights_sha256(config_json, state) != sha:
        raise CheckpointError(
            f"{p} fails its SHA-256 check (weights or config changed after saving); restore it"
        )
    try:
        model_config = ModelConfig.from_json(config_json)
    except (ConfigError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{p} has a model config this letac cannot build ({exc}); retrain") from None
    try:
        info = json.loads(payload.get("info", "{}"))
    except (TypeError, json.JSONDecodeError):
        info = {}
    training_state = payload.get("training_state")
    return Checkpoint(
        model_config=model_config,
        state_dict=state,
        info=info if isinstance(info, dict) else {},
        sha256=sha,
        training_state=training_state if isinstance(training_state, dict) else None,
    )


def write_manifest(checkpoint_path: str | os.PathLike[str], fields: Mapping[str, Any]) -> Path:
    """Write ``<checkpoint>.json`` with the file's SHA-256, its weights SHA-256 and ``fields``."""
    p = Path(checkpoint_path)
    ckpt = load_checkpoint(p, verify_manifest=False)
    manifest = {
        "format": CHECKPOINT_FORMAT,
        "checkpoint": p.name,
        "file_sha256": file_sha256(p),
        "weights_sha256": ckpt.sha256,
        "size_bytes": p.stat().st_size,
        **dict(fields),
    }
    out = manifest_path(p)
    atomic_write_text(out, json.dumps(manifest, indent=2, sort_keys=True, default=_json_default) + "\n")
    return out
