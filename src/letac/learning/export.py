"""Export for deployment: a TorchScript runtime file, a slim checkpoint, and the encoder latency bench.

The runtime file is a ``torch.jit.save`` archive of the frozen embedding net (normalisation +
encoder, eval mode) with an extra file ``letac_runtime.json`` holding the model config, A_f, L_f,
the source checkpoint's SHA-256 and a SHA-256 of that metadata. :func:`load_runtime_model`
reads it (or a checkpoint directly).
"""

from __future__ import annotations

import io
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from letac.config import atomic_write_bytes
from letac.learning.checkpoint import load_checkpoint, save_checkpoint, write_manifest
from letac.learning.model import LeTacModel, ModelConfig
from letac.learning.preprocessing import resize_image
from letac.learning.runtime import (
    RUNTIME_FORMAT,
    RUNTIME_META_FILE,
    load_runtime_model,
    quiet_torchscript,
    runtime_metadata_sha256,
    script_embedding_net,
)

__all__ = [
    "benchmark_encoder",
    "benchmark_training_step",
    "export_runtime",
    "export_slim_checkpoint",
    "ship_checkpoint",
]


def export_runtime(checkpoint: str | os.PathLike[str], out: str | os.PathLike[str]) -> Path:
    """Write the TorchScript runtime file of ``checkpoint`` to ``out`` (atomically)."""
    ckpt = load_checkpoint(checkpoint)
    model = LeTacModel(ckpt.model_config)
    model.load_state_dict(ckpt.state_dict)
    model.eval()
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


def benchmark_training_step(
    model_config: ModelConfig, *, steps: int = 30, batch_size: int = 64, seed: int = 0
) -> dict[str, Any]:
    """Training throughput (samples/s) of ``model_config``: augmentation + forward + backward + AdamW.

    Random uint8 frames at the model resolution; the median over ``steps`` timed steps (after 3
    warm-up steps) is reported, with the step time's p90.
    """
    from letac.learning.loss import LossConfig, letac_loss
    from letac.learning.preprocessing import augment_batch, uint8_batch_to_float

    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    model = LeTacModel(model_config).train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3)
    pre = model_config.preprocess
    images = torch.randint(
        0, 256, (batch_size, pre.height_px, pre.width_px, 3), dtype=torch.uint8, generator=generator
    )
    p_mm = torch.full((batch_size,), 20.0)
    v_mm_s = torch.zeros(batch_size)
    target = torch.full((batch_size,), 20.5)
    times = []
    for k in range(steps + 3):
        t0 = time.perf_counter()
        x = augment_batch(uint8_batch_to_float(images), pre.augment, generator)
        loss = letac_loss(model(x, p_mm, v_mm_s), target, LossConfig())
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        model.layer.project_parameters()
        if k >= 3:
            times.append(time.perf_counter() - t0)
    step_s = float(np.median(times))
    return {
        "batch_size": batch_size,
        "steps": steps,
        "step_median_ms": 1e3 * step_s,
        "step_p90_ms": 1e3 * float(np.percentile(times, 90)),
        "samples_per_s": batch_size / step_s,
        "augmentation": pre.augment.enabled,
    }


def _timings_ms(fn: Any, repeats: int) -> dict[str, float]:
    for _ in range(max(5, repeats // 10)):
        fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    arr = np.asarray(samples)
    return {
        "median_ms": float(np.median(arr)),
        "p99_ms": float(np.percentile(arr, 99)),
        "mean_ms": float(arr.mean()),
    }


def benchmark_encoder(
    path: str | os.PathLike[str],
    *,
    repeats: int = 300,
    frame_shape: tuple[int, int] = (224, 224),
    num_threads: int = 1,
    seed: int = 0,
    train_steps: int = 0,
) -> dict[str, Any]:
    """Single-frame CPU latency of ``encode`` (resize + TorchScript net), beside the eager model.

    Both variants run in the same process on the same seeded random frame; ``ratio_eager_vs_runtime``
    is eager median / runtime median. ``max_abs_diff`` is the largest difference of their embeddings.
    ``train_steps`` > 0 adds the training throughput of the same model config
    (:func:`benchmark_training_step`).
    """
    torch.set_num_threads(num_threads)
    runtime = load_runtime_model(path)
    frame = np.random.default_rng(seed).integers(0, 256, (*frame_shape, 3), dtype=np.uint8)
    pre = runtime.model_config.preprocess
    model = LeTacModel(runtime.model_config)
    # Rebuild the eager twin from the checkpoint when we have one (runtime files carry no state dict).
    eager_available = True
    try:
        ckpt = load_checkpoint(path)
        model.load_state_dict(ckpt.state_dict)
    except Exception:
        eager_available = False
    model.eval()
    net = model.embedding_net().eval()

    def eager_encode() -> np.ndarray:
        resized = resize_image(frame, pre)
        with torch.inference_mode():
            return net(torch.from_numpy(resized).unsqueeze(0))[0].to(torch.float64).numpy()

    runtime_t = _timings_ms(lambda: runtime.encoder.encode(frame), repeats)
    resize_t = _timings_ms(lambda: resize_image(frame, pre), repeats)
    result: dict[str, Any] = {
        "model": str(path),
        "encoder_kind": runtime.model_config.encoder.kind,
        "input_px": [pre.height_px, pre.width_px],
        "frame_px": list(frame_shape),
        "torch_threads": torch.get_num_threads(),
        "repeats": repeats,
        "runtime_encode": runtime_t,
        "resize_only": resize_t,
        "n_parameters": int(sum(p.numel() for p in model.encoder.parameters())),
    }
    if train_steps > 0:
        result["training"] = benchmark_training_step(runtime.model_config, steps=train_steps, seed=seed)
    if eager_available:
        eager_t = _timings_ms(eager_encode, repeats)
        result["eager_encode"] = eager_t
        result["ratio_eager_vs_runtime"] = eager_t["median_ms"] / runtime_t["median_ms"]
        result["max_abs_diff"] = float(np.abs(eager_encode() - runtime.encoder.encode(frame)).max())
    return result
