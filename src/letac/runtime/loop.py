"""The fixed-rate control loop: read, perceive, decide (watchdog + controller + safety), command,
record, sleep until the next tick of an injected clock.

One tick at time t_k = t_0 + k / rate_hz:

    state  = gripper.read_state()           (a failing read gives a NaN state: the watchdog holds)
    frame  = sensor.read_frame()            (features are computed once per new frame ``seq``)
    decision = GuardedController.tick(Observation(t_k, state, frame, features, frame_first_seen_s=...))
    gripper.command(decision.command)
    clock.sleep_until(t_{k+1})              (SimClock: the world advances; WallClock: real sleep)

Deadline monitoring: if the clock already shows t_{k+1} when a tick ends, the tick counts as a
deadline miss and the loop skips to the next grid time ahead (it never runs ticks back to back to
catch up). ``tick_ms`` in the records is wall time of perception + controller (encoder + solve),
measured with ``time.perf_counter`` whatever the clock; ticks whose ``tick_ms`` exceed the period
are counted as ``compute_overruns`` (with a SimClock they do not make a deadline miss, since
simulated time stands still while the controller computes).

Frame freshness has one owner, this loop: it decides per tick whether the frame is new (its
``seq`` changed), computes features only then, and passes the time it first saw the frame as
``Observation.frame_first_seen_s``; the watchdog (frozen frames) and the controllers (reuse of
what they computed from a frame) read it there instead of tracking ``seq`` themselves.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.errors import InputError
from letac.interfaces import (
    Clock,
    Controller,
    FeatureSource,
    Gripper,
    PlanningController,
    ReferenceController,
    TactileSensor,
)
from letac.runtime.incidents import Incident, IncidentLog
from letac.runtime.safety import SafetyLimits
from letac.runtime.watchdog import GuardedController, WatchdogConfig
from letac.types import GripperState, Observation, PlannedTrajectory, TactileFeatures, TactileFrame

__all__ = ["EpisodeRecord", "TickObserver", "TickRecord", "run_episode", "status_scalars"]

_NAN = math.nan


@dataclass(frozen=True, slots=True)
class TickRecord:
    """Everything about one tick (units in names; NaN where a value was not available).

    ``command_*`` is what the controller asked (NaN if it was not asked or failed), ``sent_*`` what
    left the safety filter; ``diagnostics`` the controller's own numbers (e.g. ``qp_us``),
    ``world`` the simulator's status (slip, true force, dropped, ...), empty on hardware.
    ``plan`` is what a planning controller (the MPCs, :class:`letac.interfaces.PlanningController`)
    planned over its horizon at this tick; None when it was not asked or did not plan.
    """

    tick: int
    time_s: float
    width_mm: float
    speed_mm_s: float
    force_n: float
    frame_seq: int
    frame_time_s: float
    contact_area_px: float
    marker_signal_px: float
    features_valid: bool
    command_width_mm: float
    command_speed_mm_s: float
    sent_width_mm: float
    sent_speed_mm_s: float
    held: bool
    events: tuple[str, ...]
    perception_ms: float
    controller_ms: float
    tick_ms: float
    late_s: float
    diagnostics: dict[str, float] = field(default_factory=dict)
    world: dict[str, float] = field(default_factory=dict)
    plan: PlannedTrajectory | None = None


TickObserver = Callable[[TickRecord, TactileFrame | None], None]
"""Called by :func:`run_episode` after each tick with its record and the frame read at that tick
(None when the sensor gave none); e.g. :class:`letac.runtime.rerun_log.RerunLogger.log_tick`."""


@dataclass
class EpisodeRecord:
    """One episode: per-tick records, event counts and metadata (``frames``: kept tactile frames,
    not saved in the records; the CLI turns them into a video; ``errors``: the exceptions the loop
    and the watchdog caught, with tracebacks, the first few of each kind, by tick)."""

    controller: str
    rate_hz: float
    duration_s: float
    ticks: list[TickRecord]
    event_counts: dict[str, int]
    deadline_misses: int
    compute_overruns: int
    frames: list[TactileFrame] = field(default_factory=list)
    errors: list[Incident] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def column(self, name: str) -> NDArray[np.float64]:
        """One numeric field of every tick as a float array (``world.X`` / ``diagnostics.X`` too)."""
        if name.startswith("world."):
            key = name[6:]
            return np.array([t.world.get(key, _NAN) for t in self.ticks], dtype=np.float64)
        if name.startswith("diagnostics."):
            key = name[12:]
            return np.array([t.diagnostics.get(key, _NAN) for t in self.ticks], dtype=np.float64)
        return np.array([float(getattr(t, name)) for t in self.ticks], dtype=np.float64)

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: counts, timings (p50/p99 ms), final state."""
        tick_ms = self.column("tick_ms") if self.ticks else np.zeros(0)
        out: dict[str, Any] = {
            "controller": self.controller,
            "rate_hz": self.rate_hz,
            "duration_s": self.duration_s,
            "ticks": len(self.ticks),
            "event_counts": dict(sorted(self.event_counts.items())),
            "deadline_misses": self.deadline_misses,
            "compute_overruns": self.compute_overruns,
            "tick_ms_p50": float(np.percentile(tick_ms, 50)) if tick_ms.size else _NAN,
            "tick_ms_p99": float(np.percentile(tick_ms, 99)) if tick_ms.size else _NAN,
            "errors": [e.to_json() for e in self.errors],
        }
        if self.ticks:
            last = self.ticks[-1]
            out["final_width_mm"] = last.width_mm
            out["final_force_n"] = last.force_n
            out["final_world"] = dict(last.world)
        out.update(self.meta)
        return out


