"""Train SB3 agents (PPO, SAC, TD3; ARS from sb3-contrib) from rl_zoo3-format YAML configs.

One YAML file per algorithm, keyed by env id, exactly as rl_zoo3 reads it::

    SWCF-v0:
      n_timesteps: !!float 1e6
      policy: MlpPolicy
      n_envs: 8
      normalize: "{'norm_obs': True, 'norm_reward': True}"
      policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.Tanh)"
      env_kwargs: {obstacle_height: 0.30}
      learning_rate: !!float 3e-4      # any keyword of the algorithm's constructor
      callback:                         # optional, instantiated by rl_zoo3 too
        - agents.curriculum.ObstacleHeightCurriculum: {heights: [0.10, 0.20, 0.30]}

:func:`load_config` validates the block (unknown keys raise ``ValueError`` naming the
key and the allowed set) and turns the strings into objects without ``eval``:
``policy_kwargs`` goes through :func:`parse_python_expr`, a small AST interpreter
that knows literals, ``dict(...)`` and a whitelist of names (``nn.ReLU``, ...).

:func:`train` builds everything from SB3 parts — ``make_vec_env`` (``SubprocVecEnv``
when ``n_envs > 1``), ``VecNormalize``, ``EvalCallback``, ``CheckpointCallback`` —
and writes the run folder::

    DIR/model.zip  DIR/vecnormalize.npz  DIR/config.yaml
    DIR/checkpoints/  DIR/eval/evaluations.npz  DIR/eval/learning_curve.jsonl  DIR/tb/

``eval/learning_curve.jsonl``: one JSON line per evaluation — env steps, success rate,
CoM fluctuation and frame swings of the evaluation episodes (:mod:`agents.learning_curve`,
drawn by ``swcf curve``).

ARS (sb3-contrib's Augmented Random Search) scores each candidate policy by whole
episodes' returns; its ``n_envs`` is the number of worker processes that evaluate the
candidates (sb3-contrib's ``AsyncEval``, each worker one env), the model's own env is one.
"""

from __future__ import annotations

import ast
import copy
import functools
import importlib
import importlib.util
import inspect
import math
import multiprocessing
import re
import signal
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
)
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecCheckNan,
    VecEnv,
    VecNormalize,
)

from agents.learning_curve import LearningCurveEval
from agents.residual import RESIDUAL_ENV_ID  # registers the residual env id
from agents.run_folder import (
    CHECKPOINT_PREFIX,
    CONFIG_FILE,
    MANIFEST_FILE,
    MODEL_FILE,
    VECNORM_FILE,
    UntrustedFileError,
    check_checkpoint,  # noqa: F401 - re-exported (old home)
    checkpoint_vecnormalize_path,
    load_sb3_model,
    load_vecnormalize,
    model_file_in,
    open_checkpoint,
    quote,
    read_run_config,  # noqa: F401 - re-exported (old home)
    read_yaml,
    replay_buffer_path,
    resolve_checkpoint,  # noqa: F401 - re-exported (old home)
    save_vecnormalize,
    verify_manifest,
)
from swcf_env.wrappers import EpisodeMetricsInfo


class _Algos(Mapping[str, type[BaseAlgorithm]]):
    """Algorithm name → class; ``"ars"`` (sb3-contrib's ARS, the ``train`` extra) is
    imported when first asked for, with a message naming the extra when it is missing."""

    _EAGER: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "td3": TD3}
    _NAMES = ("ppo", "sac", "td3", "ars")

    def __getitem__(self, name: str) -> type[BaseAlgorithm]:
        if name in self._EAGER:
            return self._EAGER[name]
        if name == "ars":
            try:
                from sb3_contrib import ARS
            except ImportError as exc:
                raise ValueError(
                    "algo 'ars' needs sb3-contrib: pip install 'swcf-env[train]'"
                ) from exc
            return ARS
        raise KeyError(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self._NAMES)

    def __len__(self) -> int:
        return len(self._NAMES)

    def __contains__(self, name: object) -> bool:
        return name in self._NAMES


ALGOS: Mapping[str, type[BaseAlgorithm]] = _Algos()
"""Algorithm name (as on the command line) → SB3 class (``"ars"``: sb3-contrib's
Augmented Random Search, imported on first use)."""

CONFIG_DIR = Path(str(resources.files("agents") / "configs"))
"""The shipped configs (package data ``agents/configs``; default per algorithm: ``<algo>.yaml``)."""

ZOO_KEYS: frozenset[str] = frozenset(
    {
        "n_timesteps",
        "policy",
        "n_envs",
        "normalize",
        "policy_kwargs",
        "env_kwargs",
        "callback",
        "noise_type",
        "noise_std",
    }
)
"""rl_zoo3 keys that are not constructor arguments of the algorithm."""

UNSUPPORTED_ZOO_KEYS: frozenset[str] = frozenset(
    {"env_wrapper", "vec_env_wrapper", "frame_stack", "monitor_kwargs", "replay_buffer_class"}
)
"""rl_zoo3 keys ``swcf train`` does not implement (a clear error instead of silence)."""

_NOT_FROM_CONFIG = frozenset(
    {"self", "env", "policy", "tensorboard_log", "seed", "verbose", "_init_setup_model"}
    | {"action_noise"}  # built from noise_type / noise_std
)
_SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
_CALLBACK_MODULES = ("agents.", "stable_baselines3.", "sb3_contrib.", "rl_zoo3.")
MAX_EXPR_CHARS = 10_000
"""Longest ``policy_kwargs``/``normalize`` expression string :func:`parse_python_expr` reads."""


