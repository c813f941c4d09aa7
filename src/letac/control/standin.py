"""A stand-in LeTac-MPC model (encoder + A_f + L_f) for tests and benchmarks without a checkpoint.

Not learned: it gives the deployed controller something with the right shape and a sensible
closed-loop behaviour, so the controller, the loop and the QP can be exercised before (or
without) a trained model. The real model comes from ``letac.learning.runtime.load_runtime_model``.

Symbols (paper -> code -> unit):
    f        embedding (M,)         1     f = u (kappa / tau) (x - tau) + W (z - z_ref)
    x        contrast               1     mean |image - reference| / 255 on a downsampled image
    tau      target_contrast        1     contrast at which the stand-in "wants" to hold
    kappa    contrast_per_mm        1/mm  assumed growth of x per mm of squeeze (sets A_f)
    A_f      a_f (M,)               1/(mm/s)  f_{n+1} = f_n + A_f v_n, so A_f = -u kappa/tau dt
    L_f      l_f (M, M)             1     Q_f = L_f L_f^T + eps I, here l_f = lambda I
    lambda   embedding_gain         1     weight of f against the deployed K_v Q_v = 2e4 on v^2;
                                          300 gives ~1.7 mm/s closing on a no-contact frame
    W        projection (M, D)      1     fixed random projection (seeded), scaled by
                                          ``projection_weight``, of the downsampled image z

The first term makes the controller close while the frame looks like the reference (f = -u k) and
stop where the contrast reaches tau; the random projection adds the cost of a real encoder's
input (a dense matrix-vector product) and some unmodelled embedding motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.control.mpc_problem import LayerMPCConfig
from letac.errors import InputError

__all__ = ["StandInConfig", "StandInEncoder", "StandInModel", "standin_model"]


@dataclass(frozen=True)
class StandInConfig:
    """Parameters of the stand-in model (see the module's symbol table)."""

    embedding_dim: int = 20
    downsample_hw: tuple[int, int] = (30, 40)
    target_contrast: float = 0.006
    contrast_per_mm: float = 0.02
    projection_weight: float = 0.05
    embedding_gain: float = 300.0
    seed: int = 0

    def __post_init__(self) -> None:
        require(self.embedding_dim >= 1, "standin.embedding_dim must be >= 1")
        require(min(self.downsample_hw) >= 2, "standin.downsample_hw must be at least 2 x 2")
        require(self.target_contrast > 0.0, "standin.target_contrast must be > 0")
        require(self.contrast_per_mm > 0.0, "standin.contrast_per_mm must be > 0")
        require(self.projection_weight >= 0.0, "standin.projection_weight must be >= 0")
        require(self.embedding_gain > 0.0, "standin.embedding_gain must be > 0")


class StandInEncoder:
    """Satisfies :class:`letac.interfaces.Encoder`: uint8 RGB image -> f (M,) float64."""

    def __init__(self, reference_image: NDArray[np.uint8], config: StandInConfig | None = None) -> None:
        self.config = config or StandInConfig()
        cfg = self.config
        self._ref = self._downsample(reference_image)
        rng = np.random.default_rng(cfg.seed)
        d = self._ref.size
        self._projection = rng.standard_normal((cfg.embedding_dim, d)) * (cfg.projection_weight / np.sqrt(d))
        direction = np.zeros(cfg.embedding_dim)
        direction[0] = 1.0
        self.direction = direction

    @property
    def embedding_dim(self) -> int:
        """M."""
        return self.config.embedding_dim

    def _downsample(self, image: NDArray[np.uint8]) -> NDArray[np.float64]:
        if not (isinstance(image, np.ndarray) and image.ndim == 3 and image.shape[2] == 3):
            raise InputError(f"expected an (H, W, 3) image, got shape {getattr(image, 'shape', None)}")
        h, w = self.config.downsample_hw
        small = cv2.resize(np.ascontiguousarray(image), (w, h), interpolation=cv2.INTER_AREA)
        return small.astype(np.float64).ravel() / 255.0

    def encode(self, image: NDArray[np.uint8]) -> NDArray[np.float64]:
        """Embedding of one image (see the module docstring)."""
        cfg = self.config
        z = self._downsample(image) - self._ref
        contrast = float(np.mean(np.abs(z)))
        gain = 1.0 / cfg.target_contrast
        return self.direction * (gain * (contrast - cfg.target_contrast)) + self._projection @ z


@dataclass(frozen=True, eq=False)
class StandInModel:
    """Same attributes as ``letac.learning.runtime.RuntimeModel``: encoder, a_f, l_f, layer_config."""

    encoder: StandInEncoder
    a_f: NDArray[np.float64]
    l_f: NDArray[np.float64]
    layer_config: LayerMPCConfig


def standin_model(
    reference_image: NDArray[np.uint8],
    config: StandInConfig | None = None,
    layer_config: LayerMPCConfig | None = None,
) -> StandInModel:
    """Build the stand-in from a no-contact reference frame of the sensor."""
    cfg = config or StandInConfig()
    layer = layer_config or LayerMPCConfig(embedding_dim=cfg.embedding_dim)
    if layer.embedding_dim != cfg.embedding_dim:
        raise InputError("standin: layer_config.embedding_dim must equal the stand-in's embedding_dim")
    encoder = StandInEncoder(reference_image, cfg)
    # Closing (v < 0) raises the contrast by kappa per mm, i.e. f[0] by kappa/tau per mm; one step
    # at speed v travels v dt mm, so f_{n+1} - f_n = -(kappa/tau) dt (-v) ... = A_f v with:
    a_f = -encoder.direction * (cfg.contrast_per_mm / cfg.target_contrast) * layer.dt_s
    return StandInModel(
        encoder=encoder, a_f=a_f, l_f=cfg.embedding_gain * np.eye(cfg.embedding_dim), layer_config=layer
    )
