"""PD baseline on contact area and marker signal (paper Sec. IV-A, Table I).

Symbols (paper -> code -> unit):
    c_n        contact_area_px        px     pixels of the thresholded contact mask
    d_n        marker_signal_px       px     length of the sum of marker displacement vectors
    c_ref      c_ref_px               px     contact area to hold
    Q_d        q_d                    1      weight of d (tighten under shear)
    K_P        k_p_mm_s_per_px        mm/s/px
    K_D        k_d_mm_per_px          mm/px  (multiplies dc/dt in px/s)
    dt         dt_s                   s
    v_n        speed command          mm/s   (negative closes)

Law: v_n = K_P (c_n - c_ref - Q_d d_n) + K_D dc_n/dt, clipped to +-speed_max_mm_s; the goal sent is
p_n + v_n * lookahead_s at speed |v_n| (the gripper moves at v_n towards a goal that stays ahead of
it even when its state reading lags; re-sent every tick).
Table I: c_ref = 900, Q_d = 2, K_P = 1/(4e4 dt), K_D = 1/(3.6e5 dt), dt = 1/60 s.
The authors' code uses per-step gains k_p = 1/40000, k_d = 1/6000, which are the same gains at 60 Hz,
and c_ref = 1000: preset ``authors-code``. Before contact the gripper closes at 2.5 mm/s.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from letac.config import require
from letac.control.base import (
    ApproachConfig,
    ContactLatch,
    HoldingController,
    finite_or_none,
    usable_features,
    width_command,
)
from letac.errors import ConfigError
from letac.types import GripperState, Observation, WidthCommand

__all__ = ["PD_PRESETS", "PDConfig", "PDController", "pd_preset"]

_DT_60HZ = 1.0 / 60.0


@dataclass(frozen=True)
class PDConfig:
    """Gains and limits of the PD baseline (defaults: the paper's Table I)."""

    c_ref_px: float = 900.0
    q_d: float = 2.0
    k_p_mm_s_per_px: float = 1.0 / (4.0e4 * _DT_60HZ)
    k_d_mm_per_px: float = 1.0 / (3.6e5 * _DT_60HZ)
    dt_s: float = _DT_60HZ
    speed_max_mm_s: float = 15.0
    width_min_mm: float = 0.0
    width_max_mm: float = 110.0
    lookahead_s: float = 0.1
    approach: ApproachConfig = field(default_factory=ApproachConfig)

    def __post_init__(self) -> None:
        require(self.c_ref_px > 0.0, "pd.c_ref_px must be > 0")
        require(self.q_d >= 0.0, "pd.q_d must be >= 0")
        require(self.k_p_mm_s_per_px > 0.0, "pd.k_p_mm_s_per_px must be > 0")
        require(self.k_d_mm_per_px >= 0.0, "pd.k_d_mm_per_px must be >= 0")
        require(0.0 < self.dt_s <= 1.0, "pd.dt_s must be in (0, 1] s")
        require(self.speed_max_mm_s > 0.0, "pd.speed_max_mm_s must be > 0")
        require(self.width_min_mm < self.width_max_mm, "pd.width_min_mm must be below width_max_mm")
        require(0.0 < self.lookahead_s <= 2.0, "pd.lookahead_s must be in (0, 2] s")


PD_PRESETS: dict[str, PDConfig] = {
    "paper": PDConfig(),
    "authors-code": PDConfig(
        c_ref_px=1000.0, k_p_mm_s_per_px=(1.0 / 4.0e4) / _DT_60HZ, k_d_mm_per_px=1.0 / 6000.0
    ),
}


def pd_preset(name: str) -> PDConfig:
    """A named PD parameter set: ``paper`` (Table I) or ``authors-code``."""
    try:
        return PD_PRESETS[name]
    except KeyError:
        raise ConfigError(f"unknown PD preset {name!r}; choose one of {', '.join(PD_PRESETS)}") from None


class PDController(HoldingController):
    """The paper's PD baseline at 60 Hz; holds on missing or invalid tactile features."""

    name = "pd"

    def __init__(self, config: PDConfig | None = None) -> None:
        super().__init__()
        self.config = config or PDConfig()
        self.rate_hz = 1.0 / self.config.dt_s
        self.width_limits_mm = (self.config.width_min_mm, self.config.width_max_mm)
        self.speed_limit_mm_s = self.config.speed_max_mm_s
        self._latch = ContactLatch(self.config.approach)
        self._prev_c_px: float | None = None
        self._prev_time_s: float | None = None

    def with_config(self, **changes: object) -> PDController:
        """A new controller with some config fields replaced."""
        return PDController(replace(self.config, **changes))  # type: ignore[arg-type]

    @property
    def in_contact(self) -> bool:
        """Whether contact has been detected this episode (the law is switched on)."""
        return self._latch.in_contact

    def reset(self, gripper: GripperState, seed: int | None = None) -> None:
        """Start an episode: open-loop closing until contact."""
        super().reset(gripper, seed)
        self._latch.reset()
        self._prev_c_px = None
        self._prev_time_s = None

    def _control(self, observation: Observation) -> WidthCommand | None:
        cfg = self.config
        width = finite_or_none(observation.gripper.width_mm)
        if width is None:
            return None
        if not self._latch.update(observation):
            ap = cfg.approach
            target = width - ap.closing_speed_mm_s * max(ap.lookahead_s, cfg.dt_s)  # step() limits it
            return width_command(target, cfg.approach.closing_speed_mm_s, self.min_speed_mm_s)
        cd = usable_features(observation.features)
        t = finite_or_none(observation.time_s)
        if cd is None or t is None:
            self._prev_c_px = None
            return None
        c, d = cd
        dc_dt = 0.0
        if self._prev_c_px is not None and self._prev_time_s is not None:
            elapsed = t - self._prev_time_s
            dt = elapsed if 0.0 < elapsed < 10.0 * cfg.dt_s else cfg.dt_s
            dc_dt = (c - self._prev_c_px) / dt
        self._prev_c_px, self._prev_time_s = c, t
        v = cfg.k_p_mm_s_per_px * (c - cfg.c_ref_px - cfg.q_d * d) + cfg.k_d_mm_per_px * dc_dt
        v = min(max(v, -cfg.speed_max_mm_s), cfg.speed_max_mm_s)
        target = width + v * max(cfg.lookahead_s, cfg.dt_s)  # step() holds it to the width limits
        return width_command(target, v, self.min_speed_mm_s)
