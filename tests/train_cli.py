"""Test helper: run ``swcf train`` in its own process group and Ctrl-C it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def default_sigint() -> None:
    """``preexec_fn`` of a child that is to be Ctrl-C'd: SIGINT back to its default.

    A process started in the background by a non-interactive shell (``nohup … &``, some
    CI runners) inherits SIGINT ignored, and Python installs no KeyboardInterrupt handler
    for an ignored SIGINT: the child would never see the test's Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def interrupt_training(
    algo: str, env_id: str, config: Path, out: Path, after_s: float
) -> tuple[subprocess.CompletedProcess, float]:
    """Start ``swcf train`` (no evaluation, no checkpoints but the interrupt's), wait until
    its ``config.yaml`` exists (written just before learning starts) and ``after_s`` more,
    send SIGINT to its whole process group (what Ctrl-C in a terminal does) and wait.

    :returns: the finished process (text output) and the seconds from SIGINT to exit.
    """
    cmd = [sys.executable, "-m", "agents.cli", "train", "--algo", algo, "--env-id", env_id,
           "--config", str(config), "--out", str(out), "--eval-freq", "0",
           "--save-freq", "0", "--verbose", "0", "--no-progress-bar"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=default_sigint)  # fmt: skip
    deadline = time.monotonic() + 120
    while not (out / "config.yaml").is_file() and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(after_s)
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    done = subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)
    return done, time.monotonic() - t0