# --------------------------------------------------------------------------- safe parsing
def _safe_names() -> dict[str, Any]:
    from torch import nn, optim

    names: dict[str, Any] = {}
    for act in ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid", "Identity"):
        for prefix in ("nn.", "th.nn.", "torch.nn."):
            names[prefix + act] = getattr(nn, act)
    for opt in ("Adam", "AdamW", "RMSprop", "SGD"):
        for prefix in ("optim.", "th.optim.", "torch.optim."):
            names[prefix + opt] = getattr(optim, opt)
    return names


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return None if base is None else f"{base}.{node.attr}"
    return None


def parse_python_expr(text: str, *, what: str = "expression") -> Any:
    """Evaluate an rl_zoo3-style Python expression string without ``eval``.

    Allowed: literals (numbers, strings, ``True``/``False``/``None``), lists, tuples,
    ``{...}`` dicts, unary ``+``/``-``, ``dict(key=value, ...)`` and the whitelisted
    names of :func:`_safe_names` (``nn.ReLU``, ``nn.Tanh``, ``th.optim.Adam``, ...).

    :raises ValueError: on anything else, naming the offending piece.
    """
    names = _safe_names()
    if len(text) > MAX_EXPR_CHARS:
        raise ValueError(f"{what}: longer than {MAX_EXPR_CHARS} characters: {quote(text)}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, RecursionError, MemoryError) as exc:
        why = getattr(exc, "msg", None) or "nested too deeply"
        raise ValueError(f"{what}: not a Python expression: {quote(text)} ({why})") from exc

    def ev(node: ast.expr) -> Any:
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            val = ev(node.operand)
            if isinstance(val, bool) or not isinstance(val, int | float):
                raise ValueError(f"{what}: unary sign on a non-number in {quote(text)}")
            return -val if isinstance(node.op, ast.USub) else val
        if isinstance(node, ast.List):
            return [ev(e) for e in node.elts]
        if isinstance(node, ast.Tuple):
            return tuple(ev(e) for e in node.elts)
        if isinstance(node, ast.Dict):
            if any(k is None for k in node.keys):
                raise ValueError(f"{what}: '**' unpacking is not allowed in {quote(text)}")
            out = {}
            for k, v in zip(node.keys, node.values, strict=True):
                key = ev(k)  # type: ignore[arg-type]
                if not isinstance(key, str | int | float | bool | None):
                    raise ValueError(
                        f"{what}: dict key {quote(key)} is not a literal in {quote(text)}"
                    )
                out[key] = ev(v)
            return out
        if isinstance(node, ast.Call):
            if _dotted(node.func) != "dict" or node.args:
                raise ValueError(
                    f"{what}: only dict(key=value, ...) calls are allowed, got "
                    f"{quote(ast.unparse(node))} in {quote(text)}"
                )
            if any(kw.arg is None for kw in node.keywords):
                raise ValueError(f"{what}: '**' unpacking is not allowed in {quote(text)}")
            return {kw.arg: ev(kw.value) for kw in node.keywords}
        name = _dotted(node)
        if name is not None:
            if name in names:
                return names[name]
            raise ValueError(
                f"{what}: name {quote(name)} is not allowed in {quote(text)}; "
                f"allowed names: {sorted(names)}"
            )
        raise ValueError(
            f"{what}: {type(node).__name__} is not allowed: {quote(ast.unparse(node))}"
        )

    try:
        return ev(tree.body)
    except RecursionError as exc:
        raise ValueError(f"{what}: nested too deeply: {quote(text)}") from exc


# --------------------------------------------------------------------------- config
@dataclass
class TrainConfig:
    """A validated hyperparameter block of one (algo, env id) pair.

    ``raw`` is the block as written in the YAML (plus command-line overrides), so it
    can be written back to ``config.yaml``; the other fields are parsed objects.
    """

    algo: str
    env_id: str
    n_timesteps: int
    policy: str
    n_envs: int = 1
    normalize: bool = False
    normalize_kwargs: dict[str, Any] = field(default_factory=dict)
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    callbacks: list[tuple[str, dict[str, Any]]] = field(default_factory=list)
    action_noise: tuple[str, float] | None = None
    """rl_zoo3's ``noise_type``/``noise_std`` (off-policy algorithms)."""
    raw: dict[str, Any] = field(default_factory=dict)
    source: str | None = None

    def algo_class(self) -> type[BaseAlgorithm]:
        """The SB3 class of :attr:`algo`."""
        return ALGOS[self.algo]


def allowed_keys(algo: str) -> frozenset[str]:
    """Keys a config block may hold for ``algo``: rl_zoo3's keys + the algorithm's kwargs."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {quote(algo)}; choose one of {sorted(ALGOS)}")
    params = set(inspect.signature(ALGOS[algo].__init__).parameters) - _NOT_FROM_CONFIG
    return frozenset(params | ZOO_KEYS)


def default_config_path(algo: str) -> Path:
    """The shipped ``agents/configs/<algo>.yaml``."""
    return CONFIG_DIR / f"{algo}.yaml"


def _as_int(name: str, value: Any, *, minimum: int = 1) -> int:
    try:
        num = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {quote(value)}") from exc
    if not math.isfinite(num) or num != int(num) or num < minimum or isinstance(value, bool):
        raise ValueError(f"{name} must be an integer ≥ {minimum}, got {quote(value)}")
    return int(num)


def _schedule(key: str, value: Any) -> Any:
    """rl_zoo3 schedules: ``"lin_3e-4"`` → linear decay to 0 over training."""
    if isinstance(value, str):
        m = re.fullmatch(r"lin_([-+0-9.eE]+)", value.strip())
        if not m:
            raise ValueError(f"{key}: expected a number or 'lin_<value>', got {quote(value)}")
        initial = float(m.group(1))

        def linear(progress_remaining: float) -> float:
            return progress_remaining * initial

        linear.__qualname__ = f"linear_schedule({initial})"
        return linear
    return value


def _parse_normalize(value: Any) -> tuple[bool, dict[str, Any]]:
    if isinstance(value, bool):
        return value, {}
    if isinstance(value, str):
        value = parse_python_expr(value, what="normalize")
    if not isinstance(value, dict):
        raise ValueError(f"normalize must be true/false or a dict (string), got {quote(value)}")
    allowed = set(inspect.signature(VecNormalize.__init__).parameters) - {"self", "venv"}
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise ValueError(
            f"normalize: unknown VecNormalize keys {unknown}; allowed {sorted(allowed)}"
        )
    return True, dict(value)


def _parse_callbacks(value: Any) -> list[tuple[str, dict[str, Any]]]:
    """rl_zoo3's ``callback`` key: a class path, a ``{path: kwargs}`` dict, or a list."""
    if value is None:
        return []
    items = value if isinstance(value, list) else [value]
    out: list[tuple[str, dict[str, Any]]] = []
    for item in items:
        if isinstance(item, str):
            out.append((item, {}))
        elif isinstance(item, dict) and len(item) == 1:
            name, kwargs = next(iter(item.items()))
            if kwargs is None:
                kwargs = {}
            if not isinstance(name, str) or not isinstance(kwargs, dict):
                raise ValueError(
                    f"callback: expected {{class.path: {{kwargs}}}}, got {quote(item)}"
                )
            out.append((name, dict(kwargs)))
        else:
            raise ValueError(
                f"callback: expected a class path or {{path: kwargs}}, got {quote(item)}"
            )
    for name, _ in out:
        if not re.fullmatch(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)+", name):
            raise ValueError(f"callback {quote(name)}: expected a dotted class path")
        if not name.startswith(_CALLBACK_MODULES):
            raise ValueError(
                f"callback {quote(name)}: only classes from {list(_CALLBACK_MODULES)} are allowed"
            )
    return out


def build_callback(name: str, kwargs: dict[str, Any]) -> BaseCallback:
    """Import ``module.Class`` (whitelisted prefixes only) and instantiate it."""
    if not name.startswith(_CALLBACK_MODULES):
        raise ValueError(f"callback {quote(name)}: only classes from {list(_CALLBACK_MODULES)}")
    module_name, _, cls_name = name.rpartition(".")
    cls = getattr(importlib.import_module(module_name), cls_name, None)
    if not (isinstance(cls, type) and issubclass(cls, BaseCallback)):
        raise ValueError(f"callback {quote(name)} is not a stable_baselines3 BaseCallback subclass")
    return cls(**kwargs)


def parse_block(
    block: dict[str, Any], algo: str, env_id: str, *, source: str | None = None
) -> TrainConfig:
    """Validate one env-id block of a config and parse it into a :class:`TrainConfig`."""
    where = f"{source or '<config>'} [{env_id}] for {algo}"
    if not isinstance(block, dict):
        raise ValueError(f"{where}: expected a mapping of hyperparameters, got {quote(block)}")
    allowed = allowed_keys(algo)
    for key in block:
        if key in UNSUPPORTED_ZOO_KEYS:
            raise ValueError(f"{where}: rl_zoo3 key {quote(key)} is not supported by swcf train")
        if key not in allowed:
            raise ValueError(f"{where}: unknown key {quote(key)}; allowed keys: {sorted(allowed)}")
    for req in ("n_timesteps", "policy"):
        if req not in block:
            raise ValueError(f"{where}: missing required key {quote(req)}")
    raw = copy.deepcopy(block)
    hp = copy.deepcopy(block)
    n_timesteps = _as_int("n_timesteps", hp.pop("n_timesteps"))
    policy = hp.pop("policy")
    aliases = ALGOS[algo].policy_aliases
    if not isinstance(policy, str) or policy not in aliases:
        raise ValueError(f"{where}: policy must be one of {sorted(aliases)}, got {quote(policy)}")
    n_envs = _as_int("n_envs", hp.pop("n_envs", 1))
    normalize, normalize_kwargs = _parse_normalize(hp.pop("normalize", False))
    pk = hp.pop("policy_kwargs", {})
    policy_kwargs = parse_python_expr(pk, what="policy_kwargs") if isinstance(pk, str) else pk
    if not isinstance(policy_kwargs, dict):
        raise ValueError(f"{where}: policy_kwargs must be a dict, got {quote(policy_kwargs)}")
    _check_policy_kwargs(policy_kwargs, aliases[policy], where)
    _check_value_types(hp, algo, where)
    env_kwargs = hp.pop("env_kwargs", None) or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"{where}: env_kwargs must be a mapping, got {quote(env_kwargs)}")
    callbacks = _parse_callbacks(hp.pop("callback", None))
    noise_type, noise_std = hp.pop("noise_type", None), hp.pop("noise_std", None)
    action_noise = None
    if noise_type is not None:
        if noise_type not in ("normal", "ornstein-uhlenbeck"):
            raise ValueError(f"{where}: noise_type must be 'normal' or 'ornstein-uhlenbeck'")
        if not isinstance(noise_std, int | float) or noise_std < 0:
            raise ValueError(f"{where}: noise_std must be a number ≥ 0, got {quote(noise_std)}")
        action_noise = (str(noise_type), float(noise_std))
    for key in _SCHEDULE_KEYS:
        if key in hp:
            hp[key] = _schedule(key, hp[key])
    if isinstance(hp.get("train_freq"), list):
        hp["train_freq"] = tuple(hp["train_freq"])
    if normalize and "gamma" in hp and "gamma" not in normalize_kwargs:
        normalize_kwargs["gamma"] = hp["gamma"]  # as rl_zoo3 does
    return TrainConfig(
        algo=algo,
        env_id=env_id,
        n_timesteps=n_timesteps,
        policy=policy,
        n_envs=n_envs,
        normalize=normalize,
        normalize_kwargs=normalize_kwargs,
        policy_kwargs=policy_kwargs,
        env_kwargs=dict(env_kwargs),
        algo_kwargs=hp,
        callbacks=callbacks,
        action_noise=action_noise,
        raw=raw,
        source=source,
    )


