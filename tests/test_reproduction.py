"""The reproduction report: computed, complete, and consistent with the kinematics."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from table2 import hand_wh

from agents.cli import main
from swcf_env import reproduction

REQUIRED = [
    "theta1_deg_at_AC_min",
    "theta1_deg_at_AC_max",
    "theta3_deg_at_DF_min",
    "theta3_deg_at_DF_max",
    "theta9_deg_at_KL_min",
    "theta9_deg_at_KL_max",
    "front_max_crossing_height_mm",
    "rear_max_crossing_height_mm",
]


def test_paper_json_has_required_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["paper", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in REQUIRED:
        assert set(data[key]) >= {"paper", "ours"}
        assert math.isfinite(data[key]["ours"])
    for section in ("hydraulic_rig", "hydraulic_rig_2ms"):
        for mech in ("AC", "DF", "KL"):
            fig = data[section][mech]
            keys = {"omega_peak_rad_s", "zeta_identified", "max_mag_err_db", "max_phase_err_deg"}
            assert keys <= set(fig) and all(math.isfinite(fig[k]) for k in keys)
    assert {"loop.KL.gain_margin_db.in_place", "loop.AC.reflected_mass"} <= set(data)
    # the values are the paper's inputs worked by hand: θ1 at the AC stroke ends (eq. 25,
    # ∠ABC by the law of cosines with AB 267.42, BC 348.5 mm, + 9.9° − 22.5°), the front
    # step limit within 1 mm of the printed 411.1 (the paper rounds its angles), and the
    # rig's resonance at ω_h = sqrt(4 β_e A_p²/(m V_t)) of Table 2
    for key, stroke in (("theta1_deg_at_AC_min", 250.0), ("theta1_deg_at_AC_max", 350.0)):
        cos_abc = (267.42**2 + 348.5**2 - stroke**2) / (2 * 267.42 * 348.5)
        assert data[key]["ours"] == pytest.approx(math.degrees(math.acos(cos_abc)) + 9.9 - 22.5)
    assert data["front_max_crossing_height_mm"]["ours"] == pytest.approx(411.1, abs=1.0)
    for mech in ("AC", "DF", "KL"):
        wh = hand_wh(mech)
        assert data["hydraulic_rig"][mech]["omega_peak_rad_s"] == pytest.approx(wh, rel=5e-3)


def test_front_crossing_height_reproduces_paper_within_rounding() -> None:
    rows = {r.key: r for r in reproduction.geometry_rows()}
    # the paper's 411.1 mm used angles rounded to 0.1°/0.01°: agree within 1 mm
    assert rows["front_max_crossing_height_mm"].difference == pytest.approx(0.0, abs=1.0)


def test_known_disagreements_are_flagged_with_notes() -> None:
    rows = {r.key: r for r in reproduction.geometry_rows()}
    for key in ("theta3_deg_at_DF_min", "p_y2max_mm", "KIL_deg_at_KL_min"):
        assert abs(rows[key].difference) > 0.5
        assert "we use" in rows[key].note or "off the cosine law" in rows[key].note


def test_report_cells_print_last_bit_neighbours_alike() -> None:
    """A value computed as 10 − 2e-15 on one CPU and 10 + 2e-15 on another prints the same."""
    assert reproduction._fmt(10.0 - 2e-15) == reproduction._fmt(10.0 + 2e-15) == "10.00"
    assert reproduction._fmt(9.99996) == "10.00"
    assert reproduction._fmt(9.9994) == "9.9994"
    assert reproduction._fmt(1.5) == "1.5"
    assert reproduction._fmt(-10.0 + 1e-15) == "-10.00"


def test_generated_report_matches_committed_doc() -> None:
    """Every computed section of the committed report is what the code computes now."""
    from pathlib import Path

    doc = Path(__file__).resolve().parent.parent / "docs" / "paper-reproduction.md"
    text = doc.read_text(encoding="utf-8")
    for row in reproduction.all_rows():  # geometry and hydraulics (the task rows need sims)
        line = next((ln for ln in text.splitlines() if f"| `{row.key}` |" in ln), None)
        assert line is not None, f"{row.key} missing: run `swcf docs`"
        assert reproduction._fmt(row.ours) in line, f"{row.key} stale: run `swcf docs`"


def test_rate_rows_are_the_means_of_the_seeds_episodes() -> None:
    """The rate rows run the benchmark's evaluation path; their means equal those of the
    demo's episode loop on the same seeds (a second path), and the paper's value stands
    beside each 300 mm metric."""
    from agents.demo import run_episode
    from agents.task_report import seed_rows
    from swcf_env.params import PAPER_PRINTED

    rows = {r.key: r for r in seed_rows(2)}
    for name in ("pid", "conventional"):
        runs = [run_episode(name, 0.300, s).metrics for s in (0, 1)]
        for metric in ("com_fluctuation_mm", "swing_x_deg", "swing_z_deg"):
            row = rows[f"task.{name}_300.seeds0_1.{metric}"]
            assert row.ours == pytest.approx(np.mean([m[metric] for m in runs]), rel=1e-12)
            assert row.paper == PAPER_PRINTED[f"{name}_{metric}"]
        assert rows[f"task.{name}_300.seeds0_1.success"].ours == np.mean(
            [float(m["success"]) for m in runs]
        )
    assert "PID" in rows["task.pid_300.seeds0_1.com_fluctuation_mm"].note


def test_task_rows_report_the_crossing() -> None:
    from agents.task_report import task_rows

    rows = {r.key: r for r in task_rows(limit=False, n_seeds=2)}
    assert rows["task.pid_300.success"].ours == 1.0
    assert rows["task.conventional_300.success"].ours == 1.0
    # the timeline is ordered as the paper's stages are
    t = [rows[f"task.timeline.{s}_s"].ours for s in ("front_lift", "middle_lift", "rear_climb")]
    assert t == sorted(t)
    # the sensitivity rows reduce the recorder's samples: at the metric's own ±5 mm band
    # they give the metric
    assert (rows["task.pid_300.response_time_band_5mm_s"].ours
            == rows["task.pid_300.response_time_s"].ours)  # fmt: skip


@pytest.mark.parametrize(
    "command",
    ["paper", "docs", "demo", "model", "train", "evaluate", "benchmark", "bench", "curve"],
)
def test_every_cli_command_has_help(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    assert f"usage: swcf {command}" in capsys.readouterr().out


def test_cli_wires_each_command_to_its_own_runner() -> None:
    """A module's imported helpers (e.g. a library ``run_benchmark``) are not its entry."""
    from agents.cli import SUBCOMMANDS, _load

    for name, (module, _) in SUBCOMMANDS.items():
        _, run = _load(module, name)
        assert run.__module__ == module, (name, run.__module__)


