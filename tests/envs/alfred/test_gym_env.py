"""The gymnasium wrapper passes gymnasium's checker; registration is idempotent."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

from slhsp.envs.alfred import gym_env


def test_registration_is_idempotent_and_needs_no_environment() -> None:
    gym_env.register()
    gym_env.register()
    assert gym_env.ENV_ID in gymnasium.registry


def test_passes_the_env_checker(toy_root: Path) -> None:
    env = gymnasium.make(gym_env.ENV_ID, split="train", alfred_root=toy_root, render_mode="ansi")
    check_env(env.unwrapped, skip_render_check=False)
    observation, info = env.reset(seed=0)
    assert env.observation_space.contains(observation) and info["goal"]
    _, reward, terminated, truncated, info = env.step(np.array([0, 0]))
    assert reward == 0.0 and not terminated and not truncated and info["success"]
    assert "you see" in env.render()
