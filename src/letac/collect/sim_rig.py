"""A simulated dual-arm collection rig: leader arm, impedance-controlled follower, one GelSight.

The block is held rigidly by the leader (its gripper maximally tight, paper Sec. III-D), so in the
block's frame only the follower moves. The follower's end effector sits on an impedance spring of
stiffness K about its equilibrium; moving the leader by d = (dx, dy) drags the follower by d, so the
follower's fingers carry the tangential load T = K |d - s| (s: how far the follower has slid back
along d). The follower gripper (``letac.physics.gripper.GripperDynamics``) squeezes the block with
force F from the contact law (``letac.physics.contact.ContactLaw``: gel and block as springs in
series). Coulomb friction on both follower fingers: stick while T <= (mu_g + mu_d) F; then the
follower slides with m s'' = K (d - s) - c s' - k_mu (mu_g + mu_d) F and sticks again when s' falls
to 0. The gel's share of T (in proportion to the friction capacities) drives Cattaneo-Mindlin
partial slip (stick ratio, gel shear) in the ``ContactPatch`` the renderer (``letac.tactile.render``)
draws. Everything runs in 1 ms steps; ``slip_onset_*`` records the physical stick-to-slip instant.
The pad's image axes are the leader's offset axes turned by ``pad_rotation_deg`` (how the sensor
is mounted: on the authors' rig the markers move against the offsets, a half turn).

Symbols (paper / DESIGN.md -> code -> unit):
    K          stiffness_n_per_mm        impedance stiffness             N/mm
    m_f        follower_mass_kg          follower apparent mass          kg
    zeta       damping_ratio             impedance damping ratio         -
    d          offset_mm                 leader offset (dx, dy)          mm
    s          slide_mm                  follower slide back along d     mm
    T          tangential_load_n         load on the follower's fingers  N
    F          grip_force_n              follower grip force             N
    W0         block_width_mm            block width, unloaded           mm
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from letac.collect.protocol import force_before_slip
from letac.config import require
from letac.physics.contact import FINGER_COMPLIANCE_MM_PER_N, ContactLaw, GelSpec, mindlin_gel_shear
from letac.physics.gripper import GripperDynamics, GripperLimits
from letac.physics.objects import ObjectSpec
from letac.tactile.render import SimulatedGelSight
from letac.tactile.render.sensor import pad_gel
from letac.types import ContactPatch, GripperState, TactileFrame, WidthCommand, near_patch

__all__ = ["DualArmSimRig", "FollowerArm", "PadTurn", "SimRigClock"]

_STEP_S = 1e-3


@dataclass(frozen=True)
class PadTurn:
    """How the sensor is mounted: the turn, ``degrees``, from the leader's offset axes to the pad
    image's axes (a load along the offset (dx, dy) shows in the image along :meth:`apply`)."""

    degrees: float = 0.0

    def apply(self, x: float, y: float) -> tuple[float, float]:
        """(x, y) in the leader's axes turned into the pad image's axes."""
        theta = math.radians(self.degrees)
        c, s = math.cos(theta), math.sin(theta)
        return c * x - s * y, s * x + c * y


@dataclass(frozen=True)
class FollowerArm:
    """The follower arm's Cartesian impedance and its gripper's finger compliance.

    ``stiffness_n_per_mm``: K (the paper's 0-12 N over the offset box gives ~0.294 N/mm);
    ``follower_mass_kg`` and ``damping_ratio``: the impedance's apparent mass and damping
    (estimates for a Franka Panda). ``finger_compliance_mm_per_n``: structural compliance in
    series with the contact (fingers, sensor mount, gripper drive), which the contact law omits;
    estimate fitted to the authors' data, where p_slip falls by ~0.3-0.9 mm per N of load
    (slopes of their per-object fits over r, divided by K and multiplied by the friction
    coefficients). 0 gives the bare contact law.
    """

    stiffness_n_per_mm: float = 12.0 / math.hypot(35.0, 21.0)
    follower_mass_kg: float = 2.0
    damping_ratio: float = 0.7
    finger_compliance_mm_per_n: float = FINGER_COMPLIANCE_MM_PER_N

    def __post_init__(self) -> None:
        require(self.stiffness_n_per_mm > 0, "stiffness_n_per_mm must be > 0")
        require(self.follower_mass_kg > 0, "follower_mass_kg must be > 0")
        require(self.damping_ratio >= 0, "damping_ratio must be >= 0")
        require(self.finger_compliance_mm_per_n >= 0, "finger_compliance_mm_per_n must be >= 0")

    @property
    def damping_n_s_per_mm(self) -> float:
        """c = 2 zeta sqrt(K m), in N s/mm."""
        k_si = self.stiffness_n_per_mm * 1e3
        return 2.0 * self.damping_ratio * math.sqrt(k_si * self.follower_mass_kg) * 1e-3


