"""Learning curves: the paper's metrics of the evaluation episodes during training.

``swcf train`` evaluates the policy every ``--eval-freq`` environment steps (SB3's
``EvalCallback``); :class:`LearningCurveEval` is that callback, which also keeps each
evaluation episode's ``info["episode_metrics"]`` and appends one JSON object per
evaluation to ``RUN/eval/learning_curve.jsonl`` (JSON lines, strict JSON: a missing or
non-finite value is ``null``)::

    {"timesteps": 50000,                 # environment steps so far (all envs)
     "n_episodes": 5,
     "success_rate": 0.8,                # fraction of episodes with metrics' success
     "com_fluctuation_mm": 61.2,         # means over the episodes with a finite value
     "swing_x_deg": 2.1, "swing_z_deg": 17.0,
     "return_mean": 812.4,
     "episodes": [{"success": true, "com_fluctuation_mm": 60.3, "swing_x_deg": 2.0,
                   "swing_z_deg": 16.8, "return": 830.1, "length": 1100}, ...]}

:func:`read_learning_curve` reads it back, :func:`plot_learning_curve` draws success
rate (%) and CoM fluctuation (mm) against environment steps for one or more runs, with
the PID's level as a horizontal line (given, or computed by :func:`pid_level`); the
command line is ``swcf curve``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import EvalCallback

LEARNING_CURVE_FILE = "learning_curve.jsonl"
"""The log's name inside the run's ``eval/`` folder."""
EPISODE_METRICS: tuple[str, ...] = ("com_fluctuation_mm", "swing_x_deg", "swing_z_deg")
"""Per-episode metrics (mm, deg, deg) the log keeps from ``info["episode_metrics"]``."""
PLOTTED: tuple[tuple[str, str, float], ...] = (
    ("success_rate", "success rate (%)", 100.0),
    ("com_fluctuation_mm", "CoM fluctuation (mm)", 1.0),
)
"""(record key, axis label, factor to the plotted unit) of the two panels."""
PLOT_FILE = "learning_curve.png"


def _finite_or_none(value: Any) -> float | None:
    try:
        f = float(value)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _mean(values: Sequence[float | None]) -> float | None:
    finite = [v for v in values if v is not None]
    return float(np.mean(finite)) if finite else None


def curve_record(timesteps: int, episodes: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """One line of the log: the evaluation at ``timesteps`` env steps of ``episodes``
    (each with ``success``, the :data:`EPISODE_METRICS`, ``return``, ``length``)."""
    eps = [
        {
            "success": bool(e.get("success", False)),
            **{k: _finite_or_none(e.get(k)) for k in EPISODE_METRICS},
            "return": _finite_or_none(e.get("return")),
            "length": int(e["length"]) if e.get("length") is not None else None,
        }
        for e in episodes
    ]
    n = len(eps)
    return {
        "timesteps": int(timesteps),
        "n_episodes": n,
        "success_rate": sum(e["success"] for e in eps) / n if n else None,
        **{k: _mean([e[k] for e in eps]) for k in EPISODE_METRICS},
        "return_mean": _mean([e["return"] for e in eps]),
        "episodes": eps,
    }


class LearningCurveEval(EvalCallback):
    """SB3's ``EvalCallback`` that also appends each evaluation's paper metrics to
    ``log_path/learning_curve.jsonl`` (module docstring).  ``log_path`` is a folder, as
    for ``EvalCallback``; ``keep_until`` (a resume): earlier lines up to that step stay,
    later ones go; otherwise the file starts empty."""

    def __init__(self, *args: Any, keep_until: int | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if self.log_path is None:
            raise ValueError("LearningCurveEval needs log_path (the run's eval/ folder)")
        self.curve_path = Path(self.log_path).with_name(LEARNING_CURVE_FILE)
        self._keep_until = keep_until
        self._episodes: list[dict[str, Any]] = []

    def _init_callback(self) -> None:
        super()._init_callback()
        kept: list[str] = []
        if self._keep_until is not None and self.curve_path.is_file():
            kept = [text + "\n" for rec, text in _parse_lines(self.curve_path)
                    if rec["timesteps"] <= self._keep_until]  # fmt: skip
        self.curve_path.parent.mkdir(parents=True, exist_ok=True)
        self.curve_path.write_text("".join(kept))

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        info = locals_["info"]
        if not locals_["done"] or "episode" not in info:  # a counted episode ends (Monitor)
            return
        metrics = info.get("episode_metrics") or {}
        self._episodes.append(
            {
                "success": bool(metrics.get("success", info.get("is_success", False))),
                **{k: metrics.get(k) for k in EPISODE_METRICS},
                "return": info["episode"]["r"],
                "length": info["episode"]["l"],
            }
        )

    def _on_step(self) -> bool:
        evaluating = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        if evaluating:
            self._episodes = []
        keep_going = super()._on_step()
        if evaluating:
            with self.curve_path.open("a") as f:
                f.write(_line(curve_record(self.num_timesteps, self._episodes)))
        return keep_going


def _line(record: Mapping[str, Any]) -> str:
    return json.dumps(record, allow_nan=False) + "\n"


def _parse_lines(path: Path) -> list[tuple[dict[str, Any], str]]:
    """(record as stored, its line) of each non-empty line; ``ValueError`` naming file
    and line unless it is a JSON object with an integer ``timesteps`` ≥ 0 and a
    ``success_rate``."""
    out = []
    for i, text in enumerate(path.read_text().splitlines(), start=1):
        if not text.strip():
            continue
        try:
            rec = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}:{i}: not JSON ({exc.msg})") from exc
        ts = rec.get("timesteps") if isinstance(rec, dict) else None
        if isinstance(ts, bool) or not isinstance(ts, int) or ts < 0 or "success_rate" not in rec:
            raise ValueError(
                f"{path}:{i}: expected an object with an integer 'timesteps' ≥ 0 and "
                f"'success_rate', got {text[:80]!r}"
            )
        out.append((rec, text))
    return out


def read_learning_curve(path: str | Path) -> list[dict[str, Any]]:
    """The records of a ``learning_curve.jsonl`` (a run folder, its ``eval/`` or the
    file), in step order; ``null`` values of the means become ``nan``.

    :raises FileNotFoundError: no log there.
    :raises ValueError: a line that is not a JSON object with an integer ``timesteps``
        ≥ 0 and a ``success_rate`` (the message names file and line).
    """
    p = Path(path)
    for candidate in (p, p / LEARNING_CURVE_FILE, p / "eval" / LEARNING_CURVE_FILE):
        if candidate.is_file():
            p = candidate
            break
    else:
        raise FileNotFoundError(f"no {LEARNING_CURVE_FILE} at {path} (nor in its eval/)")
    records = []
    for rec, _ in _parse_lines(p):
        for key in ("success_rate", *EPISODE_METRICS, "return_mean"):
            value = rec.get(key)
            rec[key] = math.nan if value is None else float(value)
        records.append(rec)
    return sorted(records, key=lambda r: r["timesteps"])


def pid_level(
    env_kwargs: Mapping[str, Any] | None = None,
    n_seeds: int = 20,
    seed: int = 0,
    env_id: str = "SWCF-v0",
) -> dict[str, float]:
    """The PID's success rate and mean CoM fluctuation (mm) over ``n_seeds`` episodes
    (seeds ``seed …``) of ``env_id`` with ``env_kwargs`` — a run's env kwargs: the
    residual wrapper's own keys are dropped, the PID's ``action_mode``/``frame_skip`` set.
    A residual run's height cycle (``obstacle_heights``) is kept as its evaluation env
    keeps it: episode ``i`` is at height ``i mod n`` of the list.

    :returns: ``{"success_rate", "com_fluctuation_mm", "n_seeds"}``.
    """
    from agents.evaluate import (
        aggregate_episodes,
        evaluate_policy_episodes,
        reference_policy_factory,
    )
    from agents.policies import PIDPolicy
    from agents.residual import WRAPPER_KWARGS, check_heights

    if n_seeds < 1:
        raise ValueError(f"n_seeds must be ≥ 1, got {n_seeds}")
    given = dict(env_kwargs or {})
    kwargs = {k: v for k, v in given.items() if k not in WRAPPER_KWARGS}
    kwargs.update(PIDPolicy.env_kwargs)
    cycle = given.get("obstacle_heights")
    heights = check_heights(cycle) if cycle is not None else [kwargs.get("obstacle_height")]
    episodes = []
    for i in range(n_seeds):
        if heights[i % len(heights)] is not None:
            kwargs["obstacle_height"] = heights[i % len(heights)]
        res = evaluate_policy_episodes(
            reference_policy_factory("pid"), env_id, kwargs, episodes=1, seed=seed + i
        )
        episodes.extend(res["episodes"])
    agg = aggregate_episodes(episodes)
    return {
        "success_rate": float(agg["success_rate"]),
        "com_fluctuation_mm": float(agg["com_fluctuation_mm"]),
        "n_seeds": n_seeds,
    }


@dataclass
class LearningCurvePlot:
    """What :func:`plot_learning_curve` drew, read back from the figure's lines."""

    path: Path
    series: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)
    """Panel key (``success_rate``, ``com_fluctuation_mm``) → run label → (env steps,
    values in the plotted unit: %, mm)."""
    reference: dict[str, float] = field(default_factory=dict)
    """Panel key → the PID's level as drawn (%, mm)."""


