"""Contact area c from a tactile frame: thresholded depth or thresholded difference image.

Two ways, as in the paper (Sec. V, Figs. thresholding / diff_thresholding):

* depth: pixels whose reconstructed indentation exceeds a threshold (the paper's 0.05, taken
  here in mm of indentation) -> :func:`contact_mask_from_depth`;
* difference image: pixels whose marker-free colour differs from the marker-free reference by
  more than a threshold -> :func:`difference_image` + :func:`contact_mask_from_difference`.
  Markers are removed either by ``cv2.inpaint`` over a marker mask (as in the paper; about
  1.5 ms per 240x320 frame on one core) or by a morphological closing that fills every dark
  feature smaller than the kernel (about 0.1 ms; the streaming default).

Both end in the same morphology (opening against speckle, closing to join the rim, hole filling
because a GelSight pixel's colour encodes slope and the flat middle of a press barely changes
colour, and optionally only the largest component).

Symbols (paper -> code -> unit):
    c                  -> ``contact_area_px``               px (count of mask pixels)
    depth threshold    -> ``ContactConfig.depth_threshold_mm``  mm (paper: 0.05)
    difference thresh. -> ``ContactConfig.difference_threshold`` grey levels (0-255)

Also here: :func:`contact_visible_fraction`, whether a frame shows any contact at all (the
collection uses it so that frames where the object touches but the camera sees nothing - a soft
object far softer than the gel, a flat face larger than the pad - are not taught as contact).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.errors import InputError
from letac.tactile.markers import as_u8, structuring_square

__all__ = [
    "CHANNEL_MEAN",
    "VISIBLE_CONTACT_DN",
    "VISIBLE_CONTACT_FRACTION",
    "ContactConfig",
    "MorphologyOptions",
    "apply_morphology",
    "channel_mean_difference",
    "contact_mask_from_depth",
    "contact_mask_from_difference",
    "contact_visible_fraction",
    "difference_image",
    "difference_threshold",
    "fill_holes",
    "global_shift",
    "marker_mask",
    "remove_markers",
]

MarkerRemoval = Literal["closing", "inpaint"]

#: :func:`contact_visible_fraction`'s usual threshold: a pixel of the 4x area-reduced frame shows
#: contact above this many grey levels of difference from the no-contact frame (4x4 averaging
#: brings 2 DN of sensor noise to 0.5 DN).
VISIBLE_CONTACT_DN = 4.0
#: A frame shows contact when more than this fraction of it does (noise alone stays below 0.04 %).
VISIBLE_CONTACT_FRACTION = 0.002

#: Weights of the per-pixel channel mean (the lights' colours have similar channel sums, so the
#: mean responds about equally to slopes in every direction; luma would favour the green light).
CHANNEL_MEAN = np.full((1, 3), 1.0 / 3.0, np.float32)


@dataclass(frozen=True)
class MorphologyOptions:
    """Clean-up of a thresholded mask (sizes in px; 0 switches a step off).

    Order: opening (``open_px``), closing (``close_px``), hole filling, erosion (``erode_px``,
    which takes back the sloping gel skirt around a contact that the difference image also
    sees), then components smaller than ``min_component_px`` are dropped and, with
    ``keep_largest``, only the largest is kept.
    """

    open_px: int = 3
    close_px: int = 7
    fill_holes: bool = True
    erode_px: int = 5
    min_component_px: int = 0
    keep_largest: bool = False

    def __post_init__(self) -> None:
        require(
            self.open_px >= 0 and self.close_px >= 0 and self.erode_px >= 0,
            "open_px, close_px and erode_px must be >= 0",
        )
        require(self.min_component_px >= 0, "min_component_px must be >= 0")


@dataclass(frozen=True)
class ContactConfig:
    """Thresholds and options of both contact-area methods.

    The difference-image threshold is the larger of ``difference_threshold`` (grey levels of the
    per-pixel channel-mean absolute colour difference after ``blur_px`` box blur; above the
    sensor noise) and ``difference_relative`` times the frame's largest difference, so that it
    scales with the lights' strength and the press (a brighter sensor needs no retuning).
    ``depth_threshold_mm`` is the paper's 0.05, read as mm of indentation. ``marker_removal``
    picks how markers are taken out of the difference image.
    ``compensate_global_shift`` first takes out the per-channel median colour change over the
    frame (real sensors' exposure drifts, and a large press dims the whole gel; a contact
    covering less than half the view leaves the median unchanged). ``morphology`` cleans the
    difference-image mask (with an erosion that takes back the gel
    skirt), ``depth_morphology`` the depth mask (no erosion: depth already ends at the rim).
    """

    difference_threshold: float = 5.0
    difference_relative: float = 0.25
    depth_threshold_mm: float = 0.05
    marker_removal: MarkerRemoval = "closing"
    closing_kernel_px: int = 9
    blur_px: int = 3
    compensate_global_shift: bool = True
    morphology: MorphologyOptions = field(default_factory=MorphologyOptions)
    depth_morphology: MorphologyOptions = field(default_factory=lambda: MorphologyOptions(erode_px=0))

    def __post_init__(self) -> None:
        require(self.difference_threshold > 0.0, "difference_threshold must be > 0 grey levels")
        require(0.0 <= self.difference_relative < 1.0, "difference_relative must be in [0, 1)")
        require(self.depth_threshold_mm > 0.0, "depth_threshold_mm must be > 0")
        require(
            self.marker_removal in ("closing", "inpaint"), "marker_removal must be 'closing' or 'inpaint'"
        )
        require(
            self.closing_kernel_px >= 3 and self.closing_kernel_px % 2 == 1,
            "closing_kernel_px must be an odd integer >= 3",
        )
        require(self.blur_px >= 0, "blur_px must be >= 0")


def _square(size_px: int) -> NDArray[np.uint8]:
    return as_u8(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size_px, size_px)))


def fill_holes(mask: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Fill regions of 0 not connected to the image border (uint8 0/1 in, 0/1 out)."""
    h, w = mask.shape
    padded = np.zeros((h + 2, w + 2), np.uint8)
    padded[1:-1, 1:-1] = mask
    flood = padded.copy()
    ff_mask = np.zeros((h + 4, w + 4), np.uint8)
    cv2.floodFill(flood, ff_mask, (0, 0), 1)
    holes = flood[1:-1, 1:-1] == 0
    out = mask.copy()
    out[holes] = 1
    return out


