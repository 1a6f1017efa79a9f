"""``python -m agents.compare``: weight-by-weight comparison of two model zips."""

from __future__ import annotations

import io
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from agents.compare import compare, main
from agents.train import parse_block, train


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny PPO run (model.zip, vecnormalize.npz)."""
    out = tmp_path_factory.mktemp("cmp_run")
    cfg = parse_block(
        {"n_timesteps": 128, "policy": "MlpPolicy", "normalize": True, "n_steps": 64,
         "batch_size": 32, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8])",
         "env_kwargs": {"max_episode_steps": 40}},
        "ppo", "SWCF-v0",
    )  # fmt: skip
    train(cfg, out, eval_freq=0, save_freq=0, progress_bar=False, verbose=0, log=lambda _: None)
    return out


def _perturbed_copy(src: Path, dst: Path, delta: float) -> str:
    """``src`` rewritten with ``delta`` added to the first policy tensor; its name."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "policy.pth":
                sd = torch.load(io.BytesIO(data), weights_only=True)
                name = next(iter(sd))
                sd[name] = sd[name] + delta
                buf = io.BytesIO()
                torch.save(sd, buf)
                data = buf.getvalue()
            zout.writestr(item, data)
    return f"policy.pth/{name}"


def test_a_copy_is_bitwise_equal_and_a_perturbed_weight_is_named(
    run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(run, copy)
    assert compare(run / "model.zip", copy / "model.zip") == []
    assert main([str(run), str(copy)]) == 0
    assert "bitwise equal" in capsys.readouterr().out
    name = _perturbed_copy(run / "model.zip", copy / "model.zip", 1e-6)
    diffs = compare(run / "model.zip", copy / "model.zip")
    assert [n for n, _ in diffs] == [name]
    assert diffs[0][1] == pytest.approx(1e-6, rel=1e-3)
    assert main([str(run), str(copy / "model.zip")]) == 1
    assert name in capsys.readouterr().out


def test_the_statistics_beside_the_zip_are_compared(run: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(run, copy)
    with np.load(copy / "vecnormalize.npz", allow_pickle=False) as f:
        stats = {k: f[k] for k in f.files}
    stats["obs_var"] = stats["obs_var"] * 2.0
    np.savez(copy / "vecnormalize.npz", **stats)
    names = [n for n, _ in compare(run / "model.zip", copy / "model.zip")]
    assert names == ["vecnormalize/obs_var"]


def test_a_missing_model_is_a_usage_error(
    run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main([str(run), str(tmp_path / "nothing")])
    assert exc.value.code == 2 and "no model zip at" in capsys.readouterr().err
