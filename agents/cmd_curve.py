"""``swcf curve``: learning curves of training runs (success rate and CoM fluctuation
against environment steps, from ``RUN/eval/learning_curve.jsonl``) with the PID's level."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.cli_types import nonneg_int, seed_type


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from exc
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1] (a fraction), got {value}")
    return value


def _nonneg_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number ≥ 0, got {text!r}") from exc
    if not value >= 0.0:  # also NaN
        raise argparse.ArgumentTypeError(f"must be ≥ 0, got {value}")
    return value


def _run_dir(path: Path) -> Path:
    """The run folder of a run folder, its ``eval/`` or its log file."""
    folder = path.parent if path.is_file() else path
    return folder.parent if folder.name == "eval" else folder


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``swcf curve``."""
    parser.add_argument(
        "runs",
        nargs="+",
        type=Path,
        help="run folders of swcf train (or their learning_curve.jsonl)",
    )
    parser.add_argument(
        "--out", type=Path, required=True, help="folder for learning_curve.png (created)"
    )
    parser.add_argument(
        "--labels", default=None, help="comma-separated legend labels (default: folder names)"
    )
    parser.add_argument(
        "--pid-success",
        type=_fraction,
        default=None,
        help="the PID's success rate (fraction) for the line; with --pid-com-mm, nothing is run",
    )
    parser.add_argument(
        "--pid-com-mm", type=_nonneg_float, default=None, help="the PID's CoM fluctuation, mm"
    )
    parser.add_argument(
        "--pid-seeds",
        type=nonneg_int,
        default=20,
        help="else compute the PID's level over this many seeds of the first run's "
        "evaluation env (0: no PID line) (default %(default)s)",
    )
    parser.add_argument("--pid-seed", type=seed_type, default=0, help="first seed of those")


def run(args: argparse.Namespace) -> int:
    """Draw the curves; 2 on a missing or malformed log (a message)."""
    import gymnasium as gym

    from agents.learning_curve import pid_level, plot_learning_curve, read_learning_curve
    from agents.residual import RESIDUAL_ENV_ID
    from agents.train import read_run_config

    def fail(msg: object) -> int:
        print(f"swcf curve: {msg}", file=sys.stderr)
        return 2

    labels = [s.strip() for s in args.labels.split(",")] if args.labels else None
    if labels is not None and len(labels) != len(args.runs):
        return fail(f"--labels has {len(labels)} names for {len(args.runs)} runs")
    if (args.pid_success is None) != (args.pid_com_mm is None):
        return fail("give both --pid-success and --pid-com-mm, or neither")
    names = labels or [_run_dir(p).name for p in args.runs]
    if len(set(names)) < len(names):  # two folders of one name: their paths
        names = labels or [str(_run_dir(p)) for p in args.runs]
    curves = {}
    try:
        for name, run_path in zip(names, args.runs, strict=True):
            curves[name] = read_learning_curve(run_path)
    except (OSError, ValueError) as exc:
        return fail(exc)
    pid = None
    label = "PID"
    if args.pid_success is not None:
        pid = {"success_rate": args.pid_success, "com_fluctuation_mm": args.pid_com_mm}
    elif args.pid_seeds > 0:
        try:
            cfg = read_run_config(_run_dir(args.runs[0]))
        except (OSError, ValueError) as exc:
            return fail(f"{exc}; give --pid-success and --pid-com-mm, or --pid-seeds 0")
        env_kwargs = dict((cfg.get("hyperparams") or {}).get("env_kwargs") or {})
        env_id = str(cfg.get("env_id", "SWCF-v0"))
        if env_id == RESIDUAL_ENV_ID:
            env_id = str(env_kwargs.get("base_env_id", "SWCF-v0"))
        try:
            pid = pid_level(env_kwargs, args.pid_seeds, args.pid_seed, env_id=env_id)
        except (ValueError, gym.error.Error) as exc:
            return fail(exc)
        label = f"PID ({args.pid_seeds} seeds)"
        print(
            f"PID over {args.pid_seeds} seeds: success {pid['success_rate']:.0%}, "
            f"CoM fluctuation {pid['com_fluctuation_mm']:.1f} mm"
        )
    try:
        drawn = plot_learning_curve(curves, args.out, pid=pid, pid_label=label)
    except (OSError, ValueError) as exc:
        return fail(exc)
    print(f"wrote {drawn.path}")
    return 0
