"""The installed wheel is the product: build it, install it into a fresh venv, and run
the README's commands from an empty folder (``.ci/run`` stage 2; a few minutes)."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.extras
ROOT = Path(__file__).resolve().parent.parent


def _run(cmd: list[str], cwd: Path, timeout: int = 900) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    assert proc.returncode == 0, f"{cmd}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


# not copied to the build's source tree: venvs, run and build outputs, caches
_NOT_SOURCE = shutil.ignore_patterns(
    ".git", ".venv*", "runs", "out", "build", "dist", "*.egg-info", "__pycache__", ".*_cache"
)


def test_wheel_in_a_fresh_venv_runs_from_an_empty_folder(tmp_path: Path) -> None:
    # built from a copy: setuptools writes build/ and *.egg-info into the tree it builds,
    # which other .ci/run lanes' editable installs of the checkout also write
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=_NOT_SOURCE)
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "build", "--wheel", "--outdir", str(dist), str(src)], tmp_path)
    (wheel,) = dist.glob("swcf_env-*.whl")
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], tmp_path)
    pip, bin_ = str(venv / "bin" / "pip"), venv / "bin"
    _run([pip, "install", "-q", "torch==2.13.0"], tmp_path)
    _run([pip, "install", "-q", str(wheel)], tmp_path)
    work = tmp_path / "empty"
    work.mkdir()
    where = _run([str(bin_ / "python"), "-c", "import agents, swcf_env; "
                  "print(agents.__file__); print(swcf_env.__file__)"], work).stdout  # fmt: skip
    assert str(ROOT) not in where and str(src) not in where and "site-packages" in where
    swcf = str(bin_ / "swcf")
    # the default config comes from the wheel's package data
    _run([swcf, "train", "--algo", "ppo", "--timesteps", "2048", "--no-progress-bar"], work)
    assert (work / "runs" / "ppo" / "model.zip").is_file()
    assert (work / "runs" / "ppo" / "vecnormalize.npz").is_file()
    # the shipped agent, by name, checked against its manifest, evaluated from the wheel
    # (whether it crosses is tests/test_pretrained.py's business)
    out = _run([swcf, "evaluate", "--model", "pretrained:td3", "--episodes", "1",
                "--no-progress-bar"], work).stdout  # fmt: skip
    row = next(line.split() for line in out.splitlines() if line.split()[:1] == ["0"])
    assert row[1] in ("yes", "no") and math.isfinite(float(row[2])), out
    demo = _run([swcf, "demo", "--out", str(work / "demo")], work)
    assert (work / "demo").is_dir() and any((work / "demo").glob("*.png")), demo.stdout
    # the plain install has no imageio ([video]): the demo says so instead of failing
    assert "imageio" in demo.stderr or "no OpenGL backend" in demo.stderr
    _run([swcf, "docs"], work)
    assert (work / "docs" / "paper-reproduction.md").is_file()
    assert (work / "docs" / "assumptions.md").is_file()
    site = Path(where.splitlines()[0]).parent.parent
    assert not (site / "docs").exists() and not (site / "configs").exists()
