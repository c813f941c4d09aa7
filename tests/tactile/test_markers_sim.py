"""Marker tracking against simulator ground truth: displacement error, recall, d, robustness."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from letac.bench.tactile import press_ramp
from letac.tactile.markers import MarkerTracker, detect_markers, fit_grid, marker_signal_px
from letac.types import ContactPatch, SurfaceKind, SurfaceSpec


def _match(tracker: MarkerTracker, truth_ref_px: np.ndarray) -> np.ndarray:
    """Index of the true marker nearest each tracked reference marker (must be < 0.5 px away)."""
    d = np.hypot(*(tracker.reference_px[:, None, :] - truth_ref_px[None, :, :]).transpose(2, 0, 1))
    assert float(d.min(axis=1).max()) < 0.5
    return np.asarray(d.argmin(axis=1))


def _errors_and_recall(
    renderer: Any, patches: list[ContactPatch], frames_per_press: int
) -> tuple[np.ndarray, list[float]]:
    errors: list[np.ndarray] = []
    recalls: list[float] = []
    seq = 1
    for patch in patches:
        tracker = MarkerTracker()
        ref = renderer.reference_frame()
        tracker.reset(ref.image)
        j = _match(tracker, ref.truth.marker_ref_px)
        for p in press_ramp(patch, frames_per_press):
            frame = renderer.render(p, seq=seq)
            seq += 1
            result = tracker.track(frame.image)
            assert result.ok, result.reason
            true_px = frame.truth.marker_px[j]
            err = np.hypot(*(result.positions_px - true_px).T)
            visible = frame.truth.marker_visible[j]
            errors.append(err[result.valid & visible])
            recalls.append(float(np.mean(result.valid[visible] & (err[visible] < 1.0))))
    return np.concatenate(errors), recalls


def test_reference_grid_matches_the_simulator(renderer: Any) -> None:
    ref = renderer.reference_frame()
    pos, _ = detect_markers(ref.image)
    grid = fit_grid(pos, ref.image.shape[:2])
    assert len(pos) == len(ref.truth.marker_ref_px)
    assert grid.coverage == 1.0
    tracker = MarkerTracker()
    tracker.reset(ref.image)
    j = _match(tracker, ref.truth.marker_ref_px)
    err = np.hypot(*(tracker.reference_px - ref.truth.marker_ref_px[j]).T)
    assert float(np.median(err)) < 0.15


def test_displacement_error_and_recall_with_shear(renderer: Any, sim: Any) -> None:
    """Issue figures: median error <= 0.3 px, p95 <= 1 px, recall >= 98 % (no gross slip)."""
    patches = sim.rigid_patches(6, seed=11, shear_std_mm=0.3)
    errors, recalls = _errors_and_recall(renderer, patches, frames_per_press=6)
    assert float(np.median(errors)) <= 0.3
    assert float(np.percentile(errors, 95)) <= 1.0
    assert min(recalls) >= 0.98


def test_partial_slip_is_tracked(renderer: Any, sim: Any) -> None:
    """Cattaneo-Mindlin partial slip (rim lags, stick ratio 0.4) is not gross slip: still tracked."""
    base = sim.rigid_patches(3, seed=5, shear_std_mm=0.3)
    patches = [
        ContactPatch(
            surface=p.surface,
            gel_depth_mm=p.gel_depth_mm,
            squeeze_mm=p.squeeze_mm,
            conformity=p.conformity,
            center_mm=p.center_mm,
            shear_mm=p.shear_mm,
            stick_ratio=0.4,
        )
        for p in base
    ]
    errors, recalls = _errors_and_recall(renderer, patches, frames_per_press=5)
    assert float(np.median(errors)) <= 0.3
    assert min(recalls) >= 0.98


def test_marker_signal_matches_truth(renderer: Any, sim: Any) -> None:
    """d from tracking equals d from the true displacements of the same markers (within 2 %)."""
    patch = sim.rigid_patches(1, seed=3, shear_std_mm=0.0)[0]
    patch = ContactPatch(
        surface=patch.surface,
        gel_depth_mm=patch.gel_depth_mm,
        squeeze_mm=patch.squeeze_mm,
        conformity=0.0,
        center_mm=patch.center_mm,
        shear_mm=(0.3, -0.15),
    )
    tracker = MarkerTracker()
    ref = renderer.reference_frame()
    tracker.reset(ref.image)
    j = _match(tracker, ref.truth.marker_ref_px)
    for p in press_ramp(patch, 4):
        frame = renderer.render(p, seq=3)
        result = tracker.track(frame.image)
    true_disp = frame.truth.marker_disp_px[j]
    d_true = marker_signal_px(true_disp, result.valid)
    assert d_true > 20.0  # a real shear signal
    assert result.marker_signal_px == pytest.approx(d_true, rel=0.02)


def test_lighting_change_does_not_break_tracking(renderer: Any, sim: Any) -> None:
    """Frames from a dimmer, differently lit sensor (same gel) track against the old reference."""
    from dataclasses import replace

    from letac.tactile import render

    dim = render.GelSightRenderer(replace(renderer.config, light_gain=0.7, background_gain=0.8))
    tracker = MarkerTracker()
    ref = renderer.reference_frame()
    tracker.reset(ref.image)
    j = _match(tracker, ref.truth.marker_ref_px)
    for i, p in enumerate(sim.rigid_patches(3, seed=8)):
        frame = dim.render(p, seq=i)
        result = tracker.track(frame.image)
        assert result.ok, result.reason
        err = np.hypot(*(result.positions_px - frame.truth.marker_px[j]).T)
        assert float(np.median(err[result.valid])) < 0.3
        assert float(np.mean(result.valid)) >= 0.98


def test_markers_leaving_the_view_are_invalid_not_wrong(renderer: Any) -> None:
    """A contact at the edge with strong shear pushes rim markers out: they go invalid, the rest track."""
    patch = ContactPatch(
        surface=SurfaceSpec(kind=SurfaceKind.SPHERE, radius_mm=8.0),
        gel_depth_mm=0.6,
        squeeze_mm=0.6,
        conformity=0.0,
        center_mm=(9.5, 0.0),
        shear_mm=(1.0, 0.0),
    )
    tracker = MarkerTracker()
    ref = renderer.reference_frame()
    tracker.reset(ref.image)
    j = _match(tracker, ref.truth.marker_ref_px)
    for p in press_ramp(patch, 6):
        frame = renderer.render(p, seq=2)
        result = tracker.track(frame.image)
        assert result.ok
        err = np.hypot(*(result.positions_px - frame.truth.marker_px[j]).T)
        # every marker reported valid is where the simulator put it
        assert float(err[result.valid].max()) < 1.0
        # markers the simulator says left the view are not reported valid
        assert not np.any(result.valid & ~frame.truth.marker_visible[j])
    assert int(np.count_nonzero(~frame.truth.marker_visible)) >= 2  # some did leave


def test_tracking_is_deterministic(renderer: Any, sim: Any) -> None:
    frames = [renderer.render(p, seq=i).image for i, p in enumerate(sim.rigid_patches(3, seed=2))]
    runs = []
    for _ in range(2):
        tracker = MarkerTracker()
        tracker.reset(renderer.reference_frame().image)
        runs.append([tracker.track(f).positions_px for f in frames])
    for a, b in zip(runs[0], runs[1], strict=True):
        np.testing.assert_array_equal(a, b)
