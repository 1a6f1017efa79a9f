"""Every shell and Python snippet of README.md and docs/*.md, run from the installed wheel
(with the ``train`` and ``video`` extras) in an empty folder (marked ``extras``: ``.ci/run``
stage 2, ``make test-extras``); the extractor's own test runs by default.

The rules (also for whoever writes a snippet):

* Fenced blocks marked ``bash``, ``sh``, ``shell`` or ``python`` are run; other blocks
  (``yaml``, output, diagrams) are not commands.  A block is left out only by a comment
  ``<!-- snippet: skip REASON -->`` on the last non-blank line above its fence.
* Each document runs in its own empty folder, its blocks in document order, so a block may
  use what an earlier block of the same document wrote (``runs/ppo`` …).
* A shell block runs command by command (``\\`` continuations joined, comments dropped),
  each with ``bash -c``; a Python block runs as a script file (``python snippet.py``: so
  a ``SubprocVecEnv`` needs its ``if __name__ == "__main__":``).
* Short budgets, by :data:`BUDGET` (pattern → replacement, on the text of every command
  and Python block), and every ``swcf train`` gets ``--timesteps 2048 --n-envs 2
  --eval-freq 1024 --save-freq 1024 --eval-episodes 1`` where it gives none of its own; a
  checkpoint ``rl_model_N_steps`` becomes the one written at 1024 steps.
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest
from wheel_venv import ROOT, clean_env, install_wheel

DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUN_LANGUAGES = {"bash": "shell", "sh": "shell", "shell": "shell", "python": "python"}
SKIP = re.compile(r"<!--\s*snippet:\s*skip\b(?P<reason>.*?)-->")
FENCE = re.compile(r"^(?P<indent>[ ]*)```(?P<lang>[\w-]*)[ \t]*$")
BUDGET: list[tuple[str, str]] = [
    (r"--timesteps \S+", "--timesteps 2048"),
    (r"--total-timesteps \S+", "--total-timesteps 2048"),
    (r"(?<=\s)-n \d+", "-n 2048"),
    (r"--episodes \d+", "--episodes 1"),
    (r"--seeds \d+", "--seeds 1"),
    (r"--eval-episodes \d+", "--eval-episodes 1"),
    (r"--eval-freq \d+", "--eval-freq 1024"),
    (r"--save-freq \d+", "--save-freq 1024"),
    (r"--heights-mm [\d.,]+", "--heights-mm 300"),
    (r"--iterations \d+", "--iterations 1"),
    (r"rl_model_\d+_steps", "rl_model_1024_steps"),
    (r"\.learn\([\d_]+\)", ".learn(2048)"),
]
"""Pattern → replacement: the short budgets the snippets run with."""
TRAIN_DEFAULTS = {
    "--timesteps": "2048",
    "--n-envs": "2",
    "--eval-freq": "1024",
    "--save-freq": "1024",
    "--eval-episodes": "1",
}
"""Options every ``swcf train`` gets where it gives none of its own."""


@dataclass(frozen=True)
class Snippet:
    """One fenced block: where it is, its kind (``shell``/``python``), its text, and
    why it is not run (``None``: it is)."""

    document: Path
    line: int
    kind: str
    text: str
    skip: str | None

    @property
    def where(self) -> str:
        return f"{self.document.relative_to(ROOT)}:{self.line}"


def snippets(path: Path) -> list[Snippet]:
    """The runnable-language fenced blocks of ``path``, in order."""
    lines = path.read_text().splitlines()
    found: list[Snippet] = []
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, lang, start = m.group("indent"), m.group("lang"), i
        i += 1
        body: list[str] = []
        while i < len(lines) and lines[i].strip() != "```":
            body.append(lines[i][len(indent) :] if lines[i].startswith(indent) else lines[i])
            i += 1
        i += 1
        if lang not in RUN_LANGUAGES:
            continue
        above = next((t for t in reversed(lines[:start]) if t.strip()), "")
        skip = SKIP.search(above)
        reason = (skip.group("reason").strip() or "marked skip") if skip else None
        found.append(Snippet(path, start + 1, RUN_LANGUAGES[lang], "\n".join(body), reason))
    return found


def shorten(text: str) -> str:
    """``text`` with the short budgets of :data:`BUDGET`."""
    for pattern, replacement in BUDGET:
        text = re.sub(pattern, replacement, text)
    return text


def shell_commands(text: str) -> list[str]:
    """The commands of a shell block: continuations joined, comments and blank lines
    dropped, budgets shortened, ``swcf train`` given :data:`TRAIN_DEFAULTS`."""
    joined = re.sub(r"\s*\\\n\s*", " ", text)
    commands = []
    for line in joined.splitlines():
        command = re.sub(r"(^|\s)#.*$", "", line).strip()
        if not command:
            continue
        command = shorten(command)
        if re.match(r"swcf train\b", command):
            extra = [f"{k} {v}" for k, v in TRAIN_DEFAULTS.items() if k not in command.split()]
            command = " ".join([command, *extra])
        commands.append(command)
    return commands


def test_the_extractor_reads_markers_continuations_and_budgets(tmp_path: Path) -> None:
    doc = tmp_path / "x.md"
    doc.write_text(
        "text\n\n```bash\nswcf train --algo ppo --timesteps 1000000 \\\n    --out runs/ppo"
        "   # note\n# a comment\nswcf evaluate --model runs/ppo --episodes 5\n```\n\n"
        "<!-- snippet: skip needs a window -->\n```python\nimport x\n```\n"
        "- item\n\n  ```python\n  import y\n  ```\n```yaml\na: 1\n```\n"
    )
    shell, skipped, indented = snippets(doc)
    assert (shell.line, shell.kind, shell.skip) == (3, "shell", None)
    assert shell_commands(shell.text) == [
        "swcf train --algo ppo --timesteps 2048 --out runs/ppo --n-envs 2 --eval-freq 1024 "
        "--save-freq 1024 --eval-episodes 1",
        "swcf evaluate --model runs/ppo --episodes 1",
    ]
    assert (skipped.kind, skipped.skip) == ("python", "needs a window")
    assert (indented.text, indented.skip) == ("import y", None)


@pytest.fixture(scope="module")
def wheel_bin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return install_wheel(tmp_path_factory.mktemp("wheel"), extras="train,video")


@pytest.mark.extras
@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: p.name)
def test_every_snippet_of_the_document_runs_from_the_wheel(
    document: Path, wheel_bin: Path, tmp_path: Path
) -> None:
    work = tmp_path / "empty"
    work.mkdir()
    env = clean_env(PATH=f"{wheel_bin}:{clean_env().get('PATH', '')}", MPLBACKEND="Agg")
    env.setdefault("MUJOCO_GL", "egl")
    failures = []
    for k, snippet in enumerate(snippets(document)):
        if snippet.skip is not None:
            continue
        if snippet.kind == "python":
            script = work / f"snippet_{k}.py"
            script.write_text(shorten(snippet.text) + "\n")
            runs = [[str(wheel_bin / "python"), script.name]]
        else:
            runs = [["bash", "-c", c] for c in shell_commands(snippet.text)]
        for cmd in runs:
            proc = subprocess.run(
                cmd, cwd=work, env=env, capture_output=True, text=True, timeout=1200, check=False
            )
            if proc.returncode != 0:
                tail = (proc.stderr.strip() or proc.stdout.strip()).splitlines()[-3:]
                failures.append(f"{snippet.where}: {cmd[-1]!r} → exit {proc.returncode}: {tail}")
    assert not failures, "\n".join(failures)
