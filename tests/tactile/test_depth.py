"""Depth reconstruction: Poisson integration against closed forms, ball-press calibration against
simulator truth, and calibration files (round trip, refusal of other sensor sizes and of overwrite)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from letac.errors import DataError, InputError
from letac.tactile.depth import (
    BallPress,
    DepthCalibration,
    DepthReconstructor,
    calibrate_from_ball_presses,
    locate_ball_press,
    poisson_integrate,
    sphere_gradients,
)


def _forward_gradients(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    gx = np.zeros_like(z)
    gy = np.zeros_like(z)
    gx[:, :-1] = z[:, 1:] - z[:, :-1]
    gy[:-1, :] = z[1:, :] - z[:-1, :]
    return gx, gy


def test_poisson_recovers_a_surface_from_its_gradients() -> None:
    """A bump that vanishes on the border is recovered to rounding from its forward differences."""
    h, w = 60, 80
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    z = 5.0 * np.exp(-((xs - 37.3) ** 2 / 90.0 + (ys - 28.1) ** 2 / 60.0))
    z[0, :] = z[-1, :] = z[:, 0] = z[:, -1] = 0.0
    gx, gy = _forward_gradients(z)
    np.testing.assert_allclose(poisson_integrate(gx, gy), z, atol=1e-9)


def test_poisson_is_least_squares_for_inconsistent_fields(rng: np.random.Generator) -> None:
    """With noise added, the solution's residual is orthogonal to every gradient field (normal equations)."""
    h, w = 30, 40
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    z = np.sin(np.pi * xs / (w - 1)) * np.sin(np.pi * ys / (h - 1))
    gx, gy = _forward_gradients(z)
    gx += rng.normal(0, 0.05, gx.shape)
    gy += rng.normal(0, 0.05, gy.shape)
    gx[:, -1] = 0.0
    gy[-1, :] = 0.0
    sol = poisson_integrate(gx, gy)
    sx, sy = _forward_gradients(sol)
    rx, ry = sx - gx, sy - gy
    # directional derivative of the least-squares cost along a random interior perturbation
    for _ in range(3):
        v = np.zeros((h, w))
        v[1:-1, 1:-1] = rng.normal(size=(h - 2, w - 2))
        vx, vy = _forward_gradients(v)
        rx_ = rx.copy()
        ry_ = ry.copy()
        rx_[:, -1] = 0.0
        ry_[-1, :] = 0.0
        vx[:, -1] = 0.0
        vy[-1, :] = 0.0
        assert abs(float(np.sum(rx_ * vx + ry_ * vy))) < 1e-8 * float(np.sum(vx**2 + vy**2))


def test_poisson_rejects_bad_fields() -> None:
    with pytest.raises(InputError):
        poisson_integrate(np.zeros((5, 5)), np.zeros((5, 6)))
    with pytest.raises(InputError):
        poisson_integrate(np.full((5, 5), np.nan), np.zeros((5, 5)))


def test_sphere_gradients_are_the_derivative_of_the_sphere() -> None:
    z, gx, gy, inside = sphere_gradients((80, 100), (50.3, 40.7), 20.0, 60.0)
    # central differences inside, away from the rim
    cx = (z[:, 2:] - z[:, :-2]) / 2.0
    ok = inside[:, 1:-1] & inside[:, 2:] & inside[:, :-2]
    np.testing.assert_allclose(cx[ok], gx[:, 1:-1][ok], atol=2e-3)
    assert z.max() == pytest.approx(60.0 - np.sqrt(60.0**2 - 20.0**2), rel=1e-3)
    del gy


