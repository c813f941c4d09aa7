"""One owner per concern inside a controller's tick: the width limits are applied once, in
``HoldingController.step`` (an MPC's ReachGoal gets the speed of the travel left after the limit),
and LeTac-MPC reuses its embedding by the loop's freshness stamp, not a ``seq`` of its own."""

from __future__ import annotations

import numpy as np
import pytest

from letac.control.base import HoldingController, ReachGoal
from letac.control.letac_mpc import LeTacMPCController
from letac.control.standin import standin_model
from letac.types import GripperState, Observation, TactileFeatures, TactileFrame, WidthCommand

from .conftest import reference_image


class _Goal(HoldingController):
    """A law that returns whatever goal the test sets (box 10-70 mm, speed limit 100 mm/s)."""

    name = "goal"
    width_limits_mm = (10.0, 70.0)
    speed_limit_mm_s = 100.0

    def __init__(self) -> None:
        super().__init__()
        self.goal: WidthCommand | ReachGoal | None = None

    def _control(self, observation: Observation) -> WidthCommand | ReachGoal | None:
        return self.goal


def _obs(width_mm: float, t: float = 0.0) -> Observation:
    return Observation(t, GripperState(t, width_mm, 0.0, 0.0))


@pytest.mark.parametrize(
    ("measured", "goal_mm", "sent_mm", "speed"),
    [
        (40.0, 39.0, 39.0, 25.0),  # inside the box: |39 - 40| / 0.04
        (40.0, 90.0, 70.0, 100.0),  # opening past the box: limited to 70, (70 - 40) / 0.04 = 750 -> 100
        (40.0, 5.0, 10.0, 100.0),  # closing past the box: limited to 10
        (40.0, 40.001, 40.001, 0.5),  # a tiny travel: the minimum speed
    ],
)
def test_reach_goal_speed_follows_the_limited_width(
    measured: float, goal_mm: float, sent_mm: float, speed: float
) -> None:
    ctrl = _Goal()
    ctrl.reset(GripperState(0.0, measured, 0.0, 0.0))
    ctrl.goal = ReachGoal(goal_mm, 0.04)
    cmd = ctrl.step(_obs(measured))
    assert cmd.width_mm == pytest.approx(sent_mm)
    assert cmd.speed_mm_s == pytest.approx(speed)
    assert ctrl.fallback_count == 0


def test_outside_its_box_a_controller_closes_but_never_opens() -> None:
    """Measured 80 mm (above the 70 mm box), last command 78 mm: a goal of 79 mm is held at 78 mm
    and sent at the speed of that travel (2 mm in 0.04 s)."""
    ctrl = _Goal()
    ctrl.reset(GripperState(0.0, 80.0, 0.0, 0.0))
    ctrl.goal = WidthCommand(78.0, 5.0)
    assert ctrl.step(_obs(80.0)).width_mm == 78.0
    ctrl.goal = ReachGoal(79.0, 0.04)
    cmd = ctrl.step(_obs(80.0, 0.04))
    assert cmd.width_mm == 78.0 and cmd.speed_mm_s == pytest.approx(50.0)
    assert ctrl.width_within_limits(79.0, 80.0) == 78.0


def test_a_reach_goal_without_a_measured_width_holds() -> None:
    ctrl = _Goal()
    ctrl.reset(GripperState(0.0, 40.0, 0.0, 0.0))
    ctrl.goal = ReachGoal(39.0, 0.04)
    cmd = ctrl.step(_obs(float("nan")))
    assert cmd.width_mm == 40.0 and ctrl.fallback_count == 1


class _CountingEncoder:
    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.calls = 0

    @property
    def embedding_dim(self) -> int:
        return self.inner.embedding_dim  # type: ignore[attr-defined]

    def encode(self, image: np.ndarray) -> np.ndarray:
        self.calls += 1
        return self.inner.encode(image)  # type: ignore[attr-defined]


def test_letac_encodes_a_frame_once_by_the_loops_freshness_stamp() -> None:
    model = standin_model(reference_image())
    encoder = _CountingEncoder(model.encoder)
    ctrl = LeTacMPCController(
        type(model)(encoder=encoder, a_f=model.a_f, l_f=model.l_f, layer_config=model.layer_config)  # type: ignore[arg-type]
    )
    ctrl.reset(GripperState(0.0, 45.0, 0.0, 0.0))
    frame = TactileFrame(reference_image(), 0.0, seq=7)
    feats = TactileFeatures(100.0, 5.0)

    def tick(t: float, first_seen_s: float | None) -> None:
        ctrl.step(
            Observation(t, GripperState(t, 45.0, 0.0, 0.0), frame, feats, frame_first_seen_s=first_seen_s)
        )

    tick(0.0, 0.0)
    tick(0.04, 0.0)  # the loop says: the same frame, repeated
    assert encoder.calls == 1
    tick(0.08, 0.08)  # the loop saw it as new (the seq is not what decides)
    assert encoder.calls == 2
    tick(0.12, None)  # no stamp: every frame counts as new
    tick(0.16, None)
    assert encoder.calls == 4
    ctrl.reset(GripperState(0.2, 45.0, 0.0, 0.0))
    tick(0.2, 0.08)  # a reset forgets the embedding
    assert encoder.calls == 5
