"""Arm (end-effector) trajectories of the paper's experiments, and the data-collection loading.

Every trajectory is a chain of minimum-jerk point-to-point strokes (smooth position, velocity
and acceleration, zero velocity and acceleration at each stroke's ends), so its peak velocity and
acceleration are known in closed form and match the paper's figures exactly:

    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,  tau = (t - t0) / T
    v_max = 1.875 D / T,   a_max = 5.7735 D / T^2   (D stroke length, T stroke duration)

so D and T follow from the paper's (v_max, a_max): T = 3.0792 v_max / a_max, D = v_max T / 1.875.

World frame: x horizontal in the finger-pad plane, y along the gripper's closing axis, z up.
The paper's Fig. 10 gives only peak values; the stroke directions here are our choice
(transport: lift, carry along x, lower; shaking: horizontal strokes along x; collision: lift into an
overhead obstacle, stop, lower).

Symbols (paper -> code name -> unit):

    v_max   peak_speed_m_s         peak end-effector speed                1.40 / 1.38 / 0.47 m/s
    a_max   peak_accel_m_s2        peak end-effector acceleration         3.82 / 8.15 / 0.65 m/s^2
    D       stroke_m               stroke length                          m
    T       duration_s             stroke duration                        s
    dx, dy  offset_x_mm, offset_y_mm  leader-arm offsets (data collection) mm
    K       stiffness_n_per_mm     impedance stiffness of the follower    N/mm
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from letac.config import require

__all__ = [
    "COLLISION_PEAKS",
    "IMPEDANCE_STIFFNESS_N_PER_MM",
    "SHAKING_PEAKS",
    "TRANSPORT_PEAKS",
    "ArmSample",
    "ArmTrajectory",
    "MinJerkStroke",
    "collision",
    "data_collection_load_n",
    "hold",
    "sample_collection_offsets_mm",
    "shaking",
    "stroke_for_peaks",
    "transport",
]

_V_FACTOR = 1.875  # v_max T / D of the minimum-jerk profile
_A_FACTOR = 10.0 / math.sqrt(3.0)  # a_max T^2 / D = 5.7735

#: (peak speed m/s, peak acceleration m/s^2) of the paper's Fig. 10 trajectories.
TRANSPORT_PEAKS = (1.40, 3.82)
SHAKING_PEAKS = (1.38, 8.15)
COLLISION_PEAKS = (0.47, 0.65)
#: Follower impedance stiffness, N/mm: 12 N (the paper's largest load) at the largest offset
#: sqrt(35^2 + 21^2) = 40.8 mm (paper III-D); an estimate, the paper gives only the ranges.
IMPEDANCE_STIFFNESS_N_PER_MM = 12.0 / math.hypot(35.0, 21.0)


@dataclass(frozen=True, slots=True)
class ArmSample:
    """End-effector state at one instant (world frame, m, m/s, m/s^2)."""

    time_s: float
    position_m: tuple[float, float, float]
    velocity_m_s: tuple[float, float, float]
    acceleration_m_s2: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class MinJerkStroke:
    """One minimum-jerk move of ``delta_m`` (x, y, z) starting at ``start_s``, lasting ``duration_s``."""

    start_s: float
    duration_s: float
    delta_m: tuple[float, float, float]


def stroke_for_peaks(peak_speed_m_s: float, peak_accel_m_s2: float) -> tuple[float, float]:
    """(stroke length m, duration s) of the minimum-jerk stroke with these peak values."""
    require(peak_speed_m_s > 0 and peak_accel_m_s2 > 0, "peak speed and acceleration must be > 0")
    duration = _A_FACTOR / _V_FACTOR * peak_speed_m_s / peak_accel_m_s2
    return peak_speed_m_s * duration / _V_FACTOR, duration


@dataclass(frozen=True)
class ArmTrajectory:
    """A chain of minimum-jerk strokes; ``sample(t)`` gives position, velocity, acceleration.

    Before the first stroke and after the last the arm rests. ``start_s`` shifts the whole
    trajectory (the world starts it once the object is handed over; see ``GraspWorld``).
    ``obstacle_height_m`` (collision only) is the arm height z at which the grasped object's tip
    touches a rigid obstacle (below it, or above it with ``obstacle_above``); beyond it, the
    obstacle pushes the object through the fingers. ``name`` labels plots and records.
    """

    name: str
    strokes: tuple[MinJerkStroke, ...]
    origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    obstacle_height_m: float | None = None
    obstacle_above: bool = False
    _starts: list[float] = field(init=False, repr=False, compare=False)
    _bases: list[tuple[float, float, float]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        require(bool(self.name), "trajectory name must not be empty")
        t_prev = -math.inf
        for s in self.strokes:
            require(s.duration_s > 0.0, f"stroke duration_s must be > 0, got {s.duration_s}")
            require(s.start_s >= t_prev - 1e-12, "strokes must not overlap and must be in time order")
            t_prev = s.start_s + s.duration_s
        bases = []
        p = self.origin_m
        for s in self.strokes:
            bases.append(p)
            p = (p[0] + s.delta_m[0], p[1] + s.delta_m[1], p[2] + s.delta_m[2])
        object.__setattr__(self, "_starts", [s.start_s for s in self.strokes])
        object.__setattr__(self, "_bases", bases)

    @property
    def duration_s(self) -> float:
        """Time at which the last stroke ends (s, from the trajectory's own zero)."""
        return max((s.start_s + s.duration_s for s in self.strokes), default=0.0)

    def state_xz(self, t_s: float) -> tuple[float, float, float, float, float, float]:
        """(x, z, v_x, v_z, a_x, a_z) at ``t_s`` in m, m/s, m/s^2 - the fast path of the 1 kHz step."""
        p, v, a = self._eval(t_s)
        return p[0], p[2], v[0], v[2], a[0], a[2]

    def sample(self, t_s: float) -> ArmSample:
        """End-effector state at ``t_s`` (s from the trajectory's zero)."""
        p, v, a = self._eval(t_s)
        return ArmSample(time_s=t_s, position_m=p, velocity_m_s=v, acceleration_m_s2=a)

    def _eval(
        self, t_s: float
    ) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
        i = bisect.bisect_right(self._starts, t_s) - 1
        if i < 0:
            return self.origin_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        s = self.strokes[i]
        base = self._bases[i]
        tau = (t_s - s.start_s) / s.duration_s
        d = s.delta_m
        if tau >= 1.0:
            return (base[0] + d[0], base[1] + d[1], base[2] + d[2]), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        t2 = tau * tau
        t3 = t2 * tau
        pos = t3 * (10.0 - 15.0 * tau + 6.0 * t2)
        vel = 30.0 * t2 * (1.0 - 2.0 * tau + t2) / s.duration_s
        acc = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (s.duration_s * s.duration_s)
        return (
            (base[0] + d[0] * pos, base[1] + d[1] * pos, base[2] + d[2] * pos),
            (d[0] * vel, d[1] * vel, d[2] * vel),
            (d[0] * acc, d[1] * acc, d[2] * acc),
        )

    def peaks(self, dt_s: float = 1e-3) -> tuple[float, float]:
        """(peak speed m/s, peak acceleration m/s^2) by sampling every ``dt_s`` (for checks)."""
        ts = np.arange(0.0, self.duration_s + dt_s, dt_s)
        vmax = amax = 0.0
        for t in ts:
            _, v, a = self._eval(float(t))
            vmax = max(vmax, math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2))
            amax = max(amax, math.sqrt(a[0] ** 2 + a[1] ** 2 + a[2] ** 2))
        return vmax, amax