def apply_morphology(
    mask: NDArray[np.bool_] | NDArray[np.uint8], options: MorphologyOptions
) -> NDArray[np.bool_]:
    """Clean a binary mask with ``options`` (see :class:`MorphologyOptions`)."""
    m = np.asarray(mask).astype(np.uint8)
    if options.open_px > 1:
        m = as_u8(cv2.morphologyEx(m, cv2.MORPH_OPEN, _square(options.open_px)))
    if options.close_px > 1:
        m = as_u8(cv2.morphologyEx(m, cv2.MORPH_CLOSE, _square(options.close_px)))
    if options.fill_holes:
        m = fill_holes(m)
    if options.erode_px > 1:
        m = as_u8(cv2.erode(m, _square(options.erode_px)))
    if options.min_component_px > 0 or options.keep_largest:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        if n > 1:
            areas = stats[1:, cv2.CC_STAT_AREA]
            keep = areas >= options.min_component_px
            if options.keep_largest and keep.any():
                keep = np.zeros_like(keep)
                keep[int(np.argmax(areas))] = True
            lut = np.concatenate([[0], keep.astype(np.uint8)])
            m = lut[labels].astype(np.uint8)
    return m.astype(bool)


def marker_mask(
    image: NDArray[np.uint8], closing_kernel_px: int = 9, dilate_px: int = 2
) -> NDArray[np.uint8]:
    """uint8 0/255 mask of the markers (dark features smaller than the kernel), dilated.

    Thresholded at 35 % of the frame's strongest marker darkness (99.5th percentile).
    """
    kernel = structuring_square(closing_kernel_px)
    gray = as_u8(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY))
    dark = as_u8(cv2.subtract(cv2.morphologyEx(gray, cv2.MORPH_CLOSE, kernel), gray))
    thr = max(4.0, 0.35 * float(np.percentile(dark, 99.5)))
    mask = (dark > thr).astype(np.uint8) * 255
    if dilate_px > 0:
        mask = as_u8(cv2.dilate(mask, _square(2 * dilate_px + 1)))
    return mask


def remove_markers(
    image: NDArray[np.uint8], method: MarkerRemoval = "inpaint", closing_kernel_px: int = 9
) -> NDArray[np.uint8]:
    """The frame with its markers removed, by ``cv2.inpaint`` (Telea) or a per-channel closing."""
    if method == "inpaint":
        return as_u8(cv2.inpaint(image, marker_mask(image, closing_kernel_px), 3, cv2.INPAINT_TELEA))
    if method == "closing":
        return as_u8(cv2.morphologyEx(image, cv2.MORPH_CLOSE, structuring_square(closing_kernel_px)))
    raise InputError(f"unknown marker removal {method!r}; use 'inpaint' or 'closing'")


