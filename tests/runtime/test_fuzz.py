"""Fuzz: 100,000 ticks of random and hostile observations through watchdog + controller + safety.

Observations go straight to :class:`GuardedController` (the loop's decision step) with precomputed
features, so the test is fast. Every registered controller gets an equal share of the ticks (letac
with the stand-in model). Invariant: no exception escapes and every command sent satisfies the
safety limits; holds send the last safe width.
"""

from __future__ import annotations

import math

import numpy as np

from letac.control.registry import CONTROLLER_NAMES, make_controller
from letac.control.standin import standin_model
from letac.interfaces import Controller
from letac.runtime.safety import SafetyLimits
from letac.runtime.watchdog import GuardedController, WatchdogConfig
from letac.types import GripperState, Observation, TactileFeatures, TactileFrame

TOTAL_TICKS = 100_000
HW = (48, 64)


def _frame_pool(rng: np.random.Generator) -> list[np.ndarray]:
    h, w = HW
    base = np.full((h, w, 3), 120, dtype=np.uint8)
    pool = [base, np.zeros_like(base), np.full_like(base, 255)]  # reference, black, white
    pool += [rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8) for _ in range(5)]
    pool += [np.clip(base.astype(int) - 10 * k, 0, 255).astype(np.uint8) for k in range(1, 6)]
    return pool


def _controller(name: str) -> Controller:
    """A fresh controller by registry name (letac: the stand-in model on a flat reference frame)."""
    if name == "letac":
        return make_controller("letac", model=standin_model(np.full((*HW, 3), 120, dtype=np.uint8)))
    return make_controller(name)


def test_fuzz_100k_ticks_never_escape_the_limits() -> None:
    limits = SafetyLimits(width_min_mm=0.0, width_max_mm=110.0, speed_max_mm_s=100.0, force_max_n=60.0)
    rng = np.random.default_rng(2024)
    pool = _frame_pool(rng)
    bad_images = [np.zeros((10, 10, 3), np.uint8), np.zeros((*HW, 3), np.float32), np.zeros(HW, np.uint8)]
    per = TOTAL_TICKS // len(CONTROLLER_NAMES)
    total = 0
    holds = 0
    for ci, name in enumerate(CONTROLLER_NAMES):
        guard = GuardedController(_controller(name), limits, WatchdogConfig())
        r = rng.random((per, 8))
        noise = rng.normal(size=(per, 4))
        idx = rng.integers(0, len(pool), size=per)
        width, t, seq = 50.0, 0.0, 0
        guard.reset(GripperState(0.0, width, 0.0, 0.0), seed=ci)
        last_sent = guard.last_safe_width_mm
        for k in range(per):
            # plausible evolution
            t += 1.0 / 60.0 if r[k, 0] > 0.02 else rng.uniform(-1.0, 5.0)  # time jumps, backwards too
            width = float(np.clip(width + noise[k, 0], 0.0, 110.0))
            force = abs(8.0 * noise[k, 1] + 5.0)
            c, d = abs(900.0 + 700.0 * noise[k, 2]), abs(40.0 * noise[k, 3])
            if r[k, 1] > 0.1:
                seq += 1
            frame: TactileFrame | None = TactileFrame(pool[idx[k]], t, seq)
            feats: TactileFeatures | None = TactileFeatures(c, d, valid=r[k, 2] > 0.05)
            w_obs, f_obs, v_obs, t_obs = width, force, noise[k, 0] * 60.0, t
            a = r[k, 3]
            if a < 0.03:
                w_obs = [math.nan, math.inf, -math.inf, 1e300, -5.0][k % 5]
            elif a < 0.06:
                f_obs = [math.nan, math.inf, -math.inf, 1e9][k % 4]
            elif a < 0.08:
                v_obs = math.nan
            elif a < 0.10:
                t_obs = [math.nan, math.inf, -math.inf][k % 3]
            elif a < 0.14:
                frame = None
            elif a < 0.17:
                frame = TactileFrame(pool[idx[k]], t - rng.uniform(0.3, 100.0), seq)  # stale timestamp
            elif a < 0.19:
                frame = TactileFrame(pool[idx[k]], t + 10.0, seq)  # from the future
            elif a < 0.21:
                frame = TactileFrame(bad_images[k % 3], t, seq)  # type: ignore[arg-type]
            elif a < 0.24:
                feats = TactileFeatures(
                    [math.nan, math.inf, -1.0, 1e15][k % 4], [math.inf, math.nan, -3.0, 1e15][k % 4]
                )
            elif a < 0.27:
                feats = None
            elif a < 0.30:
                width = float(np.clip(width + rng.choice([-40.0, 40.0]), 0.0, 110.0))  # jump
                w_obs = width
            obs = Observation(t_obs, GripperState(t_obs, w_obs, v_obs, f_obs), frame, feats)
            decision = guard.tick(obs)  # must not raise
            cmd = decision.command
            assert limits.contains(cmd), (name, k, cmd, decision.events)
            if decision.held and "safety:force_guard" not in decision.events:
                assert cmd.width_mm == last_sent
            holds += decision.held
            last_sent = cmd.width_mm
            total += 1
        assert guard.counts["controller_error"] == 0, name  # controllers hold by themselves
    assert total == per * len(CONTROLLER_NAMES) >= TOTAL_TICKS - len(CONTROLLER_NAMES)
    assert 0.1 * total < holds < 0.9 * total
