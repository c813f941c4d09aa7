"""Encoders: output shapes, the paper's head, ResNets behind the optional torchvision extra."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import torch

from letac.errors import CheckpointError, ConfigError
from letac.learning.encoders import (
    CompactCNN,
    EncoderConfig,
    MLPHead,
    build_encoder,
    find_pretrained_weights,
    paper_resnet152_config,
)
from letac.learning.model import LeTacModel, ModelConfig

HAS_TORCHVISION = importlib.util.find_spec("torchvision") is not None


def test_compact_cnn_shapes_and_size() -> None:
    enc = build_encoder(EncoderConfig())
    assert isinstance(enc, CompactCNN)
    out = enc(torch.zeros(3, 3, 112, 112))
    assert out.shape == (3, 20)
    n_params = sum(p.numel() for p in enc.parameters())
    assert n_params < 400_000  # compact: a few hundred thousand parameters, ~1 MB


def test_paper_head_is_2048_128_128_m_with_batchnorm_and_dropout() -> None:
    head = MLPHead(2048, (128, 128), 20, batchnorm=True, dropout=0.15)
    kinds = [type(m).__name__ for m in head.net]
    assert kinds == [
        "Linear",
        "BatchNorm1d",
        "ReLU",
        "Dropout",
        "Linear",
        "BatchNorm1d",
        "ReLU",
        "Dropout",
        "Linear",
    ]
    linears = [m for m in head.net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(2048, 128), (128, 128), (128, 20)]
    assert all(m.p == 0.15 for m in head.net if isinstance(m, torch.nn.Dropout))


def test_embedding_dims_must_agree() -> None:
    from letac.control.mpc_problem import LayerMPCConfig

    with pytest.raises(ConfigError, match="embedding_dim"):
        ModelConfig(encoder=EncoderConfig(embedding_dim=8), layer=LayerMPCConfig(embedding_dim=20))


def test_model_runs_in_float32_and_predicts_n_widths() -> None:
    model = LeTacModel(ModelConfig())
    out = model(torch.zeros(2, 3, 112, 112), torch.tensor([20.0, 10.0]), torch.tensor([0.0, -1.0]))
    assert out.shape == (2, 15) and out.dtype == torch.float32


def test_missing_pretrained_weights_say_how_to_fetch(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    with pytest.raises(CheckpointError, match="weights='DEFAULT'"):
        find_pretrained_weights("resnet152")
    with pytest.raises(CheckpointError, match="not found"):
        find_pretrained_weights("resnet152", str(tmp_path / "nope.pth"))
    cached = tmp_path / "hub" / "checkpoints" / "resnet152-f82ba261.pth"
    cached.parent.mkdir(parents=True)
    cached.write_bytes(b"x")
    assert find_pretrained_weights("resnet152") == cached


@pytest.mark.skipif(HAS_TORCHVISION, reason="checks the message shown when torchvision is absent")
def test_resnet_without_torchvision_names_the_extra() -> None:
    with pytest.raises(ConfigError, match=r"letac\[vision\]"):
        build_encoder(paper_resnet152_config(pretrained=False))


@pytest.mark.skipif(not HAS_TORCHVISION, reason="torchvision (the 'vision' extra) is not installed")
def test_resnet18_from_scratch_has_a_frozen_backbone() -> None:
    enc = build_encoder(
        EncoderConfig(kind="resnet18", pretrained=False, hidden=(128, 128), head_batchnorm=True)
    )
    enc.train()
    assert enc(torch.zeros(2, 3, 64, 64)).shape == (2, 20)
    trainable = {n.split(".")[0] for n, p in enc.named_parameters() if p.requires_grad}
    assert trainable == {"head"}
