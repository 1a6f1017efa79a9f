"""Sweep of the assumed chassis CoM position (``Assumptions.chassis_com_x``) for the PID
crossing: the evidence behind the value in ``docs/assumptions.md``.

Usage: ``python -m benchmarks.com_sweep [--com-x -0.55 -0.45 ...] [--seeds 5]``; prints a
markdown table (success of 5 seeds with 0.01 rad reset noise, mean frame pitch swing and
CoM fluctuation at 300 and 411.1 mm).  Each value runs in its own process: the
assumption is read when the model is built, so the process patches it before
``swcf_env`` builds anything.  About 20 s per value on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

HEIGHTS = (0.30, 0.4111)

_CHILD = """
import json, sys
from swcf_env.params import ASSUMPTIONS
object.__setattr__(ASSUMPTIONS, "chassis_com_x", float(sys.argv[1]))
from agents.policies import SequenceConfig
from benchmarks.sequence_sweep import episode
out = {}
for h in (0.30, 0.4111):
    ms = [episode(SequenceConfig(), h, seed) for seed in range(int(sys.argv[2]))]
    out[str(h)] = [(bool(m["success"]), m["swing_z_deg"], m["com_fluctuation_mm"]) for m in ms]
print(json.dumps(out))
"""


def sweep_one(com_x: float, seeds: int) -> dict[str, list[tuple[bool, float, float]]]:
    """PID episodes at 300 and 411.1 mm with the CoM at ``com_x`` (m), in a subprocess."""
    root = Path(__file__).resolve().parent.parent  # the checkout: benchmarks importable
    res = subprocess.run(
        [sys.executable, "-c", _CHILD, repr(com_x), str(seeds)],
        check=True, capture_output=True, text=True, cwd=root,
    )  # fmt: skip
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--com-x", type=float, nargs="+",
        default=[-0.55, -0.45, -0.40, -0.37, -0.35, -0.33, -0.30],
        help="CoM positions to try, m along x from the base origin",
    )  # fmt: skip
    ap.add_argument("--seeds", type=int, default=5, help="seeds per height (default 5)")
    args = ap.parse_args(argv)
    print("| CoM x (m) | 300 mm success | 300 mm swing Z (°) | 300 mm CoM (mm) "
          "| 411.1 mm success | 411.1 mm swing Z (°) | 411.1 mm CoM (mm) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for com_x in args.com_x:
        res = sweep_one(com_x, args.seeds)
        cells = []
        for h in HEIGHTS:
            rows = res[str(h)]
            ok = sum(r[0] for r in rows)
            cells += [
                f"{ok}/{len(rows)}",
                f"{sum(r[1] for r in rows) / len(rows):.1f}",
                f"{sum(r[2] for r in rows) / len(rows):.0f}",
            ]
        print(f"| {com_x:+.2f} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
