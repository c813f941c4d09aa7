"""Measurements of a GelSight-type sensor's appearance on uint8 RGB frames (numpy + OpenCV).

Every function here works on plain arrays, so the same figures can be taken on real recordings
and on simulated ones, and reused for fitting a renderer to a sensor (calibration). Frames are
(H, W, 3) uint8 RGB; sequences (T, H, W, 3). A *reference* is the sensor's no-contact view,
normally the mean of a few no-contact frames (:func:`mean_frame`), as float32 (H, W, 3) in DN
(digital numbers, the 0-255 grey levels of the 8-bit image). Positions are pixels, x right and
y down, as in :mod:`letac.tactile.markers` whose detector and tracker these functions use.

The figures (one function each):

* :func:`frame_size` - (height, width) px.
* :func:`marker_lattice` - marker count, columns x rows, spacing along x and y, dot size, dot
  colour, grid orientation.
* :func:`temporal_noise` - per-channel std of the difference of consecutive frames of a static
  scene (DN), and the per-frame noise that implies (that std / sqrt 2).
* :func:`marker_shift_px` - per-frame median displacement of the markers from the reference.
* :func:`imprint_map` / :func:`imprint_area_fraction` - pixels whose grey level differs from the
  reference by more than a threshold after removing the frame-wide offset, markers masked.
* :func:`brightness_change_dn` - per-channel mean change against the reference, markers masked.
  (:func:`contact_appearance` gives these three in one pass.)
* :func:`imprint_shape` - centroid offset of the imprint from the pad centre and its elongation.
* :func:`imprint_disc` - the imprint's disc: where it lies, its contrast with the view beyond
  it, and how each channel changes across it, the 3 x 2 slope (DN per px along x and y) of the
  frame's difference from the reference over the inside of the disc. A domed pad flattened by a
  block shows its own slopes, which grow linearly from the disc's centre, so this is the
  sensor's colour response to surface slope up to the dome's curvature.
* :func:`squeeze_window` - a trial's start margin before slip (mm), frame count, still frames.
* :func:`load_response_dn_per_mm` - how strongly the still frames' appearance (markers closed,
  :func:`dots_closed`; :func:`still_difference`) follows the trials' load: the mean |per-pixel
  slope| on the offset, less its chance level, within each block where a material has several.
* :func:`still_imprint_area` / :func:`within_group_correlation` - the still view's imprint area
  (markers closed) and how it goes with the load within each block: whether what a block
  prints at its start width grows with the load it carries.
* :func:`still_footprint` / :func:`footprint_shift_px` - where a contact shows whatever its
  colour (the still view's |change| per pixel, markers closed), and the shift that lays one
  recording's mean footprint on another's (how far a simulated rig places a block from where a
  real one does).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.errors import InputError
from letac.tactile.markers import (
    MarkerConfig,
    MarkerTracker,
    check_image,
    darkness_map,
    detect_markers,
    fit_grid,
    structuring_square,
)

__all__ = [
    "IMPRINT_THRESHOLD_DN",
    "LUMA_WEIGHTS",
    "ContactAppearance",
    "FootprintShift",
    "ImprintDisc",
    "ImprintShape",
    "MarkerLattice",
    "SqueezeWindow",
    "TemporalNoise",
    "brightness_change_dn",
    "contact_appearance",
    "dots_closed",
    "footprint_shift_px",
    "frame_size",
    "imprint_area_fraction",
    "imprint_disc",
    "imprint_map",
    "imprint_shape",
    "load_response_dn_per_mm",
    "marker_lattice",
    "marker_mask",
    "marker_shift_px",
    "mean_frame",
    "reference_tracker",
    "squeeze_window",
    "still_difference",
    "still_footprint",
    "still_imprint_area",
    "temporal_noise",
    "track_markers",
    "within_group_correlation",
]

#: Default imprint threshold (DN): a pixel is part of the imprint when one of its channels differs
#: from the reference by more than this after the frame-wide offset is removed (issue 14's table).
IMPRINT_THRESHOLD_DN = 5.0
#: Default width tolerance (mm) for a frame to count as "still" (the gripper not yet opening).
STILL_TOLERANCE_MM = 0.01


def _frames_array(frames: object, what: str) -> NDArray[np.uint8]:
    """``frames`` as a (T, H, W, 3) uint8 array with T >= 1, or InputError."""
    arr = np.asarray(frames)
    if arr.dtype != np.uint8 or arr.ndim != 4 or arr.shape[-1] != 3 or arr.shape[0] == 0:
        raise InputError(
            f"{what} must be a (T, H, W, 3) uint8 RGB array with T >= 1, got {arr.dtype} {arr.shape}"
        )
    return arr


def _reference_array(reference: object, shape: tuple[int, int] | None = None) -> NDArray[np.float32]:
    """``reference`` as float32 (H, W, 3) DN, or InputError."""
    ref = np.asarray(reference)
    if ref.ndim != 3 or ref.shape[2] != 3 or not (np.issubdtype(ref.dtype, np.number)):
        raise InputError(f"reference must be an (H, W, 3) array in DN, got {ref.dtype} {ref.shape}")
    if shape is not None and ref.shape[:2] != tuple(shape):
        raise InputError(
            f"frame is {shape[0]}x{shape[1]} but the reference is {ref.shape[0]}x{ref.shape[1]}; "
            "take the reference from the same sensor"
        )
    return ref.astype(np.float32, copy=False)


def frame_size(frame: NDArray[np.uint8]) -> tuple[int, int]:
    """(height, width) in px of an (H, W, 3) uint8 RGB frame."""
    img = check_image(frame, what="frame")
    return int(img.shape[0]), int(img.shape[1])


def mean_frame(frames: Iterable[NDArray[np.uint8]]) -> NDArray[np.float32]:
    """Per-pixel mean (H, W, 3) float32 DN of uint8 RGB frames (a low-noise reference view).

    Accepts single frames (H, W, 3) and stacks (T, H, W, 3) mixed; all must share one size.
    """
    total: NDArray[np.float64] | None = None
    count = 0
    for item in frames:
        arr = np.asarray(item)
        stack = arr[None] if arr.ndim == 3 else arr
        stack = _frames_array(stack, "frames")
        if total is None:
            total = np.zeros(stack.shape[1:], dtype=np.float64)
        elif stack.shape[1:] != total.shape:
            raise InputError(f"frames of different sizes: {stack.shape[1:3]} and {total.shape[:2]}")
        total += stack.sum(axis=0, dtype=np.float64)
        count += stack.shape[0]
    if total is None:
        raise InputError("no frames to average; give at least one no-contact frame")
    return (total / count).astype(np.float32)


def _as_u8(reference: NDArray[np.floating] | NDArray[np.uint8]) -> NDArray[np.uint8]:
    return np.clip(np.rint(np.asarray(reference, dtype=np.float32)), 0, 255).astype(np.uint8)


@dataclass(frozen=True, eq=False)
class MarkerLattice:
    """The marker grid seen in a no-contact reference.

    ``n_markers`` markers found on the grid; ``cols`` x ``rows`` the lattice extent (distinct
    column / row indices holding at least half as many markers as the median column / row, so a
    stray detection does not add a line); ``spacing_x_px``, ``spacing_y_px`` the median spacing
    along the grid's two axes (the first is the one closer to the image x axis);
    ``orientation_deg`` the angle of that axis from the image x axis (degrees, positive turns
    towards +y); ``dot_w_px`` x ``dot_h_px`` the median bounding box of a dot's core (pixels
    darker than half the dot's peak darkness, i.e. full width at half maximum, whole pixels);
    ``dot_rgb`` the mean colour of those core pixels (DN); ``positions_px`` (K, 2) the centres;
    ``dot_radius_px`` half the larger median dot extent (for :func:`marker_mask`).
    """

    n_markers: int
    cols: int
    rows: int
    spacing_x_px: float
    spacing_y_px: float
    orientation_deg: float
    dot_w_px: float
    dot_h_px: float
    dot_rgb: tuple[float, float, float]
    positions_px: NDArray[np.float64]

    @property
    def dot_radius_px(self) -> float:
        """Half the larger of the median dot width and height (px)."""
        return 0.5 * max(self.dot_w_px, self.dot_h_px)


def _line_count(indices: NDArray[np.int64]) -> int:
    """Number of distinct lattice lines holding at least half the median line's markers."""
    values, counts = np.unique(indices, return_counts=True)
    del values
    return int(np.count_nonzero(counts >= 0.5 * float(np.median(counts))))


