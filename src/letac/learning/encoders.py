"""Image encoders: tactile image -> embedding f (paper Sec. III-A).

Symbols: f -> embedding, shape (B, M), unitless; M -> ``embedding_dim``.

- ``compact`` (default, what we ship and deploy): a small CNN trained from scratch, four
  stride-2 conv-BN-ReLU stages then a 3x3 average pool and a two-layer MLP. About 0.25 M
  parameters, ~0.9 ms per 96x96 image on one CPU core (resize included).
- ``resnet18 .. resnet152`` (the paper uses ResNet-152): torchvision backbones with the classifier
  replaced by the paper's MLP head (authors' code: 2048-128-128-M with BatchNorm, dropout 0.15).
  torchvision is an optional extra (``pip install 'letac[vision]'``), imported only when such an
  encoder is built. Pretrained ImageNet weights are read from a local file or the torch hub cache,
  never downloaded at run time.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import torch
from torch import nn

from letac.config import require
from letac.errors import CheckpointError, ConfigError

__all__ = [
    "RESNET_WEIGHT_FILES",
    "CompactCNN",
    "EncoderConfig",
    "MLPHead",
    "ResNetEncoder",
    "build_encoder",
    "find_pretrained_weights",
    "paper_resnet152_config",
]

EncoderKind = Literal["compact", "resnet18", "resnet34", "resnet50", "resnet101", "resnet152"]

# torchvision's file names of the ImageNet weights (as the torch hub cache stores them).
RESNET_WEIGHT_FILES: dict[str, str] = {
    "resnet18": "resnet18-f37072fd.pth",
    "resnet34": "resnet34-b627a593.pth",
    "resnet50": "resnet50-11ad3fa6.pth",
    "resnet101": "resnet101-cd907fc2.pth",
    "resnet152": "resnet152-f82ba261.pth",
}
_RESNET_FEATURES: dict[str, int] = {
    "resnet18": 512,
    "resnet34": 512,
    "resnet50": 2048,
    "resnet101": 2048,
    "resnet152": 2048,
}


@dataclass(frozen=True)
class EncoderConfig:
    """Which encoder and its sizes.

    ``channels``: output channels of the compact CNN's stride-2 stages; ``pool_px``: side of the
    adaptive average pool before the MLP; ``hidden``: MLP hidden widths (the paper's head uses two
    of 128); ``dropout``: before each hidden layer of the head (0.15 in the authors' code);
    ``pretrained``: load ImageNet weights for ResNets (from ``weights_path`` or the torch hub
    cache); ``freeze_backbone``: train only the head (the authors' setting for ResNets).
    """

    kind: EncoderKind = "compact"
    embedding_dim: int = 20
    channels: tuple[int, ...] = (16, 32, 64, 128)
    pool_px: int = 3
    hidden: tuple[int, ...] = (128,)
    dropout: float = 0.0
    head_batchnorm: bool = False
    pretrained: bool = True
    weights_path: str = ""
    freeze_backbone: bool = True

    def __post_init__(self) -> None:
        require(self.embedding_dim >= 1, f"encoder.embedding_dim must be >= 1, got {self.embedding_dim}")
        require(
            len(self.channels) >= 1 and all(c >= 1 for c in self.channels), "encoder.channels must be >= 1"
        )
        require(self.pool_px >= 1, "encoder.pool_px must be >= 1")
        require(all(h >= 1 for h in self.hidden), "encoder.hidden widths must be >= 1")
        require(0.0 <= self.dropout < 1.0, f"encoder.dropout must be in [0, 1), got {self.dropout}")


class MLPHead(nn.Module):
    """Linear -> [BatchNorm] -> ReLU -> Dropout per hidden layer, then Linear to M.

    With ``in_features=2048, hidden=(128, 128), batchnorm=True, dropout=0.15`` this is the head of
    the authors' code (2048-128-128-20).
    """

    def __init__(
        self, in_features: int, hidden: tuple[int, ...], out_features: int, *, batchnorm: bool, dropout: float
    ) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = in_features
        for h in hidden:
            layers.append(nn.Linear(width, h))
            if batchnorm:
                layers.append(nn.BatchNorm1d(h))
            layers.append(nn.ReLU(inplace=True))
            if dropout > 0.0:
                layers.append(nn.Dropout(dropout))
            width = h
        layers.append(nn.Linear(width, out_features))
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, in_features) -> (B, out_features)."""
        return self.net(x)


class CompactCNN(nn.Module):
    """The default encoder: stride-2 conv-BN-ReLU stages, average pool, MLP head -> (B, M)."""

    def __init__(self, config: EncoderConfig) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c_in = 3
        for c_out in config.channels:
            layers += [
                nn.Conv2d(c_in, c_out, kernel_size=3, stride=2, padding=1, bias=False),
                nn.BatchNorm2d(c_out),
                nn.ReLU(inplace=True),
            ]
            c_in = c_out
        layers.append(nn.AdaptiveAvgPool2d(config.pool_px))
        layers.append(nn.Flatten())
        self.features = nn.Sequential(*layers)
        self.head = MLPHead(
            c_in * config.pool_px**2,
            config.hidden,
            config.embedding_dim,
            batchnorm=config.head_batchnorm,
            dropout=config.dropout,
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised images (B, 3, H, W) -> embeddings (B, M)."""
        return self.head(self.features(x))


def find_pretrained_weights(kind: str, weights_path: str = "") -> Path:
    """Local file of the ImageNet weights of ``kind``: ``weights_path`` or the torch hub cache.

    Raises CheckpointError naming how to fetch the file when it is in neither place (letac never
    downloads at run time).
    """
    if weights_path:
        p = Path(weights_path).expanduser()
        if not p.is_file():
            raise CheckpointError(f"pretrained weights {p} not found; check encoder.weights_path")
        return p
    filename = RESNET_WEIGHT_FILES[kind]
    hub_dir = Path(os.environ.get("TORCH_HOME", Path.home() / ".cache" / "torch")) / "hub" / "checkpoints"
    candidate = hub_dir / filename
    if candidate.is_file():
        return candidate
    raise CheckpointError(
        f"ImageNet weights for {kind} not found in {hub_dir}; fetch them once with "
        f"`python -c \"import torchvision; torchvision.models.{kind}(weights='DEFAULT')\"` on a machine "
        f"with network access (copy {filename} there), set encoder.weights_path, "
        "or set encoder.pretrained = false"
    )


class ResNetEncoder(nn.Module):
    """A torchvision ResNet backbone (classifier removed) and the paper's MLP head -> (B, M)."""

    def __init__(self, config: EncoderConfig) -> None:
        super().__init__()
        try:
            import torchvision  # the optional 'vision' extra
        except ImportError:
            raise ConfigError(
                f"encoder.kind = {config.kind!r} needs torchvision; install it with "
                "`pip install 'letac[vision]'` or use encoder.kind = 'compact'"
            ) from None
        constructor: Any = getattr(torchvision.models, config.kind)
        backbone: nn.Module = constructor(weights=None)
        if config.pretrained:
            path = find_pretrained_weights(config.kind, config.weights_path)
            try:
                state = torch.load(path, map_location="cpu", weights_only=True)
                backbone.load_state_dict(state)
            except Exception:
                # Not torch's text: it would suggest weights_only=False (running the file's code).
                from letac.learning.file_kind import unreadable_reason

                reason = unreadable_reason(Path(path)) or f"not a plain state dict of {config.kind}"
                raise CheckpointError(
                    f"could not load ImageNet weights from {path} ({reason}); fetch a fresh copy"
                ) from None
        backbone.fc = nn.Identity()
        self.backbone = backbone
        self.freeze_backbone = config.freeze_backbone
        if config.freeze_backbone:
            for param in self.backbone.parameters():
                param.requires_grad_(False)
        self.head = MLPHead(
            _RESNET_FEATURES[config.kind],
            config.hidden,
            config.embedding_dim,
            batchnorm=config.head_batchnorm,
            dropout=config.dropout,
        )

    def train(self, mode: bool = True) -> ResNetEncoder:
        """Train mode for the head; a frozen backbone stays in eval mode (fixed BN statistics)."""
        super().train(mode)
        if self.freeze_backbone:
            self.backbone.eval()
        return self

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised images (B, 3, H, W) -> embeddings (B, M)."""
        return self.head(self.backbone(x))


def paper_resnet152_config(**overrides: Any) -> EncoderConfig:
    """The paper's encoder: pretrained, frozen ResNet-152 with the 2048-128-128-M BN/dropout head."""
    base: dict[str, Any] = {
        "kind": "resnet152",
        "hidden": (128, 128),
        "head_batchnorm": True,
        "dropout": 0.15,
        "pretrained": True,
        "freeze_backbone": True,
    }
    base.update(overrides)
    return EncoderConfig(**base)


def build_encoder(config: EncoderConfig) -> nn.Module:
    """The encoder module described by ``config``."""
    if config.kind == "compact":
        return CompactCNN(config)
    return ResNetEncoder(config)
