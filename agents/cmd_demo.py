"""``swcf demo``: the main job — the paper's PID chassis crossing the 300 mm step.

Prints the paper's metrics for PID and conventional control side by side with the
paper's values — one seeded episode, then their means over ``--seeds`` seeds with 95 %
BCa intervals (the claim: one episode's roll can rank the two either way) — the crossing
timeline, and writes the plots (Figs. 13–17 style), an image strip of the crossing (Figs.
11–12 style) and a GIF into ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.cli_types import nonneg_int

RATE_SEEDS = 20
"""Default ``--seeds``: the benchmark's seeds 0–19."""


def rate_seeds(text: str) -> int:
    """An ``argparse`` type: 0 (no rates) or an integer ≥ 2 (an interval needs two)."""
    value = nonneg_int(text)
    if value == 1:
        raise argparse.ArgumentTypeError("must be 0 (no rates) or ≥ 2 (an interval needs two)")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``swcf demo``."""
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    parser.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    parser.add_argument(
        "--obstacle-height-mm", type=float, default=300.0, help="step height, mm (default 300)"
    )
    parser.add_argument(
        "--no-411", action="store_true", help="skip the 411.1 mm limit case (Figs. 16-17)"
    )
    parser.add_argument("--no-render", action="store_true", help="skip the image strip and GIF")
    parser.add_argument(
        "--seeds",
        type=rate_seeds,
        default=RATE_SEEDS,
        help="seeds 0…N−1 of the PID and open-loop rates (mean [95 %% BCa]); 0: none "
        "(default %(default)s)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the demo; return 0 when the PID chassis crossed the step."""
    from tqdm import tqdm

    from agents import demo
    from swcf_env.render import gl_available

    args.out.mkdir(parents=True, exist_ok=True)  # an unwritable --out fails before the run
    height = args.obstacle_height_mm / 1e3
    render = not args.no_render and gl_available()
    if not args.no_render and not render:
        print(
            "no OpenGL backend (EGL/OSMesa): skipping the image strip and GIF; "
            "`make gl` installs libegl-mesa0 libgl1-mesa-dri libosmesa6",
            file=sys.stderr,
        )
    jobs = [("pid", height, render), ("conventional", height, False), ("hold", height, False)]
    if not args.no_411:
        jobs.append(("pid", 0.4111, False))
    traces: dict[str, demo.EpisodeTrace] = {}
    steps = [demo.episode_steps(name) for name, _, _ in jobs]  # each at its control period
    rates = ("pid", "conventional") if args.seeds else ()
    rate_steps = {name: demo.episode_steps(name) for name in rates}
    total = sum(steps) + args.seeds * sum(rate_steps.values())
    cis: dict[str, dict] = {}
    with tqdm(total=total, unit="step", desc="simulating", mininterval=1.0) as bar:
        for (name, h, with_frames), n in zip(jobs, steps, strict=True):
            key = name if h == height else f"{name}_411"
            start = bar.n
            traces[key] = demo.run_episode(
                name, h, args.seed, frame_every_s=0.4 if with_frames else None,
                on_step=lambda: bar.update(1),
            )  # fmt: skip
            bar.update(start + n - bar.n)  # an episode that ended early (tip-over)
        if rates:
            from agents.benchmark import reference_cis

        for name in rates:
            n = rate_steps[name]
            cis[name] = reference_cis(
                name, height, args.seeds, on_episode=lambda _rec, n=n: bar.update(n)
            )
    pid, conv = traces["pid"], traces["conventional"]
    print(f"\nSWCF-v0, {args.obstacle_height_mm:.1f} mm step, seed {args.seed} "
          "(paper: ADAMS/Simulink; ours: MuJoCo + hydraulic bank)\n")  # fmt: skip
    print(demo.comparison_table(pid, conv))
    if cis:
        print(
            f"\nThe same over seeds 0–{args.seeds - 1}, mean [95 % BCa] (the claims: one "
            "episode's roll can rank PID and open loop either way)\n"
        )
        print(demo.rate_table(cis["pid"], cis["conventional"], args.seeds))
        print()
    held = traces["hold"].metrics
    print(
        f"legs held (zero stroke action, no crossing sequence): success {held['success']}, "
        f"CoM {held['com_fluctuation_mm']:.1f} mm, swing X {held['swing_x_deg']:.2f} deg, "
        f"swing Z {held['swing_z_deg']:.2f} deg"
    )
    print("\nCrossing timeline (PID)\n" + demo.timeline_table(pid))
    if "pid_411" in traces:
        m = traces["pid_411"].metrics
        print(f"\n411.1 mm step, PID, seed {args.seed}: success {m['success']}, swing X "
              f"{m['swing_x_deg']:.2f} deg (paper ≤ 3), swing Z {m['swing_z_deg']:.2f} deg "
              "(paper ≤ 2); one episode at the limit step, where the last bits decide a seed: "
              "the rate over seeds is `swcf benchmark`'s")  # fmt: skip
    paths = demo.write_plots(traces, args.out)
    if render and pid.frames:
        import importlib.util

        if importlib.util.find_spec("imageio") is None:
            print(
                "image strip and GIF skipped: they need imageio (pip install 'swcf-env[video]')",
                file=sys.stderr,
            )
        else:
            paths.append(demo.write_strip(pid, args.out / "crossing_strip_pid.png"))
            try:
                paths.append(demo.write_gif(pid, args.out / "crossing_pid.gif"))
            except Exception as exc:  # noqa: BLE001 - a missing writer must not fail the demo
                print(f"GIF skipped ({exc})", file=sys.stderr)
    print("\nwrote:\n" + "\n".join(f"  {p}" for p in paths))
    return 0 if pid.metrics["success"] else 1
