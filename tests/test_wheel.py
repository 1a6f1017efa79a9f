"""The installed wheel is the product: build it, install it into a fresh venv, and run
the README's commands from an empty folder (``.ci/run`` stage 2; a few minutes)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from wheel_venv import ROOT, install_wheel
from wheel_venv import run as _run

pytestmark = pytest.mark.extras


def test_wheel_in_a_fresh_venv_runs_from_an_empty_folder(tmp_path: Path) -> None:
    bin_ = install_wheel(tmp_path)  # no extras
    src = tmp_path / "src"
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