def difference_image(
    image: NDArray[np.uint8],
    reference: NDArray[np.uint8],
    config: ContactConfig | None = None,
    *,
    reference_is_clean: bool = False,
) -> NDArray[np.uint8]:
    """Channel-mean absolute colour difference (H, W) uint8 of two marker-free frames, grey levels.

    ``reference_is_clean`` says ``reference`` already had its markers removed (the streaming
    path precomputes it once).
    """
    cfg = config or ContactConfig()
    if image.shape != reference.shape:
        raise InputError(
            f"image {image.shape} and reference {reference.shape} differ in shape; use one sensor"
        )
    clean = remove_markers(image, cfg.marker_removal, cfg.closing_kernel_px)
    ref = (
        reference
        if reference_is_clean
        else remove_markers(reference, cfg.marker_removal, cfg.closing_kernel_px)
    )
    return channel_mean_difference(clean, ref, cfg)


def global_shift(clean: NDArray[np.uint8], clean_reference: NDArray[np.uint8]) -> tuple[float, float, float]:
    """Per-channel median of (frame - reference) over every 4th pixel: a global colour shift
    (camera exposure or white balance drifting, the whole gel dimming under a large press)."""
    a = clean[::4, ::4].reshape(-1, 3).astype(np.int16)
    b = clean_reference[::4, ::4].reshape(-1, 3).astype(np.int16)
    med = np.median(a - b, axis=0)
    return float(med[0]), float(med[1]), float(med[2])


def channel_mean_difference(
    clean: NDArray[np.uint8], clean_reference: NDArray[np.uint8], config: ContactConfig
) -> NDArray[np.uint8]:
    """|frame - reference - global shift| averaged over channels, box-blurred (H, W) uint8."""
    ref = clean_reference
    if config.compensate_global_shift:
        s0, s1, s2 = global_shift(clean, clean_reference)
        if s0 or s1 or s2:
            ref = as_u8(cv2.add(clean_reference, (s0, s1, s2, 0.0)))
    mean = as_u8(cv2.transform(cv2.absdiff(clean, ref), CHANNEL_MEAN))
    if config.blur_px > 1:
        mean = as_u8(cv2.blur(mean, (config.blur_px, config.blur_px)))
    return np.asarray(mean, dtype=np.uint8).reshape(clean.shape[:2])


def contact_mask_from_difference(
    diff: NDArray[np.uint8] | NDArray[np.floating], config: ContactConfig | None = None
) -> NDArray[np.bool_]:
    """Contact mask: difference image above :func:`difference_threshold`, then morphology."""
    cfg = config or ContactConfig()
    d = np.asarray(diff)
    return apply_morphology(d > difference_threshold(d, cfg), cfg.morphology)


def difference_threshold(diff: NDArray[np.uint8] | NDArray[np.floating], config: ContactConfig) -> float:
    """The threshold used on ``diff``: max(absolute floor, relative fraction of its maximum)."""
    peak = (
        float(cv2.minMaxLoc(np.asarray(diff, dtype=np.float32))[1]) if config.difference_relative > 0 else 0.0
    )
    return max(config.difference_threshold, config.difference_relative * peak)


def contact_mask_from_depth(
    depth_mm: NDArray[np.floating], config: ContactConfig | None = None
) -> NDArray[np.bool_]:
    """Contact mask: indentation above ``config.depth_threshold_mm`` (paper: 0.05), then
    ``config.depth_morphology``."""
    cfg = config or ContactConfig()
    depth = np.asarray(depth_mm)
    if depth.ndim != 2:
        raise InputError(f"depth map must be 2-D (H, W), got shape {depth.shape}")
    if not np.all(np.isfinite(depth)):
        raise InputError("depth map holds NaN or inf; reconstruct it again from a valid frame")
    return apply_morphology(depth > cfg.depth_threshold_mm, cfg.depth_morphology)


def contact_visible_fraction(
    image: NDArray[np.uint8], reference: NDArray[np.uint8], threshold_dn: float, downsample: int = 4
) -> float:
    """Fraction of the frame where the contact shows: pixels of the ``downsample``-times
    area-reduced frame whose largest channel difference from the no-contact ``reference``
    exceeds ``threshold_dn`` grey levels.

    Area reduction averages the sensor noise down (a 4x4 block divides its std by 4), so a
    threshold of a few grey levels separates a faint imprint from noise without a marker
    removal step; markers at rest cancel in the difference. Both images are (H, W, 3) uint8.
    """
    img, ref = np.asarray(image), np.asarray(reference)
    if img.shape != ref.shape or img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"frame {img.shape} and reference {ref.shape} must be the same (H, W, 3) shape")
    require(downsample >= 1, f"downsample must be >= 1, got {downsample}")
    require(threshold_dn > 0.0, f"threshold_dn must be > 0, got {threshold_dn}")
    h, w = img.shape[0] // downsample, img.shape[1] // downsample
    if downsample > 1:
        img = np.asarray(cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA), dtype=np.uint8)
        ref = np.asarray(cv2.resize(ref, (w, h), interpolation=cv2.INTER_AREA), dtype=np.uint8)
    diff = cv2.absdiff(img, ref).max(axis=2)
    return float(np.count_nonzero(diff > threshold_dn)) / float(diff.size)
