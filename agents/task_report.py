"""Task rows of the paper-reproduction report: our PID and conventional (open-loop)
crossings beside the paper's ADAMS/Simulink results (§5–6, Figs. 13–17), the crossing
timeline, the null baselines' wheels-only limit and how the metrics move with their band.

They live in ``agents`` (they run the reference policies); ``swcf docs`` and
``swcf paper --task`` add them to the report that :mod:`swcf_env.reproduction` builds.
"""

from __future__ import annotations

import math

import numpy as np

from agents.demo import EpisodeTrace, run_episode
from swcf_env import task
from swcf_env.contact import chassis_mass
from swcf_env.params import ASSUMPTIONS, PAPER_PRINTED
from swcf_env.report_rows import Row

NOTE_SWING = (
    "with the paper's leg geometry the frame must pitch nose-up to lift the middle wheels "
    "onto the step (least pitch: rows least_pitch_*); the controller cannot remove it"
)
PAPER_TIMELINE_DISTANCE_M = 2.25
"""``obstacle_distance`` of the paper-timeline scenario, m: at the default 0.5 m/s the
front stage then starts near the paper's 2.5 s and the crossing ends by its 10 s (2.3 m
ended it at 10.01 s; default distance 1.4 m: front stage at ≈ 0.7 s)."""
STATIC_WHEEL_LOAD_N = chassis_mass() * 9.81 / 6.0
"""The chassis weight shared by six wheels, N."""


SEED_ROWS_SEEDS = 20
"""Seeds of the rate rows (:func:`seed_rows`): the benchmark's 0–19."""
SEED_ROW_METRICS = (
    ("com_fluctuation_mm", "CoM vertical fluctuation", "mm", 1),
    ("response_time_s", "response time", "s", 2),
    ("swing_x_deg", "frame swing about X (roll)", "deg", 2),
    ("swing_z_deg", "frame swing about Z (pitch)", "deg", 2),
)
"""(metric, quantity, unit, digits) of the rate rows; the paper prints each at 300 mm."""


def compare_note(pid: float, conv: float, what: str) -> str:
    """How the PID's ``what`` compares with the open-loop one's (seed 0 alone: a claim
    about the ranking is made by the 20-seed rows, :func:`seed_rows`)."""
    verdict = "lower" if pid < conv else "not lower"
    return (
        f"seed 0: PID {pid:.1f} vs open loop {conv:.1f}, the PID's {what} {verdict} "
        "(one episode; the ranking is the seeds0_19 rows')"
    )


def seed_rows(n_seeds: int = SEED_ROWS_SEEDS) -> list[Row]:
    """PID and open loop at 300 and 411.1 mm over seeds ``0 … n_seeds − 1``, as the
    benchmark runs them (its ``pid`` and ``conventional`` rows): success rate and the
    paper's metrics as means, each with its 95 % BCa interval in the note, and at 300 mm
    the PID-minus-open-loop ranking of every metric judged by the intervals."""
    from agents.benchmark import reference_cis

    p = PAPER_PRINTED
    cis = {
        (name, tag): reference_cis(name, height, n_seeds)
        for name in ("pid", "conventional")
        for tag, height in (("300", 0.300), ("411", 0.4111))
    }

    def interval(ci: dict, digits: int, scale: float = 1.0) -> str:
        return f"[{scale * ci['lo']:.{digits}f}, {scale * ci['hi']:.{digits}f}]"

    seeds = f"seeds 0–{n_seeds - 1}"
    rows: list[Row] = []
    for (name, tag), ci in cis.items():
        label = "open loop" if name == "conventional" else name
        height = "300 mm" if tag == "300" else "411.1 mm"
        key = f"task.{name}_{tag}.seeds0_{n_seeds - 1}"
        rows.append(
            Row(f"{key}.success", f"{label}: crossing rate, {height}", 1.0,
                ci["success"]["mean"], "1",
                f"{seeds}; 95 % BCa {interval(ci['success'], 0, 100)} %", "task")
        )  # fmt: skip
        for metric, quantity, unit, digits in SEED_ROW_METRICS:
            if tag == "411" and metric not in ("swing_x_deg", "swing_z_deg"):
                continue
            paper_key = f"{name}_{metric}" if tag == "300" else f"pid_411_{metric}"
            note = f"mean of {seeds}; 95 % BCa {interval(ci[metric], digits)}"
            if tag == "300" and name == "pid":
                other = cis[("conventional", "300")][metric]
                if ci[metric]["hi"] < other["lo"]:
                    verdict = "below the open loop's (intervals apart)"
                elif ci[metric]["lo"] > other["hi"]:
                    verdict = "above the open loop's (intervals apart)"
                else:
                    verdict = "not told apart from the open loop's (intervals overlap)"
                note += f"; PID {verdict}"
            rows.append(
                Row(f"{key}.{metric}", f"{label}: {quantity}, {height} (mean)",
                    p.get(paper_key) if name == "pid" or tag == "300" else None,
                    ci[metric]["mean"], unit, note, "task")
            )  # fmt: skip
    return rows


