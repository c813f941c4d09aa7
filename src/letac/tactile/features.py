"""Streaming tactile features for the model-based controllers: contact area c and marker signal d.

:class:`TactileFeatureStream` takes frames one by one (paper Sec. IV) and returns
:class:`letac.types.TactileFeatures` with c (pixels of the contact mask) and d (length of the sum
of marker displacement vectors, px), a validity flag with its reason, and the time the update
took. It is built for a fixed latency budget (p50 <= 2 ms, p99 <= 4 ms for a 240x320 frame on
one core, see ``letac bench tactile``): one closing of the frame yields both the marker darkness
map and the marker-free image for the difference-image contact area; markers are searched in
small windows around their last positions; all masks and kernels are precomputed in
:meth:`~TactileFeatureStream.reset`. Depth-based contact area is available
(``contact_source="depth"``) but costs a Poisson solve per frame (see ``depth.py``).

Symbols (paper Sec. IV -> code -> unit):
    c      -> ``TactileFeatures.contact_area_px``    px
    d      -> ``TactileFeatures.marker_signal_px``   px
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.errors import InputError
from letac.tactile.contact import (
    ContactConfig,
    apply_morphology,
    channel_mean_difference,
    contact_mask_from_depth,
)
from letac.tactile.depth import DepthCalibration, DepthReconstructor
from letac.tactile.markers import (
    MarkerConfig,
    MarkerTracker,
    MarkerTracking,
    as_u8,
    check_image,
    darkness_map,
    image_content_problem,
    structuring_square,
)
from letac.types import TactileFeatures

__all__ = ["FeatureConfig", "TactileFeatureStream"]

ContactSource = Literal["difference", "depth"]


@dataclass(frozen=True)
class FeatureConfig:
    """Settings of :class:`TactileFeatureStream`.

    ``contact_source``: ``"difference"`` (marker-free difference image; fast, the default) or
    ``"depth"`` (reconstructed depth thresholded at ``contact.depth_threshold_mm``; needs a
    calibration). With ``"difference"`` the markers are removed by the closing that also feeds
    the tracker, whatever ``contact.marker_removal`` says (inpainting costs ~1.5 ms a frame).
    """

    markers: MarkerConfig = field(default_factory=MarkerConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    contact_source: ContactSource = "difference"
    contact_downsample: int = 2

    def __post_init__(self) -> None:
        require(self.contact_downsample in (1, 2, 4), "contact_downsample must be 1, 2 or 4")
        require(
            self.contact_source in ("difference", "depth"), "contact_source must be 'difference' or 'depth'"
        )


def _scaled_odd(size_px: int, factor: int) -> int:
    """A kernel size divided by ``factor``, kept odd (0 and 1 stay as they are)."""
    if size_px <= 1:
        return size_px
    return max(1, round(size_px / factor) | 1)


class TactileFeatureStream:
    """Frame-by-frame contact area c and marker signal d with per-frame validity.

    ``reset(reference)`` with a no-contact frame, then ``update(frame, time_s)`` for each new
    frame in order. Bad input of the wrong type, dtype or shape raises InputError (a programming
    or wiring error); a frame that is usable in form but not in content (all black, saturated,
    tracking lost) returns ``valid=False`` with a reason and NaN for c and d. ``timer`` (seconds,
    monotonic) measures ``latency_ms``; pass a fake one for reproducible records.
    After each update, :attr:`last_tracking` and :attr:`last_contact_mask` hold the details.
    """

    def __init__(
        self,
        config: FeatureConfig | None = None,
        *,
        calibration: DepthCalibration | None = None,
        timer: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.config = config or FeatureConfig()
        if self.config.contact_source == "depth" and calibration is None:
            raise InputError(
                "contact_source='depth' needs a depth calibration; run `letac tactile calibrate` and pass it"
            )
        self._calibration = calibration
        self._timer = timer
        self.tracker = MarkerTracker(self.config.markers)
        k = self.config.markers.closing_kernel_px
        self._kernel = structuring_square(k)
        self._ref_clean: NDArray[np.uint8] | None = None
        self._depth: DepthReconstructor | None = None
        self._shape: tuple[int, int] | None = None
        self._small_size = (0, 0)
        self._area_scale = 1.0
        m = self.config.contact.morphology
        ds = self.config.contact_downsample
        self._small_morphology = replace(
            m,
            open_px=_scaled_odd(m.open_px, ds),
            close_px=_scaled_odd(m.close_px, ds),
            erode_px=_scaled_odd(m.erode_px, ds),
            min_component_px=m.min_component_px // (ds * ds),
        )
        self.last_tracking: MarkerTracking | None = None
        self.last_contact_mask: NDArray[np.bool_] | None = None
        self.last_difference: NDArray[np.uint8] | None = None
        self.last_depth_mm: NDArray[np.float32] | None = None

    @property
    def image_shape(self) -> tuple[int, int] | None:
        """(H, W) of the reference frame; None before :meth:`reset`."""
        return self._shape

    def reset(self, reference_image: NDArray[np.uint8]) -> None:
        """Start a new sequence from a no-contact frame: find the markers, precompute the reference."""
        img = check_image(reference_image, what="reference image")
        gray = as_u8(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
        problem = image_content_problem(gray)
        if problem:
            raise InputError(f"reference frame unusable: {problem}")
        self.tracker.reset(img)
        _, closed, _ = darkness_map(img, self._kernel)
        self._ref_clean = closed
        self._shape = (int(img.shape[0]), int(img.shape[1]))
        ds = self.config.contact_downsample if self.config.contact_source == "difference" else 1
        h, w = self._shape
        self._small_size = (-(-w // ds), -(-h // ds))
        self._area_scale = (h * w) / float(self._small_size[0] * self._small_size[1])
        if ds > 1:
            self._ref_clean = as_u8(cv2.resize(closed, self._small_size, interpolation=cv2.INTER_AREA))
        if self._calibration is not None:
            self._depth = DepthReconstructor(
                self._calibration, img, downsample=self.config.contact_downsample
            )
        self.last_tracking = None
        self.last_contact_mask = None

    def update(self, image: NDArray[np.uint8], time_s: float = 0.0) -> TactileFeatures:
        """Features of the next frame (``time_s`` is the frame's capture time, kept for the caller)."""
        del time_s  # the features do not depend on time; the signature matches the contract
        t0 = self._timer()
        if self._shape is None or self._ref_clean is None:
            raise InputError(
                "TactileFeatureStream.update() called before reset(); pass a no-contact frame first"
            )
        img = check_image(image, self._shape)
        dark, closed, gray = darkness_map(img, self._kernel)
        problem = image_content_problem(gray)
        if problem:
            self.last_tracking = None
            return self._invalid(problem, t0)
        tracking = self.tracker.track_darkness(dark, gray)
        self.last_tracking = tracking
        if not tracking.ok:
            return self._invalid(tracking.reason, t0)
        cfg = self.config.contact
        if self.config.contact_source == "depth":
            assert self._depth is not None
            depth = self._depth.depth_mm(img)
            self.last_depth_mm = depth
            mask = contact_mask_from_depth(depth, cfg)
        else:
            ds = self.config.contact_downsample
            small = cv2.resize(closed, self._small_size, interpolation=cv2.INTER_AREA) if ds > 1 else closed
            diff = channel_mean_difference(as_u8(small), self._ref_clean, cfg)
            self.last_difference = diff
            threshold = cfg.difference_threshold
            if cfg.difference_relative > 0.0:
                threshold = max(threshold, cfg.difference_relative * float(cv2.minMaxLoc(diff)[1]))
            mask = apply_morphology(diff > threshold, self._small_morphology)
        self.last_contact_mask = mask
        area = float(np.count_nonzero(mask)) * self._area_scale
        return TactileFeatures(
            contact_area_px=area,
            marker_signal_px=tracking.marker_signal_px,
            valid=True,
            reason="",
            latency_ms=(self._timer() - t0) * 1e3,
        )

    def _invalid(self, reason: str, t0: float) -> TactileFeatures:
        self.last_contact_mask = None
        return TactileFeatures(
            contact_area_px=float("nan"),
            marker_signal_px=float("nan"),
            valid=False,
            reason=reason,
            latency_ms=(self._timer() - t0) * 1e3,
        )
