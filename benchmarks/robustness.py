"""Success under perturbed physics and sensors (issue #18, item 6): the PID, the open loop
and trained runs on the same seeds, from the env's domain-randomisation and fault options.

Usage: ``python -m benchmarks.robustness [RUN_DIR ...] [--seeds 20] [--heights-mm 300
411.1] [--out docs/benchmark]``; ``pretrained:td3`` is a run too. Writes
``robustness.json`` and ``robustness.md``: success rate with its 95 % BCa interval
(:func:`agents.benchmark.bootstrap_ci`) per policy, condition and height.

Conditions (:data:`CONDITIONS`; the env's keywords, nothing else changes):

* ``nominal`` — the default env (reset noise 0.01 rad);
* ``friction ±20 %`` — ``domain_randomization={"friction": 0.2}``: every episode draws the
  tyre–ground friction uniformly within ±20 % of its nominal value;
* ``supply pressure ±20 %`` — ``domain_randomization={"supply_pressure": 0.2}``;
* ``sensor noise`` — the ``sensor`` fault in ``"noise"`` mode for the whole episode:
  Gaussian noise of 0.5° (8.7 mrad) on the six leg angles and 1 mm on the six cylinder
  lengths, each control step.

About 5 s per episode on one core.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from agents.benchmark import bootstrap_ci
from agents.evaluate import (
    evaluate_policy_episodes,
    load_model,
    reference_policy_env_kwargs,
    reference_policy_factory,
)
from agents.residual import evaluation_kwargs
from swcf_env.versions import resolved_versions, versions_line

SENSOR_NOISE = [
    {"observations": ["leg_angles"], "mode": "noise", "noise_std": math.radians(0.5)},
    {"observations": ["cylinder_lengths"], "mode": "noise", "noise_std": 1e-3},
]
"""The sensor-noise condition: 0.5° on the leg angles, 1 mm on the cylinder lengths."""

CONDITIONS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "friction ±20 %": {"domain_randomization": {"friction": 0.2}},
    "supply pressure ±20 %": {"domain_randomization": {"supply_pressure": 0.2}},
    "sensor noise": {"faults": {"sensor": SENSOR_NOISE}},
}
"""Condition name → env keywords added to each policy's own."""

BASELINES = ("pid", "conventional")
"""Reference policies always in the table (agents.policies names)."""


def _policies(
    runs: list[str], baselines: bool = True
) -> list[tuple[str, Any, str, dict[str, Any]]]:
    """(name, policy or factory, env id, env keywords) of the baselines and ``runs``."""
    out: list[tuple[str, Any, str, dict[str, Any]]] = [
        (n, reference_policy_factory(n), "SWCF-v0", reference_policy_env_kwargs(n))
        for n in (BASELINES if baselines else ())
    ]
    for run in runs:
        loaded = load_model(run)
        out.append((run, loaded, loaded.env_id, evaluation_kwargs(loaded.env_kwargs)))
    return out


def run(
    runs: list[str], seeds: int, heights_mm: list[float], baselines: bool = True
) -> list[dict[str, Any]]:
    """One row per policy × condition × height: success rate and its BCa interval."""
    rows = []
    for name, policy, env_id, kwargs in _policies(runs, baselines):
        for cond, extra in CONDITIONS.items():
            for h in heights_mm:
                env_kwargs = {**kwargs, **extra, "obstacle_height": h / 1e3}
                res = evaluate_policy_episodes(policy, env_id, env_kwargs, episodes=seeds)
                ok = [float(bool(e["success"])) for e in res["episodes"]]
                rows.append(
                    {
                        "policy": name,
                        "condition": cond,
                        "height_mm": h,
                        "seeds": seeds,
                        "success": bootstrap_ci(ok),
                    }  # fmt: skip
                )
                ci = rows[-1]["success"]
                print(f"{name:>28} | {cond:<22} | {h:6.1f} mm | {100 * ci['mean']:5.1f} %",
                      flush=True)  # fmt: skip
    return rows


def to_markdown(rows: list[dict[str, Any]]) -> str:
    """Success (%) [95 % BCa] per policy (rows) and condition × height (columns)."""
    conds = list(dict.fromkeys(r["condition"] for r in rows))
    heights = list(dict.fromkeys(r["height_mm"] for r in rows))
    cols = [(c, h) for c in conds for h in heights]
    lines = [
        "| policy | " + " | ".join(f"{c}, {h:g} mm" for c, h in cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    for name in dict.fromkeys(r["policy"] for r in rows):
        cells = []
        for c, h in cols:
            r = next(
                x for x in rows if (x["policy"], x["condition"], x["height_mm"]) == (name, c, h)
            )
            s = r["success"]
            cells.append(f"{100 * s['mean']:.0f} [{100 * s['lo']:.0f}, {100 * s['hi']:.0f}]")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="*", help="run folders of swcf train, or pretrained:ALGO")
    ap.add_argument("--seeds", type=int, default=20, help="seeds per cell (default 20)")
    ap.add_argument("--heights-mm", type=float, nargs="+", default=[300.0, 411.1],
                    help="step heights, mm")  # fmt: skip
    ap.add_argument("--out", type=Path, default=Path("docs/benchmark"), help="output folder")
    ap.add_argument("--name", default="robustness", help="file name of the outputs (no suffix)")
    ap.add_argument("--no-baselines", action="store_true", help="only the given runs")
    args = ap.parse_args(argv)
    if args.seeds < 2:
        ap.error(f"--seeds must be ≥ 2 (an interval needs two values), got {args.seeds}")
    if args.no_baselines and not args.runs:
        ap.error("--no-baselines needs at least one run")
    rows = run(args.runs, args.seeds, args.heights_mm, baselines=not args.no_baselines)
    args.out.mkdir(parents=True, exist_ok=True)
    md = to_markdown(rows)
    command = ["python -m benchmarks.robustness", *args.runs, f"--seeds {args.seeds}"]
    if args.no_baselines:
        command.append("--no-baselines")
    if args.name != "robustness":
        command.append(f"--name {args.name}")
    versions = resolved_versions()
    report = {"command": " ".join(command), "versions": versions, "rows": rows}
    (args.out / f"{args.name}.json").write_text(json.dumps(report, indent=2) + "\n")
    (args.out / f"{args.name}.md").write_text(
        "Success (%) with 95 % BCa intervals over seeds 0…N−1 "
        f"({args.seeds} per cell): `{' '.join(command)}`.\n\n"
        f"Versions: {versions_line(versions)}.\n\n" + md
    )
    print(md)
    print(f"wrote {args.out / (args.name + '.md')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
