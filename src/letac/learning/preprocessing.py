"""Image preprocessing for the learned model: resize, normalisation, sim-to-real augmentation.

The preprocessing is part of the model configuration (:class:`PreprocessConfig`), so every
checkpoint carries the exact resize and normalisation it was trained with and the runtime encoder
repeats them bit for bit.

Pipeline (the same at training, evaluation and run time):

1. ``model_input`` (numpy + OpenCV, done once per image into the uint8 training cache, and by the
   runtime encoder on every frame): ``resize_image`` (optional centre crop to a square, then
   area-interpolated resize to ``height_px x width_px``); with ``input = "difference"`` the
   resized frame minus the resized no-contact reference frame of its sensor, per channel, signed,
   stored offset by ``DIFFERENCE_OFFSET_DN`` (128) and clipped to 0..255 (a difference of
   -128..+127 DN), so the sensor's own background, vignetting and tint cancel and the network sees
   only what the contact changed. Whose reference that is belongs to the data set
   (``letac.datasets.reference_image``) or, in a closed loop, to the episode (the sensor's
   no-contact frame, see ``letac.runtime.loop.run_episode``).
2. ``Normalise`` (torch, inside the exported encoder): ``x / 255``, then ``(x - mean) / std`` per
   channel. The authors' code uses mean 0 and std 0.2 (``x / 255 / 0.2``); that is our default.
   A difference input first has its offset taken off (``x - 128``), so mean 0 means "no change".
3. ``augment_batch`` (torch, training only): colour jitter (brightness, contrast, saturation,
   per-channel gain), a low-frequency swap (part of each image's smooth component replaced by
   another image's of the batch, so the model cannot lean on the sensor's shading and tint
   alone and has to read the markers' motion, which is what transfers between sensors and from
   simulation), Gaussian blur, additive pixel noise, small integer shifts. Drawn from a
   ``torch.Generator`` so a seeded run is reproducible. On a difference input the perturbations
   act on the signed difference (about 0, not about the offset): a brighter sensor shows a
   stronger change, not a brighter background.

Units: pixel values are 0..255 before normalisation; ``noise_std`` is in those units;
``shift_max_px`` and ``blur_sigma_max_px`` are pixels of the resized image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, get_args

import cv2
import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from letac.config import require
from letac.errors import InputError

__all__ = [
    "DIFFERENCE_OFFSET_DN",
    "AugmentConfig",
    "ModelInput",
    "Normalise",
    "PreprocessConfig",
    "ReferenceSource",
    "augment_batch",
    "difference_image",
    "model_input",
    "resize_image",
    "uint8_batch_to_float",
]

#: The grey level (DN) a zero difference is stored at in a difference input (uint8, 0..255).
DIFFERENCE_OFFSET_DN = 128

ModelInput = Literal["frame", "difference"]
ReferenceSource = Literal["no_contact", "first_frame"]


@dataclass(frozen=True)
class AugmentConfig:
    """Random image perturbations applied to training batches (sim-to-real robustness).

    ``brightness``, ``contrast``, ``saturation`` and ``channel_gain`` are half-widths of uniform
    factors around 1; ``blur_prob`` is the chance a sample is blurred with a Gaussian of sigma
    drawn in (0, ``blur_sigma_max_px``]; ``noise_std`` is the std of additive Gaussian pixel noise
    (0..255 units); ``shift_max_px`` the largest integer translation in each axis (edges
    replicated). ``lowpass_swap`` (0: off) is the largest share beta, drawn uniformly per sample,
    of the image's low-pass component (Gaussian of ``lowpass_sigma_px``) replaced by that of
    another sample of the batch: x <- x - beta (G * x - G * x_other). ``hue_rotation_deg`` (0: off)
    turns each sample's colours about the grey axis by an angle drawn uniformly within +- that
    many degrees (a sensor whose LEDs sit elsewhere round the pad, or have other colours, shows
    the same slopes in other hues).
    """

    enabled: bool = False
    brightness: float = 0.1
    contrast: float = 0.1
    saturation: float = 0.1
    channel_gain: float = 0.05
    blur_prob: float = 0.2
    blur_sigma_max_px: float = 1.0
    noise_std: float = 2.0
    shift_max_px: int = 2
    lowpass_swap: float = 0.0
    lowpass_sigma_px: float = 3.0
    hue_rotation_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in ("brightness", "contrast", "saturation", "channel_gain"):
            value = getattr(self, name)
            require(0.0 <= value < 1.0, f"augment.{name} must be in [0, 1), got {value}")
        require(0.0 <= self.blur_prob <= 1.0, f"augment.blur_prob must be in [0, 1], got {self.blur_prob}")
        require(self.blur_sigma_max_px >= 0.0, "augment.blur_sigma_max_px must be >= 0")
        require(self.noise_std >= 0.0, "augment.noise_std must be >= 0")
        require(self.shift_max_px >= 0, "augment.shift_max_px must be >= 0")
        require(
            0.0 <= self.lowpass_swap <= 1.0,
            f"augment.lowpass_swap must be in [0, 1], got {self.lowpass_swap}",
        )
        require(
            0.0 <= self.hue_rotation_deg <= 180.0,
            f"augment.hue_rotation_deg must be in [0, 180], got {self.hue_rotation_deg}",
        )
        require(
            0.5 <= self.lowpass_sigma_px <= 32.0,
            f"augment.lowpass_sigma_px must be in [0.5, 32] px, got {self.lowpass_sigma_px}",
        )


@dataclass(frozen=True)
class PreprocessConfig:
    """How a raw uint8 RGB tactile image becomes the network input.

    ``crop``: "none" resizes the whole frame; "center_square" first cuts the largest centred
    square (useful when sim frames are 240x320 and real ones 224x224). ``input``: "frame" feeds the
    network the resized frame; "difference" the resized frame minus the resized no-contact
    reference frame of its sensor (signed, per channel, stored offset by 128 DN; see the module
    docstring), which needs that reference wherever the model runs. ``reference``: which frame of a
    recorded trial is its reference in training and offline evaluation: "no_contact" the data
    set's no-contact frame of the trial's sensor, "first_frame" the trial's own first frame (in
    a closed loop both are the episode's first frame, taken with the gripper open).
    ``mean``/``std`` apply after
    scaling to [0, 1] (for a difference, to the signed difference / 255).
    """

    height_px: int = 96
    width_px: int = 96
    crop: Literal["none", "center_square"] = "none"
    input: ModelInput = "frame"
    reference: ReferenceSource = "no_contact"
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    std: tuple[float, float, float] = (0.2, 0.2, 0.2)
    augment: AugmentConfig = field(default_factory=AugmentConfig)

    def __post_init__(self) -> None:
        require(
            8 <= self.height_px <= 1024, f"preprocess.height_px must be in [8, 1024], got {self.height_px}"
        )
        require(8 <= self.width_px <= 1024, f"preprocess.width_px must be in [8, 1024], got {self.width_px}")
        require(all(s > 0 for s in self.std), f"preprocess.std must be > 0, got {self.std}")
        require(
            self.input in get_args(ModelInput),
            f"preprocess.input must be 'frame' or 'difference', got {self.input!r}",
        )
        require(
            self.reference in get_args(ReferenceSource),
            f"preprocess.reference must be 'no_contact' or 'first_frame', got {self.reference!r}",
        )

    @property
    def needs_reference(self) -> bool:
        """Whether the input needs the sensor's no-contact reference frame."""
        return self.input == "difference"

    @property
    def pixel_offset_dn(self) -> float:
        """The grey level of "no change" in the uint8 input: 128 for a difference, else 0."""
        return float(DIFFERENCE_OFFSET_DN) if self.input == "difference" else 0.0