def _chain(
    name: str,
    moves: list[tuple[tuple[float, float, float], float, float]],
    obstacle_height_m: float | None = None,
    obstacle_above: bool = False,
) -> ArmTrajectory:
    """Strokes from (delta_m, duration_s, pause_after_s) triples, back to back."""
    t = 0.0
    strokes = []
    for delta, duration, pause in moves:
        strokes.append(MinJerkStroke(start_s=t, duration_s=duration, delta_m=delta))
        t += duration + pause
    return ArmTrajectory(
        name=name, strokes=tuple(strokes), obstacle_height_m=obstacle_height_m, obstacle_above=obstacle_above
    )


def hold(duration_s: float = 5.0) -> ArmTrajectory:
    """The arm stays still (a single zero-length stroke of ``duration_s``)."""
    return ArmTrajectory(name="hold", strokes=(MinJerkStroke(0.0, duration_s, (0.0, 0.0, 0.0)),))


def transport(
    peak_speed_m_s: float = TRANSPORT_PEAKS[0], peak_accel_m_s2: float = TRANSPORT_PEAKS[1]
) -> ArmTrajectory:
    """Daily-object transport (paper V-A, Fig. 10a: max 1.40 m/s, 3.82 m/s^2).

    Lift 0.10 m, carry along x by the stroke that has exactly the paper's peaks (0.84 m in
    1.13 s), lower 0.10 m; the lift and lower strokes are gentler (their peaks are below the
    carry's), so the trajectory's peaks are the paper's.
    """
    carry_m, carry_s = stroke_for_peaks(peak_speed_m_s, peak_accel_m_s2)
    lift_s = 0.6
    return _chain(
        "transport",
        [
            ((0.0, 0.0, 0.10), lift_s, 0.2),
            ((carry_m, 0.0, 0.0), carry_s, 0.2),
            ((0.0, 0.0, -0.10), lift_s, 0.0),
        ],
    )


