"""The demo: the paper's PID and conventional controllers crossing the step.

Runs one seeded episode per (policy, height), collects the time series the paper plots
(Figs. 13–17) and the crossing-stage timeline, and writes plots, an image strip of the
crossing from the side camera (Figs. 11–12) and, when a writer is available, a GIF.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import swcf_env  # registers the envs
from agents.policies import (
    STAGES,
    CappedPIDPolicy,
    HoldPolicy,
    OpenLoopPolicy,
    PIDPolicy,
    ServoPolicy,
)
from swcf_env.config import make_config
from swcf_env.params import PAPER_PRINTED

MAX_FRAMES = 12
"""Frames kept for the image strip and GIF."""
POLICIES: dict[str, type] = {
    "pid": PIDPolicy,
    "pid_capped": CappedPIDPolicy,
    "conventional": OpenLoopPolicy,
    "servo": ServoPolicy,
    "hold": HoldPolicy,
}
"""Name → reference-policy class."""


@dataclass
class EpisodeTrace:
    """One episode's time series (SI), metrics and stage timeline."""

    policy: str
    obstacle_height_m: float
    time_s: np.ndarray
    com_z_m: np.ndarray
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    wheel_force_n: np.ndarray
    metrics: dict[str, Any]
    stage_start_s: dict[str, float]
    frames: list[np.ndarray] = field(default_factory=list)
    frame_times_s: list[float] = field(default_factory=list)
    cylinder_length_m: np.ndarray | None = None
    """(T, 6) cylinder lengths, m, cylinder order."""


def make_env(
    policy: str, obstacle_height_m: float, render: bool = False, **env_kwargs: Any
) -> gym.Env:
    """``SWCF-v0`` set up for ``policy`` (its action mode and control period), plus
    ``env_kwargs`` (e.g. ``obstacle_distance``)."""
    kwargs = dict(POLICIES[policy].env_kwargs)
    kwargs.update(env_kwargs)  # the env truncates at 11 s whatever the control period
    if render:
        kwargs.update(render_mode="rgb_array", width=480, height=320, camera_name="side")
    return gym.make("SWCF-v0", obstacle_height=obstacle_height_m, **kwargs)


def episode_steps(policy: str, **env_kwargs: Any) -> int:
    """Control steps of a full episode (11 s of simulated time, where the env truncates)
    of :func:`make_env`'s env for ``policy`` with ``env_kwargs``."""
    cfg = make_config({**POLICIES[policy].env_kwargs, **env_kwargs})
    return swcf_env.episode_steps(cfg.frame_skip, cfg.physics_timestep)


def run_episode(
    policy: str,
    obstacle_height_m: float,
    seed: int = 0,
    frame_every_s: float | None = None,
    on_step: Callable[[], None] | None = None,
    **env_kwargs: Any,
) -> EpisodeTrace:
    """Run one episode; capture a frame every ``frame_every_s`` (s) when given; call
    ``on_step()`` after each control step (at most :func:`episode_steps` times)."""
    env = make_env(policy, obstacle_height_m, render=frame_every_s is not None, **env_kwargs)
    try:
        pol = POLICIES[policy](env)
        obs, info = env.reset(seed=seed)
        physics = env.unwrapped.physics
        t_reset = physics.time  # episode time as the env's recorder counts it
        t, com, roll, pitch, forces, lengths = [0.0], [], [], [], [], []
        lengths.append(info["cylinder_length_m"])
        com.append(info["com_position_m"][2])
        roll.append(info["frame_rpy_rad"][0])
        pitch.append(info["frame_rpy_rad"][1])
        forces.append(info["wheel_normal_force_n"])
        stage_start: dict[str, float] = {STAGES[0]: 0.0}
        frames, frame_t = [], []
        next_frame = 0.0
        k = 0
        while True:
            action, _ = pol.predict(obs, episode_start=np.array([k == 0]))
            obs, _, terminated, truncated, info = env.step(action)
            k += 1
            now = physics.time - t_reset
            t.append(now)
            com.append(info["com_position_m"][2])
            roll.append(info["frame_rpy_rad"][0])
            pitch.append(info["frame_rpy_rad"][1])
            forces.append(info["wheel_normal_force_n"])
            lengths.append(info["cylinder_length_m"])
            if hasattr(pol, "sequence"):
                stage_start.setdefault(pol.sequence.stage_name, now)
            if frame_every_s is not None and now >= next_frame and len(frames) < MAX_FRAMES:
                frames.append(env.render())
                frame_t.append(now)
                next_frame += frame_every_s
            if on_step is not None:
                on_step()
            if terminated or truncated:
                break
        return EpisodeTrace(
            policy, obstacle_height_m, np.array(t), np.array(com), np.array(roll),
            np.array(pitch), np.array(forces), info["episode_metrics"], stage_start,
            frames, frame_t, np.array(lengths),
        )  # fmt: skip
    finally:
        env.close()


