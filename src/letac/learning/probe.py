"""What a trained model reads in a tactile frame: its answer on parts of the frame.

``letac eval-probe`` asks, per material, where a checkpoint's answer (the predicted terminal
travel p*_{n+N} - p_n) comes from. For a seeded sample of labelled contact frames it compares the
model's answer, with the label's travel p_slip - p_n, on

* the frame I itself;
* two frequency parts, against the data set's mean no-contact view R: the frame's smooth part
  over R's fine part, ``G*I + (R - G*R)`` (``low_only``: shading, tint, the imprint's colour),
  and its fine part over R's smooth part, ``(I - G*I) + G*R`` (``high_only``: dots and their
  motion, rims, texture); G is a Gaussian of ``sigma_px`` pixels of the stored frame;
* two motion parts, against the trial's own sensor reference R_t
  (``GraspDataset.reference_image``): the reference's markers moved as the frame's are, ``M =
  R_t(x - u(x))`` (``markers_only``), and everything else, ``I - M + R_t`` (``shading_only``). u
  is the markers' displacement, tracked through the trial from R_t
  (:func:`letac.sensor.measure.track_markers`) and interpolated linearly between the markers
  (nearest marker outside their hull), so ``markers_only`` holds the gel's tangential motion and
  nothing of the imprint's shading, and ``shading_only`` the shading with the markers at rest;
* two transforms of the contact signal I - R over R: its grey level only, ``R + Y(I - R)`` in every
  channel (``grey``: Y the luma of the difference; does the model read the colour?), and mirrored
  left to right, ``R + flip(I - R)`` (``mirrored``: does it read where the colours lie?);

and gives the answer on R itself (at the material's mean width and no velocity). Each of the two
pairs of parts adds up to the frame, ``a + b - reference = I`` exactly (before rounding), so its
two answers split what the model reads: a model that keeps its answer on one part and reads the
other as no contact reads the first; a model that reads the grey signal as no contact reads the
colour, one whose answer drops when mirrored reads where the colours lie. ``*_corr`` is the
Pearson correlation of an answer with the label's travel over the sampled frames (does the
answer follow the truth within the material?). docs/sensor.md quotes this probe for the
authors' frames and ours. A difference-input model gets each frame (and each part) minus its
trial's sensor reference, as in training.

Symbols (paper -> code -> unit): I -> frame (H, W, 3) DN; R, R_t -> ``reference`` DN; G ->
Gaussian of ``sigma_px`` px; u -> ``field`` (H, W, 2) px (x right, y down); p_n -> width (mm);
p_slip -> label (mm); p*_{n+N} - p_n -> travel (mm).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import torch
from numpy.typing import NDArray
from scipy.interpolate import griddata

from letac.datasets import open_dataset
from letac.datasets.records import GraspDataset
from letac.errors import DataError, InputError
from letac.learning.checkpoint import load_checkpoint
from letac.learning.data import first_frame_rows, select_frames, trial_reference
from letac.learning.evaluation import predict_widths
from letac.learning.model import LeTacModel
from letac.learning.preprocessing import model_input
from letac.sensor.measure import LUMA_WEIGHTS, reference_tracker, track_markers
from letac.tactile.markers import MarkerTracker

__all__ = [
    "ProbeOptions",
    "colour_transforms",
    "cue_probe",
    "displacement_field",
    "frequency_parts",
    "motion_parts",
]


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
    return _as_u8(low), _as_u8(high)


def colour_transforms(
    frame: NDArray[np.uint8], reference: NDArray[np.floating]
) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """(``grey``, ``mirrored``) of ``frame`` against the no-contact view ``reference`` (module
    docstring): the contact signal I - R reduced to its luma in every channel, and mirrored left
    to right, each over R; rounded and clipped to uint8."""
    img = frame.astype(np.float32)
    ref = np.asarray(reference, dtype=np.float32)
    if img.shape != ref.shape:
        raise InputError(f"frame {img.shape} and no-contact view {ref.shape} differ in size")
    signal = img - ref
    luma = signal @ np.asarray(LUMA_WEIGHTS, dtype=np.float32)
    return _as_u8(ref + luma[..., None]), _as_u8(ref + signal[:, ::-1])


def _as_u8(image: NDArray[np.floating]) -> NDArray[np.uint8]:
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def displacement_field(
    reference_px: NDArray[np.floating], displacement_px: NDArray[np.floating], shape: tuple[int, int]
) -> NDArray[np.float32]:
    """Dense displacement u (H, W, 2) px over an image of ``shape`` (H, W) from the markers'
    rest positions (K, 2) and displacements (K, 2) (x, y): linear between the markers (Delaunay),
    the nearest marker's outside their hull. InputError with fewer than 3 markers."""
    pts = np.asarray(reference_px, dtype=np.float64).reshape(-1, 2)
    disp = np.asarray(displacement_px, dtype=np.float64).reshape(-1, 2)
    if pts.shape != disp.shape:
        raise InputError(f"{len(pts)} marker positions but {len(disp)} displacements")
    keep = np.isfinite(pts).all(axis=1) & np.isfinite(disp).all(axis=1)
    pts, disp = pts[keep], disp[keep]
    if len(pts) < 3:
        raise InputError(f"a displacement field needs at least 3 tracked markers, got {len(pts)}")
    h, w = shape
    gy, gx = np.mgrid[0:h, 0:w]
    field = griddata(pts, disp, (gx, gy), method="linear")  # (H, W, 2), NaN outside the hull
    outside = np.isnan(field).any(axis=2)
    if outside.any():
        field[outside] = griddata(pts, disp, (gx[outside], gy[outside]), method="nearest")
    return np.asarray(field, dtype=np.float32)


