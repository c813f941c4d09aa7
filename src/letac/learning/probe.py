"""What a trained model reads in a tactile frame: its answer on the frame's smooth and fine parts.

``letac eval-probe`` asks, per material, whether a checkpoint's answer (the predicted terminal
travel p*_{n+N} - p_n) comes from the smooth part of a contact frame (shading, tint, the imprint's
colour) or from its fine part (marker dots and their motion, rims, texture). For a seeded sample
of labelled contact frames it compares the model's answer on

* the frame I itself;
* its smooth part over the no-contact view's fine part, ``G*I + (R - G*R)`` (``low_only``);
* its fine part over the no-contact view's smooth part, ``(I - G*I) + G*R`` (``high_only``);

with the label's travel p_slip - p_n, and gives the answer on the no-contact view R itself
(the mean of the data set's no-contact frames, at the material's mean width and no velocity).
G is a Gaussian of ``sigma_px`` pixels of the stored frame. Both parts add up to the frame,
``low_only + high_only - R = I`` exactly (before rounding), so the two answers split what the
model reads. A model that keeps its answer on
``low_only`` and reads ``high_only`` as no contact reads the smooth part; the other way round,
the fine part. docs/sensor.md quotes this probe for the authors' frames and ours. A
difference-input model gets each frame (and each part) minus its trial's sensor reference
(``GraspDataset.reference_image``), as in training.

Symbols (paper -> code -> unit): I -> frame (H, W, 3) DN; R -> ``reference`` DN; G -> Gaussian
of ``sigma_px`` px; p_n -> width (mm); p_slip -> label (mm); p*_{n+N} - p_n -> travel (mm).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import torch
from numpy.typing import NDArray

from letac.datasets import open_dataset
from letac.errors import DataError, InputError
from letac.learning.checkpoint import load_checkpoint
from letac.learning.data import first_frame_rows, select_frames, trial_reference
from letac.learning.evaluation import predict_widths
from letac.learning.model import LeTacModel
from letac.learning.preprocessing import model_input

__all__ = ["ProbeOptions", "frequency_parts", "frequency_probe"]


@dataclass(frozen=True)
class ProbeOptions:
    """``frames_per_material`` labelled contact frames drawn per material (seeded by ``seed``);
    ``sigma_px`` the Gaussian that splits a frame into its smooth and fine parts (px)."""

    frames_per_material: int = 40
    sigma_px: float = 4.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.frames_per_material < 1:
            raise InputError(f"frames per material must be >= 1, got {self.frames_per_material}")
        if not 0.3 <= self.sigma_px <= 64.0:
            raise InputError(f"sigma must be in [0.3, 64] px, got {self.sigma_px}")


def frequency_parts(
    frame: NDArray[np.uint8], reference: NDArray[np.floating], sigma_px: float
) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """(``low_only``, ``high_only``) of ``frame`` against the no-contact view ``reference``
    (module docstring), rounded and clipped to uint8."""
    img = frame.astype(np.float32)
    ref = np.asarray(reference, dtype=np.float32)
    if img.shape != ref.shape:
        raise InputError(f"frame {img.shape} and no-contact view {ref.shape} differ in size")
    smooth = cv2.GaussianBlur(img, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT)
    ref_smooth = cv2.GaussianBlur(ref, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT)
    low = smooth + (ref - ref_smooth)
    high = (img - smooth) + ref_smooth
    as_u8 = lambda a: np.clip(np.rint(a), 0, 255).astype(np.uint8)  # noqa: E731
    return as_u8(low), as_u8(high)


def _travel_mm(
    model: LeTacModel,
    frames: list[NDArray[np.uint8]],
    width_mm: NDArray[np.float64],
    velocity: NDArray[np.float64],
    references: list[NDArray[np.uint8] | None],
) -> NDArray[np.float64]:
    """The model's predicted terminal travel p*_{n+N} - p_n (mm) for each frame (``references``:
    each frame's sensor's no-contact frame, for a difference-input model)."""
    pre = model.config.preprocess
    out = predict_widths(
        model,
        torch.from_numpy(np.stack([model_input(f, pre, r) for f, r in zip(frames, references, strict=True)])),
        torch.from_numpy(width_mm.astype(np.float32)),
        torch.from_numpy(velocity.astype(np.float32)),
    )
    return np.asarray(out[:, -1].numpy() - width_mm, dtype=np.float64)


def frequency_probe(
    data: str | os.PathLike[str], checkpoint: str | os.PathLike[str], options: ProbeOptions | None = None
) -> dict[str, Any]:
    """Per material: the frames probed, the mean label travel and the model's mean predicted
    travel on the frames, their smooth parts and their fine parts (module docstring); and the
    model's answer on the no-contact view. JSON-ready."""
    opts = options or ProbeOptions()
    ckpt = load_checkpoint(checkpoint)
    model = ckpt.eval_model()
    dataset = open_dataset(data)
    records = dataset.records
    empty = [i for i, r in enumerate(records) if r.label_kind == "empty"]
    if not empty:
        raise DataError(f"{data} has no no-contact frames; the probe needs the sensor's untouched view")
    reference = np.mean(np.stack([dataset.image(i).astype(np.float32) for i in empty[:200]]), axis=0)
    by_material: dict[str, list[int]] = {}
    for i in select_frames(records, range(len(records)), ("measured",), contact_frames_only=True):
        by_material.setdefault(records[i].material, []).append(i)
    if not by_material:
        raise DataError(f"{data} has no labelled contact frames to probe")
    reference_u8 = np.clip(np.rint(reference), 0, 255).astype(np.uint8)
    pre = model.config.preprocess
    first_rows = first_frame_rows(records) if pre.reference == "first_frame" else None
    rng = np.random.default_rng(opts.seed)
    materials: dict[str, Any] = {}
    for name in sorted(by_material):
        rows = by_material[name]
        chosen = sorted(rng.choice(len(rows), size=min(opts.frames_per_material, len(rows)), replace=False))
        idx = [rows[int(k)] for k in chosen]
        frames = [dataset.image(i) for i in idx]
        width = np.array([records[i].width_mm for i in idx], dtype=np.float64)
        velocity = np.array([records[i].velocity_mm_s for i in idx], dtype=np.float64)
        truth = np.array([records[i].p_slip_mm for i in idx], dtype=np.float64) - width
        parts = [frequency_parts(f, reference, opts.sigma_px) for f in frames]
        refs: list[NDArray[np.uint8] | None] = [
            trial_reference(dataset, records[i].trial_id, pre, first_rows) if pre.needs_reference else None
            for i in idx
        ]
        materials[name] = {
            "frames": len(idx),
            "truth_travel_mm": float(truth.mean()),
            "original_mm": float(_travel_mm(model, frames, width, velocity, refs).mean()),
            "low_only_mm": float(_travel_mm(model, [p[0] for p in parts], width, velocity, refs).mean()),
            "high_only_mm": float(_travel_mm(model, [p[1] for p in parts], width, velocity, refs).mean()),
            "no_contact_mm": float(
                _travel_mm(model, [reference_u8], np.array([width.mean()]), np.zeros(1), refs[:1])[0]
            ),
        }
    return {
        "checkpoint": str(checkpoint),
        "data": str(data),
        "sigma_px": opts.sigma_px,
        "frames_per_material": opts.frames_per_material,
        "seed": opts.seed,
        "materials": materials,
    }
