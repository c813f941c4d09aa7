"""Metrics of one grasp trial from its time series (paper Sec. V, and more).

Symbols (all per trial):

| symbol | name            | unit | meaning                                                      |
|--------|-----------------|------|--------------------------------------------------------------|
| t      | time_s          | s    | tick times                                                   |
| p      | width_mm        | mm   | gripper width                                                |
| F      | force_n         | N    | true grip (normal) force on the object                       |
| t_c    | contact_time_s  | s    | first tick with F above the contact threshold                |
| t_s    | settle_time_s   | s    | first time after t_c from which |dp/dt| stays below a band    |
| F̄, σ_F | force_mean_n/std| N    | mean and std of F over [t_s, end] ("after stabilisation");   |
|        |                 |      | if the width never settles, over the second half of contact  |
| s      | slip_mm         | mm   | total gross slip of the object in the fingers                |

Success means: the object was neither dropped nor broken and the grip force never reached the
gripper's force limit (the paper counts 'reach force limit' as a failure).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from letac.errors import InputError

__all__ = ["FailureKind", "MetricsConfig", "TrialMetrics", "compute_metrics"]


class FailureKind(StrEnum):
    """Why a trial failed ("none" when it succeeded). Order = precedence when several apply."""

    NONE = "none"
    BROKEN = "broken"
    DROP = "drop"
    FORCE_LIMIT = "force limit"
    NO_GRASP = "no grasp"


@dataclass(frozen=True, slots=True)
class MetricsConfig:
    """Thresholds of the metrics.

    ``contact_force_n``: force above which the fingers count as touching; ``settle_speed_mm_s``
    and ``settle_hold_s``: the width is 'settled' once its speed stays below the band for that
    long; ``force_limit_fraction``: a force at or above this fraction of the gripper's limit,
    sustained for ``force_limit_hold_s``, counts as 'reached the force limit'.
    """

    contact_force_n: float = 0.3
    settle_speed_mm_s: float = 0.5
    settle_hold_s: float = 0.5
    force_limit_fraction: float = 0.95
    force_limit_hold_s: float = 0.1


@dataclass(frozen=True, slots=True)
class TrialMetrics:
    """Outcome of one trial. Forces are ``nan`` when undefined (no contact, no settling)."""

    success: bool
    failure: FailureKind
    force_mean_n: float
    force_std_n: float
    peak_force_n: float
    settle_time_s: float
    contact_time_s: float
    slip_mm: float
    settled: bool

    def to_json(self) -> dict[str, object]:
        """JSON-ready dict (nan -> None)."""
        out: dict[str, object] = {}
        for key, value in asdict(self).items():
            if isinstance(value, FailureKind):
                out[key] = value.value
            elif isinstance(value, float) and not np.isfinite(value):
                out[key] = None
            else:
                out[key] = value
        return out


def _first_sustained(mask: NDArray[np.bool_], time_s: NDArray[np.float64], hold_s: float) -> int:
    """Index of the first tick from which ``mask`` stays true for at least ``hold_s`` (or -1)."""
    n = mask.size
    run_start = -1
    for i in range(n):
        if mask[i]:
            if run_start < 0:
                run_start = i
            if time_s[i] - time_s[run_start] >= hold_s:
                return run_start
        else:
            run_start = -1
    return -1


def compute_metrics(
    time_s: NDArray[np.float64],
    width_mm: NDArray[np.float64],
    force_n: NDArray[np.float64],
    *,
    force_limit_n: float,
    dropped: bool,
    broken: bool,
    slip_mm: float,
    config: MetricsConfig | None = None,
) -> TrialMetrics:
    """Metrics of one trial from per-tick arrays of equal length (see the module's symbol table)."""
    cfg = config or MetricsConfig()
    t = np.asarray(time_s, dtype=np.float64)
    p = np.asarray(width_mm, dtype=np.float64)
    f = np.asarray(force_n, dtype=np.float64)
    if not (t.ndim == p.ndim == f.ndim == 1 and t.size == p.size == f.size):
        raise InputError("time_s, width_mm and force_n must be 1-D arrays of the same length")
    if t.size < 2:
        raise InputError("a trial needs at least two ticks to compute metrics")
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise InputError("time_s must be finite and strictly increasing")
    f_clean = np.where(np.isfinite(f), f, 0.0)
    touching = f_clean > cfg.contact_force_n
    contact_idx = int(np.argmax(touching)) if touching.any() else -1
    peak = float(f_clean.max())

    limit_mask = f_clean >= cfg.force_limit_fraction * force_limit_n
    hit_limit = _first_sustained(limit_mask, t, cfg.force_limit_hold_s) >= 0

    settle_idx = -1
    if contact_idx >= 0:
        speed = np.abs(np.gradient(p, t))
        calm = speed < cfg.settle_speed_mm_s
        calm[:contact_idx] = False
        calm &= touching
        settle_idx = _first_sustained(calm, t, cfg.settle_hold_s)

    settle_time = float(t[settle_idx] - t[0]) if settle_idx >= 0 else float("nan")
    if settle_idx >= 0:
        after = f_clean[settle_idx:]
    elif contact_idx >= 0:
        after = f_clean[(contact_idx + t.size) // 2 :]
    else:
        after = np.zeros(0)
    mean, std = (float(after.mean()), float(after.std())) if after.size else (float("nan"), float("nan"))

    if broken:
        failure = FailureKind.BROKEN
    elif dropped:
        failure = FailureKind.DROP
    elif hit_limit:
        failure = FailureKind.FORCE_LIMIT
    elif contact_idx < 0:
        failure = FailureKind.NO_GRASP
    else:
        failure = FailureKind.NONE
    return TrialMetrics(
        success=failure is FailureKind.NONE,
        failure=failure,
        force_mean_n=mean,
        force_std_n=std,
        peak_force_n=peak,
        settle_time_s=settle_time,
        contact_time_s=float(t[contact_idx] - t[0]) if contact_idx >= 0 else float("nan"),
        slip_mm=float(slip_mm),
        settled=settle_idx >= 0,
    )