def test_ball_press_is_located(renderer: Any, sim: Any) -> None:
    ref = renderer.reference_frame().image
    w, h = renderer.config.width_px, renderer.config.height_px
    for i, (c, d) in enumerate(sim.calibration_presses):
        press = locate_ball_press(renderer.render(sim.ball_patch(4.0, d, c), seq=i).image, ref, 4.0)
        true_c = ((w - 1) / 2 + c[0] / sim.mm_per_px, (h - 1) / 2 + c[1] / sim.mm_per_px)
        a_px = np.sqrt(4.0**2 - (4.0 - d) ** 2) / sim.mm_per_px
        assert np.hypot(press.center_px[0] - true_c[0], press.center_px[1] - true_c[1]) < 1.5
        assert abs(press.contact_radius_px - a_px) < 0.25 * a_px


@pytest.mark.parametrize(
    ("radius_mm", "depth_mm", "center_mm"),
    [(6.0, 0.5, (1.0, 0.5)), (10.0, 0.4, (-1.0, 0.0)), (3.0, 0.3, (-1.0, 0.5))],
)
def test_depth_rmse_on_a_sphere_press(
    renderer: Any,
    sim: Any,
    calibration: DepthCalibration,
    radius_mm: float,
    depth_mm: float,
    center_mm: tuple[float, float],
) -> None:
    """Issue figure: depth RMSE within 10 % of the peak indentation (over the contact, and overall)."""
    ref = renderer.reference_frame().image
    frame = renderer.render(sim.ball_patch(radius_mm, depth_mm, center_mm), seq=12)
    depth = DepthReconstructor(calibration, ref).depth_mm(frame.image)
    truth = frame.truth.depth_mm
    peak = float(truth.max())
    err = depth - truth
    contact = frame.truth.contact_mask
    assert float(np.sqrt(np.mean(err[contact] ** 2))) <= 0.10 * peak
    assert float(np.sqrt(np.mean(err**2))) <= 0.10 * peak
    assert float(depth.max()) == pytest.approx(peak, rel=0.15)


def test_no_contact_gives_flat_depth(renderer: Any, calibration: DepthCalibration) -> None:
    ref = renderer.reference_frame().image
    depth = DepthReconstructor(calibration, ref).depth_mm(renderer.render(None, seq=4).image)
    assert float(np.abs(depth).max()) < 0.03


def test_calibration_round_trip(tmp_path: Path, calibration: DepthCalibration) -> None:
    path = tmp_path / "calib.npz"
    calibration.save(path)
    loaded = DepthCalibration.load(path, expected_shape=calibration.image_shape)
    np.testing.assert_array_equal(loaded.coef_gx, calibration.coef_gx)
    np.testing.assert_array_equal(loaded.coef_gy, calibration.coef_gy)
    assert loaded.image_shape == calibration.image_shape
    assert loaded.mm_per_px == calibration.mm_per_px
    with pytest.raises(DataError, match="exists"):
        calibration.save(path)
    calibration.save(path, force=True)


def test_calibration_from_another_sensor_size_is_refused(
    tmp_path: Path, renderer: Any, calibration: DepthCalibration
) -> None:
    path = tmp_path / "calib.npz"
    calibration.save(path)
    with pytest.raises(InputError, match="recalibrate"):
        DepthCalibration.load(path, expected_shape=(224, 224))
    with pytest.raises(InputError, match="recalibrate"):
        DepthReconstructor(calibration, np.zeros((224, 224, 3), np.uint8))


def test_foreign_or_missing_calibration_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="not found"):
        DepthCalibration.load(tmp_path / "nope.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not an npz")
    with pytest.raises(DataError):
        DepthCalibration.load(bad)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(DataError):
        DepthCalibration.load(other)


def test_calibration_needs_presses(renderer: Any) -> None:
    ref = renderer.reference_frame().image
    with pytest.raises(InputError):
        calibrate_from_ball_presses(ref, [], 0.063)
    press = BallPress(
        image=np.zeros((10, 10, 3), np.uint8), center_px=(5, 5), contact_radius_px=3, ball_radius_mm=4
    )
    with pytest.raises(InputError):
        calibrate_from_ball_presses(ref, [press], 0.063)
