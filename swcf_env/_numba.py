"""Optional numba compilation shared by the fast paths (numba is an optional extra).

``SWCF_NUMBA=0`` in the environment switches every compiled path off; then, or without
numba, callers keep their plain-Python/numpy code.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any


def enabled() -> bool:
    """False when ``SWCF_NUMBA=0`` is set."""
    return os.environ.get("SWCF_NUMBA", "1") != "0"


def jit_all(*functions: Callable[..., Any]) -> tuple[Any, ...] | None:
    """The functions compiled by ``numba.njit(cache=True)`` (no fast-math: IEEE results
    as in Python), or ``None`` without numba, with ``SWCF_NUMBA=0`` or on any
    compilation error."""
    if not enabled():
        return None
    try:
        import numba

        jit = numba.njit(cache=True)
        return tuple(jit(f) for f in functions)
    except Exception:  # noqa: BLE001 - optional accelerator: any failure → Python path
        return None
