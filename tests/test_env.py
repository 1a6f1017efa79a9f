"""The Gymnasium environments: API conformance, determinism, hydraulics in the loop."""

from __future__ import annotations

import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import swcf_env  # noqa: F401  (registers the envs)
from swcf_env import kinematics as kin
from swcf_env.physics import CYLINDER_MECHANISMS


@pytest.fixture(scope="module")
def env() -> gym.Env:
    e = gym.make("SWCF-v0")
    yield e
    e.close()


def test_both_ids_make_the_same_env() -> None:
    a = gym.make("SWCF-v0")
    b = gym.make("swcf_env:SWCF-v0")
    assert type(a.unwrapped) is type(b.unwrapped)
    assert a.spec.max_episode_steps is None  # the env itself truncates at 11 s
    assert a.unwrapped.dt == pytest.approx(0.02)
    a.close()
    b.close()


@pytest.mark.parametrize("env_id", ["SWCF-v0", "SWCF-Forest-v1"])
@pytest.mark.parametrize("action_mode", ["stroke", "valve"])
def test_gymnasium_and_sb3_env_checkers_pass(env_id: str, action_mode: str) -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    e = gym.make(env_id, action_mode=action_mode)
    check_env(e.unwrapped, skip_render_check=True)
    sb3_check_env(e.unwrapped, warn=True)
    e.close()


def _rollout(env: gym.Env, seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations, rewards = [obs], []
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(observations), np.array(rewards)


def test_seeded_resets_are_bitwise_reproducible(env: gym.Env) -> None:
    o1, r1 = _rollout(env, 3, 40)
    o2, r2 = _rollout(env, 3, 40)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    o3, _ = _rollout(env, 4, 40)
    assert not np.array_equal(o1, o3)


def test_forest_course_depends_on_seed_and_is_reproduced_by_reset() -> None:
    e = gym.make("SWCF-Forest-v1")
    o1, _ = e.reset(seed=11)
    o2, _ = e.reset(seed=12)
    o3, _ = e.reset(seed=11)
    assert np.array_equal(o1, o3)
    assert not np.array_equal(o1, o2)
    e.close()


def test_env_pickles_and_runs_under_subproc_vec_env() -> None:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    e = gym.make("SWCF-v0")
    clone = pickle.loads(pickle.dumps(e.unwrapped))
    assert clone.obstacle_height == e.unwrapped.obstacle_height
    # subprocesses start fresh (forkserver): the module-qualified id imports swcf_env there
    vec = make_vec_env("swcf_env:SWCF-v0", n_envs=2, vec_env_cls=SubprocVecEnv)
    obs = vec.reset()
    obs2, rew, done, info = vec.step(np.zeros((2, 6), dtype=np.float32))
    assert obs.shape == obs2.shape == (2, e.observation_space.shape[0])
    assert np.all(np.isfinite(obs2))
    vec.close()
    e.close()


def test_make_vec_async_works() -> None:
    vec = gym.make_vec("SWCF-v0", num_envs=2, vectorization_mode="async")
    obs, _ = vec.reset(seed=0)
    obs, *_ = vec.step(np.zeros((2, 6), dtype=np.float32))
    assert obs.shape[0] == 2 and np.all(np.isfinite(obs))
    vec.close()


def test_zero_stroke_action_holds_pose_under_load() -> None:
    """Wheels stopped: the cylinders must carry the chassis without sinking.  The legs
    settle within 0.3° of their start: the P servo holds a steady error against the leak
    flow K_ce·p_L, largest on DF (lowest K_e, 6.26 V/rad).  Symmetric stance (no reset
    noise): with a noisy stance and all six wheels locked the chassis is over-constrained
    and the six servos rock it (docs/model.md, "Standing with locked wheels")."""
    env = gym.make("SWCF-v0", reset_noise_scale=0.0, reset_position_noise=0.0)
    u = env.unwrapped
    env.reset(seed=0)
    u.physics.wheel_speed_cmd[:] = 0.0
    angles0 = u.physics.leg_angles()
    z0 = u.physics.base_position()[2]
    for _ in range(100):  # 2 s
        u.physics.wheel_speed_cmd[:] = 0.0
        env.step(np.zeros(6, dtype=np.float32))
    drift = np.abs(u.physics.leg_angles() - angles0)
    assert drift.max() < np.radians(0.3), np.degrees(drift)
    assert abs(u.physics.base_position()[2] - z0) < 0.002
    env.close()


def test_stroke_step_settles_at_the_cosine_law_angle(env: gym.Env) -> None:
    """A stroke action on the rear legs settles at the angle the cosine law gives for the
    commanded length (the servo's dynamics: tests/test_hydraulic_rig.py)."""
    u = env.unwrapped
    env.reset(seed=0)
    l0 = u.physics.cylinder_lengths()  # a zero action holds the lengths at reset
    action = np.zeros(6, dtype=np.float32)
    action[4:6] = 0.3  # extend KL: the rear leg swings down, lifting the frame's rear
    lo, hi = kin.stroke_limits("KL")
    target_len = l0[4] + 0.3 * (hi - l0[4])
    target = float(kin.cylinder_to_angle("KL", target_len))
    for _ in range(150):
        env.step(action)
    assert abs(u.physics.leg_angles()[4] - target) < np.radians(0.5)


def test_reward_terms_sum_to_reward(env: gym.Env) -> None:
    env.reset(seed=1)
    for _ in range(20):
        _, r, _, _, info = env.step(env.action_space.sample())
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(terms) == 7
        assert r == pytest.approx(sum(terms))


def test_observed_cylinder_lengths_are_one_physics_step_behind() -> None:
    """Observation entries 0–5 and ``info["cylinder_length_m"]`` are MuJoCo's tendon
    lengths from the start of the control period's last physics step (the env's
    docstring): the end state's lengths (``mj_forward`` on a copy) are them plus the end
    state's tendon velocity × the timestep to 1e-4 of that lag, while the lag itself is
    over 1 µm on the cylinders that move (6 µm on DF here)."""
    env = gym.make("SWCF-v0", reset_noise_scale=0.0)
    u = env.unwrapped
    env.reset(seed=0)
    for _ in range(30):
        obs, _, _, _, info = env.step(np.full(6, 0.8))
    m = u.model
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"cyl_{name}_{side}")
           for name in ("AC", "DF", "KL") for side in ("left", "right")]  # fmt: skip
    end = mujoco.MjData(m)
    mujoco.mj_copyData(end, m, u.data)
    mujoco.mj_forward(m, end)
    lag = end.ten_length[ids] - obs[:6]
    predicted = end.ten_velocity[ids] * m.opt.timestep
    assert np.max(np.abs(lag)) > 1e-6, lag
    np.testing.assert_allclose(lag, predicted, rtol=1e-4, atol=1e-12)
    np.testing.assert_array_equal(info["cylinder_length_m"], obs[:6])
    env.close()


