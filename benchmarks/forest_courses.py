"""Reference policies and agents on seeded forest courses (``SWCF-Forest-v1``; issue #18,
item 4).

Usage: ``python -m benchmarks.forest_courses [--seeds 20] [--policies pid conventional]
[--models pretrained:sac] [--priors 5] [--out docs/benchmark]``; each policy runs the
courses of seeds 0…N−1 (a new course per seed), and the command writes
``forest_courses.json``, ``.md`` (success rate with its 95 % BCa interval, mean CoM
fluctuation, per-seed success) and ``forest_courses.png`` (which course each policy
crossed).  A residual run (``SWCF-Residual-v0``) runs over the forest env
(``base_env_id``) with its own evaluation keywords; ``--priors K`` adds the fixed residual
of prior gain ``K`` (:class:`agents.residual.ZeroResidual`).  About 5 s per episode.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from agents.benchmark import bootstrap_ci
from agents.evaluate import evaluate_policy_episodes, load_model, reference_policy_factory
from agents.policies import PIDPolicy
from agents.residual import RESIDUAL_ENV_ID, ZeroResidual, check_prior_gain, evaluation_kwargs
from swcf_env.versions import resolved_versions, versions_line

ENV_ID = "SWCF-Forest-v1"


PRIOR_PREFIX = "prior:"
"""``prior:K`` names the fixed residual of prior gain ``K``."""


def run(name: str, seeds: int) -> dict[str, Any]:
    """One policy (a reference-policy name, ``prior:K`` or a model folder) on ``seeds``
    courses."""
    if name in ("pid", "conventional", "pid_capped"):
        res = evaluate_policy_episodes(
            reference_policy_factory(name), ENV_ID, dict(PIDPolicy.env_kwargs), episodes=seeds
        )
    elif name.startswith(PRIOR_PREFIX):
        gain = check_prior_gain(float(name[len(PRIOR_PREFIX) :]))
        kwargs = {"base_env_id": ENV_ID, "prior_gain": gain}
        res = evaluate_policy_episodes(ZeroResidual, RESIDUAL_ENV_ID, kwargs, episodes=seeds)
    else:
        model = load_model(name)
        if model.env_id == RESIDUAL_ENV_ID:  # the residual over the forest env
            kwargs = {**evaluation_kwargs(model.env_kwargs), "base_env_id": ENV_ID}
            kwargs.pop("obstacle_height", None)  # the course sets its obstacles
            res = evaluate_policy_episodes(model, RESIDUAL_ENV_ID, kwargs, episodes=seeds)
        else:
            res = evaluate_policy_episodes(model, ENV_ID, {}, episodes=seeds)
    eps = res["episodes"]
    return {
        "policy": name,
        "success": [bool(e["success"]) for e in eps],
        "success_rate": bootstrap_ci([float(e["success"]) for e in eps]),
        "com_fluctuation_mm": bootstrap_ci([float(e["com_fluctuation_mm"]) for e in eps]),
    }


def to_markdown(rows: list[dict[str, Any]]) -> str:
    """The results as a markdown table (success per seed as ✓/·)."""
    lines = [
        f"Forest courses (`{ENV_ID}`, seeds 0–{len(rows[0]['success']) - 1}, one course per "
        "seed; 95 % BCa intervals). Written by `python -m benchmarks.forest_courses`.",
        "",
        "| policy | success | CoM fluctuation (mm) | courses crossed (seed 0 → N−1) |",
        "|---|---|---|---|",
    ]
    for r in rows:
        s, c = r["success_rate"], r["com_fluctuation_mm"]
        marks = "".join("✓" if ok else "·" for ok in r["success"])
        lines.append(
            f"| {r['policy']} | {100 * s['mean']:.0f} % [{100 * s['lo']:.0f}, "
            f"{100 * s['hi']:.0f}] | {c['mean']:.1f} [{c['lo']:.1f}, {c['hi']:.1f}] "
            f"| `{marks}` |"
        )
    return "\n".join(lines) + "\n"


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """Which course each policy crossed: one row of squares per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(rows[0]["success"])
    fig, ax = plt.subplots(figsize=(max(6.0, 0.35 * n + 2.0), 0.6 * len(rows) + 1.2))
    for i, r in enumerate(rows):
        for k, ok in enumerate(r["success"]):
            ax.add_patch(plt.Rectangle((k, i), 0.9, 0.8, color="tab:green" if ok else "0.85"))
    ax.set_xlim(0, n)
    ax.set_ylim(0, len(rows))
    ax.set_yticks([i + 0.4 for i in range(len(rows))])
    ax.set_yticklabels([f"{r['policy']} ({100 * r['success_rate']['mean']:.0f} %)" for r in rows])
    ax.set_xticks([k + 0.45 for k in range(n)])
    ax.set_xticklabels([str(k) for k in range(n)], fontsize=7)
    ax.set_xlabel("course seed (green: crossed)")
    ax.set_title(f"{ENV_ID}: courses crossed")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=20, help="courses (seeds 0…N−1), default 20")
    ap.add_argument("--policies", nargs="*", default=["pid", "conventional"],
                    choices=["pid", "conventional", "pid_capped"],
                    help="reference policies")  # fmt: skip
    ap.add_argument("--models", nargs="*", default=["pretrained:sac"],
                    help="run folders of swcf train (or pretrained:ALGO)")  # fmt: skip
    ap.add_argument("--priors", nargs="*", type=float, default=[],
                    help="prior gains K of fixed residuals (agents/residual.py)")  # fmt: skip
    ap.add_argument("--out", type=Path, default=Path("out/forest"), help="output folder")
    args = ap.parse_args(argv)
    if args.seeds < 2:
        ap.error(f"--seeds must be ≥ 2 (an interval needs two values), got {args.seeds}")
    for k in args.priors:
        try:
            check_prior_gain(k)
        except ValueError as exc:
            ap.error(f"--priors: {exc}")
    names = list(args.policies) + list(args.models) + [f"{PRIOR_PREFIX}{k:g}" for k in args.priors]
    if not names:
        ap.error("give at least one of --policies, --models")
    rows = []
    for name in names:
        rows.append(run(name, args.seeds))
        print(to_markdown(rows[-1:]), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    versions = resolved_versions()
    report = {"versions": versions, "rows": rows}
    (args.out / "forest_courses.json").write_text(json.dumps(report, indent=2) + "\n")
    (args.out / "forest_courses.md").write_text(
        to_markdown(rows) + f"\nVersions: {versions_line(versions)}.\n"
    )
    plot(rows, args.out / "forest_courses.png")
    print(f"wrote {args.out / 'forest_courses.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
