"""Every CLI error is one message on stderr and exit code 2, never a traceback.

Table-driven: each row is an argv (``{run}``: a small PPO run folder, ``{tmp}``: a fresh
folder), an optional set-up of the files it names, and a piece the message must contain.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml
from tiny_ppo import TINY, train_tiny_ppo

from agents.cli import main


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return train_tiny_ppo(tmp_path_factory.mktemp("ppo_run"))


def _zip_without_data(run: Path) -> None:
    src = run / "model.zip"
    tmp = run / "tmp.zip"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(tmp, "w") as zout:
        for name in zin.namelist():
            if name != "data":
                zout.writestr(name, zin.read(name))
    tmp.replace(src)


def _truncate(name: str) -> Callable[[Path], None]:
    def cut(run: Path) -> None:
        p = run / name
        p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2])

    return cut


def _legacy_truncated_pkl(run: Path) -> None:
    (run / "vecnormalize.npz").unlink()
    (run / "vecnormalize.pkl").write_bytes(b"\x80\x04\x95")


def _config(block: dict) -> Callable[[Path], None]:
    def write(tmp: Path) -> None:
        (tmp / "c.yaml").write_text(yaml.safe_dump({"Pendulum-v1": {**TINY, **block}}))

    return write


def _file(tmp: Path) -> None:
    (tmp / "file").write_text("not a folder")


TRAIN = ["train", "--algo", "ppo", "--env-id", "Pendulum-v1", "--config", "{tmp}/c.yaml",
         "--out", "{tmp}/out", "--eval-freq", "0", "--save-freq", "0",
         "--no-progress-bar"]  # fmt: skip
CASES: list[tuple[str, list[str], Callable[[Path], None] | None, str, str]] = [
    # (id, argv, set-up of the run copy or tmp, where the set-up acts, message piece)
    ("zip without data", ["evaluate", "--model", "{run}"], _zip_without_data, "run", "no 'data'"),
    (
        "truncated zip",
        ["evaluate", "--model", "{run}"],
        _truncate("model.zip"),
        "run",
        "corrupted or truncated",
    ),
    (
        "truncated npz",
        ["evaluate", "--model", "{run}"],
        _truncate("vecnormalize.npz"),
        "run",
        "corrupted or truncated",
    ),
    (
        "truncated pkl",
        ["evaluate", "--model", "{run}"],
        _legacy_truncated_pkl,
        "run",
        "is a pickle",
    ),
    (
        "truncated pkl, trusted",
        ["evaluate", "--model", "{run}", "--trust"],
        _legacy_truncated_pkl,
        "run",
        "corrupted",
    ),
    ("no run folder", ["evaluate", "--model", "{tmp}/nope"], None, "tmp", "not found"),
    (
        "unknown pretrained",
        ["evaluate", "--model", "pretrained:dqn"],
        None,
        "tmp",
        "no pretrained agent 'dqn'",
    ),
    (
        "negative seed",
        ["evaluate", "--policy", "pid", "--seed", "-1"],
        None,
        "tmp",
        "--seed: must be ≥ 0",
    ),
    (
        "zero episodes",
        ["evaluate", "--policy", "pid", "--episodes", "0"],
        None,
        "tmp",
        "--episodes: must be ≥ 1",
    ),
    ("unknown env id", ["evaluate", "--policy", "pid", "--env-id", "Nope-v0"], None, "tmp", "Nope"),
    (
        "unwritable json",
        ["evaluate", "--policy", "pid", "--json", "{tmp}/file/out.json"],
        _file,
        "tmp",
        "--json",
    ),
    ("string n_steps", TRAIN, _config({"n_steps": "64"}), "tmp", "n_steps must be a number"),
    (
        "unknown policy_kwargs key",
        TRAIN,
        _config({"policy_kwargs": "dict(net_arh=[8])"}),
        "tmp",
        "unknown policy_kwargs keys ['net_arh']",
    ),
    ("unknown config key", TRAIN, _config({"n_stepz": 64}), "tmp", "unknown key 'n_stepz'"),
    (
        "train env id missing",
        [*TRAIN, "--env-id", "Nope-v0"],
        _config({}),
        "tmp",
        "no hyperparameters for env id 'Nope-v0'",
    ),
    ("train negative seed", [*TRAIN, "--seed", "-1"], _config({}), "tmp", "must be ≥ 0"),
    (
        "resume with another algo",
        ["train", "--algo", "sac", "--resume", "{run}", "--out", "{tmp}/x"],
        None,
        "run",
        "trained with ppo, not sac",
    ),
    (
        "resume a truncated zip",
        [*TRAIN, "--resume", "{run}"],
        _config({}),
        "tmp+run",
        "corrupted or truncated",
    ),
    (
        "missing config",
        ["train", "--algo", "ppo", "--config", "{tmp}/none.yaml"],
        None,
        "tmp",
        "config file not found",
    ),
    (
        "benchmark heights",
        ["benchmark", "--heights-mm", "a,b"],
        None,
        "tmp",
        "comma-separated floats",
    ),
    (
        "benchmark negative height",
        ["benchmark", "--heights-mm", "-5", "--no-plots", "--out", "{tmp}/b", "--algos", "ppo"],
        None,
        "tmp",
        "heights_mm must be finite and > 0",
    ),
    (
        "benchmark negative reset noise",
        ["benchmark", "--reset-noise", "-0.01", "--out", "{tmp}/b"],
        None,
        "tmp",
        "--reset-noise: must be a finite number ≥ 0, got -0.01",
    ),
    (
        "evaluate nan reset noise",
        ["evaluate", "--policy", "pid", "--reset-noise", "nan"],
        None,
        "tmp",
        "--reset-noise: must be a finite number ≥ 0, got nan",
    ),
    ("unknown config name", ["config", "nope"], None, "tmp", "no config 'nope'"),
    ("demo unwritable out", ["demo", "--out", "{tmp}/file/demo"], _file, "tmp", "file/demo"),
    ("docs unwritable out", ["docs", "--out", "{tmp}/file/docs"], _file, "tmp", "file/docs"),
    ("unknown command", ["nope"], None, "tmp", "invalid choice"),
]


@pytest.mark.parametrize(("argv", "setup", "where", "needle"),
                         [c[1:] for c in CASES], ids=[c[0] for c in CASES])  # fmt: skip
def test_cli_error_is_a_message_and_exit_2(
    argv: list[str],
    setup: Callable[[Path], None] | None,
    where: str,
    needle: str,
    ppo_run: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture,
) -> None:
    run = tmp_path / "run"
    shutil.copytree(ppo_run, run)
    if setup is not None:
        if where == "tmp+run":
            setup(tmp_path)
            _truncate("model.zip")(run)
        else:
            setup(run if where == "run" else tmp_path)
    args = [a.replace("{run}", str(run)).replace("{tmp}", str(tmp_path)) for a in argv]
    try:
        rc = main(args)
    except SystemExit as exc:  # argparse's own errors
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2, err
    assert needle in err
    assert "Traceback" not in err


def test_cli_name_lists_match_the_modules_they_mirror() -> None:
    """The light name lists the parsers use (no SB3 import for --help) are the real ones."""
    from agents import cmd_benchmark, cmd_evaluate, cmd_train
    from agents.benchmark import DEFAULT_HEIGHTS_MM
    from agents.evaluate import REFERENCE_POLICIES
    from agents.train import ALGOS

    assert tuple(ALGOS) == cmd_train.ALGO_NAMES
    assert tuple(sorted(REFERENCE_POLICIES)) == cmd_evaluate.REFERENCE_POLICY_NAMES
    assert cmd_benchmark.HEIGHTS_MM == DEFAULT_HEIGHTS_MM


def test_a_missing_run_folder_is_told_before_the_learners_load() -> None:
    """``swcf evaluate --model /nonexistent``: exit 2 and one line, and neither torch nor
    Stable-Baselines3 was imported to say so (the check comes first)."""
    code = (
        "import sys\n"
        "from agents.cli import main\n"
        "rc = main(['evaluate', '--model', '/nonexistent/run'])\n"
        "print(rc, 'torch' in sys.modules, 'stable_baselines3' in sys.modules)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.stdout.split() == ["2", "False", "False"], proc.stdout + proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "swcf evaluate: run folder not found: /nonexistent/run"
    ]
