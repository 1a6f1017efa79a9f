"""The version record that every published table carries, and the reproduction's
episode-by-episode comparison (benchmarks/reproduce.py)."""

from __future__ import annotations

import copy
import subprocess
import sys

import mujoco
import numpy as np
import stable_baselines3

from benchmarks.reproduce import compare_reports
from swcf_env.versions import resolved_versions, versions_line


def test_resolved_versions_are_the_imported_modules_own() -> None:
    v = resolved_versions()
    assert v["mujoco"] == mujoco.__version__
    assert v["numpy"] == np.__version__
    assert v["stable-baselines3"] == stable_baselines3.__version__
    assert v["python"] == ".".join(map(str, sys.version_info[:3]))
    assert v["cpu"]


def test_the_ci_line_names_every_package_that_can_move_a_number() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "swcf_env.versions"], capture_output=True, text=True, check=True
    ).stdout
    assert out.startswith("resolved versions: ") and out.count("\n") == 1
    for name in ("mujoco", "numpy", "numba", "torch", "gymnasium", "stable-baselines3"):
        assert f"{name} " in out
    assert f"mujoco {mujoco.__version__}," in out
    assert versions_line({"a": "1", "b": "2"}) == "a 1, b 2"


def _report(successes: list[bool], com: list[float]) -> dict:
    episodes = [
        {"seed": k, "success": s, "com_fluctuation_mm": c}
        for k, (s, c) in enumerate(zip(successes, com, strict=True))
    ]
    return {
        "results": [
            {
                "policy": "pid",
                "height_mm": 300.0,
                "episodes": episodes,
                "aggregate": {
                    "success_rate": sum(successes) / len(successes),
                    "com_fluctuation_mm": sum(com) / len(com),
                },
            }
        ]
    }


def test_compare_reports_tells_bitwise_from_a_last_digit_difference_and_a_missing_cell() -> None:
    published = _report([True, False], [100.0, 120.0])
    same = copy.deepcopy(published)
    assert [r["status"] for r in compare_reports(published, same)] == ["bitwise"]
    moved = copy.deepcopy(published)
    moved["results"][0]["episodes"][1]["com_fluctuation_mm"] = np.nextafter(120.0, 200.0)
    [row] = compare_reports(published, moved)
    assert row["status"] == "differs" and row["success"] == (0.5, 0.5)
    assert compare_reports(published, {"results": []})[0]["status"] == "missing"