# ---------------------------------------------------------------------------- table
PAPER_ROWS = (
    ("com_fluctuation_mm", "CoM vertical fluctuation", "mm"),
    ("response_time_s", "response time", "s"),
    ("swing_x_deg", "frame swing about X (roll)", "deg"),
    ("swing_z_deg", "frame swing about Z (pitch)", "deg"),
)


def comparison_table(pid: EpisodeTrace, conv: EpisodeTrace) -> str:
    """The paper's metrics, PID vs conventional, ours beside the paper's (text table)."""
    p = PAPER_PRINTED
    lines = [
        f"{'metric':32s} {'PID paper':>10s} {'PID ours':>10s} {'conv paper':>11s}"
        f" {'conv ours':>10s}",
        "-" * 77,
    ]
    for key, label, unit in PAPER_ROWS:
        lines.append(
            f"{label + ' (' + unit + ')':32s} {p['pid_' + key]:>10.2f} {pid.metrics[key]:>10.2f}"
            f" {p['conventional_' + key]:>11.2f} {conv.metrics[key]:>10.2f}"
        )
    for name, trace in (("PID", pid), ("conv", conv)):
        peaks = trace.metrics["peak_wheel_force_n"]
        lines.append(
            f"{name} peak wheel force front/middle/rear (N): "
            + " / ".join(f"{peaks[k]:.0f}" for k in ("front", "middle", "rear"))
        )
    lines.append(
        f"success: PID {pid.metrics['success']}, conventional {conv.metrics['success']}; "
        f"crossing time (s): PID {pid.metrics['crossing_time_s']:.2f}, "
        f"conventional {conv.metrics['crossing_time_s']:.2f}"
    )
    return "\n".join(lines)


def rate_table(pid: dict[str, dict], conv: dict[str, dict], n_seeds: int) -> str:
    """The paper's metrics as means over ``n_seeds`` seeds with their 95 % BCa intervals
    (:func:`agents.benchmark.reference_cis` of the PID and the open loop), beside the
    paper's values (text table)."""
    from agents.benchmark import format_ci

    p = PAPER_PRINTED
    lines = [
        f"{'metric':32s} {'PID paper':>10s} {'PID ours':>26s} {'conv paper':>11s}"
        f" {'conv ours':>26s}",
        "-" * 109,
        f"{'crossing success':32s} {'100 %':>10s} {format_ci(pid['success'], percent=True):>26s}"
        f" {'100 %':>11s} {format_ci(conv['success'], percent=True):>26s}",
    ]
    for key, label, unit in PAPER_ROWS:
        ours_pid, ours_conv = format_ci(pid[key], 2), format_ci(conv[key], 2)
        lines.append(
            f"{label + ' (' + unit + ')':32s} {p['pid_' + key]:>10.2f} {ours_pid:>26s}"
            f" {p['conventional_' + key]:>11.2f} {ours_conv:>26s}"
        )
    return "\n".join(lines)


