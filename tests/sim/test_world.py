"""GraspWorld (on MuJoCo) invariants: friction capacity decides holding, the grasp's limit surface
decides pivoting, energy never grows, free flight keeps momentum and energy, no interpenetration,
breakage at the limit, relaxation follows its closed form, the static force-width curve is the
law's, the hand lets go over its ramp, same seed same episode, the devices behind the interfaces."""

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
    # squeezes whose kinetic friction stops a 0.36 m/s kick within the slip limit
    for name, squeeze in (("rigid_block", 0.1), ("box_of_beads", 0.2), ("tomato", 3.0)):
        w = _squeezed(name, squeeze, gravity_m_s2=0.0)
        w.advance(0.05)
        m = w.obj.mass_kg
        w.apply_impulse(0.3 * m, -0.2 * m)  # 0.36 m/s
        energies = []
        for _ in range(600):
            w.advance(0.001)
            energies.append(w.mechanical_energy_j())
        e = np.array(energies)
        # MuJoCo's constraint springs hold a little energy of their own: allow 0.1 % of the kick
        assert np.all(np.diff(e) <= 1e-3 * e[0]), name
        assert w.status.slip_speed_mm_s < 1e-2, name  # friction stopped it
        assert e[-1] < 0.05 * e[0], name  # (without gravity, a few beads drift on in the box)
        assert 0.0 < w.status.slip_mm < w.obj.slip_limit_mm and not w.dropped, name


def test_free_flight_keeps_momentum_and_energy() -> None:
    # fingers wide open, no gravity: a pushed object flies straight on at constant speed
    obj = CAT["egg"]
    w = GraspWorld(
        obj, None, initial_width_mm=obj.width_mm + 10.0, setup=TrialSetup(), hand_over=False, gravity_m_s2=0.0
    )
    w.advance(0.01)
    w.apply_impulse(0.2 * obj.mass_kg, 0.1 * obj.mass_kg)  # (0.2, 0.1) m/s
    e0 = w.mechanical_energy_j()
    x0, z0 = w.status.slip_x_mm, w.status.slip_z_mm
    w.advance(0.05)
    assert w.mechanical_energy_j() == pytest.approx(e0, rel=1e-9)
    assert e0 == pytest.approx(0.5 * obj.mass_kg * (0.2**2 + 0.1**2), rel=1e-9)
    st = w.status
    assert st.slip_x_mm - x0 == pytest.approx(10.0, rel=1e-3) and st.slip_z_mm - z0 == pytest.approx(
        5.0, rel=1e-3
    )


def test_free_fall_follows_the_closed_form() -> None:
    obj = CAT["tomato"]
    w = GraspWorld(obj, None, initial_width_mm=obj.width_mm + 10.0, setup=TrialSetup(), hand_over=False)
    w.advance(0.05)
    # semi-implicit Euler at 1 ms: z_n = -g h^2 n (n + 1) / 2
    n = w.step_count
    assert w.status.slip_z_mm == pytest.approx(-9.81 * 1e-6 * n * (n + 1) / 2 * 1e3, rel=1e-9)


@pytest.mark.parametrize("lever", [0.5, 2.0])
def test_an_object_grasped_off_its_centre_pivots_iff_the_limit_surface_says_so(lever: float) -> None:
    """An egg grasped d beside its centre of mass: gravity loads the grasp with m g and m g d,
    and it turns in the fingers iff (m g / f_max)^2 + (m g d / tau_max)^2 > 1. The grip is set
    so that the weight alone takes a quarter of the limit; d is ``lever`` times the critical one."""
    obj = replace(CAT["egg"], relaxation_fraction=0.0)
    load = obj.mass_kg * 9.81
    probe = GraspWorld(obj, None, setup=TrialSetup(), hand_over=False)
    squeeze = probe.law.squeeze_at(2.0 * load / (obj.mu_gel + obj.mu_dummy))
    probe = GraspWorld(
        obj, None, setup=TrialSetup(), hand_over=False, initial_width_mm=obj.width_mm - squeeze
    )
    f_max, t_max = probe._limits()
    d_crit_mm = t_max * math.sqrt(1.0 - (load / f_max) ** 2) / load * 1e3
    setup = TrialSetup(grasp_offset_mm=(lever * d_crit_mm, 0.0))
    w = GraspWorld(
        obj, None, initial_width_mm=obj.width_mm - squeeze, setup=setup, hand_over=False, gripper_limits=QUIET
    )
    w.advance(0.3)
    turned = abs(w.status.rotation_deg) > 1.0
    assert turned is (lever > 1.0), w.status.rotation_deg
    if not turned:
        assert abs(w.status.rotation_deg) < 0.01 and abs(w.status.slip_z_mm) < 0.01