def marker_lattice(
    reference: NDArray[np.floating] | NDArray[np.uint8], config: MarkerConfig | None = None
) -> MarkerLattice:
    """Measure the marker lattice of a no-contact reference (see :class:`MarkerLattice`).

    Markers are found and put on a grid by :func:`letac.tactile.markers.detect_markers` and
    :func:`letac.tactile.markers.fit_grid`; the orientation is that of the first lattice axis in a
    least-squares fit position = origin + i * a + j * b. Dot size and colour come from each
    marker's core in the darkness map (closing minus grey), in a window of 0.45 x the spacing.
    Raises InputError when no grid is found.
    """
    cfg = config or MarkerConfig()
    img = _as_u8(_reference_array(reference))
    pos, _mass = detect_markers(img, cfg)
    grid = fit_grid(pos, (int(img.shape[0]), int(img.shape[1])))
    pts = pos[grid.kept]
    ij = grid.lattice_ij.astype(np.float64)
    design = np.column_stack([np.ones(len(ij)), ij[:, 0], ij[:, 1]])
    coef, *_ = np.linalg.lstsq(design, pts, rcond=None)
    axis_i = coef[1]
    orientation = math.degrees(math.atan2(float(axis_i[1]), float(axis_i[0])))
    dark, _, _ = darkness_map(img, structuring_square(cfg.closing_kernel_px))
    radius = max(2, int(0.45 * min(grid.spacing_px)))
    h, w = dark.shape
    widths: list[int] = []
    heights: list[int] = []
    core_sum = np.zeros(3, dtype=np.float64)
    core_n = 0
    for x, y in pts:
        cx, cy = round(float(x)), round(float(y))
        x0, x1 = max(cx - radius, 0), min(cx + radius + 1, w)
        y0, y1 = max(cy - radius, 0), min(cy + radius + 1, h)
        win = dark[y0:y1, x0:x1]
        peak = float(win.max())
        if peak <= 0.0:
            continue
        core = (win >= 0.5 * peak).astype(np.uint8)
        _n, labels = cv2.connectedComponents(core, connectivity=8)
        lab = int(labels[cy - y0, cx - x0])
        if lab == 0:  # the centre pixel itself is below half maximum: take the nearest component
            ys, xs = np.nonzero(labels)
            k = int(np.argmin((xs - (cx - x0)) ** 2 + (ys - (cy - y0)) ** 2))
            lab = int(labels[ys[k], xs[k]])
        ys, xs = np.nonzero(labels == lab)
        widths.append(int(xs.max() - xs.min() + 1))
        heights.append(int(ys.max() - ys.min() + 1))
        core_sum += img[y0:y1, x0:x1][ys, xs].astype(np.float64).sum(axis=0)
        core_n += len(xs)
    if not widths:
        raise InputError("markers found but none has a measurable dark core; check the reference frame")
    rgb = core_sum / max(core_n, 1)
    return MarkerLattice(
        n_markers=len(pts),
        cols=_line_count(grid.lattice_ij[:, 0]),
        rows=_line_count(grid.lattice_ij[:, 1]),
        spacing_x_px=float(grid.spacing_px[0]),
        spacing_y_px=float(grid.spacing_px[1]),
        orientation_deg=float(orientation),
        dot_w_px=float(np.median(widths)),
        dot_h_px=float(np.median(heights)),
        dot_rgb=(float(rgb[0]), float(rgb[1]), float(rgb[2])),
        positions_px=pts,
    )


