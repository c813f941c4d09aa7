"""The runtime model for the deployed controller: a TorchScript encoder plus the learned A_f, L_f.

``load_runtime_model(path)`` accepts a training checkpoint (``letac train``, verified by
:func:`~letac.learning.checkpoint.load_checkpoint`) or a runtime file (``letac export``); either
way the encoder is a frozen TorchScript module in eval mode, run without autograd, numpy in and
out, and the MPC itself stays in numpy (:mod:`letac.control`).

Symbols: f -> ``encode(image)`` (M,) float64; A_f -> ``a_f`` (M,); L_f -> ``l_f`` (M, M),
lower-triangular; layer settings (N, dt, Q_v, Q_a, P, eps) -> ``layer_config``.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from letac.control.mpc_problem import LayerMPCConfig
from letac.errors import CheckpointError, InputError
from letac.learning.checkpoint import load_checkpoint, not_a_checkpoint
from letac.learning.file_kind import unreadable_reason
from letac.learning.model import LeTacModel, ModelConfig
from letac.learning.preprocessing import PreprocessConfig, model_input, resize_image

__all__ = [
    "RUNTIME_FORMAT",
    "RuntimeModel",
    "TorchScriptEncoder",
    "load_runtime_model",
    "quiet_torchscript",
    "runtime_metadata_sha256",
    "script_embedding_net",
    "shipped_checkpoint",
]

RUNTIME_FORMAT = "letac-runtime"
RUNTIME_META_FILE = "letac_runtime.json"


@contextmanager
def quiet_torchscript() -> Iterator[None]:
    """Silence torch's DeprecationWarnings about TorchScript (we use it on purpose, see docs/training.md)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"torch\.jit.*")
        warnings.filterwarnings("ignore", message=r".*torch\.jit.*deprecated.*")
        yield


def shipped_checkpoint(name: str) -> Path:
    """Path of a checkpoint shipped in the package (``"letac-real-dev"``, ``"letac-sim-blocks"``)."""
    path = Path(__file__).resolve().parents[1] / "checkpoints" / f"{name}.pt"
    if not path.is_file():
        raise CheckpointError(
            f"shipped checkpoint {path.name} is missing from {path.parent}; reinstall letac or train it "
            "with the command in docs/training.md"
        )
    return path