def plot_learning_curve(
    curves: Mapping[str, Sequence[Mapping[str, Any]]],
    out_dir: str | Path,
    *,
    pid: Mapping[str, float] | None = None,
    pid_label: str = "PID",
    filename: str = PLOT_FILE,
) -> LearningCurvePlot:
    """Success rate (%) and CoM fluctuation (mm) against environment steps, one line per
    run, the PID's level (``pid["success_rate"]`` as a fraction, ``pid["com_fluctuation_mm"]``)
    as a dashed horizontal line; written to ``out_dir/filename`` (PNG, matplotlib Agg).

    :param curves: run label → records (:func:`read_learning_curve`).
    :raises ValueError: no run, or a run without records.
    """
    if not curves:
        raise ValueError("curves must name at least one run")
    for label, recs in curves.items():
        if not recs:
            raise ValueError(f"curves[{label!r}] has no evaluation records")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import EngFormatter

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, len(PLOTTED), figsize=(11, 3.8))
    drawn = LearningCurvePlot(out / filename)
    for ax, (key, ylabel, factor) in zip(axes, PLOTTED, strict=True):
        runs: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for i, (label, recs) in enumerate(curves.items()):
            t = np.array([r["timesteps"] for r in recs], dtype=float)
            y = factor * np.array([r[key] for r in recs], dtype=float)
            (line,) = ax.plot(t, y, marker=".", color=f"C{i}", label=label)
            runs[label] = (np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float))
        drawn.series[key] = runs
        level = None if pid is None else pid.get(key)
        if level is not None and math.isfinite(float(level)):
            ref = ax.axhline(factor * float(level), color="k", ls="--", label=pid_label)
            drawn.reference[key] = float(ref.get_ydata()[0])
        ax.set_xlabel("environment steps")
        ax.xaxis.set_major_formatter(EngFormatter())  # 200k, 1M: no run-together labels
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylim(-5, 105)
    fig.tight_layout()
    fig.savefig(drawn.path, dpi=120)
    plt.close(fig)
    return drawn