def _check_policy_kwargs(policy_kwargs: dict[str, Any], policy_cls: type, where: str) -> None:
    """Unknown ``policy_kwargs`` keys raise here, not in the policy constructor."""
    params = inspect.signature(policy_cls.__init__).parameters
    allowed = set(params) - {"self", "observation_space", "action_space", "lr_schedule"}
    unknown = sorted(str(k) for k in policy_kwargs if k not in allowed)
    if unknown:
        raise ValueError(
            f"{where}: unknown policy_kwargs keys {quote(unknown)} for {policy_cls.__name__}; "
            f"allowed: {sorted(allowed)}"
        )


def _check_value_types(hp: dict[str, Any], algo: str, where: str) -> None:
    """A constructor argument whose default is a number (bool) must be a number (bool):
    ``n_steps: "64"`` raises here, naming the key."""
    params = inspect.signature(ALGOS[algo].__init__).parameters
    for key, value in hp.items():
        if key in _SCHEDULE_KEYS or key == "train_freq" or key not in params:
            continue
        default = params[key].default
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ValueError(f"{where}: {key} must be true or false, got {quote(value)}")
        elif isinstance(default, int | float) and (
            isinstance(value, bool) or not isinstance(value, int | float)
        ):
            raise ValueError(
                f"{where}: {key} must be a number, got {quote(value)} ({type(value).__name__})"
            )


