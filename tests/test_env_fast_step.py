"""The per-step pieces (observation, action check and map, task rules) give exactly
what the plain expressions give.

The observer, the action map and the task compute with plain floats, views of MjData
and, with numba, compiled kernels behind one method each.  Each test rebuilds one piece
from the public helpers (terrain heights, ``any_touching``, the numpy expressions the
code comments name) and asserts bitwise equality, on random states and edge cases.
"""

from __future__ import annotations

import contextlib
import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium import spaces

import swcf_env  # noqa: F401  (registers the envs)
from swcf_env import fast_step
from swcf_env.actions import ActionBox, ActionMap, check_action
from swcf_env.observation import CONTACT_THRESHOLD_N
from swcf_env.params import ASSUMPTIONS
from swcf_env.task import RewardWeights, reward_terms


@pytest.fixture(scope="module")
def env() -> gym.Env:
    e = gym.make("SWCF-v0")
    yield e
    e.close()


def _reference_obs(u) -> np.ndarray:  # noqa: ANN001 - the unwrapped SWCFEnv
    """The observation written plainly: public physics helpers, ``Terrain.heights``."""
    p, d = u.physics, u.data
    roll, pitch, yaw = p.frame_rpy()
    base = p.base_position()
    c, sn = math.cos(yaw), math.sin(yaw)
    offs = np.arange(u.profile_points, dtype=float) * u.profile_spacing
    x0, y0 = base[0] + u.profile_start * c, base[1] + u.profile_start * sn
    prof = u.terrain.heights(x0 + offs * c, y0 + offs * sn)
    ground = float(u.terrain.heights(base[0], base[1]))
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(u.model, d, mujoco.mjtObj.mjOBJ_SITE, p.handles.base_site_id, vel, 0)
    forces = p.wheel_normal_forces()
    adr = p.handles.root_dof_adr
    parts = [
        p.cylinder_lengths(), p.cylinder_velocities(), p.leg_angles(), [roll, pitch],
        d.qvel[adr + 3 : adr + 5], [base[2] - ground, vel[3] * c + vel[4] * sn],
        (forces > CONTACT_THRESHOLD_N).astype(float), forces, prof - ground,
    ]  # fmt: skip
    lay = u.observation_layout
    if lay.valve_states is not None:
        a = p.assumptions
        parts += [p.bank.spool_m / a.spool_limit, p.bank.current_a / a.current_limit]
    if lay.pressures is not None:
        parts.append(p.bank.pressure_pa)
    return np.concatenate([np.asarray(x, dtype=float) for x in parts])


@contextlib.contextmanager
def _wheel_sites(u):  # noqa: ANN001, ANN202 - the unwrapped SWCFEnv
    """After a reset: yields ``(wheel-site positions now (6, 3), place)``; ``place(w)``
    writes ``w`` into MjData's wheel sites; every site position is restored after."""
    u.reset(seed=0)
    d, ids = u.data, np.asarray(u.physics.handles.wheel_site_ids)
    saved = d.site_xpos.copy()

    def place(w: np.ndarray) -> None:
        d.site_xpos[ids] = w

    try:
        yield saved[ids].copy(), place
    finally:
        d.site_xpos[:] = saved


@pytest.mark.parametrize(
    "kwargs",
    [
        {}, {"action_mode": "valve", "privileged": True}, {"terrain": "forest"},
        {"python": True}, {"action_mode": "valve", "privileged": True, "python": True},
    ],
    ids=["stroke", "valve-privileged", "forest", "stroke-python", "valve-privileged-python"],
)  # fmt: skip
def test_observation_is_the_plain_computation(kwargs: dict, monkeypatch) -> None:  # noqa: ANN001
    """Over a random-action episode, obs == the observation built plainly, bit for bit:
    with the compiled observation (swcf_env.fast_step, numba) and without it."""
    if kwargs.pop("python", False):
        monkeypatch.setattr(fast_step, "_KERNELS", False)
    env_id = "SWCF-Forest-v1" if kwargs.pop("terrain", None) == "forest" else "SWCF-v0"
    e = gym.make(env_id, **kwargs)
    u = e.unwrapped
    obs, _ = e.reset(seed=1)
    np.testing.assert_array_equal(obs, _reference_obs(u))
    e.action_space.seed(1)
    for _ in range(150):
        obs, _, term, trunc, info = e.step(e.action_space.sample())
        np.testing.assert_array_equal(obs, _reference_obs(u))
        np.testing.assert_array_equal(info["frame_rpy_rad"], u.physics.frame_rpy())
        np.testing.assert_array_equal(info["wheel_normal_force_n"], u.physics.wheel_normal_forces())
        if term or trunc:
            obs, _ = e.reset()
    e.close()


