"""A run folder is untrusted input (agents/run_folder.py, README "Security").

Each test builds a small PPO run folder (Pendulum, normalised observations), damages or
crafts one thing in a copy, and loads it the three ways a user does: ``load_model()``,
``swcf evaluate --model`` and ``swcf train --resume``. What must hold: nothing in the
folder selects code, statistics a run needs are not dropped, a manifest covers every file
read, parsing is bounded, and every failure is one line on stderr with exit 2.
"""

from __future__ import annotations

import fractions
import hashlib
import io
import json
import os
import shutil
import subprocess
import sys
import uuid
import zipfile
from collections.abc import Callable
from pathlib import Path

import pytest
import torch
import yaml
from tiny_ppo import TINY, train_tiny_ppo

from agents.cli import main
from agents.evaluate import load_model
from agents.train import load_config, parse_block, train

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return train_tiny_ppo(tmp_path_factory.mktemp("ppo_run"))


@pytest.fixture
def run(ppo_run: Path, tmp_path: Path) -> Path:
    """A fresh copy of the run folder."""
    dst = tmp_path / "run"
    shutil.copytree(ppo_run, dst)
    return dst


def _edit_config(run: Path, edit: Callable[[dict], None]) -> None:
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    edit(cfg)
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))


def _edit_data(run: Path, edit: Callable[[dict], object]) -> None:
    """Rewrite ``model.zip``'s JSON ``data`` member (``edit`` may return a new value)."""
    src = run / "model.zip"
    blob = io.BytesIO(src.read_bytes())
    with zipfile.ZipFile(blob) as zin, zipfile.ZipFile(src, "w") as zout:
        for name in zin.namelist():
            item = zin.read(name)
            if name == "data":
                data = json.loads(item)
                new = edit(data)
                item = json.dumps(data if new is None else new).encode()
            zout.writestr(name, item)


def _replace_member(run: Path, member: str, payload: bytes) -> None:
    src = run / "model.zip"
    blob = io.BytesIO(src.read_bytes())
    with zipfile.ZipFile(blob) as zin, zipfile.ZipFile(src, "w") as zout:
        for name in zin.namelist():
            zout.writestr(name, payload if name == member else zin.read(name))


def _write_manifest(run: Path, names: list[str]) -> None:
    lines = [f"{hashlib.sha256((run / n).read_bytes()).hexdigest()}  {n}" for n in names]
    (run / "SHA256SUMS").write_text("".join(line + "\n" for line in lines))


def _cli(argv: list[str], capsys: pytest.CaptureFixture) -> tuple[int, str]:
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own errors
        rc = exc.code
    return rc, capsys.readouterr().err


def _evaluate(run: Path | str, *extra: str) -> list[str]:
    return ["evaluate", "--model", str(run), "--episodes", "1", "--no-progress-bar", *extra]


def _resume(run: Path, tmp: Path) -> list[str]:
    return [
        "train",
        "--algo",
        "ppo",
        "--resume",
        str(run),
        "--out",
        str(tmp / "resumed"),
        "--timesteps",
        "64",
        "--eval-freq",
        "0",
        "--save-freq",
        "0",
        "--no-progress-bar",
        "--verbose",
        "0",
    ]


