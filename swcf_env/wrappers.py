"""Wrappers registered with the environments, and the placeholder of the ids that the
``agents`` package registers."""

from __future__ import annotations

from typing import Any, NoReturn

import gymnasium as gym
from gymnasium.error import NameNotFound
from gymnasium.utils import RecordConstructorArgs


def registered_on_import(env_id: str, module: str, **kwargs: Any) -> NoReturn:
    """Entry point of a placeholder id (:data:`swcf_env.AGENT_ENV_IDS`): raise
    ``NameNotFound`` saying which import registers ``env_id``."""
    raise NameNotFound(
        f"{env_id} is registered by `import {module}` (part of swcf-env, not imported by "
        f"`import swcf_env`): import it before gym.make({env_id!r})"
    )


class EpisodeMetricsInfo(gym.Wrapper, RecordConstructorArgs):
    """Puts the paper's metrics into ``info["episode_metrics"]`` on the last step of an
    episode, whichever wrapper ended it (the env sees its own terminations, but a
    ``TimeLimit`` truncation happens outside it).  Applied by ``gym.make`` through the
    registration's ``additional_wrappers``, outside the time limit."""

    def __init__(self, env: gym.Env) -> None:
        RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Step; on the episode's last step add ``episode_metrics`` if missing."""
        out = self.env.step(action)
        if not (out[2] or out[3]) or "episode_metrics" in out[4]:
            return out
        obs, reward, terminated, truncated, info = out
        info = dict(info)
        info["episode_metrics"] = self.env.unwrapped.episode_metrics()
        return obs, reward, terminated, truncated, info
