"""The README's code examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_readme_has_exactly_two_setup_commands() -> None:
    text = README.read_text(encoding="utf-8")
    setup = text.split("## Set-up", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0]
    assert setup.split() == ["make", "demo", "make", "test"]


def test_quick_start_runs(capsys) -> None:
    quick = _python_blocks()[0]
    assert len(quick.strip().splitlines()) <= 25
    exec(compile(quick, "README quick start", "exec"), {})
    out = capsys.readouterr().out
    assert "paper metrics so far" in out and "reward terms" in out


def test_reference_controller_example_runs(capsys) -> None:
    exec(compile(_python_blocks()[1], "README PID example", "exec"), {})
    out = capsys.readouterr().out
    assert "'success': True" in out


def test_demo_table_matches_the_generated_reproduction_rows() -> None:
    """The README's 300 mm table (PID and conventional, ours) shows the 20-seed means
    that `swcf docs` computed into docs/paper-reproduction.md (rows
    ``task.*_300.seeds0_19.*``), to the README's precision, with an interval beside each."""
    text = README.read_text(encoding="utf-8")
    doc = (README.parent / "docs" / "paper-reproduction.md").read_text(encoding="utf-8")

    def ours(key: str) -> tuple[float, float]:
        """(value, half a unit of its last printed digit) of a reproduction row."""
        row = next(r for r in doc.splitlines() if r.startswith(f"| `{key}` |"))
        cell = row.split("|")[4].strip()
        places = len(cell.split(".")[1]) if "." in cell else 0
        return float(cell), 0.5 * 10.0**-places

    rows = {
        "CoM vertical fluctuation (mm)": "com_fluctuation_mm",
        "response time (s)": "response_time_s",
        "frame swing about X (deg)": "swing_x_deg",
        "frame swing about Z (deg)": "swing_z_deg",
    }
    for label, key in rows.items():
        cells = next(r for r in text.splitlines() if r.startswith(f"| {label} |")).split("|")
        for col, policy in ((3, "pid"), (5, "conventional")):
            mean, _, interval = cells[col].strip().partition(" [")
            assert interval.endswith("]"), (label, policy, cells[col])
            shown = mean.strip()
            digits = len(shown.split(".")[1]) if "." in shown else 0
            value, half = ours(f"task.{policy}_300.seeds0_19.{key}")
            # both are roundings of one number: they differ by at most the two half-units
            assert abs(float(shown) - value) <= 0.5 * 10.0**-digits + half, (label, policy)
