"""agents.residual: the residual wrapper over the PID, its registration and its training."""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from agents.evaluate import evaluate_policy_episodes, load_model
from agents.policies import PIDPolicy
from agents.residual import RESIDUAL_ENV_ID, ResidualActionWrapper, make_residual_env
from agents.train import CONFIG_DIR, apply_overrides, gym_make, load_config, make_env, train

HEIGHT_M = 0.30
NOISE = {"reset_noise_scale": 0.01}


class _RecordActions(gym.Wrapper):
    """Keeps every action the env below it is given."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.actions: list[np.ndarray] = []

    def step(self, action: Any) -> Any:
        self.actions.append(np.array(action, dtype=np.float64))
        return self.env.step(action)


def _pid_env() -> gym.Env:
    return gym.make("SWCF-v0", obstacle_height=HEIGHT_M, **NOISE, **PIDPolicy.env_kwargs)


def test_zero_residual_is_the_pid_episode_bit_for_bit() -> None:
    """A whole 300 mm episode: the PID run directly and the residual env with a = 0 give
    the same observations, rewards, actions and ending, bit for bit."""
    seed = 3
    env = _pid_env()
    pid = PIDPolicy(env)
    obs, _ = env.reset(seed=seed)
    direct_obs, direct_rew, direct_act = [obs], [], []
    while True:
        action, _ = pid.predict(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        direct_obs.append(obs)
        direct_rew.append(reward)
        direct_act.append(np.asarray(action, dtype=np.float64))
        if terminated or truncated:
            direct_end, direct_metrics = (terminated, truncated), info["episode_metrics"]
            break
    env.close()

    res = make_residual_env(obstacle_height=HEIGHT_M, **NOISE)
    obs, _ = res.reset(seed=seed)
    res_obs, res_rew, res_act = [obs], [], []
    zero = np.zeros(6, dtype=np.float32)
    while True:
        obs, reward, terminated, truncated, info = res.step(zero)
        res_obs.append(obs)
        res_rew.append(reward)
        res_act.append(info["env_action"])
        if terminated or truncated:
            res_end, res_metrics = (terminated, truncated), info["episode_metrics"]
            break
    res.close()

    assert len(res_obs) == len(direct_obs) > 1000  # the whole 11-s episode at 100 Hz
    assert np.array_equal(np.stack(res_obs), np.stack(direct_obs))
    assert np.array_equal(np.array(res_rew), np.array(direct_rew))
    assert np.array_equal(np.stack(res_act), np.stack(direct_act))
    assert res_end == direct_end
    assert direct_metrics["success"] and res_metrics == direct_metrics


def test_the_correction_is_bounded_by_scale() -> None:
    """What the env receives is clip(reference + scale·clip(a, −1, 1), −1, 1): a = ±1 moves
    each unclipped entry by exactly ±scale; a beyond ±1 by no more."""
    scale = 0.15
    recorder = _RecordActions(_pid_env())
    env = ResidualActionWrapper(recorder, scale=scale)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    agent_actions = [np.ones(6), -np.ones(6), np.full(6, 7.0), rng.uniform(-1, 1, 6)]
    agent_actions += [rng.uniform(-1, 1, 6) for _ in range(60)]
    for a in agent_actions:
        ref = env.reference_action
        _, _, terminated, truncated, info = env.step(a.astype(np.float32))
        sent = recorder.actions[-1]
        a_in = np.clip(a.astype(np.float32).astype(np.float64), -1, 1)
        assert np.array_equal(info["reference_action"], ref)
        np.testing.assert_allclose(sent, np.clip(ref + scale * a_in, -1, 1), rtol=0, atol=1e-12)
        assert np.all(np.abs(sent - ref) <= scale + 1e-12)
        free = np.abs(ref + scale * a_in) < 1.0
        if np.all(np.abs(a) >= 1):  # a = ±1 (or beyond): exactly ±scale where unclipped
            np.testing.assert_allclose(
                (sent - ref)[free], scale * np.sign(a)[free], rtol=0, atol=1e-12
            )
        assert not (terminated or truncated)
    # the reference actions were not all 0: the test saw the PID at work
    assert np.ptp(np.stack(recorder.actions)) > 2 * scale
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(6, np.nan, np.float32))
    env.close()


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, math.nan, math.inf, True, "0.2", None])
def test_bad_scale_raises_naming_the_argument(bad: Any) -> None:
    with pytest.raises(ValueError, match=r"residual_scale must be .*\(0, 1\]"):
        make_residual_env(obstacle_height=HEIGHT_M, residual_scale=bad)
    env = _pid_env()
    with pytest.raises(ValueError, match=r"^scale must be .*\(0, 1\]"):
        ResidualActionWrapper(env, scale=bad)
    env.close()


def test_bad_reference_or_action_mode_raises() -> None:
    with pytest.raises(ValueError, match="reference_policy must be one of"):
        make_residual_env(reference_policy="lqr")
    with pytest.raises(ValueError, match="action_mode='valve'"):
        make_residual_env(action_mode="stroke")
    with pytest.raises(ValueError, match="observe_reference"):
        make_residual_env(observe_reference="yes")


def test_reset_resets_the_reference() -> None:
    """After 400 steps the PID's stage machine has moved on and its integrators hold
    state; a reset with the same seed replays the first episode's start exactly."""
    env = make_residual_env(obstacle_height=HEIGHT_M, **NOISE)
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (400, 6)).astype(np.float32)

    def run(n: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
        obs, _ = env.reset(seed=5)
        out, refs = [obs], [env.reference_action]
        for a in actions[:n]:
            obs, *_ = env.step(a)
            out.append(obs)
            refs.append(env.reference_action)
        return out, refs

    first_obs, first_refs = run(400)
    assert env.get_wrapper_attr("reference").sequence.stage_name != "approach"
    again_obs, again_refs = run(50)
    assert np.array_equal(np.stack(again_obs), np.stack(first_obs[:51]))
    assert np.array_equal(np.stack(again_refs), np.stack(first_refs[:51]))
    # a new obstacle height (an obstacle-height curriculum): the reference is rebuilt for it
    env.unwrapped.set_obstacle_height(0.20)
    env.reset(seed=5)
    assert env.get_wrapper_attr("reference").sequence.known_height == pytest.approx(0.20)
    env.close()


def test_observe_reference_appends_the_reference_action() -> None:
    plain = make_residual_env(obstacle_height=HEIGHT_M, **NOISE)
    seen = make_residual_env(obstacle_height=HEIGHT_M, observe_reference=True, **NOISE)
    n = plain.observation_space.shape[0]
    assert seen.observation_space.shape == (n + 6,)
    assert np.all(seen.observation_space.low[n:] == -1) and np.all(
        seen.observation_space.high[n:] == 1
    )
    o_plain, _ = plain.reset(seed=2)
    o_seen, _ = seen.reset(seed=2)
    a = np.full(6, 0.5, np.float32)
    for _ in range(30):
        assert np.array_equal(o_seen[:n], o_plain)
        assert np.array_equal(o_seen[n:], seen.reference_action)
        assert seen.observation_space.contains(o_seen)
        o_plain, *_ = plain.step(a)
        o_seen, *_ = seen.step(a)
    assert np.any(o_seen[n:] != 0)
    plain.close()
    seen.close()


@pytest.mark.parametrize("observe_reference", [False, True])
def test_gymnasium_and_sb3_env_checkers_pass(observe_reference: bool) -> None:
    """Both checkers on the wrapper (not the bare env), every other warning an error; the
    base env's observation bounds are ±inf by design (tests/test_env.py)."""
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(RESIDUAL_ENV_ID, obstacle_height=HEIGHT_M, observe_reference=observe_reference,
                   **NOISE)  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version")
        warnings.filterwarnings("ignore", message=".*observation space m.* is -?infinity")
        check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True, skip_render_check=True)
    env.close()


