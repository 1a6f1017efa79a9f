"""``swcf train``: train PPO/SAC/TD3/ARS from an rl_zoo3-format config (see :mod:`agents.train`)."""

from __future__ import annotations

import argparse
import functools
import os
import sys
from pathlib import Path

from agents.cli_types import nonneg_int, positive_int, report_error, seed_type

ALGO_NAMES = ("ppo", "sac", "td3", "ars")
"""Keys of :data:`agents.train.ALGOS` (here so ``swcf --help`` needs no SB3 import)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``swcf train``."""
    parser.add_argument(
        "--algo",
        required=True,
        choices=ALGO_NAMES,
        help="SB3 algorithm (ars: sb3-contrib, the train extra)",
    )
    parser.add_argument(
        "--config",
        default=None,
        metavar="FILE|NAME",
        help="rl_zoo3-format YAML, or a shipped config by name (swcf config lists them: "
        "residual_ppo, scratch_ppo_2ms, …) (default: the shipped ALGO; on --resume the "
        "run's own hyperparameters)",
    )
    parser.add_argument(
        "--env-id",
        default=None,
        help="env id block of the config (default SWCF-v0; on --resume the run's)",
    )
    parser.add_argument(
        "--timesteps",
        type=positive_int,
        default=None,
        help="override n_timesteps (more steps on --resume)",
    )
    parser.add_argument("--seed", type=seed_type, default=0, help="seed of model and envs")
    parser.add_argument("--n-envs", type=positive_int, default=None, help="override n_envs")
    parser.add_argument("--out", type=Path, default=None, help="run folder (default runs/ALGO)")
    parser.add_argument(
        "--resume",
        default=None,
        help="checkpoint .zip, run folder or pretrained:NAME to continue (checked as "
        "evaluate checks it: manifest, statistics)",
    )
    parser.add_argument(
        "--eval-freq",
        type=nonneg_int,
        default=25_000,
        help="env steps between evaluations (0: off)",
    )
    parser.add_argument(
        "--eval-episodes", type=positive_int, default=5, help="episodes per evaluation"
    )
    parser.add_argument(
        "--save-freq",
        type=nonneg_int,
        default=50_000,
        help="env steps between checkpoints (0: off)",
    )
    parser.add_argument(
        "--max-episode-steps",
        type=positive_int,
        default=None,
        help="shorter episodes (gym.make kwarg)",
    )
    parser.add_argument(
        "--save-replay-buffer", action="store_true", help="SAC/TD3: save the replay buffer too"
    )
    parser.add_argument("--no-progress-bar", action="store_true", help="no tqdm/rich progress bar")
    parser.add_argument("--verbose", type=int, choices=(0, 1, 2), default=1, help="SB3 verbosity")
    parser.add_argument(
        "--vec-env",
        choices=("subproc", "swcf"),
        default="subproc",
        help="n_envs > 1: SB3's SubprocVecEnv, or swcf (SWCFVectorEnv: one env in this "
        "process, shared memory; no curriculum) (default %(default)s)",
    )
    parser.add_argument(
        "--trust",
        action="store_true",
        help="on --resume, also unpickle (legacy .pkl statistics, replay buffer): only for "
        "run folders you trust (README, Security)",
    )


def available_cores() -> int:
    """CPU cores this process may run on (its affinity mask; ``os.cpu_count()`` where
    there is none)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not on Linux
        return max(os.cpu_count() or 1, 1)


def run(args: argparse.Namespace) -> int:
    """Train; exit code 0, 130 after Ctrl-C (checkpoint saved), 2 on an error (one line)."""
    out = args.out
    if args.resume is not None and out is None and not str(args.resume).startswith("pretrained:"):
        r = Path(args.resume)  # continue in the run folder the checkpoint belongs to
        out = r if r.is_dir() else r.parent
        if out.name in ("checkpoints", "eval"):
            out = out.parent
    if out is None:
        out = Path("runs") / args.algo
    if args.resume is not None:
        what = f"resuming {args.resume}"
    else:
        what = f"config {args.config or f'{args.algo} (shipped)'}"
    # the first line before torch and stable-baselines3 are imported (seconds)
    print(f"swcf train: {args.algo}, {what} → {out}", flush=True)

    import gymnasium as gym

    from agents.run_folder import read_run_config, run_dir_of
    from agents.train import apply_overrides, load_config, parse_block, train

    fail = functools.partial(report_error, "train")
    try:
        prev: dict = {}
        run_dir = out
        if args.resume is not None:
            run_dir = run_dir_of(args.resume)
            try:
                prev = read_run_config(run_dir)
            except FileNotFoundError:
                prev = {}
            if prev.get("algo") not in (None, args.algo):
                return fail(f"{run_dir} was trained with {prev.get('algo')}, not {args.algo}")
        if args.config is None and prev.get("hyperparams") is not None:
            # resume with the run's own hyperparameters and env id
            env_id = args.env_id or str(prev.get("env_id", "SWCF-v0"))
            config = parse_block(
                dict(prev["hyperparams"]), args.algo, env_id, source=str(run_dir / "config.yaml")
            )
        else:
            config = load_config(args.config, args.algo, args.env_id or "SWCF-v0")
        extra = {"max_episode_steps": args.max_episode_steps} if args.max_episode_steps else None
        config = apply_overrides(
            config, timesteps=args.timesteps, n_envs=args.n_envs, env_kwargs=extra
        )
        cores = available_cores()
        if args.n_envs is None and config.n_envs > cores:
            print(
                f"swcf train: n_envs {config.n_envs} of the config capped at {cores}, the "
                f"cores available (--n-envs {config.n_envs} keeps it)",
                file=sys.stderr,
            )
            config = apply_overrides(config, n_envs=cores)
        result = train(
            config,
            out,
            seed=args.seed,
            resume=args.resume,
            eval_freq=args.eval_freq,
            n_eval_episodes=args.eval_episodes,
            save_freq=args.save_freq,
            save_replay_buffer=args.save_replay_buffer,
            progress_bar=False if args.no_progress_bar else None,
            verbose=args.verbose,
            command=_command_line(args),
            trust=args.trust,
            vec_env=args.vec_env,
        )
    except (OSError, ValueError, TypeError, gym.error.Error) as exc:  # e.g. a corrupted file
        return fail(exc)
    if result.non_finite:
        return fail(result.non_finite)
    return 130 if result.interrupted else 0


def _command_line(args: argparse.Namespace) -> list[str]:
    """The equivalent ``swcf train ...`` command (recorded in ``config.yaml``)."""
    cmd = ["swcf", "train"]
    for key, value in sorted(vars(args).items()):
        if key.startswith("_") or key == "command" or value is None or value is False:
            continue
        flag = "--" + key.replace("_", "-")
        cmd += [flag] if value is True else [flag, str(value)]
    return cmd
