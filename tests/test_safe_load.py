"""Loading run folders unpickles nothing (agents/run_folder.py, README "Security").

A crafted payload — a pickle whose unpickling creates a file — is planted in the places
SB3 would unpickle: a ``:serialized:`` entry of ``model.zip`` and ``vecnormalize.pkl``.
The file must never appear unless ``trust`` is given.
"""

from __future__ import annotations

import base64
import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.vec_env import VecNormalize

from agents.evaluate import load_model
from agents.safe_load import (
    UntrustedFileError,
    load_vecnormalize,
    save_vecnormalize,
    serialized_keys,
)
from agents.train import make_env, parse_block, train

TINY = {
    "n_timesteps": 128,
    "policy": "MlpPolicy",
    "normalize": "{'norm_obs': True, 'norm_reward': True}",
    "n_steps": 64,
    "batch_size": 32,
    "n_epochs": 1,
    "policy_kwargs": "dict(net_arch=[8])",
}


class _Payload:
    """Unpickling this creates ``path`` (stands for any code a crafted file could run)."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self) -> tuple:
        return (Path.touch, (self.path,))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("run")
    cfg = parse_block(TINY, "ppo", "Pendulum-v1")
    train(cfg, out, eval_freq=0, save_freq=0, progress_bar=False, verbose=0, log=lambda _: None)
    return out


def _with_data_entry(src: Path, dst: Path, key: str, value: object) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.namelist():
            blob = zin.read(item)
            if item == "data":
                data = json.loads(blob)
                data[key] = value
                blob = json.dumps(data).encode()
            zout.writestr(item, blob)


def _copy_run(run_dir: Path, dst: Path) -> Path:
    dst.mkdir()
    for name in ("model.zip", "vecnormalize.npz", "config.yaml"):
        (dst / name).write_bytes((run_dir / name).read_bytes())
    return dst


def test_run_folder_holds_no_pickle_and_loads_without_one(run_dir: Path) -> None:
    assert not list(run_dir.rglob("*.pkl"))
    # the model zip does have serialized entries: they are replaced, not unpickled
    assert {"policy_class", "observation_space", "lr_schedule"} <= set(
        serialized_keys(run_dir / "model.zip")
    )
    loaded = load_model(run_dir)
    assert loaded.vecnormalize is not None and loaded.vecnormalize.obs_rms.count > 100


def test_serialized_model_entries_are_never_unpickled(run_dir: Path, tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    blob = {":type:": "x", ":serialized:": base64.b64encode(pickle.dumps(_Payload(marker)))}
    blob[":serialized:"] = blob[":serialized:"].decode()
    # a known entry: our replacement is used instead
    known = _copy_run(run_dir, tmp_path / "known")
    _with_data_entry(run_dir / "model.zip", known / "model.zip", "policy_class", blob)
    load_model(known)
    assert not marker.exists()
    # an unknown entry: refused without trust, naming it
    unknown = _copy_run(run_dir, tmp_path / "unknown")
    _with_data_entry(run_dir / "model.zip", unknown / "model.zip", "evil", blob)
    with pytest.raises(UntrustedFileError, match=r"\['evil'\].*--trust"):
        load_model(unknown)
    assert not marker.exists()
    # with trust it is SB3's own load: the payload runs (this is what --trust means)
    load_model(unknown, trust=True)
    assert marker.exists()


def test_pickled_statistics_need_trust(run_dir: Path, tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    run = _copy_run(run_dir, tmp_path / "legacy")
    (run / "vecnormalize.npz").unlink()
    (run / "vecnormalize.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(UntrustedFileError, match=r"vecnormalize\.pkl is a pickle"):
        load_model(run)
    assert not marker.exists()


def test_npz_statistics_round_trip_and_truncation(run_dir: Path, tmp_path: Path) -> None:
    venv = make_env("Pendulum-v1", 1, 0)
    vn = VecNormalize(venv, norm_reward=True, clip_obs=7.0, gamma=0.95)
    rng = np.random.default_rng(0)
    vn.obs_rms.update(rng.normal(2.0, 3.0, (500, 3)))
    vn.ret_rms.update(rng.normal(-1.0, 0.5, (500,)))
    path = save_vecnormalize(vn, tmp_path / "vn.npz")
    back = load_vecnormalize(path, make_env("Pendulum-v1", 1, 0))
    x = rng.normal(size=(4, 3))
    np.testing.assert_array_equal(back.normalize_obs(x), vn.normalize_obs(x))
    np.testing.assert_array_equal(back.ret_rms.var, vn.ret_rms.var)
    assert (back.clip_obs, back.gamma, back.norm_reward) == (7.0, 0.95, True)
    assert back.obs_rms.count == vn.obs_rms.count
    cut = tmp_path / "cut.npz"
    cut.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ValueError, match=r"cut\.npz are corrupted or truncated"):
        load_vecnormalize(cut, make_env("Pendulum-v1", 1, 0))
    wrong = make_env("SWCF-v0", 1, 0)
    with pytest.raises(ValueError, match="shape"):
        load_vecnormalize(path, wrong)
    wrong.close()


def test_config_yaml_is_read_safely(run_dir: Path, tmp_path: Path) -> None:
    """config.yaml is YAML read with safe_load: a Python tag is an error, not code."""
    run = _copy_run(run_dir, tmp_path / "yaml")
    marker = tmp_path / "pwned"
    text = (run / "config.yaml").read_text()
    (run / "config.yaml").write_text(
        text + f"evil: !!python/object/apply:pathlib.Path.touch [{str(marker)!r}]\n"
    )
    with pytest.raises(ValueError, match="invalid YAML"):
        load_model(run)
    assert not marker.exists()