@dataclass(frozen=True)
class TemporalNoise:
    """Temporal noise per channel (R, G, B) of a static scene.

    ``diff_std_dn``: the standard deviation over pixels of the difference of two consecutive
    frames, pooled over all pairs (root of the mean variance), in DN; this is the figure of
    issue 14's table ("std of frame differences"). ``frame_std_dn = diff_std_dn / sqrt(2)``: the
    noise of one frame, assuming independent frames. ``n_pairs``: frame pairs used.
    """

    diff_std_dn: tuple[float, float, float]
    frame_std_dn: tuple[float, float, float]
    n_pairs: int


def temporal_noise(sequences: Iterable[NDArray[np.uint8]]) -> TemporalNoise:
    """Temporal noise of static scenes (see :class:`TemporalNoise`).

    ``sequences``: one or more (T, H, W, 3) uint8 stacks of frames of a scene that does not
    change (e.g. no-contact recordings); only consecutive frames of one stack are differenced.
    The std of each pair's difference is taken about that pair's mean difference, so a global
    flicker between two frames does not count as noise. Raises InputError without any pair.
    """
    var_sum = np.zeros(3, dtype=np.float64)
    n_pairs = 0
    for seq in sequences:
        arr = _frames_array(seq, "static frames")
        if arr.shape[0] < 2:
            continue
        d = arr[1:].astype(np.int16) - arr[:-1].astype(np.int16)
        flat = d.reshape(d.shape[0], -1, 3).astype(np.float64)
        var_sum += flat.var(axis=1).sum(axis=0)
        n_pairs += d.shape[0]
    if n_pairs == 0:
        raise InputError("temporal noise needs at least two consecutive frames of a static scene")
    diff = np.sqrt(var_sum / n_pairs)
    per = diff / math.sqrt(2.0)
    return TemporalNoise(
        diff_std_dn=(float(diff[0]), float(diff[1]), float(diff[2])),
        frame_std_dn=(float(per[0]), float(per[1]), float(per[2])),
        n_pairs=n_pairs,
    )


def reference_tracker(
    reference: NDArray[np.floating] | NDArray[np.uint8], config: MarkerConfig | None = None
) -> MarkerTracker:
    """A :class:`letac.tactile.markers.MarkerTracker` reset on ``reference`` (rounded to uint8);
    pass it to :func:`track_markers` to follow many trials from one reference without detecting
    its grid again (each call tracks from a copy)."""
    tracker = MarkerTracker(config)
    tracker.reset(_as_u8(_reference_array(reference)))
    return tracker


def track_markers(
    reference: NDArray[np.floating] | NDArray[np.uint8] | MarkerTracker,
    frames: NDArray[np.uint8],
    config: MarkerConfig | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """Follow the reference's markers through ``frames`` (T, H, W, 3) in order.

    ``reference`` is the no-contact view, or a tracker from :func:`reference_tracker` (left
    untouched: a copy tracks). Returns (reference positions (K, 2) px, positions (T, K, 2) px,
    valid (T, K), frame ok (T,)), from :class:`letac.tactile.markers.MarkerTracker`. A frame where
    tracking is lost has ``ok`` False and no valid marker.
    """
    arr = _frames_array(frames, "frames")
    if isinstance(reference, MarkerTracker):
        if reference.image_shape is None:
            raise InputError("the marker tracker has no reference; build it with reference_tracker()")
        tracker = copy.deepcopy(reference)
    else:
        _reference_array(reference, (int(arr.shape[1]), int(arr.shape[2])))
        tracker = reference_tracker(reference, config)
    positions = np.empty((arr.shape[0], tracker.n_markers, 2))
    valid = np.zeros((arr.shape[0], tracker.n_markers), dtype=bool)
    ok = np.zeros(arr.shape[0], dtype=bool)
    for t in range(arr.shape[0]):
        tr = tracker.track(arr[t])
        positions[t] = tr.positions_px
        valid[t] = tr.valid
        ok[t] = tr.ok
    return tracker.reference_px.copy(), positions, valid, ok


def marker_shift_px(
    reference: NDArray[np.floating] | NDArray[np.uint8],
    frames: NDArray[np.uint8],
    config: MarkerConfig | None = None,
) -> NDArray[np.float64]:
    """Per frame (T,): the median over validly tracked markers of |displacement| from the
    reference (px), NaN where tracking is lost. Markers are tracked through ``frames`` in order
    (:func:`track_markers`), so pass a trial's frames in recording order."""
    ref_px, pos, valid, ok = track_markers(reference, frames, config)
    out = np.full(pos.shape[0], np.nan)
    for t in range(pos.shape[0]):
        if ok[t] and valid[t].any():
            d = pos[t, valid[t]] - ref_px[valid[t]]
            out[t] = float(np.median(np.hypot(d[:, 0], d[:, 1])))
    return out


def marker_mask(
    shape: tuple[int, int], positions_px: Sequence[NDArray[np.floating]], radius_px: float
) -> NDArray[np.bool_]:
    """(H, W) bool: discs of radius ceil(``radius_px``) around every marker centre in
    ``positions_px`` (each a (K, 2) array of x, y; pass the reference's and the frame's so a moved
    dot is masked at both places; non-finite and out-of-frame centres are skipped). Used to keep
    the dots out of the imprint and brightness figures."""
    h, w = shape
    seeds = np.zeros((h, w), dtype=np.uint8)
    for pts in positions_px:
        xy = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        xy = xy[np.isfinite(xy).all(axis=1)]
        ix = np.rint(xy[:, 0]).astype(np.int64)
        iy = np.rint(xy[:, 1]).astype(np.int64)
        inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        seeds[iy[inside], ix[inside]] = 1
    r = max(1, math.ceil(radius_px))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    disc = (xx * xx + yy * yy <= r * r).astype(np.uint8)
    return np.asarray(cv2.dilate(seeds, disc), dtype=np.uint8).astype(bool)


def _check_pair(
    frame: NDArray[np.uint8], reference: object, masked: NDArray[np.bool_] | None
) -> tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.bool_]]:
    """(frame, reference float32, keep mask) checked for matching sizes and a non-empty keep."""
    img = check_image(frame, what="frame")
    ref = _reference_array(reference, (int(img.shape[0]), int(img.shape[1])))
    if masked is None:
        keep = np.ones(img.shape[:2], dtype=bool)
    else:
        keep = ~np.asarray(masked, dtype=bool)
        if keep.shape != img.shape[:2]:
            raise InputError(f"marker mask is {keep.shape} but the frame is {img.shape[:2]}")
    if not keep.any():
        raise InputError("the marker mask covers every pixel; use a smaller mask radius")
    return img, ref, keep


