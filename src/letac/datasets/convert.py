"""Convert the authors' released folders into a letac zarr store (``letac dataset import-letac``).

Labels are resolved with :class:`AuthorsLabelOptions` at import time (measured, pseudo or empty
per trial) and stored as such, so the store reads back with the very records the authors' reader
gives for the same options and seed. Loads in N are unknown in the release (nan); r is kept.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from letac.config import to_mapping
from letac.datasets.authors_format import AuthorsDataset, AuthorsLabelOptions
from letac.datasets.store import (
    DatasetWriter,
    TrialData,
    code_version,
    is_letac_store,
    partial_store_note,
    read_store_metadata,
)
from letac.errors import DataError, RunInterrupted

__all__ = ["import_authors_dataset"]


def import_authors_dataset(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    options: AuthorsLabelOptions | None = None,
    seed: int = 0,
    force: bool = False,
    on_trial: Callable[[int, int], None] | None = None,
) -> int:
    """Write every kept trial of the authors' folder ``src`` into a new store ``dst``; returns trials.

    ``on_trial(done, total)`` is called after each trial (for a progress bar). Refuses an
    existing complete ``dst`` unless ``force``. Resumable: the store stays marked partial until
    the last trial is written (readers refuse it), and the same call on a partial store made with
    the same source and options writes only the missing trials. On Ctrl-C raises
    :class:`~letac.errors.RunInterrupted` saying how far it got.
    """
    ds = AuthorsDataset(src, options, seed=seed)
    meta = {
        "source": "authors-import",
        "config": {
            "source_folder": str(Path(src).resolve()),
            "options": to_mapping(ds.options),
            "seed": seed,
        },
        "code_version": code_version(),
        "source_fingerprint": ds.fingerprint(),
    }
    resume = not force and is_letac_store(dst) and partial_store_note(dst) is not None
    if resume and read_store_metadata(dst).get("source_fingerprint") != meta["source_fingerprint"]:
        raise DataError(
            f"{dst}: a partial import of {src} as it was before (its files changed since); "
            "pass --force to import it afresh"
        )
    writer = DatasetWriter(dst, meta, force=force, resume=resume)
    by_trial: dict[str, list[int]] = {}
    for i, r in enumerate(ds.records):
        by_trial.setdefault(r.trial_id, []).append(i)
    trials = {t.trial_id: t for t in ds.trials}
    total = len(by_trial)
    try:
        _write_trials(ds, writer, by_trial, trials, on_trial)
    except KeyboardInterrupt:
        n = len(writer.completed_trial_ids() & set(by_trial))
        raise RunInterrupted(
            f"{n} of {total} trials imported into {dst}; rerun the same command to finish the import"
        ) from None
    writer.finish()
    return total


def _write_trials(
    ds: AuthorsDataset,
    writer: DatasetWriter,
    by_trial: dict[str, list[int]],
    trials: dict[str, Any],
    on_trial: Callable[[int, int], None] | None,
) -> None:
    """Write the trials not yet in the store, in the reader's order."""
    have = writer.completed_trial_ids()
    total = len(by_trial)
    try:  # the sensor's no-contact reference, where the folder has its `empty` frames
        reference: np.ndarray | None = ds.reference_image("")
    except DataError:
        reference = None
    for done, (tid, idx) in enumerate(by_trial.items(), start=1):
        if tid in have:
            if on_trial is not None:
                on_trial(done, total)
            continue
        recs = [ds.records[i] for i in idx]
        t = trials[tid]
        frames = np.stack([ds.image(i) for i in idx])
        writer.write(
            TrialData(
                trial_id=tid,
                material=recs[0].material,
                object_name=recs[0].object_name,
                label_kind=recs[0].label_kind,
                frames=frames,
                width_mm=np.array([r.width_mm for r in recs]),
                velocity_mm_s=np.array([r.velocity_mm_s for r in recs]),
                label_mm=np.array([r.p_slip_mm for r in recs]),
                load_n=np.full(len(recs), np.nan),
                in_contact=np.array([r.in_contact for r in recs]),
                time_s=np.full(len(recs), np.nan),
                load_r_mm=recs[0].load_r_mm,
                p_slip_mm=recs[0].p_slip_mm if recs[0].label_kind != "empty" else float("nan"),
                extra={
                    "offset_x_mm": t.offset_x_mm,
                    "offset_y_mm": t.offset_y_mm,
                    "source_frames": list(t.frame_paths),
                },
                reference=reference,
            )
        )
        if on_trial is not None:
            on_trial(done, total)
