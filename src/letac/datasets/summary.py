"""What a data set holds, as one JSON-ready dict (``letac dataset info``)."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from letac.datasets.authors_format import AuthorsDataset
from letac.datasets.records import GraspDataset
from letac.datasets.store import ZarrGraspDataset

__all__ = ["dataset_summary"]


def _range(values: list[float]) -> list[float] | None:
    arr = np.asarray(values, dtype=np.float64)
    arr = arr[np.isfinite(arr)]
    return None if arr.size == 0 else [round(float(arr.min()), 4), round(float(arr.max()), 4)]


def dataset_summary(dataset: GraspDataset) -> dict[str, Any]:
    """Counts per material and label kind, label/width/load ranges, image shape, fingerprint."""
    recs = dataset.records
    per_material: dict[str, dict[str, Any]] = {}
    for material in sorted({r.material for r in recs}):
        rs = [r for r in recs if r.material == material]
        kinds_by_trial = {r.trial_id: r.label_kind for r in rs}
        per_material[material] = {
            "trials": len(kinds_by_trial),
            "frames": len(rs),
            "trials_by_label_kind": dict(sorted(Counter(kinds_by_trial.values()).items())),
            "objects": sorted({r.object_name for r in rs}),
            "p_slip_mm": _range([r.p_slip_mm for r in rs]),
            "width_mm": _range([r.width_mm for r in rs]),
            "load_n": _range([r.load_n for r in rs]),
            "load_r_mm": _range([r.load_r_mm for r in rs]),
        }
    out: dict[str, Any] = {
        "format": "letac"
        if isinstance(dataset, ZarrGraspDataset)
        else "authors"
        if isinstance(dataset, AuthorsDataset)
        else type(dataset).__name__,
        "trials": len({r.trial_id for r in recs}),
        "frames": len(recs),
        "frames_in_contact": sum(1 for r in recs if r.in_contact),
        "image_shape": [*dataset.image_shape, 3],
        "frames_by_label_kind": dict(sorted(Counter(r.label_kind for r in recs).items())),
        "materials": per_material,
        "fingerprint": dataset.fingerprint(),
    }
    if isinstance(dataset, AuthorsDataset):
        out["dropped_trials"] = len(dataset.dropped)
        out["pseudo_label_lines_mm_per_mm_r"] = {
            k: {"slope": round(v.slope_mm_per_unit, 5), "intercept_mm": round(v.intercept_mm, 4)}
            for k, v in sorted(dataset.label_lines.items())
        }
    if isinstance(dataset, ZarrGraspDataset):
        out["complete"] = dataset.partial_note is None
        if dataset.partial_note is not None:
            out["warning"] = dataset.partial_note
        out["code_version"] = dataset.metadata.get("code_version")
        out["source"] = dataset.metadata.get("source")
        out["pseudo_label_lines"] = {
            k: {"slope": round(v.slope_mm_per_unit, 5), "intercept_mm": round(v.intercept_mm, 4)}
            for k, v in sorted(dataset.label_lines.items())
        }
    return out