class TorchScriptEncoder:
    """letac.interfaces.Encoder over a frozen TorchScript embedding net.

    ``encode`` turns the raw frame into the network input exactly as in training
    (:func:`~letac.learning.preprocessing.model_input`: resize, and for a difference-input model
    the difference from the reference given to :meth:`set_reference`, the sensor's no-contact
    frame), runs the network in inference mode and returns f as float64 (M,).
    """

    def __init__(
        self, module: torch.jit.ScriptModule, preprocess: PreprocessConfig, embedding_dim: int
    ) -> None:
        self._module = module
        self.preprocess = preprocess
        self._embedding_dim = embedding_dim
        self._reference: NDArray[np.uint8] | None = None  # resized

    @property
    def needs_reference(self) -> bool:
        """Whether :meth:`encode` needs the sensor's no-contact frame (a difference input)."""
        return self.preprocess.needs_reference

    def set_reference(self, image: NDArray[np.uint8]) -> None:
        """Take the sensor's no-contact frame (uint8 RGB, H x W x 3, the frames' size); a
        difference-input model subtracts it from every frame, the others ignore it."""
        self._reference = resize_image(image, self.preprocess)

    def network_input(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """The uint8 network input (height_px, width_px, 3) of one raw frame, as in training."""
        if self.preprocess.needs_reference and self._reference is None:
            raise InputError(
                "this model's input is the difference from the sensor's no-contact frame; give the "
                "encoder that frame first (encoder.set_reference(frame))"
            )
        return model_input(image, self.preprocess, resized_reference=self._reference)

    @property
    def embedding_dim(self) -> int:
        """M, the length of the embedding."""
        return self._embedding_dim

    def encode(self, image: NDArray[np.uint8]) -> NDArray[np.float64]:
        """Embedding f (M,) float64 of one uint8 RGB frame (H, W, 3) of any size."""
        resized = self.network_input(image)
        with torch.inference_mode():
            out = self._module(torch.from_numpy(resized).unsqueeze(0))
        return out[0].to(torch.float64).numpy().copy()

    def encode_batch(self, images: NDArray[np.uint8]) -> NDArray[np.float64]:
        """Embeddings (B, M) of uint8 frames (B, H, W, 3)."""
        if images.ndim != 4:
            raise InputError(f"encode_batch expects (B, H, W, 3) uint8 frames, got shape {images.shape}")
        resized = np.stack([self.network_input(im) for im in images])
        with torch.inference_mode():
            out = self._module(torch.from_numpy(resized))
        return out.to(torch.float64).numpy().copy()


@dataclass(frozen=True, eq=False)
class RuntimeModel:
    """What the deployed LeTac-MPC controller needs: the encoder and the learned embedding dynamics."""

    encoder: TorchScriptEncoder
    a_f: NDArray[np.float64]
    l_f: NDArray[np.float64]
    layer_config: LayerMPCConfig
    model_config: ModelConfig
    source: str
    info: dict[str, Any]


def script_embedding_net(model: LeTacModel) -> torch.jit.ScriptModule:
    """Frozen TorchScript of the model's normalisation + encoder (eval mode, traced on one frame)."""
    model.eval()
    net = model.embedding_net().eval()
    pre = model.config.preprocess
    example = torch.zeros(1, pre.height_px, pre.width_px, 3, dtype=torch.uint8)
    with torch.no_grad(), quiet_torchscript():
        traced = torch.jit.trace(net, example, check_trace=False)
        return torch.jit.freeze(traced)


def runtime_metadata_sha256(meta: dict[str, Any]) -> str:
    """SHA-256 of the runtime metadata without its own ``sha256`` field."""
    body = {k: v for k, v in meta.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _layer_arrays(model: LeTacModel) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    a_f = model.layer.a_f.detach().to(torch.float64).numpy().copy()
    l_f = model.lower_triangular_l_f().to(torch.float64).numpy().copy()
    return a_f, l_f


def _is_runtime_file(path: Path) -> bool:
    if not zipfile.is_zipfile(path):
        return False
    with zipfile.ZipFile(path) as zf:
        return any(name.endswith(f"extra/{RUNTIME_META_FILE}") for name in zf.namelist())


def load_runtime_model(path: str | os.PathLike[str], *, num_threads: int | None = None) -> RuntimeModel:
    """Runtime model from a training checkpoint or a ``letac export`` runtime file.

    ``num_threads``: if given, sets torch's (process-wide) CPU thread count, e.g. 1 for the lowest
    single-image latency beside a control loop.
    """
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"model file {p} not found; check the path")
    if num_threads is not None:
        torch.set_num_threads(num_threads)
    why = unreadable_reason(p)
    if why is not None:
        raise not_a_checkpoint(p, why)
    if _is_runtime_file(p):
        extra = {RUNTIME_META_FILE: ""}
        try:
            with quiet_torchscript():
                module = torch.jit.load(str(p), map_location="cpu", _extra_files=extra)
            meta = json.loads(extra[RUNTIME_META_FILE])
        except Exception:
            raise not_a_checkpoint(p, "a TorchScript file this torch cannot read; re-export it") from None
        if not isinstance(meta, dict) or meta.get("format") != RUNTIME_FORMAT:
            raise not_a_checkpoint(p, f"no '{RUNTIME_FORMAT}' tag in its metadata")
        if meta.get("sha256") != runtime_metadata_sha256(meta):
            raise CheckpointError(f"{p} fails its metadata SHA-256 check (edited after export); re-export it")
        model_config = ModelConfig.from_json(meta["model_config"])
        module.eval()
        encoder = TorchScriptEncoder(module, model_config.preprocess, model_config.encoder.embedding_dim)
        return RuntimeModel(
            encoder=encoder,
            a_f=np.asarray(meta["a_f"], dtype=np.float64),
            l_f=np.asarray(meta["l_f"], dtype=np.float64),
            layer_config=model_config.layer,
            model_config=model_config,
            source=str(p),
            info=dict(meta.get("info", {})),
        )
    ckpt = load_checkpoint(p)
    model = ckpt.eval_model()
    a_f, l_f = _layer_arrays(model)
    encoder = TorchScriptEncoder(
        script_embedding_net(model), ckpt.model_config.preprocess, ckpt.model_config.encoder.embedding_dim
    )
    return RuntimeModel(
        encoder=encoder,
        a_f=a_f,
        l_f=l_f,
        layer_config=ckpt.model_config.layer,
        model_config=ckpt.model_config,
        source=str(p),
        info=ckpt.info,
    )
