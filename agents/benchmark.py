"""Benchmark trained agents against the PID and conventional baselines.

For every policy (trained PPO/SAC/TD3 runs found under ``models_dir`` or
``agents/pretrained/<algo>/``, plus ``pid`` and ``conventional``) and every step
height, :func:`agents.evaluate.evaluate_policy_episodes` runs one episode per seed
(seeds ``seed … seed + n_seeds − 1``, 20 by default). Each metric gets its mean and a
95 % BCa bootstrap confidence interval (``scipy.stats.bootstrap``, seeded; degenerate
cells are named in the interval's ``method``, :func:`bootstrap_ci`).

Outputs in ``out_dir``:

* ``benchmark.json`` — settings, policies (status ``ok`` / ``not trained`` /
  ``unavailable``), and per (policy, height) the aggregate, the CIs and the episodes.
* ``benchmark.md`` — success rate vs height, the paper's metrics per height (mean
  [95 % CI]), and the paper's ADAMS numbers at 300 mm for reference.
* ``success_vs_height.png``, ``metrics_bars.png``, ``learning_curves.png``
  (from each run's ``eval/evaluations.npz``), ``learning_curve_vs_pid.png`` (success and
  CoM fluctuation vs env steps from each run's ``eval/learning_curve.jsonl``, the PID's
  level at the reference height as a line) and ``comparison_<H>mm.png`` (CoM height
  and frame swing over time: best agent vs PID at the reference height).
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from agents.evaluate import (
    SCALAR_METRICS,
    WHEEL_PAIRS,
    evaluate_policy_episodes,
    load_model,
    reference_policy_env_kwargs,
    reference_policy_factory,
    rollout_traces,
    to_jsonable,
)
from agents.learning_curve import plot_learning_curve, read_learning_curve
from agents.residual import RESIDUAL_ENV_ID, evaluation_kwargs
from agents.train import ALGOS, CONFIG_FILE, MODEL_FILE
from swcf_env.versions import resolved_versions, versions_line

DEFAULT_HEIGHTS_MM: tuple[float, ...] = (100.0, 200.0, 300.0, 411.1, 450.0)
"""Step heights of the benchmark, mm (411.1 mm: the paper's limit case)."""
BASELINES: tuple[str, ...] = ("pid", "conventional")
REFERENCE_HEIGHT_MM = 300.0
"""Height of the metric bars and the time-series comparison (the paper's scenario), mm."""
PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"

PAPER_ADAMS_300MM: dict[str, dict[str, str]] = {
    "pid": {"com_fluctuation_mm": "≈ 50", "swing_x_deg": "≤ 2", "swing_z_deg": "≤ 2",
            "response_time_s": "0.11"},
    "conventional": {"com_fluctuation_mm": "≈ 80", "swing_x_deg": "≈ 9", "swing_z_deg": "≈ 5",
                     "response_time_s": "0.25"},
}  # fmt: skip
"""The paper's ADAMS results at 300 mm (paper §6, SPEC §3), for the report only."""

CI_METRICS: tuple[str, ...] = (
    "success",
    *SCALAR_METRICS,
    *(f"peak_wheel_force_n.{p}" for p in WHEEL_PAIRS),
    "return",
)
"""Metrics that get a bootstrap CI (``success`` as 0/1, so its mean is the rate)."""


# --------------------------------------------------------------------------- statistics
BOOTSTRAP_RESAMPLES = 9999
"""Bootstrap resamples per interval (``scipy.stats.bootstrap``'s default)."""
CI_METHOD = "BCa"
"""How every interval of the benchmark is computed (``scipy.stats.bootstrap``'s method)."""
DEGENERATE_ALL_EQUAL = "all values equal: BCa undefined, bounds = mean"
"""``method`` of an interval whose values are all equal (e.g. success on every seed)."""
DEGENERATE_TOO_FEW = "fewer than 2 finite values: no interval"
"""``method`` of an interval with fewer than two finite values (bounds ``nan``)."""


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    *,
    confidence: float = 0.95,
    n_resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int | np.random.Generator = 0,
) -> dict[str, Any]:
    """Mean of the finite ``values`` and its bias-corrected and accelerated (BCa)
    bootstrap confidence interval (``scipy.stats.bootstrap``, ``method="BCa"``), in the
    unit of ``values``.

    Degenerate cases, named in ``method``: all finite values equal (BCa's bias
    correction is undefined) → ``lo = hi = mean`` (:data:`DEGENERATE_ALL_EQUAL`); fewer
    than two finite values → ``lo = hi = nan`` (:data:`DEGENERATE_TOO_FEW`), ``mean``
    the one value or ``nan``.  Should scipy still find the bootstrap distribution
    degenerate, the bounds are ``nan`` and ``method`` says why.

    :param confidence: two-sided confidence level, in (0, 1).
    :param n_resamples: bootstrap resamples, ≥ 100.
    :param seed: seed of (or) the ``numpy.random.Generator`` that draws the resamples.
    :returns: ``{"mean", "lo", "hi", "n", "method"}`` (``n``: finite values used).
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if isinstance(n_resamples, bool) or not isinstance(n_resamples, int) or n_resamples < 100:
        raise ValueError(f"n_resamples must be an integer ≥ 100, got {n_resamples!r}")
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    n = int(x.size)
    mean = float(x.mean()) if n else math.nan
    if n < 2:
        return {"mean": mean, "lo": math.nan, "hi": math.nan, "n": n, "method": DEGENERATE_TOO_FEW}
    if np.all(x == x[0]):
        return {"mean": mean, "lo": mean, "hi": mean, "n": n, "method": DEGENERATE_ALL_EQUAL}
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = stats.bootstrap(
            (x,),
            np.mean,
            n_resamples=n_resamples,
            confidence_level=confidence,
            method=CI_METHOD,
            vectorized=True,
            rng=rng,
        )
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    method = CI_METHOD
    if not (math.isfinite(lo) and math.isfinite(hi)):
        why = "; ".join(sorted({str(w.message).split(".")[0] for w in caught})) or "nan bounds"
        lo = hi = math.nan
        method = f"{CI_METHOD} failed: {why}"
    else:
        for w in caught:  # anything else scipy had to say is not silenced
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return {"mean": mean, "lo": lo, "hi": hi, "n": n, "method": method}


def _metric_values(episodes: Sequence[Mapping[str, Any]], key: str) -> list[float]:
    if key.startswith("peak_wheel_force_n."):
        pair = key.split(".", 1)[1]
        return [float(e["peak_wheel_force_n"][pair]) for e in episodes]
    return [float(e[key]) for e in episodes]


def episode_cis(episodes: Sequence[Mapping[str, Any]], seed: int = 0) -> dict[str, dict]:
    """Bootstrap CI of every metric in :data:`CI_METRICS`."""
    return {k: bootstrap_ci(_metric_values(episodes, k), seed=seed) for k in CI_METRICS}


def reference_cis(
    name: str,
    height_m: float,
    n_seeds: int = 20,
    seed: int = 0,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, dict]:
    """:func:`episode_cis` of reference policy ``name`` (``pid``, ``conventional``, …) on a
    ``height_m`` step over seeds ``seed … seed + n_seeds − 1``, as the benchmark runs it."""
    kwargs = {**reference_policy_env_kwargs(name), "obstacle_height": height_m}
    res = evaluate_policy_episodes(
        reference_policy_factory(name),
        "SWCF-v0",
        kwargs,
        episodes=n_seeds,
        seed=seed,
        on_episode=on_episode,
    )
    return episode_cis(res["episodes"], seed=seed)


# --------------------------------------------------------------------------- policies
@dataclass
class PolicyEntry:
    """One row of the benchmark."""

    name: str
    kind: str  # "agent" | "baseline"
    status: str = "ok"  # "ok" | "not trained" | "unavailable"
    source: str | None = None
    reason: str | None = None
    policy: Any = None
    env_id: str | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    run_dir: Path | None = None


def _is_run(path: Path) -> bool:
    return (path / MODEL_FILE).is_file() and (path / CONFIG_FILE).is_file()


def find_run(models_dirs: Sequence[Path], algo: str) -> Path | None:
    """The run folder of ``algo``: ``D/<algo>/`` itself, else its newest sub-run."""
    for root in models_dirs:
        base = Path(root) / algo
        if _is_run(base):
            return base
        if base.is_dir():
            runs = [p for p in base.iterdir() if p.is_dir() and _is_run(p)]
            if runs:
                return max(runs, key=lambda p: (p / MODEL_FILE).stat().st_mtime)
    return None


def discover_policies(
    algos: Sequence[str],
    models_dir: str | Path | None,
    include_baselines: bool = True,
    search_pretrained: bool = True,
) -> list[PolicyEntry]:
    """Trained agents (or ``not trained`` rows) and the baselines (or ``unavailable``).

    Runs are looked up in ``models_dir`` first, then (``search_pretrained``) in
    ``agents/pretrained/``.
    """
    roots = [Path(models_dir)] if models_dir is not None else []
    if search_pretrained:
        roots.append(PRETRAINED_DIR)
    entries: list[PolicyEntry] = []
    for algo in algos:
        if algo not in ALGOS:
            raise ValueError(f"unknown algo {algo!r}; choose from {sorted(ALGOS)}")
        run = find_run(roots, algo)
        if run is None:
            where = ", ".join(_shown(r) for r in roots)
            entries.append(
                PolicyEntry(algo, "agent", "not trained", reason=f"no run under {where}")
            )
            continue
        try:
            loaded = load_model(run)
        except (OSError, ValueError, KeyError) as exc:
            entries.append(PolicyEntry(algo, "agent", "unavailable", _shown(run), reason=str(exc)))
            continue
        entries.append(
            PolicyEntry(
                # a residual run corrects the PID: say so in its row
                f"residual_{algo}" if loaded.env_id == RESIDUAL_ENV_ID else algo,
                "agent",
                source=_shown(run),
                policy=loaded,
                env_id=loaded.env_id,
                env_kwargs=dict(loaded.env_kwargs),
                run_dir=run,
            )
        )
    if include_baselines:
        for name in BASELINES:
            try:
                factory = reference_policy_factory(name)
                kwargs = reference_policy_env_kwargs(name)
            except RuntimeError as exc:
                entries.append(PolicyEntry(name, "baseline", "unavailable", reason=str(exc)))
                continue
            entries.append(
                PolicyEntry(
                    name, "baseline", source="agents.policies", policy=factory, env_kwargs=kwargs
                )
            )
    return entries


# --------------------------------------------------------------------------- run
def _shown(path: Path | str) -> str:
    """``path`` as the report shows it: relative to the repository root when inside it
    (reports then read the same on every checkout), else as given."""
    root = PRETRAINED_DIR.parents[1]
    try:
        return str(Path(path).resolve().relative_to(root))
    except ValueError:
        return str(path)


def _reference_height(heights_mm: Sequence[float]) -> float:
    return min(heights_mm, key=lambda h: (abs(h - REFERENCE_HEIGHT_MM), h))


def run_benchmark(
    algos: Sequence[str] = tuple(ALGOS),
    models_dir: str | Path | None = "runs",
    heights_mm: Sequence[float] = DEFAULT_HEIGHTS_MM,
    n_seeds: int = 20,
    out_dir: str | Path = "out/benchmark",
    *,
    include_baselines: bool = True,
    search_pretrained: bool = True,
    env_id: str = "SWCF-v0",
    env_overrides: Mapping[str, Any] | None = None,
    seed: int = 0,
    plots: bool = True,
    log: Callable[[str], None] = print,
    progress: bool = False,
) -> dict[str, Any]:
    """Evaluate every policy at every height; write JSON, Markdown and plots.

    :param heights_mm: step heights, mm.
    :param n_seeds: episodes per (policy, height), seeds ``seed … seed + n_seeds − 1``.
    :param env_overrides: extra ``gym.make`` kwargs for every env (e.g.
        ``{"max_episode_steps": 50}`` for a quick run).
    :param progress: a per-episode progress bar (tqdm, on stderr).
    :returns: the report written to ``benchmark.json`` (before JSON conversion).
    """
    if n_seeds < 1:
        raise ValueError(f"n_seeds must be ≥ 1, got {n_seeds}")
    heights = [float(h) for h in heights_mm]
    if not heights or any(not math.isfinite(h) or h <= 0 for h in heights):
        raise ValueError(f"heights_mm must be finite and > 0, got {list(heights_mm)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    entries = discover_policies(algos, models_dir, include_baselines, search_pretrained)
    overrides = dict(env_overrides or {})
    results: list[dict[str, Any]] = []
    from tqdm import tqdm

    n_ok = sum(e.status == "ok" for e in entries)
    bar = tqdm(total=n_ok * len(heights) * n_seeds, unit="episode", disable=not progress)

    def tick(rec: Mapping[str, Any]) -> None:
        bar.update(1)

    for entry in entries:
        if entry.status != "ok":
            log(f"{entry.name}: {entry.status} ({entry.reason})")
            continue
        for h in heights:
            # a run's training aids (height cycle, metric reward, reset noise) are dropped
            kwargs = {
                **evaluation_kwargs(entry.env_kwargs),
                "obstacle_height": h / 1e3,
                **overrides,
            }
            bar.set_description(f"{entry.name} @ {h:g} mm")
            res = evaluate_policy_episodes(
                entry.policy,
                entry.env_id or env_id,
                kwargs,
                episodes=n_seeds,
                seed=seed,
                on_episode=tick,
            )
            results.append(
                {
                    "policy": entry.name,
                    "height_mm": h,
                    "env_kwargs": kwargs,
                    "aggregate": res["aggregate"],
                    "ci": episode_cis(res["episodes"], seed=seed),
                    "episodes": res["episodes"],
                }
            )
            log(
                f"{entry.name:>12} @ {h:6.1f} mm: success "
                f"{res['aggregate']['success_rate']:.0%} over {n_seeds} seeds"
            )
    bar.close()
    report: dict[str, Any] = {
        "settings": {
            "env_id": env_id,
            "heights_mm": heights,
            "n_seeds": n_seeds,
            "seed": seed,
            "env_overrides": overrides,
            "reference_height_mm": _reference_height(heights),
            "ci": f"95 % {CI_METHOD} bootstrap of the mean, {BOOTSTRAP_RESAMPLES} resamples",
            "versions": resolved_versions(),
        },
        "policies": [
            {
                "name": e.name,
                "kind": e.kind,
                "status": e.status,
                "source": e.source,
                "reason": e.reason,
            }
            for e in entries
        ],
        "results": results,
        "plots": [],
    }
    if plots:
        report["plots"] = make_plots(report, entries, out, env_id=env_id, seed=seed, log=log)
    (out / "benchmark.json").write_text(json.dumps(to_jsonable(report), indent=2, allow_nan=False))
    (out / "benchmark.md").write_text(format_markdown(report))
    log(f"wrote {out / 'benchmark.json'} and {out / 'benchmark.md'}")
    return report


# --------------------------------------------------------------------------- markdown
def format_ci(ci: Mapping[str, Any], digits: int = 1, percent: bool = False) -> str:
    """``mean [lo, hi]`` of a :func:`bootstrap_ci` result (``percent``: a rate as %)."""
    m, lo, hi = ci["mean"], ci["lo"], ci["hi"]
    if not math.isfinite(m):
        return "—"
    if not (math.isfinite(lo) and math.isfinite(hi)):  # fewer than 2 values: no interval
        return f"{100 * m:.0f} % [—]" if percent else f"{m:.{digits}f} [—]"
    if percent:
        return f"{100 * m:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _find(report: Mapping[str, Any], policy: str, height: float) -> Mapping[str, Any] | None:
    for r in report["results"]:
        if r["policy"] == policy and r["height_mm"] == height:
            return r
    return None


def _status_cell(p: Mapping[str, Any]) -> str:
    return p["status"] if p["status"] != "ok" else "—"


def format_markdown(report: Mapping[str, Any]) -> str:
    """``benchmark.md``: policies, success vs height, metrics per height (mean [95 % CI])."""
    s = report["settings"]
    heights = s["heights_mm"]
    lines = [
        "# Benchmark: trained agents vs the PID and conventional baselines",
        "",
        f"Env `{s['env_id']}`, {s['n_seeds']} seed(s) per cell (seeds {s['seed']}–"
        f"{s['seed'] + s['n_seeds'] - 1}), env overrides {s['env_overrides'] or 'none'}. "
        f"Cells: mean [{s['ci']}]. Units: mm, deg, s, N. Where every seed gave the same "
        "value (e.g. success on all of them) BCa is undefined and the cell shows [mean, mean]; "
        "[—]: fewer than 2 values.",
        "",
        f"Versions: {versions_line(s['versions']) if 'versions' in s else 'not recorded'}.",
        "",
        "## Policies",
        "",
        "| policy | kind | status | source / reason |",
        "|---|---|---|---|",
    ]
    for p in report["policies"]:
        lines.append(
            f"| {p['name']} | {p['kind']} | {p['status']} | {p['source'] or p['reason'] or ''} |"
        )
    lines += [
        "",
        "## Success rate vs obstacle height",
        "",
        "| policy | " + " | ".join(f"{h:g} mm" for h in heights) + " |",
        "|---|" + "---|" * len(heights),
    ]
    for p in report["policies"]:
        cells = []
        for h in heights:
            r = _find(report, p["name"], h)
            cells.append(format_ci(r["ci"]["success"], percent=True) if r else _status_cell(p))
        lines.append(f"| {p['name']} | " + " | ".join(cells) + " |")
    cols = [
        ("success", "success", 0, True),
        ("com_fluctuation_mm", "CoM fluct. mm", 1, False),
        ("swing_x_deg", "swing X °", 2, False),
        ("swing_z_deg", "swing Z °", 2, False),
        ("response_time_s", "response s", 2, False),
        ("crossing_time_s", "crossing s", 2, False),
        ("peak_wheel_force_n.front", "F front N", 0, False),
        ("peak_wheel_force_n.middle", "F middle N", 0, False),
        ("peak_wheel_force_n.rear", "F rear N", 0, False),
    ]
    for h in heights:
        lines += [
            "",
            f"## Paper metrics at {h:g} mm",
            "",
            "| policy | " + " | ".join(c[1] for c in cols) + " |",
            "|---|" + "---|" * len(cols),
        ]
        for p in report["policies"]:
            r = _find(report, p["name"], h)
            if r is None:
                cells = [_status_cell(p)] + ["—"] * (len(cols) - 1)
            else:
                cells = [format_ci(r["ci"][k], d, pct) for k, _, d, pct in cols]
            lines.append(f"| {p['name']} | " + " | ".join(cells) + " |")
        if h == REFERENCE_HEIGHT_MM:
            for name, vals in PAPER_ADAMS_300MM.items():
                cells = [vals.get(k, "") for k, *_ in cols]
                lines.append(f"| paper ADAMS, {name} | " + " | ".join(cells) + " |")
    if report.get("plots"):
        lines += ["", "## Plots", ""]
        lines += [f"![{Path(p).stem}]({Path(p).name})" for p in report["plots"]]
    lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------- plots
def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_success_vs_height(report: Mapping[str, Any], path: Path) -> Path:
    """Success rate (with 95 % CI) vs obstacle height, one line per policy."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for p in report["policies"]:
        rows = [r for r in report["results"] if r["policy"] == p["name"]]
        if not rows:
            continue
        h = np.array([r["height_mm"] for r in rows])
        m = np.array([r["ci"]["success"]["mean"] for r in rows]) * 100
        lo = np.array([r["ci"]["success"]["lo"] for r in rows]) * 100
        hi = np.array([r["ci"]["success"]["hi"] for r in rows]) * 100
        err = np.nan_to_num(np.vstack([m - lo, hi - m]))  # no bar without an interval
        ax.errorbar(h, m, yerr=err, marker="o", capsize=3, label=p["name"])
    ax.set_xlabel("obstacle height (mm)")
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_metric_bars(report: Mapping[str, Any], height_mm: float, path: Path) -> Path:
    """Bars (mean, 95 % CI) of CoM fluctuation, swing X/Z, response time at one height."""
    plt = _pyplot()
    metrics = [
        ("com_fluctuation_mm", "CoM fluctuation (mm)"),
        ("swing_x_deg", "swing X (deg)"),
        ("swing_z_deg", "swing Z (deg)"),
        ("response_time_s", "response time (s)"),
    ]
    rows = [r for r in report["results"] if r["height_mm"] == height_mm]
    fig, axes = plt.subplots(1, len(metrics), figsize=(12, 3.4))
    names = [r["policy"] for r in rows]
    for ax, (key, label) in zip(axes, metrics, strict=True):
        m = np.array([r["ci"][key]["mean"] for r in rows], dtype=float)
        lo = np.array([r["ci"][key]["lo"] for r in rows], dtype=float)
        hi = np.array([r["ci"][key]["hi"] for r in rows], dtype=float)
        err = np.nan_to_num(np.vstack([m - lo, hi - m]))
        colors = [f"C{i}" for i in range(len(rows))]
        ax.bar(range(len(rows)), np.nan_to_num(m), yerr=err, capsize=3, color=colors)
        ax.set_xticks(range(len(rows)), names, rotation=30)
        ax.set_title(label, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"paper metrics at {height_mm:g} mm")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_learning_curves(entries: Sequence[PolicyEntry], path: Path) -> Path | None:
    """Eval return (mean ± std) and success rate vs timesteps from ``eval/evaluations.npz``."""
    curves = []
    for e in entries:
        if e.run_dir is None:
            continue
        npz = e.run_dir / "eval" / "evaluations.npz"
        if npz.is_file():
            with np.load(npz) as d:
                curves.append((e.name, {k: np.asarray(d[k]) for k in d.files}))
    if not curves:
        return None
    plt = _pyplot()
    fig, (ax_r, ax_s) = plt.subplots(1, 2, figsize=(11, 3.6))
    for name, d in curves:
        t, res = d["timesteps"], d["results"]
        m, sd = res.mean(axis=1), res.std(axis=1)
        ax_r.plot(t, m, marker=".", label=name)
        ax_r.fill_between(t, m - sd, m + sd, alpha=0.2)
        if "successes" in d and len(d["successes"]) == len(t):
            ax_s.plot(t, 100 * d["successes"].mean(axis=1), marker=".", label=name)
    ax_r.set_xlabel("timesteps")
    ax_r.set_ylabel("eval return")
    ax_s.set_xlabel("timesteps")
    ax_s.set_ylabel("eval success rate (%)")
    for ax in (ax_r, ax_s):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_learning_curves_vs_pid(
    report: Mapping[str, Any], entries: Sequence[PolicyEntry], path: Path
) -> Path | None:
    """Success rate and CoM fluctuation against environment steps of each agent's
    ``eval/learning_curve.jsonl`` (:mod:`agents.learning_curve`), with the PID's level of
    this benchmark at the reference height as a line; ``None`` when no run has a log."""
    curves = {}
    for e in entries:
        if e.run_dir is None:
            continue
        try:
            curves[e.name] = read_learning_curve(e.run_dir)
        except FileNotFoundError:  # runs trained before the log existed
            continue
    curves = {k: v for k, v in curves.items() if v}
    if not curves:
        return None
    ref = report["settings"]["reference_height_mm"]
    row = _find(report, "pid", ref)
    pid, label = None, "PID"
    if row is not None:
        agg = row["aggregate"]
        pid = {"success_rate": agg["success_rate"], "com_fluctuation_mm": agg["com_fluctuation_mm"]}
        label = f"PID, {ref:g} mm, {agg['n_episodes']} seeds"
    return plot_learning_curve(
        curves, path.parent, pid=pid, pid_label=label, filename=path.name
    ).path


