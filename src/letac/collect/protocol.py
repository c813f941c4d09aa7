"""The paper's release-until-slip trial (Sec. III-D) on any dual-arm rig, simulated or real.

One trial: both grippers hold the block tightly; the leader arm moves by random offsets
(|dx| < 35 mm, |dy| < 21 mm) and the follower arm, under an impedance controller, is dragged along,
so a horizontal load K * |(dx, dy)| acts on the block through the follower's fingers. The follower
gripper then opens at 4.5 mm/s while frames and width are recorded at 60 Hz. When the grip can no
longer carry the load the follower slides back towards its equilibrium: slip is the follower's
end-effector speed above 5 mm/s, p_slip is the width at the first such frame, and recording stops
0.2 s later (the follower keeps being watched after the fingers let go, as on the real rig, where a
released follower springs back and so "slips"; such frames are recorded with ``in_contact``
False). A trial that never slips (small load) ends 0.2 s after contact is lost, or after
``max_open_s``, and is labelled later by the per-material fit on the load.

Symbols (paper -> code -> unit): dx, dy -> offset_x_mm, offset_y_mm (mm); p_n -> width_mm (mm);
p_slip -> p_slip_mm (mm); F_ext -> load_n (N); follower speed -> follower_speed_mm_s (mm/s).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from letac.collect.config import ProtocolConfig
from letac.interfaces import Clock, Gripper, TactileSensor
from letac.types import WidthCommand

__all__ = [
    "CollectionRig",
    "TrialRecording",
    "draw_leader_offsets_mm",
    "force_before_slip",
    "radical_inverse",
    "run_empty_trial",
    "run_release_trial",
    "stratified_draws",
]


class CollectionRig(Protocol):
    """The dual-arm collection setup as the protocol sees it (simulated or hardware).

    ``gripper``/``sensor`` are the follower's gripper and tactile sensor, ``clock`` the time
    source. ``grasp`` closes both grippers on the block at the given follower force and waits
    until still; ``grasp_force_for_margin`` is the follower force at which the gripper stands
    ``margin_mm`` narrower than the width where its grip would just carry ``load_n`` (the
    protocol's start margin before slip); ``grasp_force_for_width`` the follower force at which
    it stands at ``width_mm`` on the block (the protocol's start width; 0 where the block is
    narrower); ``load_block`` moves the leader by the offsets and
    waits ``settle_s``;
    ``follower_speed_mm_s`` is the follower end-effector speed; ``external_load_n`` the measured
    horizontal load; ``in_contact`` whether the follower still touches the block;
    ``ground_truth`` simulator-only per-frame truth (an empty dict on hardware).
    """

    @property
    def gripper(self) -> Gripper: ...

    @property
    def sensor(self) -> TactileSensor: ...

    @property
    def clock(self) -> Clock: ...

    def grasp(self, force_n: float) -> None: ...

    def grasp_force_for_margin(self, margin_mm: float, load_n: float) -> float: ...

    def grasp_force_for_width(self, width_mm: float) -> float: ...

    def load_block(self, offset_x_mm: float, offset_y_mm: float, settle_s: float) -> None: ...

    def follower_speed_mm_s(self) -> float: ...

    def external_load_n(self) -> float: ...

    def in_contact(self) -> bool: ...

    def ground_truth(self) -> dict[str, float]: ...


@dataclass
class TrialRecording:
    """What one trial recorded (T frames).

    ``slip_width_mm`` is the gripper width when the follower first slipped (nan: no slip);
    ``slip_index`` the recorded frame of that moment (None without slip, or when the slip came
    after the last recorded frame of a protocol with ``recorded_frames``).
    """

    frames: list[NDArray[np.uint8]] = field(default_factory=list)
    time_s: list[float] = field(default_factory=list)
    width_mm: list[float] = field(default_factory=list)
    follower_speed_mm_s: list[float] = field(default_factory=list)
    load_n: list[float] = field(default_factory=list)
    in_contact: list[bool] = field(default_factory=list)
    truth: dict[str, list[float]] = field(default_factory=dict)
    slip_index: int | None = None
    slip_width_mm: float = math.nan
    offset_x_mm: float = 0.0
    offset_y_mm: float = 0.0
    grasp_force_n: float = 0.0
    opening_start_time_s: float = 0.0
    end_reason: str = ""

    @property
    def slipped(self) -> bool:
        """True when slip was seen."""
        return math.isfinite(self.slip_width_mm)

    @property
    def p_slip_mm(self) -> float:
        """Width at the first slip (nan without slip)."""
        return self.slip_width_mm


def force_before_slip(
    squeeze_at: Callable[[float], float], mu_total: float, margin_mm: float, load_n: float
) -> float:
    """The grip force (N) at which the fingers stand ``margin_mm`` closer than at the force
    ``load_n / mu_total`` that just carries the load; ``squeeze_at(F)`` is the total squeeze (mm,
    contact law and finger compliance) at grip force F, increasing. Bisection to 1e-6 N."""
    f_slip = max(load_n, 0.0) / max(mu_total, 1e-9)
    target = squeeze_at(f_slip) + margin_mm
    lo, hi = f_slip, max(2.0 * f_slip, 1.0)
    while squeeze_at(hi) < target and hi < 1e4:
        hi *= 2.0
    while hi - lo > 1e-6:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if squeeze_at(mid) < target else (lo, mid)
    return 0.5 * (lo + hi)


def draw_leader_offsets_mm(protocol: ProtocolConfig, rng: np.random.Generator) -> tuple[float, float]:
    """Leader offsets (dx, dy) uniform in the open box |dx| < max_x, |dy| < max_y (mm)."""
    while True:
        dx = float(rng.uniform(-protocol.max_offset_x_mm, protocol.max_offset_x_mm))
        dy = float(rng.uniform(-protocol.max_offset_y_mm, protocol.max_offset_y_mm))
        x_ok = abs(dx) < protocol.max_offset_x_mm or protocol.max_offset_x_mm == 0.0
        if x_ok and (abs(dy) < protocol.max_offset_y_mm or protocol.max_offset_y_mm == 0.0):
            return dx, dy


def radical_inverse(index: int, base: int) -> float:
    """The van der Corput radical inverse of ``index`` >= 0 in ``base`` >= 2, in [0, 1): index 1,
    2, 3, ... in base 2 give 1/2, 1/4, 3/4, 1/8, ... (the Halton sequence's coordinates)."""
    if index < 0 or base < 2:
        raise ValueError(f"radical_inverse needs index >= 0 and base >= 2, got {index}, {base}")
    value, scale = 0.0, 1.0 / base
    while index > 0:
        index, digit = divmod(index, base)
        value += digit * scale
        scale /= base
    return value


def stratified_draws(protocol: ProtocolConfig, index: int) -> tuple[tuple[float, float], bool]:
    """Trial ``index``'s leader offsets and whether it goes without a load, spread evenly over a
    collection's trials (``ProtocolConfig.stratified``): the offsets on the Halton sequence of
    bases 2 and 3 over the open box, the no-load trials where the base-5 coordinate falls below
    ``no_load_fraction``, so any run of trials holds close to that share and covers the box
    (i.i.d. draws leave 60 trials' no-load share and median offset off by 0.06 and 0.5 mm, one
    standard deviation; docs/sensor.md)."""
    k = index + 1  # the sequence's point 0 is the corner
    u, v, w = radical_inverse(k, 2), radical_inverse(k, 3), radical_inverse(k, 5)
    dx = (2.0 * u - 1.0) * protocol.max_offset_x_mm
    dy = (2.0 * v - 1.0) * protocol.max_offset_y_mm
    return (dx, dy), w < protocol.no_load_fraction


def run_release_trial(
    rig: CollectionRig,
    protocol: ProtocolConfig,
    rng: np.random.Generator,
    *,
    open_to_mm: float = 110.0,
    offsets_mm: tuple[float, float] | None = None,
    no_load: bool | None = None,
) -> TrialRecording:
    """Run one release-until-slip trial on ``rig``; draws offsets, whether the trial goes without
    a load (``protocol.no_load_fraction``; no draw when it is 0) and grasp force from ``rng``.
    ``offsets_mm`` and ``no_load`` (None: drawn) take those two from a collection that spreads
    them over its trials itself (``ProtocolConfig.stratified``)."""
    dx, dy = draw_leader_offsets_mm(protocol, rng) if offsets_mm is None else offsets_mm
    if protocol.start_width_mm is not None:
        # every trial of the block starts at one width, whatever its load (the authors' rig)
        grasp_force = rig.grasp_force_for_width(protocol.start_width_mm)
    elif protocol.start_margin_mm is not None:
        # the initial grasp a given width before slip (the margin the real recordings show)
        margin = float(rng.uniform(*protocol.start_margin_mm))
        load = protocol.impedance_stiffness_n_per_mm * math.hypot(dx, dy)
        grasp_force = rig.grasp_force_for_margin(margin, load)
    else:
        grasp_force = float(rng.uniform(*protocol.grasp_force_n))
    if no_load is None:
        no_load = protocol.no_load_fraction > 0.0 and float(rng.uniform()) < protocol.no_load_fraction
    if no_load:
        dx, dy = 0.0, 0.0  # gripped and released without a load, from the grip a loaded trial starts at
    rec = TrialRecording(offset_x_mm=dx, offset_y_mm=dy, grasp_force_n=grasp_force)
    rig.grasp(grasp_force)
    rig.load_block(dx, dy, protocol.settle_s)
    clock = rig.clock
    dt = 1.0 / protocol.frame_rate_hz
    t0 = clock.now_s()
    still = protocol.still_frames
    rec.opening_start_time_s = t0 + still * dt
    if still == 0:
        rig.gripper.command(WidthCommand(open_to_mm, protocol.open_speed_mm_s))
    slip_time: float | None = None
    lost_time: float | None = None
    window = protocol.post_slip_s - 1e-9
    k = 0
    while True:
        clock.sleep_until(t0 + k * dt)
        if still > 0 and k == still:
            # the still frames are recorded: the gripper starts opening now
            rig.gripper.command(WidthCommand(open_to_mm, protocol.open_speed_mm_s))
        t = clock.now_s() - rec.opening_start_time_s  # the still frames come at t < 0
        touching = rig.in_contact()
        if not touching and lost_time is None:
            lost_time = t
        state = rig.gripper.read_state()
        speed = rig.follower_speed_mm_s()
        recording = protocol.recorded_frames is None or k < protocol.recorded_frames
        if recording:
            rec.frames.append(rig.sensor.read_frame().image)
            rec.time_s.append(t)
            rec.width_mm.append(state.width_mm)
            rec.follower_speed_mm_s.append(speed)
            rec.load_n.append(rig.external_load_n())
            rec.in_contact.append(touching)
            for name, value in rig.ground_truth().items():
                rec.truth.setdefault(name, []).append(value)
        if slip_time is None and speed > protocol.slip_speed_mm_s:
            slip_time = t
            rec.slip_width_mm = state.width_mm
            rec.slip_index = len(rec.frames) - 1 if recording else None
        if slip_time is not None and (t - slip_time >= window or not recording):
            rec.end_reason = "post-slip window recorded" if recording else "slipped after the recorded frames"
            break
        if slip_time is None and lost_time is not None and t - lost_time >= window:
            rec.end_reason = "released without slip"
            break
        if t >= protocol.max_open_s:
            rec.end_reason = "max_open_s reached without slip" if slip_time is None else "max_open_s reached"
            break
        k += 1
    rig.gripper.stop()
    return rec


def run_empty_trial(sensor: TactileSensor, clock: Clock, protocol: ProtocolConfig) -> TrialRecording:
    """Record ``protocol.empty_frames`` frames with nothing touching the sensor (60 Hz)."""
    rec = TrialRecording(end_reason="no-contact frames")
    dt = 1.0 / protocol.frame_rate_hz
    t0 = clock.now_s()
    for k in range(protocol.empty_frames):
        clock.sleep_until(t0 + k * dt)
        rec.frames.append(sensor.read_frame().image)
        rec.time_s.append(clock.now_s() - t0)
        rec.width_mm.append(protocol.empty.width_mm)
        rec.follower_speed_mm_s.append(0.0)
        rec.load_n.append(0.0)
        rec.in_contact.append(False)
    return rec
