"""Training samples from a grasp data set: a uint8 image cache at the model resolution plus labels.

Every frame is decoded and resized once (:func:`build_frame_tensors`) into one contiguous uint8
tensor (B, H, W, 3), so training epochs never touch JPEG decoding (13k frames at 112x112 RGB are
0.5 GB). Labels come straight from the :class:`~letac.datasets.records.FrameRecord` of each frame:

    p_n    -> ``width_mm``       (mm)     gripper width of the frame
    v_n    -> ``velocity_mm_s``  (mm/s)   the record's velocity input
    p_slip -> ``target_mm``      (mm)     the trial's slip width (training target)

``scored`` marks the frames the offline metrics count: measured labels on contact frames.

A difference-input model (``PreprocessConfig.input = "difference"``) caches each frame minus its
trial's no-contact reference (:func:`letac.learning.preprocessing.model_input`), the reference
taken from the data set (``GraspDataset.reference_image``) or, with ``reference =
"first_frame"``, the trial's first frame (:func:`trial_reference`), resized once per trial.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray

from letac.datasets.records import FrameRecord, GraspDataset
from letac.errors import DataError
from letac.learning.preprocessing import PreprocessConfig, model_input, resize_image

__all__ = ["FrameTensors", "build_frame_tensors", "first_frame_rows", "select_frames", "trial_reference"]


@dataclass(frozen=True, eq=False)
class FrameTensors:
    """Frames of one split, ready for batching (all tensors share the first dimension B)."""

    images: torch.Tensor  # (B, H, W, 3) uint8
    width_mm: torch.Tensor  # (B,) float32
    velocity_mm_s: torch.Tensor  # (B,) float32
    target_mm: torch.Tensor  # (B,) float32
    scored: torch.Tensor  # (B,) bool: measured label and in contact
    record_index: torch.Tensor  # (B,) int64 into the data set's records
    groups: tuple[str, ...]  # (B,) object folder (or material) of each frame
    materials: tuple[str, ...] = ()  # (B,) material of each frame, as `letac dataset info` names it

    def __len__(self) -> int:
        return int(self.images.shape[0])


def frame_group(record: FrameRecord) -> str:
    """The name metrics are grouped by: the object folder where known, else the material."""
    return record.object_name or record.material


def select_frames(
    records: Sequence[FrameRecord],
    indices: Sequence[int],
    label_kinds: Sequence[str],
    *,
    contact_frames_only: bool = False,
) -> list[int]:
    """Indices (a subset of ``indices``) with a finite label of one of ``label_kinds``.

    ``contact_frames_only`` also drops the frames of contact trials (label kind other than
    ``empty``) whose record says the frame shows no contact (``in_contact`` False): frames after
    the fingers let go, and, in collections with ``visible_contact_dn``, touches the camera does
    not see. The empty-trial frames stay: they teach what no contact looks like.
    """
    kinds = set(label_kinds)
    return [
        int(i)
        for i in indices
        if records[int(i)].label_kind in kinds
        and math.isfinite(records[int(i)].p_slip_mm)
        and math.isfinite(records[int(i)].width_mm)
        and math.isfinite(records[int(i)].velocity_mm_s)
        and (not contact_frames_only or records[int(i)].in_contact or records[int(i)].label_kind == "empty")
    ]


def trial_reference(
    dataset: GraspDataset,
    trial_id: str,
    preprocess: PreprocessConfig,
    first_rows: dict[str, int] | None = None,
) -> NDArray[np.uint8]:
    """The raw reference frame (H, W, 3) uint8 a difference-input model subtracts from the frames
    of trial ``trial_id``: the data set's no-contact frame of its sensor, or the first frame the
    data set keeps of the trial (``preprocess.reference``; ``first_rows``, trial id -> record
    index of that frame from :func:`first_frame_rows`, saves the search)."""
    if preprocess.reference == "no_contact":
        return dataset.reference_image(trial_id)
    rows = first_rows if first_rows is not None else first_frame_rows(dataset.records)
    return dataset.image(rows[trial_id])


def first_frame_rows(records: Sequence[FrameRecord]) -> dict[str, int]:
    """Trial id -> index of the record with the lowest ``frame_index`` of that trial."""
    best: dict[str, tuple[int, int]] = {}
    for i, r in enumerate(records):
        if r.trial_id not in best or r.frame_index < best[r.trial_id][0]:
            best[r.trial_id] = (r.frame_index, i)
    return {trial: row for trial, (_, row) in best.items()}


def build_frame_tensors(
    dataset: GraspDataset,
    indices: Sequence[int],
    preprocess: PreprocessConfig,
    *,
    on_progress: Callable[[int, int], None] | None = None,
) -> FrameTensors:
    """Decode, resize (and for a difference input, subtract each trial's reference from) and stack
    the frames ``indices`` of ``dataset`` (labels from their records)."""
    n = len(indices)
    if n == 0:
        raise DataError("no labelled frames selected; check the data folder and the label kinds")
    images = np.empty((n, preprocess.height_px, preprocess.width_px, 3), dtype=np.uint8)
    records = dataset.records
    references: dict[str, NDArray[np.uint8]] = {}  # trial id -> its resized reference
    by_first_frame = preprocess.needs_reference and preprocess.reference == "first_frame"
    first_rows = first_frame_rows(records) if by_first_frame else None
    for k, i in enumerate(indices):
        resized_reference = None
        if preprocess.needs_reference:
            trial_id = records[int(i)].trial_id
            resized_reference = references.get(trial_id)
            if resized_reference is None:
                resized_reference = resize_image(
                    trial_reference(dataset, trial_id, preprocess, first_rows), preprocess
                )
                references[trial_id] = resized_reference
        images[k] = model_input(dataset.image(int(i)), preprocess, resized_reference=resized_reference)
        if on_progress is not None and (k % 256 == 0 or k == n - 1):
            on_progress(k + 1, n)
    chosen = [records[int(i)] for i in indices]
    return FrameTensors(
        images=torch.from_numpy(images),
        width_mm=torch.tensor([r.width_mm for r in chosen], dtype=torch.float32),
        velocity_mm_s=torch.tensor([r.velocity_mm_s for r in chosen], dtype=torch.float32),
        target_mm=torch.tensor([r.p_slip_mm for r in chosen], dtype=torch.float32),
        scored=torch.tensor([r.label_kind == "measured" and r.in_contact for r in chosen], dtype=torch.bool),
        record_index=torch.tensor([int(i) for i in indices], dtype=torch.int64),
        groups=tuple(frame_group(r) for r in chosen),
        materials=tuple(r.material for r in chosen),
    )
