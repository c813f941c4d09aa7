"""Sub-pixel accuracy on synthetic frames whose marker centres are known in closed form.

Gaussian dots on a square grid, independent of the simulator's renderer; every marker shifted by
the same (dx, dy): each tracked position must move by it, and d must equal n |(dx, dy)|.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from letac.tactile.markers import MarkerTracker

SHAPE = (160, 200)
SPACING = 20.0


def _frame(shift: tuple[float, float], gain: float = 1.0) -> np.ndarray:
    h, w = SHAPE
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    dark = np.zeros((h, w))
    for cy in np.arange(SPACING / 2, h, SPACING):
        for cx in np.arange(SPACING / 2, w, SPACING):
            dark += np.exp(-((xs - cx - shift[0]) ** 2 + (ys - cy - shift[1]) ** 2) / (2 * 1.6**2))
    base = np.array([150.0, 165.0, 110.0]) * gain
    img = base[None, None, :] * (1.0 - 0.75 * np.clip(dark, 0, 1))[..., None]
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


TRACKER = MarkerTracker()
TRACKER.reset(_frame((0.0, 0.0)))
REFERENCE = TRACKER.reference_px.copy()


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    dx=st.floats(min_value=-3.0, max_value=3.0),
    dy=st.floats(min_value=-3.0, max_value=3.0),
    gain=st.floats(min_value=0.7, max_value=1.3),
)
def test_uniform_shift_is_measured_to_a_tenth_of_a_pixel(dx: float, dy: float, gain: float) -> None:
    tracker = MarkerTracker()
    tracker.reset(_frame((0.0, 0.0)))
    result = tracker.track(_frame((dx, dy), gain))
    assert result.ok
    # markers whose window stays inside the image are all tracked
    inner = (REFERENCE[:, 0] > 9) & (REFERENCE[:, 0] < SHAPE[1] - 10)
    inner &= (REFERENCE[:, 1] > 9) & (REFERENCE[:, 1] < SHAPE[0] - 10)
    assert result.valid[inner].all()
    err = result.displacement_px[result.valid] - np.array([dx, dy])
    assert float(np.abs(err).max()) < 0.1
    n = int(result.valid.sum())
    assert abs(result.marker_signal_px - n * np.hypot(dx, dy)) < 0.05 * n + 1e-9