def test_the_residual_id_runs_in_subprocess_workers_and_not_in_the_swcf_vec_env() -> None:
    """SubprocVecEnv workers (forkserver: no inherited registry) build it by id."""
    env = make_env(RESIDUAL_ENV_ID, 2, 0, {"obstacle_height": HEIGHT_M, "max_episode_steps": 5})
    try:
        obs = env.reset()
        assert obs.shape == (2, env.observation_space.shape[0])
        for _ in range(6):
            obs, _, dones, infos = env.step(np.zeros((2, 6), np.float32))
        assert all("reference_action" in i for i in infos)
    finally:
        env.close()
    with pytest.raises(ValueError, match="subproc"):
        make_env(RESIDUAL_ENV_ID, 2, 0, vec_env="swcf")


def test_shipped_residual_config_trains_reloads_and_evaluates(tmp_path: Path) -> None:
    """The shipped residual config through agents.train.train (one short rollout): the
    saved model reloads on the residual env, acts inside its space, and evaluates."""
    cfg = load_config(CONFIG_DIR / "residual_ppo.yaml", "ppo", RESIDUAL_ENV_ID)
    assert cfg.policy_kwargs["log_std_init"] == -2.0
    assert cfg.env_kwargs["residual_scale"] == 0.2 and cfg.env_kwargs["observe_reference"]
    cfg = apply_overrides(cfg, timesteps=256, env_kwargs={"max_episode_steps": 64})
    cfg.algo_kwargs = {**cfg.algo_kwargs, "n_steps": 128, "batch_size": 64, "n_epochs": 1}
    result = train(cfg, tmp_path / "run", eval_freq=0, save_freq=0, progress_bar=False,
                   verbose=0, log=lambda _: None)  # fmt: skip
    assert result.num_timesteps == 256
    loaded = load_model(tmp_path / "run")
    assert loaded.env_id == RESIDUAL_ENV_ID
    env = gym.make(loaded.env_id, **loaded.env_kwargs)
    assert loaded.model.observation_space.shape == env.observation_space.shape
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        action, _ = loaded.predict(obs[None], deterministic=True)
        assert action.shape == (1, 6) and env.action_space.contains(action[0])
        obs, *_ = env.step(action[0])
    env.close()
    res = evaluate_policy_episodes(loaded, loaded.env_id, loaded.env_kwargs, episodes=1)
    [ep] = res["episodes"]
    assert ep["length"] == 64 and ep["has_metrics"]


