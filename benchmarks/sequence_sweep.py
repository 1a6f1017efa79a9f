"""Sweep of the crossing sequence's parameters (``agents.policies.SequenceConfig``) for
the PID: the evidence behind its defaults.

Usage: ``python -m benchmarks.sequence_sweep [--lead-m ...] [--speed-m-s ...]
[--theta1-fraction ...] [--seeds 2]``; prints a markdown table: successes over
300 and 411.1 mm × seeds (0.01 rad reset noise), mean frame pitch swing and CoM
fluctuation per height.  About 6 s per grid point on a 2-core machine.
"""

from __future__ import annotations

import argparse
import itertools

import gymnasium as gym
import numpy as np

import swcf_env
from agents.policies import PIDPolicy, SequenceConfig

HEIGHTS = (0.30, 0.4111)


def episode(config: SequenceConfig, height_m: float, seed: int) -> dict:
    """One PID episode on a ``height_m`` (m) step; its ``episode_metrics``."""
    kw = dict(PIDPolicy.env_kwargs)
    kw["max_episode_steps"] = swcf_env.episode_steps(kw["frame_skip"])
    env = gym.make("SWCF-v0", obstacle_height=height_m, reset_noise_scale=0.01, **kw)
    pol = PIDPolicy(env, config=config)
    obs, _ = env.reset(seed=seed)
    start = True
    while True:
        act, _ = pol.predict(obs, episode_start=np.array([start]))
        start = False
        obs, _, term, trunc, info = env.step(act)
        if term or trunc:
            break
    env.close()
    return info["episode_metrics"]


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lead-m", type=float, nargs="+", default=[0.4, 0.6, 0.8],
                    help="SequenceConfig.lead_m values, m")  # fmt: skip
    ap.add_argument("--speed-m-s", type=float, nargs="+", default=[0.05, 0.1, 0.15],
                    help="SequenceConfig.cylinder_speed_m_s values, m/s")  # fmt: skip
    ap.add_argument("--theta1-fraction", type=float, nargs="+", default=[0.75, 1.0],
                    help="SequenceConfig.middle_lift_theta1_fraction values")  # fmt: skip
    ap.add_argument("--seeds", type=int, default=2, help="seeds per height (default 2)")
    args = ap.parse_args(argv)
    print("| lead (m) | speed (m/s) | θ1 fraction | success | swing Z 300 / 411.1 (°) "
          "| CoM 300 / 411.1 (mm) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    grid = itertools.product(args.lead_m, args.speed_m_s, args.theta1_fraction)
    for lead, speed, frac in grid:
        cfg = SequenceConfig(
            lead_m=lead, cylinder_speed_m_s=speed, middle_lift_theta1_fraction=frac
        )
        ok, swing, com = 0, [], []
        for h in HEIGHTS:
            ms = [episode(cfg, h, s) for s in range(args.seeds)]
            ok += sum(bool(m["success"]) for m in ms)
            swing.append(sum(m["swing_z_deg"] for m in ms) / len(ms))
            com.append(sum(m["com_fluctuation_mm"] for m in ms) / len(ms))
        n = len(HEIGHTS) * args.seeds
        print(f"| {lead:g} | {speed:g} | {frac:g} | {ok}/{n} | {swing[0]:.1f} / {swing[1]:.1f} "
              f"| {com[0]:.0f} / {com[1]:.0f} |", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
