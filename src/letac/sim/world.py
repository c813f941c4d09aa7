"""The simulated grasp world on MuJoCo: gripper + 6-DoF object + arm + GelSight renderer, 1 kHz.

:class:`GraspWorld` steps a MuJoCo scene (:mod:`letac.sim.scene`) in fixed 1 ms steps (time is an
integer step count times 1 ms, so runs are bit-for-bit repeatable) together with the parts that
stay ours: the WSG 50's drive (:class:`~letac.physics.gripper.GripperDynamics`) and the object's
squeeze law (:class:`~letac.physics.contact.ContactLaw`: gel, object and the fingers' structural
compliance in series, stress relaxation, damping, damage). It exposes the devices the runtime uses,
behind the letac interfaces: ``world.gripper`` (:class:`SimGripper`), ``world.sensor``
(:class:`SimTactileSensor`, rendering the contact of the current pose when read) and
:class:`SimClock` (whose ``sleep_until`` advances the world).

How the two are coupled (why: the grip force must follow the catalogue's laws, which MuJoCo's
convex soft contacts do not - friction there draws extra normal force, see :mod:`letac.sim.scene`;
everything else - the object's 6-DoF motion and rotation, the obstacle, the beads - is what
MuJoCo does well):

1. the gripper's width w moves (``GripperDynamics.step``) against the law's reaction
   F(w) = (1 - r_f) F_el(delta) + M + c_n d delta / dt, delta = W0 + t_w u_z - w (the normal model
   as before): w and F are ours;
2. MuJoCo runs in the fingers' frame (the arm's acceleration is part of its gravity vector and
   the obstacle moves by minus the arm's displacement, see :mod:`letac.sim.scene`);
3. the fingers hold the object by Coulomb friction at the contact point P_c (the pad point the
   object was handed to, fixed in the fingers' frame), in the pad plane and about the pad normal,
   with a combined limit surface (f / f_max)^2 + (tau / tau_max)^2 <= 1, f_max = (mu_g + mu_d) F
   and tau_max = (mu_g + mu_d) F rho (rho the contact's torsion arm from the law's contact shape:
   3 pi a / 16 for a Hertzian disc of radius a, Johnson, Contact Mechanics, 1985, sec. 7.2; L / 4
   for a line contact of length L; 2 a / 3 for a flat face). While the holding wrench lies inside
   it, joint-equality locks on the object's slides along x and z and its turn about y hold it
   (MuJoCo solves them implicitly, together with the obstacle and the beads, and their forces are
   the holding wrench, read back every step); outside it the locks open and kinetic friction,
   k_mu times the limit, acts against the slip velocity (maximum dissipation on the limit
   surface) until the slip turns round at rest. Across the grasp and in tilt out of the pad plane
   the pads hold the object with locks too, whenever they touch it;
4. failures: ``broken`` when F or the object's compression reaches its damage limit; ``dropped``
   when the object's displacement relative to the fingers exceeds ``slip_limit_mm`` (it left the
   fingers: they no longer act on it, and it falls).

A lock is MuJoCo's stiffest stable constraint (time constant two steps, impedance 0.99-0.999):
under a steady load the stuck object gives way by thousandths of a millimetre.

The hand-over (:class:`TrialSetup`): a hand holds the object still at its seeded pose (a stiff
spring-damper on its position and orientation). Once the grip force has stayed above a seeded
threshold for a while (or at a timeout), the hand withdraws its support over a seeded time: the
spring's stiffness and damping fall linearly to zero, so the fingers take the weight gradually and a
controller must answer the slip the withdrawal causes. The arm starts a seeded delay later.

Symbols (DESIGN.md section 6 -> code name -> unit): u (``slip_x_mm``, ``slip_z_mm``: the object's
displacement relative to the fingers in the pad plane, x horizontal, z up) mm; v
(``slip_speed_mm_s``) mm/s; T (``tangential_load_n``: the fingers' tangential force on the object)
N; F (``normal_force_n``) N; M (``_maxwell_n``) N; theta (``rotation_deg``: the object's turn about
the closing axis relative to the fingers, positive as in the pad image) deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from letac.config import require
from letac.physics.contact import FINGER_COMPLIANCE_MM_PER_N, ContactLaw, GelSpec, mindlin_gel_shear
from letac.physics.gripper import GripperDynamics, GripperLimits
from letac.physics.objects import ObjectSpec
from letac.physics.trajectories import ArmTrajectory
from letac.sim.scene import FINGER_PAD_HALF_MM, Scene, build_scene
from letac.types import ContactPatch, GripperState, TactileFrame, WidthCommand, near_patch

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
#: The hand's hold on the object: natural frequency of its spring-damper (rad/s, per unit mass
#: and inertia) and damping ratio. Estimate: a firm hand; it sags 0.25 mm under the weight alone.
HAND_HOLD_RAD_S = 200.0
HAND_HOLD_DAMPING_RATIO = 1.0
#: The object's joints (indices into ``letac.sim.scene.OBJECT_JOINTS``) whose locks friction
#: holds and releases (slides along x, z; the turn about y), and those the pads hold whenever they
#: touch the object (across the grasp; the tilts out of the pad plane).
FRICTION_JOINTS = (0, 1, 3)
HELD_JOINTS = (2, 4, 5)
#: Decimals the object's pose is given to the renderer with: degrees of turn, mm of slide.
POSE_DECIMALS_DEG = 2
POSE_DECIMALS_MM = 3


@dataclass(frozen=True)
class TrialSetup:
    """How the object is handed over in one trial (seeded by :meth:`sample`).

    ``contact_center_mm``: where on the pad (sensor frame, mm from the centre, y down) the object
    touches; ``grasp_offset_mm``: where on the object (x horizontal, z up, mm from its centre,
    before ``axis_deg``) the fingers close - off its centre of mass, gravity and the arm's
    acceleration turn it in the grasp; ``axis_deg``: in-plane rotation added to the object's
    pose; ``initial_gap_mm``: open width above the object's width; the hand starts to
    withdraw once the grip force stayed above ``release_force_n`` for ``release_hold_s`` (or at
    ``handover_timeout_s``), and takes ``release_ramp_s`` to let go completely; the arm
    trajectory starts ``trajectory_delay_s`` after the hand has let go.
    """

    contact_center_mm: tuple[float, float] = (0.0, 0.0)
    axis_deg: float = 0.0
    grasp_offset_mm: tuple[float, float] = (0.0, 0.0)
    initial_gap_mm: float = 6.0
    release_force_n: float = 2.0
    release_hold_s: float = 0.5
    release_ramp_s: float = 0.5
    handover_timeout_s: float = 8.0
    trajectory_delay_s: float = 1.5

    def __post_init__(self) -> None:
        require(self.initial_gap_mm >= 0.0, f"initial_gap_mm must be >= 0, got {self.initial_gap_mm}")
        require(self.release_force_n >= 0.0, f"release_force_n must be >= 0, got {self.release_force_n}")
        require(self.release_hold_s >= 0.0, f"release_hold_s must be >= 0, got {self.release_hold_s}")
        require(self.release_ramp_s >= 0.0, f"release_ramp_s must be >= 0, got {self.release_ramp_s}")
        require(
            self.handover_timeout_s > 0.0, f"handover_timeout_s must be > 0, got {self.handover_timeout_s}"
        )
        require(
            self.trajectory_delay_s >= 0.0, f"trajectory_delay_s must be >= 0, got {self.trajectory_delay_s}"
        )

    @classmethod
    def sample(cls, rng: np.random.Generator) -> TrialSetup:
        """A seeded hand-over: contact within +-2 mm of the pad centre, +-10 deg, 4-8 mm gap, the
        hand withdrawing after 1.5-3 N held 0.3-0.8 s, over 0.3-1.0 s, the arm starting 1-2 s
        later, the fingers closing within +-3 mm of the object's centre.

        Estimates of a person's hand-over: in human-to-human hand-overs the giver lets go while
        the receiver's grip force rises, the load passing over in a few tenths of a second
        (Chan et al., "Grip forces and load forces in handovers", HRI 2012).
        """
        cx, cy = rng.uniform(-2.0, 2.0, size=2)
        return cls(
            contact_center_mm=(float(cx), float(cy)),
            axis_deg=float(rng.uniform(-10.0, 10.0)),
            initial_gap_mm=float(rng.uniform(4.0, 8.0)),
            release_force_n=float(rng.uniform(1.5, 3.0)),
            release_hold_s=float(rng.uniform(0.3, 0.8)),
            trajectory_delay_s=float(rng.uniform(1.0, 2.0)),
            release_ramp_s=float(rng.uniform(0.3, 1.0)),
            grasp_offset_mm=(float(rng.uniform(-3.0, 3.0)), float(rng.uniform(-3.0, 3.0))),
        )


@dataclass(frozen=True, slots=True)
class WorldStatus:
    """Simulator truth at one instant (what a real robot would not know).

    ``normal_force_n`` (= ``true_force_n``, the noise-free grip force) is what both fingers carry;
    ``tangential_load_n`` the magnitude of the fingers' tangential force on the object (what the
    grasp's friction carries) and ``friction_capacity_n`` = (mu_gel + mu_dummy) x normal force;
    ``slip_mm`` the path slid while sliding, ``slip_x_mm``/``slip_z_mm`` the object's displacement
    relative to the fingers and ``slip_speed_mm_s`` its speed; ``rotation_deg`` its turn about
    the closing axis relative to the fingers; ``hand_support`` the share of the hand's hold left
    (1 holding, 0 gone); ``squeeze_mm`` the total approach of the fingers into the object;
    ``failure`` is "", "drop" or "broken" (the first that happened).
    """

    time_s: float
    width_mm: float
    normal_force_n: float
    true_force_n: float
    tangential_load_n: float
    friction_capacity_n: float
    in_contact: bool
    hand_holding: bool
    hand_support: float
    trajectory_started: bool
    sliding: bool
    slip_mm: float
    slip_speed_mm_s: float
    slip_x_mm: float
    slip_z_mm: float
    rotation_deg: float
    squeeze_mm: float
    object_compression_mm: float
    gel_depth_mm: float
    stick_ratio: float
    contents_force_n: float
    obstacle_force_n: float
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
        # ---- the MuJoCo scene
        self.scene: Scene = build_scene(
            obj,
            contact_center_mm=self.setup.contact_center_mm,
            axis_deg=self.setup.axis_deg,
            grasp_offset_mm=self.setup.grasp_offset_mm,
            opening_mm=max(width0, obj.width_mm),
            trajectory=trajectory,
            gravity_m_s2=self.gravity_m_s2,
            timestep_s=STEP_S,
        )
        sc = self.scene
        self.model = sc.model
        self.data = mujoco.MjData(self.model)
        if obj.geometry is not None and sc.object_mass_kg > 0.0:
            _rescale_mass(self.model, sc, obj.mass_kg)
        mujoco.mj_forward(self.model, self.data)
        self._pad_half_y_m = FINGER_PAD_HALF_MM[1] * 1e-3
        self._finger_half_m = -1.0
        self._oq, self._ov = sc.object_qpos, sc.object_qvel
        require(sc.object_locks == tuple(range(6)), "the scene's object locks must be equalities 0-5")
        self._locks = sc.object_locks
        # the object's mass and inertia on its six joints (x, z, y slides; ty, tx, tz hinges)
        full_m = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full_m)
        self._dof_mass = tuple(float(v) for v in np.diag(full_m)[self._ov : self._ov + 6])
        self._m_kg = self._dof_mass[0]
        w_h = HAND_HOLD_RAD_S
        self._hand_k = tuple(m * w_h * w_h for m in self._dof_mass)
        self._hand_c = tuple(2.0 * HAND_HOLD_DAMPING_RATIO * m * w_h for m in self._dof_mass)
        # the contact point P_c (fixed in the fingers' frame) is where the object's grasp point,
        # its joints' origin, started: joint positions are displacements from it
        self._mu_sum = obj.mu_gel + obj.mu_dummy
        self._gel_share = obj.mu_gel / self._mu_sum if self._mu_sum > 0.0 else 0.5
        self._torsion_arm_m = 0.0
        self._torsion_force_n = -1.0
        self._held = False  # the locks on y and the tilts are on (the fingers touch the object)
        self._stuck = False  # the locks on x, z and the turn are on (static friction holds)
        self._slide_dir = (0.0, 0.0, 0.0)  # last generalized slip velocity (x, z m/s; ty rad/s)
        self._grasp = (0.0, 0.0, 0.0)  # the fingers' friction on the object: x, z (N), about y (N m)
        # ---- normal direction: relaxation branch and damping memory (as the law says)
        self._rf = obj.relaxation_fraction
        self._e1 = math.exp(-STEP_S / obj.relaxation_time_s)
        self._e2 = math.exp(-0.5 * STEP_S / obj.relaxation_time_s)
        self._c_h = obj.damping_n_s_per_mm / STEP_S
        self._maxwell_n = 0.0
        self._f_inst_n = 0.0
        self._delta_mm = 0.0
        self._force_n = 0.0
        self._last_squeeze_mm = -1.0
        self._last_elastic_n = 0.0
        # ---- relative motion (mm, mm/s)
        self._u_x = self._u_z = 0.0
        self._sliding = False
        self._slip_mm = 0.0
        # ---- hand-over and trajectory
        self._hand = hand_over
        self._support = 1.0 if hand_over else 0.0
        self._ramp_start_s: float | None = None if hand_over else 0.0
        self._hold_timer_s = 0.0
        self._traj_start_s: float | None = None if hand_over else 0.0
        self._release_time_s: float | None = None if hand_over else 0.0
        self._arm = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._ext = (0.0, 0.0)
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
        self._place_fingers()
        mujoco.mj_forward(self.model, self.data)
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
        self._ext = (float(force_x_n), float(force_z_n))

    def apply_impulse(self, impulse_x_n_s: float, impulse_z_n_s: float = 0.0) -> None:
        """A sudden push on the object (N s, pad plane): its velocity jumps by J / m, and friction
        decides how far it gets."""
        require(math.isfinite(impulse_x_n_s) and math.isfinite(impulse_z_n_s), "impulse must be finite")
        if self.dropped or self._hand:
            return
        qvel = self.data.qvel
        qvel[self._ov] += impulse_x_n_s / self._m_kg
        qvel[self._ov + 1] += impulse_z_n_s / self._m_kg
        if self._stuck:  # a blow the static friction cannot stop at once: it slides
            self._slide()

    def release_hand(self) -> None:
        """Start the hand's withdrawal now (it lets go over ``setup.release_ramp_s``)."""
        if self._hand and self._ramp_start_s is None:
            self._ramp_start_s = self.time_s
            if self.setup.release_ramp_s == 0.0:
                self._let_go()

    def _let_go(self) -> None:
        self._hand = False
        self._support = 0.0
        self._release_time_s = self.time_s
        self._traj_start_s = self.time_s + self.setup.trajectory_delay_s

    # ------------------------------------------------------------------ physics
    def _object_width_mm(self) -> float:
        return self.obj.width_mm + self.obj.taper_mm_per_mm * self._u_z

    def _reaction(self, width_mm: float) -> float:
        """Force the object pushes back with at gripper width ``width_mm`` during this step, N."""
        delta = self._object_width_mm() - width_mm
        if delta <= 0.0:
            return 0.0
        f_el = self.law.force_at(delta)
        self._last_squeeze_mm, self._last_elastic_n = delta, f_el
        rf = self._rf
        f = (1.0 - rf) * f_el + self._maxwell_n * self._e1 + rf * (f_el - self._f_inst_n) * self._e2
        f += self._c_h * (delta - self._delta_mm)
        return f if f > 0.0 else 0.0

    def _place_fingers(self) -> None:
        """Both fingers (drawn only) at half the opening on either side of the grasp."""
        w = self.gripper_dynamics.width_mm
        half = 0.5e-3 * (max(w, self._object_width_mm()) if not self.dropped else w)
        if half == self._finger_half_m:
            return
        self._finger_half_m = half
        mocap = self.data.mocap_pos
        mocap[self.scene.dummy_mocap, 1] = half + self._pad_half_y_m
        mocap[self.scene.sensor_mocap, 1] = -(half + self._pad_half_y_m)

    def _torsion_arm(self, force_n: float) -> float:
        """The contact's torsion arm rho at ``force_n``, m (``ContactLaw.torsion_arm_mm``;
        refreshed when the force has moved by more than 2 %: rho goes as the contact radius, as
        F^(1/3) or slower, so by less than 0.7 %)."""
        if abs(force_n - self._torsion_force_n) > 0.02 * force_n:
            self._torsion_force_n = force_n
            self._torsion_arm_m = self.law.torsion_arm_mm(force_n) * 1e-3
        return self._torsion_arm_m

    def _set_locks(self, which: tuple[int, ...], on: bool) -> None:
        """Switch the joint locks ``which`` (indices into the object's joints) on, anchored at the
        joints' present positions, or off."""
        d = self.data
        for i in which:
            eq = self._locks[i]
            if on:
                self.model.eq_data[eq, 0] = d.qpos[self._oq + i]
            d.eq_active[eq] = on

    def _limits(self) -> tuple[float, float]:
        """(f_max N, tau_max N m) of the grasp's friction now: (mu_g + mu_d) F and
        (mu_g + mu_d) F rho (``ContactLaw.torsion_arm_mm``)."""
        f_max = self._mu_sum * self._force_n
        return f_max, f_max * self._torsion_arm(self._force_n)

    def _grasp_before_step(self) -> None:
        """Engage or release the fingers' hold for this step and apply kinetic friction while the
        object slides (see the module docstring)."""
        d = self.data
        qfrc = d.qfrc_applied
        ov = self._ov
        touching = self._force_n > 0.0 and not self.dropped
        if touching != self._held:
            self._held = touching
            self._set_locks(HELD_JOINTS, touching)
            if touching:
                self._stick()
            else:
                self._set_locks(FRICTION_JOINTS, False)
                self._stuck = self._sliding = False
        for i in range(6):
            qfrc[ov + i] = 0.0
        if not touching:
            self._grasp = (0.0, 0.0, 0.0)
            return
        if self._stuck:
            return
        # sliding: kinetic friction on the limit surface, against the slip velocity (maximum
        # dissipation: w = -k_mu (f_max^2 v, tau_max^2 omega) / sqrt(f_max^2 |v|^2 + tau_max^2 omega^2))
        vx, vz, _, wy = d.qvel[ov : ov + 4].tolist()
        f_max, t_max = self._limits()
        norm = math.sqrt(f_max * f_max * (vx * vx + vz * vz) + t_max * t_max * wy * wy)
        prev = self._slide_dir
        rho2 = (t_max / f_max) ** 2 if f_max > 0.0 else 0.0  # the limit surface's length, squared
        reversed_ = vx * prev[0] + vz * prev[1] + rho2 * wy * prev[2] < 0.0 or f_max == 0.0
        # friction has stopped the slide when the slip velocity turned round at about the speed
        # one step of kinetic friction takes away (a turn at speed is the slide's own motion)
        stop_speed = 2.0 * self.obj.kinetic_friction_ratio * f_max / self._m_kg * STEP_S
        slow = vx * vx + vz * vz + rho2 * wy * wy < stop_speed * stop_speed
        if norm == 0.0 or (reversed_ and slow):
            self._stick()  # static friction takes over
            return
        self._slide_dir = (vx, vz, wy)
        k = self.obj.kinetic_friction_ratio / norm
        fx, fz, ty = -k * f_max * f_max * vx, -k * f_max * f_max * vz, -k * t_max * t_max * wy
        self._grasp = (fx, fz, ty)
        qfrc[ov] = fx
        qfrc[ov + 1] = fz
        zx, xz = self._contact_lever_terms(fx, fz)
        qfrc[ov + 3] = ty + zx - xz  # at the joints' origin

    def _contact_lever_terms(self, fx: float, fz: float) -> tuple[float, float]:
        """The two terms of the moment about +y at the object's joint origin of a pad-plane force
        (N) acting at P_c, (P_c - o) x f = (-u_z) f_x - (-u_x) f_z (N m), the origin having slid
        by u from P_c; returned apart so each caller sums them as the step always has."""
        d = self.data
        ux, uz = d.qpos[self._oq], d.qpos[self._oq + 1]
        return (-uz) * fx, (-ux) * fz

    def _stick(self) -> None:
        """Static friction takes over: the friction locks on, anchored where the object is."""
        self._stuck, self._sliding = True, False
        self._slide_dir = (0.0, 0.0, 0.0)
        self._set_locks(FRICTION_JOINTS, True)

    def _slide(self) -> None:
        """The hold is lost: the friction locks off, kinetic friction from the next step."""
        self._stuck, self._sliding = False, True
        self._slide_dir = (0.0, 0.0, 0.0)
        self._set_locks(FRICTION_JOINTS, False)

    def _grasp_after_step(self) -> None:
        """Read the stuck grasp's holding wrench (the locks' forces this step) and release it
        when it leaves the limit surface."""
        if not self._stuck:
            return
        d = self.data
        # all six locks are on while stuck, and MuJoCo puts equality rows first, in id order
        # (the scene numbers the locks 0-5 in joint order): rows 0, 1, 3 are x, z and the turn
        fx, fz, _, ty = d.efc_force[:4].tolist()
        # the hold as a wrench at P_c (the locks act at the object's origin, u from P_c)
        zx, xz = self._contact_lever_terms(fx, fz)
        ty_c = ty - (zx - xz)
        self._grasp = (fx, fz, ty_c)
        f_max, t_max = self._limits()
        ratio = (fx * fx + fz * fz) / (f_max * f_max) if f_max > 0.0 else math.inf
        if t_max > 0.0:
            ratio += ty_c * ty_c / (t_max * t_max)
        if ratio > 1.0:
            self._slide()

    def _hand_force(self) -> None:
        """The hand's spring-damper on the object's six joints, scaled by its remaining support."""
        d = self.data
        s = self._support
        qpos, qvel, qfrc, oq, ov = d.qpos, d.qvel, d.qfrc_applied, self._oq, self._ov
        k, c = self._hand_k, self._hand_c
        for i in range(6):
            qfrc[ov + i] += s * (-k[i] * qpos[oq + i] - c[i] * qvel[ov + i])

    def _step(self) -> None:
        self._steps += 1
        t = self._steps * STEP_S
        obj = self.obj
        grip = self.gripper_dynamics
        d = self.data
        # 1. gripper against the object (the law)
        if self.dropped:
            grip.advance(STEP_S, None)
            self._force_n = 0.0
        else:
            grip.advance(STEP_S, self._reaction)
            w = grip.width_mm
            delta = self._object_width_mm() - w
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
        # 2. arm: its acceleration in the gravity of the fingers' frame, the world moving past
        if self._traj_start_s is not None and self.trajectory is not None and t >= self._traj_start_s:
            arm = self.trajectory.state_xz(t - self._traj_start_s)
            if arm != self._arm:
                self._arm = arm
                self.model.opt.gravity[0] = -arm[4]
                self.model.opt.gravity[2] = -(self.gravity_m_s2 + arm[5])
                if self.scene.obstacle_mocap >= 0:
                    p = self.scene.obstacle_pos_m
                    d.mocap_pos[self.scene.obstacle_mocap] = (p[0] - arm[0], p[1], p[2] - arm[1])
        self._place_fingers()
        # 3. the fingers', the hand's and external forces on the object
        self._grasp_before_step()
        if self._hand:
            self._hand_step(t)
        if self._hand:
            self._hand_force()
        qfrc = d.qfrc_applied
        qfrc[self._ov] += self._ext[0]
        qfrc[self._ov + 1] += self._ext[1]
        # 4. MuJoCo
        mujoco.mj_step(self.model, d)
        self._grasp_after_step()
        # 5. relative motion, failures
        oq = self._oq
        ux, uz = d.qpos[oq] * 1e3, d.qpos[oq + 1] * 1e3
        if self._sliding:
            self._slip_mm += math.hypot(ux - self._u_x, uz - self._u_z)
        self._u_x, self._u_z = float(ux), float(uz)
        force = self._force_n
        if not self.broken and force > 0.0:
            if obj.damage_force_n is not None and force >= obj.damage_force_n:
                self._fail_broken()
            elif obj.damage_deformation_mm is not None:
                comp = self.law.point_at_force(force).object_compression_mm
                if comp >= obj.damage_deformation_mm:
                    self._fail_broken()
        if not self.dropped and ux * ux + uz * uz > obj.slip_limit_mm * obj.slip_limit_mm:
            self._drop()

    def _drop(self) -> None:
        """The object left the fingers: no more grip force, the fingers no longer act on it."""
        self.dropped = True
        if not self._failure:
            self._failure = "drop"
        self._force_n = 0.0
        self._sliding = False

    def _fail_broken(self) -> None:
        self.broken = True
        if not self._failure:
            self._failure = "broken"

    def _hand_step(self, t: float) -> None:
        """The hand holds the object still until the fingers have it, then withdraws."""
        setup = self.setup
        if self._ramp_start_s is None:
            if self._force_n >= setup.release_force_n:
                self._hold_timer_s += STEP_S
            else:
                self._hold_timer_s = 0.0
            if self._hold_timer_s >= setup.release_hold_s or t >= setup.handover_timeout_s:
                self.release_hand()
            return
        ramp = setup.release_ramp_s
        s = 1.0 - (t - self._ramp_start_s) / ramp if ramp > 0.0 else 0.0
        if s <= 0.0:
            self._let_go()
        else:
            self._support = s

    # ------------------------------------------------------------------ outputs
    def _gel_load(self) -> tuple[float, float, float]:
        """What the gel carries of the grasp's friction: (x, z) force (N) and torque about +y (N m),
        its share mu_g / (mu_g + mu_d) of the opposite of the friction on the object."""
        fx, fz, ty = self._grasp
        share = self._gel_share
        return -share * fx, -share * fz, -share * ty

    def _contact_loads(self) -> tuple[float, float]:
        """(beads', obstacle's) contact force on the object's shell now, N (MuJoCo contacts)."""
        d, m, sc = self.data, self.model, self.scene
        obj_geoms = set(sc.object_geoms)
        f6 = np.zeros(6)
        contents = obstacle = 0.0
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = int(con.geom1), int(con.geom2)
            if g1 in obj_geoms:
                other = g2
            elif g2 in obj_geoms:
                other = g1
            else:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            size = float(np.linalg.norm(f6[:3]))
            if int(m.geom_bodyid[other]) in sc.bead_bodies:
                contents += size
            else:
                obstacle += size
        return contents, obstacle

    @property
    def rotation_deg(self) -> float:
        """The object's turn about the closing axis (+y) since the start, relative to the fingers
        (which do not turn), deg; positive as a turn in the pad image."""
        return math.degrees(float(self.data.qpos[self._oq + 3]))

    @property
    def status(self) -> WorldStatus:
        """Simulator truth now."""
        force = self._force_n
        point = self.law.point_at_force(force) if force > 0.0 else None
        contents, obstacle = self._contact_loads()
        stick = 1.0
        if point is not None:
            stick = self._stick_and_shear(point.contact_radius_mm)[0]
        return WorldStatus(
            time_s=self.time_s,
            width_mm=self.gripper_dynamics.width_mm,
            normal_force_n=force,
            true_force_n=force,
            tangential_load_n=math.hypot(self._grasp[0], self._grasp[1]),
            friction_capacity_n=(self.obj.mu_gel + self.obj.mu_dummy) * force,
            in_contact=force > 0.0,
            hand_holding=self._hand,
            hand_support=self._support,
            trajectory_started=self._traj_start_s is not None and self.time_s >= self._traj_start_s,
            sliding=self._sliding,
            slip_mm=self._slip_mm,
            slip_speed_mm_s=1e3
            * math.hypot(float(self.data.qvel[self._ov]), float(self.data.qvel[self._ov + 1])),
            slip_x_mm=self._u_x,
            slip_z_mm=self._u_z,
            rotation_deg=self.rotation_deg,
            squeeze_mm=self._delta_mm,
            object_compression_mm=point.object_compression_mm if point else 0.0,
            gel_depth_mm=point.gel_depth_mm if point else 0.0,
            stick_ratio=stick,
            contents_force_n=contents,
            obstacle_force_n=obstacle,
            dropped=self.dropped,
            broken=self.broken,
            failure=self._failure,
        )

    @property
    def release_time_s(self) -> float | None:
        """When the hand had let go completely (s), or None while it still holds the object."""
        return self._release_time_s

    @property
    def trajectory_start_s(self) -> float | None:
        """World time at which the arm trajectory starts (s), once known."""
        return self._traj_start_s

    def _stick_and_shear(self, contact_radius_mm: float) -> tuple[float, float, float, float, float]:
        """(stick ratio, shear x, shear z in mm, gel load x, z in N) at the gel."""
        tx, tz, _ = self._gel_load()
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
        """What the renderer needs for the current contact: the object's surface turned by its
        pose in the pad frame, placed where it now touches; when the fingers do not touch it, a
        near patch (:class:`letac.types.ContactPatch`) while it lies within
        :data:`letac.types.NEAR_GAP_MAX_MM` of the gel (centred between the fingers, so half the
        opening past its width), else None (and None once dropped)."""
        if self.dropped:
            return None
        force = self._force_n
        s = self.obj.surface
        # the pose to the renderer's resolution (0.01 deg, 1 um; a pixel is 63 um): the stuck
        # grasp's micro-motion in MuJoCo's locks then leaves the patch, and the renderer's
        # cached gel geometry, unchanged from frame to frame
        turn = round(self.setup.axis_deg + self.rotation_deg, POSE_DECIMALS_DEG)
        surface = replace(s, axis_deg=s.axis_deg + turn)
        ux, uz = round(self._u_x, POSE_DECIMALS_MM), round(self._u_z, POSE_DECIMALS_MM)
        cx, cy = self.setup.contact_center_mm
        if force <= 0.0:
            return near_patch(
                surface,
                round(0.5 * (self.gripper_dynamics.width_mm - self._object_width_mm()), POSE_DECIMALS_MM),
                center_mm=(cx + ux, cy - uz),
                slip_mm=(ux, -uz),
                gel_dome_radius_mm=self.gel.dome_radius_mm,
            )
        point = self.law.point_at_force(force)
        stick, sx, sz, tx, tz = self._stick_and_shear(point.contact_radius_mm)
        # the gel's turn under the torque it carries (it carries at most the limit surface's):
        # a disc of radius a bonded to an elastic half-space of shear modulus G turns by
        # theta = 3 M / (16 G a^3) (Lubkin 1951; Johnson, Contact Mechanics, 1985, sec. 7.2)
        a = point.contact_radius_mm
        torque_n_mm = self._gel_load()[2] * 1e3  # the object's torque on the gel
        twist = 3.0 * torque_n_mm / (16.0 * self.gel.shear_modulus_mpa * a**3) if a > 0.0 else 0.0
        # pad frame: x right (= world x), y down (= -z); the contact moves with the object
        return ContactPatch(
            surface=surface,
            gel_depth_mm=point.gel_relief_mm,
            squeeze_mm=point.sensor_squeeze_mm,
            conformity=min(max(point.conformity, 0.0), 1.0),
            center_mm=(cx + ux, cy - uz),
            shear_mm=(sx, -sz),
            stick_ratio=stick,
            slip_mm=(ux, -uz),
            normal_force_n=force,
            shear_force_n=(tx, -tz),
            gel_dome_radius_mm=self.gel.dome_radius_mm,
            twist_rad=twist,
            compliance=self.law.compliance,
            contact_modulus_mpa=self.law.reduced_modulus_mpa,
        )

    def mechanical_energy_j(self) -> float:
        """Kinetic energy of the object relative to the fingers (its six joints) and of the loose
        contents, J (0.5 qdot' M qdot). Friction and damping only remove it."""
        full_m = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full_m)
        qvel = self.data.qvel
        return float(0.5 * qvel @ full_m @ qvel)


def _rescale_mass(model: mujoco.MjModel, scene: Scene, mass_kg: float) -> None:
    """Scale the masses and inertias of an object's own geometry (mesh, MJCF) to the catalogue's
    ``mass_kg`` (the one owner of the object's mass)."""
    factor = mass_kg / scene.object_mass_kg
    for b in range(model.nbody):
        if b == scene.object_body or (
            model.body_rootid[b] == scene.object_body and b not in scene.bead_bodies
        ):
            model.body_mass[b] *= factor
            model.body_inertia[b] *= factor
    mujoco.mj_setConst(model, mujoco.MjData(model))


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