def test_training_envs_put_the_metrics_into_a_time_limited_last_step() -> None:
    """gym.make's max_episode_steps truncates outside the wrapper, after the base env's
    metrics wrapper; agents.train.gym_make (training and evaluation envs) adds them."""
    kwargs = {"obstacle_height": HEIGHT_M, "max_episode_steps": 5}
    for make, has_metrics in ((gym.make, False), (gym_make, True)):
        env = make(RESIDUAL_ENV_ID, **kwargs)
        env.reset(seed=0)
        for _ in range(5):
            *_, truncated, info = env.step(np.zeros(6, np.float32))
        assert truncated and ("episode_metrics" in info) == has_metrics
        if has_metrics:
            np.testing.assert_equal(info["episode_metrics"], env.unwrapped.episode_metrics())
        env.close()


# --------------------------------------------------------------------------- training aids
def test_cycle_obstacle_heights_alternates_the_built_step() -> None:
    """Consecutive episodes build the listed steps in turn: the terrain under the front
    wheels' look-ahead rises by the declared height (the profile's largest entry)."""
    env = make_residual_env(obstacle_heights=[0.30, 0.4111], **NOISE)
    layout = env.unwrapped.observation_layout
    built = []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)  # the env's whole observation (no reference appended)
        built.append((env.unwrapped.obstacle_height, float(obs[layout.profile].max())))
        env.step(np.zeros(env.action_space.shape, np.float32))
    env.close()
    assert [h for h, _ in built] == [0.30, 0.4111, 0.30]
    for h, rise in built:
        assert rise == pytest.approx(h, abs=0.01)  # the profile sees the step h high


def test_cycle_obstacle_heights_counts_episodes_not_resets() -> None:
    """A reset with no step since the last one (a VecEnv's auto-reset, then
    evaluate_policy's reset) keeps the height; a stepped episode moves the cycle on."""
    env = make_residual_env(obstacle_heights=[0.30, 0.4111], **NOISE)
    seen = []
    for steps in (0, 1, 0, 1, 1):
        env.reset(seed=0)
        seen.append(env.unwrapped.obstacle_height)
        for _ in range(steps):
            env.step(np.zeros(env.action_space.shape, np.float32))
    env.close()
    assert seen == [0.30, 0.30, 0.4111, 0.4111, 0.30]


