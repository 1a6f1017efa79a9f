"""The ``swcf`` command line: ``swcf paper``, ``swcf docs``, ``swcf model`` ...

Each subcommand lives in its own module; this file only wires them up and
imports them lazily, so ``swcf --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence

# name -> (module, help).  A module provides add_arguments(parser) and run(args) -> int.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "paper": ("agents.cmd_paper", "print the paper-reproduction table (every number computed)"),
    "docs": ("agents.cmd_paper", "regenerate docs/paper-reproduction.md and docs/assumptions.md"),
    "demo": ("agents.cmd_demo", "the main job: the chassis demo"),
    "model": ("swcf_env.model.cli", "write the generated MJCF or render a side view"),
    "config": ("agents.cmd_config", "print or write a shipped config (rl_zoo3 format)"),
    "train": ("agents.cmd_train", "train PPO/SAC/TD3/ARS from an rl_zoo3-format config"),
    "evaluate": ("agents.cmd_evaluate", "paper metrics of a trained model or a reference policy"),
    "benchmark": ("agents.cmd_benchmark", "trained agents vs PID/conventional over step heights"),
    "bench": ("agents.cmd_bench", "performance suite: mj_step, SWCF/Ant rates, PID, PPO fps"),
    "curve": ("agents.cmd_curve", "learning curves of training runs with the PID's level"),
}


def _load(module: str, name: str) -> tuple[Callable, Callable]:
    mod = importlib.import_module(module)

    def own(attr: str) -> Callable | None:  # defined in that module, not imported into it
        fn = getattr(mod, attr, None)
        return fn if fn is not None and getattr(fn, "__module__", None) == mod.__name__ else None

    add = own(f"add_{name}_arguments") or mod.add_arguments
    run = own(f"run_{name}") or mod.run
    return add, run


def build_parser(command: str | None = "*") -> argparse.ArgumentParser:
    """The argument parser; only ``command``'s module is imported (``"*"``: every one,
    ``None``: none, for ``swcf --help``/``--version``)."""
    from swcf_env import __version__

    parser = argparse.ArgumentParser(
        prog="swcf", description="swcf-env: the SWC&F forestry chassis in MuJoCo."
    )
    parser.add_argument("--version", action="version", version=f"swcf-env {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        if command not in ("*", name):
            sub.add_parser(name, help=help_text, description=help_text)
            continue
        try:
            add, run = _load(module, name)
        except ModuleNotFoundError as exc:  # a layer that is not built yet
            if exc.name and exc.name.startswith(("agents", "swcf_env")):
                continue
            raise
        p = sub.add_parser(name, help=help_text, description=help_text)
        add(p)
        p.set_defaults(_run=run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``swcf`` console script: exit 0, 2 on an error (a message),
    130 after Ctrl-C."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    try:
        parser = build_parser(command if command in SUBCOMMANDS else None)
        args = parser.parse_args(argv)
        if not hasattr(args, "_run"):
            parser.print_help()
            return 2
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("swcf: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # an unwritable --out, a full disk …: a message, not a traceback
        flat = " ".join(str(exc).split())
        print(f"swcf {command or ''}: {flat}".replace("  ", " "), file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
