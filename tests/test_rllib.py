"""agents.rllib: RLlib PPO on SWCF-v0 (optional ``rllib`` extra).

Every test here is marked ``rllib``: ``make test-rllib`` (``.ci/run`` stage 6) runs them in a
venv with the extra; the default run deselects them without importing ray, and a run of the
marker without ray skips them.
"""

from __future__ import annotations

import math

import gymnasium as gym
import pytest

import swcf_env  # noqa: F401
from agents.rllib import ENV_NAME, ppo_config, register, train

pytestmark = pytest.mark.rllib


@pytest.fixture(autouse=True)
def _needs_ray() -> None:
    pytest.importorskip("ray.rllib")


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"num_env_runners": -1}, "num_env_runners"),
        ({"num_env_runners": 1.5}, "num_env_runners"),
        ({"num_env_runners": True}, "num_env_runners"),
        ({"num_envs_per_env_runner": 0}, "num_envs_per_env_runner"),
        ({"rollout_fragment_length": 0}, "rollout_fragment_length"),
        ({"rollout_fragment_length": "full"}, "rollout_fragment_length"),
        ({"train_batch_size": 0}, "train_batch_size"),
        ({"train_batch_size": 128, "minibatch_size": 256}, "minibatch_size"),
        ({"num_epochs": 0}, "num_epochs"),
        ({"lr": 0.0}, "lr"),
        ({"lr": math.inf}, "lr"),
        ({"gamma": 1.5}, "gamma"),
        ({"gamma": 0.0}, "gamma"),
        ({"seed": -1}, "seed"),
        ({"env_config": [("physics_timestep", 0.002)]}, "env_config"),
    ],
)
def test_ppo_config_rejects_bad_arguments(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=rf"^{name} must be "):
        ppo_config(**kwargs)


def test_ppo_config_sets_fields() -> None:
    cfg = ppo_config(
        {"physics_timestep": 0.002},
        num_env_runners=3,
        rollout_fragment_length="auto",
        train_batch_size=512,
        minibatch_size=128,
        num_epochs=2,
        lr=1e-3,
        gamma=0.95,
        seed=7,
    )
    assert cfg.env == ENV_NAME
    assert dict(cfg.env_config) == {"physics_timestep": 0.002}
    assert cfg.num_env_runners == 3
    assert cfg.train_batch_size_per_learner == 512
    assert cfg.minibatch_size == 128
    assert cfg.num_epochs == 2
    assert cfg.lr == 1e-3
    assert cfg.gamma == 0.95
    assert cfg.seed == 7
    assert cfg.framework_str == "torch"


def test_train_one_iteration() -> None:
    from ray.rllib.env.env_context import EnvContext
    from ray.tune.registry import ENV_CREATOR, _global_registry

    rows = train(
        1,
        num_env_runners=1,
        train_batch_size=256,
        minibatch_size=64,
        num_epochs=1,
        rollout_fragment_length=256,
    )
    assert len(rows) == 1
    row = rows[0]
    assert row["iteration"] == 1
    assert row["env_steps_sampled"] >= 256
    assert row["wall_s"] > 0.0
    assert isinstance(row["episode_return_mean"], float)  # nan: no 550-step episode ended yet

    # the creator RLlib's env runners look up builds SWCF-v0, env_config passed through
    register()
    creator = _global_registry.get(ENV_CREATOR, ENV_NAME)
    env = creator(EnvContext({"physics_timestep": 0.002}, worker_index=1))
    reference = gym.make("SWCF-v0")
    try:
        assert env.observation_space.shape == reference.observation_space.shape
        assert env.unwrapped.physics_timestep == 0.002
    finally:
        env.close()
        reference.close()