def load_config(path: str | Path | None, algo: str, env_id: str = "SWCF-v0") -> TrainConfig:
    """Read ``path`` (default: the shipped ``<algo>.yaml``) and parse its ``env_id`` block.

    ``path`` is a file, or the name of a shipped config (``residual_ppo``,
    ``residual_ppo.yaml``, ``agents/configs/residual_ppo.yaml``:
    :func:`agents.cmd_config.find_config`); it is read bounded
    (:func:`agents.run_folder.read_yaml`).

    :raises FileNotFoundError: neither a file nor a shipped name (the shipped ones listed).
    :raises ValueError: bad YAML, the env id is missing, or a key/value is invalid.
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {quote(algo)}; choose one of {sorted(ALGOS)}")
    from agents.cmd_config import find_config

    p = find_config(path) if path is not None else default_config_path(algo)
    data = read_yaml(p)
    if not isinstance(data, dict):
        raise ValueError(f"{p}: expected a mapping of env id → hyperparameters")
    if env_id not in data:
        raise ValueError(
            f"{p}: no hyperparameters for env id {quote(env_id)}; "
            f"it has {quote(sorted(map(str, data)))}"
        )
    return parse_block(data[env_id], algo, env_id, source=str(p))


# --------------------------------------------------------------------------- helpers
def tensorboard_available() -> bool:
    """True when the ``tensorboard`` package is importable."""
    return importlib.util.find_spec("tensorboard") is not None


def progress_bar_available() -> bool:
    """True when SB3's progress bar can run (``tqdm`` and ``rich`` importable)."""
    return all(importlib.util.find_spec(m) is not None for m in ("tqdm", "rich"))


VEC_ENVS = ("subproc", "swcf")
"""``--vec-env`` choices for ``n_envs > 1``: SB3's ``SubprocVecEnv`` or
:class:`agents.vec_env.SWCFSB3VecEnv` (one sub-env in process, shared memory)."""


