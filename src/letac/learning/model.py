"""The end-to-end LeTac-MPC model: preprocessing + encoder + differentiable MPC layer.

Symbols (paper -> code -> unit): I -> ``images`` (B, 3, H, W) float pixel values 0..255 after
resize; f -> ``embed(images)`` (B, M); p_n -> ``p_mm`` (B,); v_n -> ``v_mm_s`` (B,);
p*_{n+1..n+N} -> ``forward(...)`` (B, N) mm.

:class:`ModelConfig` is everything needed to rebuild the network from a checkpoint (encoder,
preprocessing, layer); it is stored in every checkpoint as JSON.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import nn

from letac.config import from_mapping, to_mapping
from letac.control.mpc_problem import LayerMPCConfig
from letac.errors import ConfigError
from letac.learning.encoders import EncoderConfig, build_encoder
from letac.learning.mpc_layer import MPCLayer
from letac.learning.preprocessing import Normalise, PreprocessConfig, uint8_batch_to_float

__all__ = ["EmbeddingNet", "LeTacModel", "ModelConfig"]


@dataclass(frozen=True)
class ModelConfig:
    """Encoder, preprocessing and MPC-layer settings (``encoder.embedding_dim == layer.embedding_dim``).

    ``l_f_init_scale``: L_f starts as ``l_f_init_scale * I``. With the layer's own L_f = I start
    and A_f ~ N(0, 0.1^2), alpha = A_f^T Q_f A_f is ~0.2, the velocity cost Q_v dominates and the
    predicted travel responds to f with a gain ~0.02 mm per unit of f, so the encoder would have
    to output values in the hundreds before the loss falls. From a scale of about 10 on, the
    embedding cost dominates and the gain saturates (about 0.17 mm of terminal travel per mm of
    -A_f^T Q_f f / alpha for the default N, dt, Q_v, Q_a, P), so f of order one suffices.
    """

    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    preprocess: PreprocessConfig = field(default_factory=PreprocessConfig)
    layer: LayerMPCConfig = field(default_factory=LayerMPCConfig)
    l_f_init_scale: float = 10.0

    def __post_init__(self) -> None:
        if not self.l_f_init_scale > 0.0:
            raise ConfigError(f"model.l_f_init_scale must be > 0, got {self.l_f_init_scale}")
        if self.encoder.embedding_dim != self.layer.embedding_dim:
            raise ConfigError(
                f"encoder.embedding_dim ({self.encoder.embedding_dim}) must equal layer.embedding_dim "
                f"({self.layer.embedding_dim}); set both to the same M"
            )

    def to_json(self) -> str:
        """Canonical JSON text (sorted keys) of this config."""
        return json.dumps(to_mapping(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> ModelConfig:
        """Inverse of :meth:`to_json` (ConfigError on unknown keys or bad values)."""
        data: Any = json.loads(text)
        return from_mapping(cls, data, "model")


class EmbeddingNet(nn.Module):
    """Normalisation + encoder: uint8 images (B, H, W, 3) at the model resolution -> f (B, M) float32.

    This is the part exported for the deployed controller (the MPC itself runs in numpy there).
    """

    def __init__(self, normalise: Normalise, encoder: nn.Module) -> None:
        super().__init__()
        self.normalise = normalise
        self.encoder = encoder

    def forward(self, images_uint8: torch.Tensor) -> torch.Tensor:
        """Embeddings of resized uint8 RGB images (B, H, W, 3)."""
        return self.encoder(self.normalise(uint8_batch_to_float(images_uint8)))


class LeTacModel(nn.Module):
    """Encoder and MPC layer trained end to end (paper Fig. 2)."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.normalise = Normalise(config.preprocess)
        self.encoder = build_encoder(config.encoder)
        self.layer = MPCLayer(config.layer)
        with torch.no_grad():
            self.layer.l_f.copy_(config.l_f_init_scale * torch.eye(config.layer.embedding_dim))

    def embed(self, images: torch.Tensor) -> torch.Tensor:
        """f (B, M) from float images (B, 3, H, W) with pixel values 0..255."""
        return self.encoder(self.normalise(images))

    def forward(self, images: torch.Tensor, p_mm: torch.Tensor, v_mm_s: torch.Tensor) -> torch.Tensor:
        """Predicted widths p*_{n+1..n+N} (B, N) in mm."""
        return self.layer(self.embed(images), p_mm, v_mm_s)

    def embedding_net(self) -> EmbeddingNet:
        """The runtime part (normalisation + encoder), sharing this model's modules."""
        return EmbeddingNet(self.normalise, self.encoder)

    def lower_triangular_l_f(self) -> torch.Tensor:
        """L_f with its strict upper triangle zeroed (what the layer uses)."""
        return (self.layer.l_f * self.layer.lower_mask).detach()
