"""Test helper: a shipped agent's SHA256SUMS manifest checked with hashlib alone."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path


def assert_manifest_lists(folder: Path, names: Iterable[str], manifest: str = "SHA256SUMS") -> None:
    """Each of ``names`` is listed in ``folder/manifest`` (``sha256sum`` format) with the
    SHA-256 of its bytes, computed here independently of the loader."""
    listed = dict(
        reversed(line.split("  ", 1)) for line in (folder / manifest).read_text().splitlines()
    )
    for name in names:
        assert listed[name] == hashlib.sha256((folder / name).read_bytes()).hexdigest(), name
