"""The performance suite's outputs stay in sync: the README shows the committed run."""

from __future__ import annotations

import json
from pathlib import Path

from benchmarks.run import README_END, README_START, TARGETS, readme_table, update_readme

ROOT = Path(__file__).resolve().parents[1]


def _results() -> dict:
    return json.loads((ROOT / "benchmarks" / "results.json").read_text())


def test_readme_table_is_the_committed_run() -> None:
    """The README's performance block is readme_table() of benchmarks/results.json, and
    that run has a row for every target."""
    res = _results()
    assert set(res["targets"]) == set(TARGETS)
    text = (ROOT / "README.md").read_text()
    block = text[text.index(README_START) + len(README_START) : text.index(README_END)]
    assert block.strip() == readme_table(res).strip()


def test_update_readme_replaces_only_the_block(tmp_path: Path) -> None:
    res = _results()
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\nbefore\n{README_START}\nstale\n{README_END}\nafter\n")
    assert update_readme(readme, res)
    text = readme.read_text()
    assert "stale" not in text and readme_table(res) in text
    assert text.startswith("# title\n\nbefore\n") and text.endswith(f"{README_END}\nafter\n")
    plain = tmp_path / "PLAIN.md"
    plain.write_text("no markers\n")
    assert not update_readme(plain, res) and plain.read_text() == "no markers\n"
