"""Ray RLlib PPO (new API stack, torch) on ``SWCF-v0`` — an optional example.

Needs the ``rllib`` extra, ``pip install -e .[rllib]`` (``ray[rllib]>=2.61``); ray is imported
lazily, so this module imports without it and :func:`run` then exits with code 2. Example:
``python -m agents.rllib --iterations 5 --num-env-runners 2 --physics-timestep 0.002``.

Units are SI (``physics_timestep`` and wall times in s). :func:`train` returns a dict per
iteration: ``iteration``, ``env_steps_sampled`` (lifetime), ``episode_return_mean`` (the
env's reward sums; ``nan`` until an episode has finished) and ``wall_s``.
"""

import argparse
import math
import sys
import time
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym

ENV_NAME = "swcf"
RAY_MISSING = "ray is not installed: pip install -e .[rllib]"
ROW = (  # one printed line per iteration, formatted from a train() row
    "iter {iteration:3d}  env_steps {env_steps_sampled:8d}  "
    "return_mean {episode_return_mean:9.2f}  wall {wall_s:6.1f} s"
)


def _make_env(env_config: Mapping[str, Any]) -> gym.Env:
    """RLlib env creator: ``SWCF-v0`` with ``env_config`` (an ``EnvContext``) as kwargs."""
    import swcf_env  # noqa: F401  (registers SWCF-v0 in this worker process)

    return gym.make("SWCF-v0", **dict(env_config))


def register(name: str = ENV_NAME) -> str:
    """Register ``SWCF-v0`` with Ray's env registry under ``name``; return ``name``."""
    from ray.tune.registry import register_env

    register_env(name, _make_env)
    return name


def _is_int(value: Any, minimum: float, kind: type | tuple = int) -> bool:
    """``value`` is a ``kind`` (bools excluded) and ``>= minimum``."""
    return isinstance(value, kind) and not isinstance(value, bool) and value >= minimum


def _check(name: str, ok: bool, allowed: str, value: Any) -> None:
    if not ok:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")


def ppo_config(
    env_config: dict | None = None,
    *,
    num_env_runners: int = 2,
    num_envs_per_env_runner: int = 1,
    rollout_fragment_length: int | str = 256,
    train_batch_size: int = 4096,
    minibatch_size: int = 256,
    num_epochs: int = 10,
    lr: float = 3e-4,
    gamma: float = 0.99,
    seed: int | None = 0,
) -> Any:
    """A ``PPOConfig`` for ``SWCF-v0`` (registered as :data:`ENV_NAME`).

    ``env_config`` holds ``SWCFEnv`` kwargs (SI units); ``train_batch_size`` is env steps per
    learner update. Raises ``ValueError`` naming the first bad argument and its allowed range.
    """
    ok = env_config is None or isinstance(env_config, Mapping)
    _check("env_config", ok, "a dict or None", env_config)
    for name, value, low in (
        ("num_env_runners", num_env_runners, 0),
        ("num_envs_per_env_runner", num_envs_per_env_runner, 1),
        ("train_batch_size", train_batch_size, 1),
        ("minibatch_size", minibatch_size, 1),
        ("num_epochs", num_epochs, 1),
    ):
        _check(name, _is_int(value, low), f"an int >= {low}", value)
    frag, auto = rollout_fragment_length, rollout_fragment_length == "auto"
    _check("rollout_fragment_length", auto or _is_int(frag, 1), "an int >= 1 or 'auto'", frag)
    most = f"<= train_batch_size ({train_batch_size})"
    _check("minibatch_size", minibatch_size <= train_batch_size, most, minibatch_size)
    real = (int, float)
    _check("lr", _is_int(lr, 0.0, real) and 0.0 < lr < math.inf, "a finite float > 0", lr)
    _check("gamma", _is_int(gamma, 0.0, real) and 0.0 < gamma <= 1.0, "a float in (0, 1]", gamma)
    _check("seed", seed is None or _is_int(seed, 0), "None or an int >= 0", seed)

    from ray.rllib.algorithms.ppo import PPOConfig

    return (
        PPOConfig()
        .environment(register(), env_config=dict(env_config or {}))
        .framework("torch")
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=num_envs_per_env_runner,
            rollout_fragment_length=rollout_fragment_length,
        )
        .training(
            train_batch_size_per_learner=train_batch_size,
            minibatch_size=minibatch_size,
            num_epochs=num_epochs,
            lr=lr,
            gamma=gamma,
        )
        .debugging(seed=seed)
    )


def _summary(result: Mapping[str, Any], wall_s: float) -> dict[str, Any]:
    """The few numbers kept from one ``algo.train()`` result (ray 2.61 new API stack)."""
    runners = result.get("env_runners", {})
    ret = runners.get("episode_return_mean")  # absent until an episode has finished
    return {
        "iteration": int(result["training_iteration"]),
        "env_steps_sampled": int(runners.get("num_env_steps_sampled_lifetime", 0)),
        "episode_return_mean": math.nan if ret is None else float(ret),
        "wall_s": wall_s,
    }


def train(iterations: int, *, on_iteration: Callable | None = None, **kwargs: Any) -> list[dict]:
    """Run ``iterations`` PPO iterations; ``kwargs`` go to :func:`ppo_config`.

    Starts a local Ray (``num_cpus = num_env_runners + 1``) unless one runs, and shuts it down
    if it started it. Returns a summary dict per iteration, also passed to ``on_iteration``.
    """
    _check("iterations", _is_int(iterations, 1), "an int >= 1", iterations)
    import ray

    config = ppo_config(**kwargs)
    if started := not ray.is_initialized():
        ray.init(num_cpus=config.num_env_runners + 1, include_dashboard=False, log_to_driver=False)
    algo = None
    try:
        algo = config.build_algo()
        rows = []
        for _ in range(iterations):
            t0 = time.perf_counter()
            rows.append(_summary(algo.train(), time.perf_counter() - t0))
            if on_iteration is not None:
                on_iteration(rows[-1])
        return rows
    finally:
        if algo is not None:
            algo.stop()
        if started:
            ray.shutdown()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``agents.rllib`` flags to ``parser``."""
    add = parser.add_argument
    add("--iterations", type=int, default=10, help="PPO iterations (default 10)")
    add("--num-env-runners", type=int, default=2, help="remote env runners (default 2)")
    add("--train-batch-size", type=int, default=4096, help="env steps per iteration")
    add("--physics-timestep", type=float, default=None, help="MuJoCo timestep, s (default 1 ms)")
    add("--seed", type=int, default=0, help="RLlib seed (default 0)")


def run(args: argparse.Namespace) -> int:
    """Train, printing a line per iteration; return 2 if ray is missing or an argument is bad."""
    try:
        import ray.rllib  # noqa: F401
    except ImportError:
        print(RAY_MISSING, file=sys.stderr)
        return 2
    dt = args.physics_timestep
    kwargs: dict[str, Any] = {
        "env_config": {} if dt is None else {"physics_timestep": dt},
        "num_env_runners": args.num_env_runners,
        "rollout_fragment_length": "auto",
        "train_batch_size": args.train_batch_size,
        "minibatch_size": min(256, args.train_batch_size),
        "seed": args.seed,
    }
    try:
        _check("iterations", _is_int(args.iterations, 1), "an int >= 1", args.iterations)
        ppo_config(**kwargs)  # validate before starting Ray; a remote runner hides env errors
        _make_env(kwargs["env_config"]).close()
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    train(args.iterations, on_iteration=lambda row: print(ROW.format(**row), flush=True), **kwargs)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.rllib``."""
    parser = argparse.ArgumentParser("python -m agents.rllib", description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
