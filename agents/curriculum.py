"""Obstacle-height curriculum: raise the step as the agent learns to cross it.

:class:`ObstacleHeightCurriculum` is an SB3 callback. It keeps the success flags
(``info["is_success"]`` at episode end) of the last ``window`` training episodes;
when their mean reaches ``success_threshold`` (and at least ``min_episodes`` have
finished at the current level) it moves every training env to the next height of
``heights`` with ``vec_env.env_method("set_obstacle_height", h)``.

The change takes effect at each env's next ``reset()`` (the env's contract for
``set_obstacle_height``), so after a promotion the first finished episode of each
env — begun at the old height — is not counted. Envs without that method get
``set_attr("obstacle_height", h)`` instead, with a warning: that only helps an env
that reads the attribute at reset.

It is configured through rl_zoo3's ``callback`` key, so ``swcf train`` and
``python -m rl_zoo3.train`` both run it::

    callback:
      - agents.curriculum.ObstacleHeightCurriculum:
          heights: [0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40, 0.45]
          success_threshold: 0.7
          window: 50

With ``replay_fraction`` > 0, each training episode after the first level runs with
that probability at an earlier level (uniform among those ≥ ``replay_from``) instead of
the current one, so a policy trained up the curriculum keeps the lower heights; only
episodes at the current height count towards promotion.

Logged each rollout: ``curriculum/obstacle_height_m``, ``curriculum/level``,
``curriculum/success_rate`` (rolling, at the current level).
"""

from __future__ import annotations

import math
import warnings
from collections import deque
from collections.abc import Sequence

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

SETTER = "set_obstacle_height"
"""Env method the curriculum calls: ``set_obstacle_height(height_m: float) -> None``."""


class ObstacleHeightCurriculum(BaseCallback):
    """Step through ``heights`` (m) as the rolling training success rate rises.

    :param heights: obstacle heights in m, strictly increasing; training starts at
        ``heights[start_level]``.
    :param success_threshold: rolling success rate (0–1) that promotes to the next level.
    :param window: number of most recent episodes in the rolling rate.
    :param min_episodes: episodes at a level before promotion (default ``window``).
    :param start_level: index into ``heights`` to start from (e.g. when resuming).
    :param replay_fraction: probability (0–1) that an episode replays an earlier level.
    :param replay_from: lowest height (m) replayed (default ``heights[0]``).
    :param seed: seed of the replay draws.
    """

    def __init__(
        self,
        heights: Sequence[float],
        success_threshold: float = 0.7,
        window: int = 50,
        min_episodes: int | None = None,
        start_level: int = 0,
        replay_fraction: float = 0.0,
        replay_from: float | None = None,
        seed: int = 0,
        verbose: int = 1,
    ) -> None:
        super().__init__(verbose)
        hs = [float(h) for h in heights]
        if not hs:
            raise ValueError("heights must not be empty")
        if any(not math.isfinite(h) or h <= 0 for h in hs):
            raise ValueError(f"heights must be finite and > 0 m, got {hs}")
        if any(b <= a for a, b in zip(hs, hs[1:], strict=False)):
            raise ValueError(f"heights must be strictly increasing, got {hs}")
        if not 0.0 < success_threshold <= 1.0:
            raise ValueError(f"success_threshold must be in (0, 1], got {success_threshold}")
        if window < 1:
            raise ValueError(f"window must be ≥ 1, got {window}")
        if not 0 <= start_level < len(hs):
            raise ValueError(f"start_level must be in [0, {len(hs) - 1}], got {start_level}")
        if not 0.0 <= replay_fraction <= 1.0:
            raise ValueError(f"replay_fraction must be in [0, 1], got {replay_fraction}")
        if replay_from is not None and not math.isfinite(replay_from):
            raise ValueError(f"replay_from must be a finite height (m), got {replay_from}")
        self.heights = hs
        self.replay_fraction = float(replay_fraction)
        self.replay_from = hs[0] if replay_from is None else float(replay_from)
        self._rng = np.random.default_rng(seed)
        self.success_threshold = float(success_threshold)
        self.window = int(window)
        self.min_episodes = int(min_episodes) if min_episodes is not None else self.window
        if self.min_episodes < 1:
            raise ValueError(f"min_episodes must be ≥ 1, got {min_episodes}")
        self.level = int(start_level)
        self.successes: deque[bool] = deque(maxlen=self.window)
        self.episodes_at_level = 0
        self.history: list[tuple[int, float]] = []
        """(num_timesteps, height_m) each time the height was set."""
        self._warned = False
        self._running: list[float | None] = []
        """Height (m) of each env's running episode (None: set before training)."""
        self._next: list[float] = []
        """Height (m) each env's next reset takes."""

    @property
    def height(self) -> float:
        """Current obstacle height, m."""
        return self.heights[self.level]

    @property
    def success_rate(self) -> float:
        """Rolling success rate at the current level (nan before the first episode)."""
        return float(np.mean(self.successes)) if self.successes else float("nan")

    def _draw(self) -> float:
        """The next episode's height: the current level's, or a replayed earlier one."""
        earlier = [h for h in self.heights[: self.level] if h >= self.replay_from]
        if earlier and self.replay_fraction > 0 and self._rng.random() < self.replay_fraction:
            return earlier[int(self._rng.integers(len(earlier)))]
        return self.height

    def _send(self, height: float, indices: list[int]) -> None:
        env = self.training_env
        if env.has_attr(SETTER):
            env.env_method(SETTER, height, indices=indices)
        else:
            if not self._warned:
                warnings.warn(
                    f"env has no {SETTER}(); falling back to set_attr('obstacle_height', h), "
                    "which only works if the env reads the attribute at reset",
                    RuntimeWarning,
                    stacklevel=3,
                )
                self._warned = True
            env.set_attr("obstacle_height", height, indices=indices)

    def _set_height(self) -> None:
        """Draw every env's next height (after a level change) and send it."""
        self._next = [self._draw() for _ in range(self.training_env.num_envs)]
        for height in sorted(set(self._next)):
            self._send(height, [i for i, h in enumerate(self._next) if h == height])
        self.history.append((int(self.num_timesteps), self.height))
        if self.verbose:
            print(f"curriculum: obstacle height {self.height:.3f} m at {self.num_timesteps} steps")

    def _on_training_start(self) -> None:
        # SB3 reset the envs before this call: their first episodes use the old height.
        self._running = [None] * self.training_env.num_envs
        self._set_height()

    def _on_step(self) -> bool:
        dones = self.locals.get("dones")
        infos = self.locals.get("infos")
        if dones is None or infos is None:
            return True
        for i, (done, info) in enumerate(zip(dones, infos, strict=True)):
            if not done:
                continue
            finished = self._running[i]
            # the auto-reset began the next episode at the height sent last
            self._running[i] = self._next[i]
            following = self._draw()
            if following != self._next[i]:
                self._next[i] = following
                self._send(following, [i])
            if finished != self.height:  # begun at another level (or before training)
                continue
            self.successes.append(bool(info.get("is_success", False)))
            self.episodes_at_level += 1
        if (
            self.level < len(self.heights) - 1
            and self.episodes_at_level >= self.min_episodes
            and len(self.successes) > 0
            and self.success_rate >= self.success_threshold
        ):
            self.level += 1
            self.successes.clear()
            self.episodes_at_level = 0
            self._set_height()
        return True

    def _on_rollout_end(self) -> None:
        self.logger.record("curriculum/obstacle_height_m", self.height)
        self.logger.record("curriculum/level", self.level)
        if self.successes:
            self.logger.record("curriculum/success_rate", self.success_rate)
