"""``open_dataset``: one entry point for every on-disk grasp data format letac reads."""

from __future__ import annotations

import os
from pathlib import Path

from letac.datasets.authors_format import AuthorsDataset, AuthorsLabelOptions, is_authors_folder
from letac.datasets.records import GraspDataset
from letac.datasets.store import StoreLabelOptions, ZarrGraspDataset, is_letac_store
from letac.errors import DataError, InputError

__all__ = ["detect_format", "open_dataset"]


def detect_format(path: str | os.PathLike[str]) -> str:
    """ "letac" (our zarr store) or "authors" (the authors' folders); DataError otherwise."""
    p = Path(path)
    if not p.exists():
        raise DataError(f"{p}: no such folder; check the path")
    if not p.is_dir():
        raise DataError(f"{p}: not a folder; give a dataset folder")
    if is_letac_store(p):
        return "letac"
    if is_authors_folder(p):
        return "authors"
    raise DataError(
        f"{p}: not a grasp dataset (neither a letac zarr store nor the authors' tr_*_dp_* folders)"
    )


def open_dataset(
    path: str | os.PathLike[str],
    *,
    options: AuthorsLabelOptions | StoreLabelOptions | None = None,
    seed: int = 0,
    allow_partial: bool = False,
) -> GraspDataset:
    """Open a letac zarr store or the authors' released folders as a :class:`GraspDataset`.

    ``options`` are the labelling options of that format (:class:`AuthorsLabelOptions` or
    :class:`StoreLabelOptions`; None: the defaults). ``seed`` fixes the authors' reader's random
    draws (training velocities, no-contact labels); a letac store drew them when it was written
    and ignores it. A partial letac store (its collection or import stopped early) is refused
    unless ``allow_partial`` (then its ``partial_note`` says so).
    """
    kind = detect_format(path)
    if kind == "letac":
        if options is not None and not isinstance(options, StoreLabelOptions):
            raise InputError(f"{path} is a letac store: pass StoreLabelOptions, not {type(options).__name__}")
        return ZarrGraspDataset(path, options, allow_partial=allow_partial)
    if options is not None and not isinstance(options, AuthorsLabelOptions):
        raise InputError(
            f"{path} is the authors' format: pass AuthorsLabelOptions, not {type(options).__name__}"
        )
    return AuthorsDataset(path, options, seed=seed)
