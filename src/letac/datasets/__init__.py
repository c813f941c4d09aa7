"""Grasp data sets on disk (L1.5: numpy, zarr, OpenCV; no torch).

Our zarr format, the authors' released format, trial-level splits, one ``open_dataset``.
"""

from letac.datasets.authors_format import AuthorsDataset, AuthorsLabelOptions
from letac.datasets.labels import EmptyFrameRule, LoadLine, fit_load_line
from letac.datasets.opening import detect_format, open_dataset
from letac.datasets.records import FrameRecord, GraspDataset, LabelKind
from letac.datasets.split import split_by_trial, split_trial_ids
from letac.datasets.store import DatasetWriter, StoreLabelOptions, TrialData, ZarrGraspDataset, write_trial

__all__ = [
    "AuthorsDataset",
    "AuthorsLabelOptions",
    "DatasetWriter",
    "EmptyFrameRule",
    "FrameRecord",
    "GraspDataset",
    "LabelKind",
    "LoadLine",
    "StoreLabelOptions",
    "TrialData",
    "ZarrGraspDataset",
    "detect_format",
    "fit_load_line",
    "open_dataset",
    "split_by_trial",
    "split_trial_ids",
    "write_trial",
]