def task_rows(seed: int = 0, limit: bool = True, n_seeds: int = SEED_ROWS_SEEDS) -> list[Row]:
    """Run PID, open loop and servo at 300 mm, PID and open loop at 411.1 mm, the legs
    held, the paper-timeline scenario, the rate rows over ``n_seeds`` seeds and
    (``limit``) the wheels-only limit search."""
    pid = run_episode("pid", 0.300, seed)
    conv = run_episode("conventional", 0.300, seed)
    pid_411 = run_episode("pid", 0.4111, seed)
    conv_411 = run_episode("conventional", 0.4111, seed)
    servo = run_episode("servo", 0.300, seed)
    held = run_episode("hold", 0.300, seed)
    paced = run_episode("pid", 0.300, seed, obstacle_distance=PAPER_TIMELINE_DISTANCE_M)
    rows = rows_from_traces(pid, conv, pid_411)
    rows += [
        Row("task.conventional_411.success", "open loop: crossing success, 411.1 mm", 1.0,
            float(conv_411.metrics["success"]), "1", "", "task"),
        Row("task.servo_300.success", "K_e servo (third reading): success, 300 mm", None,
            float(servo.metrics["success"]), "1", "", "task"),
        Row("task.servo_300.com_fluctuation_mm", "K_e servo: CoM vertical fluctuation", None,
            servo.metrics["com_fluctuation_mm"], "mm", "", "task"),
        Row("task.hold_300.success", "legs held (zero stroke action): success, 300 mm", None,
            float(held.metrics["success"]), "1",
            "no crossing sequence, no crossing (the full null suite: tests/test_null_baselines.py)",
            "task"),
    ]  # fmt: skip
    rows += load_rows(pid)
    rows += bounce_rows(
        pid, conv, pid_411, run_episode("pid_capped", 0.300, seed),
        run_episode("pid_capped", 0.4111, seed),
    )  # fmt: skip
    rows += sensitivity_rows(pid)
    rows += timeline_rows(paced, "paper_pace", PAPER_TIMELINE_DISTANCE_M)
    rows += limit_window_rows(paced)
    rows += seed_rows(n_seeds)
    if limit:
        rows += wheels_only_rows(seed)
    return rows


def load_rows(pid: EpisodeTrace) -> list[Row]:
    """Peak force ratio, mean wheel load and contact fraction per pair (PID, 300 mm)."""
    m = pid.metrics
    peak = max(m["peak_wheel_force_n"].values())
    rows = [
        Row("task.pid_300.peak_force_ratio",
            "pid: peak wheel normal force (10 ms mean) / static wheel load, 300 mm", None,
            peak / STATIC_WHEEL_LOAD_N, "1",
            f"static load {STATIC_WHEEL_LOAD_N:.0f} N; target ≤ 4 not met (per stage below)",
            "task"),
    ]  # fmt: skip
    rows += stage_peak_rows(pid)
    for pair in task.PAIRS:
        rows += [
            Row(f"task.pid_300.mean_load_{pair}_n", f"pid: mean {pair} wheel load, crossing",
                None, m["mean_wheel_load_n"][pair], "N", "first contact to success", "task"),
            Row(f"task.pid_300.contact_fraction_{pair}", f"pid: {pair} wheels in contact",
                None, m["contact_fraction"][pair], "1",
                "fraction of the crossing with both wheels > 50 N (paper: adhesion kept; "
                "ours lifts each pair in turn)", "task"),
        ]  # fmt: skip
    return rows


