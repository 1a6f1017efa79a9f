"""The versions that decide a run's numbers: the simulator, its numerics and the learners.

``python -m swcf_env.versions`` prints them on one line (the CI log's record of what a
fresh install resolved); :func:`resolved_versions` gives them as a mapping, which every
published table (benchmark, robustness, forest courses, paper reproduction) stores beside
its numbers. Reading them imports nothing heavy: package metadata only.
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata

PACKAGES: tuple[str, ...] = (
    "mujoco",
    "numpy",
    "numba",
    "torch",
    "gymnasium",
    "stable-baselines3",
    "sb3-contrib",
    "scipy",
)
"""Distributions whose version can move a published number, in print order."""


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def resolved_versions() -> dict[str, str]:
    """``{distribution: version}`` for :data:`PACKAGES` ("not installed" where absent),
    plus ``python`` and ``cpu`` (the model name: contact arithmetic differs by CPU)."""
    out: dict[str, str] = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    out["python"] = platform.python_version()
    out["cpu"] = _cpu_model()
    return out


def versions_line(versions: dict[str, str] | None = None) -> str:
    """One line, ``mujoco 4.2.0, numpy 2.4.6, …`` (the CPU last)."""
    v = resolved_versions() if versions is None else versions
    return ", ".join(f"{k} {val}" for k, val in v.items())


def main() -> int:
    print(f"resolved versions: {versions_line()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