def timeline_table(trace: EpisodeTrace) -> str:
    """When each stage started (s) beside the paper's Fig. 13 timeline."""
    p = PAPER_PRINTED
    ours = trace.stage_start_s
    rows = [
        ("front wheels start", "front_lift", p["timeline_front_s"]),
        ("middle wheels start", "middle_lift", p["timeline_middle_s"]),
        ("rear wheels start", "rear_climb", p["timeline_rear_s"]),
        ("crossing done", "rear_on", p["timeline_done_s"]),
    ]
    lines = [f"{'stage':22s} {'paper (s)':>10s} {'ours (s)':>10s}"]
    for label, stage, paper in rows:
        got = ours.get(stage, math.nan)
        lines.append(f"{label:22s} {paper:>10.2f} {got:>10.2f}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------- plots
def write_plots(traces: dict[str, EpisodeTrace], out: Path) -> list[Path]:
    """Figs. 13–17 in the paper's style (PNG); ``traces`` keyed pid/conventional/pid_411."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    colours = {"pid": "tab:blue", "conventional": "tab:red"}
    labels = {"pid": "PID", "conventional": "conventional (open loop)"}

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for name in ("conventional", "pid"):
        tr = traces[name]
        ax.plot(tr.time_s, 1e3 * (tr.com_z_m - tr.com_z_m[0]), color=colours[name],
                label=labels[name])  # fmt: skip
    ax.set(xlabel="time (s)", ylabel="CoM Y displacement (mm)",
           title="Fig. 13 style: centre-of-mass height, 300 mm step")  # fmt: skip
    ax.legend()
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "fig13_com_displacement.png"))

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for name in ("conventional", "pid"):
        tr = traces[name]
        axes[0].plot(tr.time_s, np.degrees(tr.roll_rad), color=colours[name], label=labels[name])
        axes[1].plot(tr.time_s, np.degrees(tr.pitch_rad), color=colours[name], label=labels[name])
    axes[0].set(xlabel="time (s)", ylabel="swing about X / roll (deg)", title="Fig. 14a style")
    axes[1].set(xlabel="time (s)", ylabel="swing about Z / pitch (deg)", title="Fig. 14b style")
    for a in axes:
        a.legend()
        a.grid(alpha=0.3)
    paths.append(_save(fig, out / "fig14_frame_swing.png"))

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5), sharey=True)
    for a, name in zip(axes, ("conventional", "pid"), strict=True):
        _wheel_forces(a, traces[name], f"Fig. 15 style: wheel forces, {labels[name]}")
    paths.append(_save(fig, out / "fig15_wheel_forces.png"))

    if "pid_411" in traces:
        tr = traces["pid_411"]
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(tr.time_s, np.degrees(tr.roll_rad), label="swing about X (roll)")
        ax.plot(tr.time_s, np.degrees(tr.pitch_rad), label="swing about Z (pitch)")
        status = "crossed" if tr.metrics["success"] else "did not cross"
        ax.set(xlabel="time (s)", ylabel="deg",
               title=f"Fig. 16 style: frame swing, 411.1 mm step (PID, {status})")  # fmt: skip
        ax.legend()
        ax.grid(alpha=0.3)
        paths.append(_save(fig, out / "fig16_swing_411mm.png"))
        fig, ax = plt.subplots(figsize=(7, 3.5))
        _wheel_forces(ax, tr, f"Fig. 17 style: wheel forces, 411.1 mm step (PID, {status})")
        paths.append(_save(fig, out / "fig17_wheel_forces_411mm.png"))
    return paths


def _wheel_forces(ax: Any, tr: EpisodeTrace, title: str) -> None:
    f = tr.wheel_force_n
    for k, name in enumerate(("front", "middle", "rear")):
        ax.plot(tr.time_s, f[:, 2 * k] / 1e3, label=f"{name} (left)")
    ax.set(xlabel="time (s)", ylabel="normal force (kN)", title=title)
    ax.legend()
    ax.grid(alpha=0.3)


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def write_strip(trace: EpisodeTrace, path: Path, columns: int = 4) -> Path:
    """The captured frames as a grid image (Figs. 11–12 style), PNG."""
    import imageio.v3 as iio

    frames = trace.frames
    rows = math.ceil(len(frames) / columns)
    blank = np.zeros_like(frames[0])
    grid = [frames[r * columns : (r + 1) * columns] for r in range(rows)]
    grid[-1] = grid[-1] + [blank] * (columns - len(grid[-1]))
    image = np.concatenate([np.concatenate(row, axis=1) for row in grid], axis=0)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image)
    return path


def write_gif(trace: EpisodeTrace, path: Path, fps: int = 10) -> Path:
    """The captured frames as an animated GIF."""
    import imageio.v3 as iio

    iio.imwrite(path, np.stack(trace.frames), duration=1000 / fps, loop=0)
    return path
