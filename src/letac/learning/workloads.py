"""The torch side of the learned model's benchmarks: units of work built from seeded inputs.

:mod:`letac.bench` times and reports them (``letac bench mpc-layer``, ``letac bench encoder``);
the tensors, modules and torch's thread setting stay here, since torch is imported only inside
``letac.learning``. Each workload does one unit of work per call and nothing else, so the timer
around the call measures what the benchmark says:

* :class:`LayerBatch`: forward + the paper's loss + backward of our MPC layer or of its qpth
  formulation (:class:`~letac.learning.qpth_layer.QpthMPCLayer`) on one seeded batch
  (M = 20, N = 15, float32, CPU), both on the same parameters (:func:`seeded_layer_batches`);
* :class:`EncoderWorkload`: one ``encode`` of the runtime encoder of a model file, the resize
  alone, and the eager twin rebuilt from the checkpoint, on one seeded random frame;
* :class:`TrainingStep`: one training step (augmentation + forward + backward + AdamW +
  projection) of a model config on random frames.

Units: mm for widths and targets, px for frames.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, Literal

import numpy as np
import torch
from numpy.typing import NDArray

from letac.control.mpc_problem import LayerMPCConfig
from letac.learning.checkpoint import load_checkpoint
from letac.learning.model import LeTacModel, ModelConfig
from letac.learning.mpc_layer import MPCLayer
from letac.learning.preprocessing import model_input
from letac.learning.qpth_layer import QpthMPCLayer
from letac.learning.runtime import load_runtime_model

__all__ = [
    "EncoderWorkload",
    "LayerBatch",
    "TrainingStep",
    "seeded_layer_batches",
    "torch_threads",
    "torch_version",
]


@contextmanager
def torch_threads(threads: int) -> Iterator[int]:
    """Run the block with ``torch.set_num_threads(threads)``; yields the count torch reports, and
    restores the previous setting after."""
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield torch.get_num_threads()
    finally:
        torch.set_num_threads(previous)


def torch_version() -> str:
    """The torch version the workloads run on."""
    return str(torch.__version__)


def _loss(widths: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The paper's loss shape: L2 over the horizon plus 3 x L2 of the terminal width."""
    return ((widths - target[:, None]) ** 2).mean() + 3.0 * ((widths[:, -1] - target) ** 2).mean()


class LayerBatch:
    """One batch (f, p, v, target) through our layer and its qpth formulation, same parameters."""

    def __init__(
        self,
        layer: MPCLayer,
        qpth_layer: QpthMPCLayer,
        f: torch.Tensor,
        p: torch.Tensor,
        v: torch.Tensor,
        target: torch.Tensor,
    ) -> None:
        self.layer = layer
        self.qpth_layer = qpth_layer
        self._params: list[torch.Tensor] = [layer.a_f, layer.l_f]
        self.f, self.p, self.v, self.target = f, p, v, target

    @property
    def size(self) -> int:
        """B, the batch size."""
        return int(self.f.shape[0])

    def clear_grads(self) -> None:
        """Drop the gradients of the parameters and of f (before each timed pass)."""
        for t in [*self._params, self.f]:
            t.grad = None

    def forward_backward(self, which: Literal["ours", "qpth"]) -> None:
        """One forward, loss and backward of ``which`` layer."""
        module: torch.nn.Module = self.layer if which == "ours" else self.qpth_layer
        _loss(module(self.f, self.p, self.v), self.target).backward()

    def parity_max_abs_mm(self) -> float:
        """max |ours - qpth| of the predicted widths (mm, float32)."""
        with torch.no_grad():
            return float(
                (self.layer(self.f, self.p, self.v) - self.qpth_layer(self.f, self.p, self.v)).abs().max()
            )