def test_static_force_width_curve_is_the_laws() -> None:
    obj = replace(CAT["tomato"], relaxation_fraction=0.0)
    for squeeze in (0.5, 2.0, 5.0):
        w = GraspWorld(
            obj,
            None,
            initial_width_mm=obj.width_mm - squeeze,
            setup=TrialSetup(),
            hand_over=False,
            gripper_limits=QUIET,
            gravity_m_s2=0.0,
        )
        w.advance(0.2)
        assert w.status.width_mm == pytest.approx(obj.width_mm - squeeze, abs=1e-9)
        assert w.status.normal_force_n == pytest.approx(w.law.force_at(squeeze), rel=1e-9)


def _shaken_box(cycles: int, gravity_m_s2: float = 9.81) -> GraspWorld:
    """The box of beads squeezed 3 mm, hand gone, the shaking trajectory starting at once."""
    return GraspWorld(
        CAT["box_of_beads"],
        trajectories.shaking(cycles=cycles),
        setup=TrialSetup(trajectory_delay_s=0.0),
        hand_over=False,
        initial_width_mm=CAT["box_of_beads"].width_mm - 3.0,
        gravity_m_s2=gravity_m_s2,
    )


def test_no_interpenetration_of_beads_and_shell() -> None:
    w = _shaken_box(cycles=2)
    worst = 0.0
    knocks = 0.0
    for _ in range(int(trajectories.shaking(cycles=2).duration_s / 0.01)):
        w.advance(0.01)
        d = w.data
        for i in range(d.ncon):
            worst = max(worst, -float(d.contact[i].dist))
        knocks = max(knocks, w.status.contents_force_n)
    assert worst < 1.0e-3  # m: under a millimetre, MuJoCo's soft contact at 8 m/s^2 shaking
    assert (
        knocks > CAT["box_of_beads"].contents_mass_kg * 9.81
    )  # the beads hit the walls harder than they weigh


def test_contents_rattling_loses_energy() -> None:
    # beads given a shake by one hard arm stroke, then the arm rests: their energy decays to zero
    w = _shaken_box(cycles=1, gravity_m_s2=0.0)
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
    struck = False
    while w.time_s < tr.duration_s and not w.dropped:
        w.advance(0.001)
        struck = struck or w.status.obstacle_force_n > 0.0
    st = w.status
    # the shaft's tip strikes the plate, which pushes the handle down through the fingers; the
    # handle narrows upwards, so the grip loosens and the screwdriver falls out
    assert struck and st.dropped and st.slip_z_mm < -obj.slip_limit_mm + 1.0


def test_handover_withdraws_the_support_over_its_ramp() -> None:
    setup = TrialSetup(release_force_n=2.0, release_hold_s=0.2, release_ramp_s=0.4, trajectory_delay_s=0.5)
    w = GraspWorld(CAT["tomato"], trajectories.transport(), setup=setup, gripper_limits=QUIET)
    w.gripper.command(WidthCommand(CAT["tomato"].width_mm - 3.0, 20.0))
    supports = []
    while w.release_time_s is None:
        w.advance(0.01)
        supports.append(w.status.hand_support)
    s = np.array(supports)
    ramp = s[(s > 0.0) & (s < 1.0)]
    assert len(ramp) == pytest.approx(40, abs=2) and np.all(np.diff(ramp) < 0)  # 0.4 s, falling
    assert w.trajectory_start_s == pytest.approx(w.release_time_s + 0.5)
    assert not w.status.hand_holding and w.status.hand_support == 0.0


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


def test_an_open_hand_shows_the_object_as_a_near_patch() -> None:
    """Held by the hand between open fingers, the object touches nothing and lies half the
    opening past its width from the gel: a near patch (no dent, no force, approach minus that
    gap) within NEAR_GAP_MAX_MM, None beyond it."""
    from letac.types import NEAR_GAP_MAX_MM

    obj = CAT["rigid_block"]
    for extra_mm in (1.0, 2.0 * NEAR_GAP_MAX_MM + 2.0):
        w = GraspWorld(obj, None, initial_width_mm=obj.width_mm + extra_mm, setup=TrialSetup())
        w.advance(0.02)
        assert w.status.normal_force_n == 0.0 and not w.status.in_contact and not w.dropped
        patch = w.contact_patch()
        if extra_mm < 2.0 * NEAR_GAP_MAX_MM:
            assert patch is not None and patch.gel_depth_mm == 0.0 and patch.normal_force_n == 0.0
            gap = 0.5 * (w.gripper.read_state().width_mm - obj.width_mm)
            assert patch.squeeze_mm == pytest.approx(-gap, abs=2e-3)
        else:
            assert patch is None