def test_crossing_starts_when_a_wheel_reaches_the_step_face(env: gym.Env) -> None:
    """On the step terrain the crossing (first contact) starts when a wheel's leading
    edge reaches the face, lifted clear or not: exactly when some wheel centre is within
    the touch reach (radius + 10 mm) of the face, whatever the wheel heights."""
    u = env.unwrapped
    t, r = u.terrain, ASSUMPTIONS.wheel_radius
    rng = np.random.default_rng(1)
    seen = set()
    with _wheel_sites(u) as (start, place):
        for _ in range(400):
            w = start.copy()
            w[:, 0] = t.face_x - r - 0.01 + rng.uniform(-0.05, 0.05, 6)
            w[:, 2] = rng.uniform(0.0, t.obstacle_height + r + 0.02, 6)
            place(w)
            want = bool(w[:, 0].max() + r + 0.01 >= t.face_x - 1e-9)
            assert u.task.touching_obstacle() == want
            seen.add(want)
    assert seen == {True, False}  # both branches exercised


@pytest.mark.parametrize(
    "action",
    [
        np.zeros(6, np.float32),
        np.array([0.5, -1.0, 1.0, 0.0, -0.25, 0.75]),
        np.array([0.5, 1.5, 0.2, -3.0, 0.0, 0.0], np.float32),
        np.array([1.0, -1.0, 1.0, -1.0, 1.0, np.nextafter(1.0, 2.0)]),
        np.float16([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]),
        [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
        np.arange(6),
    ],
)
def test_check_action_clips_and_counts(action) -> None:  # noqa: ANN001
    """A new float64 array clipped to [−1, 1], and the number of entries clipped."""
    got, n_got = check_action(action, (6,))
    raw = np.asarray(action, dtype=np.float64)
    assert got.dtype == np.float64 and got is not action
    np.testing.assert_array_equal(got, np.clip(raw, -1.0, 1.0))
    assert n_got == int(np.count_nonzero(np.abs(raw) > 1.0))


@pytest.mark.parametrize("pos", range(6))
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_check_action_rejects_non_finite_anywhere(pos: int, bad) -> None:  # noqa: ANN001
    """NaN hides from min/max; the fast path must still hand it to the checked path."""
    a = np.array([0.5, 0.1, 0.2, -0.3, 0.4, 0.0])
    a[pos] = bad
    with pytest.raises(ValueError, match="finite"):
        check_action(a, (6,))


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "numba"])
def test_stroke_action_equals_array_expressions(env: gym.Env, compiled: bool, monkeypatch) -> None:  # noqa: ANN001
    """ActionMap.apply (the float loop, or its compiled form in swcf_env.fast_step) gives
    the targets and servo commands of the numpy expressions it replaces: the Python loop
    bit for bit; the compiled one to 1e-15 rad in the angle (libm's acos against numpy's
    arccos differ in the last bit), and its command bit for bit from its own angle."""
    if compiled and fast_step.kernels() is None:
        pytest.skip("numba not installed (optional)")
    if not compiled:
        monkeypatch.setattr(fast_step, "_KERNELS", False)
    u = env.unwrapped
    u.reset(seed=2)
    p = u.physics
    amap = ActionMap(p, "stroke", drive=False)
    rng = np.random.default_rng(2)
    lo, hi, mid = p.stroke_min, p.stroke_max, amap.reset_lengths
    for _ in range(100):
        a = rng.uniform(-1.0, 1.0, 6)
        a[rng.integers(0, 6)] = rng.choice([-1.0, 0.0, -0.0, 1.0])
        cmd = amap.apply(a)
        target = np.where(a >= 0, mid + a * (hi - mid), mid + a * (mid - lo))
        want_angle = p.lengths_to_angles(target)
        if compiled:
            np.testing.assert_allclose(p.target_angle, want_angle, rtol=0, atol=1e-15)
        else:
            np.testing.assert_array_equal(p.target_angle, want_angle)
        err = (p.target_angle - p.leg_angles()) * p.ke * p.direction
        np.testing.assert_array_equal(np.array(cmd), np.clip(err / p.voltage_limit, -1.0, 1.0))
        p.advance(5, "stroke")
    u.reset(seed=2)