def bounce_rows(
    pid: EpisodeTrace,
    conv: EpisodeTrace,
    pid_411: EpisodeTrace,
    capped: EpisodeTrace,
    capped_411: EpisodeTrace,
) -> list[Row]:
    """How much of each episode the chassis spends in the air, and the PID with DF's Kp
    capped at K_e (``gains="capped"``) beside Table 3's."""
    sec = "task"
    rows = [
        Row(f"task.{tr.policy}_{tag}.airborne_fraction",
            f"{tr.policy}: steps with no wheel in contact, {label}", None,
            tr.metrics["airborne_fraction"], "1",
            "every wheel ≤ 50 N: the chassis bouncing off its tyres", sec)
        for tr, tag, label in ((pid, "300", "300 mm"), (conv, "300", "300 mm"),
                               (pid_411, "411", "411.1 mm"), (capped, "300", "300 mm"))
    ]  # fmt: skip
    m, m4 = capped.metrics, capped_411.metrics
    peak = max(m["peak_wheel_force_n"].values()) / STATIC_WHEEL_LOAD_N
    note_411 = (
        "" if m4["success"] else "the rear wheels stay at the face (411.1 mm, above the "
        "0.4 m wheel radius) from the start of rear_climb to the 11 s horizon; Table 3's "
        "PID gets them up while the chassis bounces (airborne steps above)"
    )  # fmt: skip
    rows += [
        Row("task.pid_capped_300.success", "pid, DF Kp capped at K_e: success, 300 mm", None,
            float(m["success"]), "1", "", sec),
        Row("task.pid_capped_300.peak_force_ratio",
            "pid, DF Kp capped: peak wheel force / static load, 300 mm", None, peak, "1",
            "no DF bounce after the crossing; the face and landing peaks remain", sec),
        Row("task.pid_capped_300.com_fluctuation_mm", "pid, DF Kp capped: CoM fluctuation",
            None, m["com_fluctuation_mm"], "mm", "", sec),
        Row("task.pid_capped_411.success", "pid, DF Kp capped at K_e: success, 411.1 mm", None,
            float(m4["success"]), "1", note_411, sec),
    ]  # fmt: skip
    return rows


STAGE_PEAK_NOTES = {
    "front_lift": "front wheels lifted: until the lift has swung the middle wheels ahead of "
    "the CoM the chassis pitches on its middle wheels, rear wheels off the ground, then drops "
    "onto them (python -m benchmarks.force_peaks)",
    "rear_climb": "rear wheels driven against the step face, climbing it on traction",
    "rear_on": "Table 3's DF loop sustains a ≈ 7 Hz bounce of the chassis on its tyres "
    "(steps with no wheel in contact; none with DF's Kp capped at K_e)",
}
"""What the largest peaks of a stage are, as the traces show them (docs/paper-reproduction.md)."""


def stage_peak_rows(trace: EpisodeTrace) -> list[Row]:
    """Peak wheel normal force (10 ms mean) / static wheel load within each stage of the
    crossing sequence (from a stage's first step to the next stage's)."""
    starts = sorted((t, s) for s, t in trace.stage_start_s.items() if math.isfinite(t))
    peak = np.asarray(trace.wheel_force_n).max(axis=1)
    t = np.asarray(trace.time_s)
    rows = []
    for k, (t0, stage) in enumerate(starts):
        t1 = starts[k + 1][0] if k + 1 < len(starts) else math.inf
        inside = (t >= t0) & (t < t1)
        if not inside.any():
            continue
        rows.append(Row(f"task.{trace.policy}_300.peak_force_ratio.{stage}",
                        f"{trace.policy}: peak wheel force / static load in {stage}", None,
                        float(peak[inside].max()) / STATIC_WHEEL_LOAD_N, "1",
                        STAGE_PEAK_NOTES.get(stage, ""), "task"))  # fmt: skip
    return rows


