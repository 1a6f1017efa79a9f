"""``swcf demo``'s progress bar counts the control steps the episodes really run."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from agents import demo


@pytest.mark.parametrize(("policy", "period_s"), [("hold", 0.02), ("conventional", 0.01)])
def test_a_full_episode_calls_on_step_episode_steps_times(policy: str, period_s: float) -> None:
    """On flat ground the episode runs to the env's 11-s truncation: that many control
    steps at the policy's period (the hold pose at 50 Hz, the valve schedule at 100 Hz)."""
    calls: list[None] = []
    trace = demo.run_episode(policy, 0.0, seed=0, on_step=lambda: calls.append(None))
    assert len(calls) == demo.episode_steps(policy) == round(11.0 / period_s)
    assert trace.time_s[-1] == pytest.approx(11.0)


def test_the_demo_bar_ends_at_its_total_and_prints_the_rates(tmp_path: Path) -> None:
    """PID and conventional at 100 Hz, the held legs at 50 Hz: 1100 + 1100 + 550 steps, and
    two rate seeds of the PID and the open loop (2 × 1100 each): the bar never passes its
    total and ends on it. The rate table shows the means of the same seeds evaluated
    directly (:func:`agents.benchmark.reference_cis`)."""
    from agents.benchmark import reference_cis

    proc = subprocess.run(
        [sys.executable, "-m", "agents.cli", "demo", "--no-411", "--no-render", "--seeds", "2",
         "--out", str(tmp_path / "demo")],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    states = [(int(n), int(t)) for n, t in re.findall(r"simulating:.*?(\d+)/(\d+)", proc.stderr)]
    assert states, proc.stderr[-2000:]
    total = 2750 + 2 * 2200
    assert all(t == total and n <= t for n, t in states), states
    assert states[-1] == (total, total)
    assert "The same over seeds 0–1, mean [95 % BCa]" in proc.stdout
    pid = reference_cis("pid", 0.30, 2)["com_fluctuation_mm"]
    row = next(ln for ln in proc.stdout.splitlines() if ln.startswith("CoM vertical") and "[" in ln)
    assert f"{pid['mean']:.2f} [{pid['lo']:.2f}, {pid['hi']:.2f}]" in row


def test_demo_seeds_one_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    from agents.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["demo", "--seeds", "1"])
    assert exc.value.code == 2
    assert "--seeds" in capsys.readouterr().err
