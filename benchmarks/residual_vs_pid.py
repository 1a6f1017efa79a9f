"""A residual agent (``SWCF-Residual-v0``, agents/residual.py) against the PID it corrects,
on the same seeds (issue #18, item 2).

Usage: ``python -m benchmarks.residual_vs_pid RUN_DIR|pretrained:ALGO [--seeds 20] [--heights-mm 300
411.1] [--out DIR]``; evaluates the run's ``model.zip`` (or ``--model-file``) with the run's
own env keywords (e.g. ``residual_scale``) and the Table 3 PID on seeds 0…N−1 at each
height (default reset noise for both), and writes ``residual_vs_pid.json`` and ``.md`` to
``--out`` (default: the run folder): success, CoM fluctuation (mm) and pitch swing (deg)
with their 95 % BCa intervals (:func:`agents.benchmark.bootstrap_ci`), and whether the
agent's interval lies below the PID's mean.  ``--prior-gain K`` (no RUN_DIR) evaluates the
fixed residual instead: the residual env's prior ``clip(K·(feedforward − PID), −1, 1)``
with the agent's action held at zero (scale 0.2).  About 12 s per episode pair on 2 cores.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import mujoco

from agents.benchmark import bootstrap_ci
from agents.evaluate import evaluate_policy_episodes, load_model, reference_policy_factory
from agents.policies import PIDPolicy
from agents.residual import RESIDUAL_ENV_ID, ZeroResidual, check_prior_gain, evaluation_kwargs
from agents.safe_load import PRETRAINED_PREFIX

METRICS = ("success", "com_fluctuation_mm", "swing_z_deg", "swing_x_deg")
"""Compared per episode (1, mm, deg, deg); the issue's targets are the first three, the
roll swing is reported beside them."""


def agent_under_test(
    run_dir: Path | None, model_file: str, prior_gain: float | None
) -> tuple[Any, str, dict[str, Any]]:
    """(policy, env id, evaluation env keywords) of a run folder's model (or
    ``pretrained:<algo>``), or of the fixed residual ``prior_gain``
    (:class:`agents.residual.ZeroResidual` on ``SWCF-Residual-v0``)."""
    if prior_gain is not None:
        return ZeroResidual, RESIDUAL_ENV_ID, {"prior_gain": prior_gain}
    assert run_dir is not None
    loaded = load_model(run_dir, model_file=model_file)
    return loaded, loaded.env_id, evaluation_kwargs(loaded.env_kwargs)


def compare(agent: tuple[Any, str, dict[str, Any]], seeds: int, height_m: float) -> dict[str, Any]:
    """Agent (:func:`agent_under_test`) and PID on seeds 0…``seeds``−1 at ``height_m`` (m):
    per-metric mean and CI."""
    policy, env_id, kwargs = agent
    kwargs = {**kwargs, "obstacle_height": height_m}
    agent_res = evaluate_policy_episodes(policy, env_id, kwargs, episodes=seeds)
    pid = evaluate_policy_episodes(
        reference_policy_factory("pid"),
        "SWCF-v0",
        {"obstacle_height": height_m, **PIDPolicy.env_kwargs},
        episodes=seeds,
    )
    out: dict[str, Any] = {"height_m": height_m, "seeds": seeds}
    for who, res in (("agent", agent_res), ("pid", pid)):
        eps = res["episodes"]
        out[who] = {m: bootstrap_ci([float(e[m]) for e in eps]) for m in METRICS}
    for m in METRICS[1:3]:
        out[f"{m}_agent_below_pid"] = bool(out["agent"][m]["hi"] < out["pid"][m]["mean"])
    out["success_at_least_pid"] = bool(
        out["agent"]["success"]["mean"] >= out["pid"]["success"]["mean"]
    )
    return out


def to_markdown(rows: list[dict[str, Any]], name: str) -> str:
    """The comparison of agent ``name`` as a markdown table."""
    lines = [
        f"Residual agent {name} against the Table 3 PID (same seeds; 95 % BCa intervals, "
        f"MuJoCo {mujoco.__version__}).",
        "",
        "| step (mm) | seeds | success agent / PID | CoM fluctuation agent / PID (mm) "
        "| pitch swing agent / PID (deg) | roll swing agent / PID (deg) "
        "| agent below PID (CoM, pitch) |",
        "|---|---|---|---|---|---|---|",
    ]

    def cell(ci: dict[str, Any], digits: int) -> str:
        return f"{ci['mean']:.{digits}f} [{ci['lo']:.{digits}f}, {ci['hi']:.{digits}f}]"

    for r in rows:
        a, p = r["agent"], r["pid"]
        lines.append(
            f"| {1e3 * r['height_m']:g} | {r['seeds']} | {a['success']['mean']:.2f} / "
            f"{p['success']['mean']:.2f} | {cell(a['com_fluctuation_mm'], 1)} / "
            f"{cell(p['com_fluctuation_mm'], 1)} | {cell(a['swing_z_deg'], 2)} / "
            f"{cell(p['swing_z_deg'], 2)} | {cell(a['swing_x_deg'], 2)} / "
            f"{cell(p['swing_x_deg'], 2)} | {r['com_fluctuation_mm_agent_below_pid']}, "
            f"{r['swing_z_deg_agent_below_pid']} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path, nargs="?", default=None,
                    help="swcf train run folder (SWCF-Residual-v0) or pretrained:ALGO")  # fmt: skip
    ap.add_argument("--model-file", default="model.zip", help="model inside the run folder")
    ap.add_argument("--seeds", type=int, default=20, help="seeds per height (default 20)")
    ap.add_argument("--heights-mm", type=float, nargs="+", default=[300.0, 411.1],
                    help="step heights, mm")  # fmt: skip
    ap.add_argument("--prior-gain", type=float, default=None,
                    help="evaluate the fixed residual of this prior gain (no RUN_DIR)")  # fmt: skip
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: run_dir)")
    args = ap.parse_args(argv)
    if args.seeds < 2:
        ap.error(f"--seeds must be ≥ 2 (an interval needs two values), got {args.seeds}")
    if (args.run_dir is None) == (args.prior_gain is None):
        ap.error("give either RUN_DIR or --prior-gain")
    if args.prior_gain is not None:
        try:
            check_prior_gain(args.prior_gain)
        except ValueError as exc:
            ap.error(str(exc))
        if args.out is None:
            ap.error("--prior-gain needs --out")
        name = f"fixed prior (prior_gain {args.prior_gain:g}, a = 0)"
    else:
        name = f"`{args.run_dir}`"
        if str(args.run_dir).startswith(PRETRAINED_PREFIX) and args.out is None:
            ap.error(f"{args.run_dir} is a shipped agent: give --out")
    try:
        agent = agent_under_test(args.run_dir, args.model_file, args.prior_gain)
    except (FileNotFoundError, ValueError) as exc:
        ap.error(str(exc))
    rows = []
    for h in args.heights_mm:
        rows.append(compare(agent, args.seeds, h / 1e3))
        print(to_markdown(rows[-1:], name), flush=True)
    out = args.out or args.run_dir
    out.mkdir(parents=True, exist_ok=True)
    (out / "residual_vs_pid.json").write_text(json.dumps(rows, indent=2) + "\n")
    (out / "residual_vs_pid.md").write_text(to_markdown(rows, name))
    print(f"wrote {out / 'residual_vs_pid.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
