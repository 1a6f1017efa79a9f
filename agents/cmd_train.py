"""``swcf train``: train PPO/SAC/TD3/ARS from an rl_zoo3-format config (see :mod:`agents.train`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.cli_types import nonneg_int, positive_int, seed_type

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
        type=Path,
        default=None,
        help="rl_zoo3-format YAML (default: the shipped agents/configs/ALGO.yaml)",
    )
    parser.add_argument("--env-id", default="SWCF-v0", help="env id block of the config")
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
        "--resume", type=Path, default=None, help="checkpoint .zip or run folder to continue"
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


def run(args: argparse.Namespace) -> int:
    """Train; exit code 0, 130 after Ctrl-C (checkpoint saved), 2 on an error (a message)."""
    import gymnasium as gym

    from agents.train import apply_overrides, load_config, read_run_config, train

    def fail(msg: object) -> int:
        print(f"swcf train: {msg}", file=sys.stderr)
        return 2

    try:
        config = load_config(args.config, args.algo, args.env_id)
    except (OSError, ValueError, gym.error.Error) as exc:
        return fail(exc)
    out = args.out
    if args.resume is not None:
        # The run folder the checkpoint belongs to: its algo must match; default --out.
        r = Path(args.resume)
        run_dir = r if r.is_dir() else r.parent
        if run_dir.name in ("checkpoints", "eval"):
            run_dir = run_dir.parent
        if out is None:
            out = run_dir
        try:
            prev = read_run_config(run_dir)
        except (FileNotFoundError, ValueError):
            prev = {}
        if prev.get("algo") not in (None, args.algo):
            return fail(f"{run_dir} was trained with {prev.get('algo')}, not {args.algo}")
    if out is None:
        out = Path("runs") / args.algo
    extra = {"max_episode_steps": args.max_episode_steps} if args.max_episode_steps else None
    try:
        config = apply_overrides(
            config, timesteps=args.timesteps, n_envs=args.n_envs, env_kwargs=extra
        )
    except ValueError as exc:
        return fail(exc)
    try:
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
    except (OSError, ValueError, gym.error.Error) as exc:  # e.g. a corrupted checkpoint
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
