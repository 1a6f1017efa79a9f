"""``swcf evaluate``: the paper's metrics of a trained model or a reference policy."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from agents.cli_types import (
    check_writable,
    nonneg_float,
    positive_int,
    report_error,
    seed_type,
    write_text_atomic,
)

REFERENCE_POLICY_NAMES = ("conventional", "pid", "pid_capped", "servo")
"""Keys of :data:`agents.evaluate.REFERENCE_POLICIES` (no SB3 import for ``--help``)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``swcf evaluate``."""
    who = parser.add_mutually_exclusive_group(required=True)
    who.add_argument(
        "--model",
        help="run folder of swcf train (model.zip, config.yaml) or pretrained:NAME "
        "(shipped: sac, td3, ars)",
    )
    who.add_argument("--policy", choices=REFERENCE_POLICY_NAMES, help="a reference policy")
    parser.add_argument(
        "--model-file",
        default=None,
        metavar="PATH",
        help="with --model: the model inside the run folder, e.g. "
        "checkpoints/rl_model_200000_steps.zip or eval/best_model.zip (default model.zip; "
        "the VecNormalize statistics beside it are used)",
    )
    parser.add_argument(
        "--env-id", default=None, help="env id (default: the model's, else SWCF-v0)"
    )
    parser.add_argument(
        "--obstacle-height-mm", type=float, default=None, help="step height, mm (env default 300)"
    )
    parser.add_argument(
        "--episodes", type=positive_int, default=10, help="episodes (seeds S … S+N-1)"
    )
    parser.add_argument("--seed", type=seed_type, default=0, help="seed of the first episode")
    parser.add_argument(
        "--max-episode-steps",
        type=positive_int,
        default=None,
        help="shorter episodes (gym.make kwarg)",
    )
    parser.add_argument(
        "--reset-noise",
        type=nonneg_float,
        default=None,
        metavar="RAD",
        help="leg-angle reset noise, rad (env default: Assumptions.reset_angle_noise; 0: "
        "every seed the same leg pose, the start position still varies by "
        "±reset_position_noise)",
    )
    parser.add_argument(
        "--physics-timestep-ms",
        type=physics_timestep_ms,
        default=None,
        metavar="MS",
        help="MuJoCo timestep, ms (default: the model's, else the env's 1 ms; 0.1–2)",
    )
    parser.add_argument("--stochastic", action="store_true", help="sample actions (models)")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument(
        "--trust",
        action="store_true",
        help="also unpickle what the run folder holds (legacy .pkl statistics, model entries "
        "swcf cannot rebuild): only for run folders you trust (README, Security)",
    )
    parser.add_argument("--no-progress-bar", action="store_true", help="no per-episode bar")


def physics_timestep_ms(text: str) -> float:
    """An ``argparse`` type: a MuJoCo timestep in ms that the env's keyword table accepts
    (range, and a divisor of the control period), checked before any work starts."""
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number of ms, got {text!r}") from exc
    from swcf_env.config import make_config

    try:
        make_config({"physics_timestep": value / 1000.0})
    except (TypeError, ValueError) as exc:
        raise argparse.ArgumentTypeError(f"{text} ms: {exc}") from exc
    return value


def evaluate_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Build the policy and env kwargs from the options and run the evaluation."""
    if args.model is not None:  # a missing folder is told before SB3 and torch load
        from agents.run_folder import existing_run_dir

        existing_run_dir(args.model)
    from agents.evaluate import (
        MODEL_FILE,
        evaluate_policy_episodes,
        load_model,
        reference_policy_env_kwargs,
        reference_policy_factory,
    )
    from swcf_env import ENV_IDS
    from swcf_env.config import other_terrain_keywords

    overrides: dict[str, Any] = {}
    if args.obstacle_height_mm is not None:
        overrides["obstacle_height"] = args.obstacle_height_mm / 1000.0
    if args.max_episode_steps is not None:
        overrides["max_episode_steps"] = args.max_episode_steps
    if getattr(args, "reset_noise", None) is not None:
        overrides["reset_noise_scale"] = args.reset_noise
    if getattr(args, "physics_timestep_ms", None) is not None:
        overrides["physics_timestep"] = args.physics_timestep_ms / 1000.0
    model_file = getattr(args, "model_file", None)
    if args.model is None and model_file is not None:
        raise ValueError("--model-file needs --model (a run folder)")
    if args.model is not None:
        policy: Any = load_model(args.model, trust=args.trust, model_file=model_file or MODEL_FILE)
        env_id = args.env_id or policy.env_id
        from agents.residual import evaluation_kwargs

        # without the run's training aids (height cycle, metric reward, reset noise)
        env_kwargs = {**evaluation_kwargs(policy.env_kwargs), **overrides}
        if env_id != policy.env_id and env_id in ENV_IDS:
            # the model's own keywords of the other terrain (e.g. a step height) do not apply
            for n in other_terrain_keywords(policy.env_kwargs, ENV_IDS[env_id]):
                if n not in overrides:
                    print(f"swcf evaluate: {n} of the model's env not used on {env_id}",
                          file=sys.stderr)  # fmt: skip
                    del env_kwargs[n]
        name = f"{policy.algo}:{args.model}" + (f"/{model_file}" if model_file else "")
    else:
        from agents.run_folder import package_env_ids

        env_id = args.env_id or "SWCF-v0"
        if env_id not in package_env_ids():
            raise ValueError(
                f"--policy {args.policy} acts on the chassis: --env-id must be one of "
                f"{package_env_ids()}, got {env_id!r}"
            )
        env_kwargs = {**reference_policy_env_kwargs(args.policy), **overrides}
        policy = reference_policy_factory(args.policy)
        name = args.policy
    from tqdm import tqdm

    with tqdm(  # shown after 2 s: an error building the env stays the only line
        total=args.episodes,
        unit="episode",
        desc="evaluating",
        disable=args.no_progress_bar,
        delay=2.0,
    ) as bar:

        def progress(rec: dict[str, Any]) -> None:
            bar.set_postfix(seed=rec["seed"], success=rec["success"], refresh=False)
            bar.update(1)

        result = evaluate_policy_episodes(
            policy,
            env_id,
            env_kwargs,
            episodes=args.episodes,
            seed=args.seed,
            deterministic=not args.stochastic,
            on_episode=progress,
        )
    return {"policy": name, "env_id": env_id, "env_kwargs": env_kwargs, **result}


def run(args: argparse.Namespace) -> int:
    """Evaluate, print the table, write ``--json`` (whole, on success only); 2 on an error
    (one line on stderr)."""
    import gymnasium as gym

    try:
        if args.json is not None:  # before the evaluation, not after it
            check_writable(args.json, "--json")
        result = evaluate_from_args(args)
        from agents.evaluate import format_table, to_jsonable

        text = json.dumps(to_jsonable(result), indent=2, allow_nan=False)
    except (OSError, ValueError, TypeError, RuntimeError, gym.error.Error) as exc:
        return report_error("evaluate", exc)
    print(f"{result['policy']} on {result['env_id']} {result['env_kwargs']}")
    print(format_table(result))
    if args.json is not None:
        try:
            write_text_atomic(args.json, text)
        except OSError as exc:
            return report_error("evaluate", f"--json {args.json}: {exc}")
        print(f"wrote {args.json}")
    return 0
