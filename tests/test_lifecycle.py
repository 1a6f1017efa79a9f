"""Issue #16: horizon in simulated seconds, a lifecycle that cannot be broken, one table
of keywords, forest courses that can be finished, MujocoEnv conventions."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import swcf_env  # noqa: F401  (registers the envs)
from swcf_env import terrain as tr
from swcf_env.config import KEYWORDS, make_config
from swcf_env.env import SWCFEnv
from swcf_env.task import RewardWeights

ZERO = np.zeros(6, dtype=np.float32)


def _steps_to_end(env: gym.Env, action: np.ndarray = ZERO) -> tuple[int, bool]:
    n = 0
    while True:
        *_, term, trunc, _ = env.step(action)
        n += 1
        if term or trunc:
            return n, trunc


# ------------------------------------------------------------------ horizon (item 2)
@pytest.mark.parametrize(
    ("kw", "dt"),
    [({"frame_skip": 10}, 0.01), ({"physics_timestep": 0.002}, 0.02),
     ({"physics_timestep": 0.002, "frame_skip": 5}, 0.01), ({"frame_skip": 30}, 0.03)],
)  # fmt: skip
def test_episode_is_11_simulated_seconds_whatever_the_control_period(kw: dict, dt: float) -> None:
    e = gym.make("SWCF-v0", obstacle_height=0.0, **kw)
    e.reset(seed=0)
    u = e.unwrapped
    assert u.dt == pytest.approx(dt, rel=1e-12)
    assert u.model.opt.timestep * u.frame_skip == pytest.approx(dt, rel=1e-12)
    assert e.metadata["render_fps"] == round(1 / dt)
    n, trunc = _steps_to_end(e)
    assert trunc
    assert abs(n * dt - 11.0) <= dt / 2 + 1e-12  # 11 s to the nearest control step
    e.close()


# ------------------------------------------------------------------ lifecycle (item 3)
def test_step_before_reset_raises_reset_needed_on_the_bare_class() -> None:
    u = SWCFEnv()
    t = u.data.time
    with pytest.raises(ResetNeeded):
        u.step(ZERO)
    assert u.data.time == t  # nothing advanced
    u.reset(seed=0)
    u.step(ZERO)


@pytest.mark.parametrize(
    "reset_kw",
    [{"options": {"bogus": 1}}, {"options": {"faults": {"stuck_valve": {"cylinder": 9}}}},
     {"seed": -1}, {"options": "faults"}],
    ids=["bad-option", "bad-fault", "negative-seed", "options-not-dict"],
)  # fmt: skip
def test_a_failed_first_reset_leaves_the_env_usable(reset_kw: dict) -> None:
    e = gym.make("SWCF-v0")
    with pytest.raises((ValueError, TypeError, gym.error.Error)):
        e.reset(**reset_kw)
    t = e.unwrapped.data.time
    with pytest.raises(ResetNeeded):
        e.step(ZERO)
    assert e.unwrapped.data.time == t  # the failed step did not advance the physics
    obs, _ = e.reset(seed=0)
    assert np.isfinite(obs).all()
    e.step(ZERO)
    e.close()


def test_a_reset_that_fails_inside_asks_for_a_reset(monkeypatch) -> None:  # noqa: ANN001
    """Past the input checks, a failure (here the physics' reset) leaves no half-reset
    episode behind: the next step raises ResetNeeded, and a later reset works."""
    u = SWCFEnv()
    u.reset(seed=0)
    u.step(ZERO)

    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("settling failed")

    monkeypatch.setattr(u.physics, "reset", broken)
    with pytest.raises(RuntimeError, match="settling"):
        u.reset(seed=1)
    with pytest.raises(ResetNeeded):
        u.step(ZERO)
    monkeypatch.undo()
    a, _ = u.reset(seed=1)
    b, _ = SWCFEnv().reset(seed=1)
    np.testing.assert_array_equal(a, b)


def _run(env: gym.Env, n: int) -> np.ndarray:
    env.action_space.seed(7)
    return np.array([env.step(env.action_space.sample())[0] for _ in range(n)])


def test_failed_reset_or_step_mid_episode_changes_nothing() -> None:
    a, b = gym.make("SWCF-v0"), gym.make("SWCF-v0")
    a.reset(seed=3)
    b.reset(seed=3)
    _run(a, 5)
    _run(b, 5)
    with pytest.raises(ValueError):
        a.reset(options={"faults": {"leak": {"cylinder": 1, "leakage_m3_s_pa": -1.0}}})
    with pytest.raises(ValueError):
        a.step(np.full(6, np.nan, dtype=np.float32))
    with pytest.raises(ValueError):
        a.step(np.zeros(5))
    np.testing.assert_array_equal(_run(a, 20), _run(b, 20))  # the same episode goes on
    a.close()
    b.close()


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_copies_start_before_reset_and_keep_the_configuration(how: str) -> None:
    e = SWCFEnv()
    e.set_obstacle_height(0.12)
    e.reset(seed=0)
    e.step(ZERO)
    c = pickle.loads(pickle.dumps(e)) if how == "pickle" else copy.deepcopy(e)
    with pytest.raises(ResetNeeded, match="reset"):
        c.step(ZERO)
    assert c.obstacle_height == 0.12  # set_obstacle_height survives
    o1, _ = e.reset(seed=4)
    o2, _ = c.reset(seed=4)
    np.testing.assert_array_equal(o1, o2)
    lay = c.observation_layout
    assert o2[lay.profile].max() == pytest.approx(0.12, abs=1e-9)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="DISPLAY check is Linux's")
def test_human_render_without_a_display_raises_at_construction(monkeypatch) -> None:  # noqa: ANN001
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="display"):
        SWCFEnv(render_mode="human")


@pytest.mark.parametrize(
    ("kw", "match"),
    [({"physics_timestep": 1e-9}, "physics_timestep"), ({"frame_skip": 1001}, "frame_skip"),
     ({"physics_timestep": 0.002, "frame_skip": 600}, "control"),
     ({"physics_timestep": 0.0015}, "control period")],
)  # fmt: skip
def test_timestep_has_a_floor_and_substeps_a_cap(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_config(kw)


# ------------------------------------------------------------------ the keyword table (item 4)
def _valid(name: str) -> object:
    kw = KEYWORDS[name]
    if kw.default is not None:
        return kw.default
    return {"frame_skip": 20, "physics_timestep": 0.001, "camera_id": 0}[name]


NUMERIC = [n for n, k in KEYWORDS.items() if k.kind in ("real", "int")]


@pytest.mark.parametrize("name", NUMERIC)
def test_every_numeric_keyword_takes_numpy_scalars_and_rejects_bools_and_strings(name: str) -> None:
    kw = KEYWORDS[name]
    value = _valid(name)
    terrain = {"terrain": kw.terrain} if kw.terrain else {}
    np_value = np.int64(value) if kw.kind == "int" else np.float32(value)
    cfg = make_config({**terrain, name: np_value})
    got = cfg.weights.__dict__[name] if hasattr(RewardWeights, name) else getattr(cfg, name)
    if name == "camera_id":
        assert cfg.camera_id == 0 and cfg.camera_name is None
    assert type(got) is (int if kw.kind == "int" else float)
    assert got == pytest.approx(float(np_value))
    for bad in (True, np.bool_(False), "1", [value]):
        with pytest.raises(TypeError, match=name):
            make_config({**terrain, name: bad})
    if kw.kind == "int":
        with pytest.raises(TypeError, match=name):
            make_config({**terrain, name: 2.0})
    if kw.kind == "int":  # just outside the range
        bads: list[float] = [int(kw.lo) - 1, int(kw.hi) + 1]
    else:  # just outside, and non-finite
        bads = [b for b in (kw.lo - 1, kw.hi + 1) if math.isfinite(b)] + [math.nan, math.inf]
        bads += [kw.lo] if kw.lo_open else []
    for bad in bads:
        with pytest.raises(ValueError, match=name):
            make_config({**terrain, name: bad})


@pytest.mark.parametrize("name", [n for n, k in KEYWORDS.items() if k.kind in ("choice", "bool")])
def test_every_choice_keyword_rejects_wrong_types_and_values(name: str) -> None:
    kw = KEYWORDS[name]
    with pytest.raises(TypeError, match=name):
        make_config({name: 3})
    if kw.kind == "choice":
        with pytest.raises(ValueError, match=name):
            make_config({name: "nonsense"})


def test_keywords_of_the_other_terrain_raise() -> None:
    with pytest.raises(ValueError, match="obstacle_height"):
        gym.make("SWCF-Forest-v1", obstacle_height=0.3)
    with pytest.raises(ValueError, match="obstacle_distance"):
        SWCFEnv(terrain="forest", obstacle_distance=1.0)
    with pytest.raises(ValueError, match="course_length"):
        SWCFEnv(course_length=5.0)


def test_the_env_takes_numpy_scalars() -> None:
    u = SWCFEnv(
        obstacle_height=np.float32(0.25), frame_skip=np.int64(10), privileged=np.bool_(True)
    )
    assert u.dt == pytest.approx(0.01)
    obs, _ = u.reset(seed=0)
    assert obs[u.observation_layout.profile].max() == pytest.approx(float(np.float32(0.25)))
    with pytest.raises(TypeError, match="success_reward"):
        RewardWeights(success_reward=True)
    with pytest.raises(TypeError, match="obstacle_height"):
        u.set_obstacle_height("0.2")


# ------------------------------------------------------------------ forest (item 5)
def _flat_course(
    rng: np.random.Generator, config: tr.ForestConfig | None = None
) -> tr.ForestTerrain:
    z = np.zeros
    return tr.ForestTerrain(z((0, 7)), z((0, 7)), z((0, 6)), z((0, 4)), config or tr.ForestConfig())


def test_pid_finishes_a_flat_course_of_the_default_length_inside_the_horizon(monkeypatch) -> None:  # noqa: ANN001
    from agents.policies import PIDPolicy

    monkeypatch.setattr(tr.ForestTerrain, "generate", staticmethod(_flat_course))
    e = gym.make("SWCF-Forest-v1", **PIDPolicy.env_kwargs)
    pol = PIDPolicy(e)
    obs, info = e.reset(seed=0)
    assert info["course_progress_m"] == 0.0
    length = KEYWORDS["course_length"].default
    start = True
    while True:
        a, _ = pol.predict(obs, episode_start=np.array([start]))
        start = False
        obs, _, term, trunc, info = e.step(a)
        if info["is_success"] or term or trunc:
            break
    assert info["is_success"] and not term and not trunc
    assert info["course_progress_m"] >= length  # the rearmost wheel is past the finish
    e.close()


def test_forest_progress_is_in_info_and_the_metrics() -> None:
    e = gym.make("SWCF-Forest-v1", course_length=20.0)
    e.reset(seed=0)
    course = e.unwrapped.terrain
    ends = np.sort(course.obstacle_ends_x())
    prog, info = [], {}
    for _ in range(600):
        *_, term, trunc, info = e.step(ZERO)
        prog.append(info["course_progress_m"])
        if term or trunc:
            break
    rear_x = float(e.unwrapped.physics.wheel_positions()[:, 0].min())
    assert info["obstacles_passed"] == int(np.sum(ends < rear_x))
    assert prog[-1] == pytest.approx(max(0.0, rear_x - course.config.clear_start))
    assert prog[-1] > 0.2 and prog[0] == 0.0
    assert info["episode_metrics"]["course_progress_m"] == prog[-1]
    e.close()


def test_unseeded_forest_resets_draw_new_courses_seeded_ones_repeat() -> None:
    e = gym.make("SWCF-Forest-v1")
    e.reset(seed=5)
    c5 = e.unwrapped.terrain
    e.reset()
    c_next = e.unwrapped.terrain
    e.reset(seed=5)
    assert np.array_equal(e.unwrapped.terrain.obstacle_ends_x(), c5.obstacle_ends_x())
    assert not np.array_equal(c_next.obstacle_ends_x(), c5.obstacle_ends_x())
    e.close()


# ------------------------------------------------------------------ conventions (item 6)
def test_set_state_state_vector_and_init_state() -> None:
    u = SWCFEnv()
    u.reset(seed=0)  # default noise: the start differs from init_qpos
    assert u.init_qpos.shape == (u.model.nq,) and u.init_qvel.shape == (u.model.nv,)
    u.set_state(u.init_qpos, u.init_qvel)
    np.testing.assert_array_equal(u.state_vector(), np.concatenate([u.init_qpos, u.init_qvel]))
    before = u.state_vector()
    with pytest.raises(ValueError, match="qpos"):
        u.set_state(u.init_qpos[:-1], u.init_qvel)
    with pytest.raises(ValueError, match="finite"):
        u.set_state(np.full(u.model.nq, np.nan), u.init_qvel)
    np.testing.assert_array_equal(u.state_vector(), before)


def test_x_velocity_integrates_to_the_x_displacement() -> None:
    e = gym.make("SWCF-v0", obstacle_height=0.0)
    _, info = e.reset(seed=0)
    x0, dx, v_prev = info["x_position"], 0.0, info["x_velocity"]
    for _ in range(100):
        *_, info = e.step(ZERO)
        dx += 0.5 * (v_prev + info["x_velocity"]) * e.unwrapped.dt
        v_prev = info["x_velocity"]
    assert info["x_position"] - x0 > 0.5
    # the trapezoid rule at the 20 ms control step errs by ≈ 5e-4 here; a velocity of another
    # point of the chassis, or one per control period late, misses by more than 2e-3
    assert dx == pytest.approx(info["x_position"] - x0, rel=2e-3)
    e.close()


@pytest.mark.parametrize(
    ("kw", "match"),
    [({"camera_name": "side", "camera_id": 0}, "not both"), ({"camera_id": 99}, "camera_id"),
     ({"camera_name": "top"}, "camera_name"),
     ({"default_camera_config": {"zoom": 2}}, "default_camera"),
     ({"visual_options": {999: True}}, "visual_options")],
)  # fmt: skip
def test_camera_keywords_are_checked(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        SWCFEnv(**kw)


def test_free_camera_with_default_camera_config_renders() -> None:
    from swcf_env.render import gl_available

    if not gl_available():
        pytest.skip("no OpenGL")
    import mujoco

    flags = {mujoco.mjtVisFlag.mjVIS_CONTACTPOINT: True}
    u = SWCFEnv(render_mode="rgb_array", camera_name=None, width=64, height=48,
                default_camera_config={"distance": 8.0, "elevation": -20.0},
                visual_options=flags, max_geom=500)  # fmt: skip
    u.reset(seed=0)
    img = u.render()
    assert img.shape == (48, 64, 3) and img.std() > 0
    u.close()


@pytest.mark.parametrize(
    ("cfg", "match"),
    [({"distance": "far"}, r"\['distance'\].*> 0"), ({"distance": 0.0}, "distance"),
     ({"lookat": [0.0, 0.0]}, "lookat.*three"), ({"lookat": [0.0, math.nan, 1.0]}, "lookat"),
     ({"trackbodyid": 999}, r"trackbodyid.*\[-1, "), ({"fixedcamid": 5}, "fixedcamid"),
     ({"type": 7}, "mjtCamera"), ({"azimuth": "left"}, "azimuth.*degrees"),
     ({"elevation": math.inf}, "elevation"), ({"orthographic": 2}, "orthographic")],
)  # fmt: skip
def test_bad_default_camera_config_values_raise_at_gym_make(cfg: dict, match: str) -> None:
    with pytest.raises(ValueError, match=f"default_camera_config.*{match}"):
        gym.make("SWCF-v0", camera_name=None, default_camera_config=cfg)


def test_every_default_camera_config_field_reaches_the_free_camera() -> None:
    import mujoco

    from swcf_env.render import camera

    cfg = {"type": mujoco.mjtCamera.mjCAMERA_TRACKING, "fixedcamid": -1, "trackbodyid": 1,
           "lookat": (0.5, 0.0, 0.4), "distance": 6.0, "azimuth": 120.0, "elevation": -15.0,
           "orthographic": True}  # fmt: skip
    u = SWCFEnv(camera_name=None, default_camera_config=cfg)
    cam = camera(u.model, u.config)
    assert isinstance(cam, mujoco.MjvCamera)
    assert (cam.type, cam.trackbodyid, cam.orthographic) == (1, 1, 1)
    np.testing.assert_array_equal(cam.lookat, [0.5, 0.0, 0.4])
    assert (cam.distance, cam.azimuth, cam.elevation) == (6.0, 120.0, -15.0)
    u.close()


def test_reward_weights_have_a_finite_upper_bound_and_its_rewards_stay_finite() -> None:
    from swcf_env.task import MAX_REWARD_WEIGHT

    with pytest.raises(ValueError, match=r"forward_reward_weight must be .* \[0.0, 1000000.0\]"):
        gym.make("SWCF-v0", forward_reward_weight=1e308)
    with pytest.raises(ValueError, match="tip_over_cost"):
        RewardWeights(tip_over_cost=1e308)
    top = {f.name: MAX_REWARD_WEIGHT for f in dataclasses.fields(RewardWeights)}
    e = gym.make("SWCF-v0", **top)
    e.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        _, reward, terminated, truncated, info = e.step(rng.uniform(-1, 1, 6).astype(np.float32))
        assert math.isfinite(reward)
        assert all(math.isfinite(v) for k, v in info.items() if k.startswith("reward_"))
        if terminated or truncated:
            e.reset()
    e.close()


def test_the_no_gl_error_names_the_backends_it_tried(monkeypatch: pytest.MonkeyPatch) -> None:
    from swcf_env import render

    probed: list[str] = []
    monkeypatch.setattr(render, "_probe", lambda backend: probed.append(backend) and False)
    model = SWCFEnv().model
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setattr(render, "_state", {})
    with pytest.raises(RuntimeError, match=r"tried MUJOCO_GL=osmesa only, as set; unset it"):
        render.make_renderer(model)
    assert probed == ["osmesa"]
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setattr(render, "_state", {})
    with pytest.raises(RuntimeError, match=r"tried egl, then osmesa\)"):
        render.make_renderer(model)
    assert probed == ["osmesa", "egl", "osmesa"]
