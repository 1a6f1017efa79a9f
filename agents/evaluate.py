"""One evaluation path for trained SB3 models and the reference policies.

Anything with SB3's ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (action, state)`` is a policy here: a trained model, a
:class:`LoadedModel` (model + frozen VecNormalize statistics), ``agents.PIDPolicy``,
``agents.OpenLoopPolicy``. Policies that need the env they act on are passed as
a *factory* — any callable ``factory(env) -> policy`` without a ``predict``
attribute (e.g. the class ``PIDPolicy`` itself) — and built on the evaluation env.

Observations are passed batched, shape ``(1, obs_dim)``, with
``episode_start`` an array of shape ``(1,)`` — exactly what SB3's own
``evaluate_policy`` gives a model on a one-env VecEnv. Episode ``i`` resets with
seed ``seed + i``.

:func:`evaluate_policy_episodes` returns::

    {"episodes": [{"seed", "return", "length", "terminated", "truncated", "failure",
                   "success", "com_fluctuation_mm", "swing_x_deg", "swing_z_deg",
                   "response_time_s", "peak_wheel_force_n": {"front", "middle", "rear"},
                   "crossing_time_s", "duration_s", "airborne_fraction"}, ...],
     "aggregate": {"n_episodes", "n_success", "n_with_metrics", "success_rate",
                   "com_fluctuation_mm", "swing_x_deg", "swing_z_deg", "response_time_s",
                   "crossing_time_s", "duration_s", "airborne_fraction",
                   "peak_wheel_force_n": {...},
                   "return_mean", "return_std", "length_mean"}}

Metric units: mm, deg, s, N. Aggregates are nan-aware means over episodes
(``crossing_time_s`` is ``nan`` in episodes without success, so its mean is over the
successful ones). Envs without ``episode_metrics`` (any Gymnasium Box env) get
``nan`` metrics and ``success = info["is_success"]`` (False when absent).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecNormalize

from agents.run_folder import (  # noqa: F401 - LoadedModel, load_model: re-exported
    MODEL_FILE,
    LoadedModel,
    frozen_vecnormalize,
    load_model,
    one_line,
    quote,
)
from agents.train import _import_env_package

SCALAR_METRICS = (
    "com_fluctuation_mm",
    "swing_x_deg",
    "swing_z_deg",
    "response_time_s",
    "crossing_time_s",
    "duration_s",
    "airborne_fraction",
)
"""Per-episode scalar metrics (mm, deg, deg, s, s, s, 1) from ``info["episode_metrics"]``."""
WHEEL_PAIRS = ("front", "middle", "rear")
"""Keys of ``peak_wheel_force_n`` (N)."""

REFERENCE_POLICIES: dict[str, tuple[str, dict[str, Any]]] = {
    "pid": ("PIDPolicy", {"gains": "paper"}),
    "pid_capped": ("CappedPIDPolicy", {}),
    "conventional": ("OpenLoopPolicy", {}),
    "servo": ("ServoPolicy", {}),
}
"""``--policy`` name → (class in ``agents.policies``, constructor kwargs besides env)."""
DEFAULT_REFERENCE_ENV_KWARGS: dict[str, dict[str, Any]] = {
    "pid": {"action_mode": "valve"},
    "pid_capped": {"action_mode": "valve"},
    "conventional": {"action_mode": "valve"},
    "servo": {},
}
"""Env kwargs a reference policy needs, unless its class has an ``env_kwargs`` attribute."""

Policy = Any
"""An object with SB3's ``predict`` or a factory ``f(env) -> such an object``."""


# --------------------------------------------------------------------------- loading
# load_model and LoadedModel live in agents.run_folder (the one module that reads run
# folders) and are importable from here as before.


def reference_policy_class(name: str) -> type:
    """``agents.policies.PIDPolicy`` / ``OpenLoopPolicy`` / ``ServoPolicy``, imported lazily.

    :raises RuntimeError: when ``agents.policies`` is not available yet.
    """
    if name not in REFERENCE_POLICIES:
        raise ValueError(f"unknown reference policy {name!r}; choose {sorted(REFERENCE_POLICIES)}")
    try:
        mod = importlib.import_module("agents.policies")
    except ModuleNotFoundError as exc:
        if exc.name in ("agents.policies", "agents"):
            raise RuntimeError(
                "reference policies need agents/policies.py (agents.PIDPolicy, "
                "agents.OpenLoopPolicy), which is not installed in this checkout"
            ) from exc
        raise
    cls_name = REFERENCE_POLICIES[name][0]
    cls = getattr(mod, cls_name, None)
    if cls is None:
        raise RuntimeError(f"agents.policies has no {cls_name}")
    return cls


