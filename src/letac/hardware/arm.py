"""Robot arm interface (the arm that carries the gripper) with a simulated arm and Franka adapters.

:class:`Arm` is the Protocol: read the end-effector state, move to a pose (blocking), open an
impedance session whose target can be changed while it runs (the follower arm of the paper's
data collection sits in one), stop. :class:`SimulatedArm` implements it with a point mass under
a Cartesian spring-damper, integrated lazily against an injected clock, so tests and
simulations need no robot.

:class:`FrankyArm` (franky, ``pip install letac[arm]``) and :class:`PandaPyArm` (panda-py) adapt
Franka Panda / FR3 drivers. Their packages are imported only when an adapter is constructed.
**Both adapters are untested on hardware**: they follow the drivers' documented Python APIs,
but nobody has run them against a robot yet; try them with low stiffness, a low dynamics
factor and a hand on the user stop.

Symbols (code name -> meaning -> unit):

    position_m            end-effector position in the base frame      m
    quaternion_xyzw       end-effector orientation (x, y, z, w)          -
    stiffness_n_m         translational impedance stiffness k          N/m
    damping_ratio         zeta; damping c = 2 zeta sqrt(k m)             -
    mass_kg               apparent mass m of the simulated arm          kg
    external_force_n      force the environment applies to the EE        N
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from letac.clock import WallClock
from letac.config import require
from letac.errors import DeviceError
from letac.interfaces import Clock

__all__ = [
    "Arm",
    "ArmPose",
    "ArmState",
    "FrankyArm",
    "ImpedanceSession",
    "PandaPyArm",
    "SimulatedArm",
]

Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]


@dataclass(frozen=True)
class ArmPose:
    """End-effector pose: position in m and a unit quaternion (x, y, z, w)."""

    position_m: Vector3
    quaternion_xyzw: Quaternion = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        require(len(self.position_m) == 3, "position_m needs 3 values")
        require(all(math.isfinite(v) for v in self.position_m), "position_m must be finite")
        require(len(self.quaternion_xyzw) == 4, "quaternion_xyzw needs 4 values")
        norm = math.sqrt(sum(q * q for q in self.quaternion_xyzw))
        require(abs(norm - 1.0) < 1e-3, f"quaternion_xyzw must have unit norm, got {norm:.4f}")


@dataclass(frozen=True)
class ArmState:
    """End-effector state at ``time_s``: pose and linear velocity in m/s."""

    time_s: float
    pose: ArmPose
    velocity_m_s: Vector3


@runtime_checkable
class ImpedanceSession(Protocol):
    """A running Cartesian impedance controller; ``set_target`` moves its set point."""

    @property
    def target(self) -> ArmPose:
        """The current set point."""
        ...

    def set_target(self, pose: ArmPose) -> None:
        """New set point (takes effect at once; the arm follows through the spring)."""
        ...

    def close(self) -> None:
        """End the session; the arm holds where it is."""
        ...


@runtime_checkable
class Arm(Protocol):
    """An arm carrying the gripper."""

    def state(self) -> ArmState:
        """Current end-effector pose and velocity."""
        ...

    def move(self, pose: ArmPose, *, speed_m_s: float = 0.1) -> None:
        """Move to ``pose`` in a straight line at most at ``speed_m_s``; returns when there."""
        ...

    def impedance(self, *, stiffness_n_m: float = 400.0, damping_ratio: float = 1.0) -> ImpedanceSession:
        """Start a Cartesian impedance session holding the present pose."""
        ...

    def stop(self) -> None:
        """Stop any motion or session and hold."""
        ...


# ------------------------------------------------------------------------------------------
# Simulated arm
# ------------------------------------------------------------------------------------------


class _SimImpedanceSession:
    def __init__(self, arm: SimulatedArm, target: ArmPose) -> None:
        self._arm = arm
        self._target = target
        self.closed = False

    @property
    def target(self) -> ArmPose:
        return self._target

    def set_target(self, pose: ArmPose) -> None:
        if self.closed:
            raise DeviceError("this impedance session is closed; start a new one with arm.impedance()")
        self._arm._advance()
        self._target = pose

    def close(self) -> None:
        if not self.closed:
            self._arm._end_session(self)

    def __enter__(self) -> _SimImpedanceSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SimulatedArm:
    """A point-mass arm: straight-line moves, and a spring-damper in impedance sessions.

    In a session the position obeys ``m x'' = k (x_target - x) - c x' + f_ext`` with
    ``c = 2 zeta sqrt(k m)``, integrated in ``dt_s`` sub-steps (semi-implicit Euler) up to the
    clock's time whenever the state is read. The orientation follows the target at once (the
    rotational dynamics are not modelled). ``move`` waits on the clock for ``distance / speed``.
    """

    def __init__(
        self,
        pose: ArmPose | None = None,
        *,
        clock: Clock | None = None,
        mass_kg: float = 2.0,
        max_speed_m_s: float = 1.7,
        dt_s: float = 1e-3,
    ) -> None:
        require(mass_kg > 0, f"mass_kg must be > 0, got {mass_kg}")
        require(max_speed_m_s > 0, f"max_speed_m_s must be > 0, got {max_speed_m_s}")
        require(0 < dt_s <= 0.01, f"dt_s must be in (0, 0.01], got {dt_s}")
        self._clock: Clock = clock if clock is not None else WallClock(spin_s=0.0)
        start = pose if pose is not None else ArmPose((0.4, 0.0, 0.3), (1.0, 0.0, 0.0, 0.0))
        self._x = np.array(start.position_m, dtype=np.float64)
        self._v = np.zeros(3)
        self._q = start.quaternion_xyzw
        self.mass_kg = mass_kg
        self.max_speed_m_s = max_speed_m_s
        self.dt_s = dt_s
        self._t_s = self._clock.now_s()
        self._session: _SimImpedanceSession | None = None
        self._stiffness_n_m = 0.0
        self._damping_n_s_m = 0.0
        self._f_ext = np.zeros(3)
        self._lock = threading.RLock()

    def set_external_force(self, force_n: Vector3) -> None:
        """Force the environment pushes on the end effector (e.g. the load of the held block)."""
        with self._lock:
            self._advance()
            self._f_ext = np.array(force_n, dtype=np.float64)

    def _advance(self) -> None:
        with self._lock:
            now = self._clock.now_s()
            elapsed = now - self._t_s
            if elapsed <= 0:
                return
            self._t_s = now
            session = self._session
            if session is None:
                return  # holding: position control keeps it still
            target = np.array(session.target.position_m)
            self._q = session.target.quaternion_xyzw
            k, c, m = self._stiffness_n_m, self._damping_n_s_m, self.mass_kg
            steps = max(1, math.ceil(elapsed / self.dt_s - 1e-9))
            h = elapsed / steps
            x, v, f_ext = self._x, self._v, self._f_ext
            for _ in range(steps):
                a = (k * (target - x) - c * v + f_ext) / m
                v = v + h * a
                x = x + h * v
            self._x, self._v = x, v

    def state(self) -> ArmState:
        """Pose and velocity now (integrating the session dynamics up to the clock's time)."""
        with self._lock:
            self._advance()
            pose = ArmPose(tuple(float(v) for v in self._x), self._q)  # type: ignore[arg-type]
            return ArmState(self._t_s, pose, tuple(float(v) for v in self._v))  # type: ignore[arg-type]

    def move(self, pose: ArmPose, *, speed_m_s: float = 0.1) -> None:
        """Straight-line move; waits on the clock for the travel time, then holds at ``pose``."""
        if not (math.isfinite(speed_m_s) and 0 < speed_m_s <= self.max_speed_m_s):
            raise DeviceError(f"speed_m_s must be in (0, {self.max_speed_m_s}], got {speed_m_s}")
        with self._lock:
            if self._session is not None:
                raise DeviceError("an impedance session is running; close it (or call stop()) before move()")
            self._advance()
            distance_m = float(np.linalg.norm(np.array(pose.position_m) - self._x))
            t_end = self._t_s + distance_m / speed_m_s
        self._clock.sleep_until(t_end)
        with self._lock:
            self._x = np.array(pose.position_m, dtype=np.float64)
            self._v = np.zeros(3)
            self._q = pose.quaternion_xyzw
            self._t_s = max(self._clock.now_s(), t_end)

    def impedance(self, *, stiffness_n_m: float = 400.0, damping_ratio: float = 1.0) -> _SimImpedanceSession:
        """Start a session holding the present pose (one at a time)."""
        if not (math.isfinite(stiffness_n_m) and stiffness_n_m > 0):
            raise DeviceError(f"stiffness_n_m must be > 0, got {stiffness_n_m}")
        if not (math.isfinite(damping_ratio) and damping_ratio >= 0):
            raise DeviceError(f"damping_ratio must be >= 0, got {damping_ratio}")
        with self._lock:
            if self._session is not None:
                raise DeviceError("an impedance session is already running; close it first")
            self._advance()
            self._stiffness_n_m = stiffness_n_m
            self._damping_n_s_m = 2.0 * damping_ratio * math.sqrt(stiffness_n_m * self.mass_kg)
            here = ArmPose(tuple(float(v) for v in self._x), self._q)  # type: ignore[arg-type]
            self._session = _SimImpedanceSession(self, here)
            return self._session

    def _end_session(self, session: _SimImpedanceSession) -> None:
        with self._lock:
            self._advance()
            session.closed = True
            if self._session is session:
                self._session = None
                self._v = np.zeros(3)

    def stop(self) -> None:
        """End any session and hold the present pose."""
        with self._lock:
            if self._session is not None:
                self._end_session(self._session)


# ------------------------------------------------------------------------------------------
# Franka adapters (untested on hardware)
# ------------------------------------------------------------------------------------------


def _import_optional(module: str, extra_hint: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise DeviceError(f"the {module!r} package is not installed; {extra_hint}") from None


class _FrankyImpedanceSession:
    """Impedance session on franky: each new target replaces the running impedance motion."""

    def __init__(self, arm: FrankyArm, target: ArmPose, stiffness_n_m: float, rot_stiffness: float) -> None:
        self._arm = arm
        self._target = target
        self._stiffness = stiffness_n_m
        self._rot_stiffness = rot_stiffness
        self._send()

    @property
    def target(self) -> ArmPose:
        return self._target

    def _send(self) -> None:
        franky = self._arm._franky
        affine = franky.Affine(list(self._target.position_m), list(self._target.quaternion_xyzw))
        motion = franky.ExponentialImpedanceMotion(
            affine, translational_stiffness=self._stiffness, rotational_stiffness=self._rot_stiffness
        )
        self._arm.robot.move(motion, asynchronous=True)

    def set_target(self, pose: ArmPose) -> None:
        self._target = pose
        self._send()

    def close(self) -> None:
        self._arm.robot.stop()


class FrankyArm:
    """:class:`Arm` on a Franka robot through ``franky`` (extra ``arm``). UNTESTED ON HARDWARE.

    ``host`` is the robot's FCI address; ``dynamics_factor`` scales franky's velocity,
    acceleration and jerk limits (start low: 0.05).
    """

    def __init__(
        self, host: str, *, dynamics_factor: float = 0.05, rotational_stiffness: float = 20.0
    ) -> None:
        self._franky = _import_optional("franky", "install it with `pip install letac[arm]` (franky-panda)")
        self.robot = self._franky.Robot(host)
        self.robot.relative_dynamics_factor = dynamics_factor
        self.rotational_stiffness = rotational_stiffness

    def state(self) -> ArmState:
        cart = self.robot.current_cartesian_state
        ee = cart.pose.end_effector_pose
        position = tuple(float(v) for v in ee.translation)
        quat = tuple(float(v) for v in ee.quaternion)
        velocity = tuple(float(v) for v in cart.velocity.end_effector_twist.linear)
        return ArmState(time.monotonic(), ArmPose(position, quat), velocity)  # type: ignore[arg-type]

    def move(self, pose: ArmPose, *, speed_m_s: float = 0.1) -> None:
        del speed_m_s  # franky scales by relative_dynamics_factor instead
        affine = self._franky.Affine(list(pose.position_m), list(pose.quaternion_xyzw))
        self.robot.move(self._franky.CartesianMotion(affine))

    def impedance(
        self, *, stiffness_n_m: float = 400.0, damping_ratio: float = 1.0
    ) -> _FrankyImpedanceSession:
        del damping_ratio  # franky's impedance motion uses critical damping
        return _FrankyImpedanceSession(self, self.state().pose, stiffness_n_m, self.rotational_stiffness)

    def stop(self) -> None:
        self.robot.stop()


class _PandaPyImpedanceSession:
    def __init__(self, arm: PandaPyArm, target: ArmPose, stiffness_n_m: float, damping_ratio: float) -> None:
        self._arm = arm
        self._target = target
        controllers = _import_optional(
            "panda_py.controllers", "install panda-py matching your robot's firmware"
        )
        impedance = np.diag([stiffness_n_m] * 3 + [arm.rotational_stiffness] * 3)
        self._controller = controllers.CartesianImpedance(impedance=impedance, damping_ratio=damping_ratio)
        arm.panda.start_controller(self._controller)
        self._send()

    @property
    def target(self) -> ArmPose:
        return self._target

    def _send(self) -> None:
        self._controller.set_control(
            np.array(self._target.position_m), np.array(self._target.quaternion_xyzw)
        )

    def set_target(self, pose: ArmPose) -> None:
        self._target = pose
        self._send()

    def close(self) -> None:
        self._arm.panda.stop_controller()


class PandaPyArm:
    """:class:`Arm` on a Franka Panda through ``panda-py``. UNTESTED ON HARDWARE."""

    def __init__(self, host: str, *, rotational_stiffness: float = 20.0) -> None:
        panda_py = _import_optional("panda_py", "install panda-py matching your robot's firmware")
        self.panda = panda_py.Panda(host)
        self.rotational_stiffness = rotational_stiffness

    def state(self) -> ArmState:
        position = tuple(float(v) for v in self.panda.get_position())
        quat = tuple(float(v) for v in self.panda.get_orientation())
        return ArmState(time.monotonic(), ArmPose(position, quat), (0.0, 0.0, 0.0))  # type: ignore[arg-type]

    def move(self, pose: ArmPose, *, speed_m_s: float = 0.1) -> None:
        self.panda.move_to_pose(np.array(pose.position_m), np.array(pose.quaternion_xyzw), speed_factor=0.1)
        del speed_m_s

    def impedance(
        self, *, stiffness_n_m: float = 400.0, damping_ratio: float = 1.0
    ) -> _PandaPyImpedanceSession:
        return _PandaPyImpedanceSession(self, self.state().pose, stiffness_n_m, damping_ratio)

    def stop(self) -> None:
        self.panda.stop_controller()
