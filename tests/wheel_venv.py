"""The wheel built from a copy of the checkout and installed into a fresh venv: shared by
the tests that run the product as a user gets it (``tests/test_wheel.py``,
``tests/test_docs_snippets.py``; ``.ci/run`` stage 2)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# not copied to the build's source tree: venvs, run and build outputs, caches
_NOT_SOURCE = shutil.ignore_patterns(
    ".git", ".venv*", "runs", "out", "build", "dist", "*.egg-info", "__pycache__", ".*_cache"
)


def clean_env(**extra: str) -> dict[str, str]:
    """This process's environment without what points into the checkout or its venv."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return {**env, **extra}


def run(
    cmd: list[str], cwd: Path, timeout: int = 900, check: bool = True
) -> subprocess.CompletedProcess:
    """Run ``cmd`` in ``cwd`` (clean environment); with ``check``, assert exit 0."""
    proc = subprocess.run(
        cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=clean_env()
    )
    if check:
        assert proc.returncode == 0, f"{cmd}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def install_wheel(tmp_path: Path, extras: str = "") -> Path:
    """Build the wheel from a copy of the checkout (setuptools writes build/ and
    *.egg-info into the tree it builds, which other .ci/run lanes' editable installs of
    the checkout also write), install it with ``extras`` (e.g. ``"train,video"``) into a
    fresh venv after torch's CPU wheel; return the venv's ``bin`` folder."""
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=_NOT_SOURCE)
    dist = tmp_path / "dist"
    run([sys.executable, "-m", "build", "--wheel", "--outdir", str(dist), str(src)], tmp_path)
    (wheel,) = dist.glob("swcf_env-*.whl")
    venv = tmp_path / "venv"
    run([sys.executable, "-m", "venv", str(venv)], tmp_path)
    pip = str(venv / "bin" / "pip")
    run([pip, "install", "-q", "torch==2.13.0"], tmp_path)
    run([pip, "install", "-q", f"{wheel}[{extras}]" if extras else str(wheel)], tmp_path)
    return venv / "bin"
