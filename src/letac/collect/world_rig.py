"""The collection rig on the physics helper's :class:`letac.sim.world.GraspWorld` (default backend).

Mapping of the dual-arm setup (paper Sec. III-D) onto the single-gripper world: the block is held
rigidly by the leader, so relative to the block only the follower moves. The world's "object"
sliding in the follower's fingers is therefore the follower's end effector seen from the block:
its inertia is the follower's apparent mass (``follower_mass_kg`` replaces the block's mass), no
gravity acts along the pad plane (the leader carries the block, the robot compensates the
follower), and the tangential load is the impedance spring and damper, updated every 1 ms step
through the world's public ``set_external_load``: T = K (d - u) - c u', with d the leader offsets
(x: dx, z: dy) and u the slide so far. Slip onset is the first step the world reports ``sliding``.

Symbols (paper -> code -> unit): K -> stiffness_n_per_mm (N/mm); c -> damping_n_s_per_mm (N s/mm);
d -> offset_mm (mm); u -> slide (world slip_x_mm, slip_z_mm) (mm); F -> grip force (N).
"""

from __future__ import annotations

import dataclasses
import math

from letac.collect.protocol import force_before_slip
from letac.collect.sim_rig import FollowerArm, PadTurn
from letac.errors import DeviceError
from letac.physics.contact import ContactLaw, GelSpec
from letac.physics.objects import ObjectSpec
from letac.sim.world import STEP_S, GraspWorld, SimGripper, SimTactileSensor, TrialSetup
from letac.tactile.render import SimulatedGelSight
from letac.tactile.render.sensor import pad_gel

__all__ = ["WorldCollectionRig"]


class _WorldRigClock:
    """letac.interfaces.Clock: advances the world 1 ms at a time, updating the impedance load."""

    def __init__(self, rig: WorldCollectionRig) -> None:
        self._rig = rig

    def now_s(self) -> float:
        return self._rig.world.time_s

    def sleep_until(self, t_s: float) -> None:
        self._rig.advance_to(t_s)


