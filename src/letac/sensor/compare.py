"""Fidelity of a simulated sensor: the figures of :mod:`letac.sensor.measure` on a real and a
simulated recording, per material, side by side, with their ratios.

:func:`measure_recording` takes the figures of one recording (either format), capped at
``max_trials_per_material`` trials per material (evenly spread over the recording, keeping its
share of trials without a load: :func:`sample_by_load`);
:func:`compare_sides` pairs two sides' figures through :data:`MATERIAL_TABLE` and computes each
figure's ratio sim / real and its deviation max(r, 1 / r); :func:`fidelity_montage` draws the
side-by-side picture. ``letac sensor compare`` (``letac.cli.sensor_cmds``) runs all three.

References. A trial's figures are taken against the mean of the no-contact frames of its own
sensor (:attr:`letac.sensor.recording.RecordedTrial.sensor_key`); trials of a sensor without a
no-contact recording are skipped and counted (``skipped_no_reference``).

Ratios and the worst ratio. Every figure has a *floor*, the smallest magnitude the measurement
resolves (e.g. 0.05 px of marker shift, 1 DN of brightness change). Before the ratio sim / real
is taken, a value below its floor is raised to the floor (with the other side's sign), so two
values both within the floor agree (deviation 1) and a figure that is ~0 on one side only gets
the large deviation it deserves instead of a division by zero. Values of opposite signs beyond
the floor have an infinite deviation. ``worst_ratio`` is the largest deviation over the figures
with ``in_worst_ratio`` true: the figures of issue 14's table (frame size, lattice counts,
spacing and dot size, temporal noise, and per material the marker shift, imprint area,
brightness change, imprint shape and squeeze window). Figures reported but left out say why in
their ``reason`` (orientation: an angle near 0, compared by difference; dot colour: not in the
table; per-frame noise and marker count: the same information as figures that enter; the
protocol's load, below), as do figures undefined on a side.

The protocol's load, per material (reported beside the squeeze window, not in the worst ratio):
``no_load_fraction``, the share of trials whose leader offsets are 0 (below
:data:`letac.sensor.recording.NO_LOAD_OFFSET_MM`, ``RecordedTrial.loaded``);
``offset_r_median_mm``, the median offset norm of the other trials;
``slip_width_slope_mm_per_mm``, the least-squares slope of the measured slip width on the offset
norm (how fast the grip needed falls with the load: the rig's stiffness over the block's
friction and compliance); and the marker shift split by load, ``marker_shift_no_load_px`` and
``marker_shift_loaded_px`` (the squeeze's own marker field and the one under a load, which
``letac sensor calibrate`` fits apart), and the imprint area split the same way,
``imprint_area_no_load`` and ``imprint_area_loaded`` (medians over the frames of each: in the
authors' recordings a soft block's imprint without a load is a fifth to a tenth of the one
under a load);
and ``load_response_dn_per_mm`` (:func:`letac.sensor.measure.load_response_dn_per_mm`), how
strongly the loaded trials' still frames, markers closed, change with their load offset: at
the authors' one start width per block their still frames differ by the load and the
placement's scatter, and the slope is taken less its chance level (loads shuffled);
and ``imprint_area_load_correlation``, the correlation of the same trials' still imprint area
(:func:`letac.sensor.measure.still_imprint_area`) with their load offset: whether what a block
prints at its start grows with the load it carries. Both are taken within each block
(:attr:`letac.sensor.recording.RecordedTrial.object_name`): the authors' soft rubber is two
blocks recorded at start widths 0.3 mm apart and their 3D print three, so a material's trials
pooled would read the blocks' differences as a load's. In the authors' recordings the print's
imprint does not follow the load (-0.06), the rubbers' and the gel's do (0.42-0.71); in a
collection whose start width follows the load (margins drawn) every block's does (0.74-0.85),
through the grip force.

Where the trials start (reported, not in the worst ratio: an absolute width): ``start_width_mm``,
the median gripper width at a trial's first frame, and ``start_width_spread_mm``, its 90th minus
10th percentile over the material's trials (0 in the authors' recordings: their rig starts every
trial of a block at one width, so the margin before slip follows the load).

Where the block sits on the pad, per material (reported, not in the worst ratio: the rig's
placement, not the sensor's appearance): the centroid of the imprint's disc
(:class:`letac.sensor.measure.ImprintDisc`, unweighted: where the contact lies, whatever its
contrast) in each measured trial's first contact frame with a disc (the still frames, under the
full load) against the trial's leader offsets, a least-squares line per image axis,
``imprint_rest_{x,y}_px`` (the centroid without a load, px from the frame centre) and
``imprint_travel_{x,y}_px_per_mm`` (how far it moves per mm of the leader's offset along that
axis). The authors' 3D-print disc travels about -3.2 px/mm along x and -2.9 along y over 40
trials (its contrast-weighted centroid -9.8 and -7.4: the load redistributes the contrast inside
the disc more than it moves it).

Where the contact shows, per material (reported, not in the worst ratio): the *footprint*, the
mean over the measured trials of their still views' contact signal whatever its colour
(:func:`letac.sensor.measure.still_footprint`: markers closed, |R| + |G| + |B| of the change),
and the shift that lays the simulated footprint best on the real one
(:func:`letac.sensor.measure.footprint_shift_px`): ``footprint_offset_{x,y}_px``, where the
simulated footprint lies from the real one (the real side reads 0), and ``footprint_match``, the
normalised correlation of the two there (the real side reads 1). The disc's centroid above
follows the strongest part of an imprint, and under a soft block that is one bright edge (the
authors' gel and soft-rubber imprints cover 1-3 % of the view beyond the threshold); the
footprint reads the whole faint contact, so ``letac sensor fit-rig`` places the blocks by it.

How the contact fades towards the slip, per material (reported, not in the worst ratio):
``darkening_kept_at_slip``, the median over the measured trials with a slip of the view's mean
grey-level change (markers masked) at the frame nearest the slip width over the same at the
trial's first contact frame. The authors' views keep their darkening to the slip and beyond
(the object's face still covers the gel), so it is near 1 there; a simulated sensor whose
darkening followed the pressed area gave about 0.6-0.9. ``darkening_kept_at_end``, the same
share at the trial's last recorded frame, in contact or not: the authors' blocks keep 0.96-1.03
of it (median per block) 0.2-0.9 mm of opening past the slip, their imprint itself mostly gone,
as an object just off the gel still darkens the view (``letac.types.ContactPatch``'s near
patch); a simulated block that vanishes from the view when the gripper opens past it keeps
about none of it. ``imprint_kept_at_slip`` and ``imprint_kept_past_slip``, the same share of
the imprint's area (trials whose first contact frame prints at least 0.5 % of the view) at the
frame nearest the slip width and nearest :data:`IMPRINT_PAST_SLIP_MM` of opening past it, in
contact or not (within 0.1 mm of that width, else the trial is left out): the authors' rubbers
keep about half their imprint 0.3 mm past the slip, where a contact that ends at the slip keeps
none.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.errors import InputError
from letac.sensor.measure import (
    IMPRINT_THRESHOLD_DN,
    LUMA_WEIGHTS,
    STILL_TOLERANCE_MM,
    ContactAppearance,
    FootprintShift,
    MarkerLattice,
    TemporalNoise,
    contact_appearance,
    dots_closed,
    footprint_shift_px,
    imprint_disc,
    imprint_shape,
    load_response_dn_per_mm,
    marker_lattice,
    marker_mask,
    mean_frame,
    reference_tracker,
    squeeze_window,
    still_difference,
    still_footprint,
    still_imprint_area,
    temporal_noise,
    track_markers,
    within_group_correlation,
)
from letac.sensor.recording import RecordedTrial, SensorRecording, sample_evenly
from letac.tactile.markers import MarkerConfig, MarkerTracker

__all__ = [
    "MATERIAL_TABLE",
    "CompareOptions",
    "FidelityReport",
    "FigureRow",
    "MaterialFigures",
    "MaterialPair",
    "SideMeasurement",
    "canonical_material",
    "compare_sides",
    "deviation",
    "fidelity_montage",
    "footprint_shift",
    "measure_recording",
    "sample_by_load",
]

NO_CONTACT = "no_contact"


@dataclass(frozen=True)
class MaterialPair:
    """One material under its name on each side: ``name`` (the comparison's), ``real`` (the
    authors' folder material, without the copy number) and ``sim`` (the catalogue object)."""

    name: str
    real: str
    sim: str


#: The paper's four training blocks (Sec. III-D) in the authors' data and in our catalogue
#: (``letac.physics.objects.TRAINING_BLOCKS``), plus the no-contact recordings.
MATERIAL_TABLE: tuple[MaterialPair, ...] = (
    MaterialPair("rigid", "3D_printing", "rigid_block"),
    MaterialPair("hard_rubber", "hard_rubber", "hard_rubber"),
    MaterialPair("soft_rubber", "soft_rubber", "soft_rubber"),
    MaterialPair("gel", "gel", "gel_block"),
    MaterialPair(NO_CONTACT, "empty", "empty"),
)


def canonical_material(name: str, table: Sequence[MaterialPair] = MATERIAL_TABLE) -> str:
    """The comparison's name of a side's material (through ``table``; unknown names unchanged, so
    two sides with the same unlisted material still pair up)."""
    for pair in table:
        if name in (pair.real, pair.sim, pair.name):
            return pair.name
    return name


@dataclass(frozen=True)
class CompareOptions:
    """Settings of a fidelity measurement.

    ``max_trials_per_material``: contact trials measured per material, and no-contact trials per
    sensor (evenly spread; decoding is the cost: ~25 frames a trial); ``imprint_threshold_dn``
    and ``still_tolerance_mm`` see :mod:`letac.sensor.measure`; ``marker_mask_margin_px`` is
    added to the dot radius when masking markers; ``marker`` the detector and tracker settings.
    """

    max_trials_per_material: int = 20
    imprint_threshold_dn: float = IMPRINT_THRESHOLD_DN
    still_tolerance_mm: float = STILL_TOLERANCE_MM
    marker_mask_margin_px: float = 1.0
    marker: MarkerConfig = field(default_factory=MarkerConfig)

    def __post_init__(self) -> None:
        require(self.max_trials_per_material >= 1, "max_trials_per_material must be >= 1")
        require(self.imprint_threshold_dn > 0, "imprint_threshold_dn must be > 0")
        require(self.still_tolerance_mm >= 0, "still_tolerance_mm must be >= 0")
        require(self.marker_mask_margin_px >= 0, "marker_mask_margin_px must be >= 0")


@dataclass
class MaterialFigures:
    """Figures of one material on one side (medians over frames or trials; NaN where none).

    Frame figures (over the in-contact frames of the measured trials): ``marker_shift_px``,
    ``imprint_area_fraction``, ``brightness_change_dn`` (R, G, B), ``centroid_offset_px`` and
    ``elongation`` (frames with an imprint of at least 30 px), ``shading_dn_per_px`` (the colour
    response, :attr:`letac.sensor.measure.ImprintDisc.slopes_dn_per_px`, R x, R y, G x, ...
    DN/px) and ``imprint_contrast_dn`` (the disc's colour change minus the view's beyond it, R,
    G, B; :attr:`~letac.sensor.measure.ImprintDisc.contrast_dn`), both over the frames of the
    trials without a load where there are some, whose flattened dome is cleanest, else over all.
    Trial figures (over every trial of the material, not only the measured ones): ``margin_mm``
    (trials with a measured slip), ``n_frames``, ``still_frames``, and the load figures of the
    module docstring
    (``no_load_fraction``, ``offset_r_median_mm``, ``slip_width_slope_mm_per_mm``, and the marker
    shift split by load: ``marker_shift_no_load_px`` over the frames of trials without a load,
    the squeeze's own marker field, and ``marker_shift_loaded_px`` over the others; the imprint
    area the same way, ``imprint_area_no_load`` and ``imprint_area_loaded``, and the still
    frames' ``load_response_dn_per_mm`` and ``imprint_area_load_correlation`` over up to
    ``LOAD_RESPONSE_TRIALS`` loaded trials, within each block), the trials' start
    width and its spread (``start_width_mm``, ``start_width_spread_mm``), and
    ``darkening_kept_at_slip`` (module docstring; over the measured trials with a slip),
    ``darkening_kept_at_end`` (module docstring; over the measured trials),
    ``imprint_kept_at_slip`` and ``imprint_kept_past_slip`` (module docstring; over the measured
    trials with a slip), and the
    placement figures ``imprint_rest_{x,y}_px`` and ``imprint_travel_{x,y}_px_per_mm`` (module
    docstring; over the measured trials with known offsets and an imprint's disc). Counts:
    ``trials``, ``trials_measured``, ``frames_measured``, ``frames_lost`` (tracking lost),
    ``skipped_no_reference`` (trials of a sensor without a no-contact recording),
    ``trials_with_slip``.
    """

    marker_shift_px: float = math.nan
    imprint_area_fraction: float = math.nan
    brightness_change_dn: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    centroid_offset_px: float = math.nan
    elongation: float = math.nan
    shading_dn_per_px: tuple[float, ...] = (math.nan,) * 6
    imprint_contrast_dn: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    margin_mm: float = math.nan
    n_frames: float = math.nan
    still_frames: float = math.nan
    no_load_fraction: float = math.nan
    marker_shift_no_load_px: float = math.nan
    marker_shift_loaded_px: float = math.nan
    imprint_area_no_load: float = math.nan
    imprint_area_loaded: float = math.nan
    load_response_dn_per_mm: float = math.nan
    imprint_area_load_correlation: float = math.nan
    start_width_mm: float = math.nan
    start_width_spread_mm: float = math.nan
    offset_r_median_mm: float = math.nan
    slip_width_slope_mm_per_mm: float = math.nan
    darkening_kept_at_slip: float = math.nan
    darkening_kept_at_end: float = math.nan
    imprint_kept_at_slip: float = math.nan
    imprint_kept_past_slip: float = math.nan
    imprint_rest_x_px: float = math.nan
    imprint_rest_y_px: float = math.nan
    imprint_travel_x_px_per_mm: float = math.nan
    imprint_travel_y_px_per_mm: float = math.nan
    trials: int = 0
    trials_measured: int = 0
    frames_measured: int = 0
    frames_lost: int = 0
    skipped_no_reference: int = 0
    trials_with_slip: int = 0


@dataclass
class SideMeasurement:
    """The figures of one recording.

    ``lattice`` and ``noise`` are None where they could not be measured (``notes`` says why);
    ``lattice_per_sensor`` the lattice of each sensor's reference (the reported one is the
    median per figure); ``materials`` by comparison name; ``examples`` per material (and
    ``no_contact``) one frame and its reference for the montage: the frame whose imprint area is
    the median of the material's measured frames; ``footprints`` per material the mean
    footprint of its measured trials (:func:`letac.sensor.measure.still_footprint`, DN, on the
    frame's grid reduced by :data:`letac.sensor.measure.FOOTPRINT_REDUCTION`).
    """

    path: str
    format: str
    image_shape: tuple[int, int]
    lattice: dict[str, float] | None
    noise: TemporalNoise | None
    materials: dict[str, MaterialFigures]
    examples: dict[str, tuple[NDArray[np.uint8], NDArray[np.float32]]]
    sensors: int
    notes: list[str] = field(default_factory=list)
    footprints: dict[str, NDArray[np.float32]] = field(default_factory=dict)


def _nanmedian(values: Sequence[float]) -> float:
    arr = np.asarray(values, dtype=np.float64)
    arr = arr[np.isfinite(arr)]
    return float(np.median(arr)) if arr.size else math.nan


#: Share cut from each end before the marker shift's mean over frames (:func:`_trimmed_mean`).
SHIFT_TRIM = 0.1


#: Smallest darkening (DN, grey) at the first frame for which the share kept at the slip is taken.
_MIN_DARKENING_DN = 1.0
#: Smallest imprint area (fraction of the view) at the first frame for which the share of it kept
#: at and past the slip is taken.
_MIN_IMPRINT_AREA = 0.005
#: How far past the slip (mm of opening) ``imprint_kept_past_slip`` reads the imprint, and how far
#: from that width a trial's nearest frame may lie for it to count.
IMPRINT_PAST_SLIP_MM = 0.3
_PAST_SLIP_TOLERANCE_MM = 0.1


def _share_of_first(
    by_frame: dict[int, float], value: float, first_ok: Callable[[float], bool]
) -> float | None:
    """``value`` over ``by_frame``'s value at the trial's first measured contact frame (frame
    index -> value); None without frames, a finite ``value``, or a first value ``first_ok``
    accepts."""
    if not by_frame or not math.isfinite(value):
        return None
    first = by_frame[min(by_frame)]
    return value / first if first_ok(first) else None


def _share_kept(grey_change: dict[int, float], change: float) -> float | None:
    """``change`` (the view's grey-level change at some frame) over the change at the trial's
    first measured contact frame (``grey_change``: frame index -> change); None without frames,
    a finite ``change``, or a darkening of at least :data:`_MIN_DARKENING_DN` at the start."""
    return _share_of_first(grey_change, change, lambda first: first <= -_MIN_DARKENING_DN)


def _frame_near_width(trial: RecordedTrial, width_mm: float, frames: Sequence[int]) -> int | None:
    """The one of ``frames`` whose gripper width is nearest ``width_mm`` (None if none)."""
    if not frames or not math.isfinite(width_mm):
        return None
    return min(frames, key=lambda k: abs(float(trial.width_mm[k]) - width_mm))


def _kept_at_slip(grey_change: dict[int, float], trial: RecordedTrial) -> float | None:
    """:func:`_share_kept` at the measured frame nearest the trial's slip width
    (``darkening_kept_at_slip``); None also without a measured slip."""
    at_slip = _frame_near_width(trial, trial.p_slip_mm, list(grey_change))
    return None if at_slip is None else _share_kept(grey_change, grey_change[at_slip])


def _enough_imprint(first_area: float) -> bool:
    """Whether a trial's first contact frame prints enough (:data:`_MIN_IMPRINT_AREA`) for the
    share of it kept later to be taken."""
    return first_area >= _MIN_IMPRINT_AREA


def _frame_past_slip(trial: RecordedTrial, past_mm: float) -> int | None:
    """The trial's frame nearest ``past_mm`` of opening past its slip width, in contact or not;
    None without a measured slip or a frame within :data:`_PAST_SLIP_TOLERANCE_MM` of it."""
    target = trial.p_slip_mm + past_mm
    k = _frame_near_width(trial, target, list(range(trial.n_frames)))
    if k is None or abs(float(trial.width_mm[k]) - target) > _PAST_SLIP_TOLERANCE_MM:
        return None
    return k


def _appearance_anywhere(
    frame: NDArray[np.uint8],
    reference: NDArray[np.float32],
    rest_px: NDArray[np.float64],
    tracked_px: NDArray[np.float64] | None,
    radius: float,
    opts: CompareOptions,
) -> ContactAppearance:
    """A frame's :func:`~letac.sensor.measure.contact_appearance` whether it is in contact or
    not: the markers masked at their rest (``rest_px``) and, where they were tracked in it, at
    their place there (``tracked_px``)."""
    at = [rest_px] if tracked_px is None else [rest_px, tracked_px]
    mask = marker_mask(frame.shape[:2], at, radius)
    return contact_appearance(frame, reference, mask, opts.imprint_threshold_dn)


def _trimmed_mean(values: Sequence[float], trim: float = SHIFT_TRIM) -> float:
    """Mean of the finite ``values`` without the lowest and highest ``trim`` share of them (NaN
    if none). The marker shift's frames come in two kinds, with and without a load, several
    times apart; their median falls in the gap between the two and jumps with the mix of a
    sample, where this mean moves in proportion to it (module docstring)."""
    arr = np.sort(np.asarray(values, dtype=np.float64))
    arr = arr[np.isfinite(arr)]
    if not arr.size:
        return math.nan
    cut = int(trim * arr.size)
    return float(np.mean(arr[cut : arr.size - cut]))


def sample_by_load(trials: Sequence[RecordedTrial], limit: int) -> list[RecordedTrial]:
    """At most ``limit`` of a material's ``trials`` that keep its share of trials without a load:
    that share of them evenly spread over the unloaded trials, the rest over the loaded ones
    (:func:`letac.sensor.recording.sample_evenly` on each), in recording order. The marker shift
    of the two kinds differs several times over, so a plain even spread over a recording whose
    unloaded trials come in runs (the authors' 3D_printing_3, soft_rubber_2) moves the median
    with the cap: on the dev folder the gel's from 0.53 (12 trials) to 0.96 (20) and 0.48 px (40).
    Trials whose load is unknown are spread as one kind."""
    if len(trials) <= limit or any(t.loaded is None for t in trials):
        return sample_evenly(trials, limit)
    unloaded = [t for t in trials if not t.loaded]
    loaded = [t for t in trials if t.loaded]
    n_unloaded = min(round(limit * len(unloaded) / len(trials)), len(unloaded))
    chosen: set[RecordedTrial] = set()
    if n_unloaded:
        chosen.update(sample_evenly(unloaded, n_unloaded))
    if limit - n_unloaded > 0 and loaded:
        chosen.update(sample_evenly(loaded, limit - n_unloaded))
    return [t for t in trials if t in chosen]


def _load_figures(trials: Sequence[RecordedTrial]) -> tuple[float, float, float]:
    """(no-load share, median offset norm of the loaded trials in mm, slope of the measured slip
    width on the offset norm in mm/mm; NaN where undefined) over the ``trials`` whose offsets
    are known."""
    known = [t for t in trials if t.loaded is not None]  # a store may not record the offsets
    if not known:
        return math.nan, math.nan, math.nan
    r = np.array([t.load_r_mm for t in known], dtype=np.float64)
    loaded = np.array([t.loaded for t in known], dtype=bool)
    share = float(np.mean(~loaded))
    median = float(np.median(r[loaded])) if loaded.any() else math.nan
    slip = np.array([t.p_slip_mm for t in known], dtype=np.float64)
    ok = np.isfinite(slip)
    slope = math.nan
    if ok.sum() >= 3 and float(np.ptp(r[ok])) > 0.0:
        slope = float(np.polyfit(r[ok], slip[ok], 1)[0])
    return share, median, slope


def _placement(
    rows: Sequence[tuple[float, float, float, float]],
) -> tuple[tuple[float, float], tuple[float, float]]:
    """((rest x, travel x), (rest y, travel y)) of the imprint centroid against the leader's
    offsets (module docstring): rows (offset x mm, offset y mm, centroid dx px, dy px), a
    least-squares line per axis; NaN where fewer than 3 rows have known offsets or an axis's
    offsets do not vary."""
    a = np.array([r for r in rows if all(math.isfinite(v) for v in r)], dtype=np.float64).reshape(-1, 4)
    out: list[tuple[float, float]] = []
    for axis in (0, 1):
        if a.shape[0] < 3 or float(np.ptp(a[:, axis])) <= 0.0:
            out.append((math.nan, math.nan))
            continue
        slope, rest = np.polyfit(a[:, axis], a[:, 2 + axis], 1)
        out.append((float(rest), float(slope)))
    return out[0], out[1]


def _lattice_summary(lattices: Sequence[MarkerLattice]) -> dict[str, float]:
    keys = (
        "n_markers",
        "cols",
        "rows",
        "spacing_x_px",
        "spacing_y_px",
        "orientation_deg",
        "dot_w_px",
        "dot_h_px",
    )
    out = {k: _nanmedian([float(getattr(lat, k)) for lat in lattices]) for k in keys}
    rgb = np.median(np.array([lat.dot_rgb for lat in lattices], dtype=np.float64), axis=0)
    out.update(dot_r_dn=float(rgb[0]), dot_g_dn=float(rgb[1]), dot_b_dn=float(rgb[2]))
    return out


Progress = Callable[[str], None]


def measure_recording(
    recording: SensorRecording, options: CompareOptions | None = None, progress: Progress | None = None
) -> SideMeasurement:
    """Take every figure of :class:`SideMeasurement` on ``recording`` (see the module docstring).

    ``progress`` (optional) is called with a short message as each material starts.
    """
    opts = options or CompareOptions()
    say = progress or (lambda _msg: None)
    notes: list[str] = []
    n_max = opts.max_trials_per_material
    # --- references, lattice and noise from the no-contact trials, per sensor
    by_key: dict[str, list[RecordedTrial]] = {}
    for t in recording.trials:
        if t.no_contact:
            by_key.setdefault(t.sensor_key, []).append(t)
    references: dict[str, NDArray[np.float32]] = {}
    lattices: dict[str, MarkerLattice] = {}
    trackers: dict[str, MarkerTracker] = {}
    static: list[NDArray[np.uint8]] = []
    example_empty: tuple[NDArray[np.uint8], NDArray[np.float32]] | None = None
    say("no-contact frames")
    for key in sorted(by_key):
        stacks = [recording.frames(t.trial_id) for t in sample_evenly(by_key[key], n_max)]
        static.extend(stacks)
        ref = mean_frame(stacks)
        references[key] = ref
        try:
            lattices[key] = marker_lattice(ref, opts.marker)
            trackers[key] = reference_tracker(ref, opts.marker)
        except InputError as exc:
            notes.append(f"sensor {key}: no marker lattice in the no-contact reference ({exc})")
        if example_empty is None:
            example_empty = (stacks[0][-1], ref)
    noise: TemporalNoise | None = None
    if not references:
        notes.append("no no-contact trials: no reference, so no lattice, noise or contact figures")
    else:
        try:
            noise = temporal_noise(static)
        except InputError as exc:
            notes.append(f"temporal noise: {exc}")
    lattice = _lattice_summary(list(lattices.values())) if lattices else None
    # --- contact figures per material
    materials: dict[str, MaterialFigures] = {}
    examples: dict[str, tuple[NDArray[np.uint8], NDArray[np.float32]]] = {}
    footprints: dict[str, NDArray[np.float32]] = {}
    # each sensor's dot size and its reference with the dots closed, once (the footprints and
    # the load response's still views are taken against it)
    dot_px = {key: math.ceil(2.0 * lattice.dot_radius_px) for key, lattice in lattices.items()}
    closed = {key: dots_closed(references[key], dot_px[key]) for key in lattices}
    if example_empty is not None:
        examples[NO_CONTACT] = example_empty
    by_material: dict[str, list[RecordedTrial]] = {}
    for t in recording.trials:
        if not t.no_contact:
            by_material.setdefault(canonical_material(t.material), []).append(t)
    for name in sorted(by_material):
        trials = by_material[name]
        say(f"{name}: {min(len(trials), n_max)} of {len(trials)} trials")
        fig = MaterialFigures(trials=len(trials))
        windows = [squeeze_window(t.width_mm, t.p_slip_mm, opts.still_tolerance_mm) for t in trials]
        fig.margin_mm = _nanmedian([w.margin_mm for w in windows])
        fig.trials_with_slip = sum(1 for w in windows if math.isfinite(w.margin_mm))
        fig.n_frames = _nanmedian([w.n_frames for w in windows])
        fig.still_frames = _nanmedian([w.still_frames for w in windows])
        fig.start_width_mm, fig.start_width_spread_mm = _start_widths(trials)
        fig.no_load_fraction, fig.offset_r_median_mm, fig.slip_width_slope_mm_per_mm = _load_figures(trials)
        shifts: list[float] = []
        by_load: dict[bool, list[float]] = {False: [], True: []}
        areas: list[float] = []
        areas_by_load: dict[bool, list[float]] = {False: [], True: []}
        bright: list[tuple[float, float, float]] = []
        offsets: list[float] = []
        elong: list[float] = []
        slopes: dict[bool, list[NDArray[np.float64]]] = {False: [], True: []}
        contrasts: dict[bool, list[NDArray[np.float64]]] = {False: [], True: []}
        where: list[tuple[float, str, int]] = []
        kept: list[float] = []
        kept_end: list[float] = []
        imprint_kept: list[float] = []
        imprint_kept_past: list[float] = []
        placed: list[tuple[int, tuple[float, float, float, float]]] = []  # (trial's position, row)
        views: list[NDArray[np.float32]] = []
        still = {t.trial_id: w.still_frames for t, w in zip(trials, windows, strict=True)}
        # the shading slopes and contrast come from the unloaded trials where there are any: they
        # go first, and a loaded trial then only fits its first disc (for the placement)
        in_order = sample_by_load(trials, n_max)
        position = {t.trial_id: i for i, t in enumerate(in_order)}
        for t in sorted(in_order, key=lambda t: t.loaded is not False):
            reference = references.get(t.sensor_key)
            lat = lattices.get(t.sensor_key)
            tracker = trackers.get(t.sensor_key)
            if reference is None or lat is None or tracker is None:
                fig.skipped_no_reference += 1
                continue
            frames = recording.frames(t.trial_id)
            ref_px, pos, valid, ok = track_markers(tracker, frames)
            fig.trials_measured += 1
            radius = lat.dot_radius_px + opts.marker_mask_margin_px
            key = t.sensor_key
            views.append(still_footprint(frames[: max(still[t.trial_id], 1)], closed[key], dot_px[key]))
            grey_change: dict[int, float] = {}
            area_by_frame: dict[int, float] = {}
            first_centroid: tuple[float, float] | None = None
            for k in range(frames.shape[0]):
                if not t.in_contact[k]:
                    continue
                if not ok[k]:
                    fig.frames_lost += 1
                    continue
                d = pos[k, valid[k]] - ref_px[valid[k]]
                shifts.append(float(np.median(np.hypot(d[:, 0], d[:, 1]))))
                if t.loaded is not None:
                    by_load[t.loaded].append(shifts[-1])
                mask = marker_mask(recording.image_shape, [ref_px, pos[k]], radius)
                look = contact_appearance(frames[k], reference, mask, opts.imprint_threshold_dn)
                areas.append(look.area_fraction)
                if t.loaded is not None:
                    areas_by_load[t.loaded].append(look.area_fraction)
                bright.append(look.brightness_change_dn)
                grey_change[k] = float(np.dot(LUMA_WEIGHTS, look.brightness_change_dn))
                area_by_frame[k] = look.area_fraction
                shape = imprint_shape(look.excess_dn)
                fitted_unloaded = bool(slopes[True]) and bool(contrasts[True])
                wanted = first_centroid is None or t.loaded is False or not fitted_unloaded
                disc = imprint_disc(frames[k], reference, look, mask) if wanted else None
                if disc is not None:
                    slopes[t.loaded is False].append(disc.slopes_dn_per_px)
                    contrasts[t.loaded is False].append(disc.contrast_dn)
                    if first_centroid is None:
                        first_centroid = (disc.centroid_dx_px, disc.centroid_dy_px)
                offsets.append(shape.centroid_offset_px)
                elong.append(shape.elongation)
                where.append((look.area_fraction, t.trial_id, k))
                fig.frames_measured += 1
            if first_centroid is not None:
                placed.append((position[t.trial_id], (*t.offset_mm, *first_centroid)))
            kept_here = _kept_at_slip(grey_change, t)
            if kept_here is not None:
                kept.append(kept_here)
            for past_mm, into in ((0.0, imprint_kept), (IMPRINT_PAST_SLIP_MM, imprint_kept_past)):
                k_past = _frame_past_slip(t, past_mm)
                if k_past is None:
                    continue
                area = area_by_frame.get(k_past)
                if area is None:  # out of contact or lost: read it all the same
                    area = _appearance_anywhere(
                        frames[k_past], reference, ref_px, pos[k_past] if ok[k_past] else None, radius, opts
                    ).area_fraction
                share = _share_of_first(area_by_frame, area, _enough_imprint)
                if share is not None:
                    into.append(share)
            last = frames.shape[0] - 1
            if last in grey_change:
                last_change = grey_change[last]
            else:
                look = _appearance_anywhere(
                    frames[last], reference, ref_px, pos[last] if ok[last] else None, radius, opts
                )
                last_change = float(np.dot(LUMA_WEIGHTS, look.brightness_change_dn))
            kept_end_here = _share_kept(grey_change, last_change)
            if kept_end_here is not None:
                kept_end.append(kept_end_here)
        if fig.skipped_no_reference:
            notes.append(
                f"{name}: {fig.skipped_no_reference} trials skipped, their sensor has no no-contact recording"
            )
        fig.marker_shift_px = _trimmed_mean(shifts)
        fig.marker_shift_no_load_px = _trimmed_mean(by_load[False])
        fig.marker_shift_loaded_px = _trimmed_mean(by_load[True])
        fig.darkening_kept_at_slip = _nanmedian(kept)
        fig.darkening_kept_at_end = _nanmedian(kept_end)
        fig.imprint_kept_at_slip = _nanmedian(imprint_kept)
        fig.imprint_kept_past_slip = _nanmedian(imprint_kept_past)
        fig.imprint_area_fraction = _nanmedian(areas)
        fig.load_response_dn_per_mm, fig.imprint_area_load_correlation = _load_response(
            recording, trials, still, closed, dot_px
        )
        fig.imprint_area_no_load = _nanmedian(areas_by_load[False])
        fig.imprint_area_loaded = _nanmedian(areas_by_load[True])
        if bright:
            b = np.median(np.array(bright), axis=0)
            fig.brightness_change_dn = (float(b[0]), float(b[1]), float(b[2]))
        fig.centroid_offset_px = _nanmedian(offsets)
        fig.elongation = _nanmedian(elong)
        along_x, along_y = _placement([row for _, row in sorted(placed)])  # in recording order
        fig.imprint_rest_x_px, fig.imprint_travel_x_px_per_mm = along_x
        fig.imprint_rest_y_px, fig.imprint_travel_y_px_per_mm = along_y
        # the flattened dome is cleanest without a load; all frames where no trial says so
        fitted = slopes[True] or slopes[False]
        if fitted:
            fig.shading_dn_per_px = tuple(float(v) for v in np.median(np.stack(fitted), axis=0).reshape(-1))
        pressed = contrasts[True] or contrasts[False]
        if pressed:
            c = np.median(np.stack(pressed), axis=0)
            fig.imprint_contrast_dn = (float(c[0]), float(c[1]), float(c[2]))
        materials[name] = fig
        if views:
            footprints[name] = np.mean(np.stack(views), axis=0).astype(np.float32)
        if where:
            where.sort()
            _, trial_id, k = where[len(where) // 2]
            key = next(t.sensor_key for t in trials if t.trial_id == trial_id)
            examples[name] = (recording.frames(trial_id)[k], references[key])
    return SideMeasurement(
        path=str(recording.path),
        format=recording.format,
        image_shape=(int(recording.image_shape[0]), int(recording.image_shape[1])),
        lattice=lattice,
        noise=noise,
        materials=materials,
        examples=examples,
        sensors=len(references),
        notes=notes,
        footprints=footprints,
    )


def deviation(real: float, sim: float, floor: float) -> float:
    """max(r, 1 / r) of r = sim / real after raising magnitudes below ``floor`` to it (see the
    module docstring); 1 when both are within the floor, inf for opposite signs, NaN when a value
    is not finite."""
    if not (math.isfinite(real) and math.isfinite(sim)):
        return math.nan
    a, b = real, sim
    if abs(a) < floor and abs(b) < floor:
        return 1.0
    if abs(a) < floor:
        a = math.copysign(floor, b)
    if abs(b) < floor:
        b = math.copysign(floor, a)
    if floor <= 0.0 and (a == 0.0 or b == 0.0):
        return 1.0 if a == b else math.inf
    r = b / a
    if r <= 0.0:
        return math.inf
    return max(r, 1.0 / r)


@dataclass(frozen=True)
class FigureRow:
    """One compared figure: ``name`` (e.g. ``marker_shift_px``), ``material`` (None for sensor-wide
    figures), ``unit``, the two values, ``ratio`` sim / real (None where undefined), ``deviation``
    (see :func:`deviation`), ``floor``, ``in_worst_ratio`` and ``reason`` (why a figure is left out
    or undefined; '' otherwise)."""

    name: str
    material: str | None
    unit: str
    real: float
    sim: float
    floor: float
    in_worst_ratio: bool
    reason: str = ""

    @property
    def ratio(self) -> float | None:
        """sim / real, None where either is not finite or real is 0."""
        if not (math.isfinite(self.real) and math.isfinite(self.sim)) or self.real == 0.0:
            return None
        return self.sim / self.real

    @property
    def deviation(self) -> float:
        """max(r, 1 / r) with the floor rule (NaN when undefined)."""
        return deviation(self.real, self.sim, self.floor)

    @property
    def label(self) -> str:
        """``material.name`` or ``name``."""
        return f"{self.material}.{self.name}" if self.material else self.name


def _json_number(x: float | None) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return float(x)


@dataclass
class FidelityReport:
    """All compared figures of a real and a simulated side, and the worst deviation."""

    real: SideMeasurement
    sim: SideMeasurement
    rows: list[FigureRow]
    materials: list[MaterialPair]

    def entering(self) -> list[FigureRow]:
        """Rows in the worst ratio that are defined on both sides."""
        return [r for r in self.rows if r.in_worst_ratio and not math.isnan(r.deviation)]

    @property
    def worst(self) -> FigureRow | None:
        """The row with the largest deviation among :meth:`entering` (None when none)."""
        rows = self.entering()
        return max(rows, key=lambda r: r.deviation) if rows else None

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict: sides, material table, every figure, ``worst_ratio`` (null when no
        figure is defined on both sides, or when the worst is infinite: ``worst_ratio_note``)."""
        worst = self.worst
        worst_value = worst.deviation if worst is not None else math.nan
        note = ""
        if worst is None:
            note = "no figure is defined on both sides"
        elif math.isinf(worst_value):
            note = f"{worst.label} has opposite signs on the two sides (infinite deviation)"

        def side(m: SideMeasurement) -> dict[str, Any]:
            counts = {
                name: {
                    "trials": f.trials,
                    "trials_measured": f.trials_measured,
                    "frames_measured": f.frames_measured,
                    "frames_lost": f.frames_lost,
                    "skipped_no_reference": f.skipped_no_reference,
                    "trials_with_slip": f.trials_with_slip,
                }
                for name, f in m.materials.items()
            }
            return {
                "path": m.path,
                "format": m.format,
                "image_shape": list(m.image_shape),
                "sensors": m.sensors,
                "noise_pairs": m.noise.n_pairs if m.noise else 0,
                "counts": counts,
                "notes": list(m.notes),
            }

        return {
            "real": side(self.real),
            "sim": side(self.sim),
            "materials": [{"name": p.name, "real": p.real, "sim": p.sim} for p in self.materials],
            "figures": [
                {
                    "name": r.name,
                    "material": r.material,
                    "unit": r.unit,
                    "real": _json_number(r.real),
                    "sim": _json_number(r.sim),
                    "ratio": _json_number(r.ratio),
                    "deviation": _json_number(r.deviation),
                    "floor": r.floor,
                    "in_worst_ratio": r.in_worst_ratio,
                    "reason": r.reason,
                }
                for r in self.rows
            ],
            "figures_in_worst_ratio": [r.label for r in self.entering()],
            "worst_ratio": _json_number(worst_value),
            "worst_figure": worst.label if worst is not None else None,
            "worst_ratio_note": note,
        }


# (name, unit, floor, enters the worst ratio, reason when left out)
_LATTICE_FIGURES: tuple[tuple[str, str, float, bool, str], ...] = (
    ("cols", "count", 1.0, True, ""),
    ("rows", "count", 1.0, True, ""),
    ("spacing_x_px", "px", 0.1, True, ""),
    ("spacing_y_px", "px", 0.1, True, ""),
    ("dot_w_px", "px", 0.5, True, ""),
    ("dot_h_px", "px", 0.5, True, ""),
    ("n_markers", "count", 1.0, False, "cols x rows already enter"),
    ("orientation_deg", "deg", 0.5, False, "an angle near 0: compare the difference, not the ratio"),
    ("dot_r_dn", "DN", 1.0, False, "dot colour is not a figure of the issue's table"),
    ("dot_g_dn", "DN", 1.0, False, "dot colour is not a figure of the issue's table"),
    ("dot_b_dn", "DN", 1.0, False, "dot colour is not a figure of the issue's table"),
)
_MATERIAL_FIGURES: tuple[tuple[str, str, float], ...] = (
    ("marker_shift_px", "px", 0.05),
    ("imprint_area_fraction", "fraction", 0.001),
    ("brightness_change_r_dn", "DN", 1.0),
    ("brightness_change_g_dn", "DN", 1.0),
    ("brightness_change_b_dn", "DN", 1.0),
    ("imprint_centroid_offset_px", "px", 2.0),
    ("imprint_elongation", "ratio", 0.0),
    ("squeeze_margin_mm", "mm", 0.05),
    ("squeeze_frames", "count", 1.0),
    ("squeeze_still_frames", "count", 0.5),
)


#: The colour response to surface slope (:attr:`letac.sensor.measure.ImprintDisc.slopes_dn_per_px`),
#: per channel along x and y, and the imprint's contrast per channel, reported beside the table
#: (signed: a ratio says little of a slope or of a small colour difference).
_SHADING_FIGURES = tuple(f"shading_{c}_{axis}_dn_per_px" for c in "rgb" for axis in "xy")
_CONTRAST_FIGURES = tuple(f"imprint_contrast_{c}_dn" for c in "rgb")


def _material_value(fig: MaterialFigures, name: str) -> float:
    values = {
        "marker_shift_px": fig.marker_shift_px,
        "imprint_area_fraction": fig.imprint_area_fraction,
        "brightness_change_r_dn": fig.brightness_change_dn[0],
        "brightness_change_g_dn": fig.brightness_change_dn[1],
        "brightness_change_b_dn": fig.brightness_change_dn[2],
        "imprint_centroid_offset_px": fig.centroid_offset_px,
        "imprint_elongation": fig.elongation,
        "squeeze_margin_mm": fig.margin_mm,
        "squeeze_frames": fig.n_frames,
        "squeeze_still_frames": fig.still_frames,
    }
    return float(values[name])


_LOAD_REASON = "the protocol's load, reported beside the squeeze window"
_PLACEMENT_REASON = "where the rig places the block (a signed position or travel), reported"
_START_REASON = "the gripper width the trials start at (an absolute width), reported"
#: Material figures reported beside the table, not in the worst ratio (module docstring): name,
#: unit, floor, why (the protocol's load, and how the contact fades towards the slip).
_REPORTED_FIGURES = (
    ("no_load_fraction", "-", 0.02, _LOAD_REASON),
    ("marker_shift_no_load_px", "px", 0.05, _LOAD_REASON),
    ("marker_shift_loaded_px", "px", 0.05, _LOAD_REASON),
    ("imprint_area_no_load", "fraction", 0.001, _LOAD_REASON),
    ("imprint_area_loaded", "fraction", 0.001, _LOAD_REASON),
    ("load_response_dn_per_mm", "DN/mm", 0.01, _LOAD_REASON),
    ("imprint_area_load_correlation", "-", 0.05, _LOAD_REASON),
    ("offset_r_median_mm", "mm", 0.1, _LOAD_REASON),
    ("slip_width_slope_mm_per_mm", "mm/mm", 0.005, _LOAD_REASON),
    ("darkening_kept_at_slip", "-", 0.05, "how the contact fades towards the slip, reported"),
    ("darkening_kept_at_end", "-", 0.05, "how the contact fades past the slip, reported"),
    ("imprint_kept_at_slip", "-", 0.05, "how the contact fades towards the slip, reported"),
    ("imprint_kept_past_slip", "-", 0.05, "how the contact fades past the slip, reported"),
    ("start_width_mm", "mm", 0.05, _START_REASON),
    ("start_width_spread_mm", "mm", 0.05, _START_REASON),
    ("imprint_rest_x_px", "px", 2.0, _PLACEMENT_REASON),
    ("imprint_rest_y_px", "px", 2.0, _PLACEMENT_REASON),
    ("imprint_travel_x_px_per_mm", "px/mm", 0.5, _PLACEMENT_REASON),
    ("imprint_travel_y_px_per_mm", "px/mm", 0.5, _PLACEMENT_REASON),
)


#: At most this many loaded trials per material enter the load response (evenly sampled).
LOAD_RESPONSE_TRIALS = 60


def _load_response(
    recording: SensorRecording,
    trials: Sequence[RecordedTrial],
    still: dict[str, int],
    closed: dict[str, NDArray[np.float32]],
    dot_px: dict[str, int],
) -> tuple[float, float]:
    """``load_response_dn_per_mm`` and ``imprint_area_load_correlation`` of one material (module
    docstring) over up to ``LOAD_RESPONSE_TRIALS`` of its loaded trials with a known offset and a
    reference with a lattice, each against its own sensor's reference with the dots closed
    (``closed``, the dot size ``dot_px``, per sensor), from its first ``still`` frames (per trial
    id), within each block (the trials' object names)."""
    usable = [t for t in trials if t.loaded and math.isfinite(t.load_r_mm) and t.sensor_key in closed]
    views: list[NDArray[np.float32]] = []
    areas: list[float] = []
    loads: list[float] = []
    blocks: list[str] = []
    for t in sample_evenly(usable, LOAD_RESPONSE_TRIALS):
        key = t.sensor_key
        frames = recording.frames(t.trial_id, count=max(still[t.trial_id], 1))
        views.append(still_difference(frames, closed[key], dot_px[key]))
        areas.append(still_imprint_area(frames, closed[key], dot_px[key]))
        loads.append(t.load_r_mm)
        blocks.append(t.object_name)
    return (
        load_response_dn_per_mm(views, loads, groups=blocks),
        within_group_correlation(areas, loads, blocks),
    )


def _start_widths(trials: Sequence[RecordedTrial]) -> tuple[float, float]:
    """The median gripper width (mm) at the first frame of ``trials`` and its spread, the 90th
    minus the 10th percentile (mm): the authors' rig starts every trial of a block at one width
    (spread 0), a rig that starts a drawn margin before slip at widths that follow the load."""
    first = np.array([float(t.width_mm[0]) for t in trials if t.width_mm.size], dtype=np.float64)
    first = first[np.isfinite(first)]
    if first.size == 0:
        return math.nan, math.nan
    p10, p50, p90 = np.percentile(first, [10.0, 50.0, 90.0])
    return float(p50), float(p90 - p10)


def _undefined_reason(real: float, sim: float) -> str:
    sides = [s for s, v in (("real", real), ("sim", sim)) if not math.isfinite(v)]
    return f"not measurable on the {' and '.join(sides)} side" if sides else ""


#: The largest shift (px) :func:`footprint_shift` searches: the blocks' contact centres range over
#: about 2 mm (30 px) in the authors' recordings.
FOOTPRINT_MAX_SHIFT_PX = 40.0
_FOOTPRINT_REASON = "where the contact shows, the simulated footprint against the real one, reported"


def footprint_shift(real: SideMeasurement, sim: SideMeasurement, material: str) -> FootprintShift:
    """How far (px) ``sim``'s footprint of ``material`` must move to lie on ``real``'s
    (:func:`letac.sensor.measure.footprint_shift_px`, up to ``FOOTPRINT_MAX_SHIFT_PX``); NaN
    where a side has none or the two frame sizes differ."""
    a, b = real.footprints.get(material), sim.footprints.get(material)
    if a is None or b is None or a.shape != b.shape:
        return FootprintShift(math.nan, math.nan, math.nan)
    return footprint_shift_px(a, b, FOOTPRINT_MAX_SHIFT_PX)


def compare_sides(
    real: SideMeasurement, sim: SideMeasurement, table: Sequence[MaterialPair] = MATERIAL_TABLE
) -> FidelityReport:
    """Pair the figures of two sides (materials through ``table``) into a :class:`FidelityReport`."""
    rows: list[FigureRow] = []

    def add(
        name: str, material: str | None, unit: str, a: float, b: float, floor: float, enters: bool, why: str
    ) -> None:
        reason = why or _undefined_reason(a, b)
        rows.append(FigureRow(name, material, unit, float(a), float(b), floor, enters, reason))

    rows.append(FigureRow("frame_height_px", None, "px", real.image_shape[0], sim.image_shape[0], 1.0, True))
    rows.append(FigureRow("frame_width_px", None, "px", real.image_shape[1], sim.image_shape[1], 1.0, True))
    for name, unit, floor, enters, why in _LATTICE_FIGURES:
        a = real.lattice[name] if real.lattice else math.nan
        b = sim.lattice[name] if sim.lattice else math.nan
        add(f"lattice_{name}", None, unit, a, b, floor, enters, why)
    for i, ch in enumerate("rgb"):
        a = real.noise.diff_std_dn[i] if real.noise else math.nan
        b = sim.noise.diff_std_dn[i] if sim.noise else math.nan
        add(f"noise_diff_std_{ch}_dn", None, "DN", a, b, 0.05, True, "")
    for i, ch in enumerate("rgb"):
        a = real.noise.frame_std_dn[i] if real.noise else math.nan
        b = sim.noise.frame_std_dn[i] if sim.noise else math.nan
        add(
            f"noise_frame_std_{ch}_dn", None, "DN", a, b, 0.05, False, "the diff std / sqrt 2: already enters"
        )
    names = [p.name for p in table if p.name != NO_CONTACT]
    names += sorted((set(real.materials) | set(sim.materials)) - set(names))
    used: list[MaterialPair] = []
    for mat in names:
        fa, fb = real.materials.get(mat), sim.materials.get(mat)
        if fa is None and fb is None:
            continue
        pair = next((p for p in table if p.name == mat), MaterialPair(mat, mat, mat))
        used.append(pair)
        for name, unit, floor in _MATERIAL_FIGURES:
            a = _material_value(fa, name) if fa else math.nan
            b = _material_value(fb, name) if fb else math.nan
            why = ""
            if fa is None or fb is None:
                why = f"no {mat} trials on the {'real' if fa is None else 'sim'} side"
            add(name, mat, unit, a, b, floor, True, why)
        for name, unit, floor, reason in _REPORTED_FIGURES:
            a = float(getattr(fa, name)) if fa else math.nan
            b = float(getattr(fb, name)) if fb else math.nan
            add(name, mat, unit, a, b, floor, False, why or reason)
        shift = footprint_shift(real, sim, mat)
        add("footprint_offset_x_px", mat, "px", 0.0, -shift.dx_px, 2.0, False, why or _FOOTPRINT_REASON)
        add("footprint_offset_y_px", mat, "px", 0.0, -shift.dy_px, 2.0, False, why or _FOOTPRINT_REASON)
        add("footprint_match", mat, "-", 1.0, shift.match, 0.05, False, why or _FOOTPRINT_REASON)
        for i, key in enumerate(_SHADING_FIGURES):
            a = fa.shading_dn_per_px[i] if fa else math.nan
            b = fb.shading_dn_per_px[i] if fb else math.nan
            add(
                key,
                mat,
                "DN/px",
                a,
                b,
                0.02,
                False,
                why or "a signed slope of the colour response, side by side",
            )
        for i, key in enumerate(_CONTRAST_FIGURES):
            a = fa.imprint_contrast_dn[i] if fa else math.nan
            b = fb.imprint_contrast_dn[i] if fb else math.nan
            add(key, mat, "DN", a, b, 1.0, False, why or "the pressed coating's own colour, side by side")
    return FidelityReport(real=real, sim=sim, rows=rows, materials=used)


# ---------------------------------------------------------------------------------------- montage
_DIFF_GAIN = 4.0


def _difference_image(frame: NDArray[np.uint8], reference: NDArray[np.float32]) -> NDArray[np.uint8]:
    """|frame - reference| per channel times 4 (so 5 DN shows as 20 grey levels), with the
    frame-wide per-channel offset removed as for the imprint."""
    diff = frame.astype(np.float32) - reference
    diff -= np.median(diff.reshape(-1, 3), axis=0)[None, None, :]
    return np.clip(np.abs(diff) * _DIFF_GAIN, 0, 255).astype(np.uint8)


def _tile(image: NDArray[np.uint8] | None, size: tuple[int, int], text: str) -> NDArray[np.uint8]:
    h, w = size
    tile = np.full((h + 18, w, 3), 32, dtype=np.uint8)
    if image is not None:
        ih, iw = image.shape[:2]
        tile[18 : 18 + ih, :iw] = image
    else:
        cv2.putText(
            tile, "none", (6, 18 + h // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (200, 200, 200), 1, cv2.LINE_AA
        )
    cv2.putText(tile, text[:40], (3, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (235, 235, 235), 1, cv2.LINE_AA)
    return tile


def _footprint_image(
    footprint: NDArray[np.float32] | None, scale: float, size: tuple[int, int]
) -> NDArray[np.uint8] | None:
    """A footprint (:func:`letac.sensor.measure.still_footprint`) drawn grey at the frame's
    ``size`` (height, width), ``scale`` DN white: both sides of a material share one scale."""
    if footprint is None or not scale > 0.0:
        return None
    grey = np.clip(footprint * (255.0 / scale), 0, 255).astype(np.uint8)
    grey = cv2.resize(grey, (size[1], size[0]), interpolation=cv2.INTER_LINEAR)
    return np.repeat(grey[:, :, None], 3, axis=2)


def fidelity_montage(report: FidelityReport) -> NDArray[np.uint8]:
    """Side-by-side picture (uint8 RGB): one column per material (no contact first), rows real
    frame, simulated frame, each one's difference from its no-contact reference (x4), and each
    side's footprint (grey, one scale per material: the 99th percentile of the real one), with
    the shift that lays the simulated one on the real one. Tiles keep each side's native size
    (padded), so a frame-size mismatch shows."""
    columns = [NO_CONTACT] + [p.name for p in report.materials if p.name != NO_CONTACT]
    h = max(report.real.image_shape[0], report.sim.image_shape[0])
    w = max(report.real.image_shape[1], report.sim.image_shape[1])
    grid: list[NDArray[np.uint8]] = []
    for name in columns:
        cells: list[NDArray[np.uint8]] = []
        for side, label in ((report.real, "real"), (report.sim, "sim")):
            ex = side.examples.get(name)
            cells.append(_tile(ex[0] if ex else None, (h, w), f"{label} {name}"))
        for side, label in ((report.real, "real"), (report.sim, "sim")):
            ex = side.examples.get(name)
            diff = _difference_image(ex[0], ex[1]) if ex else None
            cells.append(_tile(diff, (h, w), f"{label} |diff| x4"))
        ref_print = report.real.footprints.get(name)
        scale = float(np.percentile(ref_print, 99)) if ref_print is not None else 0.0
        shift = footprint_shift(report.real, report.sim, name)
        for side, label in ((report.real, "real footprint"), (report.sim, "sim footprint")):
            image = _footprint_image(side.footprints.get(name), scale, side.image_shape)
            if side is report.sim and math.isfinite(shift.match):
                label = f"sim footprint, off {-shift.dx_px:+.0f}, {-shift.dy_px:+.0f} px"
            cells.append(_tile(image, (h, w), label))
        grid.append(np.vstack(cells))
    gap = np.full((grid[0].shape[0], 4, 3), 0, dtype=np.uint8)
    parts: list[NDArray[np.uint8]] = []
    for col in grid:
        parts.extend([col, gap])
    return np.hstack(parts[:-1])