def test_info_has_contract_keys(env: gym.Env) -> None:
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(6, dtype=np.float32))
    for key, shape in [
        ("cylinder_length_m", (6,)),
        ("joint_angle_rad", (6,)),
        ("com_position_m", (3,)),
        ("frame_rpy_rad", (3,)),
        ("wheel_normal_force_n", (6,)),
    ]:
        assert np.shape(info[key]) == shape
    assert isinstance(info["is_success"], bool)
    assert isinstance(info["x_position"], float)
    # the values are what they claim: the MuJoCo hinge angles follow the paper's cosine law
    # of the cylinder lengths (MuJoCo's tendon lengths are those of the step's start, 1 ms
    # of motion: ≈ 2e-4 rad; a swapped or offset mechanism is off by > 0.1 rad) ...
    law = [float(kin.cylinder_to_angle(m, x)) for m, x in
           zip(CYLINDER_MECHANISMS, info["cylinder_length_m"], strict=True)]  # fmt: skip
    np.testing.assert_allclose(info["joint_angle_rad"], law, atol=5e-4)
    # ... and the centre of mass is the mass-weighted mean of the bodies' centres
    m, d = env.unwrapped.model, env.unwrapped.data
    com = (m.body_mass[1:, None] * d.xipos[1:]).sum(axis=0) / m.body_mass[1:].sum()
    np.testing.assert_allclose(info["com_position_m"], com, atol=1e-9)


def test_all_six_wheels_carry_load_at_rest(env: gym.Env) -> None:
    obs, _ = env.reset(seed=0)
    assert np.all(obs[24:30] == 1.0)
    weight = env.unwrapped.model.body_subtreemass[1] * 9.81
    assert obs[30:36].sum() == pytest.approx(weight, rel=0.05)


@pytest.mark.parametrize(
    ("action", "error", "match"),
    [
        (np.full(6, np.nan), ValueError, "finite"),
        (np.array([np.inf, 0, 0, 0, 0, 0]), ValueError, "finite"),
        (np.zeros(5), ValueError, r"shape \(6,\)"),
        (np.zeros((6, 1)), ValueError, r"shape \(6,\)"),
        ("abc", TypeError, "numeric"),
    ],
)
def test_bad_actions_raise(env: gym.Env, action, error, match: str) -> None:
    env.reset(seed=0)
    with pytest.raises(error, match=match):
        env.step(action)


def test_out_of_range_actions_are_clipped_and_counted(env: gym.Env) -> None:
    env.reset(seed=0)
    _, _, _, _, info = env.step([2.0, -3.0, 0.5, 0, 0, 0])
    assert info["action_clipped"] == 2


def test_list_action_is_accepted(env: gym.Env) -> None:
    env.reset(seed=0)
    obs, *_ = env.step([0.0] * 6)
    assert np.all(np.isfinite(obs))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"action_mode": "torque"}, ValueError, "action_mode"),
        ({"frame_skip": 0}, ValueError, "frame_skip"),
        ({"frame_skip": 2.5}, TypeError, "frame_skip"),
        ({"obstacle_height": -0.1}, ValueError, "obstacle_height"),
        ({"obstacle_height": 5.0}, ValueError, "obstacle_height"),
        ({"domain_randomization": {"gravity": 0.1}}, ValueError, "domain_randomization"),
        ({"render_mode": "ascii"}, ValueError, "render_mode"),
        ({"com_cost_weight": -1.0}, ValueError, "com_cost_weight"),
    ],
)
def test_bad_constructor_arguments_raise(kwargs, error, match: str) -> None:
    with pytest.raises(error, match=match):
        gym.make("SWCF-v0", **kwargs)


