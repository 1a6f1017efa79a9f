"""Residual agents: a learned, bounded correction on top of a reference controller.

:class:`ResidualActionWrapper` is a ``gymnasium.Wrapper`` (the env stays unaware).  It
holds a reference policy — by default the paper's PID over the crossing sequence,
:class:`agents.policies.PIDPolicy` — and gives the env

    env action = clip(reference action + scale · a, −1, 1)

for the agent's action ``a`` ∈ [−1, 1]⁶ (entries outside are clipped to [−1, 1] first,
as the env would clip them, so the correction never exceeds ``scale``).  Actions are the
env's normalised commands (valve mode: fractions of the 10 V voltage limit), so
``scale = 0.2`` lets the agent move each valve by at most ±2 V around the PID's command.
With ``a = 0`` the episode is the reference policy's, bit for bit.

The reference policy is stateful (stage machine, PID integrators): it is reset on every
``reset()``, rebuilt when the env's declared obstacle height changed since it was built
(an obstacle-height curriculum), and sees every observation the env returns, once.

``observe_reference=True`` appends the reference action for the current observation
(6 entries in [−1, 1]) to the observation; the observation space grows to match.
``observe_profile=False`` drops the terrain-profile entries from the agent's observation;
``observe_feedforward=True`` appends the open-loop policy's valve command (the feedforward
of the same crossing sequence) after it; ``observe_state=False`` leaves only those
commands.

``prior_gain=k`` moves the correction's zero to a fixed blend towards that feedforward:
the env gets ``clip(reference + scale·clip(p + a, −1, 1), −1, 1)`` with the prior
``p = clip(k·(feedforward − reference), −1, 1)``, so the correction stays within ±scale
and ``a = 0`` is the blend (``k = 1/scale``: the feedforward wherever it lies within
±scale of the reference).  ``k = 0`` (default) is the plain residual.

``import agents.residual`` registers :data:`RESIDUAL_ENV_ID` (``SWCF-Residual-v0``,
:func:`make_residual_env` on ``SWCF-v0``), which ``swcf train --env-id SWCF-Residual-v0``
and the shipped ``agents/configs/residual_ppo.yaml`` use.

Two training aids, keywords of :func:`make_residual_env` (not of the base env):

* ``obstacle_heights=[h1, h2, …]`` (m) — :class:`CycleObstacleHeights`: each reset takes
  the next height of the list, so consecutive episodes see every height in turn.
* ``metric_reward={…}`` — :class:`EpisodeMetricReward`: the reward is 0 on every step but
  the last, which pays the episode's score on the paper's metrics
  (:class:`MetricObjective`: success bonus − CoM fluctuation − frame swings).  Meant for
  whole-episode learners (ARS); an evaluation drops both, and a run's
  ``reset_noise_scale`` (:func:`evaluation_kwargs`).

``info`` gains ``reference_action`` (the reference policy's action for the step) and
``env_action`` (what the env was given), both in the env's action units.  The base env
puts ``episode_metrics`` into the last step's ``info`` when it ends the episode itself
(11 s, tip-over); a ``max_episode_steps`` given to ``gym.make`` truncates outside the
wrapper, where :func:`agents.train.gym_make` adds them (``env.unwrapped.episode_metrics()``
otherwise).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from agents.policies import OpenLoopPolicy, PIDPolicy, ServoPolicy, ZeroAction
from swcf_env.actions import check_action

RESIDUAL_ENV_ID = "SWCF-Residual-v0"
"""Registered id of :func:`make_residual_env` (a residual PID agent on ``SWCF-v0``)."""

DEFAULT_SCALE = 0.2
"""Default bound of the correction, in the env's normalised action units (1 = the full
command range; valve mode: 0.2 = ±2 V)."""

WRAPPER_KWARGS: tuple[str, ...] = (
    "base_env_id",
    "residual_scale",
    "observe_reference",
    "observe_profile",
    "observe_feedforward",
    "observe_state",
    "prior_gain",
    "reference_policy",
    "obstacle_heights",
    "metric_reward",
)
"""Keywords of :func:`make_residual_env` that are not the base env's."""