def status_scalars(status: object) -> dict[str, float]:
    """Numeric fields of a status object (a dataclass or a mapping) as floats; others dropped."""
    if status is None:
        return {}
    if dataclasses.is_dataclass(status) and not isinstance(status, type):
        items: Mapping[str, Any] = {f.name: getattr(status, f.name) for f in dataclasses.fields(status)}
    elif isinstance(status, Mapping):
        items = status
    else:
        return {}
    out: dict[str, float] = {}
    for key, value in items.items():
        if isinstance(value, bool | int | float | np.floating | np.integer | np.bool_):
            out[str(key)] = float(value)
    return out


_BAD_STATE = GripperState(time_s=_NAN, width_mm=_NAN, speed_mm_s=_NAN, force_n=_NAN)


def run_episode(
    controller: Controller,
    gripper: Gripper,
    sensor: TactileSensor | None,
    clock: Clock,
    *,
    features: FeatureSource | None,
    duration_s: float,
    rate_hz: float | None = None,
    safety: SafetyLimits,
    world_status: Callable[[], object] | None = None,
    watchdog: WatchdogConfig | None = None,
    seed: int | None = None,
    reference_image: NDArray[np.uint8] | None = None,
    keep_frames_every: int = 0,
    meta: Mapping[str, Any] | None = None,
    stop_when: Callable[[], bool] | None = None,
    on_tick: TickObserver | None = None,
) -> EpisodeRecord:
    """Run ``controller`` for ``duration_s`` seconds at ``rate_hz`` (default: the controller's).

    ``features`` (a TactileFeatureStream, or None) is reset with ``reference_image`` or, if that is
    None, with the first frame the sensor gives (the gripper is expected open, touching nothing);
    a controller that takes a reference (:class:`letac.interfaces.ReferenceController`, e.g.
    LeTac-MPC on a difference-input model) gets the same frame.
    ``world_status`` is called after each command to record the simulator's truth.
    ``keep_frames_every`` = n keeps every n-th new frame in ``EpisodeRecord.frames`` (0: none).
    ``stop_when`` (checked after each tick) ends the episode early when it returns True; then
    ``duration_s`` is the upper bound. ``on_tick`` (e.g. a Rerun logger) sees each tick's record
    and frame as it happens; its exceptions are counted as ``on_tick_error``, never raised.
    Exceptions from devices, perception and the controller are caught, counted, kept with their
    tracebacks in ``EpisodeRecord.errors`` and answered with a hold; only argument errors raise
    (InputError).
    """
    rate = float(rate_hz if rate_hz is not None else controller.rate_hz)
    if not (math.isfinite(rate) and rate > 0.0):
        raise InputError(f"rate_hz must be a positive number, got {rate_hz!r}")
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise InputError(f"duration_s must be a positive number, got {duration_s!r}")
    if keep_frames_every < 0:
        raise InputError("keep_frames_every must be >= 0")
    period = 1.0 / rate
    n_ticks = max(1, round(duration_s * rate))
    incidents = IncidentLog()  # shared with the guard: the controller's exceptions land here too
    guard = GuardedController(controller, safety, watchdog, incidents)
    counts: Counter[str] = Counter()

    def caught(kind: str, exc: Exception) -> None:
        counts[kind] += 1
        incidents.record(kind, exc)

    def read_state() -> GripperState:
        try:
            return gripper.read_state()
        except Exception as exc:
            caught("gripper_read_error", exc)
            return _BAD_STATE

    def read_frame() -> TactileFrame | None:
        if sensor is None:
            return None
        try:
            return sensor.read_frame()
        except Exception as exc:
            caught("sensor_error", exc)
            return None

    takes_reference = isinstance(controller, ReferenceController)
    ref = reference_image
    if ref is None and (features is not None or takes_reference):
        first = read_frame()
        ref = first.image if first is not None else None
    if isinstance(controller, ReferenceController) and ref is not None:
        try:
            controller.set_reference(ref)
        except Exception as exc:
            caught("reference_error", exc)
    if features is not None:
        try:
            if ref is None:
                raise InputError("no reference frame")
            features.reset(ref)
        except Exception as exc:
            caught("features_reset_error", exc)
            features = None

    t_start = clock.now_s()
    guard.reset(read_state(), seed)
    ticks: list[TickRecord] = []
    frames: list[TactileFrame] = []
    last_seq: int | None = None
    first_seen_s = _NAN  # loop time at which the frame with seq last_seq was first read
    last_features: TactileFeatures | None = None
    new_frames = 0
    deadline_misses = 0
    overruns = 0
    k = 0
    while k < n_ticks:
        incidents.tick = k
        now = clock.now_s()
        state = read_state()
        frame = read_frame()
        p0 = time.perf_counter()
        feats = last_features
        if frame is not None and frame.seq != last_seq:
            last_seq = frame.seq
            first_seen_s = now
            new_frames += 1
            if keep_frames_every and (new_frames - 1) % keep_frames_every == 0:
                frames.append(frame)
            if features is not None:
                try:
                    feats = features.update(frame.image, frame.time_s)
                except Exception as exc:
                    caught("perception_error", exc)
                    feats = TactileFeatures(_NAN, _NAN, valid=False, reason=f"perception error: {exc}")
            last_features = feats
        p1 = time.perf_counter()
        decision = guard.tick(
            Observation(
                time_s=now,
                gripper=state,
                frame=frame,
                features=feats,
                frame_first_seen_s=first_seen_s if frame is not None else None,
            )
        )
        p2 = time.perf_counter()
        try:
            gripper.command(decision.command)
        except Exception as exc:
            caught("gripper_command_error", exc)
        diag: dict[str, float] = {}
        try:
            diag = status_scalars(controller.diagnostics())
        except Exception as exc:
            caught("diagnostics_error", exc)
        world: dict[str, float] = {}
        if world_status is not None:
            try:
                world = status_scalars(world_status())
            except Exception as exc:
                caught("world_status_error", exc)
        plan: PlannedTrajectory | None = None
        asked = decision.requested is not None or "controller_error" in decision.events
        if asked and isinstance(controller, PlanningController):
            try:
                plan = controller.planned_trajectory()
            except Exception as exc:
                caught("plan_error", exc)
        tick_ms = (p2 - p0) * 1e3
        if tick_ms > period * 1e3:
            overruns += 1
        next_t = t_start + (k + 1) * period
        end = clock.now_s()
        late = end - next_t
        req = decision.requested
        ticks.append(
            TickRecord(
                tick=k,
                time_s=now,
                width_mm=float(state.width_mm),
                speed_mm_s=float(state.speed_mm_s),
                force_n=float(state.force_n),
                frame_seq=int(frame.seq) if frame is not None else -1,
                frame_time_s=float(frame.time_s) if frame is not None else _NAN,
                contact_area_px=float(feats.contact_area_px) if feats is not None else _NAN,
                marker_signal_px=float(feats.marker_signal_px) if feats is not None else _NAN,
                features_valid=bool(feats.valid) if feats is not None else False,
                command_width_mm=float(req.width_mm) if req is not None else _NAN,
                command_speed_mm_s=float(req.speed_mm_s)
                if req is not None and req.speed_mm_s is not None
                else _NAN,
                sent_width_mm=decision.command.width_mm,
                sent_speed_mm_s=float(decision.command.speed_mm_s or _NAN),
                held=decision.held,
                events=decision.events,
                perception_ms=(p1 - p0) * 1e3,
                controller_ms=(p2 - p1) * 1e3,
                tick_ms=tick_ms,
                late_s=max(late, 0.0),
                diagnostics=diag,
                world=world,
                plan=plan,
            )
        )
        if on_tick is not None:
            try:
                on_tick(ticks[-1], frame)
            except Exception as exc:
                caught("on_tick_error", exc)
        k += 1
        if stop_when is not None:
            try:
                if stop_when():
                    clock.sleep_until(t_start + k * period)
                    break
            except Exception as exc:
                caught("stop_when_error", exc)
        if late > 0.0 and k < n_ticks:
            deadline_misses += 1
            counts["deadline_miss"] += 1
            k = max(k, math.floor((end - t_start) / period) + 1)
        clock.sleep_until(t_start + min(k, n_ticks) * period)
    counts.update(guard.counts)
    return EpisodeRecord(
        controller=controller.name,
        rate_hz=rate,
        duration_s=duration_s,
        ticks=ticks,
        event_counts=dict(counts),
        deadline_misses=deadline_misses,
        compute_overruns=overruns,
        frames=frames,
        errors=list(incidents.kept),
        meta=dict(meta or {}),
    )