def test_effort_term_equals_numpy_mean_of_squares() -> None:
    """The float sum in reward_terms is np.mean(np.square(c)) bit for bit (six entries),
    and the numpy expression for longer commands."""
    w = RewardWeights()
    rng = np.random.default_rng(3)
    for n in (1, 6, 7, 8, 13):
        for _ in range(2000 if n == 6 else 100):
            c = rng.uniform(-1, 1, n) * rng.uniform(0, 1, n) ** 3
            terms = reward_terms(
                w, x_velocity=0.0, com_vertical_velocity=0.0, roll=0.0, pitch=0.0,
                valve_command=c.tolist(), end_stops=0, newly_successful=False, tipped=False,
            )  # fmt: skip
            assert terms["reward_effort"] == -w.effort_cost_weight * float(np.mean(np.square(c)))


def test_end_stops_count_equals_array_expression(env: gym.Env) -> None:
    u = env.unwrapped
    u.reset(seed=0)
    p = u.physics
    d = u.data
    saved = d.ten_length.copy()
    rng = np.random.default_rng(4)
    try:
        for _ in range(50):
            x = rng.uniform(p.stroke_min - 0.002, p.stroke_max + 0.002)
            x[rng.integers(0, 6)] = (p.stroke_min + 1e-3)[0]
            d.ten_length[np.asarray(p.handles.cyl_tendon_ids)] = x
            want = int(np.count_nonzero((x < p.stroke_min + 1e-3) | (x > p.stroke_max - 1e-3)))
            assert u.task.end_stops() == want
    finally:
        d.ten_length[:] = saved


def test_action_box_samples_what_box_samples() -> None:
    """ActionBox.sample draws Box.sample's numbers from the same seed; it is a Box."""
    for n in (6, 8):
        fast, ref = ActionBox((n,)), spaces.Box(-1.0, 1.0, (n,), np.float32)
        assert isinstance(fast, spaces.Box) and fast == ref
        fast.seed(7)
        ref.seed(7)
        for _ in range(500):
            a, b = fast.sample(), ref.sample()
            assert a.dtype == b.dtype == np.float32
            np.testing.assert_array_equal(a, b)


def test_success_check_equals_all_on_top(env: gym.Env) -> None:
    """The task's success says what Terrain.all_on_top's rule says (every centre past
    the goal and within radius + 5 cm of StepTerrain.heights there), on wheel positions
    around the goal, the step's far end, its lateral edges and the height bound."""
    u = env.unwrapped
    t, r = u.terrain, ASSUMPTIONS.wheel_radius
    rng = np.random.default_rng(7)
    seen = set()
    with _wheel_sites(u) as (start, place):
        for k in range(600):
            w = start.copy()
            w[:, 0] = rng.uniform(t.goal_x - 0.05, t.face_x + t.top_length + 0.3, 6)
            w[:, 1] = rng.uniform(-0.55, 0.55, 6) * t.width
            w[:, 2] = t.obstacle_height + r + rng.uniform(-0.02, 0.07, 6)
            if k % 3 == 0:  # all on the top, near the height bound
                w[:, 0] = rng.uniform(t.goal_x, t.face_x + t.top_length, 6)
                w[:, 1] = rng.uniform(-0.45, 0.45, 6) * t.width
                w[:, 2] = t.obstacle_height + r + 0.05 * rng.choice([0.0, 1.0, 1.0 + 1e-12], 6)
            place(w)
            want = bool(
                np.all(w[:, 0] >= t.goal_x)
                and np.all(w[:, 2] - t.heights(w[:, 0], w[:, 1]) <= r + 0.05)
            )
            assert u.task.is_success((0.0, 0.0, 0.0)) == want
            seen.add(want)
    assert seen == {True, False}  # both outcomes exercised


def test_the_travel_pose_pays_the_end_stop_cost_for_the_ac_cylinders() -> None:
    """The documented quirk of ``reward_end_stop``: without reset noise both AC cylinders
    stand 0.82 mm short of full stroke, inside the 1 mm margin, so the zero action pays two
    cylinders' cost; ``end_stop_cost_weight=0`` removes it."""
    from swcf_env.task import END_STOP_MARGIN

    for weight, want in ((None, -0.2), (0.0, 0.0)):
        kw = {} if weight is None else {"end_stop_cost_weight": weight}
        env = gym.make("SWCF-v0", reset_noise_scale=0.0, **kw)
        try:
            env.reset(seed=0)
            p = env.unwrapped.physics
            short = p.stroke_max - np.array(p.cylinder_lengths_list())
            assert 0.0 < short[0] == short[1] < END_STOP_MARGIN
            assert (short[2:] > 0.02).all()  # DF and KL well inside their strokes
            _, _, _, _, info = env.step(np.zeros(6))
            assert info["reward_end_stop"] == pytest.approx(want, abs=1e-12)
        finally:
            env.close()
