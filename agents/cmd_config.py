"""``swcf config``: print (or write) a shipped rl_zoo3-format config, e.g. for rl_zoo3's
``--conf-file`` after a wheel install; without a name, list them."""

from __future__ import annotations

import argparse
import sys
from importlib import resources
from pathlib import Path


def shipped_configs() -> dict[str, Path]:
    """Name → path of the configs shipped in ``agents/configs`` (package data)."""
    root = Path(str(resources.files("agents") / "configs"))
    return {p.stem: p for p in sorted(root.glob("*.yaml"))}


SHIPPED_CONFIG_DIR = "agents/configs"
"""Where the shipped configs sit in the source tree (the commands in the docs name it)."""


def find_config(spec: str | Path) -> Path:
    """The config file ``spec`` names: an existing file, else a shipped config by name —
    ``residual_ppo``, ``residual_ppo.yaml`` or ``agents/configs/residual_ppo.yaml`` (the
    source-tree path, so the documented commands work from any folder after a wheel
    install).

    :raises FileNotFoundError: neither; the message lists the shipped names.
    """
    path = Path(spec)
    if path.is_file():
        return path
    configs = shipped_configs()
    text = str(spec).replace("\\", "/")
    parent, _, name = text.rpartition("/")
    stem = name[: -len(".yaml")] if name.endswith(".yaml") else name
    if parent in ("", SHIPPED_CONFIG_DIR, f"./{SHIPPED_CONFIG_DIR}") and stem in configs:
        return configs[stem]
    raise FileNotFoundError(
        f"config file not found: {spec} (a YAML file, or a shipped config by name: "
        f"{', '.join(configs)}; swcf config NAME prints one)"
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``swcf config``."""
    parser.add_argument("name", nargs="?", help="config name (e.g. ppo); none: list them")
    parser.add_argument("--out", type=Path, default=None, help="write it here instead")


def run(args: argparse.Namespace) -> int:
    """Print, write or list; 2 on an unknown name or an unwritable ``--out``."""
    configs = shipped_configs()
    if args.name is None:
        width = max(map(len, configs), default=0) + 2
        for name, path in configs.items():
            print(f"{name:<{width}}{path}")
        return 0
    if args.name not in configs:
        print(f"swcf config: no config {args.name!r}; shipped: {sorted(configs)}", file=sys.stderr)
        return 2
    text = configs[args.name].read_text()
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    except OSError as exc:
        print(f"swcf config: --out {args.out}: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}")
    return 0