def reference_policy_env_kwargs(name: str) -> dict[str, Any]:
    """The env kwargs reference policy ``name`` runs under (e.g. PID: valve mode)."""
    cls = reference_policy_class(name)
    kw = getattr(cls, "env_kwargs", None)
    return dict(kw) if isinstance(kw, Mapping) else dict(DEFAULT_REFERENCE_ENV_KWARGS[name])


def reference_policy_factory(name: str) -> Callable[[gym.Env], Any]:
    """``env -> PIDPolicy(env, gains="paper")`` / ``OpenLoopPolicy(env)`` / ``ServoPolicy(env)``."""
    cls = reference_policy_class(name)
    kwargs = REFERENCE_POLICIES[name][1]

    def factory(env: gym.Env) -> Any:
        return cls(env, **kwargs)

    factory.__name__ = f"{cls.__name__}_factory"
    return factory


# --------------------------------------------------------------------------- rollouts
def _resolve_policy(policy: Policy, env: gym.Env) -> Any:
    if hasattr(policy, "predict") and not isinstance(policy, type):
        return policy  # an instance; a class is a factory env -> policy
    if callable(policy):
        built = policy(env)
        if not hasattr(built, "predict"):
            raise TypeError(f"policy factory {policy!r} returned {built!r} without predict()")
        return built
    raise TypeError(f"policy must have predict() or be a factory env -> policy, got {policy!r}")


def _make_env(env_id: str, env_kwargs: Mapping[str, Any] | None) -> gym.Env:
    _import_env_package(env_id)
    kwargs = dict(env_kwargs or {})  # SWCF envs truncate at 11 s whatever frame_skip is
    try:
        env = gym.make(env_id, **kwargs)
    except TypeError as exc:  # a keyword the env does not take, or of the wrong type
        raise ValueError(f"{env_id} with {quote(kwargs)}: {one_line(exc, 300)}") from exc
    if not isinstance(env.action_space, spaces.Box):
        env.close()
        raise TypeError(f"{env_id}: only Box action spaces are supported, got {env.action_space}")
    return env


@dataclass
class _Step:
    obs: np.ndarray
    action: np.ndarray | None
    reward: float
    info: dict[str, Any]
    terminated: bool
    truncated: bool


def _episode(
    env: gym.Env,
    policy: Any,
    vn: VecNormalize | None,
    seed: int,
    deterministic: bool,
) -> Iterator[_Step]:
    """Yield the reset (action None) and every step of one seeded episode."""
    if not deterministic:
        import torch

        torch.manual_seed(seed)
    obs, info = env.reset(seed=seed)
    yield _Step(obs, None, 0.0, info, False, False)
    state = None
    start = np.ones(1, dtype=bool)
    while True:
        o = np.asarray(obs)[None]
        if vn is not None:
            o = vn.normalize_obs(o)
        action, state = policy.predict(
            o, state=state, episode_start=start, deterministic=deterministic
        )
        start = np.zeros(1, dtype=bool)
        act = np.asarray(action, dtype=np.float64).reshape(env.action_space.shape)
        obs, reward, terminated, truncated, info = env.step(act)
        yield _Step(obs, act, float(reward), info, bool(terminated), bool(truncated))
        if terminated or truncated:
            return


def _episode_metrics(env: gym.Env, info: Mapping[str, Any]) -> dict[str, Any] | None:
    if "episode_metrics" in info:
        return dict(info["episode_metrics"])
    fn = getattr(env.unwrapped, "episode_metrics", None)
    if callable(fn):  # e.g. truncated by a TimeLimit shorter than the env's own
        try:
            return dict(fn())
        except RuntimeError:
            return None
    return None