class _RigGripper:
    """letac.interfaces.Gripper over the rig's follower gripper."""

    def __init__(self, rig: DualArmSimRig) -> None:
        self._rig = rig

    def read_state(self) -> GripperState:
        return self._rig.dynamics.state

    def command(self, command: WidthCommand) -> None:
        self._rig.dynamics.set_target(command.width_mm, command.speed_mm_s)

    def stop(self) -> None:
        self._rig.dynamics.stop()


class _RigSensor:
    """letac.interfaces.TactileSensor: renders the present contact on every read."""

    def __init__(self, rig: DualArmSimRig) -> None:
        self._rig = rig
        self._seq = 0

    @property
    def frame_shape(self) -> tuple[int, int]:
        cfg = self._rig.renderer.config
        return cfg.height_px, cfg.width_px

    def read_frame(self) -> TactileFrame:
        self._seq += 1
        rig = self._rig
        frame = rig.renderer.render(
            rig.contact_patch(), time_s=rig.time_s, seq=self._seq, with_truth=rig.with_truth
        )
        rig.last_frame = frame
        return frame


class SimRigClock:
    """letac.interfaces.Clock: ``sleep_until`` advances the rig's physics in 1 ms steps."""

    def __init__(self, rig: DualArmSimRig) -> None:
        self._rig = rig

    def now_s(self) -> float:
        return self._rig.time_s

    def sleep_until(self, t_s: float) -> None:
        self._rig.advance_to(t_s)


