"""Marker detection and tracking on the authors' real GelSight frames (skips without ../shared).

Every object folder: the first frame of a handful of trials (spread over the folder) must show at
least 95 % of the marker grid, and all markers must stay tracked over the trial's 10 frames.
The grid size is judged independently of the detector's own lattice: against the no-contact
frames of the ``empty`` folder, whose markers are counted on a plain connected-component pass.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from letac.tactile.features import TactileFeatureStream
from letac.tactile.markers import MarkerTracker

OBJECTS = (
    "3D_printing_1",
    "3D_printing_2",
    "3D_printing_3",
    "hard_rubber",
    "soft_rubber_1",
    "soft_rubber_2",
    "gel",
)
TRIALS_PER_OBJECT = 4


def _read(path: Path) -> np.ndarray:
    bgr = cv2.imread(str(path))
    assert bgr is not None, path
    return np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


def _trial_frames(folder: Path) -> list[np.ndarray]:
    return [_read(p) for p in sorted(folder.glob("*.jpg"))]


def _sample_trials(real_dev_dir: Path, obj: str, n: int) -> list[Path]:
    trials = sorted(p for p in (real_dev_dir / obj).iterdir() if p.is_dir())
    idx = np.linspace(0, len(trials) - 1, n).round().astype(int)
    return [trials[i] for i in idx]


def _simple_count(image: np.ndarray) -> int:
    """Markers whole inside the view by a plain threshold + connected components (reference count)."""
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    bg = cv2.medianBlur(gray, 15)
    dark = cv2.subtract(bg, gray)
    binary = (dark > 25).astype(np.uint8)
    _, _, stats, cents = cv2.connectedComponentsWithStats(binary)
    h, w = gray.shape
    area = stats[1:, cv2.CC_STAT_AREA]
    c = cents[1:]
    inside = (c[:, 0] > 5) & (c[:, 0] < w - 6) & (c[:, 1] > 5) & (c[:, 1] < h - 6)
    return int(np.count_nonzero((area >= 4) & (area < 150) & inside))


@pytest.fixture
def grid_size(real_dev_dir: Path) -> int:
    counts = [_simple_count(_trial_frames(t)[0]) for t in _sample_trials(real_dev_dir, "empty", 5)]
    return int(np.median(counts))


def test_grid_size_of_the_real_sensor(real_dev_dir: Path, grid_size: int) -> None:
    """The reference count agrees with the README's 'about 140 dots'."""
    assert 125 <= grid_size <= 150


@pytest.mark.parametrize("obj", OBJECTS)
def test_markers_found_and_tracked_in_every_object_folder(
    real_dev_dir: Path, grid_size: int, obj: str
) -> None:
    for trial in _sample_trials(real_dev_dir, obj, TRIALS_PER_OBJECT):
        frames = _trial_frames(trial)
        assert len(frames) == 10
        tracker = MarkerTracker()
        grid = tracker.reset(frames[0])
        assert tracker.n_markers >= 0.95 * grid_size, (trial.name, tracker.n_markers, grid_size)
        assert grid.coverage >= 0.95, (trial.name, grid.coverage)
        prev = tracker.reference_px
        for frame in frames[1:]:
            result = tracker.track(frame)
            assert result.ok, (trial.name, result.reason)
            assert result.valid_fraction >= 0.95, (trial.name, result.valid_fraction)
            # frames of one trial are 1/60 s apart: no marker jumps by a grid spacing
            step = np.hypot(*(result.positions_px - prev).T)
            assert float(step.max()) < 0.5 * min(grid.spacing_px)
            prev = result.positions_px


def test_stream_on_real_frames_gives_valid_features(real_dev_dir: Path) -> None:
    """Reference from an empty frame, then contact frames: valid c, d; contact shows up."""
    ref = _trial_frames(_sample_trials(real_dev_dir, "empty", 1)[0])[0]
    stream = TactileFeatureStream()
    stream.reset(ref)
    empty_next = _trial_frames(_sample_trials(real_dev_dir, "empty", 3)[2])[0]
    f0 = stream.update(empty_next)
    assert f0.valid
    for obj in ("3D_printing_1", "hard_rubber"):
        stream.reset(ref)
        feats = [stream.update(f) for f in _trial_frames(_sample_trials(real_dev_dir, obj, 3)[1])]
        assert all(f.valid for f in feats), [f.reason for f in feats]
        assert min(f.contact_area_px for f in feats) > f0.contact_area_px
