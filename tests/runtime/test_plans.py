"""The MPCs' planned trajectories in the tick records: recorded on the production path (a simulated
episode), consistent with the gripper model they plan with, with the command sent, and with the
box limits they name; saved and loaded with the records."""

from __future__ import annotations

import math

import numpy as np
import pytest

from letac.control.model_mpc import ModelMPCConfig
from letac.control.registry import make_controller
from letac.interfaces import PlanningController
from letac.runtime.loop import EpisodeRecord
from letac.runtime.records import load_episode, save_episode
from letac.runtime.sim_run import SimEpisodeSpec, run_sim_episode


@pytest.fixture(scope="module")
def mpc_episode() -> EpisodeRecord:
    return run_sim_episode(
        SimEpisodeSpec(object_name="tomato", controller="mpc", trajectory="transport", keep_frames_every=0)
    )


def _integrate(width0: float, v0: float, accels: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The double integrator [p; v]_{k+1} = [[1, dt], [0, 1]] [p; v]_k + [dt^2/2, dt] a_k (DESIGN §3)."""
    p, v = width0, v0
    ws, vs = [], []
    for a in accels:
        p, v = p + v * dt + 0.5 * a * dt * dt, v + a * dt
        ws.append(p)
        vs.append(v)
    return np.array(ws), np.array(vs)


def test_model_mpc_plans_follow_the_gripper_model_and_give_the_command(mpc_episode: EpisodeRecord) -> None:
    cfg = ModelMPCConfig()
    planned = [t for t in mpc_episode.ticks if t.plan is not None]
    # the approach (before contact) has no plan; once in contact every tick plans
    assert 100 < len(planned) < len(mpc_episode.ticks)
    previous_speed: float | None = None
    previous_tick = -2
    for t in planned:
        plan = t.plan
        assert plan is not None and plan.status == "optimal"
        assert plan.dt_s == pytest.approx(cfg.dt_s)
        assert len(plan.widths_mm) == len(plan.speeds_mm_s) == len(plan.accels_mm_s2) == cfg.horizon
        a = np.array(plan.accels_mm_s2)
        v0 = plan.speeds_mm_s[0] - a[0] * cfg.dt_s
        widths, speeds = _integrate(t.width_mm, v0, a, cfg.dt_s)
        np.testing.assert_allclose(plan.widths_mm, widths, atol=1e-6)
        np.testing.assert_allclose(plan.speeds_mm_s, speeds, atol=1e-6)
        if previous_speed is not None and previous_tick == t.tick - 1:
            # the speed the plan starts from is the one planned a tick earlier (clipped to the box)
            assert v0 == pytest.approx(
                min(max(previous_speed, -cfg.speed_max_mm_s), cfg.speed_max_mm_s), abs=1e-6
            )
        previous_speed, previous_tick = plan.speeds_mm_s[0], t.tick
        target = min(max(plan.widths_mm[0], cfg.width_min_mm), max(cfg.width_max_mm, t.width_mm))
        assert t.command_width_mm == pytest.approx(target)


def test_active_bounds_name_the_limits_the_plan_touches(mpc_episode: EpisodeRecord) -> None:
    cfg = ModelMPCConfig()
    seen: set[str] = set()
    for t in mpc_episode.ticks:
        if t.plan is None:
            continue
        a = np.abs(np.array(t.plan.accels_mm_s2))
        v = np.array(t.plan.speeds_mm_s)
        assert ("accel_max" in t.plan.active_bounds or "accel_min" in t.plan.active_bounds) == bool(
            np.any(a >= cfg.accel_max_mm_s2 - 1e-5)
        )
        assert ("speed_min" in t.plan.active_bounds) == bool(np.any(v <= -cfg.speed_max_mm_s + 1e-5))
        seen.update(t.plan.active_bounds)
    # right after contact the plan brakes the approach as hard as the acceleration box allows
    assert seen & {"accel_max", "accel_min"}


def test_plans_survive_save_and_load(mpc_episode: EpisodeRecord, tmp_path) -> None:
    save_episode(mpc_episode, tmp_path)
    back = load_episode(tmp_path)
    assert [t.plan for t in back.ticks] == [t.plan for t in mpc_episode.ticks]


def test_letac_plans_over_its_horizon_and_others_do_not_plan() -> None:
    ep = run_sim_episode(
        SimEpisodeSpec(
            object_name="tomato", controller="letac", trajectory="hold", duration_s=1.0, keep_frames_every=0
        ),
        model="standin",
    )
    planned = [t for t in ep.ticks if t.plan is not None]
    assert planned, "the stand-in LeTac MPC planned on no tick"
    for t in planned:
        assert len(t.plan.widths_mm) == 15 and t.plan.dt_s == pytest.approx(1 / 25)
        if t.plan.status == "optimal":
            assert t.command_width_mm == pytest.approx(
                min(max(t.plan.widths_mm[0], 0.0), max(70.0, t.width_mm))
            )
    pd = run_sim_episode(
        SimEpisodeSpec(
            object_name="tomato", controller="pd", trajectory="hold", duration_s=0.5, keep_frames_every=0
        )
    )
    assert all(t.plan is None for t in pd.ticks)
    assert isinstance(make_controller("mpc"), PlanningController)
    assert not isinstance(make_controller("pd"), PlanningController)
    assert not math.isnan(planned[0].plan.widths_mm[0])
