"""The simulated grasp world: gripper + object + arm trajectory + GelSight renderer, 1 kHz inside.

:class:`GraspWorld` owns the physics state and steps it in fixed 1 ms steps (time is an integer
step count times 1 ms, so runs are bit-for-bit repeatable). It exposes the devices the runtime
uses, behind the letac interfaces: ``world.gripper`` (:class:`SimGripper`, a
:class:`~letac.interfaces.Gripper`), ``world.sensor`` (:class:`SimTactileSensor`, a
:class:`~letac.interfaces.TactileSensor` that renders the current contact when read) and
:class:`SimClock` (a :class:`~letac.interfaces.Clock` whose ``sleep_until`` advances the world).

One trial (DESIGN.md section 7): a 'hand' holds the object centred between the open fingers at a
seeded pose (:class:`TrialSetup`); it lets go once the grip force has stayed above a seeded
threshold for a while (or at a timeout), and the arm trajectory starts a seeded delay later.

Per 1 ms step:

1. the gripper moves (``GripperDynamics.step``) against the object's reaction
   F(w) = (1 - r_f) F_el(delta) + M + c_n d delta / dt, delta = W0 + t_w u_z - w, where F_el is the
   tabulated series law of :class:`~letac.physics.contact.ContactLaw` (gel, object and the
   fingers' structural compliance ``finger_compliance_mm_per_n``, by default the value fitted to
   the authors' data that the collection rig uses too) and M a Maxwell branch
   (stress relaxation, exact exponential update) - both dissipative;
2. loose contents (beads) move inside the shell: a mass in a clearance, hitting the walls through
   a damped spring set from the restitution coefficient (semi-implicit Euler);
3. the tangential load T = m (g - a_arm) + contents + external + obstacle is compared with the
   friction capacity (mu_g + mu_d) F: stick while |T| <= capacity, otherwise the object slides
   (kinetic friction k_mu (mu_g + mu_d) F, semi-implicit, stopping when the relative velocity
   would reverse);
4. failures: ``broken`` when F or the object's compression reaches its damage limit; ``dropped``
   when the slip exceeds ``slip_limit_mm`` (the object left the fingers; a grasp without normal
   force has no friction, so the object falls out under gravity).

Symbols (DESIGN.md section 6 -> code name -> unit): u (``slip_vector_mm``, object displacement
relative to the fingers in the pad plane, x horizontal and z up) mm; v (``slip_speed_mm_s``) mm/s;
T (``tangential_load_n``) N; F (``normal_force_n``) N; M (``_maxwell_n``) N; r (``_contents_m``,
contents position in the shell) m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from letac.config import require
from letac.physics.contact import FINGER_COMPLIANCE_MM_PER_N, ContactLaw, GelSpec, mindlin_gel_shear
from letac.physics.gripper import GripperDynamics, GripperLimits
from letac.physics.objects import ObjectSpec
from letac.physics.trajectories import ArmTrajectory
from letac.types import ContactPatch, GripperState, SurfaceSpec, TactileFrame, WidthCommand

if TYPE_CHECKING:
    from letac.tactile.render import GelSightRenderer, SimulatedGelSight

__all__ = [
    "PAPER_FORCE_NOISE_N",
    "STEP_S",
    "GraspWorld",
    "SimClock",
    "SimGripper",
    "SimTactileSensor",
    "TrialSetup",
    "WorldStatus",
]

#: Internal physics step, s (1 kHz).
STEP_S = 1e-3
GRAVITY_M_S2 = 9.81
#: Std of the WSG 50 force reading the simulated gripper uses by default, N. Estimate: the
#: smallest spread in the paper's Table III (1.22 N, PD on the egg in shell, a converged rigid
#: grasp where the true force barely moves) is mostly reading noise.
PAPER_FORCE_NOISE_N = 1.2
#: Bead pile against the shell wall: the pile compacts over a few mm when it hits (estimate), N/m.
_CONTENTS_WALL_STIFFNESS_N_M = 2000.0
#: Obstacle (collision experiment): stiffness of the tip contact (estimate), N/m, damping ratio.
_OBSTACLE_STIFFNESS_N_M = 5.0e4
_OBSTACLE_DAMPING_RATIO = 0.7


@dataclass(frozen=True)
class TrialSetup:
    """How the object is handed over in one trial (seeded by :meth:`sample`).

    ``contact_center_mm``: where on the pad (sensor frame, mm from the centre, y down) the object
    touches; ``axis_deg``: in-plane rotation added to the surface's own axis; ``initial_gap_mm``:
    open width above the object's width; the hand lets go once the grip force stayed above
    ``release_force_n`` for ``release_hold_s`` (or at ``handover_timeout_s``); the arm trajectory
    starts ``trajectory_delay_s`` after the release.
    """

    contact_center_mm: tuple[float, float] = (0.0, 0.0)
    axis_deg: float = 0.0
    initial_gap_mm: float = 6.0
    release_force_n: float = 2.0
    release_hold_s: float = 0.5
    handover_timeout_s: float = 8.0
    trajectory_delay_s: float = 1.5

    def __post_init__(self) -> None:
        require(self.initial_gap_mm >= 0.0, f"initial_gap_mm must be >= 0, got {self.initial_gap_mm}")
        require(self.release_force_n >= 0.0, f"release_force_n must be >= 0, got {self.release_force_n}")
        require(self.release_hold_s >= 0.0, f"release_hold_s must be >= 0, got {self.release_hold_s}")
        require(
            self.handover_timeout_s > 0.0, f"handover_timeout_s must be > 0, got {self.handover_timeout_s}"
        )
        require(
            self.trajectory_delay_s >= 0.0, f"trajectory_delay_s must be >= 0, got {self.trajectory_delay_s}"
        )

    @classmethod
    def sample(cls, rng: np.random.Generator) -> TrialSetup:
        """A seeded hand-over: contact within +-2 mm of the pad centre, +-10 deg, 4-8 mm gap,
        release at 1.5-3 N held 0.3-0.8 s, arm start 1-2 s later (estimates of a person's hand-over)."""
        cx, cy = rng.uniform(-2.0, 2.0, size=2)
        return cls(
            contact_center_mm=(float(cx), float(cy)),
            axis_deg=float(rng.uniform(-10.0, 10.0)),
            initial_gap_mm=float(rng.uniform(4.0, 8.0)),
            release_force_n=float(rng.uniform(1.5, 3.0)),
            release_hold_s=float(rng.uniform(0.3, 0.8)),
            trajectory_delay_s=float(rng.uniform(1.0, 2.0)),
        )


@dataclass(frozen=True, slots=True)
class WorldStatus:
    """Simulator truth at one instant (what a real robot would not know).

    ``normal_force_n`` (= ``true_force_n``, the noise-free grip force) is what both fingers carry;
    ``tangential_load_n`` the magnitude of the load on the object in the pad plane and
    ``friction_capacity_n`` = (mu_gel + mu_dummy) x normal force; ``slip_mm`` the accumulated
    gross-slip path, ``slip_x_mm``/``slip_z_mm`` the object's displacement relative to the fingers
    and ``slip_speed_mm_s`` its speed (the data-collection slip detector's follower speed);
    ``squeeze_mm`` the total approach of the fingers into the object; ``failure`` is "", "drop"
    or "broken" (the first that happened).
    """

    time_s: float
    width_mm: float
    normal_force_n: float
    true_force_n: float
    tangential_load_n: float
    friction_capacity_n: float
    in_contact: bool
    hand_holding: bool
    trajectory_started: bool
    sliding: bool
    slip_mm: float
    slip_speed_mm_s: float
    slip_x_mm: float
    slip_z_mm: float
    squeeze_mm: float
    object_compression_mm: float
    gel_depth_mm: float
    stick_ratio: float
    contents_force_n: float
    dropped: bool
    broken: bool
    failure: str


class GraspWorld:
    """Gripper, object, arm and sensor stepped together at 1 kHz (see the module docstring)."""

    def __init__(
        self,
        obj: ObjectSpec,
        trajectory: ArmTrajectory | None,
        *,
        renderer: SimulatedGelSight | GelSightRenderer | None = None,
        seed: int = 0,
        initial_width_mm: float | None = None,
        setup: TrialSetup | None = None,
        gel: GelSpec | None = None,
        gripper_limits: GripperLimits | None = None,
        gravity_m_s2: float = GRAVITY_M_S2,
        hand_over: bool = True,
        frame_rate_hz: float | None = None,
        finger_compliance_mm_per_n: float = FINGER_COMPLIANCE_MM_PER_N,
    ) -> None:
        seeds = np.random.SeedSequence(seed).spawn(2)
        self.seed = seed
        self.obj = obj
        self.trajectory = trajectory
        self.setup = setup if setup is not None else TrialSetup.sample(np.random.default_rng(seeds[0]))
        if gel is None and renderer is not None:
            from letac.tactile.render.sensor import pad_gel

            gel = pad_gel(renderer)  # a profiled sensor brings its pad
        self.gel = gel if gel is not None else GelSpec()
        self.law = ContactLaw(
            obj,
            self.gel,
            center_mm=self.setup.contact_center_mm,
            structural_compliance_mm_per_n=finger_compliance_mm_per_n,
        )
        limits = (
            gripper_limits if gripper_limits is not None else GripperLimits(force_noise_n=PAPER_FORCE_NOISE_N)
        )
        width0 = (
            initial_width_mm if initial_width_mm is not None else obj.width_mm + self.setup.initial_gap_mm
        )
        width0 = min(max(width0, limits.min_width_mm), limits.max_width_mm)
        self.gripper_dynamics = GripperDynamics(limits, width_mm=width0, rng=np.random.default_rng(seeds[1]))
        self.gravity_m_s2 = float(gravity_m_s2)
        self._steps = 0
        # object, tangential (mm, mm/s; pad plane x horizontal, z up)
        self._m_kg = obj.mass_kg + (obj.contents_mass_kg if obj.contents_clearance_mm <= 0.0 else 0.0)
        self._u_x = self._u_z = 0.0
        self._v_x = self._v_z = 0.0
        self._sliding = False
        self._slip_mm = 0.0
        self._load_x = self._load_z = 0.0
        self._capacity_n = 0.0
        # normal: relaxation branch and damping memory
        self._rf = obj.relaxation_fraction
        self._e1 = math.exp(-STEP_S / obj.relaxation_time_s)
        self._e2 = math.exp(-0.5 * STEP_S / obj.relaxation_time_s)
        self._c_h = obj.damping_n_s_per_mm / STEP_S
        self._maxwell_n = 0.0
        self._f_inst_n = 0.0
        self._delta_mm = 0.0
        self._force_n = 0.0
        # the last (squeeze, elastic force) the reaction evaluated: the step's own update at the
        # width the gripper ended on usually asks for the same squeeze again
        self._last_squeeze_mm = -1.0
        self._last_elastic_n = 0.0
        # contents (m, m/s in the shell frame)
        self._mc_kg = obj.contents_mass_kg if obj.contents_clearance_mm > 0.0 else 0.0
        self._clear_m = obj.contents_clearance_mm * 1e-3
        self._c_x = 0.0
        self._c_z = -self._clear_m  # resting on the bottom wall
        self._cv_x = self._cv_z = 0.0
        self._contents_fx = 0.0
        self._contents_fz = -self._mc_kg * self.gravity_m_s2
        if self._mc_kg > 0.0:
            e = obj.contents_restitution
            zeta = -math.log(e) / math.sqrt(math.pi**2 + math.log(e) ** 2) if e > 0.0 else 1.0
            self._cw_ns_m = 2.0 * zeta * math.sqrt(_CONTENTS_WALL_STIFFNESS_N_M * self._mc_kg)
        else:
            self._cw_ns_m = 0.0
        # obstacle
        self._obs_c_ns_m = 2.0 * _OBSTACLE_DAMPING_RATIO * math.sqrt(_OBSTACLE_STIFFNESS_N_M * self._m_kg)
        self._obstacle_n = 0.0
        # hand-over and trajectory
        self._hand = hand_over
        self._hold_timer_s = 0.0
        self._traj_start_s: float | None = None if hand_over else 0.0
        self._release_time_s: float | None = None if hand_over else 0.0
        self._arm = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._ext_x = self._ext_z = 0.0
        self.dropped = False
        self.broken = False
        self._failure = ""
        squeeze0 = obj.width_mm - width0
        if squeeze0 > 0.0:
            # starting inside the object: loaded just now, nothing relaxed yet
            self._delta_mm = squeeze0
            self._f_inst_n = self.law.force_at(squeeze0)
            self._maxwell_n = self._rf * self._f_inst_n
            self._force_n = self._f_inst_n
        # the object's surface in the pad frame (rotated by the hand-over pose), fixed per trial
        s = obj.surface
        self._contact_surface = s if self.setup.axis_deg == 0.0 else _rotated(s, self.setup.axis_deg)
        self.gripper = SimGripper(self)
        self.sensor = SimTactileSensor(self, renderer=renderer, frame_rate_hz=frame_rate_hz)

    # ------------------------------------------------------------------ time
    @property
    def time_s(self) -> float:
        """Simulated time, s (a whole number of 1 ms steps)."""
        return self._steps * STEP_S

    @property
    def step_count(self) -> int:
        """Number of 1 ms steps taken."""
        return self._steps

    def advance(self, dt_s: float) -> None:
        """Advance by ``dt_s`` seconds, rounded to whole 1 ms steps (at least one if dt_s > 0)."""
        if not math.isfinite(dt_s) or dt_s < 0.0:
            raise ValueError(f"dt_s must be a finite number >= 0, got {dt_s}")
        n = round(dt_s / STEP_S)
        if n == 0 and dt_s > 0.0:
            n = 1
        for _ in range(n):
            self._step()

    def advance_to(self, t_s: float) -> None:
        """Step until ``time_s >= t_s`` (to the next 1 ms boundary)."""
        target = math.ceil(t_s / STEP_S - 1e-9)
        while self._steps < target:
            self._step()

    # ------------------------------------------------------------------ inputs
    def set_external_load(self, force_x_n: float, force_z_n: float = 0.0) -> None:
        """A constant external force on the object in the pad plane (N; x horizontal, z up).

        Used by the data-collection protocol (the impedance load of paper III-D) and by users'
        scripted disturbances. It acts from the next step on, until changed.
        """
        require(math.isfinite(force_x_n) and math.isfinite(force_z_n), "external load must be finite")
        self._ext_x, self._ext_z = float(force_x_n), float(force_z_n)

    def apply_impulse(self, impulse_x_n_s: float, impulse_z_n_s: float = 0.0) -> None:
        """A sudden push on the object (N s, pad plane): it starts sliding relative to the fingers
        with velocity J / m, and friction decides how far it gets."""
        require(math.isfinite(impulse_x_n_s) and math.isfinite(impulse_z_n_s), "impulse must be finite")
        if self.dropped or self._hand:
            return
        self._v_x += impulse_x_n_s / self._m_kg * 1e3
        self._v_z += impulse_z_n_s / self._m_kg * 1e3
        self._sliding = True

    def release_hand(self) -> None:
        """Let go of the object now (the hand-over ends; the trajectory clock starts)."""
        if self._hand:
            self._hand = False
            self._release_time_s = self.time_s
            self._traj_start_s = self.time_s + self.setup.trajectory_delay_s

    # ------------------------------------------------------------------ physics
    def _reaction(self, width_mm: float) -> float:
        """Force the object pushes back with at gripper width ``width_mm`` during this step, N."""
        delta = self.obj.width_mm + self.obj.taper_mm_per_mm * self._u_z - width_mm
        if delta <= 0.0:
            return 0.0
        f_el = self.law.force_at(delta)
        self._last_squeeze_mm, self._last_elastic_n = delta, f_el
        rf = self._rf
        f = (1.0 - rf) * f_el + self._maxwell_n * self._e1 + rf * (f_el - self._f_inst_n) * self._e2
        f += self._c_h * (delta - self._delta_mm)
        return f if f > 0.0 else 0.0

    def _step(self) -> None:
        self._steps += 1
        t = self._steps * STEP_S
        obj = self.obj
        grip = self.gripper_dynamics
        # 1. gripper against the object
        if self.dropped:
            grip.advance(STEP_S, None)
            self._force_n = 0.0
        else:
            grip.advance(STEP_S, self._reaction)
            w = grip.width_mm
            delta = obj.width_mm + obj.taper_mm_per_mm * self._u_z - w
            if delta > 0.0:
                f_el = self._last_elastic_n if delta == self._last_squeeze_mm else self.law.force_at(delta)
                self._maxwell_n = self._maxwell_n * self._e1 + self._rf * (f_el - self._f_inst_n) * self._e2
                self._f_inst_n = f_el
            else:
                self._maxwell_n = 0.0
                self._f_inst_n = 0.0
                delta = 0.0
            self._delta_mm = delta
            self._force_n = grip.true_force_n
        force = self._force_n
        # 2. arm
        if self._traj_start_s is not None and self.trajectory is not None and t >= self._traj_start_s:
            self._arm = self.trajectory.state_xz(t - self._traj_start_s)
        ax, az = self._arm[4], self._arm[5]
        g = self.gravity_m_s2
        # 3. contents (shell frame, m): m_c r'' = m_c (g_vec - a_arm) + F_wall
        if self._mc_kg > 0.0:
            self._contents_step(ax, az)
        # 4. tangential load on the object (N)
        m = self._m_kg
        lx = -m * ax + self._contents_fx + self._ext_x
        lz = -m * (g + az) + self._contents_fz + self._ext_z
        if self.trajectory is not None and self.trajectory.obstacle_height_m is not None and not self._hand:
            # tip height relative to its height at the hand-over: arm z plus the object's slip
            side = -1.0 if self.trajectory.obstacle_above else 1.0
            pen = side * (self.trajectory.obstacle_height_m - (self._arm[1] + self._u_z * 1e-3))
            if pen > 0.0:
                rate = -side * (self._arm[3] + self._v_z * 1e-3)
                fo = _OBSTACLE_STIFFNESS_N_M * pen + self._obs_c_ns_m * rate
                self._obstacle_n = fo if fo > 0.0 else 0.0
            else:
                self._obstacle_n = 0.0
            lz += side * self._obstacle_n
        self._load_x, self._load_z = lx, lz
        mu = obj.mu_gel + obj.mu_dummy
        cap = mu * force
        self._capacity_n = cap
        if self.dropped:
            return
        if self._hand:
            self._hand_step(force, t)
        else:
            self._tangential_step(lx, lz, cap, cap * obj.kinetic_friction_ratio, m)
        # 5. failures
        if not self.broken and force > 0.0:
            if obj.damage_force_n is not None and force >= obj.damage_force_n:
                self._fail_broken()
            elif obj.damage_deformation_mm is not None:
                comp = self.law.point_at_force(force).object_compression_mm
                if comp >= obj.damage_deformation_mm:
                    self._fail_broken()
        if self._u_x * self._u_x + self._u_z * self._u_z > obj.slip_limit_mm * obj.slip_limit_mm:
            self.dropped = True
            if not self._failure:
                self._failure = "drop"
            self._force_n = 0.0
            self._sliding = False
            self._v_x = self._v_z = 0.0

    def _fail_broken(self) -> None:
        self.broken = True
        if not self._failure:
            self._failure = "broken"

    def _hand_step(self, force: float, t: float) -> None:
        """The hand holds the object still until the fingers have it."""
        self._v_x = self._v_z = 0.0
        if force >= self.setup.release_force_n:
            self._hold_timer_s += STEP_S
        else:
            self._hold_timer_s = 0.0
        if self._hold_timer_s >= self.setup.release_hold_s or t >= self.setup.handover_timeout_s:
            self.release_hand()

    def _tangential_step(self, lx: float, lz: float, cap: float, cap_k: float, m: float) -> None:
        """Coulomb stick/slip of the object relative to the fingers (semi-implicit)."""
        vx, vz = self._v_x, self._v_z
        load = math.sqrt(lx * lx + lz * lz)
        if not self._sliding:
            if load <= cap:
                return
            self._sliding = True
        speed = math.sqrt(vx * vx + vz * vz)
        if speed > 0.0:
            fx, fz = -cap_k * vx / speed, -cap_k * vz / speed
        else:
            fx, fz = -cap_k * lx / load, -cap_k * lz / load
        k = STEP_S * 1e3 / m  # N -> mm/s per step
        nvx = vx + k * (lx + fx)
        nvz = vz + k * (lz + fz)
        along = nvx * vx + nvz * vz
        if speed > 0.0 and along <= 0.0:
            # friction stops the object within this step: it coasts to rest (distance v t_stop / 2,
            # t_stop from the speed along v falling linearly) and sticks, or restarts next step
            t_stop = STEP_S * speed / (speed - along / speed)
            self._u_x += 0.5 * vx * t_stop
            self._u_z += 0.5 * vz * t_stop
            self._slip_mm += 0.5 * speed * t_stop
            self._v_x = self._v_z = 0.0
            self._sliding = load > cap
            return
        self._v_x, self._v_z = nvx, nvz
        self._u_x += nvx * STEP_S
        self._u_z += nvz * STEP_S
        self._slip_mm += math.sqrt(nvx * nvx + nvz * nvz) * STEP_S

    def _contents_step(self, ax: float, az: float) -> None:
        """Beads inside the shell: free within the clearance, damped spring against the walls."""
        mc = self._mc_kg
        c = self._clear_m
        k_w = _CONTENTS_WALL_STIFFNESS_N_M
        cw = self._cw_ns_m
        fx = fz = 0.0
        x, z, vx, vz = self._c_x, self._c_z, self._cv_x, self._cv_z
        if x > c:
            fx = -k_w * (x - c) - cw * vx
            fx = fx if fx < 0.0 else 0.0
        elif x < -c:
            fx = -k_w * (x + c) - cw * vx
            fx = fx if fx > 0.0 else 0.0
        if z > c:
            fz = -k_w * (z - c) - cw * vz
            fz = fz if fz < 0.0 else 0.0
        elif z < -c:
            fz = -k_w * (z + c) - cw * vz
            fz = fz if fz > 0.0 else 0.0
        if self._hand:
            ax = az = 0.0
        vx += STEP_S * (-ax + fx / mc)
        vz += STEP_S * (-(self.gravity_m_s2 + az) + fz / mc)
        self._c_x, self._c_z = x + STEP_S * vx, z + STEP_S * vz
        self._cv_x, self._cv_z = vx, vz
        # the shell feels the opposite of the wall force
        self._contents_fx, self._contents_fz = -fx, -fz

    # ------------------------------------------------------------------ outputs
    @property
    def status(self) -> WorldStatus:
        """Simulator truth now."""
        force = self._force_n
        point = self.law.point_at_force(force) if force > 0.0 else None
        stick = 1.0
        if point is not None:
            stick = self._stick_and_shear(point.contact_radius_mm)[0]
        return WorldStatus(
            time_s=self.time_s,
            width_mm=self.gripper_dynamics.width_mm,
            normal_force_n=force,
            true_force_n=force,
            tangential_load_n=math.hypot(self._load_x, self._load_z),
            friction_capacity_n=self._capacity_n,
            in_contact=force > 0.0,
            hand_holding=self._hand,
            trajectory_started=self._traj_start_s is not None and self.time_s >= self._traj_start_s,
            sliding=self._sliding,
            slip_mm=self._slip_mm,
            slip_speed_mm_s=math.hypot(self._v_x, self._v_z),
            slip_x_mm=self._u_x,
            slip_z_mm=self._u_z,
            squeeze_mm=self._delta_mm,
            object_compression_mm=point.object_compression_mm if point else 0.0,
            gel_depth_mm=point.gel_depth_mm if point else 0.0,
            stick_ratio=stick,
            contents_force_n=math.hypot(self._contents_fx, self._contents_fz),
            dropped=self.dropped,
            broken=self.broken,
            failure=self._failure,
        )

    @property
    def release_time_s(self) -> float | None:
        """When the hand let go (s), or None while it still holds the object."""
        return self._release_time_s

    @property
    def trajectory_start_s(self) -> float | None:
        """World time at which the arm trajectory starts (s), once known."""
        return self._traj_start_s

    def _gel_load(self) -> tuple[float, float]:
        """Tangential force the gel carries (N, pad plane x, z): its capacity share of the load."""
        obj = self.obj
        share = obj.mu_gel / (obj.mu_gel + obj.mu_dummy) if obj.mu_gel + obj.mu_dummy > 0 else 0.5
        if self._hand:
            return 0.0, 0.0
        if self._sliding:
            cap_g = obj.mu_gel * self._force_n * obj.kinetic_friction_ratio
            speed = math.hypot(self._v_x, self._v_z)
            if speed > 0.0:
                return cap_g * self._v_x / speed, cap_g * self._v_z / speed
            load = math.hypot(self._load_x, self._load_z)
            return (cap_g * self._load_x / load, cap_g * self._load_z / load) if load > 0 else (0.0, 0.0)
        return share * self._load_x, share * self._load_z

    def _stick_and_shear(self, contact_radius_mm: float) -> tuple[float, float, float, float, float]:
        """(stick ratio, shear x, shear z in mm, gel load x, z in N) at the gel."""
        tx, tz = self._gel_load()
        t = math.hypot(tx, tz)
        cap_g = self.obj.mu_gel * self._force_n
        s_max = self.law.shear_compliance_max_mm(self._force_n, contact_radius_mm)
        if self._sliding:
            stick, disp = 0.0, s_max
        else:
            stick, disp = mindlin_gel_shear(t, cap_g, s_max)
        if t > 0.0:
            return stick, disp * tx / t, disp * tz / t, tx, tz
        return stick, 0.0, 0.0, tx, tz

    def contact_patch(self) -> ContactPatch | None:
        """What the renderer needs for the current contact (None when not touching)."""
        force = self._force_n
        if force <= 0.0 or self.dropped:
            return None
        point = self.law.point_at_force(force)
        stick, sx, sz, tx, tz = self._stick_and_shear(point.contact_radius_mm)
        surface = self._contact_surface
        cx, cy = self.setup.contact_center_mm
        # pad frame: x right (= world x), y down (= -z); the contact moves with the object
        return ContactPatch(
            surface=surface,
            gel_depth_mm=point.gel_depth_mm,
            squeeze_mm=point.sensor_squeeze_mm,
            conformity=min(max(point.conformity, 0.0), 1.0),
            center_mm=(cx + self._u_x, cy - self._u_z),
            shear_mm=(sx, -sz),
            stick_ratio=stick,
            slip_mm=(self._u_x, -self._u_z),
            normal_force_n=force,
            shear_force_n=(tx, -tz),
            gel_dome_radius_mm=self.gel.dome_radius_mm,
        )

    def mechanical_energy_j(self) -> float:
        """Kinetic energy of the object's sliding and of the contents, plus the contents' wall
        spring energy, J (relative to the fingers' frame). Friction and damping only remove it."""
        e = 0.5 * self._m_kg * ((self._v_x * 1e-3) ** 2 + (self._v_z * 1e-3) ** 2)
        if self._mc_kg > 0.0:
            e += 0.5 * self._mc_kg * (self._cv_x**2 + self._cv_z**2)
            c = self._clear_m
            for q in (self._c_x, self._c_z):
                pen = abs(q) - c
                if pen > 0.0:
                    e += 0.5 * _CONTENTS_WALL_STIFFNESS_N_M * pen * pen
        return e


def _rotated(surface: SurfaceSpec, extra_deg: float) -> SurfaceSpec:
    from dataclasses import replace

    return replace(surface, axis_deg=surface.axis_deg + extra_deg)


class SimGripper:
    """The simulated WSG 50 behind :class:`letac.interfaces.Gripper` (commands act at once)."""

    def __init__(self, world: GraspWorld) -> None:
        self._world = world

    @property
    def dynamics(self) -> GripperDynamics:
        """The underlying gripper model."""
        return self._world.gripper_dynamics

    def read_state(self) -> GripperState:
        """Width, speed and the noisy force reading."""
        return self._world.gripper_dynamics.state

    def command(self, command: WidthCommand) -> None:
        """New position goal (and speed cap); replaces the previous one."""
        self._world.gripper_dynamics.set_target(command.width_mm, command.speed_mm_s)

    def stop(self) -> None:
        """Hold the current width."""
        self._world.gripper_dynamics.stop()

    def set_force_limit(self, force_n: float) -> None:
        """Grip-force limit, N (clipped to the gripper's range)."""
        self._world.gripper_dynamics.set_force_limit(force_n)


class SimTactileSensor:
    """The simulated GelSight behind :class:`letac.interfaces.TactileSensor`.

    ``read_frame`` renders the world's current contact (lazily: at most once per world step; with
    ``frame_rate_hz`` set, only at the camera's capture instants, returning the last frame in
    between) through the sensor's own ``renderer.stream()``: frames within one grey level of
    ``renderer.render``, redrawing only what changed since the previous frame. The renderer is
    built on first use when none was given.
    """

    def __init__(
        self,
        world: GraspWorld,
        renderer: SimulatedGelSight | GelSightRenderer | None = None,
        frame_rate_hz: float | None = None,
    ) -> None:
        require(frame_rate_hz is None or frame_rate_hz > 0.0, "frame_rate_hz must be > 0")
        self._world = world
        self._renderer: SimulatedGelSight | None = None
        if renderer is not None:
            from letac.tactile.render import SimulatedGelSight

            # a bare synthetic renderer becomes a sensor on it (its tables shared)
            self._renderer = (
                renderer if isinstance(renderer, SimulatedGelSight) else SimulatedGelSight(renderer=renderer)
            )
        self._stream: SimulatedGelSight | None = None
        self._frame_rate_hz = frame_rate_hz
        self._last: TactileFrame | None = None
        self._last_key: int | None = None
        self._seq = 0
        self.with_truth = True

    @property
    def renderer(self) -> SimulatedGelSight:
        """The simulated sensor (the synthetic default configuration, built on first use)."""
        if self._renderer is None:
            from letac.tactile.render import SimulatedGelSight

            self._renderer = SimulatedGelSight()
        return self._renderer

    @property
    def frame_shape(self) -> tuple[int, int]:
        """(height, width) of the frames, px."""
        return self.renderer.frame_shape

    def reference_frame(self) -> TactileFrame:
        """The no-contact frame of this sensor."""
        return self.renderer.reference_frame()

    def read_frame(self) -> TactileFrame:
        """The newest frame (a new ``seq`` only when the world has moved on)."""
        w = self._world
        if self._frame_rate_hz is None:
            key = w.step_count
        else:
            key = math.floor(w.time_s * self._frame_rate_hz + 1e-9)
        if self._last is not None and key == self._last_key:
            return self._last
        if self._stream is None:
            self._stream = self.renderer.stream()
        frame = self._stream.render(
            w.contact_patch(), time_s=w.time_s, seq=self._seq, with_truth=self.with_truth
        )
        self._seq += 1
        self._last, self._last_key = frame, key
        return frame


class SimClock:
    """:class:`letac.interfaces.Clock` on world time: ``sleep_until(t)`` advances the world to t."""

    def __init__(self, world: GraspWorld) -> None:
        self._world = world

    def now_s(self) -> float:
        """World time, s."""
        return self._world.time_s

    def sleep_until(self, t_s: float) -> None:
        """Advance the world until its time reaches ``t_s`` (no-op if already there)."""
        if math.isfinite(t_s):
            self._world.advance_to(t_s)
