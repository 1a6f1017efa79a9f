"""The shipped from-scratch agents (agents/pretrained/td3, agents/pretrained/sac) load by
name with their frozen statistics, are checked against their SHA-256 manifests, and cross
the steps on the seeds their READMEs claim."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from manifest_check import assert_manifest_lists

from agents.evaluate import evaluate_policy_episodes, load_model
from agents.safe_load import MANIFEST_FILE, resolve_run_dir

PRETRAINED_ROOT = Path(__file__).resolve().parent.parent / "agents" / "pretrained"
PRETRAINED = PRETRAINED_ROOT / "td3"
FROM_SCRATCH = ("td3", "sac")
LOADED_FILES = ("model.zip", "vecnormalize.npz", "config.yaml")


@pytest.mark.parametrize("algo", FROM_SCRATCH)
def test_shipped_files_manifest_and_reproduction_command_are_there(algo: str) -> None:
    root = PRETRAINED_ROOT / algo
    for name in (*LOADED_FILES, "README.md", MANIFEST_FILE):
        assert (root / name).is_file(), name
    text = (root / "README.md").read_text(encoding="utf-8")
    assert f"swcf train --algo {algo}" in text and "--seed 0" in text
    assert f"pretrained:{algo}" in text
    # an SB3 zip: actor, critics, their targets and the Adam states (float32)
    assert (root / "model.zip").stat().st_size < 10_000_000
    assert not list(root.glob("*.pkl")), "statistics ship as .npz, not pickles"
    # every loaded file is in the manifest, with its SHA-256 (hashlib, independently)
    assert_manifest_lists(root, LOADED_FILES, MANIFEST_FILE)
    assert resolve_run_dir(f"pretrained:{algo}").resolve() == root.resolve()


def test_a_modified_shipped_file_is_refused(tmp_path: Path) -> None:
    copy = tmp_path / "td3"
    shutil.copytree(PRETRAINED, copy)
    stats = copy / "vecnormalize.npz"
    data = bytearray(stats.read_bytes())
    data[-40] ^= 0xFF
    stats.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"vecnormalize\.npz: SHA-256 differs"):
        load_model(copy)
    (copy / "model.zip").unlink()
    with pytest.raises(ValueError, match=r"model\.zip is listed .* but missing"):
        load_model(copy)


def test_unknown_pretrained_name_lists_the_shipped_ones() -> None:
    with pytest.raises(ValueError, match=r"no pretrained agent 'ppo'.*\['ars', 'sac', 'td3'\]"):
        load_model("pretrained:ppo")


def test_shipped_td3_crosses_300mm_at_the_benchmarks_rate() -> None:
    """TD3 at 300 mm on the benchmark's seeds 0–19, with the run's own env keywords (2 ms
    physics): at least 15 cross. The benchmark row (docs/benchmark/benchmark.json, ``td3`` at
    300 mm) is 95 % [75, 100] on MuJoCo 4.1.0 and on 4.2.0, but which seed fails moves with
    the release (seed 15 on 4.1.0, seed 1 on 4.2.0): 15 of 20 is the interval's lower end.
    No null baseline crosses at all (the null suite), so a broken loader (normalisation,
    action map) fails this."""
    loaded = load_model("pretrained:td3")
    assert loaded.env_kwargs.get("physics_timestep") == pytest.approx(0.002)
    result = evaluate_policy_episodes(
        loaded, "SWCF-v0", {**loaded.env_kwargs, "obstacle_height": 0.30},
        episodes=20, seed=0,
    )  # fmt: skip
    assert sum(bool(e["success"]) for e in result["episodes"]) >= 15


def test_shipped_sac_crosses_the_411mm_limit_step_on_the_claimed_seeds() -> None:
    """SAC, seeds 0–4 at the paper's 411.1 mm limit step, its own 2 ms physics and the
    default reset noise: at least 4 of 5 cross. The benchmark row (``sac`` at 411.1 mm) is 20
    of seeds 0–19 on MuJoCo 4.1.0 and on 4.2.0; 4 of 5 stays below the 83 % that 20 of 20
    supports (the exact binomial 95 % lower bound), since the limit step decides a seed on
    the last bits of the contact arithmetic (docs/reliability.md). No null baseline crosses
    any."""
    loaded = load_model("pretrained:sac")
    assert loaded.algo == "sac"
    assert loaded.env_kwargs.get("physics_timestep") == pytest.approx(0.002)
    result = evaluate_policy_episodes(
        loaded, "SWCF-v0", {**loaded.env_kwargs, "obstacle_height": 0.4111},
        episodes=5, seed=0,
    )  # fmt: skip
    assert sum(bool(e["success"]) for e in result["episodes"]) >= 4


def test_evaluate_on_the_forest_drops_the_models_step_height(capsys) -> None:
    """The shipped agent's run config sets ``obstacle_height`` (a step-terrain keyword);
    ``swcf evaluate --env-id SWCF-Forest-v1`` runs it on a course without it, and says so,
    instead of failing on the other terrain's keyword."""
    from agents.cli import main

    rc = main(["evaluate", "--model", "pretrained:td3", "--env-id", "SWCF-Forest-v1",
               "--episodes", "1", "--max-episode-steps", "5", "--no-progress-bar"])  # fmt: skip
    out = capsys.readouterr()
    assert rc == 0
    assert "obstacle_height of the model's env not used on SWCF-Forest-v1" in out.err
    assert "SWCF-Forest-v1" in out.out and "obstacle_height" not in out.out


def test_other_terrain_keywords_names_only_the_other_terrains() -> None:
    from swcf_env.config import other_terrain_keywords

    given = {"obstacle_height": 0.3, "course_length": 2.0, "frame_skip": 10, "nope": 1}
    assert other_terrain_keywords(given, "forest") == ["obstacle_height"]
    assert other_terrain_keywords(given, "step") == ["course_length"]
