"""Arm trajectories: the paper's peak values, smoothness checked by finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from letac.physics import trajectories


@pytest.mark.parametrize(
    ("traj", "peaks"),
    [
        (trajectories.transport(), (1.40, 3.82)),
        (trajectories.shaking(), (1.38, 8.15)),
        (trajectories.collision(), (0.47, 0.65)),
    ],
)
def test_peaks_match_the_paper(traj: trajectories.ArmTrajectory, peaks: tuple[float, float]) -> None:
    v, a = traj.peaks(dt_s=2e-4)
    assert v == pytest.approx(peaks[0], rel=1e-3)
    assert a == pytest.approx(peaks[1], rel=1e-3)


@pytest.mark.parametrize(
    "traj",
    [trajectories.transport(), trajectories.shaking(), trajectories.collision(), trajectories.hold(1.0)],
)
def test_velocity_and_acceleration_are_derivatives(traj: trajectories.ArmTrajectory) -> None:
    h = 1e-5
    for t in np.linspace(0.01, traj.duration_s - 0.01, 37):
        s0, s1, s2 = traj.sample(t - h), traj.sample(t), traj.sample(t + h)
        for k in range(3):
            fd_v = (s2.position_m[k] - s0.position_m[k]) / (2 * h)
            fd_a = (s2.velocity_m_s[k] - s0.velocity_m_s[k]) / (2 * h)
            assert fd_v == pytest.approx(s1.velocity_m_s[k], abs=1e-6)
            assert fd_a == pytest.approx(s1.acceleration_m_s2[k], abs=2e-3)


def test_rest_before_and_after() -> None:
    tr = trajectories.shaking()
    before, after = tr.sample(-1.0), tr.sample(tr.duration_s + 1.0)
    assert before.velocity_m_s == (0.0, 0.0, 0.0) and after.acceleration_m_s2 == (0.0, 0.0, 0.0)
    # shaking returns to its start
    assert all(abs(p) < 1e-12 for p in after.position_m)


def test_collision_obstacle_is_reached_before_the_stroke_ends() -> None:
    tr = trajectories.collision(overtravel_mm=12.0)
    assert tr.obstacle_height_m is not None and tr.obstacle_above
    top = max(tr.sample(t).position_m[2] for t in np.linspace(0, tr.duration_s, 2000))
    assert top - tr.obstacle_height_m == pytest.approx(0.012, abs=1e-4)


def test_data_collection_load() -> None:
    fx, fy = trajectories.data_collection_load_n(35.0, 21.0)
    assert math.hypot(fx, fy) == pytest.approx(12.0)
    rng = np.random.default_rng(0)
    offs = [trajectories.sample_collection_offsets_mm(rng) for _ in range(200)]
    assert all(abs(x) < 35 and abs(y) < 21 for x, y in offs)
