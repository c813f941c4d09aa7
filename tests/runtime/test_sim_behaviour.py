"""Closed-loop behaviour in the simulator (GraspWorld + SimClock + perception + controller):
close on an empty gripper, converge on a held object, tighten when the load rises.

LeTac-MPC runs with the stand-in model (no checkpoint). Objects: the screwdriver (stiff, curved)
for all but PD, which with the paper's gains limit-cycles hard on it in our simulator (the contact
area jumps by thousands of px for 0.01 mm at first touch, and K_D dc/dt saturates the speed); PD is
checked on the avocado, where its limit cycle stays within a narrow band. Seeded: every run is the
same run.
"""

from __future__ import annotations

import numpy as np
import pytest

from letac.control.registry import make_controller
from letac.physics.objects import load_catalogue
from letac.physics.trajectories import hold
from letac.runtime.loop import EpisodeRecord, run_episode
from letac.runtime.safety import SafetyLimits
from letac.sim.world import GraspWorld, SimClock
from letac.tactile.features import TactileFeatureStream


class LoadRampClock(SimClock):
    """SimClock that, from ``t_load_s`` on, lets the hand go and ramps a horizontal external
    load on the object from 0 to ``load_n`` over ``ramp_s``."""

    def __init__(self, world: GraspWorld, t_load_s: float, load_n: float, ramp_s: float = 2.0) -> None:
        super().__init__(world)
        self.world, self.t_load_s, self.load_n, self.ramp_s = world, t_load_s, load_n, ramp_s

    def sleep_until(self, t_s: float) -> None:
        if t_s >= self.t_load_s:
            if self.world.status.hand_holding:
                self.world.release_hand()
            self.world.set_external_load(self.load_n * min(1.0, (t_s - self.t_load_s) / self.ramp_s), 0.0)
        super().sleep_until(t_s)


def _episode(
    name: str, obj: str, duration_s: float, *, hand_over: bool = True, load: tuple[float, float] | None = None
):
    world = GraspWorld(load_catalogue()[obj], hold(20.0), seed=0, hand_over=hand_over)
    world.sensor.with_truth = False
    ref = world.sensor.reference_frame().image
    model = None
    if name == "letac":
        from letac.control.standin import standin_model

        model = standin_model(ref)
    clock = LoadRampClock(world, *load) if load else SimClock(world)
    ep = run_episode(
        make_controller(name, model=model),
        world.gripper,
        world.sensor,
        clock,
        features=TactileFeatureStream(),
        duration_s=duration_s,
        safety=SafetyLimits(force_max_n=80.0),
        world_status=lambda: world.status,
        reference_image=ref,
    )
    return world, ep


def _window(ep: EpisodeRecord, name: str, t0: float, t1: float) -> np.ndarray:
    t = ep.column("time_s")
    return ep.column(name)[(t >= t0) & (t < t1)]


@pytest.mark.parametrize("name", ["letac", "mpc", "pd", "open-loop"])
def test_closes_on_an_empty_gripper(name: str) -> None:
    _, ep = _episode(name, "screwdriver", 1.0, hand_over=False)  # nothing holds the object: it falls
    w = ep.column("width_mm")
    assert w[-1] < w[0] - 0.5  # closing (2.5 mm/s approach; LeTac's own speed)
    assert np.all(np.diff(w) <= 1e-6)  # monotonically
    assert np.nanmax(ep.column("world.normal_force_n")) == 0.0


@pytest.mark.parametrize(
    ("name", "obj"),
    [("letac", "screwdriver"), ("mpc", "screwdriver"), ("open-loop", "screwdriver"), ("pd", "avocado")],
)
def test_converges_on_a_held_object(name: str, obj: str) -> None:
    # 9 s: the stand-in model's slow approach through the fingers' compliance (0.25 mm/N) settles
    # after ~7 s; the baselines settle within 2 s
    world, ep = _episode(name, obj, 9.0)
    w = _window(ep, "width_mm", 8.0, 9.0)
    f = _window(ep, "world.normal_force_n", 8.0, 9.0)
    # settled; PD with the paper's gains keeps a period-2 limit cycle of ~0.2 mm here (K_D times
    # the contact-area slope at touch is far above 1), so it gets a band instead of a point
    assert np.ptp(w) < (0.3 if name == "pd" else 0.1)
    assert np.all(f > 0.5) and f.mean() < 40.0  # holding, not crushing
    assert not world.status.broken and not world.status.dropped


@pytest.mark.parametrize("name", ["letac", "mpc"])
def test_tightens_when_the_load_rises(name: str) -> None:
    world, ep = _episode(name, "screwdriver", 7.0, load=(4.0, 1.0))
    f_before = _window(ep, "world.normal_force_n", 3.0, 4.0).mean()
    f_after = _window(ep, "world.normal_force_n", 6.5, 7.0).mean()
    d_before = _window(ep, "marker_signal_px", 3.0, 4.0).mean()
    d_after = _window(ep, "marker_signal_px", 6.5, 7.0).mean()
    w_before = _window(ep, "width_mm", 3.0, 4.0).mean()
    w_after = _window(ep, "width_mm", 6.5, 7.0).mean()
    assert not world.status.dropped
    assert d_after > d_before + 20.0  # the load shows in the marker signal
    assert f_after > f_before + 0.02 and w_after < w_before  # and the grip tightens
