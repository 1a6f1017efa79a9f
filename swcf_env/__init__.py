"""swcf-env: a MuJoCo Gymnasium environment of the six-swing-arm wheel-legged
forestry chassis (SWC&F) with its electro-hydraulic cylinders in the loop.

``import swcf_env`` registers ``SWCF-v0`` (flat ground and one vertical step) and
``SWCF-Forest-v1`` (a procedural forest course, new per reset) with Gymnasium: at once
when Gymnasium is already imported, else as soon as it is (so ``import swcf_env`` itself
imports neither Gymnasium nor NumPy, and stays fast).
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from typing import Any

from swcf_env._version import __version__
from swcf_env.params import ASSUMPTIONS

EPISODE_STEPS = int(round(ASSUMPTIONS.episode_duration / ASSUMPTIONS.control_period))
"""Control steps per episode at the default frame_skip (11 s at 50 Hz)."""

ENV_IDS: dict[str, str] = {"SWCF-v0": "step", "SWCF-Forest-v1": "forest"}
"""Registered env id → its ``terrain`` keyword."""
AGENT_ENV_IDS: dict[str, str] = {"SWCF-Residual-v0": "agents.residual"}
"""Ids the ``agents`` package registers → the module whose import registers each. Until
then each is a placeholder (:data:`PLACEHOLDER_ENTRY_POINT`) whose ``gym.make`` raises
``gymnasium.error.NameNotFound`` naming that import (this package never imports agents)."""
PLACEHOLDER_ENTRY_POINT = "swcf_env.wrappers:registered_on_import"


def episode_steps(frame_skip: int, timestep: float = ASSUMPTIONS.timestep) -> int:
    """Control steps in one 11-s episode at ``frame_skip`` substeps of ``timestep`` (s)
    (the env truncates there itself)."""
    return int(round(ASSUMPTIONS.episode_duration / (frame_skip * timestep)))


def register_envs() -> None:
    """Register :data:`ENV_IDS` with Gymnasium (idempotent)."""
    from gymnasium.envs.registration import WrapperSpec, register, registry

    for env_id, terrain in ENV_IDS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="swcf_env.env:SWCFEnv",
                max_episode_steps=None,  # the env truncates at 11 s of simulated time
                kwargs={"terrain": terrain},
                # Gymnasium's passive checker breaks every step after a failed first
                # reset (its saved reset data stays None); the env's own checks and
                # tests/test_env.py's check_env runs cover what it checks
                disable_env_checker=True,
                additional_wrappers=(
                    WrapperSpec("EpisodeMetricsInfo", "swcf_env.wrappers:EpisodeMetricsInfo", {}),
                ),
            )
    for env_id, module in AGENT_ENV_IDS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point=PLACEHOLDER_ENTRY_POINT,
                kwargs={"env_id": env_id, "module": module},
                disable_env_checker=True,
            )


class _RegisterOnGymnasiumImport(importlib.abc.MetaPathFinder):
    """Runs :func:`register_envs` right after the ``gymnasium`` package has loaded."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_and_register(module: Any) -> None:
            exec_module(module)
            register_envs()

        spec.loader.exec_module = exec_and_register  # type: ignore[method-assign]
        return spec


if "gymnasium" in sys.modules:
    register_envs()
elif not any(isinstance(f, _RegisterOnGymnasiumImport) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterOnGymnasiumImport())

__all__ = [
    "AGENT_ENV_IDS",
    "ASSUMPTIONS",
    "ENV_IDS",
    "EPISODE_STEPS",
    "PLACEHOLDER_ENTRY_POINT",
    "__version__",
    "episode_steps",
]
