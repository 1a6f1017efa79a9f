"""Reference policies (the paper's PID and conventional controllers) and the
SB3 training, evaluation and benchmark tools built on :mod:`swcf_env`.

``agents.PIDPolicy``, ``agents.CappedPIDPolicy``, ``agents.OpenLoopPolicy`` and
``agents.ServoPolicy`` are imported on first use (so the ``swcf`` command line starts
fast)."""

from __future__ import annotations

from typing import Any

__all__ = ["CappedPIDPolicy", "OpenLoopPolicy", "PIDPolicy", "ServoPolicy"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from agents import policies

        return getattr(policies, name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