def sensitivity_rows(pid: EpisodeTrace) -> list[Row]:
    """How the metrics move with their one parameter: the response band halved and
    doubled; the profile-based fluctuation has none, beside it the former windowed
    definition at 0.5 / 1 / 2 s. From the samples the env's recorder reduces (the
    control steps, without the trace's reset row), so the ±5 mm row is the metric."""
    m = pid.metrics
    t, z = pid.time_s[1:], pid.com_z_m[1:]
    profile = task.prescribed_com_profile(
        t, z[0], pid.obstacle_height_m, m["first_contact_s"], m["transition_times_s"]
    )
    dev = z - profile
    rows = []
    for band_mm in (2.5, 5.0, 10.0):
        settle = task.transition_response_times(t, dev, m["transition_times_s"], band_mm * 1e-3)
        rows.append(Row(f"task.pid_300.response_time_band_{band_mm:g}mm_s",
                        f"pid: response time, band ±{band_mm:g} mm", None,
                        max(settle) if settle else 0.0, "s",
                        "longest of the three wheel-pair transitions", "task"))  # fmt: skip
    dt = float(np.median(np.diff(t)))
    for window in (0.5, 1.0, 2.0):
        d = task.detrend(z, dt, window)
        rows.append(Row(f"task.pid_300.com_fluctuation_window_{window:g}s_mm",
                        f"pid: CoM fluctuation, former {window:g} s detrending window", None,
                        1e3 * float(d.max() - d.min()), "mm",
                        "for contrast: the reported value uses the prescribed profile",
                        "task"))  # fmt: skip
    return rows


END_STOP_M = 1e-3
"""A cylinder within this of a stroke end counts as at it, m (as the env's end-stop count)."""


def limit_window_rows(trace: EpisodeTrace) -> list[Row]:
    """§6's limit-position window: the longest stretch with some push rod at a stroke
    end (s), and the frame's swings about X and Z within it (deg)."""
    from swcf_env import kinematics as kin
    from swcf_env.physics import CYLINDER_MECHANISMS

    p = PAPER_PRINTED
    lo = np.array([kin.stroke_limits(m)[0] for m in CYLINDER_MECHANISMS])
    hi = np.array([kin.stroke_limits(m)[1] for m in CYLINDER_MECHANISMS])
    x = trace.cylinder_length_m
    at_end = ((x - lo < END_STOP_M) | (hi - x < END_STOP_M)).any(axis=1)
    best, run_start, span = (0, 0), None, 0
    for k, flag in enumerate([*at_end, False]):
        if flag and run_start is None:
            run_start = k
        elif not flag and run_start is not None:
            if k - run_start > span:
                best, span = (run_start, k), k - run_start
            run_start = None
    a, b = best
    t = trace.time_s
    note = "paper-pace PID run; a cylinder within 1 mm of a stroke end, longest stretch"
    if span == 0:
        values = (math.nan,) * 4
    else:
        roll = np.degrees(trace.roll_rad[a:b])
        pitch = np.degrees(trace.pitch_rad[a:b])
        values = (t[a], t[b - 1], float(np.ptp(roll)), float(np.ptp(pitch)))
    rows = []
    for (key, label, unit), value in zip(
        (("start_s", "starts", "s"), ("end_s", "ends", "s"),
         ("swing_x_deg", "frame swing about X in it", "deg"),
         ("swing_z_deg", "frame swing about Z in it", "deg")),
        values, strict=True,
    ):  # fmt: skip
        rows.append(Row(f"task.limit_window.{key}", f"pid: limit-position window {label}",
                        p[f"limit_window_{key}"], value, unit, note, "task"))  # fmt: skip
    return rows


def wheels_only_rows(seed: int = 0) -> list[Row]:
    """The highest step the best constant pose crosses (10 mm grid)."""
    from agents.null_baselines import wheels_only_limit

    limit, pose = wheels_only_limit(seed=seed)
    pose_txt = "none" if pose is None else "/".join(f"{v:+.1f}" for v in pose)
    return [
        Row("task.wheels_only_limit_mm", "highest step a constant leg pose crosses", None,
            1e3 * limit, "mm",
            f"best pose AC/DF/KL {pose_txt} (27 poses, seed {seed}); above it the legs are "
            "needed", "task"),
    ]  # fmt: skip