def test_stage_peak_rows_split_the_force_trace_at_stage_starts() -> None:
    """Each stage's peak is the largest force from its start to the next stage's start,
    over the static wheel load (synthetic trace: one spike per stage)."""
    import numpy as np

    from agents.demo import EpisodeTrace
    from agents.task_report import STATIC_WHEEL_LOAD_N, stage_peak_rows

    t = np.arange(0.0, 3.0, 0.01)
    force = np.full((t.size, 6), STATIC_WHEEL_LOAD_N)
    force[50, 3] = 2.0 * STATIC_WHEEL_LOAD_N  # approach (0–1 s)
    force[100, 0] = 5.0 * STATIC_WHEEL_LOAD_N  # the first sample of front_lift (1–2 s)
    force[250, 5] = 3.0 * STATIC_WHEEL_LOAD_N  # front_on (2 s – end)
    z = np.zeros_like(t)
    trace = EpisodeTrace("pid", 0.3, t, z, z, z, force, {},
                         {"approach": 0.0, "front_lift": 1.0, "front_on": 2.0})  # fmt: skip
    got = {r.key.rsplit(".", 1)[1]: r.ours for r in stage_peak_rows(trace)}
    assert got == pytest.approx({"approach": 2.0, "front_lift": 5.0, "front_on": 3.0})