def plot_comparison(
    traces: Mapping[str, Mapping[str, Any]], height_mm: float, path: Path
) -> Path | None:
    """Paper-style time series: CoM height change, frame swing X (roll) and Z (pitch)."""
    usable = {k: v for k, v in traces.items() if "com_position_m" in v and "frame_rpy_rad" in v}
    if not usable:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for name, tr in usable.items():
        t = tr["time_s"]
        z = 1e3 * (tr["com_position_m"][:, 2] - tr["com_position_m"][0, 2])
        axes[0].plot(t, z, label=name)
        axes[1].plot(t, np.degrees(tr["frame_rpy_rad"][:, 0]), label=name)
        axes[2].plot(t, np.degrees(tr["frame_rpy_rad"][:, 1]), label=name)
    axes[0].set_ylabel("CoM height change (mm)")
    axes[1].set_ylabel("swing X / roll (deg)")
    axes[2].set_ylabel("swing Z / pitch (deg)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(f"step of {height_mm:g} mm")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def best_agent(report: Mapping[str, Any], height_mm: float) -> str | None:
    """Trained agent with the highest success rate at ``height_mm`` (ties: lower CoM fluct.)."""
    agents = {p["name"] for p in report["policies"] if p["kind"] == "agent" and p["status"] == "ok"}
    rows = [r for r in report["results"] if r["policy"] in agents and r["height_mm"] == height_mm]
    if not rows:
        return None

    def key(r: Mapping[str, Any]) -> tuple[float, float]:
        com = r["aggregate"]["com_fluctuation_mm"]
        return (-r["aggregate"]["success_rate"], com if math.isfinite(com) else math.inf)

    return min(rows, key=key)["policy"]


def make_plots(
    report: Mapping[str, Any],
    entries: Sequence[PolicyEntry],
    out: Path,
    *,
    env_id: str,
    seed: int,
    log: Callable[[str], None] = print,
) -> list[str]:
    """All plots of the benchmark; returns the files written."""
    ref = report["settings"]["reference_height_mm"]
    overrides = report["settings"]["env_overrides"]
    have = bool(report["results"])
    written = [
        plot_success_vs_height(report, out / "success_vs_height.png") if have else None,
        plot_metric_bars(report, ref, out / "metrics_bars.png") if have else None,
        plot_learning_curves(entries, out / "learning_curves.png"),
        plot_learning_curves_vs_pid(report, entries, out / "learning_curve_vs_pid.png")
        if have
        else None,
    ]
    by_name = {e.name: e for e in entries if e.status == "ok"}
    chosen = [best_agent(report, ref), "pid"]
    if chosen[0] is None or "pid" not in by_name:
        chosen.append("conventional")
    traces = {}
    for name in dict.fromkeys(n for n in chosen if n in by_name):
        e = by_name[name]
        kwargs = {**e.env_kwargs, "obstacle_height": ref / 1000.0, **overrides}
        traces[name] = rollout_traces(e.policy, e.env_id or env_id, kwargs, seed=seed)
    if traces:
        written.append(plot_comparison(traces, ref, out / f"comparison_{ref:g}mm.png"))
    else:
        log("no policy to compare over time")
    return [str(p) for p in written if p is not None]
