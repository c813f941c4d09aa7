"""GraspWorld invariants: friction capacity decides holding, energy never grows, breakage at the
limit, relaxation follows its closed form, same seed same episode, the devices behind the interfaces."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from letac.interfaces import Clock, Gripper, TactileSensor
from letac.physics import trajectories
from letac.physics.gripper import GripperLimits
from letac.physics.objects import load_catalogue
from letac.sim.world import GraspWorld, SimClock, TrialSetup
from letac.types import WidthCommand

CAT = load_catalogue()
QUIET = GripperLimits(force_noise_n=0.0)


def _squeezed(name: str, squeeze_mm: float, **kw: object) -> GraspWorld:
    """Object already between the fingers, squeezed by ``squeeze_mm``, hand gone, arm still."""
    obj = CAT[name]
    w = GraspWorld(
        obj,
        None,
        seed=0,
        initial_width_mm=obj.width_mm - squeeze_mm,
        setup=TrialSetup(),
        hand_over=False,
        gripper_limits=QUIET,
        **kw,  # type: ignore[arg-type]
    )
    return w


@pytest.mark.parametrize("name", ["rigid_block", "egg", "tomato", "screwdriver"])
@pytest.mark.parametrize("ratio", [0.9, 1.1])
def test_holds_iff_load_within_friction_capacity(name: str, ratio: float) -> None:
    obj = replace(CAT[name], relaxation_fraction=0.0)
    w = GraspWorld(
        obj,
        None,
        initial_width_mm=obj.width_mm - 0.3,
        setup=TrialSetup(),
        hand_over=False,
        gripper_limits=QUIET,
        gravity_m_s2=0.0,
    )
    w.advance(0.01)
    force = w.status.normal_force_n
    capacity = (obj.mu_gel + obj.mu_dummy) * force
    assert force > 0 and w.status.friction_capacity_n == pytest.approx(capacity)
    w.set_external_load(ratio * capacity * 0.6, ratio * capacity * 0.8)
    w.advance(0.5)
    st = w.status
    if ratio < 1.0:
        assert st.slip_mm == 0.0 and not st.sliding
    else:
        assert st.slip_mm > 1.0


def test_no_contact_no_force_and_the_object_falls_out() -> None:
    obj = CAT["tomato"]
    w = GraspWorld(obj, None, initial_width_mm=obj.width_mm + 5.0, setup=TrialSetup(), hand_over=False)
    w.advance(0.5)
    st = w.status
    assert st.normal_force_n == 0.0 and not st.in_contact and w.contact_patch() is None
    assert st.dropped and st.failure == "drop"


def test_energy_never_grows_after_a_kick() -> None:
    for name, squeeze in (("rigid_block", 0.02), ("box_of_beads", 0.2), ("tomato", 0.5)):
        w = _squeezed(name, squeeze, gravity_m_s2=0.0)
        w.advance(0.05)
        m = w.obj.mass_kg
        w.apply_impulse(0.3 * m, -0.2 * m)  # 0.36 m/s
        energies = []
        for _ in range(400):
            w.advance(0.001)
            energies.append(w.mechanical_energy_j())
        e = np.array(energies)
        assert np.all(np.diff(e) <= 1e-15), name
        assert e[-1] < 1e-12  # friction stopped it
        assert w.status.slip_mm > 0.0


def test_contents_rattling_loses_energy() -> None:
    # beads given a shake by one hard arm stroke, then the arm rests: their energy decays to zero
    w = GraspWorld(
        CAT["box_of_beads"],
        trajectories.shaking(cycles=1),
        setup=TrialSetup(trajectory_delay_s=0.0),
        hand_over=False,
        initial_width_mm=CAT["box_of_beads"].width_mm - 3.0,
        gravity_m_s2=0.0,
    )
    w.advance(trajectories.shaking(cycles=1).duration_s + 0.01)
    e0 = w.mechanical_energy_j()
    w.advance(2.0)
    assert w.mechanical_energy_j() <= e0 + 1e-12


def test_stress_relaxation_follows_the_closed_form() -> None:
    obj = CAT["bagel"]
    w = _squeezed("bagel", 4.0)
    # held at a fixed width from t = 0: F(t) = F_el (1 - r_f + r_f exp(-t / tau))
    f_el = w.law.force_at(4.0)
    r, tau = obj.relaxation_fraction, obj.relaxation_time_s
    assert w.status.normal_force_n == pytest.approx(f_el, rel=1e-9)
    for t_end in (0.1, 1.0, 3.0, 12.0):
        w.advance_to(t_end)
        assert w.status.squeeze_mm == pytest.approx(4.0, abs=1e-9)
        expect = f_el * (1 - r + r * math.exp(-t_end / tau))
        assert w.status.normal_force_n == pytest.approx(expect, rel=1e-6)


@pytest.mark.parametrize(("limit_n", "breaks"), [(7.0, False), (12.0, True)])
def test_breakage_at_the_damage_force(limit_n: float, breaks: bool) -> None:
    obj = CAT["onion_ring"]
    assert obj.damage_force_n == 8.0
    w = GraspWorld(obj, None, setup=TrialSetup(), gripper_limits=QUIET)
    w.gripper_dynamics.limits  # noqa: B018
    w.gripper.set_force_limit(limit_n)
    w.gripper.command(WidthCommand(0.0, 5.0))
    peak = 0.0
    while w.time_s < 4.0 and not w.broken:
        w.advance(0.001)
        peak = max(peak, w.status.normal_force_n)
    assert w.broken is breaks
    if breaks:
        assert w.status.failure == "broken" and peak >= obj.damage_force_n
        assert peak < obj.damage_force_n + 0.5  # caught at the limit, not long after
    else:
        assert peak <= limit_n + 1e-2


def test_deformation_damage() -> None:
    obj = replace(CAT["peeled_egg"], damage_force_n=None, relaxation_fraction=0.0)
    assert obj.damage_deformation_mm is not None
    probe = GraspWorld(obj, None, setup=TrialSetup())
    f_crush = probe.law.force_at(probe.law.squeeze_at(1.0))  # placeholder to build the law
    # the force at which the object's compression reaches its deformation limit (bisection)
    lo, hi = 0.01, 80.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if probe.law.point_at_force(mid).object_compression_mm < obj.damage_deformation_mm:
            lo = mid
        else:
            hi = mid
    f_crush = hi
    for limit, breaks in ((0.9 * f_crush, False), (1.1 * f_crush, True)):
        limits = GripperLimits(force_noise_n=0.0, min_force_n=0.5) if limit < 5.0 else QUIET
        w = GraspWorld(obj, None, setup=TrialSetup(), gripper_limits=limits)
        w.gripper.set_force_limit(limit)
        w.gripper.command(WidthCommand(0.0, 10.0))
        w.advance(8.0)
        assert w.broken is breaks, limit


def _episode(seed: int) -> list[tuple[float, ...]]:
    w = GraspWorld(CAT["box_of_beads"], trajectories.transport(), seed=seed)
    w.gripper.command(WidthCommand(0.0, 15.0))
    out = []
    held = False
    for _ in range(300):
        w.advance(1 / 60)
        s = w.gripper.read_state()
        if not held and s.force_n > 8.0:
            w.gripper.command(WidthCommand(s.width_mm, 15.0))
            held = True
        st = w.status
        out.append((s.width_mm, s.force_n, st.normal_force_n, st.slip_mm, st.tangential_load_n))
    return out


def test_same_seed_same_episode_bit_for_bit() -> None:
    a, b, c = _episode(3), _episode(3), _episode(4)
    assert a == b
    assert a != c


def test_handover_releases_then_trajectory_starts() -> None:
    w = GraspWorld(CAT["egg"], trajectories.transport(), seed=2)
    assert w.status.hand_holding
    w.gripper.command(WidthCommand(0.0, 10.0))
    w.gripper.set_force_limit(6.0)
    w.advance(3.0)
    assert not w.status.hand_holding and w.release_time_s is not None
    assert w.trajectory_start_s == pytest.approx(w.release_time_s + w.setup.trajectory_delay_s)
    w.advance(trajectories.transport().duration_s + 2.0)
    st = w.status
    assert st.trajectory_started and not st.dropped and not st.broken


def test_taper_loosens_when_the_obstacle_pushes_the_screwdriver_down() -> None:
    obj = CAT["screwdriver"]
    tr = trajectories.collision(overtravel_mm=10.0)
    w = GraspWorld(
        obj,
        tr,
        setup=TrialSetup(trajectory_delay_s=0.0),
        hand_over=False,
        initial_width_mm=obj.width_mm - 0.3,
        gripper_limits=QUIET,
    )
    w.advance(tr.duration_s)
    st = w.status
    assert st.slip_mm > 9.0 and st.dropped  # pushed ~overtravel, loosened by the taper, fell out


def test_devices_satisfy_the_interfaces_and_clock_advances() -> None:
    w = GraspWorld(CAT["tomato"], None, seed=0)
    assert isinstance(w.gripper, Gripper)
    assert isinstance(w.sensor, TactileSensor)
    clock = SimClock(w)
    assert isinstance(clock, Clock)
    clock.sleep_until(0.25)
    assert clock.now_s() == pytest.approx(0.25)
    clock.sleep_until(0.1)
    assert clock.now_s() == pytest.approx(0.25)


def test_patch_for_the_renderer_is_consistent_with_the_force() -> None:
    w = _squeezed("tomato", 3.0)
    w.advance(0.01)
    p = w.contact_patch()
    assert p is not None
    pt = w.law.point_at_force(w.status.normal_force_n)
    assert p.normal_force_n == w.status.normal_force_n
    assert p.gel_depth_mm == pytest.approx(pt.gel_depth_mm) and p.squeeze_mm >= p.gel_depth_mm
    assert 0.0 <= p.conformity <= 1.0 and p.stick_ratio < 1.0  # gravity loads the contact
    assert p.shear_mm[1] > 0.0  # weight drags the gel down (pad y is down)


def test_sensor_renders_lazily_once_per_step() -> None:
    w = _squeezed("egg", 0.3)
    w.advance(0.01)
    f1 = w.sensor.read_frame()
    f2 = w.sensor.read_frame()
    assert f1 is f2
    assert f1.image.shape == (*w.sensor.frame_shape, 3)
    w.advance(0.001)
    f3 = w.sensor.read_frame()
    assert f3.seq == f1.seq + 1 and f3.time_s > f1.time_s


@pytest.mark.parametrize("force_n", [5.0, 15.0])
def test_rendered_truth_soft_wide_shallow_rigid_sharp_deep(force_n: float) -> None:
    """End to end through the renderer's ground truth: at equal grip force the soft tomato leaves a
    wider, much shallower dent than the rigid egg (DESIGN.md section 6)."""
    from letac.tactile.render import GelSightRenderer

    renderer = GelSightRenderer()
    truths = {}
    for name in ("egg", "tomato"):
        obj = CAT[name]
        probe = GraspWorld(obj, None, hand_over=False, setup=TrialSetup())
        squeeze = probe.law.squeeze_at(force_n)
        w = GraspWorld(
            obj,
            None,
            hand_over=False,
            setup=TrialSetup(),
            initial_width_mm=obj.width_mm - squeeze,
            gripper_limits=GripperLimits(force_noise_n=0.0, min_force_n=0.5),
        )
        w.advance(0.002)
        assert w.status.normal_force_n == pytest.approx(force_n, rel=0.05)
        frame = renderer.render(w.contact_patch(), seq=0, with_truth=True)
        assert frame.truth is not None
        truths[name] = frame.truth
    egg, tomato = truths["egg"], truths["tomato"]
    assert float(tomato.depth_mm.max()) < 0.5 * float(egg.depth_mm.max())
    assert int(tomato.contact_mask.sum()) > int(egg.contact_mask.sum())