def make_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    vec_env: str = "subproc",
) -> VecEnv:
    """``make_vec_env`` with Monitor; ``SubprocVecEnv`` when ``n_envs > 1``, or with
    ``vec_env="swcf"`` :func:`agents.vec_env.make_swcf_vec_env` (SWCF ids only).

    ``env_kwargs`` go to ``gym.make`` (so ``max_episode_steps`` works too).
    """
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {VEC_ENVS}, got {quote(vec_env)}")
    if vec_env == "swcf" and n_envs > 1:
        from swcf_env import ENV_IDS

        if env_id not in ENV_IDS:
            raise ValueError(
                f"vec_env 'swcf' runs the bare SWCF envs {sorted(ENV_IDS)} only, not "
                f"{quote(env_id)}; use vec_env 'subproc'"
            )
        from agents.vec_env import make_swcf_vec_env

        return make_swcf_vec_env(env_id, n_envs, seed, env_kwargs)
    return make_vec_env(
        functools.partial(_worker_gym_make if n_envs > 1 else gym_make, env_id),
        n_envs=n_envs,
        seed=seed,
        env_kwargs=dict(env_kwargs or {}),
        vec_env_cls=SubprocVecEnv if n_envs > 1 else DummyVecEnv,
    )


def _import_env_package(env_id: str) -> None:
    if env_id == RESIDUAL_ENV_ID:
        importlib.import_module("agents.residual")  # registers it (with swcf_env's ids)
    elif env_id.startswith("SWCF"):
        importlib.import_module("swcf_env")


def gym_make(env_id: str, **kwargs: Any) -> gym.Env:
    """``gym.make`` after importing the package that registers ``env_id`` (``swcf_env``).

    Module level and picklable, so ``SubprocVecEnv`` workers (forkserver/spawn, which
    do not inherit the parent's registry) can build SWCF envs.
    """
    _import_env_package(env_id)
    env = gym.make(env_id, **kwargs)
    if hasattr(env.unwrapped, "episode_metrics") and not isinstance(env, EpisodeMetricsInfo):
        # a wrapped id (SWCF-Residual-v0) with max_episode_steps: the TimeLimit is outside
        # the base env's metrics wrapper, so the last step's info would lack them
        env = EpisodeMetricsInfo(env)
    return env


def _worker_gym_make(env_id: str, **kwargs: Any) -> gym.Env:
    """:func:`gym_make` in a ``SubprocVecEnv`` worker, which ignores SIGINT: Ctrl-C to the
    process group then reaches only the main process, which saves and closes the workers."""
    if multiprocessing.parent_process() is not None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return gym_make(env_id, **kwargs)


def save_run(model: BaseAlgorithm, out_dir: Path, *, replay_buffer: bool = False) -> None:
    """Write ``model.zip`` and (if any) ``vecnormalize.npz`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    model.save(out_dir / MODEL_FILE)
    vn = model.get_vec_normalize_env()
    if vn is not None:
        save_vecnormalize(vn, out_dir / VECNORM_FILE)
    if replay_buffer and isinstance(model, OffPolicyAlgorithm):
        model.save_replay_buffer(out_dir / "replay_buffer.pkl")


def save_checkpoint(model: BaseAlgorithm, ckpt_dir: Path, *, replay_buffer: bool = False) -> Path:
    """Save a checkpoint named like ``CheckpointCallback`` does; returns the zip path."""
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    path = ckpt_dir / f"{CHECKPOINT_PREFIX}_{model.num_timesteps}_steps.zip"
    model.save(path)
    vn = model.get_vec_normalize_env()
    if vn is not None:
        save_vecnormalize(vn, checkpoint_vecnormalize_path(path))
    if replay_buffer and isinstance(model, OffPolicyAlgorithm):
        model.save_replay_buffer(replay_buffer_path(path))
    return path


class _SaveVecNormalizeOnBest(BaseCallback):
    """``callback_on_new_best`` of the EvalCallback: stats beside ``eval/best_model.zip``."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = path

    def _on_step(self) -> bool:
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            save_vecnormalize(vn, self.path)
        return True


class _Checkpoints(CheckpointCallback):
    """SB3's ``CheckpointCallback`` with the VecNormalize statistics as ``.npz``."""

    def _on_step(self) -> bool:
        ok = super()._on_step()
        if self.n_calls % self.save_freq == 0:
            vn = self.model.get_vec_normalize_env()
            if vn is not None:
                zip_path = Path(self._checkpoint_path(extension="zip"))
                save_vecnormalize(vn, checkpoint_vecnormalize_path(zip_path))
        return ok


def _prefill_eval_history(
    cb: EvalCallback, npz: Path, *, up_to: int, log: Callable[[str], None] = print
) -> None:
    """Keep an earlier run's ``evaluations.npz`` when resuming (the curve continues).

    Only evaluations at or before the resumed step ``up_to`` are kept. With a different
    number of eval episodes the old file is moved to ``evaluations_until_<up_to>.npz``.
    """
    if not npz.is_file():
        return
    with np.load(npz) as data:
        hist = {k: np.asarray(data[k]) for k in data.files}
    usable = {"timesteps", "results", "ep_lengths"} <= set(hist) and (
        hist["results"].ndim == 2 and hist["results"].shape[1] == cb.n_eval_episodes
    )
    if not usable:
        backup = npz.with_name(f"evaluations_until_{up_to}.npz")
        npz.rename(backup)
        log(f"earlier evaluations not continued (other format): moved to {backup}")
        return
    keep = hist["timesteps"] <= up_to
    cb.evaluations_timesteps = [int(t) for t in hist["timesteps"][keep]]
    cb.evaluations_results = [list(map(float, r)) for r in hist["results"][keep]]
    cb.evaluations_length = [list(map(int, r)) for r in hist["ep_lengths"][keep]]
    if "successes" in hist and len(hist["successes"]) == len(keep):
        cb.evaluations_successes = [list(map(bool, r)) for r in hist["successes"][keep]]


