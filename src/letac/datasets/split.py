"""Train/validation split by trial: frames of one trial never land on both sides.

The authors split per image, so near-identical neighbouring frames of one trial sat in both sets
and the validation loss flattered the model. Here whole trials are shuffled (seeded) within each
material and the first ``round(val_fraction * n)`` trials of each material go to validation, so
every material is represented on both sides where it has at least two trials.
"""

from __future__ import annotations

import zlib

import numpy as np

from letac.datasets.records import GraspDataset
from letac.errors import InputError

__all__ = ["split_by_trial", "split_trial_ids"]


def split_trial_ids(
    dataset: GraspDataset, val_fraction: float = 0.2, seed: int = 0
) -> tuple[list[str], list[str]]:
    """(train trial ids, validation trial ids), each sorted; stratified by material, seeded."""
    if not 0.0 <= val_fraction < 1.0:
        raise InputError(f"val_fraction must be in [0, 1), got {val_fraction}")
    by_material: dict[str, set[str]] = {}
    for r in dataset.records:
        by_material.setdefault(r.material, set()).add(r.trial_id)
    train: list[str] = []
    val: list[str] = []
    for material in sorted(by_material):
        ids = sorted(by_material[material])
        rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(material.encode("utf-8"))])
        order = rng.permutation(len(ids))
        n_val = round(val_fraction * len(ids))
        if val_fraction > 0.0 and len(ids) >= 2:
            n_val = min(max(n_val, 1), len(ids) - 1)
        val.extend(ids[i] for i in order[:n_val])
        train.extend(ids[i] for i in order[n_val:])
    return sorted(train), sorted(val)


def split_by_trial(
    dataset: GraspDataset, val_fraction: float = 0.2, seed: int = 0
) -> tuple[list[int], list[int]]:
    """(train record indices, validation record indices), ascending; no trial on both sides."""
    _, val_ids = split_trial_ids(dataset, val_fraction, seed)
    val_set = set(val_ids)
    train_idx: list[int] = []
    val_idx: list[int] = []
    for i, r in enumerate(dataset.records):
        (val_idx if r.trial_id in val_set else train_idx).append(i)
    return train_idx, val_idx