def _episode_record(
    seed: int, ret: float, length: int, last: _Step, metrics: Mapping[str, Any] | None
) -> dict[str, Any]:
    rec: dict[str, Any] = {
        "seed": seed,
        "return": ret,
        "length": length,
        "terminated": last.terminated,
        "truncated": last.truncated,
        "failure": last.info.get("failure"),
    }
    if metrics is not None:
        rec["success"] = bool(metrics.get("success", False))
        for k in SCALAR_METRICS:
            rec[k] = float(metrics.get(k, math.nan))
        peaks = metrics.get("peak_wheel_force_n") or {}
        rec["peak_wheel_force_n"] = {p: float(peaks.get(p, math.nan)) for p in WHEEL_PAIRS}
    else:
        rec["success"] = bool(last.info.get("is_success", False))
        rec.update(dict.fromkeys(SCALAR_METRICS, math.nan))
        rec["peak_wheel_force_n"] = dict.fromkeys(WHEEL_PAIRS, math.nan)
    rec["has_metrics"] = metrics is not None
    return rec


def _nanmean(values: list[float]) -> float:
    arr = np.asarray(values, dtype=float)
    arr = arr[np.isfinite(arr)]
    return float(arr.mean()) if arr.size else math.nan


def aggregate_episodes(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Nan-aware means over per-episode records (see the module docstring for keys)."""
    n = len(episodes)
    returns = np.asarray([e["return"] for e in episodes], dtype=float)
    agg: dict[str, Any] = {
        "n_episodes": n,
        "n_success": int(sum(bool(e["success"]) for e in episodes)),
        "n_with_metrics": int(sum(bool(e.get("has_metrics")) for e in episodes)),
    }
    agg["success_rate"] = agg["n_success"] / n if n else math.nan
    for k in SCALAR_METRICS:
        agg[k] = _nanmean([e[k] for e in episodes])
    agg["peak_wheel_force_n"] = {
        p: _nanmean([e["peak_wheel_force_n"][p] for e in episodes]) for p in WHEEL_PAIRS
    }
    agg["return_mean"] = float(returns.mean()) if n else math.nan
    agg["return_std"] = float(returns.std()) if n else math.nan
    agg["length_mean"] = float(np.mean([e["length"] for e in episodes])) if n else math.nan
    return agg


def _policy_and_vn(
    policy: Policy, env: gym.Env, vecnormalize_path: str | Path | None
) -> tuple[Any, VecNormalize | None]:
    pol = _resolve_policy(policy, env)
    if isinstance(pol, LoadedModel):
        _check_spaces(pol, env)
    vn = None
    if vecnormalize_path is not None:
        if isinstance(pol, LoadedModel) and pol.vecnormalize is not None:
            raise ValueError("LoadedModel already normalises; do not pass vecnormalize_path too")
        vn = frozen_vecnormalize(vecnormalize_path, env.observation_space, env.action_space)
    return pol, vn


def _check_spaces(loaded: LoadedModel, env: gym.Env) -> None:
    """A model acts only on an env with its own observation and action shapes."""
    spec = getattr(env, "spec", None)
    name = spec.id if spec is not None else type(env.unwrapped).__name__
    for what, mine, theirs in (
        ("observation", loaded.model.observation_space, env.observation_space),
        ("action", loaded.model.action_space, env.action_space),
    ):
        if mine.shape != theirs.shape:
            raise ValueError(
                f"the {loaded.algo} model of {loaded.env_id} takes {what}s of shape "
                f"{mine.shape}; {name} has {theirs.shape}"
            )


def evaluate_policy_episodes(
    policy: Policy,
    env_id: str = "SWCF-v0",
    env_kwargs: Mapping[str, Any] | None = None,
    episodes: int = 10,
    seed: int = 0,
    deterministic: bool = True,
    vecnormalize_path: str | Path | None = None,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` seeded episodes (seed ``seed + i``) and collect the paper's metrics.

    :param policy: an object with SB3's ``predict`` or a factory ``env -> policy``.
    :param env_kwargs: ``gym.make`` kwargs (``obstacle_height`` in m, ``max_episode_steps``...).
    :param vecnormalize_path: frozen observation statistics for a bare SB3 model
        (a :class:`LoadedModel` carries its own).
    :param on_episode: called with each episode's record as it ends (progress bars).
    :returns: ``{"episodes": [...], "aggregate": {...}}`` (module docstring).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be ≥ 1, got {episodes}")
    env = _make_env(env_id, env_kwargs)
    try:
        pol, vn = _policy_and_vn(policy, env, vecnormalize_path)
        records = []
        for i in range(episodes):
            s = seed + i
            ret, length, last = 0.0, 0, None
            for step in _episode(env, pol, vn, s, deterministic):
                if step.action is not None:
                    ret += step.reward
                    length += 1
                last = step
            assert last is not None
            records.append(_episode_record(s, ret, length, last, _episode_metrics(env, last.info)))
            if on_episode is not None:
                on_episode(records[-1])
    finally:
        env.close()
    return {"episodes": records, "aggregate": aggregate_episodes(records)}


TRACE_KEYS = ("com_position_m", "frame_rpy_rad", "wheel_normal_force_n")
"""Per-step ``info`` entries :func:`rollout_traces` collects (m, rad, N)."""


def rollout_traces(
    policy: Policy,
    env_id: str = "SWCF-v0",
    env_kwargs: Mapping[str, Any] | None = None,
    seed: int = 0,
    deterministic: bool = True,
    vecnormalize_path: str | Path | None = None,
) -> dict[str, Any]:
    """One episode's time series for plots.

    :returns: ``time_s`` (T+1,) from the reset (t = k · env dt, s);
        ``com_position_m`` (T+1, 3), ``frame_rpy_rad`` (T+1, 3),
        ``wheel_normal_force_n`` (T+1, 6) where the env's ``info`` has them;
        ``action`` (T, act_dim), ``reward`` (T,), ``episode`` (the per-episode record).
    """
    env = _make_env(env_id, env_kwargs)
    try:
        pol, vn = _policy_and_vn(policy, env, vecnormalize_path)
        dt = float(getattr(env.unwrapped, "dt", 1.0))
        series: dict[str, list[Any]] = {k: [] for k in TRACE_KEYS}
        actions, rewards = [], []
        ret, last = 0.0, None
        for step in _episode(env, pol, vn, seed, deterministic):
            for k in TRACE_KEYS:
                if k in step.info:
                    series[k].append(np.asarray(step.info[k], dtype=float))
            if step.action is not None:
                actions.append(step.action)
                rewards.append(step.reward)
                ret += step.reward
            last = step
        assert last is not None
        out: dict[str, Any] = {"time_s": dt * np.arange(len(rewards) + 1)}
        for k, v in series.items():
            if len(v) == len(rewards) + 1:
                out[k] = np.asarray(v)
        out["action"] = np.asarray(actions)
        out["reward"] = np.asarray(rewards)
        out["episode"] = _episode_record(
            seed, ret, len(rewards), last, _episode_metrics(env, last.info)
        )
    finally:
        env.close()
    return out


# --------------------------------------------------------------------------- output
def to_jsonable(obj: Any) -> Any:
    """numpy → Python, ``nan``/``inf`` → ``None`` (strict JSON)."""
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating | float):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _fmt(v: Any, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def format_table(result: Mapping[str, Any]) -> str:
    """A plain-text table: one row per episode and a mean row."""
    cols = [
        ("seed", "seed"),
        ("success", "success"),
        ("return", "return"),
        ("com_fluctuation_mm", "CoM mm"),
        ("swing_x_deg", "swing X°"),
        ("swing_z_deg", "swing Z°"),
        ("response_time_s", "resp s"),
        ("crossing_time_s", "cross s"),
        ("front", "F front N"),
        ("middle", "F mid N"),
        ("rear", "F rear N"),
    ]

    def row(rec: Mapping[str, Any]) -> list[str]:
        out = []
        for key, _ in cols:
            v = rec["peak_wheel_force_n"][key] if key in WHEEL_PAIRS else rec.get(key)
            out.append(_fmt(v, 0 if key in WHEEL_PAIRS else 2))
        return out

    rows = [row(e) for e in result["episodes"]]
    agg = dict(result["aggregate"])
    agg_row = row({**agg, "seed": "mean", "success": None, "return": agg["return_mean"]})
    agg_row[1] = f"{agg['success_rate']:.0%}"
    header = [h for _, h in cols]
    table = [header, *rows, agg_row]
    widths = [max(len(r[i]) for r in table) for i in range(len(header))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in table]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.insert(len(lines) - 1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
