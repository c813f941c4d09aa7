"""The Gymnasium environment: registration, spaces, determinism, termination on failure."""

from __future__ import annotations

import gymnasium
import numpy as np

from letac.sim import ENV_ID, register_envs


def test_make_by_module_prefix_and_spaces() -> None:
    env = gymnasium.make(f"letac.sim.env:{ENV_ID}", object_name="egg")
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert obs["tactile"].shape == (240, 320, 3) and obs["tactile"].dtype == np.uint8
    assert info["hand_holding"] is True
    obs, reward, _terminated, _truncated, info = env.step(np.array([30.0], dtype=np.float32))
    assert env.observation_space.contains(obs) and isinstance(reward, float)
    env.close()


def test_same_seed_same_rollout_and_breakage_terminates() -> None:
    register_envs()

    def rollout(seed: int) -> list[float]:
        env = gymnasium.make(ENV_ID, object_name="egg", trajectory="hold")
        env.reset(seed=seed)
        out = []
        for _ in range(40):
            obs, reward, terminated, _truncated, info = env.step(np.array([32.0], dtype=np.float32))
            out.append(float(obs["gripper"][2]))
            if terminated:
                assert info["broken"] and reward < 0
                break
        env.close()
        return out

    a, b = rollout(5), rollout(5)
    assert a == b
    assert len(a) < 40  # squeezing an egg 12 mm (fingers included) cracks it: terminated


def test_env_checker_passes() -> None:
    from gymnasium.utils.env_checker import check_env

    from letac.sim.env import TactileGraspEnv

    check_env(TactileGraspEnv(object_name="tomato", trajectory="hold"), skip_render_check=True)


def test_env_on_the_shipped_sensor_profile() -> None:
    """``sensor_profile="default"``: the authors' 224 x 224 frames (a no-contact observation is
    one of the profile's recorded frames) and the profile's domed pad in the world's mechanics."""
    from gymnasium.utils.env_checker import check_env

    from letac.sim.env import TactileGraspEnv
    from letac.tactile.render import load_profile

    env = TactileGraspEnv(object_name="tomato", trajectory="hold", sensor_profile="default")
    obs, _info = env.reset(seed=3)
    assert obs["tactile"].shape == (224, 224, 3)
    profile, bank = load_profile(None)
    assert any(np.array_equal(obs["tactile"], frame) for frame in bank.frames)
    assert env.world is not None and env.world.gel.dome_radius_mm == profile.gel_dome_radius_mm
    check_env(
        TactileGraspEnv(object_name="tomato", trajectory="hold", sensor_profile="default"),
        skip_render_check=True,
    )
