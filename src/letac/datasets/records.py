"""The vocabulary every grasp data set speaks: one :class:`FrameRecord` per tactile frame.

A data set is a list of frames grouped into *trials* (one release-until-slip run of the paper's
collection protocol, Sec. III-D). Every frame of a trial carries the trial's label ``p_slip_mm``:
the gripper width at which the grasped block began to slip under the external load. Readers of
every on-disk format (ours in zarr, the authors' folders of JPEGs) return the same records, so
training code never needs to know where the data came from.

Symbols (paper -> code -> unit):
    p_n       -> FrameRecord.width_mm       -> mm   (gripper width when the frame was taken)
    v_n       -> FrameRecord.velocity_mm_s  -> mm/s (the velocity input of the training sample)
    p_slip    -> FrameRecord.p_slip_mm      -> mm   (label of every frame of the trial)
    F_ext     -> FrameRecord.load_n         -> N    (external horizontal load on the block)
    r         -> FrameRecord.load_r_mm      -> mm   (sqrt(dx^2 + dy^2) of the leader offsets)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = ["FrameRecord", "GraspDataset", "LabelKind"]

LabelKind = Literal["measured", "pseudo", "empty"]
"""Where a label comes from: a measured slip, a per-material linear fit on the load, or the
paper's rule for frames without contact (28.5 mm + U(-0.5, 0.5) mm)."""


@dataclass(frozen=True, slots=True)
class FrameRecord:
    """Everything but the pixels of one training frame.

    ``trial_id`` is unique within a data set (e.g. ``"gel/tr_100"`` for the authors' data,
    ``"gel_block/00012"`` for ours). ``material`` groups trials for the per-material fits and
    plots; ``object_name`` is the physical object (an authors' folder, a catalogue entry).
    ``frame_index`` counts the frames of one trial from 0 in recording order. ``load_n`` is nan
    where the force was not recorded (the authors' release); ``load_r_mm`` nan where no leader
    offsets exist. ``in_contact`` is False for the no-contact frames.
    """

    trial_id: str
    material: str
    frame_index: int
    width_mm: float
    velocity_mm_s: float
    p_slip_mm: float
    load_n: float
    load_r_mm: float
    in_contact: bool
    label_kind: LabelKind
    object_name: str = ""


@runtime_checkable
class GraspDataset(Protocol):
    """A read-only grasp data set: records in memory, images decoded on demand.

    ``image(i)`` returns the (H, W, 3) uint8 RGB frame of ``records[i]``; ``image_shape`` is
    (H, W). ``trial_ids()`` lists the trials in a stable order; ``fingerprint()`` is a hex digest
    that changes whenever the frames, labels or labelling options change, for checkpoint
    manifests. ``reference_image(trial_id)`` is the no-contact frame of the sensor that recorded
    the trial (what a difference-input model subtracts; each format knows where its sensor's
    reference is, and raises DataError where it has none).
    """

    records: Sequence[FrameRecord]
    image_shape: tuple[int, int]

    def image(self, index: int) -> NDArray[np.uint8]:
        """RGB frame of record ``index`` (H, W, 3) uint8."""
        ...

    def trial_ids(self) -> list[str]:
        """Trial ids in a stable order (sorted)."""
        ...

    def reference_image(self, trial_id: str) -> NDArray[np.uint8]:
        """No-contact frame (H, W, 3) uint8 of the sensor of trial ``trial_id``."""
        ...

    def fingerprint(self) -> str:
        """Hex digest identifying frames, labels and labelling options."""
        ...