class WorldCollectionRig:
    """:class:`letac.collect.protocol.CollectionRig` over a :class:`GraspWorld` (module docstring).

    The world is built by :meth:`grasp` (the follower starts at rest squeezing the block with the
    requested force); ``gripper``/``sensor``/``clock`` exist from then on.
    """

    def __init__(
        self,
        obj: ObjectSpec,
        renderer: SimulatedGelSight,
        *,
        arm: FollowerArm | None = None,
        contact_centre_mm: tuple[float, float] = (0.0, 0.0),
        seed: int = 0,
        image_truth: bool = False,
        gel: GelSpec | None = None,
        pad_rotation_deg: float = 0.0,
    ) -> None:
        self.obj = obj
        self.gel = gel if gel is not None else pad_gel(renderer)
        #: the world has no gravity here, so the load is applied along the turned offset
        self._pad_turn = PadTurn(pad_rotation_deg)
        self.arm = arm or FollowerArm(finger_compliance_mm_per_n=0.0)
        self.renderer = renderer
        self.contact_centre_mm = contact_centre_mm
        self.seed = seed
        self.image_truth = image_truth
        self._world: GraspWorld | None = None
        self._clock = _WorldRigClock(self)
        self.offset_mm = (0.0, 0.0)
        self.slip_onset_time_s = math.nan
        self.slip_onset_width_mm = math.nan
        self._prev_u = (0.0, 0.0)

    @property
    def world(self) -> GraspWorld:
        """The world (after :meth:`grasp`)."""
        if self._world is None:
            raise DeviceError("the collection rig has not grasped yet; call grasp() first")
        return self._world

    @property
    def gripper(self) -> SimGripper:
        """The follower gripper."""
        return self.world.gripper

    @property
    def sensor(self) -> SimTactileSensor:
        """The follower's GelSight."""
        return self.world.sensor

    @property
    def clock(self) -> _WorldRigClock:
        """World time; sleeping steps the physics."""
        return self._clock

    def grasp(self, force_n: float) -> None:
        """Build the world with the follower squeezing the block at ``force_n``, at rest."""
        follower = dataclasses.replace(self.obj, mass_kg=self.arm.follower_mass_kg)
        setup = TrialSetup(contact_center_mm=self.contact_centre_mm)
        width = self.obj.width_mm - self._follower_law().squeeze_at(force_n)
        world = GraspWorld(
            follower,
            None,
            renderer=self.renderer,
            seed=self.seed,
            setup=setup,
            gravity_m_s2=0.0,
            hand_over=False,
            initial_width_mm=width,
            finger_compliance_mm_per_n=self.arm.finger_compliance_mm_per_n,
            gel=self.gel,
        )
        world.gripper.set_force_limit(max(force_n, world.gripper_dynamics.limits.min_force_n))
        world.gripper_dynamics.set_target(width)
        world.sensor.with_truth = self.image_truth
        self._world = world

    def grasp_force_for_margin(self, margin_mm: float, load_n: float) -> float:
        """Follower force that stands ``margin_mm`` before the width where the grip just carries
        ``load_n`` (the world's own law with the finger compliance, as in :meth:`grasp`)."""
        law = self._follower_law()
        return force_before_slip(law.squeeze_at, self.obj.mu_gel + self.obj.mu_dummy, margin_mm, load_n)

    def grasp_force_for_width(self, width_mm: float) -> float:
        """Follower force (N) at which the gripper stands at ``width_mm`` on the block (the
        world's own law with the finger compliance, as in :meth:`grasp`); 0 where the block is
        not wider."""
        return self._follower_law().force_at(self.obj.width_mm - width_mm)

    def _follower_law(self) -> ContactLaw:
        """The world's own contact law of the follower (same object with the follower's mass,
        gel, contact centre and finger compliance): the width :meth:`grasp` starts at and the
        force :meth:`grasp_force_for_margin` needs come from it."""
        follower = dataclasses.replace(self.obj, mass_kg=self.arm.follower_mass_kg)
        return ContactLaw(
            follower,
            self.gel,
            center_mm=self.contact_centre_mm,
            structural_compliance_mm_per_n=self.arm.finger_compliance_mm_per_n,
        )

    def load_block(self, offset_x_mm: float, offset_y_mm: float, settle_s: float) -> None:
        """Move the leader by the offsets: the impedance load builds up; wait ``settle_s``."""
        pad_x, pad_y = self._pad_turn.apply(offset_x_mm, offset_y_mm)
        self.offset_mm = (pad_x, -pad_y)  # the world's x is the pad's x and its z the pad's -y
        self.advance_to(self.world.time_s + settle_s)

    def advance_to(self, t_s: float) -> None:
        """Step the world 1 ms at a time, applying T = K (d - u) - c u' before each step."""
        world = self.world
        k = self.arm.stiffness_n_per_mm
        c = self.arm.damping_n_s_per_mm
        dx, dz = self.offset_mm
        target = math.ceil(t_s / STEP_S - 1e-9)
        while world.step_count < target:
            st = world.status
            ux, uz = st.slip_x_mm, st.slip_z_mm
            vx = (ux - self._prev_u[0]) / STEP_S
            vz = (uz - self._prev_u[1]) / STEP_S
            self._prev_u = (ux, uz)
            world.set_external_load(k * (dx - ux) - c * vx, k * (dz - uz) - c * vz)
            world.advance(STEP_S)
            if math.isnan(self.slip_onset_time_s) and world.status.sliding:
                self.slip_onset_time_s = world.time_s
                self.slip_onset_width_mm = world.gripper_dynamics.width_mm

    def follower_speed_mm_s(self) -> float:
        """Follower end-effector speed = the world's slip speed, mm/s."""
        return self.world.status.slip_speed_mm_s

    def external_load_n(self) -> float:
        """The impedance spring's load on the block now, N."""
        st = self.world.status
        return self.arm.stiffness_n_per_mm * math.hypot(
            self.offset_mm[0] - st.slip_x_mm, self.offset_mm[1] - st.slip_z_mm
        )

    def in_contact(self) -> bool:
        """True while the follower's fingers squeeze the block."""
        st = self.world.status
        return st.in_contact and not st.dropped

    def ground_truth(self) -> dict[str, float]:
        """Per-frame world truth (forces, slip, stick ratio, gel depth; image truth if rendered)."""
        st = self.world.status
        out = {
            "grip_force_n": st.normal_force_n,
            "tangential_load_n": st.tangential_load_n,
            "friction_capacity_n": st.friction_capacity_n,
            "follower_slide_mm": math.hypot(st.slip_x_mm, st.slip_z_mm),
            "follower_speed_mm_s": st.slip_speed_mm_s,
            "gel_depth_mm": st.gel_depth_mm,
            "stick_ratio": st.stick_ratio,
            "stuck": 0.0 if st.sliding else 1.0,
        }
        if not self.image_truth:
            return out
        frame = self.sensor.read_frame()  # cached: the frame already read at this world step
        if frame.truth is not None:
            import numpy as np

            out["contact_area_px"] = float(np.count_nonzero(frame.truth.contact_mask))
            disp = frame.truth.marker_disp_px[frame.truth.marker_visible]
            out["marker_signal_px"] = float(np.hypot(*disp.sum(axis=0))) if disp.size else 0.0
        return out
