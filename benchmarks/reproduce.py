"""Rerun the published benchmark and compare it, episode by episode, with the committed one.

Usage: ``python -m benchmarks.reproduce [--published docs/benchmark/benchmark.json]
[--out out/reproduce] [--models-dir runs]`` (``make reproduce-benchmark`` first installs the
versions of ``constraints/published.txt`` in ``.venv-repro``). The rerun uses the published
report's own settings (policies, heights, seeds); a policy whose run folder is not here (the
PPO row's ``runs/ppo`` is not shipped) is reported as missing, not compared.

What to expect (docs/reliability.md, "What changes across machines"): with the recorded
versions on the same CPU every cell is bitwise equal; with other versions or another CPU the
contact arithmetic differs in its last bits and the cells agree only as rates and means
within their intervals.

Exit status 0 when the comparison ran (1 with ``--strict`` when a compared cell differs),
2 on a usage error.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from swcf_env.versions import resolved_versions

PUBLISHED = Path("docs/benchmark/benchmark.json")


def _episodes_key(cell: dict[str, Any]) -> str:
    """A cell's episode records as canonical JSON: equal strings are bitwise-equal episodes."""
    return json.dumps(cell["episodes"], sort_keys=True)


def compare_reports(published: dict[str, Any], rerun: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per published (policy, height) cell: ``status`` ``bitwise`` (every episode's
    record equal), ``differs`` (with both success rates and CoM means) or ``missing``."""
    rerun_cells = {(r["policy"], r["height_mm"]): r for r in rerun["results"]}
    rows = []
    for cell in published["results"]:
        key = (cell["policy"], cell["height_mm"])
        row: dict[str, Any] = {"policy": key[0], "height_mm": key[1]}
        other = rerun_cells.get(key)
        if other is None:
            row["status"] = "missing"
        else:
            a, b = cell["aggregate"], other["aggregate"]
            same = _episodes_key(cell) == _episodes_key(other)
            row.update(
                status="bitwise" if same else "differs",
                success=(a["success_rate"], b["success_rate"]),
                com_fluctuation_mm=(a["com_fluctuation_mm"], b["com_fluctuation_mm"]),
            )
        rows.append(row)
    return rows


def format_rows(rows: list[dict[str, Any]]) -> str:
    """The comparison as a markdown table."""
    lines = [
        "| policy | step (mm) | status | success published → rerun | CoM mm published → rerun |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        if r["status"] == "missing":
            lines.append(f"| {r['policy']} | {r['height_mm']:g} | missing (no run folder) | | |")
            continue
        (s0, s1), (c0, c1) = r["success"], r["com_fluctuation_mm"]
        lines.append(
            f"| {r['policy']} | {r['height_mm']:g} | {r['status']} | "
            f"{100 * s0:.0f} % → {100 * s1:.0f} % | {c0:.1f} → {c1:.1f} |"
        )
    return "\n".join(lines) + "\n"


def spread_table(reports: list[dict[str, Any]]) -> str:
    """The cells of several benchmark reports side by side (one column group per report,
    headed by its MuJoCo version): successes of n, the CoM fluctuation and the frame swings
    as mean [95 % BCa]; ``bitwise`` where every report's episodes are equal."""
    from agents.benchmark import format_ci

    heads = [r["settings"].get("versions", {}).get("mujoco", "?") for r in reports]
    cells = [{(c["policy"], c["height_mm"]): c for c in r["results"]} for r in reports]
    lines = [
        "| policy | step | "
        + " | ".join(f"MuJoCo {h}: success, CoM mm, swing X °, swing Z °" for h in heads)
        + " | episodes |",
        "|---|---|" + "---|" * len(heads) + "---|",
    ]

    for key in cells[0]:
        if not all(key in c for c in cells):
            continue
        row = [c[key] for c in cells]
        groups = []
        for c in row:
            a, ci = c["aggregate"], c["ci"]
            groups.append(
                f"{a['n_success']} of {a['n_episodes']}; {format_ci(ci['com_fluctuation_mm'])}; "
                f"{format_ci(ci['swing_x_deg'], 2)}; {format_ci(ci['swing_z_deg'], 2)}"
            )
        same = len({_episodes_key(c) for c in row}) == 1
        lines.append(
            f"| {key[0]} | {key[1]:g} mm | "
            + " | ".join(groups)
            + f" | {'bitwise' if same else 'differ'} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--published", type=Path, default=PUBLISHED, help="committed benchmark.json")
    ap.add_argument("--out", type=Path, default=Path("out/reproduce"), help="output folder")
    ap.add_argument("--models-dir", type=Path, default=Path("runs"), help="run folders (ppo)")
    ap.add_argument("--strict", action="store_true", help="exit 1 when a compared cell differs")
    ap.add_argument(
        "--table",
        type=Path,
        nargs="+",
        metavar="JSON",
        help="print the cells of these benchmark.json files side by side and exit (no rerun)",
    )
    args = ap.parse_args(argv)
    if args.table:
        missing = [str(p) for p in args.table if not p.is_file()]
        if missing:
            ap.error(f"--table: not a file: {', '.join(missing)}")
        print(spread_table([json.loads(p.read_text(encoding="utf-8")) for p in args.table]))
        return 0
    if not args.published.is_file():
        ap.error(f"--published: {args.published} is not a file")
    published = json.loads(args.published.read_text(encoding="utf-8"))
    settings = published["settings"]
    recorded = settings.get("versions", {})
    now = resolved_versions()
    print("versions (published → here):")
    for name, version in now.items():
        mark = "" if recorded.get(name) == version else "   <- differs"
        print(f"  {name}: {recorded.get(name, 'not recorded')} → {version}{mark}")
    from agents.benchmark import run_benchmark

    # an agent's row name is its algo, or residual_<algo> for a residual run
    agents = [p["name"] for p in published["policies"] if p["kind"] == "agent"]
    algos = [name.removeprefix("residual_") for name in agents]
    run_benchmark(
        algos=algos,
        models_dir=args.models_dir,
        heights_mm=settings["heights_mm"],
        n_seeds=settings["n_seeds"],
        out_dir=args.out,
        seed=settings["seed"],
        env_overrides=settings["env_overrides"],
        plots=False,
        progress=True,
    )
    rerun = json.loads((args.out / "benchmark.json").read_text(encoding="utf-8"))
    rows = compare_reports(published, rerun)
    table = format_rows(rows)
    (args.out / "comparison.md").write_text(table, encoding="utf-8")
    print(table)
    compared = [r for r in rows if r["status"] != "missing"]
    n_same = sum(r["status"] == "bitwise" for r in compared)
    print(f"{n_same} of {len(compared)} compared cells bitwise equal; wrote {args.out}")
    return 1 if args.strict and n_same < len(compared) else 0


if __name__ == "__main__":
    sys.exit(main())