def test_two_evaluation_episodes_give_each_candidate_both_heights() -> None:
    """The shipped ARS config's scoring: SB3's ``evaluate_policy`` with
    ``n_eval_episodes=2`` on a worker's one-env VecEnv (as sb3-contrib's ``AsyncEval`` runs
    it) scores every candidate, call after call, on one episode of each height."""
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.policies import ZeroAction

    vec = DummyVecEnv([lambda: make_residual_env(obstacle_heights=[0.30, 0.4111],
                                                 max_episode_steps=4, **NOISE)])  # fmt: skip
    zero = ZeroAction(vec.envs[0])
    seen: list[list[float]] = []

    def record(loc: dict, _glob: dict) -> None:
        if not loc["done"]:  # after the last step the env has auto-reset to the next
            seen[-1].append(vec.envs[0].unwrapped.obstacle_height)

    for _ in range(3):  # three candidates in turn
        seen.append([])
        evaluate_policy(zero, vec, n_eval_episodes=2, callback=record, warn=False)
        assert sorted(set(seen[-1])) == [0.30, 0.4111] and len(seen[-1]) == 6, seen
    vec.close()


def test_metric_reward_pays_the_episode_score_at_the_end_only() -> None:
    """EpisodeMetricReward: 0 on every step but the last, which pays 1000·success − CoM
    fluctuation (mm) − 5·(pitch + roll swing) (deg) of the episode's metrics; the env's
    own reward stays in info."""
    env = make_residual_env(obstacle_height=HEIGHT_M, metric_reward={}, **NOISE)
    env.reset(seed=0)
    rewards, env_rewards = [], []
    while True:
        _, reward, terminated, truncated, info = env.step(np.zeros(6))
        rewards.append(reward)
        env_rewards.append(info["env_reward"])
        if terminated or truncated:
            m = info["episode_metrics"]
            break
    env.close()
    assert all(r == 0.0 for r in rewards[:-1]) and len(rewards) == 1100
    assert m["success"]  # the PID crosses 300 mm
    expected = 1000.0 - m["com_fluctuation_mm"] - 5.0 * (m["swing_z_deg"] + m["swing_x_deg"])
    assert rewards[-1] == pytest.approx(expected, rel=1e-12)
    assert any(r != 0.0 for r in env_rewards)


def test_observe_profile_false_drops_only_the_terrain_profile() -> None:
    full = make_residual_env(obstacle_height=HEIGHT_M, observe_reference=True, **NOISE)
    cut = make_residual_env(
        obstacle_height=HEIGHT_M, observe_reference=True, observe_profile=False, **NOISE
    )
    layout = full.unwrapped.observation_layout
    n_profile = len(range(*layout.profile.indices(layout.size)))
    a, _ = full.reset(seed=1)
    b, _ = cut.reset(seed=1)
    assert cut.observation_space.shape == (a.shape[0] - n_profile,)
    assert b.shape == cut.observation_space.shape
    keep = np.setdiff1d(np.arange(a.shape[0]), np.arange(layout.size)[layout.profile])
    np.testing.assert_array_equal(b, a[keep])
    full.close()
    cut.close()


def test_training_keywords_are_dropped_for_evaluation_and_checked() -> None:
    from agents.residual import evaluation_kwargs

    kw = {"obstacle_height": 0.3, "obstacle_heights": [0.3, 0.4], "metric_reward": {},
          "reset_noise_scale": 0.0}  # fmt: skip
    assert evaluation_kwargs(kw) == {"obstacle_height": 0.3}
    with pytest.raises(ValueError, match="metric_reward keys"):
        make_residual_env(metric_reward={"per_com": 1.0})
    with pytest.raises(ValueError, match="metric_reward"):
        make_residual_env(metric_reward={"per_com_mm": -1.0})
    with pytest.raises(ValueError, match="obstacle_heights"):
        make_residual_env(obstacle_heights=[])
    with pytest.raises(ValueError, match="obstacle_heights"):
        make_residual_env(obstacle_heights=[0.3, float("nan")])
    with pytest.raises(ValueError, match="observe_profile"):
        make_residual_env(observe_profile="no")
    with pytest.raises(ValueError, match="observe_state=False needs"):
        make_residual_env(observe_state=False)


