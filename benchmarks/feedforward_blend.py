"""The path from the PID to the PID plus feedforward (issue #18, item 2): a fixed residual
``a = clip(k·(feedforward − PID), −1, 1)`` through ``SWCF-Residual-v0`` (scale 0.2, so
the env gets the PID's command moved towards the open-loop schedule's by at most ±2 V)
for gains ``k`` from 0 (the PID) to 5 (the feedforward wherever it lies within ±2 V).

Usage: ``python -m benchmarks.feedforward_blend [--seeds 3] [--gains 0 1 2.5 5]
[--heights-mm 300 411.1] [--out docs/benchmark]``; writes ``feedforward_blend.json`` and
``.md``: success, CoM fluctuation (mm), pitch and roll swing (deg) per gain and height,
means over seeds 0…N−1 (default reset noise). About 5 s per episode.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from agents.residual import make_residual_env
from swcf_env.versions import resolved_versions, versions_line

KEYS = ("success", "com_fluctuation_mm", "swing_z_deg", "swing_x_deg")
"""Reported per episode (1, mm, deg, deg)."""


def blend_episode(height_m: float, gain: float, seed: int) -> dict[str, float]:
    """One episode of the fixed residual ``clip(gain·(feedforward − PID), −1, 1)``: the
    residual env's prior (``prior_gain``) with the agent's action held at zero."""
    env = make_residual_env(obstacle_height=height_m, prior_gain=gain)
    try:
        env.reset(seed=seed)
        zero = np.zeros(env.action_space.shape)
        while True:
            _, _, terminated, truncated, info = env.step(zero)
            if terminated or truncated:
                m = info["episode_metrics"]
                return {k: float(m[k]) for k in KEYS}
    finally:
        env.close()


def run(gains: list[float], heights_mm: list[float], seeds: int) -> list[dict[str, Any]]:
    """One row per gain and height: per-seed values and their means."""
    rows = []
    for h in heights_mm:
        for k in gains:
            eps = [blend_episode(h / 1e3, k, s) for s in range(seeds)]
            row = {"height_mm": h, "gain": k, "seeds": seeds, "episodes": eps}
            row.update({f"mean_{key}": float(np.mean([e[key] for e in eps])) for key in KEYS})
            rows.append(row)
            print(
                f"{h:6.1f} mm  k = {k:4.1f}: success {row['mean_success']:.2f}, CoM "
                f"{row['mean_com_fluctuation_mm']:.1f} mm, pitch {row['mean_swing_z_deg']:.2f}°, "
                f"roll {row['mean_swing_x_deg']:.2f}°",
                flush=True,
            )
    return rows


def to_markdown(rows: list[dict[str, Any]], seeds: int) -> str:
    """The table (means over the seeds)."""
    lines = [
        f"Fixed residual a = clip(k·(feedforward − PID), −1, 1), scale 0.2 "
        f"(`python -m benchmarks.feedforward_blend --seeds {seeds}`); means over seeds "
        f"0…{seeds - 1}. k = 0 is the PID.",
        "",
        "| step (mm) | k | success | CoM fluctuation (mm) | pitch swing (deg) | roll swing (deg) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['height_mm']:g} | {r['gain']:g} | {r['mean_success']:.2f} | "
            f"{r['mean_com_fluctuation_mm']:.1f} | {r['mean_swing_z_deg']:.2f} | "
            f"{r['mean_swing_x_deg']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3, help="seeds per cell (default 3)")
    ap.add_argument("--gains", type=float, nargs="+", default=[0.0, 1.0, 2.5, 5.0],
                    help="blend gains k")  # fmt: skip
    ap.add_argument("--heights-mm", type=float, nargs="+", default=[300.0, 411.1],
                    help="step heights, mm")  # fmt: skip
    ap.add_argument("--out", type=Path, default=Path("docs/benchmark"), help="output folder")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error(f"--seeds must be ≥ 1, got {args.seeds}")
    rows = run(args.gains, args.heights_mm, args.seeds)
    args.out.mkdir(parents=True, exist_ok=True)
    versions = resolved_versions()
    report = {"versions": versions, "rows": rows}
    (args.out / "feedforward_blend.json").write_text(json.dumps(report, indent=2) + "\n")
    md = to_markdown(rows, args.seeds) + f"\nVersions: {versions_line(versions)}.\n"
    (args.out / "feedforward_blend.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
