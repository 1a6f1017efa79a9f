"""Argument types of the ``swcf`` subcommands: a bad value is an argparse error (exit 2)."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import tempfile
from pathlib import Path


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


def report_error(command: str, exc: object) -> int:
    """Print ``swcf COMMAND: message`` on stderr as one line (a long message cut); 2."""
    from agents.run_folder import one_line

    print(f"swcf {command}: {one_line(exc)}", file=sys.stderr)
    return 2


def check_writable(path: Path, option: str) -> None:
    """Fail before the work when ``path`` could not be written: its folder is created and
    a temporary file tried there (and removed); ``path`` itself is not touched.

    :raises OSError: naming ``option`` and ``path``.
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.is_dir():
            raise IsADirectoryError(f"{path} is a folder")
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}."):
            pass
    except OSError as exc:
        raise OSError(f"{option} {path}: {exc}") from exc


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all: a temporary file beside it, then
    ``os.replace`` (an error or Ctrl-C leaves no partial or empty ``path``)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # as open() would create it, not mkstemp's 0600
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