def test_observe_state_false_leaves_the_two_commands() -> None:
    env = make_residual_env(
        obstacle_height=HEIGHT_M, observe_reference=True, observe_feedforward=True,
        observe_state=False, **NOISE,
    )  # fmt: skip
    obs, _ = env.reset(seed=0)
    assert env.observation_space.shape == obs.shape == (12,)
    np.testing.assert_array_equal(obs[:6], env.reference_action.astype(obs.dtype))
    env.close()


def test_observed_feedforward_is_the_open_loop_policys_command() -> None:
    """observe_feedforward: the last 6 entries are what OpenLoopPolicy, run on the same
    observations, commands (bit for bit), and steering the residual by them,
    a = (feedforward − reference) / scale, drives the env with the open loop's command
    wherever that lies within ±scale of the PID's."""
    from agents.policies import OpenLoopPolicy

    scale = 0.2
    env = make_residual_env(
        obstacle_height=HEIGHT_M, observe_reference=True, observe_feedforward=True,
        residual_scale=scale, **NOISE,
    )  # fmt: skip
    rec = _RecordActions(env.env)  # between the residual wrapper and the base env
    env.env = rec
    twin_env = _pid_env()
    twin = OpenLoopPolicy(twin_env)
    obs, _ = env.reset(seed=2)
    full, _ = twin_env.reset(seed=2)
    inside = 0
    for _ in range(400):
        ref, ff = obs[-12:-6], obs[-6:]
        expected, _ = twin.predict(full)
        np.testing.assert_array_equal(ff, expected.astype(ff.dtype))
        a = np.clip((ff.astype(np.float64) - ref) / scale, -1.0, 1.0)
        obs, *_ = env.step(a)
        sent = rec.actions[-1]
        near = np.abs(ff - ref) <= scale
        np.testing.assert_allclose(sent[near], ff[near], atol=1e-6)
        inside += int(near.sum())
        full, *_ = twin_env.step(sent)  # the twin follows the same trajectory
    assert inside > 0.9 * 400 * 6  # the schedule is mostly within ±2 V of the PID
    env.close()
    twin_env.close()


def test_prior_gain_moves_the_zero_action_to_the_blend_and_keeps_the_bound() -> None:
    """prior_gain k: the env gets clip(ref + scale·clip(p + a, −1, 1), −1, 1) with
    p = clip(k·(feedforward − ref), −1, 1), feedforward and ref as observed (float32);
    the correction never exceeds scale; the prior alone does not widen the observation."""
    scale, k = 0.2, 2.5
    env = make_residual_env(
        obstacle_height=HEIGHT_M, observe_reference=True, observe_feedforward=True,
        residual_scale=scale, prior_gain=k, **NOISE,
    )  # fmt: skip
    rec = _RecordActions(env.env)
    env.env = rec
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=1)
    moved = 0
    for i in range(300):
        ref, ff = obs[-12:-6].astype(np.float64), obs[-6:].astype(np.float64)
        a = np.zeros(6) if i < 150 else rng.uniform(-0.5, 0.5, 6)
        prior = np.clip(k * (ff - ref), -1.0, 1.0)
        expected = np.clip(ref + scale * np.clip(prior + a, -1.0, 1.0), -1.0, 1.0)
        obs, _, terminated, truncated, info = env.step(a)
        np.testing.assert_allclose(rec.actions[-1], expected, atol=1e-6)
        assert np.all(np.abs(info["env_action"] - info["reference_action"]) <= scale + 1e-12)
        moved += int(np.sum(np.abs(prior) > 1e-3))
        assert not (terminated or truncated)
    assert moved > 300  # the prior is not zero for most of the sequence
    env.close()
    plain = make_residual_env(obstacle_height=HEIGHT_M, prior_gain=k, **NOISE)
    assert plain.observation_space.shape == _pid_env().observation_space.shape
    plain.close()
    for bad in (-1.0, float("nan"), "5", True):
        with pytest.raises(ValueError, match="prior_gain"):
            make_residual_env(prior_gain=bad)