def seeded_layer_batches(
    batch_sizes: tuple[int, ...], seed: int = 0
) -> tuple[LayerMPCConfig, Iterator[LayerBatch]]:
    """(layer config, batches): our layer (float32) with seeded A_f ~ N(0, 0.3) and L_f
    lower-triangular N(0, 0.3), its qpth formulation on the same parameters, and one seeded batch
    per size (f ~ N(0, 1), p ~ U(10, 60) mm, v ~ U(-5, 5) mm/s, target ~ U(15, 40) mm), drawn
    lazily in order (each batch as it is asked for)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    config = LayerMPCConfig()
    m = config.embedding_dim
    layer = MPCLayer(config).float()
    with torch.no_grad():
        layer.a_f.copy_(torch.from_numpy(rng.normal(0.0, 0.3, m)))
        layer.l_f.copy_(torch.from_numpy(np.tril(rng.normal(0.0, 0.3, (m, m)))))
    qpth_layer = QpthMPCLayer(layer)

    def batches() -> Iterator[LayerBatch]:
        for batch in batch_sizes:
            f = torch.from_numpy(rng.normal(0.0, 1.0, (batch, m)).astype(np.float32)).requires_grad_(True)
            p = torch.from_numpy(rng.uniform(10.0, 60.0, batch).astype(np.float32))
            v = torch.from_numpy(rng.uniform(-5.0, 5.0, batch).astype(np.float32))
            target = torch.from_numpy(rng.uniform(15.0, 40.0, batch).astype(np.float32))
            yield LayerBatch(layer, qpth_layer, f, p, v, target)

    return config, batches()


class EncoderWorkload:
    """The runtime encoder of ``path`` (checkpoint or runtime file) and its eager twin on one
    seeded random uint8 frame of ``frame_shape`` (H, W) px.

    The eager twin is rebuilt from the checkpoint's state dict; a runtime file carries none, so
    then ``eager_available`` is False and :meth:`eager_encode` must not be called.
    """

    def __init__(self, path: str | os.PathLike[str], frame_shape: tuple[int, int], seed: int = 0) -> None:
        self.runtime = load_runtime_model(path)
        self.model_config: ModelConfig = self.runtime.model_config
        self.frame = np.random.default_rng(seed).integers(0, 256, (*frame_shape, 3), dtype=np.uint8)
        self.runtime.encoder.set_reference(self.frame)  # a difference-input model needs one
        self._pre = self.model_config.preprocess
        model = LeTacModel(self.model_config)
        self.eager_available = True
        try:
            model.load_state_dict(load_checkpoint(path).state_dict)
        except Exception:
            self.eager_available = False
        model.eval()
        self._net = model.embedding_net().eval()
        self.n_parameters = int(sum(p.numel() for p in model.encoder.parameters()))

    @property
    def input_px(self) -> tuple[int, int]:
        """(height, width) the encoder resizes frames to, px."""
        return self._pre.height_px, self._pre.width_px

    def runtime_encode(self) -> NDArray[np.float64]:
        """f of the frame by the runtime encoder (resize + TorchScript net)."""
        return self.runtime.encoder.encode(self.frame)

    def resize(self) -> None:
        """The resize of the frame alone (part of every encode; and the difference from the
        reference, here the frame itself, for a difference-input model)."""
        model_input(self.frame, self._pre, self.frame)

    def eager_encode(self) -> NDArray[np.float64]:
        """f of the frame by the eager model (resize + net, inference mode)."""
        resized = model_input(self.frame, self._pre, self.frame)
        with torch.inference_mode():
            out: NDArray[np.float64] = (
                self._net(torch.from_numpy(resized).unsqueeze(0))[0].to(torch.float64).numpy()
            )
        return out


class TrainingStep:
    """One training step of ``model_config`` on ``batch_size`` random uint8 frames at the model
    resolution (p 20 mm, v 0, target 20.5 mm): augmentation + forward + backward + AdamW + the
    layer's parameter projection, as :mod:`letac.learning.training` does per batch."""

    def __init__(self, model_config: ModelConfig, *, batch_size: int = 64, seed: int = 0) -> None:
        from letac.learning.loss import LossConfig

        torch.manual_seed(seed)
        self._generator = torch.Generator().manual_seed(seed)
        self._model = LeTacModel(model_config).train()
        self._optimizer = torch.optim.AdamW(self._model.parameters(), lr=1e-3)
        self._pre = model_config.preprocess
        self.batch_size = batch_size
        self.augmentation = bool(self._pre.augment.enabled)
        self._images = torch.randint(
            0,
            256,
            (batch_size, self._pre.height_px, self._pre.width_px, 3),
            dtype=torch.uint8,
            generator=self._generator,
        )
        self._p_mm = torch.full((batch_size,), 20.0)
        self._v_mm_s = torch.zeros(batch_size)
        self._target = torch.full((batch_size,), 20.5)
        self._loss_config = LossConfig()

    def __call__(self) -> Any:
        """Run one step; returns the loss tensor."""
        from letac.learning.loss import letac_loss
        from letac.learning.preprocessing import augment_batch, uint8_batch_to_float

        x = augment_batch(
            uint8_batch_to_float(self._images),
            self._pre.augment,
            self._generator,
            offset_dn=self._pre.pixel_offset_dn,
        )
        loss = letac_loss(self._model(x, self._p_mm, self._v_mm_s), self._target, self._loss_config)
        self._optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self._optimizer.step()
        self._model.layer.project_parameters()
        return loss