def motion_parts(
    frame: NDArray[np.uint8], reference: NDArray[np.uint8], field: NDArray[np.float32]
) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """(``markers_only``, ``shading_only``) of ``frame`` against its sensor's reference, with the
    gel's displacement ``field`` (H, W, 2) px (module docstring): the reference warped backwards by
    the field, M(x) = R(x - u(x)), and I - M + R; rounded and clipped to uint8."""
    img = frame.astype(np.float32)
    ref = np.asarray(reference, dtype=np.float32)
    if img.shape != ref.shape or field.shape != (*img.shape[:2], 2):
        raise InputError(
            f"frame {img.shape}, reference {ref.shape} and displacement field {field.shape} differ in size"
        )
    h, w = img.shape[:2]
    gy, gx = np.mgrid[0:h, 0:w].astype(np.float32)
    moved = np.asarray(
        cv2.remap(
            ref, gx - field[..., 0], gy - field[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
        ),
        dtype=np.float32,
    )
    return _as_u8(moved), _as_u8(img - moved + ref)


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


def _correlation(answer: NDArray[np.float64], truth: NDArray[np.float64]) -> float | None:
    """Pearson correlation of an answer with the truth; None where it is undefined (fewer than 3
    frames, or either side constant)."""
    if len(answer) < 3 or float(np.std(answer)) == 0.0 or float(np.std(truth)) == 0.0:
        return None
    return float(np.corrcoef(answer, truth)[0, 1])


def _trial_motion_parts(
    dataset: GraspDataset,
    trial_rows: list[int],
    wanted: set[int],
    trackers: dict[bytes, MarkerTracker | None],
) -> dict[int, tuple[NDArray[np.uint8], NDArray[np.uint8]]]:
    """The motion parts (:func:`motion_parts`) of the wanted record indices of one trial, the
    gel's displacement tracked from the trial's sensor reference through its frames in order;
    frames where tracking was lost, and every frame where the reference shows no marker grid,
    are left out. ``trackers`` caches a tracker per reference (keyed by its bytes; None: no
    grid), so a data set of one sensor detects its grid once."""
    reference = dataset.reference_image(dataset.records[trial_rows[0]].trial_id)
    key = reference.tobytes()
    if key not in trackers:
        try:
            trackers[key] = reference_tracker(reference)
        except InputError:
            trackers[key] = None
    tracker = trackers[key]
    if tracker is None:
        return {}
    last = max(trial_rows.index(i) for i in wanted)
    frames = np.stack([dataset.image(i) for i in trial_rows[: last + 1]])
    ref_px, pos, valid, ok = track_markers(tracker, frames)
    parts: dict[int, tuple[NDArray[np.uint8], NDArray[np.uint8]]] = {}
    for i in wanted:
        k = trial_rows.index(i)
        if not ok[k] or int(valid[k].sum()) < 3:
            continue
        field = displacement_field(ref_px[valid[k]], pos[k, valid[k]] - ref_px[valid[k]], reference.shape[:2])
        parts[i] = motion_parts(frames[k], reference, field)
    return parts


def cue_probe(
    data: str | os.PathLike[str], checkpoint: str | os.PathLike[str], options: ProbeOptions | None = None
) -> dict[str, Any]:
    """Per material: the frames probed, the mean label travel and the model's mean predicted
    travel on the frames, on their frequency parts, on their motion parts and on their colour
    transforms, with each answer's correlation with the label (module docstring); and the
    model's answer on the no-contact view. The motion parts are answered over the
    ``frames_tracked`` frames whose markers were followed (None where there are none: a data set
    without a marker grid). JSON-ready."""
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
    rows_by_trial: dict[str, list[int]] = {}
    for i in sorted(range(len(records)), key=lambda i: (records[i].trial_id, records[i].frame_index)):
        rows_by_trial.setdefault(records[i].trial_id, []).append(i)
    reference_u8 = _as_u8(reference)
    pre = model.config.preprocess
    first_rows = first_frame_rows(records) if pre.reference == "first_frame" else None
    rng = np.random.default_rng(opts.seed)
    trackers: dict[bytes, MarkerTracker | None] = {}
    materials: dict[str, Any] = {}
    for name in sorted(by_material):
        rows = by_material[name]
        chosen = sorted(rng.choice(len(rows), size=min(opts.frames_per_material, len(rows)), replace=False))
        idx = [rows[int(k)] for k in chosen]
        frames = [dataset.image(i) for i in idx]
        width = np.array([records[i].width_mm for i in idx], dtype=np.float64)
        velocity = np.array([records[i].velocity_mm_s for i in idx], dtype=np.float64)
        truth = np.array([records[i].p_slip_mm for i in idx], dtype=np.float64) - width
        refs: list[NDArray[np.uint8] | None] = [
            trial_reference(dataset, records[i].trial_id, pre, first_rows) if pre.needs_reference else None
            for i in idx
        ]
        frequency = [frequency_parts(f, reference, opts.sigma_px) for f in frames]
        transformed = [colour_transforms(f, reference) for f in frames]
        by_trial: dict[str, set[int]] = {}
        for i in idx:
            by_trial.setdefault(records[i].trial_id, set()).add(i)
        motion: dict[int, tuple[NDArray[np.uint8], NDArray[np.uint8]]] = {}
        for trial_id, wanted in by_trial.items():
            motion.update(_trial_motion_parts(dataset, rows_by_trial[trial_id], wanted, trackers))
        answers = {
            "original": (_travel_mm(model, frames, width, velocity, refs), truth),
            "low_only": (_travel_mm(model, [p[0] for p in frequency], width, velocity, refs), truth),
            "high_only": (_travel_mm(model, [p[1] for p in frequency], width, velocity, refs), truth),
            "grey": (_travel_mm(model, [p[0] for p in transformed], width, velocity, refs), truth),
            "mirrored": (_travel_mm(model, [p[1] for p in transformed], width, velocity, refs), truth),
        }
        tracked = [k for k, i in enumerate(idx) if i in motion]
        if tracked:
            sub = np.array(tracked)
            sub_refs = [refs[k] for k in tracked]
            for key, part in (("markers_only", 0), ("shading_only", 1)):
                images = [motion[idx[k]][part] for k in tracked]
                answers[key] = (_travel_mm(model, images, width[sub], velocity[sub], sub_refs), truth[sub])
        entry: dict[str, Any] = {
            "frames": len(idx),
            "frames_tracked": len(tracked),
            "truth_travel_mm": float(truth.mean()),
        }
        for key in ("original", "low_only", "high_only", "markers_only", "shading_only", "grey", "mirrored"):
            answer, target = answers.get(key, (None, None))
            entry[f"{key}_mm"] = None if answer is None else float(answer.mean())
            entry[f"{key}_corr"] = None if answer is None or target is None else _correlation(answer, target)
        entry["no_contact_mm"] = float(
            _travel_mm(model, [reference_u8], np.array([width.mean()]), np.zeros(1), refs[:1])[0]
        )
        materials[name] = entry
    return {
        "checkpoint": str(checkpoint),
        "data": str(data),
        "sigma_px": opts.sigma_px,
        "frames_per_material": opts.frames_per_material,
        "seed": opts.seed,
        "materials": materials,
    }
