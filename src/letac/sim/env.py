"""Gymnasium environment ``letac/TactileGrasp-v0``: grasp an object handed to the gripper.

Observation (a ``Dict`` space): ``tactile`` the GelSight frame (H, W, 3) uint8 and ``gripper``
float32 [width_mm, speed_mm_s, force_n] (the noisy force reading). Action: ``Box(1)`` width
reference in mm, sent to the simulated WSG 50 with ``command_speed_mm_s`` as its speed cap.
Each ``step`` advances the world by 1 / ``control_rate_hz`` seconds. The episode terminates on a
drop or a breakage and is truncated once the arm trajectory has ended and ``settle_s`` passed
(or at ``max_duration_s``). ``sensor_profile`` renders the tactile frames on a real sensor's
profile ("default": the shipped one, the authors' GelSight; a path: one of ``letac sensor
calibrate``), each episode on one of its no-contact recordings, with the profile's gel pad in
the contact mechanics; None (the default) is the synthetic sensor.

Reward (a simple default; override by wrapping): +1 per step while the object is held (in
contact, not dropped, not broken), minus ``force_penalty_per_n`` x the true grip force, and
``failure_reward`` once on a drop or breakage. ``info`` carries the simulator truth
(:class:`letac.sim.world.WorldStatus` as a dict).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from letac.errors import ConfigError
from letac.physics import trajectories
from letac.physics.objects import ObjectSpec, load_catalogue
from letac.sim import register_envs
from letac.sim.world import GraspWorld
from letac.types import WidthCommand

__all__ = ["TactileGraspEnv"]

_TRAJECTORIES: dict[str, Callable[[], trajectories.ArmTrajectory]] = {
    "transport": trajectories.transport,
    "shake": trajectories.shaking,
    "collision": trajectories.collision,
    "hold": trajectories.hold,
}


class TactileGraspEnv(gymnasium.Env[dict[str, Any], NDArray[np.float32]]):
    """One hand-over grasp per episode (see the module docstring for spaces and reward)."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 25}  # noqa: RUF012 (gymnasium API)

    def __init__(
        self,
        object_name: str = "tomato",
        trajectory: str = "transport",
        *,
        objects: dict[str, ObjectSpec] | None = None,
        control_rate_hz: float = 25.0,
        command_speed_mm_s: float | None = 15.0,
        settle_s: float = 2.0,
        max_duration_s: float = 20.0,
        jitter: bool = True,
        force_penalty_per_n: float = 0.02,
        failure_reward: float = -100.0,
        render_mode: str | None = None,
        sensor_profile: str | None = None,
    ) -> None:
        catalogue = objects if objects is not None else load_catalogue()
        if object_name not in catalogue:
            raise ConfigError(f"unknown object {object_name!r}; choose one of {', '.join(sorted(catalogue))}")
        if trajectory not in _TRAJECTORIES:
            raise ConfigError(f"unknown trajectory {trajectory!r}; choose one of {', '.join(_TRAJECTORIES)}")
        if not control_rate_hz > 0.0:
            raise ConfigError(f"control_rate_hz must be > 0, got {control_rate_hz}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.object = catalogue[object_name]
        self.trajectory_name = trajectory
        self.control_rate_hz = float(control_rate_hz)
        self.command_speed_mm_s = command_speed_mm_s
        self.settle_s = settle_s
        self.max_duration_s = max_duration_s
        self.jitter = jitter
        self.force_penalty_per_n = force_penalty_per_n
        self.failure_reward = failure_reward
        self.render_mode = render_mode
        from letac.tactile.render import SimulatedGelSight
        from letac.tactile.render.profile import shared_profile

        self._sensor = SimulatedGelSight(
            profile=shared_profile(sensor_profile) if sensor_profile is not None else None
        )
        h, w = self._sensor.frame_shape
        self.observation_space = spaces.Dict(
            {
                "tactile": spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8),
                "gripper": spaces.Box(
                    low=np.array([0.0, -420.0, -50.0], dtype=np.float32),
                    high=np.array([110.0, 420.0, 200.0], dtype=np.float32),
                    dtype=np.float32,
                ),
            }
        )
        self.action_space = spaces.Box(0.0, 110.0, shape=(1,), dtype=np.float32)
        self.world: GraspWorld | None = None
        self._last_image: NDArray[np.uint8] | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """New hand-over; ``seed`` fixes the hand-over pose, object jitter and sensor noise."""
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        obj = self.object.jittered(np.random.default_rng(episode_seed)) if self.jitter else self.object
        self.world = GraspWorld(
            obj,
            _TRAJECTORIES[self.trajectory_name](),
            renderer=self._sensor.with_recording(episode_seed),
            seed=episode_seed,
        )
        self.world.sensor.with_truth = False
        del options
        return self._observation(), self._info()

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[dict[str, Any], SupportsFloat, bool, bool, dict[str, Any]]:
        """Send the width reference, advance 1 / control_rate_hz s, observe."""
        if self.world is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        w = self.world
        width = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], 0.0, 110.0))
        w.gripper.command(WidthCommand(width, self.command_speed_mm_s))
        w.advance(1.0 / self.control_rate_hz)
        st = w.status
        terminated = st.dropped or st.broken
        start = w.trajectory_start_s
        traj_len = w.trajectory.duration_s if w.trajectory is not None else 0.0
        truncated = (start is not None and w.time_s >= start + traj_len + self.settle_s) or (
            w.time_s >= self.max_duration_s
        )
        if terminated:
            reward = self.failure_reward
        else:
            held = st.in_contact and not st.hand_holding
            reward = (1.0 if held else 0.0) - self.force_penalty_per_n * st.normal_force_n
        return (
            self._observation(),
            float(reward),
            bool(terminated),
            bool(truncated and not terminated),
            self._info(),
        )

    def render(self) -> NDArray[np.uint8] | None:
        """The latest tactile image (``render_mode='rgb_array'``)."""
        if self.render_mode != "rgb_array":
            return None
        return self._last_image

    def _observation(self) -> dict[str, Any]:
        assert self.world is not None
        frame = self.world.sensor.read_frame()
        self._last_image = frame.image
        s = self.world.gripper.read_state()
        return {
            "tactile": frame.image,
            "gripper": np.array([s.width_mm, s.speed_mm_s, s.force_n], dtype=np.float32),
        }

    def _info(self) -> dict[str, Any]:
        assert self.world is not None
        return dataclasses.asdict(self.world.status)


# Importing the module that defines the environment registers it, so
# ``gymnasium.make("letac.sim.env:letac/TactileGrasp-v0")`` works whatever was imported before.
register_envs()
