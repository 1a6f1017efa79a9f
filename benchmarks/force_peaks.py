"""Where the reference policies' wheel-force peaks come from (issue #15's ≤ 4× target).

Usage: ``python -m benchmarks.force_peaks [--seeds 3] [--heights-mm 300 411.1]``; prints a
markdown table per policy and height (means over seeds 0…N−1, default reset noise):
success, peak wheel normal force (10 ms mean) / static wheel load over the episode and in
each stage of the crossing sequence, the fraction of steps with no wheel in contact
(``airborne_fraction``), and for the front stage the fraction of its steps with both rear
wheels off the ground and the range of the middle wheels' x minus the CoM's x (m, world
frame; > 0: the middle wheels ahead of the CoM).  About 10 s per episode on 2 cores.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import swcf_env  # noqa: F401  (registers the envs)
from agents.policies import STAGES, CappedPIDPolicy, OpenLoopPolicy, PIDPolicy
from agents.task_report import STATIC_WHEEL_LOAD_N
from swcf_env.task import CONTACT_FORCE_N

POLICIES = {"pid": PIDPolicy, "pid_capped": CappedPIDPolicy, "conventional": OpenLoopPolicy}
"""Name → reference-policy class."""


def episode(cls: type, height_m: float, seed: int) -> dict[str, object]:
    """One episode of ``cls`` on a ``height_m`` (m) step: the figures of the table."""
    env = gym.make("SWCF-v0", obstacle_height=height_m, **cls.env_kwargs)
    try:
        pol = cls(env)
        physics = env.unwrapped.physics
        obs, _ = env.reset(seed=seed)
        forces, stages, ahead = [], [], []
        while True:
            act, _ = pol.predict(obs)
            obs, _, term, trunc, info = env.step(act)
            forces.append(info["wheel_normal_force_n"])
            stages.append(pol.sequence.stage)
            if pol.sequence.stage_name == "front_lift":
                wheels = physics.wheel_positions()
                ahead.append(0.5 * (wheels[2, 0] + wheels[3, 0]) - physics.com_position()[0])
            if term or trunc:
                break
    finally:
        env.close()
    f = np.asarray(forces)
    st = np.asarray(stages)
    front = f[st == STAGES.index("front_lift")]
    return {
        "success": bool(info["episode_metrics"]["success"]),
        "peak": float(f.max()) / STATIC_WHEEL_LOAD_N,
        "stage_peak": {
            s: float(f[st == k].max()) / STATIC_WHEEL_LOAD_N
            for k, s in enumerate(STAGES)
            if (st == k).any()
        },
        "airborne": float(info["episode_metrics"]["airborne_fraction"]),
        "rear_off_front_lift": float((front[:, 4:] <= CONTACT_FORCE_N).all(axis=1).mean())
        if len(front)
        else float("nan"),
        "middle_ahead_m": (min(ahead), max(ahead)) if ahead else (float("nan"),) * 2,
    }


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3, help="seeds per cell (default 3)")
    ap.add_argument("--heights-mm", type=float, nargs="+", default=[300.0, 411.1],
                    help="step heights, mm")  # fmt: skip
    ap.add_argument("--policies", nargs="+", choices=sorted(POLICIES), default=list(POLICIES),
                    help="reference policies")  # fmt: skip
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error(f"--seeds must be ≥ 1, got {args.seeds}")
    stage_cols = [s for s in STAGES if s not in ("front_on",)]
    print("| policy | step (mm) | success | peak / static | "
          + " | ".join(stage_cols)
          + " | airborne | rear off, front_lift | middle − CoM x, front_lift (m) |")  # fmt: skip
    print("|---" * (7 + len(stage_cols)) + "|")
    for name in args.policies:
        for h_mm in args.heights_mm:
            runs = [episode(POLICIES[name], h_mm / 1000.0, s) for s in range(args.seeds)]
            per_stage = [
                np.mean([r["stage_peak"].get(s, np.nan) for r in runs]) for s in stage_cols
            ]
            lo = np.mean([r["middle_ahead_m"][0] for r in runs])
            hi = np.mean([r["middle_ahead_m"][1] for r in runs])
            print(f"| {name} | {h_mm:g} | {sum(r['success'] for r in runs)}/{len(runs)} | "
                  f"{np.mean([r['peak'] for r in runs]):.2f} | "
                  + " | ".join(f"{v:.2f}" for v in per_stage)
                  + f" | {np.mean([r['airborne'] for r in runs]):.3f} | "
                  f"{np.mean([r['rear_off_front_lift'] for r in runs]):.0%} | "
                  f"{lo:+.3f} … {hi:+.3f} |", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