#: Luma weights (ITU-R BT.601, as OpenCV's RGB -> grey) of a grey level from R, G, B: the
#: imprint's grey-level difference and compare's darkening kept at the slip.
LUMA_WEIGHTS: tuple[float, float, float] = (0.299, 0.587, 0.114)
_LUMA = np.array(LUMA_WEIGHTS, dtype=np.float32)


@dataclass(frozen=True, eq=False)
class ContactAppearance:
    """How a contact frame differs from the no-contact reference (one pass over the pixels).

    ``imprint`` (H, W) bool: unmasked pixels whose grey-level difference from the reference,
    minus the frame-wide grey offset (the median difference over the unmasked pixels), exceeds
    the threshold in magnitude; ``area_fraction`` their share of the unmasked pixels (0..1);
    ``offset_dn`` that frame-wide grey offset; ``excess_dn`` (H, W) float32 how far each imprint
    pixel's contrast exceeds the threshold (0 elsewhere; the weights of :func:`imprint_shape`);
    ``brightness_change_dn`` the per-channel (R, G, B) mean difference over the unmasked pixels
    (DN, negative: darker than the reference).

    Grey levels rather than the largest channel difference: a pressed coating also tints the
    whole view by a few DN, differently per channel; that tint is what ``brightness_change_dn``
    reports, and the imprint is the local change of brightness (the shading of the dent), which
    luma shows with a third less noise than any single channel.
    """

    imprint: NDArray[np.bool_]
    area_fraction: float
    offset_dn: float
    excess_dn: NDArray[np.float32]
    brightness_change_dn: tuple[float, float, float]


def contact_appearance(
    frame: NDArray[np.uint8],
    reference: NDArray[np.floating] | NDArray[np.uint8],
    masked: NDArray[np.bool_] | None = None,
    threshold_dn: float = IMPRINT_THRESHOLD_DN,
) -> ContactAppearance:
    """:class:`ContactAppearance` of ``frame`` against ``reference`` (both (H, W, 3), DN), with the
    pixels of ``masked`` (H, W) bool (the markers, see :func:`marker_mask`) left out of every
    figure. The offset median is taken on every 4th kept pixel (a 50k-pixel frame gives 12k
    samples: the median to well under 0.1 DN, four times faster)."""
    if not threshold_dn > 0.0:
        raise InputError(f"threshold_dn must be > 0, got {threshold_dn}")
    img, ref, keep = _check_pair(frame, reference, masked)
    diff = np.subtract(img, ref, dtype=np.float32)
    keep_u8 = keep.astype(np.uint8)
    mean = cv2.mean(diff, mask=keep_u8)
    grey = np.asarray(cv2.transform(diff, _LUMA[None, :]), dtype=np.float32).reshape(keep.shape)
    offset = float(np.median(grey[keep][::4]))
    excess = np.abs(grey - np.float32(offset)) - np.float32(threshold_dn)
    excess[~keep] = 0.0
    np.maximum(excess, 0.0, out=excess)
    imprint = excess > 0.0
    return ContactAppearance(
        imprint=imprint,
        area_fraction=float(np.count_nonzero(imprint)) / float(np.count_nonzero(keep)),
        offset_dn=offset,
        excess_dn=excess,
        brightness_change_dn=(float(mean[0]), float(mean[1]), float(mean[2])),
    )


#: The imprint's pixels are joined into its disc by a closing of this size (px), and its rim
#: (the bulge's ridge, the pad's ridges, the rim's steep slopes) is left out by an erosion of
#: this radius (px) before the colour response is fitted.
SHADING_CLOSE_PX = 15
SHADING_RIM_PX = 6


