"""Optional numba compilation shared by the fast paths (numba is an optional extra).

``SWCF_NUMBA=0`` in the environment switches every compiled path off; then, or without
numba, callers keep their plain-Python/numpy code.
"""

from __future__ import annotations

import hashlib
import inspect
import os
import types
from collections.abc import Callable
from typing import Any

_REGISTERED: set[Callable[..., Any]] = set()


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


def jit_composed(function: Callable[..., Any], *callees: Callable[..., Any]) -> Any | None:
    """``function`` compiled by ``numba.njit(cache=True)`` with the plain functions it calls
    (``callees``, from any module) compiled into it, or ``None`` as :func:`jit_all`.

    Numba keys its on-disk cache by the stamp of ``function``'s own file only; the
    compiled copy is named after a hash of every source involved, so an edited callee is
    never served from a stale cache. ``function`` itself stays the plain function."""
    if not enabled():
        return None
    try:
        import numba
        from numba.extending import register_jitable

        for f in callees:
            if f not in _REGISTERED:
                register_jitable(f)
                _REGISTERED.add(f)
        src = "".join(inspect.getsource(f) for f in (function, *callees)) + numba.__version__
        copy = types.FunctionType(
            function.__code__, function.__globals__, function.__name__,
            function.__defaults__, function.__closure__,
        )  # fmt: skip
        copy.__qualname__ = (
            f"{function.__qualname__}_{hashlib.sha256(src.encode()).hexdigest()[:16]}"
        )
        copy.__module__ = function.__module__
        return numba.njit(cache=True)(copy)
    except Exception:  # noqa: BLE001 - optional accelerator: any failure → Python path
        return None