def _versions() -> dict[str, str | None]:
    import stable_baselines3
    import torch

    out = {
        "python": sys.version.split()[0],
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gym.__version__,
        "torch": str(torch.__version__),
        "numpy": str(np.__version__),
    }
    try:
        from swcf_env import __version__ as swcf_version

        out["swcf_env"] = swcf_version
    except ImportError:  # pragma: no cover - swcf_env is a hard dependency
        pass
    from importlib.metadata import PackageNotFoundError, version

    for dist in ("mujoco", "numba"):  # the physics and its compiled hydraulic substep
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = None
    return out


@dataclass
class TrainResult:
    """What :func:`train` leaves behind."""

    model: BaseAlgorithm
    out_dir: Path
    num_timesteps: int
    interrupted: bool = False
    tensorboard: bool = False
    non_finite: str | None = None
    """Set when a NaN/inf action or observation stopped training (checkpoint saved)."""


def limit_torch_threads() -> None:
    """One torch thread unless ``OMP_NUM_THREADS`` says otherwise: the MLP policies here
    are small, and torch's default thread pool on a 2-core machine next to the simulation
    spins in the kernel (measured: PPO 31 fps with the default, 674 fps with one thread)."""
    import os

    import torch

    if "OMP_NUM_THREADS" not in os.environ:
        torch.set_num_threads(1)