def timeline_rows(trace: EpisodeTrace, name: str, distance: float) -> list[Row]:
    """Stage start times of ``trace`` beside the paper's Fig. 13 timeline."""
    p = PAPER_PRINTED
    a = ASSUMPTIONS
    note = (
        f"drive {a.wheel_speed:g} rad/s × {a.wheel_radius:g} m = "
        f"{a.wheel_speed * a.wheel_radius:.2f} m/s, step {distance:g} m ahead"
    )
    rows = []
    for label, stage, key in (
        ("front wheels start crossing", "front_lift", "timeline_front_s"),
        ("middle wheels start crossing", "middle_lift", "timeline_middle_s"),
        ("rear wheels start crossing", "rear_climb", "timeline_rear_s"),
        ("crossing done", "rear_on", "timeline_done_s"),
    ):
        start = trace.stage_start_s.get(stage, math.nan)
        prefix = "task.timeline" if name == "default" else f"task.timeline_{name}"
        rows.append(Row(f"{prefix}.{stage}_s", f"pid ({name}): {label}", p[key],
                        start, "s", note, "task"))  # fmt: skip
    return rows


def rows_from_traces(pid: EpisodeTrace, conv: EpisodeTrace, pid_411: EpisodeTrace) -> list[Row]:
    """The task rows from already-run episodes."""
    p = PAPER_PRINTED
    rows: list[Row] = []
    com_note = compare_note(
        pid.metrics["com_fluctuation_mm"], conv.metrics["com_fluctuation_mm"], "CoM fluctuation"
    )
    for name, tr in (("pid", pid), ("conventional", conv)):
        m = tr.metrics
        rows += [
            Row(f"task.{name}_300.success", f"{name}: crossing success, 300 mm", 1.0,
                float(m["success"]), "1", "", "task"),
            Row(f"task.{name}_300.com_fluctuation_mm", f"{name}: CoM vertical fluctuation",
                p[f"{name}_com_fluctuation_mm"], m["com_fluctuation_mm"], "mm", com_note,
                "task"),
            Row(f"task.{name}_300.response_time_s", f"{name}: response time",
                p[f"{name}_response_time_s"], m["response_time_s"], "s",
                "ours: longest time, after a wheel pair passes the face, until the CoM is "
                "back within ±5 mm of the prescribed profile", "task"),
            Row(f"task.{name}_300.swing_x_deg", f"{name}: frame swing about X (roll)",
                p[f"{name}_swing_x_deg"], m["swing_x_deg"], "deg",
                "a straight, symmetric crossing hardly rolls our frame", "task"),
            Row(f"task.{name}_300.swing_z_deg", f"{name}: frame swing about Z (pitch)",
                p[f"{name}_swing_z_deg"], m["swing_z_deg"], "deg", NOTE_SWING, "task"),
            Row(f"task.{name}_300.peak_middle_force_n", f"{name}: peak middle-wheel force",
                None, m["peak_wheel_force_n"]["middle"], "N", "paper plots, prints none",
                "task"),
        ]  # fmt: skip
    m = pid_411.metrics
    note_411 = "" if m["success"] else (
        "not crossed on this seed (2 of seeds 0–4; open loop 5 of 5): the rear wheels climb the "
        "face on traction with the frame pitched past the least pitch, and it tips past 35°"
    )  # fmt: skip
    rows += [
        Row("task.pid_411.success", "pid: crossing success, 411.1 mm", 1.0, float(m["success"]),
            "1", note_411, "task"),
        Row("task.pid_411.swing_x_deg", "pid: frame swing about X, 411.1 mm",
            p["pid_411_swing_x_deg"], m["swing_x_deg"], "deg", "", "task"),
        Row("task.pid_411.swing_z_deg", "pid: frame swing about Z, 411.1 mm",
            p["pid_411_swing_z_deg"], m["swing_z_deg"], "deg", note_411 or NOTE_SWING, "task"),
    ]  # fmt: skip
    rows += timeline_rows(pid, "default", ASSUMPTIONS.obstacle_distance)
    return rows