class DualArmSimRig:
    """:class:`letac.collect.protocol.CollectionRig` in simulation (see the module docstring).

    ``contact_centre_mm`` places the block's face centre on the pad (sensor frame, mm) without
    a load; under the external load T it rolls by ``rolling_compliance_mm_per_n`` (x, y, mm/N)
    times T along the load's direction in the pad image (:meth:`contact_centre_now_mm`).
    ``with_truth`` makes rendered frames carry ground truth (contact mask, markers).
    """

    def __init__(
        self,
        obj: ObjectSpec,
        renderer: SimulatedGelSight,
        *,
        arm: FollowerArm | None = None,
        contact_centre_mm: tuple[float, float] = (0.0, 0.0),
        rng: np.random.Generator | None = None,
        with_truth: bool = True,
        gel: GelSpec | None = None,
        pad_rotation_deg: float = 0.0,
        rolling_compliance_mm_per_n: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        self.obj = obj
        self.rolling_compliance_mm_per_n = rolling_compliance_mm_per_n
        self.law = ContactLaw(obj, gel if gel is not None else pad_gel(renderer), center_mm=contact_centre_mm)
        self._pad_turn = PadTurn(pad_rotation_deg)
        self.renderer = renderer
        self.arm = arm or FollowerArm()
        self.contact_centre_mm = contact_centre_mm
        self.with_truth = with_truth
        self._gripper_rng = rng if rng is not None else np.random.default_rng(0)
        self.dynamics = GripperDynamics(GripperLimits(), width_mm=110.0, rng=self._gripper_rng)
        self._gripper = _RigGripper(self)
        self._sensor = _RigSensor(self)
        self._clock = SimRigClock(self)
        self.time_s = 0.0
        self.offset_mm = (0.0, 0.0)
        self.slide_mm = 0.0
        self.slide_speed_mm_s = 0.0
        self.stuck = True
        self.slip_onset_time_s = math.nan
        self.slip_onset_width_mm = math.nan
        self.last_frame: TactileFrame | None = None
        self._mu_total = obj.mu_gel + obj.mu_dummy
        # Total squeeze (contact law + finger compliance) against force, tabulated once.
        forces = [0.0, *np.geomspace(1e-4, 400.0, 600).tolist()]
        comp = self.arm.finger_compliance_mm_per_n
        self._table_force = forces
        self._table_squeeze = [self.law.squeeze_at(f) + comp * f for f in forces]

    # ---------------------------------------------------------------- CollectionRig
    @property
    def gripper(self) -> _RigGripper:
        """The follower gripper (letac.interfaces.Gripper)."""
        return self._gripper

    @property
    def sensor(self) -> _RigSensor:
        """The follower's GelSight (letac.interfaces.TactileSensor)."""
        return self._sensor

    @property
    def clock(self) -> SimRigClock:
        """Simulated time (letac.interfaces.Clock)."""
        return self._clock

    def grasp(self, force_n: float) -> None:
        """Close on the block at ``force_n``: starts at rest at the width where the law gives that force."""
        width = (
            self.obj.width_mm - self.law.squeeze_at(force_n) - self.arm.finger_compliance_mm_per_n * force_n
        )
        self.dynamics = GripperDynamics(self.dynamics.limits, width_mm=max(width, 0.0), rng=self._gripper_rng)
        self.dynamics.set_force_limit(max(force_n, self.dynamics.limits.min_force_n))
        self.dynamics.set_target(width)
        self.dynamics.step(_STEP_S, self._reaction)

    def grasp_force_for_margin(self, margin_mm: float, load_n: float) -> float:
        """Follower force that stands ``margin_mm`` before the width where the grip just carries
        ``load_n`` (friction on both fingers, contact law and finger compliance in series)."""
        forces, squeezes = self._table_force, self._table_squeeze
        return force_before_slip(
            lambda f: float(np.interp(f, forces, squeezes)), self._mu_total, margin_mm, load_n
        )

    def grasp_force_for_width(self, width_mm: float) -> float:
        """Follower force (N) at which the gripper stands at ``width_mm`` on the block: the force
        whose total squeeze (contact law and finger compliance) is the block's width less
        ``width_mm``; 0 where the block is not wider (the gripper's own reaction at that width)."""
        return self._reaction(width_mm)

    def load_block(self, offset_x_mm: float, offset_y_mm: float, settle_s: float) -> None:
        """Move the leader by the offsets (the follower is dragged along) and wait ``settle_s``."""
        self.offset_mm = (offset_x_mm, offset_y_mm)
        self.advance_to(self.time_s + settle_s)

    def follower_speed_mm_s(self) -> float:
        """Speed of the follower's end effector (its slide back towards equilibrium), mm/s."""
        return abs(self.slide_speed_mm_s)

    def external_load_n(self) -> float:
        """Horizontal load the impedance spring puts on the block now, N (the F/T reading)."""
        return self.tangential_load_n

    def in_contact(self) -> bool:
        """True while the follower's fingers squeeze the block."""
        return self.dynamics.width_mm < self.obj.width_mm

    def ground_truth(self) -> dict[str, float]:
        """Per-frame truth: forces, slide, stick ratio, gel depth, and image truth when rendered."""
        cp = self.law.point_at_force(self.grip_force_n)
        out = {
            "grip_force_n": self.grip_force_n,
            "tangential_load_n": self.tangential_load_n,
            "follower_slide_mm": self.slide_mm,
            "follower_speed_mm_s": abs(self.slide_speed_mm_s),
            "gel_depth_mm": cp.gel_depth_mm,
            "stuck": 1.0 if self.stuck else 0.0,
        }
        frame = self.last_frame
        if frame is not None and frame.truth is not None:
            out["contact_area_px"] = float(np.count_nonzero(frame.truth.contact_mask))
            disp = frame.truth.marker_disp_px[frame.truth.marker_visible]
            out["marker_signal_px"] = float(np.hypot(*disp.sum(axis=0))) if disp.size else 0.0
        return out

    # ---------------------------------------------------------------- physics
    @property
    def offset_norm_mm(self) -> float:
        """|d|, mm."""
        return math.hypot(*self.offset_mm)

    @property
    def tangential_load_n(self) -> float:
        """T = K (|d| - s), N."""
        return self.arm.stiffness_n_per_mm * max(self.offset_norm_mm - self.slide_mm, 0.0)

    @property
    def grip_force_n(self) -> float:
        """Follower grip force F at the present width (contact law + finger compliance), N."""
        return self._reaction(self.dynamics.width_mm)

    def _reaction(self, width_mm: float) -> float:
        squeeze = self.obj.width_mm - width_mm
        if squeeze <= 0.0:
            return 0.0
        sq = self._table_squeeze
        if squeeze >= sq[-1]:
            return self._table_force[-1]
        i = bisect.bisect_right(sq, squeeze)
        f0 = self._table_force[i - 1]
        return f0 + (self._table_force[i] - f0) * (squeeze - sq[i - 1]) / (sq[i] - sq[i - 1])

    def advance_to(self, t_s: float) -> None:
        """Step the physics in 1 ms steps until ``time_s >= t_s`` (to within 1 us)."""
        arm = self.arm
        k = arm.stiffness_n_per_mm
        c = arm.damping_n_s_per_mm
        m = arm.follower_mass_kg
        kin = self.obj.kinetic_friction_ratio
        while self.time_s < t_s - 1e-6:
            h = min(_STEP_S, t_s - self.time_s)
            self.dynamics.advance(h, self._reaction)
            self.time_s += h
            force = self.grip_force_n
            capacity = self._mu_total * force
            spring = k * (self.offset_norm_mm - self.slide_mm)
            if self.stuck and spring > capacity + 1e-9:
                self.stuck = False
                if math.isnan(self.slip_onset_time_s):
                    self.slip_onset_time_s = self.time_s
                    self.slip_onset_width_mm = self.dynamics.width_mm
            if not self.stuck:
                net = spring - c * self.slide_speed_mm_s - kin * capacity
                self.slide_speed_mm_s += net / m * 1e3 * h  # N / kg = m/s^2 -> mm/s^2
                if self.slide_speed_mm_s <= 0.0 and spring <= capacity:
                    self.slide_speed_mm_s = 0.0
                    self.stuck = True
                self.slide_mm += self.slide_speed_mm_s * h

    def _load_direction(self) -> tuple[float, float]:
        """Unit direction of the external load in the pad image (0, 0 without a load)."""
        norm = self.offset_norm_mm
        ox, oy = (self.offset_mm[0] / norm, self.offset_mm[1] / norm) if norm > 0 else (0.0, 0.0)
        return self._pad_turn.apply(ox, oy)

    def contact_centre_now_mm(self) -> tuple[float, float]:
        """Where the block's face touches the pad now (sensor frame, mm): the placed centre
        rolled along the load, by the rolling compliance times the external load per axis."""
        return self._rolled_centre(self._load_direction(), self.tangential_load_n)

    def _rolled_centre(self, direction: tuple[float, float], load_n: float) -> tuple[float, float]:
        """The placed centre rolled by the rolling compliance times ``load_n`` (N) along the
        load's unit ``direction`` in the pad image (mm)."""
        cx, cy = self.contact_centre_mm
        kx, ky = self.rolling_compliance_mm_per_n
        return cx + kx * load_n * direction[0], cy + ky * load_n * direction[1]

    def contact_patch(self) -> ContactPatch | None:
        """What the gel feels now: the contact, or once the follower has opened past the block
        a near patch (:class:`letac.types.ContactPatch`) while the block lies within
        :data:`letac.types.NEAR_GAP_MAX_MM` of the gel (the block centred between the fingers,
        so half the opening past its width), else None."""
        force = self.grip_force_n
        ux, uy = self._load_direction()
        load = self.tangential_load_n
        if force <= 0.0:
            return near_patch(
                self.obj.surface,
                0.5 * (self.dynamics.width_mm - self.obj.width_mm),
                center_mm=self._rolled_centre((ux, uy), load),
                slip_mm=(-self.slide_mm * ux, -self.slide_mm * uy),
                gel_dome_radius_mm=self.law.gel.dome_radius_mm,
            )
        cp = self.law.point_at_force(force)
        mu_g = self.obj.mu_gel
        gel_load = load * mu_g / self._mu_total if self._mu_total > 0 else 0.0
        if self.stuck:
            stick, shear = mindlin_gel_shear(
                gel_load, mu_g * force, self.law.shear_compliance_max_mm(force, cp.contact_radius_mm)
            )
        else:
            stick, shear = 0.0, self.law.shear_compliance_max_mm(force, cp.contact_radius_mm)
        # The gel is dragged with the block, against the follower's slide direction.
        return ContactPatch(
            surface=self.obj.surface,
            gel_depth_mm=cp.gel_relief_mm,
            squeeze_mm=cp.sensor_squeeze_mm,
            conformity=cp.conformity,
            center_mm=self._rolled_centre((ux, uy), load),
            shear_mm=(shear * ux, shear * uy),
            stick_ratio=stick,
            slip_mm=(-self.slide_mm * ux, -self.slide_mm * uy),
            normal_force_n=force,
            shear_force_n=(gel_load * ux, gel_load * uy),
            gel_dome_radius_mm=self.law.gel.dome_radius_mm,
            compliance=self.law.compliance,
            contact_modulus_mpa=self.law.reduced_modulus_mpa,
        )
