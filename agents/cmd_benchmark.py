"""``swcf benchmark``: trained agents vs the PID and conventional baselines over step heights."""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.cli_types import nonneg_float, positive_int, report_error, seed_type
from agents.cmd_train import ALGO_NAMES

HEIGHTS_MM = (100.0, 200.0, 300.0, 411.1, 450.0)
"""Default ``--heights-mm`` (:data:`agents.benchmark.DEFAULT_HEIGHTS_MM`, tested equal)."""


def _csv(kind: type) -> object:
    def parse(text: str) -> list:
        try:
            return [kind(x) for x in text.split(",") if x.strip()]
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"expected comma-separated {kind.__name__}s") from exc

    return parse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``swcf benchmark``."""
    parser.add_argument(
        "--algos", type=_csv(str), default=list(ALGO_NAMES), help="comma-separated: ppo,sac,td3,ars"
    )
    parser.add_argument(
        "--models-dir",
        type=Path,
        default=Path("runs"),
        help="folder with one run per algo (DIR/ppo/...); agents/pretrained/ is searched too",
    )
    parser.add_argument(
        "--heights-mm",
        type=_csv(float),
        default=list(HEIGHTS_MM),
        help="comma-separated step heights, mm",
    )
    parser.add_argument(
        "--seeds",
        type=positive_int,
        default=20,
        help="episodes (seeds) per policy×height; the 95 %% BCa intervals want ≥ 20 "
        "(default %(default)s)",
    )
    parser.add_argument("--seed", type=seed_type, default=0, help="first seed")
    parser.add_argument("--out", type=Path, default=Path("out/benchmark"), help="output folder")
    parser.add_argument("--env-id", default="SWCF-v0", help="env id for the baselines")
    parser.add_argument(
        "--include-baselines",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also evaluate the PID and conventional policies",
    )
    parser.add_argument(
        "--max-episode-steps", type=positive_int, default=None, help="shorter episodes"
    )
    parser.add_argument(
        "--reset-noise",
        type=nonneg_float,
        default=None,
        metavar="RAD",
        help="reset_noise_scale (rad) of every env (default: the env's own, 0.01 rad, "
        "so that seeds differ; 0: every seed the same leg pose, the start position still "
        "varies by ±reset_position_noise)",
    )
    parser.add_argument(
        "--no-pretrained", action="store_true", help="do not look in agents/pretrained/"
    )
    parser.add_argument("--no-plots", action="store_true", help="tables only")
    parser.add_argument("--no-progress-bar", action="store_true", help="no per-episode bar")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; 2 on a usage error."""
    import gymnasium as gym

    from agents.benchmark import run_benchmark

    overrides: dict = {}
    if args.reset_noise is not None:
        overrides["reset_noise_scale"] = args.reset_noise
    if args.max_episode_steps:
        overrides["max_episode_steps"] = args.max_episode_steps
    try:
        run_benchmark(
            args.algos,
            args.models_dir,
            args.heights_mm,
            args.seeds,
            args.out,
            include_baselines=args.include_baselines,
            search_pretrained=not args.no_pretrained,
            env_id=args.env_id,
            env_overrides=overrides or None,
            seed=args.seed,
            plots=not args.no_plots,
            progress=not args.no_progress_bar,
        )
    except (OSError, ValueError, TypeError, gym.error.Error) as exc:
        return report_error("benchmark", exc)
    print((args.out / "benchmark.md").read_text())
    return 0