def test_unknown_kwarg_raises_type_error() -> None:
    with pytest.raises(TypeError, match="obstacle_hieght"):
        gym.make("SWCF-v0", obstacle_hieght=0.3)


def test_valve_mode_positive_voltage_extends() -> None:
    e = gym.make("SWCF-v0", action_mode="valve")
    u = e.unwrapped
    e.reset(seed=0)
    l0 = u.physics.cylinder_lengths()
    a = np.zeros(6, dtype=np.float32)
    a[4:6] = 0.3
    for _ in range(10):
        e.step(a)
    assert np.all(u.physics.cylinder_lengths()[4:6] - l0[4:6] > 0.005)  # KL extends
    e.close()


def test_episode_metrics_at_truncation() -> None:
    e = gym.make("SWCF-v0", max_episode_steps=30)
    e.reset(seed=0)
    info = {}
    for _ in range(30):
        _, _, term, trunc, info = e.step(np.zeros(6, dtype=np.float32))
        if term or trunc:
            break
    assert trunc and not term
    m = info["episode_metrics"]
    again = e.unwrapped.episode_metrics()
    assert m.keys() == again.keys()
    assert m["com_fluctuation_mm"] == again["com_fluctuation_mm"]
    assert np.isnan(m["crossing_time_s"])  # no success, no crossing time
    assert set(m) >= {
        "success",
        "com_fluctuation_mm",
        "swing_x_deg",
        "swing_z_deg",
        "response_time_s",
        "peak_wheel_force_n",
        "crossing_time_s",
    }
    assert not m["success"]
    e.close()


def test_set_obstacle_height_takes_effect_at_reset() -> None:
    e = gym.make("SWCF-v0")
    u = e.unwrapped
    e.reset(seed=0)
    lay = u.observation_layout
    before = e.reset(seed=0)[0][lay.profile].max()
    u.set_obstacle_height(0.12)
    obs, _ = e.reset(seed=0)
    assert before == pytest.approx(0.30, abs=1e-6)  # the step is within the profile's 2 m
    assert obs[lay.profile].max() == pytest.approx(0.12, abs=1e-6)
    with pytest.raises(ValueError, match="obstacle_height"):
        u.set_obstacle_height(-0.2)
    e.close()


def test_observation_noise_is_seeded_and_off_by_default() -> None:
    clean = gym.make("SWCF-v0")
    noisy = gym.make("SWCF-v0", obs_noise_scale=0.05)
    o_clean, _ = clean.reset(seed=5)
    o1, _ = noisy.reset(seed=5)
    o2, _ = noisy.reset(seed=5)
    assert np.array_equal(o1, o2)  # reproducible with the seed
    assert not np.array_equal(o1, o_clean)
    # the documented law: obs + 0.05·max(|obs|, 1e-3)·N(0, 1) per entry, so the standardised
    # deviations, pooled over ten resets, have mean 0 and standard deviation 1
    z = []
    for seed in range(10):
        o_c, _ = clean.reset(seed=seed)
        o_n, _ = noisy.reset(seed=seed)
        z.append((o_n.astype(float) - o_c) / (0.05 * np.abs(o_c.astype(float)).clip(1e-3)))
    z = np.concatenate(z)
    assert z.size >= 300
    assert 0.9 <= z.std() <= 1.1, z.std()
    assert abs(z.mean()) < 0.15, z.mean()
    clean.close()
    noisy.close()


def test_domain_randomization_varies_per_seed_and_resets_to_nominal() -> None:
    e = gym.make(
        "SWCF-v0",
        domain_randomization={"friction": 0.3, "mass": 0.2, "supply_pressure": 0.2,
                              "bulk_modulus": 0.2},
    )  # fmt: skip
    u = e.unwrapped
    e.reset(seed=1)
    m1 = u.model.body_mass.sum()
    ps1 = u.physics.bank.assumptions.supply_pressure
    e.reset(seed=2)
    m2 = u.model.body_mass.sum()
    ps2 = u.physics.bank.assumptions.supply_pressure
    e.reset(seed=1)
    assert u.model.body_mass.sum() == m1 and u.physics.bank.assumptions.supply_pressure == ps1
    assert m1 != m2 and ps1 != ps2
    nominal = swcf_env.ASSUMPTIONS.supply_pressure
    assert 0.8 * nominal <= ps1 <= 1.2 * nominal
    e.close()


def test_episode_time_starts_at_reset() -> None:
    e = gym.make("SWCF-v0", max_episode_steps=10)
    e.reset(seed=0)
    info = {}
    for _ in range(10):
        *_, info = e.step(np.zeros(6, dtype=np.float32))
    assert info["episode_metrics"]["duration_s"] == pytest.approx(10 * e.unwrapped.dt)
    e.close()