def _assert_one_line_exit_2(rc: int, err: str, needle: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2, err
    assert len(lines) == 1, err
    assert needle in lines[0], lines[0]
    assert "Traceback" not in err


# --------------------------------------------------------------------------- selects no code
@pytest.fixture
def planted_module(run: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[str, Path]:
    """A module in the run folder that creates a marker file when imported, with the
    folder on ``sys.path`` (as the working directory is for ``python -m`` or a shell)."""
    name = f"pwnmod_{uuid.uuid4().hex[:8]}"
    marker = run.parent / "pwned"
    (run / f"{name}.py").write_text(f"open({str(marker)!r}, 'w').write('ran')\n")
    monkeypatch.syspath_prepend(str(run))
    yield name, marker
    sys.modules.pop(name, None)


@pytest.mark.parametrize("where", ["config.yaml env_id", "model data env"])
def test_an_env_id_naming_a_module_imports_nothing(
    where: str, run: Path, planted_module: tuple[str, Path], capsys: pytest.CaptureFixture
) -> None:
    name, marker = planted_module
    if where == "config.yaml env_id":
        _edit_config(run, lambda c: c.update(env_id=f"{name}:Pendulum-v1"))
    else:
        _edit_data(run, lambda d: d.update(env=f"{name}:Pendulum-v1"))
    with pytest.raises(ValueError, match="'module:' prefix would import that module"):
        load_model(run)
    assert not marker.exists()
    rc, err = _cli(_evaluate(run), capsys)
    _assert_one_line_exit_2(rc, err, f"{name}:Pendulum-v1")
    assert not marker.exists()
    rc, err = _cli(_resume(run, run.parent), capsys)
    _assert_one_line_exit_2(rc, err, f"{name}:Pendulum-v1")
    assert not marker.exists()
    assert name not in sys.modules


def test_the_attack_as_reported_runs_nothing(run: Path) -> None:
    """``cd FOLDER && python -m agents.cli evaluate --model .`` with a ``pwnmod.py`` in
    the folder: the working directory is on ``sys.path``, so Gymnasium's ``module:``
    id would import it."""
    marker = run.parent / "pwned"
    (run / "pwnmod.py").write_text(f"open({str(marker)!r}, 'w').write('ran')\n")
    _edit_config(run, lambda c: c.update(env_id="pwnmod:Pendulum-v1"))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "agents.cli",
            "evaluate",
            "--model",
            ".",
            "--episodes",
            "1",
            "--no-progress-bar",
        ],
        cwd=run,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert proc.returncode == 2, proc.stderr
    assert "pwnmod:Pendulum-v1" in proc.stderr and "Traceback" not in proc.stderr
    assert not marker.exists()


def test_env_ids_of_the_package_and_of_gymnasium_are_allowed() -> None:
    from agents.run_folder import allowed_env_ids, check_env_id

    ids = allowed_env_ids()
    assert {"SWCF-v0", "SWCF-Forest-v1", "SWCF-Residual-v0", "Pendulum-v1"} <= ids
    assert not any(":" in i for i in ids)
    for bad in ("this:X-v0", "Nope-v0", 3, None):
        with pytest.raises(ValueError, match="is not registered"):
            check_env_id(bad, source="test")


def test_a_file_keyword_from_the_folder_is_refused(run: Path) -> None:
    _edit_config(
        run,
        lambda c: (
            c.update(env_id="Ant-v5")
            or c["hyperparams"].update(env_kwargs={"xml_file": "/etc/passwd"})
        ),
    )
    with pytest.raises(ValueError, match=r"\['xml_file'\] of Ant-v5 name a file"):
        load_model(run)


# --------------------------------------------------------------------------- statistics
def _missing(p: Path) -> None:
    p.unlink()


def _directory(p: Path) -> None:
    p.unlink()
    p.mkdir()


def _dangling(p: Path) -> None:
    p.unlink()
    p.symlink_to(p.parent / "gone.npz")


def _dev_zero(p: Path) -> None:
    p.unlink()
    p.symlink_to("/dev/zero")


def _outside(p: Path) -> None:
    copy = p.parent.parent / "elsewhere.npz"
    p.rename(copy)
    p.symlink_to(copy)


STATS_DAMAGE = {
    "missing": (_missing, "not found"),
    "a directory": (_directory, "not a regular file"),
    "a dangling link": (_dangling, "dangling link"),
    "a link to /dev/zero": (_dev_zero, "outside the run folder"),
    "a link outside the folder": (_outside, "outside the run folder"),
}


@pytest.mark.parametrize("damage", list(STATS_DAMAGE))
def test_a_normalised_run_needs_its_statistics_file(
    damage: str, run: Path, capsys: pytest.CaptureFixture
) -> None:
    """The run's config records normalisation: without a regular vecnormalize.npz inside
    the folder it must not run (it would act on un-normalised observations, exit 0)."""
    spoil, why = STATS_DAMAGE[damage]
    spoil(run / "vecnormalize.npz")
    with pytest.raises((ValueError, FileNotFoundError), match=why) as info:
        load_model(run)
    assert "vecnormalize.npz" in str(info.value)
    rc, err = _cli(_evaluate(run), capsys)
    _assert_one_line_exit_2(rc, err, "vecnormalize.npz")
    rc, err = _cli(_resume(run, run.parent), capsys)
    _assert_one_line_exit_2(rc, err, "vecnormalize.npz")


def test_a_run_without_normalisation_needs_no_statistics(run: Path) -> None:
    _edit_config(run, lambda c: c["hyperparams"].update(normalize=False))
    (run / "vecnormalize.npz").unlink()
    assert load_model(run).vecnormalize is None


# --------------------------------------------------------------------------- manifest
def _manifest_lines(lines: str) -> Callable[[Path], None]:
    def write(run: Path) -> None:
        (run / "SHA256SUMS").write_text(lines)

    return write


def _only_config(run: Path) -> None:
    _write_manifest(run, ["config.yaml"])


def _without_statistics(run: Path) -> None:
    _write_manifest(run, ["config.yaml", "model.zip"])


def _listing_outside(run: Path) -> None:
    (run.parent / "x").write_text("x")
    digest = hashlib.sha256(b"x").hexdigest()
    _write_manifest(run, ["config.yaml", "model.zip", "vecnormalize.npz"])
    with open(run / "SHA256SUMS", "a") as f:
        f.write(f"{digest}  ../x\n")


def _listing_absolute(run: Path) -> None:
    _write_manifest(run, ["config.yaml", "model.zip", "vecnormalize.npz"])
    with open(run / "SHA256SUMS", "a") as f:
        f.write(f"{'0' * 64}  /etc/hostname\n")


def _modified_after_listing(run: Path) -> None:
    _write_manifest(run, ["config.yaml", "model.zip", "vecnormalize.npz"])
    with open(run / "config.yaml", "a") as f:
        f.write("# changed\n")


MANIFESTS = {
    "empty": (_manifest_lines(""), "does not list ['config.yaml']"),
    "only config.yaml": (_only_config, "does not list ['model.zip', 'vecnormalize.npz']"),
    "no statistics": (_without_statistics, "does not list ['vecnormalize.npz']"),
    "an entry outside": (_listing_outside, "'../x' points outside the folder"),
    "an absolute entry": (_listing_absolute, "'/etc/hostname' points outside the folder"),
    "a modified file": (_modified_after_listing, "config.yaml: SHA-256 differs"),
}


@pytest.mark.parametrize("case", list(MANIFESTS))
def test_a_manifest_must_cover_every_file_read(
    case: str, run: Path, capsys: pytest.CaptureFixture
) -> None:
    make, needle = MANIFESTS[case]
    make(run)
    with pytest.raises(ValueError, match="SHA256SUMS|SHA-256"):
        load_model(run)
    rc, err = _cli(_evaluate(run), capsys)
    _assert_one_line_exit_2(rc, err, needle)
    rc, err = _cli(_resume(run, run.parent), capsys)
    _assert_one_line_exit_2(rc, err, needle)


def test_a_complete_manifest_loads_and_covers_the_checkpoint_it_resumes(
    run: Path, capsys: pytest.CaptureFixture
) -> None:
    _write_manifest(run, ["config.yaml", "model.zip", "vecnormalize.npz"])
    assert load_model(run).vecnormalize is not None
    rc, err = _cli(_resume(run, run.parent), capsys)
    assert rc == 0, err
    assert (run.parent / "resumed" / "model.zip").is_file()


def test_the_model_file_must_be_inside_the_run_folder(
    run: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    other = tmp_path / "other"
    shutil.copytree(run, other)
    with pytest.raises(ValueError, match="outside the run folder"):
        load_model(run, model_file="../other/model.zip")
    with pytest.raises(ValueError, match="outside the run folder"):
        load_model(run, model_file=str(other / "model.zip"))
    rc, err = _cli(_evaluate("pretrained:td3", "--model-file", "../sac/model.zip"), capsys)
    _assert_one_line_exit_2(rc, err, "outside the run folder")
    (run / "linked.zip").symlink_to(other / "model.zip")
    with pytest.raises(ValueError, match="outside the run folder"):
        load_model(run, model_file="linked.zip")


@pytest.mark.parametrize(
    "name",
    # pretrained:ars is an sb3-contrib ARS model (the train extra: CI stage 2)
    ["sac", "td3", pytest.param("ars", marks=pytest.mark.extras)],
)
def test_a_shipped_agent_lists_every_file_the_loader_reads(name: str) -> None:
    """agents/pretrained/*: the manifests list config.yaml, model.zip and (where the run
    normalises) vecnormalize.npz, so ``pretrained:NAME`` loads under the full check."""
    from agents.run_folder import open_run_folder

    folder = open_run_folder(f"pretrained:{name}")
    assert {"config.yaml", "model.zip"} <= set(folder.manifest)
    assert folder.normalized == ("vecnormalize.npz" in folder.manifest)


# --------------------------------------------------------------------------- bounded parsing
ALIAS_BOMB = "\n".join(
    [
        "policy_kwargs:",
        '  a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]',
        *(
            f"  {x}: &{x} [{','.join([f'*{p}'] * 9)}]"
            for p, x in zip("abcdefgh", "bcdefghi", strict=True)
        ),
    ]
)
"""A 539-byte-class YAML alias bomb: nine levels of nine aliases (≈ 4·10⁸ strings)."""


def test_an_alias_bomb_in_config_yaml_is_refused(run: Path, capsys: pytest.CaptureFixture) -> None:
    text = (run / "config.yaml").read_text()
    bomb = ALIAS_BOMB.replace("policy_kwargs:", "bomb:")
    (run / "config.yaml").write_text(text + bomb + "\n")
    assert len(bomb) < 700
    with pytest.raises(ValueError, match=r"config\.yaml: invalid YAML: it expands to \d+ nodes"):
        load_model(run)
    rc, err = _cli(_evaluate(run), capsys)
    _assert_one_line_exit_2(rc, err, "expands to")


def test_an_alias_bomb_in_a_training_config_is_refused(tmp_path: Path) -> None:
    conf = tmp_path / "c.yaml"
    conf.write_text(
        "Pendulum-v1:\n  n_timesteps: 64\n  policy: MlpPolicy\n"
        + ALIAS_BOMB.replace("\n", "\n  ").replace("policy_kwargs:", "  policy_kwargs:")
        + "\n"
    )
    with pytest.raises(ValueError, match="expands to"):
        load_config(conf, "ppo", "Pendulum-v1")


def test_oversized_and_deeply_nested_yaml_are_refused(run: Path) -> None:
    from agents.run_folder import MAX_YAML_BYTES, read_yaml

    big = run.parent / "big.yaml"
    big.write_text("a: " + "x" * MAX_YAML_BYTES + "\n")
    with pytest.raises(ValueError, match=f"larger than {MAX_YAML_BYTES} bytes"):
        read_yaml(big)
    deep = run.parent / "deep.yaml"
    deep.write_text("a: " + "[" * 100 + "]" * 100 + "\n")
    with pytest.raises(ValueError, match="levels deep"):
        read_yaml(deep)
    deeper = run.parent / "deeper.yaml"
    deeper.write_text("a: " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ValueError, match="nested too deeply"):
        read_yaml(deeper)


def test_error_messages_quote_a_bounded_piece_of_the_value(run: Path) -> None:
    huge = "X" * 200_000
    _edit_config(run, lambda c: c.update(env_id=huge))
    with pytest.raises(ValueError, match="is not registered") as info:
        load_model(run)
    assert len(str(info.value)) < 1000


# --------------------------------------------------------------------------- the CLI table
def _torch_pickle_pth(run: Path) -> None:
    """policy.pth replaced by a torch pickle of an object weights_only refuses."""
    buf = io.BytesIO()
    torch.save({"w": fractions.Fraction(1, 2)}, buf)
    _replace_member(run, "policy.pth", buf.getvalue())


def _data_is(value: object) -> Callable[[Path], None]:
    return lambda run: _edit_data(run, lambda d: value)


def _hyper(**changes: object) -> Callable[[Path], None]:
    return lambda run: _edit_config(run, lambda c: c["hyperparams"].update(changes))


def _config(**changes: object) -> Callable[[Path], None]:
    return lambda run: _edit_config(run, lambda c: c.update(changes))


def _swcf_env_kwargs(**kwargs: object) -> Callable[[Path], None]:
    def edit(c: dict) -> None:
        c["env_id"] = "SWCF-v0"
        c["hyperparams"]["env_kwargs"] = kwargs

    return lambda run: _edit_config(run, edit)


def _bomb_in_config(run: Path) -> None:
    text = (run / "config.yaml").read_text()
    (run / "config.yaml").write_text(text + ALIAS_BOMB.replace("policy_kwargs:", "x:") + "\n")


MALFORMED: list[tuple[str, Callable[[Path], None] | None, list[str], str]] = [
    # (id, damage to the run copy, extra argv, message piece)
    ("pth is a torch pickle", _torch_pickle_pth, [], "UnpicklingError"),
    ("data is a JSON list", _data_is([1, 2]), [], "'data' member is a JSON list, not an object"),
    ("data is a JSON string", _data_is("x"), [], "JSON str, not an object"),
    (
        "unhashable policy_kwargs",
        _hyper(policy_kwargs="dict(net_arch={[1]: 2})"),
        [],
        "dict key [1] is not a literal",
    ),
    (
        "deeply nested policy_kwargs",
        _hyper(policy_kwargs="dict(net_arch=" + "-" * 5000 + "1)"),
        [],
        "nested too deeply",
    ),
    (
        "policy_kwargs nested past the parser",
        _hyper(policy_kwargs="dict(net_arch=" + "[" * 300 + "]" * 300 + ")"),
        [],
        "too many nested parentheses",
    ),
    (
        "env kwarg of the wrong type",
        _swcf_env_kwargs(obstacle_height="high"),
        [],
        "obstacle_height must be a finite number",
    ),
    ("env kwarg key not a name", _hyper(env_kwargs={1: 2}), [], "env_kwargs keys must be names"),
    ("env kwargs a list", _hyper(env_kwargs=[1, 2]), [], "env_kwargs must be a mapping"),
    ("hyperparams a list", _config(hyperparams=[1, 2]), [], "hyperparams must be a mapping"),
    ("policy_kwargs a list", _hyper(policy_kwargs=[8]), [], "policy_kwargs must be a dict"),
    ("normalize a list", _hyper(normalize=[1]), [], "normalize must be true/false or a dict"),
    ("unknown algo", _config(algo="dqn"), [], "unknown algo 'dqn'"),
    (
        "callback not a class path",
        _hyper(callback="agents..x"),
        [],
        "callback 'agents..x': expected a dotted class path",
    ),
    ("config.yaml a list", lambda r: (r / "config.yaml").write_text("[1]\n"), [], "no 'algo'"),
    ("config.yaml alias bomb", _bomb_in_config, [], "expands to"),
    ("env id names a module", _config(env_id="this:X-v0"), [], "'this:X-v0'"),
    ("env id unknown", _config(env_id="Nope-v0"), [], "'Nope-v0' is not registered"),
    ("--env-id Ant-v5 for a Pendulum model", None, ["--env-id", "Ant-v5"], "shape (3,)"),
    ("statistics missing", lambda r: _missing(r / "vecnormalize.npz"), [], "vecnormalize.npz"),
    ("statistics /dev/zero", lambda r: _dev_zero(r / "vecnormalize.npz"), [], "vecnormalize"),
    ("empty manifest", _manifest_lines(""), [], "does not list"),
    ("model file a folder", None, ["--model-file", "checkpoints"], "not a regular file"),
    ("model file outside", None, ["--model-file", "../../x.zip"], "outside the run folder"),
]


@pytest.mark.parametrize(
    ("damage", "extra", "needle"), [c[1:] for c in MALFORMED], ids=[c[0] for c in MALFORMED]
)
def test_a_malformed_run_folder_is_one_line_and_exit_2(
    damage: Callable[[Path], None] | None,
    extra: list[str],
    needle: str,
    run: Path,
    capsys: pytest.CaptureFixture,
) -> None:
    (run / "checkpoints").mkdir(exist_ok=True)
    if damage is not None:
        damage(run)
    rc, err = _cli(_evaluate(run, *extra), capsys)
    _assert_one_line_exit_2(rc, err, needle)


def test_a_failure_before_the_first_episode_shows_no_progress_bar(
    run: Path, capsys: pytest.CaptureFixture
) -> None:
    rc, err = _cli(["evaluate", "--model", str(run), "--env-id", "Ant-v5"], capsys)
    _assert_one_line_exit_2(rc, err, "takes observations of shape (3,); Ant-v5 has (105,)")


def test_model_entries_stored_as_plain_json_are_replaced_too(run: Path) -> None:
    """A crafted ``data`` may store the policy class or spaces as plain JSON (no
    ``:serialized:``): they are still built from the config and the env."""
    _edit_data(run, lambda d: d.update(policy_class="builtins.eval", observation_space=[1]))
    loaded = load_model(run)
    assert loaded.model.observation_space.shape == (3,)
    assert type(loaded.model.policy).__name__ == "ActorCriticPolicy"


def test_a_reference_policy_on_a_foreign_env_is_one_line(capsys: pytest.CaptureFixture) -> None:
    rc, err = _cli(
        ["evaluate", "--policy", "pid", "--env-id", "Ant-v5", "--no-progress-bar"], capsys
    )
    _assert_one_line_exit_2(rc, err, "--env-id must be one of")


def test_a_bad_training_config_block_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    conf = tmp_path / "c.yaml"
    conf.write_text(yaml.safe_dump({"Pendulum-v1": [1, 2]}))
    rc, err = _cli(
        [
            "train",
            "--algo",
            "ppo",
            "--config",
            str(conf),
            "--env-id",
            "Pendulum-v1",
            "--out",
            str(tmp_path / "o"),
        ],
        capsys,
    )
    _assert_one_line_exit_2(rc, err, "expected a mapping of hyperparameters")


# --------------------------------------------------------------------------- --json
def test_json_is_written_whole_on_success_and_not_at_all_on_error(
    run: Path, tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "res" / "r.json"
    (run / "vecnormalize.npz").unlink()
    rc, err = _cli(_evaluate(run, "--json", str(out)), capsys)
    assert rc == 2 and not out.exists()
    assert not list(out.parent.iterdir())  # no temporary file left either

    import agents.evaluate

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(agents.evaluate, "evaluate_policy_episodes", interrupted)
    rc, err = _cli(["evaluate", "--policy", "pid", "--json", str(out), "--no-progress-bar"], capsys)
    assert rc == 130 and not out.exists() and not list(out.parent.iterdir())
    monkeypatch.undo()

    rc, err = _cli(
        [
            "evaluate",
            "--policy",
            "pid",
            "--episodes",
            "1",
            "--max-episode-steps",
            "3",
            "--json",
            str(out),
            "--no-progress-bar",
        ],
        capsys,
    )
    assert rc == 0, err
    result = json.loads(out.read_text())
    assert result["policy"] == "pid" and len(result["episodes"]) == 1
    assert [p.name for p in out.parent.iterdir()] == ["r.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # as a plain open() makes it


# --------------------------------------------------------------------------- --config NAME
def _documented_config_specs() -> list[str]:
    specs = []
    docs = [REPO / "README.md", REPO / "docs" / "training.md"]
    for doc in [*docs, *sorted((REPO / "agents" / "pretrained").glob("*/README.md"))]:
        for line in doc.read_text(encoding="utf-8").splitlines():
            words = line.split()
            if "swcf" in words and "train" in words and "--config" in words:
                specs.append(words[words.index("--config") + 1])
    return specs


def test_the_documented_config_arguments_work_from_any_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every ``swcf train --config X`` of README.md, docs/training.md and the shipped
    agents' READMEs names a shipped config, found from an empty working directory (as
    after a wheel install)."""
    from agents.cmd_config import find_config, shipped_configs

    specs = _documented_config_specs()
    assert len(specs) >= 10
    monkeypatch.chdir(tmp_path)
    shipped = set(shipped_configs().values())
    for spec in specs:
        assert find_config(spec) in shipped, spec
    for spec in ("residual_ppo", "scratch_ppo_2ms", "agents/configs/residual_ppo.yaml"):
        assert find_config(spec).name == Path(spec).stem + ".yaml"
    cfg = load_config("residual_ppo", "ppo", "SWCF-Residual-v0")
    assert cfg.env_id == "SWCF-Residual-v0"


def test_an_unknown_config_name_lists_the_shipped_ones(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.chdir(tmp_path)
    rc, err = _cli(["train", "--algo", "ppo", "--config", "residual_ppx"], capsys)
    _assert_one_line_exit_2(rc, err, "config file not found: residual_ppx")
    assert "residual_ppo" in err and "scratch_ppo_2ms" in err
    # a file of the user's own wins over a shipped name
    (tmp_path / "residual_ppo").write_text(yaml.safe_dump({"Pendulum-v1": TINY}))
    assert load_config("residual_ppo", "ppo", "Pendulum-v1").n_timesteps == 64


# --------------------------------------------------------------------------- swcf train
def test_the_run_config_records_the_mujoco_and_numba_versions(ppo_run: Path) -> None:
    import mujoco
    import numba

    versions = yaml.safe_load((ppo_run / "config.yaml").read_text())["versions"]
    assert versions["mujoco"] == mujoco.__version__
    assert versions["numba"] == numba.__version__


def test_train_caps_the_workers_at_the_cores_and_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    from agents import cmd_train

    conf = tmp_path / "c.yaml"
    conf.write_text(yaml.safe_dump({"Pendulum-v1": {**TINY, "n_envs": 3, "n_steps": 32}}))
    monkeypatch.setattr(cmd_train, "available_cores", lambda: 1)
    argv = [
        "train",
        "--algo",
        "ppo",
        "--config",
        str(conf),
        "--env-id",
        "Pendulum-v1",
        "--eval-freq",
        "0",
        "--save-freq",
        "0",
        "--no-progress-bar",
        "--verbose",
        "0",
    ]
    rc, err = _cli([*argv, "--out", str(tmp_path / "capped")], capsys)
    assert rc == 0, err
    assert "n_envs 3 of the config capped at 1" in err
    assert (
        yaml.safe_load((tmp_path / "capped" / "config.yaml").read_text())["hyperparams"]["n_envs"]
        == 1
    )
    rc, err = _cli([*argv, "--out", str(tmp_path / "kept"), "--n-envs", "2"], capsys)
    assert rc == 0 and "capped" not in err
    assert (
        yaml.safe_load((tmp_path / "kept" / "config.yaml").read_text())["hyperparams"]["n_envs"]
        == 2
    )


def test_resume_in_place_drops_the_manifest_it_invalidates(
    run: Path, capsys: pytest.CaptureFixture
) -> None:
    _write_manifest(run, ["config.yaml", "model.zip", "vecnormalize.npz"])
    argv = _resume(run, run.parent)
    argv[argv.index("--out") + 1] = str(run)
    rc, err = _cli(argv, capsys)
    assert rc == 0, err
    assert not (run / "SHA256SUMS").exists()
    assert load_model(run).model.num_timesteps == 128


# --------------------------------------------------------------------------- ARS (extras)
@pytest.mark.extras
def test_a_fresh_ars_run_resumes(tmp_path: Path) -> None:
    """ARS saves its episode-info buffer as a plain list: a resume used to fail in SB3's
    ``_update_info_buffer`` (no success buffer)."""
    block = {
        "n_timesteps": 200,
        "policy": "LinearPolicy",
        "n_delta": 2,
        "normalize": True,
        "env_kwargs": {"max_episode_steps": 50},
    }
    cfg = parse_block(block, "ars", "Pendulum-v1")
    quiet = {
        "eval_freq": 0,
        "save_freq": 0,
        "progress_bar": False,
        "verbose": 0,
        "log": lambda _: None,
    }
    first = train(cfg, tmp_path / "run", **quiet)
    again = train(cfg, tmp_path / "run", resume=tmp_path / "run", **quiet)
    assert again.num_timesteps == first.num_timesteps + 200
    assert again.model.ep_success_buffer is not None


@pytest.mark.extras
def test_the_shipped_ars_agent_resumes(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """``swcf train --algo ars --resume pretrained:ars``: the run's own hyperparameters
    and env id (no --config), into a new folder (never the package's)."""
    out = tmp_path / "ars"
    rc, err = _cli(
        [
            "train",
            "--algo",
            "ars",
            "--resume",
            "pretrained:ars",
            "--out",
            str(out),
            "--timesteps",
            "1",
            "--n-envs",
            "1",
            "--max-episode-steps",
            "10",
            "--eval-freq",
            "0",
            "--save-freq",
            "0",
            "--no-progress-bar",
            "--verbose",
            "0",
        ],
        capsys,
    )
    assert rc == 0, err
    meta = yaml.safe_load((out / "config.yaml").read_text())
    assert meta["env_id"] == "SWCF-Residual-v0" and meta["resumed_from"].endswith("model.zip")
    shipped = load_model("pretrained:ars").model.num_timesteps
    assert load_model(out).model.num_timesteps > shipped


def test_a_trusted_replay_buffer_must_be_listed_too(tmp_path: Path) -> None:
    """``--trust`` loads a SAC checkpoint's replay buffer (a pickle); from a folder with a
    manifest only when the manifest lists it."""
    block = {
        "n_timesteps": 64,
        "policy": "MlpPolicy",
        "learning_starts": 32,
        "batch_size": 16,
        "buffer_size": 500,
        "policy_kwargs": "dict(net_arch=[8])",
    }
    cfg = parse_block(block, "sac", "Pendulum-v1")
    quiet = {"eval_freq": 0, "progress_bar": False, "verbose": 0, "log": lambda _: None}
    run = tmp_path / "sac"
    train(cfg, run, save_freq=64, save_replay_buffer=True, **quiet)
    ckpt = "checkpoints/rl_model_64_steps.zip"
    _write_manifest(run, ["config.yaml", ckpt])
    with pytest.raises(ValueError, match=r"does not list \['checkpoints/rl_model_replay_buffer"):
        train(cfg, tmp_path / "more", resume=run / ckpt, save_freq=0, trust=True, **quiet)
    _write_manifest(run, ["config.yaml", ckpt, "checkpoints/rl_model_replay_buffer_64_steps.pkl"])
    res = train(cfg, tmp_path / "more", resume=run / ckpt, save_freq=0, trust=True, **quiet)
    assert res.model.replay_buffer.size() > 64