def resize_image(image: NDArray[np.uint8], config: PreprocessConfig) -> NDArray[np.uint8]:
    """Crop (if configured) and resize one uint8 RGB image (H, W, 3) to the model's input size."""
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise InputError(
            f"expected a uint8 RGB image of shape (H, W, 3), got {image.dtype} {image.shape}; "
            "convert it first"
        )
    if config.crop == "center_square":
        h, w = image.shape[:2]
        side = min(h, w)
        top, left = (h - side) // 2, (w - side) // 2
        image = image[top : top + side, left : left + side]
    h, w = image.shape[:2]
    if (h, w) == (config.height_px, config.width_px):
        return np.ascontiguousarray(image)
    shrinking = config.height_px <= h and config.width_px <= w
    interpolation = cv2.INTER_AREA if shrinking else cv2.INTER_LINEAR
    out = cv2.resize(image, (config.width_px, config.height_px), interpolation=interpolation)
    return np.ascontiguousarray(out)


def difference_image(resized: NDArray[np.uint8], resized_reference: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """``clip(frame - reference + 128, 0, 255)`` per pixel and channel, as uint8 (same shapes)."""
    if resized.shape != resized_reference.shape or resized_reference.dtype != np.uint8:
        raise InputError(
            f"the reference frame ({resized_reference.dtype} {resized_reference.shape}) must be a uint8 "
            f"image of the frame's shape {resized.shape}; take it from the same sensor"
        )
    diff = resized.astype(np.int16) - resized_reference.astype(np.int16) + DIFFERENCE_OFFSET_DN
    return np.clip(diff, 0, 255).astype(np.uint8)


def model_input(
    image: NDArray[np.uint8],
    config: PreprocessConfig,
    reference: NDArray[np.uint8] | None = None,
    *,
    resized_reference: NDArray[np.uint8] | None = None,
) -> NDArray[np.uint8]:
    """The network's uint8 input (height_px, width_px, 3) of one raw frame (H, W, 3).

    ``reference`` is the sensor's raw no-contact frame (or ``resized_reference``, it already put
    through :func:`resize_image`, to resize it once for many frames); required when
    ``config.input`` is "difference", ignored otherwise.
    """
    resized = resize_image(image, config)
    if not config.needs_reference:
        return resized
    if resized_reference is None:
        if reference is None:
            raise InputError(
                "this model's input is the difference from the sensor's no-contact frame and no "
                "reference frame was given; pass the sensor's no-contact frame"
            )
        resized_reference = resize_image(reference, config)
    return difference_image(resized, resized_reference)


def uint8_batch_to_float(images: torch.Tensor) -> torch.Tensor:
    """(B, H, W, 3) uint8 -> (B, 3, H, W) float32 in 0..255."""
    return images.permute(0, 3, 1, 2).to(torch.float32)


class Normalise(nn.Module):
    """``((x - o) / 255 - mean) / std`` per channel on a (B, 3, H, W) float tensor in 0..255, o the
    input's offset (:attr:`PreprocessConfig.pixel_offset_dn`: 0 for a frame, 128 for a difference)."""

    scale: torch.Tensor
    offset: torch.Tensor

    def __init__(self, config: PreprocessConfig) -> None:
        super().__init__()
        mean = torch.tensor(config.mean, dtype=torch.float32).view(1, 3, 1, 1)
        std = torch.tensor(config.std, dtype=torch.float32).view(1, 3, 1, 1)
        # Fold the steps into one scale and offset: x * scale + offset (the difference input's
        # 128 DN offset is taken off first: ((x - 128) / 255 - mean) / std).
        self.register_buffer("scale", 1.0 / (255.0 * std))
        self.register_buffer("offset", -(mean + config.pixel_offset_dn / 255.0) / std)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised copy of ``x`` (pixel values 0..255)."""
        return x * self.scale + self.offset


def _gaussian_kernels(sigma_px: torch.Tensor, radius_px: int) -> torch.Tensor:
    """(B, 1, k, k) normalised Gaussian kernels, one per sigma (k = 2 radius + 1)."""
    offsets = torch.arange(-radius_px, radius_px + 1, dtype=torch.float32)
    sig = sigma_px.clamp_min(1e-3).view(-1, 1)
    g1 = torch.exp(-0.5 * (offsets.view(1, -1) / sig) ** 2)
    g1 = g1 / g1.sum(dim=1, keepdim=True)
    return (g1[:, :, None] * g1[:, None, :]).unsqueeze(1)


def augment_batch(
    x: torch.Tensor, config: AugmentConfig, generator: torch.Generator, *, offset_dn: float = 0.0
) -> torch.Tensor:
    """Randomly perturbed copy of a (B, 3, H, W) float batch in 0..255 (clamped back to 0..255).

    ``offset_dn``: the grey level of "no change" (:attr:`PreprocessConfig.pixel_offset_dn`); the
    perturbations act on ``x - offset_dn``, which is added back before the clamp. All draws come
    from ``generator`` in a fixed order, so equal generator states give equal batches.
    """
    if not config.enabled:
        return x
    b = x.shape[0]
    if offset_dn != 0.0:
        x = x - offset_dn

    def uniform(half_width: float, *shape: int) -> torch.Tensor:
        u = torch.rand(*shape, generator=generator)
        return 1.0 + half_width * (2.0 * u - 1.0)

    out = x
    # Colour jitter: per-sample brightness times per-channel gain, then saturation and contrast
    # about the grey image (one fused affine map per sample and channel where possible).
    if config.brightness > 0.0 or config.channel_gain > 0.0:
        out = out * (uniform(config.brightness, b, 1, 1, 1) * uniform(config.channel_gain, b, 3, 1, 1))
    if config.saturation > 0.0 or config.contrast > 0.0:
        grey = 0.299 * out[:, 0:1] + 0.587 * out[:, 1:2] + 0.114 * out[:, 2:3]
        sat = uniform(config.saturation, b, 1, 1, 1)
        con = uniform(config.contrast, b, 1, 1, 1)
        mean_grey = grey.mean(dim=(2, 3), keepdim=True)
        # contrast(saturation(x)) = m + c (g + s (x - g) - m) = c s x + c (1 - s) g + (1 - c) m
        out = (con * sat) * out + (con * (1.0 - sat)) * grey + (1.0 - con) * mean_grey
    if config.hue_rotation_deg > 0.0:
        # Rodrigues rotation about the unit grey axis k = (1, 1, 1) / sqrt 3, one angle per sample
        angle = torch.deg2rad(config.hue_rotation_deg * (2.0 * torch.rand(b, generator=generator) - 1.0))
        cos_a, sin_a = torch.cos(angle).view(b, 1, 1), torch.sin(angle).view(b, 1, 1)
        g = 1.0 / math.sqrt(3.0)
        cross = torch.tensor([[0.0, -g, g], [g, 0.0, -g], [-g, g, 0.0]])  # [axis]_x
        outer = torch.full((3, 3), g * g)  # axis axis^T
        rot = cos_a * torch.eye(3) + sin_a * cross + (1.0 - cos_a) * outer  # (B, 3, 3)
        out = torch.einsum("bij,bjhw->bihw", rot, out)
    if config.lowpass_swap > 0.0 and b > 1:
        radius = max(1, int(np.ceil(3.0 * config.lowpass_sigma_px)))
        kernel = _gaussian_kernels(torch.tensor([config.lowpass_sigma_px]), radius)[0]  # (1, k, k)
        weights = kernel.expand(3, 1, *kernel.shape[-2:])
        smooth = torch.nn.functional.conv2d(
            torch.nn.functional.pad(out, (radius,) * 4, mode="replicate"), weights, groups=3
        )
        other = torch.randperm(b, generator=generator)
        beta = config.lowpass_swap * torch.rand(b, 1, 1, 1, generator=generator)
        out = out - beta * (smooth - smooth[other])
    # Blur a random subset with per-sample sigma (grouped convolution, one kernel per sample).
    if config.blur_prob > 0.0 and config.blur_sigma_max_px > 0.0:
        radius = max(1, int(np.ceil(2.0 * config.blur_sigma_max_px)))
        sigma = torch.rand(b, generator=generator) * config.blur_sigma_max_px
        chosen = torch.nonzero(torch.rand(b, generator=generator) < config.blur_prob).flatten()
        if chosen.numel() > 0:
            k = int(chosen.numel())
            kernels = _gaussian_kernels(sigma[chosen], radius).repeat_interleave(3, dim=0)  # (3k, 1, r, r)
            h, w = out.shape[2:]
            subset = out[chosen].reshape(1, 3 * k, h, w)
            padded = torch.nn.functional.pad(subset, (radius,) * 4, mode="replicate")
            out = out.clone() if out is x else out
            out[chosen] = torch.nn.functional.conv2d(padded, kernels, groups=3 * k).reshape(k, 3, h, w)
    if config.noise_std > 0.0:
        # One noise field per sample shared by the channels (sensor noise is mostly luminance).
        out = out + config.noise_std * torch.randn((b, 1, *out.shape[2:]), generator=generator)
    if config.shift_max_px > 0:
        s = config.shift_max_px
        shifts = torch.randint(-s, s + 1, (b, 2), generator=generator)
        h, w = out.shape[2:]
        padded = torch.nn.functional.pad(out, (s, s, s, s), mode="replicate")
        rows = []
        for i in range(b):
            dy, dx = int(shifts[i, 0]), int(shifts[i, 1])
            rows.append(padded[i, :, s + dy : s + dy + h, s + dx : s + dx + w])
        out = torch.stack(rows)
    return (out + offset_dn if offset_dn != 0.0 else out).clamp(0.0, 255.0)
