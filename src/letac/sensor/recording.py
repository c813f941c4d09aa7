"""A sensor recording: the frames of a grasp data set grouped per material and per trial.

:func:`open_recording` opens either on-disk format letac reads (our zarr store written by
``letac collect``, or the LeTac-MPC authors' folders) through :func:`letac.datasets.open_dataset`
and indexes its trials: material, whether the trial is a no-contact recording, the gripper width
of every frame, the slip width where it was measured, and the *sensor key*. Frames are decoded
only when asked for (:meth:`SensorRecording.frames`).

The sensor key groups trials taken with one and the same sensor: a no-contact reference is only
valid for trials of its own sensor. The authors' data is one sensor ("default"); a simulated
collection randomises the optics per sensor variant (marker offsets, background colour, noise),
so its trials are keyed by the ``sensor_variant`` the collector stores in each trial's metadata.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from letac.datasets import open_dataset
from letac.datasets.authors_format import AuthorsDataset
from letac.datasets.records import GraspDataset
from letac.datasets.store import ZarrGraspDataset
from letac.errors import InputError

T = TypeVar("T")

__all__ = ["DEFAULT_SENSOR_KEY", "RecordedTrial", "SensorRecording", "open_recording", "sample_evenly"]

#: Sensor key of a data set recorded with one sensor (no per-trial sensor metadata).
DEFAULT_SENSOR_KEY = "default"
#: Offset norms (mm) below which a trial counts as one without an external load.
NO_LOAD_OFFSET_MM = 0.5


@dataclass(frozen=True, eq=False)
class RecordedTrial:
    """One trial of a recording, without its pixels.

    ``material`` is the reader's material name (e.g. ``3D_printing`` or ``rigid_block``);
    ``no_contact`` is True for the no-contact (``empty``) recordings; ``width_mm`` (T,) the
    gripper width of each frame (mm); ``in_contact`` (T,) the reader's contact flags;
    ``p_slip_mm`` the slip width where it was measured (NaN for pseudo-labelled and no-contact
    trials); ``load_r_mm`` the norm of the trial's leader offsets (mm; 0 for a trial without an
    external load, NaN where the store does not say); ``offset_mm`` the leader's offsets (x, y),
    mm (NaN where the store does not say); ``sensor_key`` see the module docstring;
    ``object_name`` the block (the authors' folder, e.g. ``soft_rubber_2``; a letac store's
    object), which tells apart blocks of one material recorded at their own start widths.
    """

    trial_id: str
    material: str
    no_contact: bool
    sensor_key: str
    width_mm: NDArray[np.float64]
    in_contact: NDArray[np.bool_]
    p_slip_mm: float
    load_r_mm: float = math.nan
    offset_mm: tuple[float, float] = (math.nan, math.nan)
    object_name: str = ""

    @property
    def loaded(self) -> bool | None:
        """True for a trial under an external load (offset norm at least
        :data:`NO_LOAD_OFFSET_MM`), False for one without, None where the offsets are unknown."""
        if not math.isfinite(self.load_r_mm):
            return None
        return self.load_r_mm >= NO_LOAD_OFFSET_MM

    @property
    def n_frames(self) -> int:
        """Frames in the trial."""
        return int(self.width_mm.shape[0])


class SensorRecording:
    """The trials of one grasp data set, indexed for sensor measurements.

    ``path`` the folder; ``format`` "letac" or "authors"; ``trials`` every trial the reader keeps
    (the authors' reader drops trials its labelling rules drop, as in their training script);
    ``image_shape`` (H, W).
    """

    def __init__(self, path: str | os.PathLike[str], dataset: GraspDataset) -> None:
        self.path = Path(path)
        self._dataset = dataset
        self.format = "letac" if isinstance(dataset, ZarrGraspDataset) else "authors"
        self.image_shape = dataset.image_shape
        self._authors_trials = (
            {t.trial_id: t for t in dataset.trials} if isinstance(dataset, AuthorsDataset) else {}
        )
        rows: dict[str, list[int]] = {}
        for i, rec in enumerate(dataset.records):
            rows.setdefault(rec.trial_id, []).append(i)
        self._rows = rows
        trials: list[RecordedTrial] = []
        for trial_id in sorted(rows):
            recs = [dataset.records[i] for i in rows[trial_id]]
            first = recs[0]
            extra = self._trial_extra(trial_id)
            measured = first.label_kind == "measured"
            trials.append(
                RecordedTrial(
                    trial_id=trial_id,
                    material=first.material,
                    no_contact=first.label_kind == "empty",
                    sensor_key=self._sensor_key(extra),
                    width_mm=np.array([r.width_mm for r in recs], dtype=np.float64),
                    in_contact=np.array([r.in_contact for r in recs], dtype=bool),
                    p_slip_mm=float(first.p_slip_mm) if measured else float("nan"),
                    load_r_mm=float(first.load_r_mm),
                    offset_mm=self._offsets(trial_id, extra),
                    object_name=first.object_name,
                )
            )
        self.trials: list[RecordedTrial] = trials

    def _trial_extra(self, trial_id: str) -> Mapping[str, Any]:
        """A letac store's extra metadata of one trial, read once (empty for the authors' layout
        or where none was recorded)."""
        ds = self._dataset
        if not isinstance(ds, ZarrGraspDataset):
            return {}
        extra = ds.trial_attrs(trial_id).get("extra") or {}
        return extra if isinstance(extra, Mapping) else {}

    def _offsets(self, trial_id: str, extra: Mapping[str, Any]) -> tuple[float, float]:
        """The leader's offsets (x, y) of one trial, mm: the authors' folder names, a letac
        store's trial record (``extra``); NaN where neither says."""
        if isinstance(self._dataset, ZarrGraspDataset):
            x, y = extra.get("offset_x_mm"), extra.get("offset_y_mm")
            if isinstance(x, int | float) and isinstance(y, int | float):
                return float(x), float(y)
            return math.nan, math.nan
        trial = self._authors_trials.get(trial_id)
        return (trial.offset_x_mm, trial.offset_y_mm) if trial is not None else (math.nan, math.nan)

    @staticmethod
    def _sensor_key(extra: Mapping[str, Any]) -> str:
        if extra.get("sensor_variant") is not None:
            return f"variant {int(extra['sensor_variant'])}"
        return DEFAULT_SENSOR_KEY

    def frames(self, trial_id: str, count: int | None = None) -> NDArray[np.uint8]:
        """The frames (T, H, W, 3) uint8 RGB of one trial, in recording order: all, or only the
        first ``count`` (only those are read and decoded)."""
        ds = self._dataset
        if isinstance(ds, ZarrGraspDataset):
            return ds.trial_frames(trial_id, count)
        rows = self._rows.get(trial_id)
        if rows is None:
            raise InputError(f"no trial {trial_id!r} in {self.path}; list them with `letac dataset info`")
        return np.stack([ds.image(i) for i in (rows if count is None else rows[:count])])

    def materials(self) -> list[str]:
        """Materials of the contact trials, sorted."""
        return sorted({t.material for t in self.trials if not t.no_contact})


def open_recording(path: str | os.PathLike[str]) -> SensorRecording:
    """Open a letac store or the authors' folder as a :class:`SensorRecording` (DataError if neither)."""
    return SensorRecording(path, open_dataset(path))


def sample_evenly(trials: Sequence[T], limit: int) -> list[T]:
    """At most ``limit`` of ``trials``, evenly spaced over their order (deterministic; all when
    there are no more than ``limit``). Spreads a capped sample over a whole collection session
    rather than taking its first trials."""
    if limit < 1:
        raise InputError(f"the trial limit must be >= 1, got {limit}")
    if len(trials) <= limit:
        return list(trials)
    idx = np.unique(np.rint(np.linspace(0, len(trials) - 1, limit)).astype(int))
    return [trials[int(i)] for i in idx]
