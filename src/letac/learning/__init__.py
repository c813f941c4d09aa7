"""The learned model (L3, the only package importing torch).

Encoders, the differentiable MPC layer, training, offline evaluation and export of a runtime
encoder. Names are resolved lazily (importing ``letac.learning`` alone imports nothing heavy):

    from letac.learning import MPCLayer, LeTacModel, ModelConfig, TrainConfig, train
    from letac.learning import load_checkpoint, load_runtime_model
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    "MPCLayer": "letac.learning.mpc_layer",
    "EncoderConfig": "letac.learning.encoders",
    "CompactCNN": "letac.learning.encoders",
    "MLPHead": "letac.learning.encoders",
    "ResNetEncoder": "letac.learning.encoders",
    "paper_resnet152_config": "letac.learning.encoders",
    "PreprocessConfig": "letac.learning.preprocessing",
    "AugmentConfig": "letac.learning.preprocessing",
    "LossConfig": "letac.learning.loss",
    "letac_loss": "letac.learning.loss",
    "LeTacModel": "letac.learning.model",
    "ModelConfig": "letac.learning.model",
    "TrainConfig": "letac.learning.training",
    "train": "letac.learning.training",
    "Checkpoint": "letac.learning.checkpoint",
    "load_checkpoint": "letac.learning.checkpoint",
    "save_checkpoint": "letac.learning.checkpoint",
    "evaluate_checkpoint": "letac.learning.offline",
    "RuntimeModel": "letac.learning.runtime",
    "load_runtime_model": "letac.learning.runtime",
    "shipped_checkpoint": "letac.learning.runtime",
    "export_runtime": "letac.learning.export",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'letac.learning' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
