"""The paper's reference controllers: crossing, SB3 signature, no peeking."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import swcf_env
from agents import CappedPIDPolicy, OpenLoopPolicy, PIDPolicy, ServoPolicy
from agents.policies import STAGES


class HideInternals(gym.Wrapper):
    """Exposes only the public, documented attributes; simulator access raises."""

    PUBLIC = {"observation_layout", "dt", "action_mode", "obstacle_height"}

    def get_wrapper_attr(self, name: str):
        if name not in self.PUBLIC:
            raise AttributeError(f"policy tried to read {name!r}")
        return self.env.get_wrapper_attr(name)

    @property
    def unwrapped(self):  # noqa: D401
        raise AttributeError("policies must not touch env.unwrapped")


def _env(cls: type, height: float = 0.30, **kw) -> gym.Env:
    kwargs = dict(cls.env_kwargs)
    kwargs["max_episode_steps"] = swcf_env.episode_steps(kwargs.get("frame_skip", 20))
    return gym.make("SWCF-v0", obstacle_height=height, **kwargs, **kw)


def _episode(env: gym.Env, policy, seed: int) -> tuple[dict, list[str]]:
    obs, _ = env.reset(seed=seed)
    stages, start = [], True
    while True:
        action, _ = policy.predict(obs, episode_start=np.array([start]))
        start = False
        obs, _, term, trunc, info = env.step(action)
        stages.append(policy.sequence.stage_name)
        if term or trunc:
            return info, stages


SEEDS = range(5)


@pytest.fixture(scope="module")
def runs_300() -> dict[str, list[tuple[dict, list[str]]]]:
    """PID and conventional (open loop) at 300 mm on seeds 0–4 (default reset noise). Both
    benchmark rows at 300 mm are 20 of seeds 0–19 on MuJoCo 4.1.0 and on 4.2.0 (CoM
    fluctuation equal to 0.1 mm), so every seed here must cross."""
    out: dict[str, list[tuple[dict, list[str]]]] = {}
    for name, cls in (("pid", PIDPolicy), ("conventional", OpenLoopPolicy)):
        out[name] = []
        for seed in SEEDS:
            env = _env(cls)
            out[name].append(_episode(env, cls(env), seed))
            env.close()
    return out


@pytest.mark.parametrize("seed", SEEDS)
def test_pid_crosses_300mm_on_every_seed(runs_300, seed: int) -> None:
    info, stages = runs_300["pid"][seed]
    assert info["episode_metrics"]["success"], info["episode_metrics"]
    assert info["is_success"]
    # the sequence ran forward to its last stage (a stage may pass within one step)
    order = [STAGES.index(s) for s in stages]
    assert order == sorted(order) and order[-1] == len(STAGES) - 1


def test_conventional_crosses_300mm(runs_300) -> None:
    assert all(info["episode_metrics"]["success"] for info, _ in runs_300["conventional"])


def test_seeds_give_different_episodes(runs_300) -> None:
    """The default reset noise makes seeds matter (and the same seed repeats: the
    fixture's seed 0 against a second run)."""
    flucts = [info["episode_metrics"]["com_fluctuation_mm"] for info, _ in runs_300["pid"]]
    assert len(set(flucts)) == len(flucts)
    env = _env(PIDPolicy)
    again, _ = _episode(env, PIDPolicy(env), 0)
    env.close()
    assert again["episode_metrics"]["com_fluctuation_mm"] == flucts[0]


def test_open_loop_ignores_the_leg_angles() -> None:
    """No angle feedback: while the front legs lift (the valves open), measured leg
    angles that are 5 mrad off leave the open-loop commands unchanged; the PID's move."""
    env = _env(OpenLoopPolicy)
    obs, _ = env.reset(seed=0)
    layout = env.get_wrapper_attr("observation_layout")
    pols = {c: (c(env), c(env)) for c in (OpenLoopPolicy, PIDPolicy)}
    moved = {OpenLoopPolicy: False, PIDPolicy: False}
    for k in range(110):
        off = obs.copy()
        if k >= 90:
            off[layout.leg_angles] += 0.005
        acts = {}
        for c, (a, b) in pols.items():
            start = np.array([k == 0])
            acts[c] = a.predict(obs, episode_start=start)[0], b.predict(off, episode_start=start)[0]
            if k >= 90:
                assert a.sequence.stage_name == "front_lift"
                moved[c] |= not np.array_equal(*acts[c])
        if k >= 90:
            assert np.any(acts[OpenLoopPolicy][0] != 0.0)
        obs, *_ = env.step(acts[OpenLoopPolicy][0])
    env.close()
    assert moved == {OpenLoopPolicy: False, PIDPolicy: True}


@pytest.mark.parametrize("cls", [PIDPolicy, OpenLoopPolicy, ServoPolicy])
def test_policies_read_only_the_observation(cls: type) -> None:
    env = HideInternals(_env(cls))
    policy = cls(env)
    obs, _ = env.reset(seed=0)
    for k in range(int(round(1.5 / env.get_wrapper_attr("dt")))):  # 1.5 s: meets the step
        action, state = policy.predict(obs, episode_start=np.array([k == 0]))
        assert state is None
        assert action.shape == env.action_space.shape and action.dtype == np.float32
        obs, *_ = env.step(action)
    assert policy.sequence.stage_name != "approach"  # it saw the step and acted


def test_predict_accepts_batched_observations_like_sb3() -> None:
    env = _env(PIDPolicy)
    policy = PIDPolicy(env)
    obs, _ = env.reset(seed=0)
    single, _ = policy.predict(obs, episode_start=np.array([True]))
    batched, _ = policy.predict(obs[None], episode_start=np.array([True]))
    assert batched.shape == (1, 6)
    np.testing.assert_array_equal(batched[0], single)
    with pytest.raises(ValueError, match="one env"):
        policy.predict(np.stack([obs, obs]))
    env.close()


def test_policy_refuses_the_wrong_action_mode() -> None:
    env = gym.make("SWCF-v0", action_mode="stroke")
    with pytest.raises(ValueError, match="action_mode='valve'"):
        PIDPolicy(env)
    env.close()


def test_stage_switching_follows_the_terrain_not_the_clock() -> None:
    """With the step further away, every stage starts later by about distance/speed."""
    starts = []
    for distance in (1.5, 2.5):
        env = gym.make(
            "SWCF-v0",
            obstacle_distance=distance,
            max_episode_steps=300,
            action_mode="stroke",
            reset_position_noise=0.0,
        )
        policy = ServoPolicy(env)
        obs, _ = env.reset(seed=0)
        t, k, first_lift = 0.0, 0, None
        while first_lift is None and k < 300:
            action, _ = policy.predict(obs, episode_start=np.array([k == 0]))
            obs, *_ = env.step(action)
            k += 1
            t = k * env.unwrapped.dt
            if policy.sequence.stage_name == "front_lift":
                first_lift = t
        env.close()
        starts.append(first_lift)
    speed = swcf_env.ASSUMPTIONS.wheel_speed * swcf_env.ASSUMPTIONS.wheel_radius
    assert starts[1] - starts[0] == pytest.approx(1.0 / speed, rel=0.15)


def test_legs_held_cross_neither_step() -> None:
    """Without the crossing sequence (legs held, zero stroke action) the chassis climbs
    neither the 300 mm nor the 411.1 mm step: the sequence is what crosses."""
    from agents.policies import HoldPolicy

    results = {}
    for height in (0.30, 0.4111):
        env = _env(HoldPolicy, height)
        info, _ = _episode_any(env, HoldPolicy(env), 0)
        results[height] = info["episode_metrics"]["success"]
        env.close()
    assert results == {0.30: False, 0.4111: False}


def test_pid_at_the_411mm_maximum_step() -> None:
    """411.1 mm, the paper's limit step, seeds 0–19: the PID sequence brings the front
    wheels up on every seed and crosses on at least 9 (the rear wheels climb the face on
    traction with the frame pitched past the least pitch of 20.5°, rows least_pitch_*, and
    finish near the 11 s horizon). The benchmark row (``pid`` at 411.1 mm) is 70 % [45, 85]
    on MuJoCo 4.1.0 (14 of 20) and 90 % [70, 100] on 4.2.0 (18 of 20), on the same CPU:
    which seeds cross depends on the last bits of the contact arithmetic
    (docs/reliability.md, "What changes across machines"); 9 of 20 is the lower end of the
    wider interval."""
    successes = 0
    for seed in range(20):
        env = _env(PIDPolicy, 0.4111)
        info, stages = _episode(env, PIDPolicy(env), seed)
        env.close()
        assert STAGES.index(stages[-1]) >= STAGES.index("middle_lift"), (seed, stages[-1])
        successes += bool(info["episode_metrics"]["success"])
    assert successes >= 9, successes


def test_conventional_crosses_the_411mm_maximum_step() -> None:
    """The open-loop schedule crosses 411.1 mm on seeds 0–4: the benchmark row
    (``conventional`` at 411.1 mm) is 20 of seeds 0–19 on MuJoCo 4.1.0 and on 4.2.0, with
    the CoM fluctuation the same to 0.1 mm; its legs lag the schedule under load, so the
    frame pitches less than with the PID."""
    for seed in range(5):
        env = _env(OpenLoopPolicy, 0.4111)
        info, _ = _episode(env, OpenLoopPolicy(env), seed)
        env.close()
        assert info["episode_metrics"]["success"], (seed, info["episode_metrics"])


def _episode_any(env: gym.Env, policy, seed: int) -> tuple[dict, int]:
    obs, _ = env.reset(seed=seed)
    k = 0
    while True:
        action, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        k += 1
        if term or trunc:
            return info, k


@pytest.mark.parametrize("height", [0.10, 0.20])
def test_pid_crosses_lower_steps_too(height: float) -> None:
    """The sequence scales its targets with the observed height (any reachable step)."""
    env = _env(PIDPolicy, height)
    info, stages = _episode(env, PIDPolicy(env), 0)
    env.close()
    assert info["episode_metrics"]["success"], info["episode_metrics"]
    assert stages[-1] == STAGES[-1]


def _airborne_after_crossing(cls: type) -> tuple[bool, int]:
    env = _env(cls, 0.30)
    obs, _ = env.reset(seed=0)
    policy, start, off = cls(env), True, 0
    while True:
        action, _ = policy.predict(obs, episode_start=np.array([start]))
        start = False
        obs, _, term, trunc, info = env.step(action)
        if policy.sequence.stage_name == "rear_on":
            off += bool((np.asarray(info["wheel_normal_force_n"]) <= 50.0).all())
        if term or trunc:
            env.close()
            return bool(info["episode_metrics"]["success"]), off


def test_table3_df_gain_bounces_the_chassis_capped_does_not() -> None:
    """After the crossing (``rear_on``, all wheels on the flat step top, legs back in the
    travel pose) Table 3's PID keeps the chassis bouncing off its tyres: measured 15 of
    the 270 control steps with every wheel off the ground (seed 0).  With DF's Kp capped
    at K_e (the paper's 6.2 dB gain margin) it rolls on: measured 0."""
    ok, paper = _airborne_after_crossing(PIDPolicy)
    ok_capped, capped = _airborne_after_crossing(CappedPIDPolicy)
    assert ok and ok_capped
    assert paper >= 10 and capped <= 3, (paper, capped)
