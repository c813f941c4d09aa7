"""Bad input to the tactile pipeline raises a clear error or returns an explicit invalid result."""

from __future__ import annotations

import numpy as np
import pytest

from letac.errors import InputError, TrackingLostError
from letac.tactile.features import FeatureConfig, TactileFeatureStream
from letac.tactile.markers import MarkerTracker


def synthetic_grid_frame(
    shape: tuple[int, int] = (240, 320), spacing_px: float = 20.0, shift_px: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """A plain grey-green frame with Gaussian dark dots on a square grid (independent of the renderer)."""
    h, w = shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    base = np.stack([np.full((h, w), 150.0), np.full((h, w), 170.0), np.full((h, w), 120.0)], axis=-1)
    dark = np.zeros((h, w))
    for cy in np.arange(spacing_px / 2, h, spacing_px):
        for cx in np.arange(spacing_px / 2, w, spacing_px):
            dark += np.exp(-((xs - cx - shift_px[0]) ** 2 + (ys - cy - shift_px[1]) ** 2) / (2 * 1.5**2))
    img = base * (1.0 - 0.7 * np.clip(dark, 0, 1))[..., None]
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.fixture
def stream() -> TactileFeatureStream:
    s = TactileFeatureStream()
    s.reset(synthetic_grid_frame())
    return s


def test_synthetic_frame_is_tracked(stream: TactileFeatureStream) -> None:
    f = stream.update(synthetic_grid_frame(shift_px=(1.0, 0.5)))
    assert f.valid, f.reason
    n = stream.tracker.n_markers
    # every marker moved by (1.0, 0.5): d = n * |(1, 0.5)|
    assert f.marker_signal_px == pytest.approx(n * np.hypot(1.0, 0.5), rel=0.03)


def test_update_before_reset_is_an_error() -> None:
    with pytest.raises(InputError, match="reset"):
        TactileFeatureStream().update(synthetic_grid_frame())


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((240, 320), np.uint8),  # no colour axis
        np.zeros((240, 320, 4), np.uint8),  # RGBA
        np.zeros((120, 160, 3), np.uint8),  # other size than the reference
        np.zeros((240, 320, 3), np.float32),  # float
        np.full((240, 320, 3), np.nan, np.float64),  # NaN
        [[0, 0, 0]],  # not an array
    ],
)
def test_wrong_shape_or_dtype_raises(stream: TactileFeatureStream, bad: object) -> None:
    with pytest.raises(InputError):
        stream.update(bad)  # type: ignore[arg-type]


def test_nan_is_named_in_the_message(stream: TactileFeatureStream) -> None:
    with pytest.raises(InputError, match="NaN"):
        stream.update(np.full((240, 320, 3), np.nan, np.float32))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("frame", "word"),
    [(np.zeros((240, 320, 3), np.uint8), "black"), (np.full((240, 320, 3), 255, np.uint8), "saturated")],
)
def test_black_or_saturated_frame_is_invalid(
    stream: TactileFeatureStream, frame: np.ndarray, word: str
) -> None:
    f = stream.update(frame)
    assert not f.valid
    assert word in f.reason
    assert np.isnan(f.contact_area_px) and np.isnan(f.marker_signal_px)


def test_frame_without_markers_loses_tracking(stream: TactileFeatureStream) -> None:
    rng = np.random.default_rng(3)
    frame = np.clip(rng.normal(150, 6, (240, 320, 3)), 0, 255).astype(np.uint8)
    f = stream.update(frame)
    assert not f.valid and "tracking lost" in f.reason
    # the stream recovers on the next good frame
    assert stream.update(synthetic_grid_frame()).valid


def test_tracker_can_raise_on_lost() -> None:
    tracker = MarkerTracker()
    tracker.reset(synthetic_grid_frame())
    rng = np.random.default_rng(4)
    frame = np.clip(rng.normal(150, 6, (240, 320, 3)), 0, 255).astype(np.uint8)
    with pytest.raises(TrackingLostError):
        tracker.track(frame, raise_on_lost=True)


def test_reference_must_show_markers() -> None:
    with pytest.raises(InputError):
        TactileFeatureStream().reset(np.full((240, 320, 3), 128, np.uint8))
    with pytest.raises(InputError):
        TactileFeatureStream().reset(np.zeros((240, 320, 3), np.uint8))


def test_depth_source_needs_a_calibration() -> None:
    with pytest.raises(InputError, match="calibration"):
        TactileFeatureStream(FeatureConfig(contact_source="depth"))


def test_fake_timer_gives_reproducible_latency() -> None:
    ticks = iter(np.arange(0.0, 100.0, 0.001))
    s = TactileFeatureStream(timer=lambda: float(next(ticks)))
    s.reset(synthetic_grid_frame())
    f = s.update(synthetic_grid_frame(shift_px=(0.5, 0.0)))
    assert f.latency_ms == pytest.approx(1.0)
