"""Argument types of the ``swcf`` subcommands: a bad value is an argparse error (exit 2)."""

from __future__ import annotations

import argparse
import math


def int_at_least(minimum: int) -> object:
    """An ``argparse`` type: an integer ≥ ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from exc
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be ≥ {minimum}, got {value}")
        return value

    parse.__name__ = f"int ≥ {minimum}"
    return parse


seed_type = int_at_least(0)
"""Seeds: integers ≥ 0 (NumPy's seeding range)."""
positive_int = int_at_least(1)
nonneg_int = int_at_least(0)


def nonneg_float(text: str) -> float:
    """An ``argparse`` type: a finite float ≥ 0."""
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from exc
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number ≥ 0, got {text}")
    return value


nonneg_float.__name__ = "float ≥ 0"