def shaking(
    peak_speed_m_s: float = SHAKING_PEAKS[0],
    peak_accel_m_s2: float = SHAKING_PEAKS[1],
    cycles: int = 3,
) -> ArmTrajectory:
    """Dynamic shaking of the box of beads (paper V-C, Fig. 10b: max 1.38 m/s, 8.15 m/s^2).

    ``cycles`` back-and-forth pairs of horizontal strokes (along x, in the pad plane) with exactly
    the paper's peaks (0.38 m in 0.52 s each), starting with a half stroke so the arm ends where
    it started. Horizontal, because vertical strokes with a peak acceleration below g (8.15 <
    9.81 m/s^2) would never lift the beads off the box's floor - no rattling at all.
    """
    require(cycles >= 1, f"cycles must be >= 1, got {cycles}")
    d, t = stroke_for_peaks(peak_speed_m_s, peak_accel_m_s2)
    half_d, half_t = d / 2.0, t / math.sqrt(2.0)  # same peak acceleration, lower speed
    moves: list[tuple[tuple[float, float, float], float, float]] = [((half_d, 0.0, 0.0), half_t, 0.0)]
    for _ in range(cycles):
        moves.append(((-d, 0.0, 0.0), t, 0.0))
        moves.append(((d, 0.0, 0.0), t, 0.0))
    moves.append(((-half_d, 0.0, 0.0), half_t, 0.0))
    return _chain("shaking", moves)


def collision(
    overtravel_mm: float = 10.0,
    peak_speed_m_s: float = COLLISION_PEAKS[0],
    peak_accel_m_s2: float = COLLISION_PEAKS[1],
) -> ArmTrajectory:
    """Obstacle collision with the screwdriver (paper V-D, Fig. 10c: max 0.47 m/s, 0.65 m/s^2).

    The arm lifts the object (held shaft up) by the stroke with the paper's peaks (0.56 m in
    2.23 s); the shaft's tip meets a rigid overhead obstacle ``overtravel_mm`` before the arm
    stops (the impact), so the obstacle pushes the object down through the fingers while the
    arm finishes its stroke; then the arm rests 0.5 s and lowers back.
    """
    require(0.0 <= overtravel_mm < 200.0, f"overtravel_mm must be in [0, 200), got {overtravel_mm}")
    d, t = stroke_for_peaks(peak_speed_m_s, peak_accel_m_s2)
    return _chain(
        "collision",
        [((0.0, 0.0, d), t, 0.5), ((0.0, 0.0, -d), t, 0.0)],
        obstacle_height_m=d - overtravel_mm * 1e-3,
        obstacle_above=True,
    )


def data_collection_load_n(
    offset_x_mm: float, offset_y_mm: float, stiffness_n_per_mm: float = IMPEDANCE_STIFFNESS_N_PER_MM
) -> tuple[float, float]:
    """Horizontal load (N, x and y) the follower's impedance puts on the block: K x offset (III-D)."""
    return stiffness_n_per_mm * offset_x_mm, stiffness_n_per_mm * offset_y_mm


def sample_collection_offsets_mm(rng: np.random.Generator) -> tuple[float, float]:
    """Random leader-arm offsets of one data-collection trial: |dx| < 35 mm, |dy| < 21 mm (III-D)."""
    return float(rng.uniform(-35.0, 35.0)), float(rng.uniform(-21.0, 21.0))