@dataclass(frozen=True)
class ImprintDisc:
    """An imprint's disc and its colour against the no-contact view (:func:`imprint_disc`):
    ``centroid_dx_px``, ``centroid_dy_px``, the disc's centroid (unweighted: where the contact
    lies, whatever its contrast) minus the frame centre (px, x right, y down);
    ``slopes_dn_per_px`` (3, 2), DN per px per channel (rows R, G, B) along x and y, the colour
    response across the disc; ``contrast_dn`` (3,), the disc's mean colour change minus that of
    the view beyond it (the pressed coating's own colour, beside the view's darkening)."""

    centroid_dx_px: float
    centroid_dy_px: float
    slopes_dn_per_px: NDArray[np.float64]
    contrast_dn: NDArray[np.float64]


def imprint_disc(
    frame: NDArray[np.uint8],
    reference: NDArray[np.floating] | NDArray[np.uint8],
    appearance: ContactAppearance,
    masked: NDArray[np.bool_] | None = None,
    min_px: int = 500,
) -> ImprintDisc | None:
    """:class:`ImprintDisc` of ``frame - reference``: the disc is the largest connected part of
    ``appearance.imprint`` after a closing of :data:`SHADING_CLOSE_PX`, holes filled by the
    closing (its centroid is taken there); its colour inside it, with its rim eroded away by
    :data:`SHADING_RIM_PX` and the markers of ``masked`` left out. The slopes are the unweighted
    least-squares plane ``D_c = a_c + A_c . (p - p0)`` about the pixels' centroid p0 (unweighted
    because the imprint's contrast is largest on its rim and on the pad's pressed ridges, which
    would otherwise decide the fit); the contrast sets the disc's mean against the pixels
    farther than twice the rim width outside it. None when fewer than ``min_px`` pixels remain
    inside or outside."""
    img, ref, keep = _check_pair(frame, reference, masked)
    blob = cv2.morphologyEx(
        appearance.imprint.astype(np.uint8),
        cv2.MORPH_CLOSE,
        np.ones((SHADING_CLOSE_PX, SHADING_CLOSE_PX), dtype=np.uint8),
    )
    count, labels, stats, centres = cv2.connectedComponentsWithStats(blob)
    if count < 2:
        return None
    index = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    largest = (labels == index).astype(np.uint8)
    rim = 2 * SHADING_RIM_PX + 1
    disc = cv2.erode(largest, np.ones((rim, rim), dtype=np.uint8)).astype(bool) & keep
    beyond = 4 * SHADING_RIM_PX + 1
    outside = ~cv2.dilate(largest, np.ones((beyond, beyond), dtype=np.uint8)).astype(bool) & keep
    ys, xs = np.nonzero(disc)
    if xs.size < min_px or np.count_nonzero(outside) < min_px:
        return None
    diff = img[ys, xs].astype(np.float64) - ref[ys, xs].astype(np.float64)
    x = xs - xs.mean()
    y = ys - ys.mean()
    design = np.stack([np.ones_like(x), x, y], axis=1)
    coef, *_ = np.linalg.lstsq(design, diff, rcond=None)
    around = img[outside].astype(np.float64) - ref[outside].astype(np.float64)
    h, w = appearance.imprint.shape
    return ImprintDisc(
        centroid_dx_px=float(centres[index, 0] - (w - 1) / 2.0),
        centroid_dy_px=float(centres[index, 1] - (h - 1) / 2.0),
        slopes_dn_per_px=np.ascontiguousarray(coef[1:].T),
        contrast_dn=diff.mean(axis=0) - around.mean(axis=0),
    )


def imprint_map(
    frame: NDArray[np.uint8],
    reference: NDArray[np.floating] | NDArray[np.uint8],
    masked: NDArray[np.bool_] | None = None,
    threshold_dn: float = IMPRINT_THRESHOLD_DN,
) -> NDArray[np.bool_]:
    """(H, W) bool imprint of a contact: unmasked pixels whose grey-level difference from the
    reference departs from the frame-wide grey offset by more than ``threshold_dn`` (see
    :class:`ContactAppearance`; removing the offset keeps exposure or LED drift out of it)."""
    return contact_appearance(frame, reference, masked, threshold_dn).imprint


def imprint_area_fraction(
    frame: NDArray[np.uint8],
    reference: NDArray[np.floating] | NDArray[np.uint8],
    masked: NDArray[np.bool_] | None = None,
    threshold_dn: float = IMPRINT_THRESHOLD_DN,
) -> float:
    """Fraction (0..1) of the unmasked pixels in the imprint (:func:`imprint_map`)."""
    return contact_appearance(frame, reference, masked, threshold_dn).area_fraction


def brightness_change_dn(
    frame: NDArray[np.uint8],
    reference: NDArray[np.floating] | NDArray[np.uint8],
    masked: NDArray[np.bool_] | None = None,
) -> tuple[float, float, float]:
    """Per-channel (R, G, B) mean of ``frame - reference`` over the unmasked pixels (DN; negative:
    the frame is darker than the no-contact view)."""
    return contact_appearance(frame, reference, masked).brightness_change_dn


@dataclass(frozen=True)
class ImprintShape:
    """Where and how elongated an imprint is, from the moments of its contrast.

    Each pixel weighs by how far its contrast exceeds the imprint threshold
    (:attr:`ContactAppearance.excess_dn`; a bool mask weighs 1 per pixel), so a pixel that
    flickers across the threshold moves the figures a little, not by a whole pixel's share.
    ``n_px`` pixels with weight > 0; ``centroid_dx_px``, ``centroid_dy_px`` the weighted centroid
    minus the frame centre (px, x right, y down) and ``centroid_offset_px`` its length;
    ``elongation`` = sqrt(l1 / l2) of the eigenvalues l1 >= l2 of the weighted covariance of the
    pixel coordinates (1 for a disc or a square, large for a thin arc or band; each eigenvalue
    gets the 1/12 px^2 variance of a pixel, so a one-pixel line stays finite). NaN figures when
    fewer than ``min_px`` pixels weigh.
    """

    n_px: int
    centroid_dx_px: float
    centroid_dy_px: float
    centroid_offset_px: float
    elongation: float


