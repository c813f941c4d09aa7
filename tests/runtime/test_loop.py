"""The control loop with fake devices: rate, deadline monitoring, watchdog holds, records."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from letac.clock import ManualClock, WallClock
from letac.control.registry import make_controller
from letac.errors import DataError, InputError
from letac.runtime.incidents import KEPT_PER_KIND
from letac.runtime.loop import run_episode
from letac.runtime.records import load_episode, save_episode
from letac.runtime.safety import SafetyLimits
from letac.types import GripperState, Observation, WidthCommand

from .conftest import ShadingSensor, SpringObjectGripper, SqueezeFeatures, SteppingClock


def _setup(object_width_mm: float | None = 40.0):
    gripper = SpringObjectGripper(width_mm=45.0, object_width_mm=object_width_mm)
    clock = SteppingClock(gripper)
    sensor = ShadingSensor(gripper, clock)
    return gripper, clock, sensor, SqueezeFeatures(gripper)


def test_fixed_rate_ticks_and_records_roundtrip(tmp_path) -> None:
    gripper, clock, sensor, feats = _setup()
    ep = run_episode(
        make_controller("pd"),
        gripper,
        sensor,
        clock,
        features=feats,
        duration_s=1.0,
        safety=SafetyLimits(),
        world_status=lambda: {"squeeze_mm": gripper.squeeze_mm, "label": "x"},
    )
    assert len(ep.ticks) == 60
    t = ep.column("time_s")
    assert np.allclose(np.diff(t), 1 / 60)
    assert ep.deadline_misses == 0
    assert feats.resets == 1
    assert "squeeze_mm" in ep.ticks[-1].world and "label" not in ep.ticks[-1].world
    paths = save_episode(ep, tmp_path / "ep", force=False)
    assert all(p.exists() for p in paths)
    with pytest.raises(DataError, match="--force"):
        save_episode(ep, tmp_path / "ep")
    back = load_episode(tmp_path / "ep")
    assert len(back.ticks) == 60
    assert np.allclose(back.column("sent_width_mm"), ep.column("sent_width_mm"))
    assert back.ticks[5] == ep.ticks[5]
    first = json.loads((tmp_path / "ep" / "ticks.jsonl").read_text().splitlines()[0])
    assert set(first) >= {"time_s", "width_mm", "force_n", "sent_width_mm", "events", "tick_ms"}


def test_rate_override_and_argument_errors() -> None:
    gripper, clock, sensor, _ = _setup()
    ep = run_episode(
        make_controller("hold"),
        gripper,
        sensor,
        clock,
        features=None,
        duration_s=0.4,
        rate_hz=25.0,
        safety=SafetyLimits(),
    )
    assert len(ep.ticks) == 10 and ep.rate_hz == 25.0
    with pytest.raises(InputError):
        run_episode(
            make_controller("hold"),
            gripper,
            sensor,
            clock,
            features=None,
            duration_s=-1,
            safety=SafetyLimits(),
        )


class _SlowController:
    """Wraps a controller; every ``every``-th step burns ``cost_s`` of (fake) clock time."""

    def __init__(self, inner, clock: ManualClock, cost_s: float, every: int) -> None:
        self.inner, self.clock, self.cost_s, self.every = inner, clock, cost_s, every
        self.name, self.rate_hz, self.uses_tactile = inner.name, inner.rate_hz, False
        self.fallback_count = 0
        self.n = 0

    def diagnostics(self) -> dict[str, float]:
        return {}

    def reset(self, gripper, seed=None) -> None:
        self.inner.reset(gripper, seed)

    def step(self, obs: Observation) -> WidthCommand:
        self.n += 1
        if self.n % self.every == 0:
            self.clock.advance(self.cost_s)
        return self.inner.step(obs)


def test_deadline_misses_are_counted_and_skipped() -> None:
    gripper = SpringObjectGripper()
    clock = ManualClock()
    ctrl = _SlowController(make_controller("hold"), clock, cost_s=0.05, every=10)  # 3 periods late
    ep = run_episode(
        ctrl, gripper, None, clock, features=None, duration_s=1.0, rate_hz=60, safety=SafetyLimits()
    )
    assert ep.deadline_misses > 0
    assert ep.event_counts["deadline_miss"] == ep.deadline_misses
    times = ep.column("time_s")
    assert np.all(np.diff(times) > 0)
    assert len(ep.ticks) < 60  # missed grid times are skipped, not caught up
    assert max(t.late_s for t in ep.ticks) > 0.0


class _Broken:
    """Every device call fails or lies."""

    def __init__(self) -> None:
        self.n = 0
        self.non_finite: list[WidthCommand] = []  # commands that reached the device not finite

    def read_state(self) -> GripperState:
        self.n += 1
        if self.n % 3 == 0:
            raise OSError("link down")
        return GripperState(0.0, math.nan if self.n % 2 else 30.0, 0.0, math.inf)

    def command(self, command: WidthCommand) -> None:
        if not (math.isfinite(command.width_mm) and math.isfinite(command.speed_mm_s or 0.0)):
            self.non_finite.append(command)  # an assert here would be swallowed by the loop
        if self.n % 5 == 0:
            raise OSError("refused")

    def stop(self) -> None:
        pass

    @property
    def frame_shape(self) -> tuple[int, int]:
        return (4, 4)

    def read_frame(self):
        raise TimeoutError("camera gone")


class _ExplodingController:
    name, rate_hz, uses_tactile, fallback_count = "boom", 60.0, True, 0

    def diagnostics(self) -> dict[str, float]:
        raise RuntimeError("bad diagnostics")

    def reset(self, gripper, seed=None) -> None:
        raise RuntimeError("bad reset")

    def step(self, obs):
        raise RuntimeError("bad step")


def test_failing_devices_and_controller_never_crash_the_loop() -> None:
    dev = _Broken()
    ep = run_episode(
        _ExplodingController(), dev, dev, ManualClock(), features=None, duration_s=0.5, safety=SafetyLimits()
    )
    assert len(ep.ticks) == 30
    c = ep.event_counts
    assert c["gripper_read_error"] > 0 and c["sensor_error"] > 0 and c["gripper_command_error"] > 0
    assert c["controller_error"] > 0 and c["state_invalid"] > 0
    assert all(t.held for t in ep.ticks)
    sent = ep.column("sent_width_mm")
    assert np.all(np.isfinite(sent)) and np.all((sent >= 0) & (sent <= 110))
    assert dev.non_finite == []


def test_caught_errors_are_kept_with_their_tracebacks(tmp_path: Path) -> None:
    dev = _Broken()
    ep = run_episode(
        _ExplodingController(), dev, dev, ManualClock(), features=None, duration_s=0.5, safety=SafetyLimits()
    )
    kinds = {e.kind for e in ep.errors}
    assert {
        "gripper_read_error",
        "sensor_error",
        "gripper_command_error",
        "controller_error",
        "diagnostics_error",
    } <= kinds
    by_kind = {e.kind: e for e in reversed(ep.errors)}
    assert by_kind["gripper_command_error"].message == "OSError('refused')"
    assert 'raise OSError("refused")' in by_kind["gripper_command_error"].traceback
    assert 'raise RuntimeError("bad reset")' in by_kind["controller_error"].traceback
    assert by_kind["controller_error"].tick == -1  # the failing reset, before the first tick
    # every error is counted, the first KEPT_PER_KIND of each kind are kept
    for kind in kinds:
        kept = sum(e.kind == kind for e in ep.errors)
        assert kept == min(ep.event_counts[kind], KEPT_PER_KIND)
    assert [e.tick for e in ep.errors] == sorted(e.tick for e in ep.errors)
    save_episode(ep, tmp_path)
    assert load_episode(tmp_path).errors == ep.errors


def test_stale_frames_hold_tactile_controllers() -> None:
    gripper, clock, sensor, feats = _setup()

    class Frozen:
        frame_shape = (48, 64)

        def __init__(self) -> None:
            self.frame = sensor.read_frame()

        def read_frame(self):
            return self.frame

    ep = run_episode(
        make_controller("pd"), gripper, Frozen(), clock, features=feats, duration_s=1.0, safety=SafetyLimits()
    )
    stale = [t for t in ep.ticks if "frame_stale" in t.events]
    assert stale and all(t.held for t in stale)
    assert len({t.sent_width_mm for t in stale}) == 1  # the last safe width, held


def test_safety_force_guard_and_clamps() -> None:
    from letac.runtime.safety import apply_safety

    lim = SafetyLimits(width_min_mm=5.0, width_max_mm=80.0, speed_max_mm_s=50.0, force_max_n=20.0)
    s = GripperState(0.0, 30.0, 0.0, 25.0)
    r = apply_safety(WidthCommand(10.0, 500.0), s, lim, 30.0)
    assert r.command == WidthCommand(30.0, 50.0) and "force_guard" in r.changes
    r = apply_safety(WidthCommand(math.nan, None), None, lim, 100.0)
    assert r.command.width_mm == 80.0 and r.command.speed_mm_s == lim.default_speed_mm_s
    r = apply_safety(WidthCommand(1.0, math.inf), None, lim, 40.0)
    assert r.command.width_mm == 5.0 and r.command.speed_mm_s == lim.min_speed_mm_s
    assert lim.contains(r.command)


def test_wall_clock_sleeps_until() -> None:
    c = WallClock()
    t0 = c.now_s()
    c.sleep_until(t0 + 0.01)
    assert c.now_s() >= t0 + 0.01


@pytest.mark.parametrize("name", ["pd", "mpc", "open-loop"])
def test_baselines_close_and_settle_on_the_fake_spring_object(name: str) -> None:
    gripper, clock, sensor, feats = _setup(object_width_mm=40.0)
    ep = run_episode(
        make_controller(name), gripper, sensor, clock, features=feats, duration_s=6.0, safety=SafetyLimits()
    )
    w = ep.column("width_mm")
    assert w[-1] < 40.0  # touching: squeezing the object
    if name != "open-loop":  # c_ref = 900 px is reached at 1.5 mm of squeeze on this fake object
        assert abs(w[-1] - 38.5) < 0.3
    assert np.ptp(w[-60:]) < 0.15  # settling (the model MPC's K_c is far from this fake's 600 px/mm)
    assert np.ptp(w[-60:]) <= np.ptp(w[-120:-60]) + 1e-9


def test_the_loop_owns_frame_freshness() -> None:
    """The loop stamps each frame with the tick it first read it (``frame_first_seen_s``), computes
    features once per new frame, and the watchdog's frozen-frame check reads that stamp."""
    gripper, clock, sensor, _ = _setup()

    class EveryThird:
        """A camera slower than the loop: each frame is read three ticks in a row."""

        frame_shape = sensor.frame_shape

        def __init__(self) -> None:
            self.reads = 0
            self.frame = sensor.read_frame()

        def read_frame(self):
            if self.reads % 3 == 0:
                self.frame = sensor.read_frame()
            self.reads += 1
            return self.frame

    class Counting(SqueezeFeatures):
        updates = 0

        def update(self, image, time_s=0.0):
            type(self).updates += 1
            return super().update(image, time_s)

    class Recorder:
        name, rate_hz, uses_tactile, fallback_count = "recorder", 60.0, True, 0

        def __init__(self) -> None:
            self.seen: list[Observation] = []

        def diagnostics(self):
            return {}

        def reset(self, gripper_state, seed=None):
            del gripper_state, seed

        def step(self, observation: Observation) -> WidthCommand:
            self.seen.append(observation)
            return WidthCommand(45.0, 1.0)

    ctrl = Recorder()
    ep = run_episode(
        ctrl,
        gripper,
        EveryThird(),
        clock,
        features=Counting(gripper),
        duration_s=0.2,
        safety=SafetyLimits(),
        reference_image=sensor.reference,
    )
    assert len(ep.ticks) == 12 and Counting.updates == 4  # 12 ticks, 4 frames
    for k, obs in enumerate(ctrl.seen):
        assert obs.frame_first_seen_s == pytest.approx(ctrl.seen[k - k % 3].time_s)
    assert [obs.frame_first_seen_s == obs.time_s for obs in ctrl.seen[:4]] == [True, False, False, True]


def test_the_watchdog_holds_on_a_frame_first_seen_too_long_ago() -> None:
    from letac.runtime.watchdog import GuardedController
    from letac.types import TactileFeatures, TactileFrame

    guard = GuardedController(make_controller("pd"), SafetyLimits())
    guard.reset(GripperState(0.0, 45.0, 0.0, 0.0))
    image = np.full((48, 64, 3), 120, np.uint8)

    def tick(t: float, first_seen_s: float | None) -> tuple[str, ...]:
        frame = TactileFrame(image, t, seq=1)  # a fresh timestamp: only the stamp can tell
        state = GripperState(t, 45.0, 0.0, 0.0)
        obs = Observation(t, state, frame, TactileFeatures(0.0, 0.0), frame_first_seen_s=first_seen_s)
        return guard.tick(obs).events

    assert "frame_stale" not in tick(0.1, 0.0)
    assert "frame_stale" in tick(0.3, 0.0)  # first seen 0.3 s ago > stale_frame_s 0.25 s
    assert "frame_stale" not in tick(0.4, 0.4)
    assert "frame_stale" not in tick(5.0, None)  # a caller that does not track freshness