TRAINING_KWARGS: tuple[str, ...] = ("obstacle_heights", "metric_reward", "reset_noise_scale")
"""Env keywords of a run that shape training only (the residual env's height cycle and
metric reward, and the reset noise: a run may train on noise-free episodes); an
evaluation drops them (:func:`evaluation_kwargs`) and runs at the env's default reset
noise, so that its seeds differ."""


def evaluation_kwargs(env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """``env_kwargs`` of a run without its :data:`TRAINING_KWARGS` (height cycle, metric
    reward, reset noise): the env an evaluation builds."""
    return {k: v for k, v in dict(env_kwargs or {}).items() if k not in TRAINING_KWARGS}


@dataclass(frozen=True)
class MetricObjective:
    """Score of one episode on the paper's metrics (:mod:`swcf_env.task`), paid as the
    last step's reward by :class:`EpisodeMetricReward`:

    score = success · success_bonus − com_fluctuation_mm · per_com_mm
            − swing_z_deg · per_swing_z_deg − swing_x_deg · per_swing_x_deg
    """

    success_bonus: float = 1000.0
    """Paid when the episode crossed (its metrics' ``success``); larger than the metric
    terms can differ between episodes (a chassis that does not climb has a small CoM
    fluctuation and pitch swing), so that failing never pays."""
    per_com_mm: float = 1.0
    """× CoM vertical fluctuation, per mm."""
    per_swing_z_deg: float = 5.0
    """× frame swing about Z (pitch, peak to peak), per degree."""
    per_swing_x_deg: float = 5.0
    """× frame swing about X (roll, peak to peak), per degree."""

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            if not (ok and math.isfinite(value) and value >= 0):
                raise ValueError(
                    f"metric_reward[{name!r}] must be a finite number ≥ 0, got {value!r}"
                )
            object.__setattr__(self, name, float(value))

    def score(self, metrics: Mapping[str, Any]) -> float:
        """The score of an episode's ``info["episode_metrics"]``."""
        return (
            self.success_bonus * float(bool(metrics["success"]))
            - self.per_com_mm * float(metrics["com_fluctuation_mm"])
            - self.per_swing_z_deg * float(metrics["swing_z_deg"])
            - self.per_swing_x_deg * float(metrics["swing_x_deg"])
        )


def metric_objective(spec: Mapping[str, Any] | MetricObjective | None) -> MetricObjective:
    """A :class:`MetricObjective` from its keywords (``{}``: the defaults); a ``ValueError``
    naming ``metric_reward`` for an unknown key or a bad value."""
    if isinstance(spec, MetricObjective):
        return spec
    if not isinstance(spec, Mapping):
        raise ValueError(f"metric_reward must be a mapping of MetricObjective fields, got {spec!r}")
    fields = set(MetricObjective.__dataclass_fields__)
    bad = sorted(set(spec) - fields)
    if bad:
        raise ValueError(f"metric_reward keys must be in {sorted(fields)}, got {bad}")
    return MetricObjective(**spec)


class EpisodeMetricReward(gym.Wrapper):
    """Reward 0 on every step but the episode's last, which pays
    :meth:`MetricObjective.score` of its ``info["episode_metrics"]`` (read from the env
    when the info lacks them).  The env's own reward is kept in ``info["env_reward"]``."""

    def __init__(self, env: gym.Env, objective: MetricObjective = MetricObjective()) -> None:
        super().__init__(env)
        self.objective = objective

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """The env's step with the reward replaced (class docstring)."""
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        info = dict(info)
        info["env_reward"] = env_reward
        reward = 0.0
        if terminated or truncated:
            metrics = info.get("episode_metrics") or self.env.unwrapped.episode_metrics()
            reward = self.objective.score(metrics)
        return obs, reward, terminated, truncated, info


def check_heights(heights: Any) -> list[float]:
    """``heights`` (m) as a list of floats; a ``ValueError`` naming ``obstacle_heights``
    unless it is a non-empty sequence of finite numbers > 0."""
    if isinstance(heights, str | bytes) or not isinstance(heights, Sequence) or not heights:
        raise ValueError(
            f"obstacle_heights must be a non-empty list of heights (m), got {heights!r}"
        )
    out = []
    for h in heights:
        ok = isinstance(h, int | float | np.floating) and not isinstance(h, bool)
        if not (ok and math.isfinite(h) and h > 0):
            raise ValueError(f"obstacle_heights entries must be finite heights > 0 (m), got {h!r}")
        out.append(float(h))
    return out


class CycleObstacleHeights(gym.Wrapper):
    """Each episode takes the next step height of ``heights`` (m, in turn, from the first)
    through the env's ``set_obstacle_height`` (which rebuilds the terrain at the reset).

    A reset that follows another with no step between (a VecEnv's auto-reset, then
    ``evaluate_policy``'s own reset) keeps the height: the cycle counts episodes, not resets.
    """

    def __init__(self, env: gym.Env, heights: Sequence[float]) -> None:
        super().__init__(env)
        self.heights = check_heights(heights)
        self._index = -1  # the first reset moves on to heights[0]
        self._stepped = True

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Set the next height (unless no step was taken since the last reset), then reset."""
        if self._stepped:
            self._index = (self._index + 1) % len(self.heights)
        self._stepped = False
        height = self.heights[self._index]
        if height != self.env.get_wrapper_attr("obstacle_height"):
            self.env.get_wrapper_attr("set_obstacle_height")(height)
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env; the next reset moves on to the next height."""
        self._stepped = True
        return self.env.step(action)


REFERENCES: dict[str, tuple[type, dict[str, Any]]] = {
    "pid": (PIDPolicy, {"gains": "paper"}),
    "conventional": (OpenLoopPolicy, {}),
    "servo": (ServoPolicy, {}),
}
"""``reference_policy`` name → (class in :mod:`agents.policies`, keywords besides the env)."""


def check_scale(scale: float, name: str = "scale") -> float:
    """``scale`` (the correction bound, env action units) as a float; a ``ValueError``
    naming the argument ``name`` unless it is a real number in (0, 1]."""
    if isinstance(scale, bool) or not isinstance(scale, int | float | np.floating | np.integer):
        raise ValueError(f"{name} must be a real number in (0, 1], got {scale!r}")
    value = float(scale)
    if not (math.isfinite(value) and 0.0 < value <= 1.0):
        raise ValueError(f"{name} must be in (0, 1] (the correction bound), got {scale!r}")
    return value


class ResidualActionWrapper(gym.Wrapper):
    """Agent action ``a`` ∈ [−1, 1]ⁿ → env action ``clip(reference + scale·a, −1, 1)``.

    :param env: the env the reference policy acts on (for the PID: ``action_mode="valve"``,
        ``frame_skip=10``, :attr:`agents.policies.PIDPolicy.env_kwargs`).
    :param reference: factory ``env -> policy`` with SB3's ``predict`` and a ``reset()``
        (default: ``PIDPolicy(env, gains="paper")``); called with this wrapper's ``env``.
    :param scale: bound of the correction, in (0, 1] (env action units).
    :param observe_reference: append the reference action to the observation.
    :param observe_profile: keep the terrain-profile entries of the observation
        (``observation_layout.profile``); ``False`` drops them from what the agent sees
        (the reference policy still reads the whole observation).
    :param observe_feedforward: append the feedforward valve command of the same crossing
        sequence — the open-loop policy's (:class:`agents.policies.OpenLoopPolicy`, the
        paper's "without PID": reference cylinder speed ÷ nominal no-load speed per volt)
        — to the observation (6 entries in [−1, 1], after the reference action).
    :param observe_state: keep the env's observation; ``False``: the agent sees only the
        reference action and/or the feedforward command (a policy of the two commands).
    :param prior_gain: ``k`` ≥ 0 of the prior ``clip(k·(feedforward − reference), −1, 1)``
        added to the agent's action (module docstring); 0: none.
    """

    def __init__(
        self,
        env: gym.Env,
        reference: Callable[[gym.Env], Any] | None = None,
        scale: float = DEFAULT_SCALE,
        observe_reference: bool = False,
        observe_profile: bool = True,
        observe_feedforward: bool = False,
        observe_state: bool = True,
        prior_gain: float = 0.0,
    ) -> None:
        super().__init__(env)
        self.scale = check_scale(scale)
        self.prior_gain = check_prior_gain(prior_gain)
        for name, flag in (
            ("observe_reference", observe_reference),
            ("observe_profile", observe_profile),
            ("observe_feedforward", observe_feedforward),
            ("observe_state", observe_state),
        ):
            if not isinstance(flag, bool):
                raise ValueError(f"{name} must be True or False, got {flag!r}")
        self.observe_reference = observe_reference
        self.observe_feedforward = observe_feedforward
        box = env.action_space
        if not (isinstance(box, spaces.Box) and np.all(box.low == -1) and np.all(box.high == 1)):
            raise ValueError(f"env.action_space must be a Box in [-1, 1], got {box}")
        self.action_space = spaces.Box(-1.0, 1.0, box.shape, np.float32)
        n = int(np.prod(box.shape))
        obs = env.observation_space
        flat = isinstance(obs, spaces.Box) and len(obs.shape) == 1
        if not (observe_state or observe_reference or observe_feedforward):
            raise ValueError(
                "observe_state=False needs observe_reference or observe_feedforward "
                "(the agent would see nothing)"
            )
        if (
            observe_reference or observe_feedforward or not observe_profile or not observe_state
        ) and not flat:
            raise ValueError(f"observe_reference/observe_profile need a 1-D Box, got {obs}")
        self._keep: np.ndarray | None = None
        """Indices of the env observation the agent sees (``None``: all)."""
        if not observe_state:
            self._keep = np.arange(0)
        elif not observe_profile:
            drop = np.arange(obs.shape[0])[env.get_wrapper_attr("observation_layout").profile]
            self._keep = np.setdiff1d(np.arange(obs.shape[0]), drop)
        if flat:
            keep = self._keep if self._keep is not None else slice(None)
            extra = n * (int(observe_reference) + int(observe_feedforward))
            self.observation_space = spaces.Box(
                np.concatenate([obs.low[keep], -np.ones(extra)]).astype(obs.dtype),
                np.concatenate([obs.high[keep], np.ones(extra)]).astype(obs.dtype),
                dtype=obs.dtype,
            )
        self._factory = reference if reference is not None else reference_factory("pid")
        self.reference = self._factory(env)
        """The reference policy (rebuilt when the obstacle height changes)."""
        self._ff_factory = reference_factory("conventional")
        need_ff = observe_feedforward or self.prior_gain > 0
        self.feedforward = self._ff_factory(env) if need_ff else None
        """The open-loop policy whose command is observed (``observe_feedforward``) or
        blended in (``prior_gain``)."""
        self._built_for = self._declared_height()
        self._reference_action: np.ndarray | None = None
        self._feedforward_action: np.ndarray | None = None

    # ------------------------------------------------------------------ reference
    def _declared_height(self) -> float | None:
        try:
            return float(self.env.get_wrapper_attr("obstacle_height"))
        except AttributeError:
            return None

    def _act_reference(self, obs: np.ndarray) -> np.ndarray:
        """The reference policy's action (float64) for ``obs``; it advances its state."""
        action, _ = self.reference.predict(obs, deterministic=True)
        ref = np.asarray(action, dtype=np.float64).reshape(-1)
        if ref.shape != (int(np.prod(self.action_space.shape)),):
            raise ValueError(
                f"reference policy gave an action of shape {ref.shape}; the env's action "
                f"space has shape {self.action_space.shape}"
            )
        self._reference_action = ref.reshape(self.action_space.shape)
        return self._reference_action

    @property
    def reference_action(self) -> np.ndarray:
        """The reference action for the current observation (env action units)."""
        if self._reference_action is None:
            raise gym.error.ResetNeeded("call reset() before reading reference_action")
        return self._reference_action.copy()

    def _observation(self, obs: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """What the agent sees of ``obs`` (the feedforward policy acts on it here)."""
        parts = [obs if self._keep is None else obs[self._keep]]
        if self.observe_reference:
            parts.append(ref.astype(obs.dtype))
        if self.feedforward is not None:
            ff, _ = self.feedforward.predict(obs, deterministic=True)
            self._feedforward_action = np.asarray(ff, dtype=np.float64).reshape(ref.shape)
            if self.observe_feedforward:
                parts.append(self._feedforward_action.reshape(-1).astype(obs.dtype))
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def prior(self) -> np.ndarray:
        """The prior ``clip(prior_gain·(feedforward − reference), −1, 1)`` for the current
        observation (agent action units; zeros when ``prior_gain`` is 0)."""
        if self._reference_action is None:
            raise gym.error.ResetNeeded("call reset() before reading the prior")
        if self.prior_gain == 0.0 or self._feedforward_action is None:
            return np.zeros_like(self._reference_action)
        diff = self._feedforward_action - self._reference_action
        return np.clip(self.prior_gain * diff, -1.0, 1.0)

    # ------------------------------------------------------------------ gymnasium
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the env and the reference policy (rebuilt if the obstacle height
        changed); the reference acts on the first observation."""
        obs, info = self.env.reset(seed=seed, options=options)
        height = self._declared_height()
        if height != self._built_for:
            self.reference = self._factory(self.env)
            if self.feedforward is not None:
                self.feedforward = self._ff_factory(self.env)
            self._built_for = height
        self.reference.reset()
        if self.feedforward is not None:
            self.feedforward.reset()
        ref = self._act_reference(obs)
        return self._observation(obs, ref), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Env step with ``clip(reference + scale·clip(prior + a, −1, 1), −1, 1)`` (prior
        0 unless ``prior_gain``); the reference then acts on the new observation."""
        if self._reference_action is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        a, _ = check_action(action, self.action_space.shape)  # finite, shape, clipped
        ref = self._reference_action
        if self.prior_gain > 0.0:
            a = np.clip(self.prior() + a, -1.0, 1.0)
        env_action = np.clip(ref + self.scale * a, -1.0, 1.0)
        obs, reward, terminated, truncated, info = self.env.step(env_action)
        info = dict(info)
        info["reference_action"] = ref.copy()
        info["env_action"] = env_action
        ref = self._act_reference(obs)
        return self._observation(obs, ref), reward, terminated, truncated, info


class ZeroResidual(ZeroAction):
    """The residual agent that adds nothing (``a = 0``, SB3's ``predict``): the episode is
    the reference policy's, or with ``prior_gain`` the prior's blend."""


def check_prior_gain(gain: float) -> float:
    """``gain`` as a float; a ``ValueError`` naming ``prior_gain`` unless it is a finite
    real number ≥ 0."""
    ok = isinstance(gain, int | float | np.floating | np.integer) and not isinstance(gain, bool)
    if not (ok and math.isfinite(float(gain)) and float(gain) >= 0.0):
        raise ValueError(f"prior_gain must be a finite number ≥ 0, got {gain!r}")
    return float(gain)


def reference_factory(name: str) -> Callable[[gym.Env], Any]:
    """``env -> policy`` for ``name`` in :data:`REFERENCES` (``"pid"``, ``"conventional"``,
    ``"servo"``)."""
    if name not in REFERENCES:
        raise ValueError(f"reference_policy must be one of {sorted(REFERENCES)}, got {name!r}")
    cls, kwargs = REFERENCES[name]

    def factory(env: gym.Env) -> Any:
        return cls(env, **kwargs)

    factory.__name__ = f"{cls.__name__}_factory"
    return factory


def make_residual_env(
    base_env_id: str = "SWCF-v0",
    *,
    residual_scale: float = DEFAULT_SCALE,
    observe_reference: bool = False,
    observe_profile: bool = True,
    observe_feedforward: bool = False,
    observe_state: bool = True,
    prior_gain: float = 0.0,
    reference_policy: str = "pid",
    obstacle_heights: Sequence[float] | None = None,
    metric_reward: Mapping[str, Any] | None = None,
    **env_kwargs: Any,
) -> gym.Env:
    """``gym.make(base_env_id, **env_kwargs)`` wrapped in :class:`ResidualActionWrapper`.

    The reference policy's ``env_kwargs`` (PID: ``action_mode="valve"``, ``frame_skip=10``)
    are the defaults; one that contradicts them (another ``action_mode``) raises
    ``ValueError`` from the policy, naming it.  The entry point of :data:`RESIDUAL_ENV_ID`.

    :param residual_scale: bound of the correction, in (0, 1] (env action units).
    :param observe_reference: append the reference action to the observation.
    :param observe_profile: keep the terrain profile in the agent's observation.
    :param observe_feedforward: append the open-loop policy's valve command.
    :param observe_state: keep the env's own observation (``False``: only the commands).
    :param prior_gain: blend gain towards the feedforward that ``a = 0`` means (≥ 0; 0:
        the plain residual).
    :param reference_policy: ``"pid"`` (default), ``"conventional"`` or ``"servo"``.
    :param obstacle_heights: step heights (m) the resets cycle through
        (:class:`CycleObstacleHeights`); ``None``: the one ``obstacle_height``.
    :param metric_reward: :class:`MetricObjective` keywords (``{}``: its defaults): the
        reward becomes the episode's score (:class:`EpisodeMetricReward`); ``None``: the
        env's reward.
    :param env_kwargs: ``gym.make`` keywords of the base env (``obstacle_height`` in m, …).
    """
    check_scale(residual_scale, "residual_scale")
    check_prior_gain(prior_gain)
    factory = reference_factory(reference_policy)
    objective = metric_objective(metric_reward) if metric_reward is not None else None
    cls = REFERENCES[reference_policy][0]
    if obstacle_heights is not None:
        env_kwargs = {**env_kwargs, "obstacle_height": check_heights(obstacle_heights)[0]}
    env = gym.make(base_env_id, **{**cls.env_kwargs, **env_kwargs})
    try:
        if obstacle_heights is not None:
            env = CycleObstacleHeights(env, obstacle_heights)
        wrapped: gym.Env = ResidualActionWrapper(
            env,
            factory,
            scale=residual_scale,
            observe_reference=observe_reference,
            observe_profile=observe_profile,
            observe_feedforward=observe_feedforward,
            observe_state=observe_state,
            prior_gain=prior_gain,
        )
        if objective is not None:
            wrapped = EpisodeMetricReward(wrapped, objective)
        return wrapped
    except Exception:
        env.close()
        raise


def register_residual_env() -> None:
    """Register :data:`RESIDUAL_ENV_ID` with Gymnasium (idempotent; it replaces the
    placeholder ``import swcf_env`` registers); done on import."""
    from gymnasium.envs.registration import register, registry

    from swcf_env import PLACEHOLDER_ENTRY_POINT

    spec = registry.get(RESIDUAL_ENV_ID)
    if spec is not None and spec.entry_point == PLACEHOLDER_ENTRY_POINT:
        del registry[RESIDUAL_ENV_ID]
    if RESIDUAL_ENV_ID not in registry:
        register(
            id=RESIDUAL_ENV_ID,
            entry_point="agents.residual:make_residual_env",
            max_episode_steps=None,  # the base env truncates at 11 s itself
            disable_env_checker=True,  # as the base ids (swcf_env.register_envs)
        )


register_residual_env()