def imprint_shape(imprint: NDArray[np.bool_] | NDArray[np.floating], min_px: int = 30) -> ImprintShape:
    """Shape figures of an imprint (H, W): a bool mask or non-negative weights such as
    :attr:`ContactAppearance.excess_dn` (see :class:`ImprintShape`)."""
    weights = np.asarray(imprint, dtype=np.float64)
    if weights.ndim != 2 or not np.all(np.isfinite(weights)) or bool((weights < 0).any()):
        raise InputError(f"imprint must be an (H, W) bool mask or non-negative weights, got {weights.shape}")
    ys, xs = np.nonzero(weights)
    n = len(xs)
    if n < max(int(min_px), 2):
        nan = float("nan")
        return ImprintShape(n, nan, nan, nan, nan)
    wts = weights[ys, xs]
    h, w = weights.shape
    coords = np.vstack([xs, ys]).astype(np.float64)
    mean = (coords * wts).sum(axis=1) / wts.sum()
    centred = coords - mean[:, None]
    cov = (centred * wts) @ centred.T / wts.sum()
    lo, hi = np.linalg.eigvalsh(cov)
    elong = math.sqrt((max(hi, 0.0) + 1.0 / 12.0) / (max(lo, 0.0) + 1.0 / 12.0))
    dx = float(mean[0]) - 0.5 * (w - 1)
    dy = float(mean[1]) - 0.5 * (h - 1)
    return ImprintShape(n, dx, dy, math.hypot(dx, dy), elong)


@dataclass(frozen=True)
class SqueezeWindow:
    """The part of a release-until-slip trial that was recorded.

    ``margin_mm``: p_slip minus the gripper width at the first frame (how far before slip the
    recording starts, mm; NaN without a measured p_slip); ``n_frames``: frames in the trial;
    ``still_frames``: leading frames whose width is within the tolerance of the first frame's
    (the gripper has not started opening).
    """

    margin_mm: float
    n_frames: int
    still_frames: int


def squeeze_window(
    width_mm: Sequence[float] | NDArray[np.floating],
    p_slip_mm: float,
    still_tolerance_mm: float = STILL_TOLERANCE_MM,
) -> SqueezeWindow:
    """:class:`SqueezeWindow` of one trial from its per-frame gripper widths (mm, recording order)
    and its slip width (mm; NaN where not measured)."""
    widths = np.asarray(width_mm, dtype=np.float64).reshape(-1)
    if widths.size == 0 or not np.all(np.isfinite(widths)):
        raise InputError("squeeze window needs the finite gripper width of every frame of the trial")
    if still_tolerance_mm < 0:
        raise InputError("still_tolerance_mm must be >= 0")
    moving = np.flatnonzero(np.abs(widths - widths[0]) > still_tolerance_mm)
    still = int(moving[0]) if moving.size else int(widths.size)
    margin = float(p_slip_mm) - float(widths[0]) if math.isfinite(float(p_slip_mm)) else float("nan")
    return SqueezeWindow(margin, int(widths.size), still)


#: The load response's grid: the smoothed difference images are reduced to this size (px) before
#: the per-pixel fit (the response is a rim or band a few mm wide; a coarse grid keeps the noise
#: of the fit low and the figure independent of the frame size).
LOAD_RESPONSE_GRID_PX = 56
#: Gaussian blur (px, at the frame's size) of the difference images before the reduction.
LOAD_RESPONSE_BLUR_PX = 2.0


def dots_closed(image: NDArray[np.floating] | NDArray[np.uint8], dot_px: int) -> NDArray[np.float32]:
    """``image`` (H, W, 3) with its dark marker dots filled in by a grey closing (dilation then
    erosion per channel) with a disc of diameter ``dot_px`` + 4 px: what the sensor shows of the
    contact without the markers' own motion (float32, DN)."""
    size = max(int(dot_px), 1) + 4
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    return np.asarray(cv2.morphologyEx(np.asarray(image, dtype=np.float32), cv2.MORPH_CLOSE, kernel))


def _closed_still_change(
    still_frames: NDArray[np.uint8] | NDArray[np.floating],
    closed_reference: NDArray[np.floating],
    dot_px: int,
    blur_px: float,
) -> NDArray[np.float32]:
    """The mean of ``still_frames`` ((T, H, W, 3)) with its dots closed (:func:`dots_closed` at
    ``dot_px``) minus ``closed_reference`` (the reference closed the same way), blurred by a
    Gaussian of ``blur_px`` (float32, DN): what :func:`still_difference` and
    :func:`still_footprint` start from."""
    frames = np.asarray(still_frames, dtype=np.float32).reshape((-1, *np.shape(closed_reference)))
    diff = dots_closed(frames.mean(axis=0), dot_px) - np.asarray(closed_reference, dtype=np.float32)
    return np.asarray(cv2.GaussianBlur(diff, (0, 0), blur_px), dtype=np.float32)


def still_difference(
    still_frames: NDArray[np.uint8] | NDArray[np.floating],
    closed_reference: NDArray[np.floating],
    dot_px: int,
) -> NDArray[np.float32]:
    """A trial's still view against the reference, for :func:`load_response_dn_per_mm`: the mean
    of ``still_frames`` ((T, H, W, 3), the gripper at its start width) with its dots closed
    (:func:`dots_closed` at ``dot_px``) minus ``closed_reference`` (the reference closed the same
    way, once per sensor), blurred by ``LOAD_RESPONSE_BLUR_PX`` and reduced to
    ``LOAD_RESPONSE_GRID_PX`` squared (float32, DN)."""
    blurred = _closed_still_change(still_frames, closed_reference, dot_px, LOAD_RESPONSE_BLUR_PX)
    g = LOAD_RESPONSE_GRID_PX
    return np.asarray(cv2.resize(blurred, (g, g), interpolation=cv2.INTER_AREA), dtype=np.float32)