def test_zero_residual_class_is_a_policy_factory_and_k0_gives_the_pid() -> None:
    """evaluate_policy_episodes takes the class ZeroResidual as a factory env -> policy;
    with prior_gain 0 its short episode is the PID's, return for return."""
    from agents.evaluate import reference_policy_factory
    from agents.residual import ZeroResidual

    kw = {"obstacle_height": HEIGHT_M, "max_episode_steps": 60, **NOISE}
    zero = evaluate_policy_episodes(ZeroResidual, RESIDUAL_ENV_ID, kw, episodes=1, seed=4)
    pid = evaluate_policy_episodes(
        reference_policy_factory("pid"), "SWCF-v0", {**kw, **PIDPolicy.env_kwargs},
        episodes=1, seed=4,
    )  # fmt: skip
    [a], [b] = zero["episodes"], pid["episodes"]
    assert a["length"] == b["length"] == 60
    assert a["return"] == b["return"] != 0.0


@pytest.mark.extras  # pretrained:ars is an sb3-contrib ARS model (the train extra)
def test_residual_vs_pid_evaluates_the_shipped_agent_in_its_own_env() -> None:
    """``pretrained:ars`` runs on the residual env with the run's keywords (its scale,
    prior gain and observation flags) but at the evaluation's default reset noise and
    without the training height cycle or metric reward."""
    import yaml

    from agents.safe_load import resolve_run_dir
    from benchmarks.residual_vs_pid import agent_under_test

    cfg = yaml.safe_load((resolve_run_dir("pretrained:ars") / "config.yaml").read_text())
    trained = cfg["hyperparams"]["env_kwargs"]
    policy, env_id, kwargs = agent_under_test("pretrained:ars", "model.zip", None)
    assert env_id == cfg["env_id"] == RESIDUAL_ENV_ID
    assert kwargs["residual_scale"] == trained["residual_scale"]
    assert kwargs["prior_gain"] == trained["prior_gain"]
    assert not {"obstacle_heights", "metric_reward", "reset_noise_scale"} & set(kwargs)
    assert hasattr(policy, "predict")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "either RUN_DIR or --prior-gain"),
        (["--prior-gain", "-1", "--out", "x"], "prior_gain"),
        (["--prior-gain", "5"], "--prior-gain needs --out"),
        (["pretrained:ars"], "pretrained:ars is a shipped agent: give --out"),
        (["pretrained:nope", "--out", "x"], "no pretrained agent 'nope'; shipped: ['ars'"),
        (["no/such/run", "--out", "x"], "run folder not found: no/such/run"),
    ],
)
def test_residual_vs_pid_cli_rejects_bad_arguments(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from benchmarks.residual_vs_pid import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_forest_courses_cli_rejects_a_negative_prior(capsys: pytest.CaptureFixture[str]) -> None:
    from benchmarks.forest_courses import main

    with pytest.raises(SystemExit) as exc:
        main(["--priors", "-1"])
    assert exc.value.code == 2 and "prior_gain" in capsys.readouterr().err


def test_the_residual_id_after_import_swcf_env_alone_names_the_import_that_registers_it() -> None:
    """A fresh process: gym.make of the residual id after `import swcf_env` only says
    which import registers it; after that import the same call makes the env, with no
    registry warning."""
    import subprocess
    import sys

    code = (
        "import warnings\n"
        "warnings.simplefilter('error')\n"
        "import gymnasium as gym\n"
        "import swcf_env\n"
        "try:\n"
        "    gym.make('SWCF-Residual-v0')\n"
        "except gym.error.NameNotFound as exc:\n"
        "    print('refused:', exc)\n"
        "import agents.residual\n"
        "env = gym.make('SWCF-Residual-v0')\n"
        "print('made:', type(env.unwrapped).__name__, env.action_space.shape)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    refused, made = proc.stdout.splitlines()
    assert "`import agents.residual`" in refused and "SWCF-Residual-v0" in refused
    assert made == "made: SWCFEnv (6,)"
