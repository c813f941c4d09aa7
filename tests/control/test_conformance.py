"""The one conformance suite every registered controller passes (DESIGN.md rule 8).

Checks, for each name in the registry: commands are finite and inside the controller's declared
limits, the same seed and observations give the same commands bit for bit, a reset returns the
controller to its fresh behaviour, and missing, invalid or hostile input never raises.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from letac.control.registry import CONTROLLER_NAMES, make_controller
from letac.errors import ConfigError
from letac.interfaces import Controller
from letac.types import GripperState, Observation, TactileFeatures, WidthCommand

from .conftest import build, random_observations

START = GripperState(time_s=0.0, width_mm=45.0, speed_mm_s=0.0, force_n=0.0)


def _commands(ctrl: Controller, seed: int, n: int, adversarial: bool = True) -> list[WidthCommand]:
    ctrl.reset(START, seed=seed)
    return [ctrl.step(obs) for obs in random_observations(seed, n, adversarial=adversarial)]


def _check_limits(ctrl: Controller, obs: Observation, cmd: WidthCommand, last_width: float) -> None:
    lo, hi = ctrl.width_limits_mm  # type: ignore[attr-defined]
    speed_limit = ctrl.speed_limit_mm_s  # type: ignore[attr-defined]
    measured = obs.gripper.width_mm if math.isfinite(obs.gripper.width_mm) else -math.inf
    assert isinstance(cmd, WidthCommand)
    assert math.isfinite(cmd.width_mm)
    assert lo <= cmd.width_mm <= max(hi, min(measured, last_width)) + 1e-9
    assert cmd.speed_mm_s is not None and math.isfinite(cmd.speed_mm_s)
    assert 0.0 < cmd.speed_mm_s <= speed_limit + 1e-9


def test_registry_names_and_protocol() -> None:
    for name in CONTROLLER_NAMES:
        if name == "letac":
            continue
        ctrl = make_controller(name)
        assert isinstance(ctrl, Controller)
        assert ctrl.name == name
        assert ctrl.rate_hz == pytest.approx(60.0)
    with pytest.raises(ConfigError, match="choose one of"):
        make_controller("nope")
    with pytest.raises(ConfigError, match="--checkpoint"):
        make_controller("letac")


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_commands_inside_limits(name: str) -> None:
    ctrl = build(name)
    assert isinstance(ctrl, Controller)
    ctrl.reset(START, seed=3)
    last = START.width_mm
    for obs in random_observations(3, 600):
        cmd = ctrl.step(obs)
        _check_limits(ctrl, obs, cmd, last)
        last = cmd.width_mm


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_deterministic_for_a_seed(name: str) -> None:
    a = _commands(build(name), seed=11, n=300)
    b = _commands(build(name), seed=11, n=300)
    assert a == b


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_reset_restores_fresh_behaviour(name: str) -> None:
    used = build(name)
    _commands(used, seed=5, n=200)  # drive it somewhere
    again = _commands(used, seed=7, n=200)
    fresh = _commands(build(name), seed=7, n=200)
    assert again == fresh


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_missing_or_invalid_input_holds_without_raising(name: str) -> None:
    ctrl = build(name)
    ctrl.reset(START, seed=0)
    # closing towards an object with good data first
    last = None
    for obs in random_observations(1, 60, adversarial=False):
        last = ctrl.step(obs)
    assert last is not None
    base = Observation(time_s=2.0, gripper=GripperState(2.0, 40.0, 0.0, 4.0))
    hostile = [
        base,  # no frame, no features
        Observation(time_s=2.0, gripper=base.gripper, features=TactileFeatures(math.nan, 1.0)),
        Observation(time_s=2.0, gripper=base.gripper, features=TactileFeatures(100.0, 1.0, valid=False)),
        Observation(time_s=math.nan, gripper=base.gripper),
        Observation(time_s=2.0, gripper=GripperState(math.nan, math.nan, math.nan, math.nan)),
        Observation(time_s=math.inf, gripper=GripperState(2.0, math.inf, -math.inf, math.inf)),
    ]
    for obs in hostile:
        cmd = ctrl.step(obs)
        _check_limits(ctrl, obs, cmd, last.width_mm)
        if ctrl.uses_tactile and getattr(ctrl, "in_contact", True) and obs.features is None:
            assert cmd.width_mm == pytest.approx(last.width_mm)  # holds
        last = cmd


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_closes_from_open_without_contact(name: str) -> None:
    if name == "hold":
        pytest.skip("hold does not close by design")
    from letac.types import TactileFrame

    from .conftest import reference_image

    ctrl = build(name)
    ctrl.reset(START, seed=0)
    width = START.width_mm
    for k in range(30):
        t = k / ctrl.rate_hz
        obs = Observation(
            time_s=t,
            gripper=GripperState(t, width, 0.0, 0.0),
            frame=TactileFrame(reference_image(), t, k),
            features=TactileFeatures(0.0, 0.0),
        )
        cmd = ctrl.step(obs)
        width = cmd.width_mm  # ideal gripper
    assert width < START.width_mm - 0.1
    assert np.isfinite(width)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_every_registered_controller_satisfies_the_protocol(name: str) -> None:
    """The loop and the watchdog read uses_tactile, fallback_count and diagnostics() directly."""
    ctrl = build(name)
    assert isinstance(ctrl, Controller)
    assert isinstance(ctrl.uses_tactile, bool) and ctrl.fallback_count == 0
    assert all(isinstance(k, str) for k in ctrl.diagnostics())