#: Load permutations whose mean is the chance level :func:`load_response_dn_per_mm` takes off.
LOAD_RESPONSE_PERMUTATIONS = 8


def _centred_within(values: NDArray[np.float64], groups: NDArray[np.int64]) -> NDArray[np.float64]:
    """``values`` (N, ...) less the mean of their group (``groups`` (N,) labels) along axis 0."""
    out = np.array(values, dtype=np.float64, copy=True)
    for g in np.unique(groups):
        rows = groups == g
        out[rows] -= out[rows].mean(axis=0)
    return out


def _group_labels(groups: Sequence[object] | None, n: int) -> NDArray[np.int64]:
    """Integer labels of ``groups`` (None: one group of ``n``); InputError on a length mismatch."""
    if groups is None:
        return np.zeros(n, dtype=np.int64)
    if len(groups) != n:
        raise InputError(f"one group per trial is needed, got {len(groups)} for {n} trials")
    _, labels = np.unique(np.asarray([str(g) for g in groups]), return_inverse=True)
    return labels.astype(np.int64).reshape(-1)


def load_response_dn_per_mm(
    differences: Sequence[NDArray[np.floating]],
    loads_mm: Sequence[float],
    seed: int = 0,
    groups: Sequence[object] | None = None,
) -> float:
    """How strongly the contact's appearance follows the load, DN per mm of load offset: the mean
    over pixels and channels of the least-squares slope |d D / d r| of the trials' still views D
    (:func:`still_difference`, one per trial) on their loads r (leader offset norm, mm), less
    the same for the loads shuffled among the trials (the mean over
    ``LOAD_RESPONSE_PERMUTATIONS`` seeded shuffles: what the views' own trial-to-trial scatter
    reads as a slope), floored at 0. NaN with fewer than 3 trials or without a spread of loads.
    ``groups`` (one label per trial, e.g. the block's object name; None: one group): views and
    loads are taken less their group's mean and shuffled within groups, so two blocks of one
    material recorded at different start widths do not pass for a load response.

    At one start width (the authors' protocol) a trial's still frames differ from another's by
    the load and by the scatter of the block's placement; a view that does not change with the
    load reads 0, however much it scatters.
    """
    r = np.asarray(loads_mm, dtype=np.float64).reshape(-1)
    if len(differences) != r.size:
        raise InputError("load_response_dn_per_mm needs one load per still view")
    labels = _group_labels(groups, r.size)
    ok = np.isfinite(r)
    if ok.sum() < 3 or float(np.ptp(r[ok])) <= 0.0:
        return math.nan
    kept = [d for d, k in zip(differences, ok, strict=True) if k]
    labels = labels[ok]
    x = _centred_within(np.stack([np.asarray(d, dtype=np.float64).reshape(-1) for d in kept]), labels)
    rc = _centred_within(r[ok], labels)
    if float(rc @ rc) <= 0.0:
        return math.nan

    def mean_abs_slope(loads: NDArray[np.float64]) -> float:
        return float(np.abs(loads @ x / float(loads @ loads)).mean())

    rng = np.random.default_rng(seed)

    def shuffled() -> NDArray[np.float64]:
        out = rc.copy()
        for g in np.unique(labels):
            rows = np.flatnonzero(labels == g)
            out[rows] = rc[rng.permutation(rows)]
        return out

    chance = float(np.mean([mean_abs_slope(shuffled()) for _ in range(LOAD_RESPONSE_PERMUTATIONS)]))
    return max(mean_abs_slope(rc) - chance, 0.0)


#: Gaussian blur (px) of a still view before its imprint area is taken (:func:`still_imprint_area`).
STILL_AREA_BLUR_PX = 1.0


def still_imprint_area(
    still_frames: NDArray[np.uint8] | NDArray[np.floating],
    closed_reference: NDArray[np.floating],
    dot_px: int,
    threshold_dn: float = IMPRINT_THRESHOLD_DN,
) -> float:
    """The fraction of a trial's still view that its imprint covers, without marker tracking:
    the mean of ``still_frames`` ((T, H, W, 3)) with its dots closed against ``closed_reference``
    (:func:`_closed_still_change`, blurred by ``STILL_AREA_BLUR_PX``), in luma
    (:data:`LUMA_WEIGHTS`) less its median over the view (the whole view's darkening under a
    block is not its imprint), counted where it exceeds ``threshold_dn`` either way."""
    change = _closed_still_change(still_frames, closed_reference, dot_px, STILL_AREA_BLUR_PX)
    luma = change @ _LUMA
    luma -= np.float32(np.median(luma))
    return float(np.mean(np.abs(luma) > threshold_dn))


