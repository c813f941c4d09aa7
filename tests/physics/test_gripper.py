"""Gripper dynamics: limits are respected, targets are reached, the force limit stalls the fingers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from letac.errors import ConfigError
from letac.physics.gripper import GripperDynamics, GripperLimits


def _spring(contact_width_mm: float, stiffness_n_mm: float):
    """Reaction of a linear spring object touching at ``contact_width_mm`` (independent reference)."""

    def reaction(width_mm: float) -> float:
        return max(0.0, contact_width_mm - width_mm) * stiffness_n_mm

    return reaction


def test_free_motion_respects_speed_and_acceleration_limits_and_lands_on_target() -> None:
    lim = GripperLimits()
    g = GripperDynamics(lim, width_mm=110.0)
    g.set_target(10.0)
    widths, speeds = [g.width_mm], [g.speed_mm_s]
    for _ in range(2000):
        s = g.step(1e-3)
        widths.append(s.width_mm)
        speeds.append(s.speed_mm_s)
    v = np.array(speeds)
    assert np.max(np.abs(v)) <= lim.max_speed_mm_s + 1e-9
    accel = np.diff(v) / 1e-3
    assert np.max(np.abs(accel)) <= lim.max_accel_mm_s2 * (1 + 1e-9)
    assert widths[-1] == pytest.approx(10.0, abs=1e-9)
    # monotone approach: no overshoot
    assert np.all(np.diff(widths) <= 1e-12)
    assert min(widths) >= 10.0 - 1e-9
    # the time-optimal profile reaches the cruise speed
    assert np.max(np.abs(v)) == pytest.approx(lim.max_speed_mm_s, rel=1e-6)
    # kinematics: width change equals the integral of speed (semi-implicit Euler)
    assert widths[-1] - widths[0] == pytest.approx(float(np.sum(v[1:]) * 1e-3), abs=1e-9)


def test_commanded_speed_and_acceleration_are_capped() -> None:
    g = GripperDynamics(width_mm=50.0)
    g.set_target(20.0, speed_mm_s=15.0)
    g.set_acceleration(100.0)
    v = [g.speed_mm_s]
    for _ in range(4000):
        v.append(g.step(1e-3).speed_mm_s)
    va = np.array(v)
    assert np.max(np.abs(va)) <= 15.0 + 1e-9
    assert np.max(np.abs(np.diff(va))) <= 100.0 * 1e-3 * (1 + 1e-9)
    assert g.width_mm == pytest.approx(20.0, abs=1e-9)


def test_large_step_is_split_into_substeps() -> None:
    a = GripperDynamics(width_mm=80.0)
    b = GripperDynamics(width_mm=80.0)
    a.set_target(30.0)
    b.set_target(30.0)
    for _ in range(20):
        a.step(5e-3)
    for _ in range(100):
        b.step(1e-3)
    assert a.width_mm == pytest.approx(b.width_mm, abs=1e-9)
    assert a.time_s == pytest.approx(b.time_s)


@pytest.mark.parametrize("force_limit_n", [10.0, 40.0, 80.0])
def test_force_limit_stalls_fingers_where_reaction_equals_limit(force_limit_n: float) -> None:
    g = GripperDynamics(width_mm=60.0)
    g.set_force_limit(force_limit_n)
    g.set_target(0.0, speed_mm_s=50.0)
    reaction = _spring(40.0, 5.0)
    forces = []
    for _ in range(3000):
        g.step(1e-3, reaction)
        forces.append(g.true_force_n)
    assert max(forces) <= force_limit_n + 1e-3
    assert g.true_force_n == pytest.approx(force_limit_n, abs=1e-3)
    assert g.width_mm == pytest.approx(40.0 - force_limit_n / 5.0, abs=1e-3)
    assert g.blocked


def test_force_limit_is_clipped_to_the_gripper_range() -> None:
    g = GripperDynamics()
    g.set_force_limit(500.0)
    assert g.force_limit_n == 80.0
    g.set_force_limit(0.1)
    assert g.force_limit_n == 5.0


def test_fingers_give_way_when_the_limit_is_lowered() -> None:
    g = GripperDynamics(width_mm=40.0)
    reaction = _spring(40.0, 5.0)
    g.set_target(30.0)
    for _ in range(500):
        g.step(1e-3, reaction)
    assert g.true_force_n == pytest.approx(50.0, abs=1e-6)
    g.set_force_limit(20.0)
    for _ in range(500):
        g.step(1e-3, reaction)
    assert g.true_force_n <= 20.0 + 1e-3
    assert g.width_mm == pytest.approx(36.0, abs=1e-3)


def test_no_force_without_contact_and_noise_statistics() -> None:
    g = GripperDynamics(width_mm=80.0, rng=np.random.default_rng(3))
    g.set_target(50.0)
    readings = []
    for _ in range(4000):
        g.step(1e-3, _spring(40.0, 5.0))
        assert g.true_force_n == 0.0
        readings.append(g.state.force_n)
    r = np.array(readings)
    assert abs(float(np.mean(r))) < 0.02
    assert float(np.std(r)) == pytest.approx(0.15, rel=0.1)
    # one noise draw per step: reading twice gives the same value
    assert g.state.force_n == g.state.force_n


def test_same_seed_same_trajectory_bit_for_bit() -> None:
    def run(seed: int) -> list[tuple[float, float, float]]:
        g = GripperDynamics(width_mm=70.0, rng=np.random.default_rng(seed))
        g.set_target(20.0, 80.0)
        out = []
        for i in range(800):
            if i == 300:
                g.set_force_limit(12.0)
            s = g.step(1e-3, _spring(45.0, 3.0))
            out.append((s.width_mm, s.speed_mm_s, s.force_n))
        return out

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_stop_holds_after_decelerating() -> None:
    g = GripperDynamics(width_mm=100.0)
    g.set_target(0.0)
    for _ in range(50):
        g.step(1e-3)
    g.stop()
    for _ in range(500):
        g.step(1e-3)
    w = g.width_mm
    g.step(1e-3)
    assert g.width_mm == w and g.speed_mm_s == 0.0


def test_invalid_limits_and_inputs() -> None:
    with pytest.raises(ConfigError, match="max_speed_mm_s"):
        GripperLimits(max_speed_mm_s=-1.0)
    with pytest.raises(ConfigError, match="width_mm"):
        GripperDynamics(width_mm=200.0)
    g = GripperDynamics()
    with pytest.raises(ValueError):
        g.step(-1.0)
    g.set_target(math.nan)
    assert g.target_width_mm == 110.0