def train(
    config: TrainConfig,
    out_dir: str | Path,
    *,
    seed: int = 0,
    resume: str | Path | None = None,
    eval_freq: int = 25_000,
    n_eval_episodes: int = 5,
    save_freq: int = 50_000,
    save_replay_buffer: bool = False,
    progress_bar: bool | None = None,
    verbose: int = 1,
    command: Sequence[str] | None = None,
    extra_callbacks: Sequence[BaseCallback] = (),
    log: Callable[[str], None] = print,
    trust: bool = False,
    vec_env: str = "subproc",
) -> TrainResult:
    """Train ``config.algo`` on ``config.env_id`` and write the run folder ``out_dir``.

    :param config: from :func:`load_config` (overrides already applied).
    :param seed: seeds the model, the training envs (``seed … seed+n_envs-1``) and the
        eval env (``seed + 10_000``).
    :param resume: a checkpoint zip or run folder; the model and its VecNormalize
        statistics are loaded and training continues for ``config.n_timesteps`` *more*
        steps with ``reset_num_timesteps=False``.
    :param eval_freq: evaluate every this many total env steps (0: no EvalCallback).
    :param save_freq: checkpoint every this many total env steps (0: none).
    :param progress_bar: ``None``: on when tqdm and rich are installed.
    :param extra_callbacks: appended after the config's callbacks (tests use it).
    :param trust: on ``resume``, also load pickles (legacy ``.pkl`` statistics, the
        replay buffer, model entries :func:`agents.run_folder.load_sb3_model` cannot
        rebuild); only for run folders you trust.
    :param vec_env: ``"subproc"`` or ``"swcf"`` for ``n_envs > 1`` (:func:`make_env`).
    :returns: the model and where it was saved; ``interrupted`` after Ctrl-C,
        ``non_finite`` after a NaN/inf action or observation (both save a final
        checkpoint and ``model.zip`` before returning).
    :raises ValueError: ``resume`` is a truncated or corrupted checkpoint (or its
        VecNormalize file is); the message names the file (:func:`check_checkpoint`).
    """
    limit_torch_threads()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_dir, eval_dir = out / "checkpoints", out / "eval"
    algo_cls = config.algo_class()

    if vec_env == "swcf" and config.n_envs > 1:
        calls_envs = [n for n, _ in config.callbacks if "curriculum" in n.lower()]
        if calls_envs:
            raise ValueError(
                f"callbacks {calls_envs} change the sub-envs, which vec_env 'swcf' cannot "
                "do; use vec_env 'subproc'"
            )
    run = open_checkpoint(resume, algo=config.algo, trust=trust) if resume is not None else None
    resume_path = run.model_path if run is not None else None
    # VecCheckNan: a non-finite action (or observation) raises here, in this process,
    # before it can kill a SubprocVecEnv worker.
    is_ars = config.algo == "ars"
    env: VecEnv = VecCheckNan(
        make_env(
            config.env_id, 1 if is_ars else config.n_envs, seed, config.env_kwargs, vec_env=vec_env
        ),
        raise_exception=True,
    )
    if run is not None and resume_path is not None:
        vn_path = run.vecnormalize_path
        if vn_path is not None:
            try:
                env = load_vecnormalize(vn_path, env, trust=trust)
            except ValueError as exc:
                env.close()
                if isinstance(exc, UntrustedFileError):
                    raise
                raise ValueError(f"{exc} (statistics of {resume_path.name})") from exc
            env.training = True
        elif config.normalize:
            env.close()
            raise FileNotFoundError(
                f"config normalises observations but "
                f"{checkpoint_vecnormalize_path(resume_path)} (the statistics of "
                f"{resume_path.name}) is missing"
            )
    elif config.normalize:
        env = VecNormalize(env, **config.normalize_kwargs)

    tb = tensorboard_available()
    if not tb:
        log("tensorboard is not installed: no tensorboard logs (pip install tensorboard)")
    tb_dir = str(out / "tb") if tb else None

    if resume_path is not None:
        try:
            model = load_sb3_model(
                algo_cls,
                resume_path,
                observation_space=env.observation_space,
                action_space=env.action_space,
                policy=config.policy,
                policy_kwargs=config.policy_kwargs,
                algo_kwargs={**config.algo_kwargs, "action_noise": _action_noise(config, env)},
                trust=trust,
                env=env,
                tensorboard_log=tb_dir,
                verbose=verbose,
            )
        except UntrustedFileError:
            env.close()
            raise
        except (KeyError, ValueError, RuntimeError, TypeError, EOFError) as exc:
            env.close()
            raise ValueError(
                f"checkpoint {resume_path} could not be loaded as a {config.algo} model: "
                f"{type(exc).__name__}: {exc}"
            ) from exc
        rb = replay_buffer_path(resume_path)
        if isinstance(model, OffPolicyAlgorithm) and rb.is_file():
            if trust:
                if run.manifest:  # a file read from a folder with a manifest is listed
                    verify_manifest(run.root, (model_file_in(run.root, rb),))
                model.load_replay_buffer(rb)
            else:
                log(f"replay buffer {rb} not loaded: it is a pickle (--trust loads it)")
        log(f"resumed {resume_path} at {model.num_timesteps} steps")
    else:
        kwargs = dict(config.algo_kwargs)
        if config.action_noise is not None:
            kwargs["action_noise"] = _action_noise(config, env)
        try:
            model = algo_cls(
                config.policy,
                env,
                policy_kwargs=config.policy_kwargs or None,
                tensorboard_log=tb_dir,
                seed=seed,
                verbose=verbose,
                **kwargs,
            )
        except (TypeError, ValueError, AssertionError) as exc:
            env.close()
            raise ValueError(f"{config.source or 'config'}: {config.algo}: {exc}") from exc
    steps_before = model.num_timesteps

    callbacks: list[BaseCallback] = [build_callback(n, kw) for n, kw in config.callbacks]
    if save_freq > 0:
        callbacks.append(
            _Checkpoints(
                save_freq=max(save_freq // config.n_envs, 1),
                save_path=str(ckpt_dir),
                name_prefix=CHECKPOINT_PREFIX,
                save_vecnormalize=False,
                save_replay_buffer=save_replay_buffer,
            )
        )
    eval_env: VecEnv | None = None
    if eval_freq > 0:
        eval_env = VecCheckNan(  # wrapped as the training env is (EvalCallback syncs)
            make_env(config.env_id, 1, seed + 10_000, config.env_kwargs), raise_exception=True
        )
        if isinstance(env, VecNormalize):
            # Frozen copy: EvalCallback syncs obs_rms from the training env before each eval.
            eval_env = VecNormalize(
                eval_env,
                training=False,
                norm_obs=env.norm_obs,
                norm_reward=False,
                clip_obs=env.clip_obs,
                gamma=env.gamma,
                epsilon=env.epsilon,
            )
        eval_cb = LearningCurveEval(  # EvalCallback + eval/learning_curve.jsonl
            eval_env,
            n_eval_episodes=n_eval_episodes,
            eval_freq=max(eval_freq // config.n_envs, 1),
            log_path=str(eval_dir),
            best_model_save_path=str(eval_dir),
            callback_on_new_best=_SaveVecNormalizeOnBest(eval_dir / "best_vecnormalize.npz"),
            deterministic=True,
            verbose=verbose,
            keep_until=model.num_timesteps if resume_path is not None else None,
        )
        if resume_path is not None:
            _prefill_eval_history(
                eval_cb, eval_dir / "evaluations.npz", up_to=model.num_timesteps, log=log
            )
        callbacks.append(eval_cb)
    callbacks.extend(extra_callbacks)

    if (out / MANIFEST_FILE).is_file():
        (out / MANIFEST_FILE).unlink()  # the files it lists are about to change
        log(f"removed {out / MANIFEST_FILE}: this run rewrites the files it lists")
    _write_config(out, config, seed=seed, command=command, resume=resume_path, tb=tb)
    if progress_bar is None:
        progress_bar = progress_bar_available()
    interrupted = False
    non_finite: str | None = None
    learn_kwargs: dict[str, Any] = {}
    if is_ars and config.n_envs > 1:
        learn_kwargs["async_eval"] = _ars_workers(config, seed, model)
    try:
        model.learn(
            total_timesteps=config.n_timesteps,
            callback=CallbackList(callbacks),
            reset_num_timesteps=resume_path is None,
            tb_log_name=config.algo,
            progress_bar=progress_bar,
            **learn_kwargs,
        )
    except KeyboardInterrupt:
        interrupted = True
        path = save_checkpoint(model, ckpt_dir, replay_buffer=save_replay_buffer)
        log(f"interrupted at {model.num_timesteps} steps: checkpoint {path}")
    except ValueError as exc:
        if not _is_non_finite_error(exc):
            raise
        path = save_checkpoint(model, ckpt_dir, replay_buffer=save_replay_buffer)
        non_finite = (
            f"non-finite value at step {model.num_timesteps} ({str(exc).splitlines()[0]}): "
            f"training stopped, checkpoint {path}"
        )
        log(non_finite)
    finally:
        if eval_env is not None:
            eval_env.close()
        if "async_eval" in learn_kwargs:
            close_async_eval(learn_kwargs["async_eval"])
    save_run(model, out, replay_buffer=save_replay_buffer)
    close_vec_env(env)
    log(
        f"saved {out / MODEL_FILE} ({model.num_timesteps} steps, "
        f"{model.num_timesteps - steps_before} this run)"
    )
    return TrainResult(model, out, model.num_timesteps, interrupted, tb, non_finite)


def _ars_worker_env(
    env_id: str, seed: int, env_kwargs: dict[str, Any], normalize: dict[str, Any] | None
) -> VecEnv:
    """One ARS evaluation worker's env, built in the worker process, which then ignores
    SIGINT (as :func:`_worker_gym_make`: Ctrl-C reaches only the main process)."""
    if multiprocessing.parent_process() is not None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    env: VecEnv = make_env(env_id, 1, seed, env_kwargs)
    return VecNormalize(env, **normalize) if normalize is not None else env


def _ars_workers(config: TrainConfig, seed: int, model: BaseAlgorithm) -> Any:
    """sb3-contrib's ``AsyncEval`` with ``config.n_envs`` worker processes (seeds
    ``seed+1 …``), each evaluating ARS candidates on its own env, on the model's
    ``n_eval_episodes`` episodes per candidate (``AsyncEval`` defaults to one)."""
    from sb3_contrib.common.vec_env import AsyncEval

    normalize = dict(config.normalize_kwargs) if config.normalize else None
    fns = [
        functools.partial(
            _ars_worker_env, config.env_id, seed + 1 + i, dict(config.env_kwargs), normalize
        )
        for i in range(config.n_envs)
    ]
    return AsyncEval(fns, model.policy, n_eval_episodes=model.n_eval_episodes)


def close_async_eval(async_eval: Any, join_s: float = 5.0) -> None:
    """Close sb3-contrib's ``AsyncEval``; after an interrupt in the middle of an iteration
    (its workers still evaluating, up to a whole iteration more) terminate them instead
    of waiting for their results."""
    if async_eval.closed:
        return
    if not async_eval.waiting:
        async_eval.close()
        return
    for process in async_eval.processes:
        process.terminate()
    for process in async_eval.processes:
        process.join(join_s)
    async_eval.closed = True


def close_vec_env(env: VecEnv, poll_s: float = 2.0) -> None:
    """Close ``env`` without hanging after a Ctrl-C.  A ``SubprocVecEnv`` interrupted in
    ``step_wait`` may have read some workers' results and not others; its ``close`` would
    then wait for replies that never come.  Here each pending reply is read only if it
    arrives within ``poll_s`` s, then the workers are closed as usual.  A worker whose pipe
    ended (it died) cannot be sent ``close``: then the workers are terminated."""
    inner = env
    while isinstance(getattr(inner, "venv", None), VecEnv):
        inner = inner.venv
    if isinstance(inner, SubprocVecEnv) and inner.waiting:
        dead = False
        for remote in inner.remotes:
            if remote.poll(poll_s):
                try:
                    remote.recv()
                except (EOFError, OSError):
                    dead = True
        inner.waiting = False
        if dead:
            for process in inner.processes:
                process.terminate()
            for process in inner.processes:
                process.join(poll_s)
            inner.closed = True  # the wrappers' close below then skips it
    env.close()


def _is_non_finite_error(exc: ValueError) -> bool:
    """VecCheckNan's error (a NaN/inf action or observation) or torch's for a policy whose
    distribution parameters went NaN."""
    msg = str(exc)
    return "found nan" in msg or "found inf" in msg or ("invalid values" in msg and "nan" in msg)


def _action_noise(config: TrainConfig, env: VecEnv) -> Any:
    """rl_zoo3's ``noise_type``/``noise_std`` as an SB3 action noise (``None`` without)."""
    if config.action_noise is None:
        return None
    kind, std = config.action_noise
    n_act = int(np.prod(env.action_space.shape))
    cls = NormalActionNoise if kind == "normal" else OrnsteinUhlenbeckActionNoise
    return cls(mean=np.zeros(n_act), sigma=std * np.ones(n_act))


def _write_config(
    out: Path,
    config: TrainConfig,
    *,
    seed: int,
    command: Sequence[str] | None,
    resume: Path | None,
    tb: bool,
) -> None:
    meta = {
        "algo": config.algo,
        "env_id": config.env_id,
        "seed": seed,
        "command": list(command) if command is not None else list(sys.argv),
        "config_file": config.source,
        "resumed_from": str(resume) if resume is not None else None,
        "tensorboard": tb,
        "versions": _versions(),
        "hyperparams": config.raw,
    }
    (out / CONFIG_FILE).write_text(yaml.safe_dump(meta, sort_keys=False))


def apply_overrides(
    config: TrainConfig,
    *,
    timesteps: int | None = None,
    n_envs: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> TrainConfig:
    """Command-line overrides; ``raw`` is updated too so ``config.yaml`` records them."""
    cfg = copy.copy(config)
    cfg.raw = copy.deepcopy(config.raw)
    if timesteps is not None:
        cfg.n_timesteps = _as_int("timesteps", timesteps)
        cfg.raw["n_timesteps"] = cfg.n_timesteps
    if n_envs is not None:
        cfg.n_envs = _as_int("n_envs", n_envs)
        cfg.raw["n_envs"] = cfg.n_envs
    if env_kwargs:
        cfg.env_kwargs = {**config.env_kwargs, **env_kwargs}
        cfg.raw["env_kwargs"] = dict(cfg.env_kwargs)
    return cfg