def within_group_correlation(
    values: Sequence[float], loads_mm: Sequence[float], groups: Sequence[object] | None = None
) -> float:
    """Pearson's correlation of ``values`` with ``loads_mm`` (one per trial), both taken less
    their group's mean (``groups``: one label per trial, e.g. the object name; None: one group),
    so that blocks recorded apart (another start width, another load range) do not make one up.
    NaN with fewer than 4 finite pairs or without a spread left within the groups."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    r = np.asarray(loads_mm, dtype=np.float64).reshape(-1)
    if v.size != r.size:
        raise InputError(f"one load per value is needed, got {r.size} for {v.size}")
    labels = _group_labels(groups, v.size)
    ok = np.isfinite(v) & np.isfinite(r)
    if ok.sum() < 4:
        return math.nan
    vc = _centred_within(v[ok], labels[ok])
    rc = _centred_within(r[ok], labels[ok])
    denominator = math.sqrt(float(vc @ vc) * float(rc @ rc))
    if denominator <= 0.0:
        return math.nan
    return float(vc @ rc) / denominator


#: The footprint's grid: a contact's mean signal is kept at the frame's size over this factor
#: (a shift of the simulated block is resolved to a fraction of it by the peak's parabola).
FOOTPRINT_REDUCTION = 2
#: Gaussian blur (px, at the frame's size) of each still view before its footprint is taken.
FOOTPRINT_BLUR_PX = 2.0
#: The band at the edges of the view (a fraction of its size) that the footprints' match leaves
#: out of the target: a real pad's lighting changes most there.
FOOTPRINT_EDGE_FRACTION = 0.07


def still_footprint(
    still_frames: NDArray[np.uint8] | NDArray[np.floating],
    closed_reference: NDArray[np.floating],
    dot_px: int,
) -> NDArray[np.float32]:
    """Where a trial's contact shows, whatever its colour: the mean of ``still_frames`` ((T, H, W,
    3)) with its dots closed (:func:`dots_closed`) minus ``closed_reference``, blurred by
    ``FOOTPRINT_BLUR_PX``, each channel less its median over the view (the whole view's
    darkening under the block is not where the block is), then |R| + |G| + |B| (DN), reduced by
    ``FOOTPRINT_REDUCTION``. The mean of these over a material's trials is its footprint
    (:func:`footprint_shift_px`)."""
    blurred = _closed_still_change(still_frames, closed_reference, dot_px, FOOTPRINT_BLUR_PX)
    blurred -= np.median(blurred.reshape(-1, 3), axis=0).astype(np.float32)
    magnitude = np.abs(blurred).sum(axis=2)
    h, w = magnitude.shape
    size = (max(w // FOOTPRINT_REDUCTION, 1), max(h // FOOTPRINT_REDUCTION, 1))
    return np.asarray(cv2.resize(magnitude, size, interpolation=cv2.INTER_AREA), dtype=np.float32)


@dataclass(frozen=True)
class FootprintShift:
    """How far (px at the frame's size, x right, y down) one footprint must move to lie on
    another (:func:`footprint_shift_px`), and the normalised correlation ``match`` (-1..1) of
    the two there: 1 for the same pattern, whatever its strength."""

    dx_px: float
    dy_px: float
    match: float


def _parabola_peak(left: float, centre: float, right: float) -> float:
    """Offset (-0.5..0.5) of the vertex of the parabola through three equally spaced samples."""
    curvature = left - 2.0 * centre + right
    if curvature >= 0.0:
        return 0.0
    return float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))


def footprint_shift_px(
    target: NDArray[np.floating], moved: NDArray[np.floating], max_shift_px: float
) -> FootprintShift:
    """The shift of footprint ``moved`` (:func:`still_footprint`, averaged over trials) that lays
    it best on ``target`` (same grid): the peak of their normalised correlation
    (``cv2.TM_CCORR_NORMED``) of ``target`` less a band of ``FOOTPRINT_EDGE_FRACTION`` of its
    size at the edges (where a real pad's lighting changes most) over ``moved`` padded with
    zeros, searched up to ``max_shift_px`` along each axis and refined to a fraction of a cell
    by a parabola per axis. A real and a simulated recording's footprints give how far the
    simulated rig places the block from where the real one does (:mod:`letac.collect.rig_fit`);
    it reads the contact's whole signal, not its strongest part, so faint and strongly coloured
    imprints place alike. NaN shifts where either map is flat or the best match lies at the end
    of the search along an axis (the footprints do not pin that axis down there)."""
    a = np.asarray(target, dtype=np.float32)
    b = np.asarray(moved, dtype=np.float32)
    if a.ndim != 2 or a.shape != b.shape:
        raise InputError(f"footprints must be two maps of one shape, got {a.shape} and {b.shape}")
    reach = math.ceil(max_shift_px / FOOTPRINT_REDUCTION)
    edge = round(FOOTPRINT_EDGE_FRACTION * min(a.shape))
    if reach < 1 or 2 * edge >= min(a.shape) - 2:
        raise InputError(f"max_shift_px {max_shift_px} does not fit footprints of {a.shape} cells")
    template = a[edge : a.shape[0] - edge, edge : a.shape[1] - edge]
    if float(template.std()) <= 0.0 or float(b.std()) <= 0.0:
        return FootprintShift(math.nan, math.nan, math.nan)
    pad = max(reach - edge, 0)
    image = cv2.copyMakeBorder(b, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0.0)
    score = cv2.matchTemplate(image, template, cv2.TM_CCORR_NORMED)
    lo = pad + edge - reach  # the score cells within the reach
    score = score[lo : lo + 2 * reach + 1, lo : lo + 2 * reach + 1]
    iy, ix = np.unravel_index(int(np.argmax(score)), score.shape)
    last = 2 * reach
    fx = _parabola_peak(score[iy, ix - 1], score[iy, ix], score[iy, ix + 1]) if 0 < ix < last else math.nan
    fy = _parabola_peak(score[iy - 1, ix], score[iy, ix], score[iy + 1, ix]) if 0 < iy < last else math.nan
    # moved[y - s] lies on target[y] at score cell i = reach - s (both axes)
    return FootprintShift(
        dx_px=float((reach - ix - fx) * FOOTPRINT_REDUCTION),
        dy_px=float((reach - iy - fy) * FOOTPRINT_REDUCTION),
        match=float(score[iy, ix]),
    )
