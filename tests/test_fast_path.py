"""The two drivers of the hydraulic loop give one trajectory; the 2 ms timestep holds.

* ``ChassisPhysics(backend="python")`` runs :func:`hydraulic_substep` as Python between
  ``mj_step1`` and ``mj_step2``; ``"numba"`` the same function compiled into MuJoCo's
  control callback.  Over a few hundred steps of random commands they agree to 1e-9
  (bitwise on one machine: same float operations, no fast-math).
* Stability at every offered timestep: a held pose comes to rest, 2000 steps of bang-bang
  valve commands stay finite.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import swcf_env  # noqa: F401
from swcf_env import kinematics as kin
from swcf_env.coupling import compiled_callback
from swcf_env.params import ASSUMPTIONS
from swcf_env.physics import CYLINDER_MECHANISMS, ChassisPhysics, check_timestep
from swcf_env.terrain import StepTerrain

TERRAIN = StepTerrain(obstacle_height=0.3)
HAS_NUMBA = compiled_callback() is not None


@pytest.fixture(scope="module")
def physics() -> dict[str, ChassisPhysics]:
    """One physics per driver on the same terrain (models built once)."""
    out = {"python": ChassisPhysics(TERRAIN, frame_skip=20, backend="python")}
    if HAS_NUMBA:
        out["numba"] = ChassisPhysics(TERRAIN, frame_skip=20, backend="numba")
    return out


def _run(p: ChassisPhysics, mode: str, seed: int, calls: int = 15, n: int = 20) -> dict:
    """Reset, then ``calls`` × ``n`` steps of random commands (a stuck valve from the
    middle on); the end state."""
    p.reset(settle_s=0.05)
    rng = np.random.default_rng(seed)
    for c in range(calls):
        if mode == "stroke":
            p.target_angle[:] = np.clip(
                p.target_angle + rng.uniform(-0.08, 0.08, 6), p.angle_min, p.angle_max
            )
        else:
            p.voltage[:] = rng.uniform(-1.0, 1.0, 6) * p.voltage_limit
        p.wheel_speed_cmd[:] = rng.uniform(0.0, 6.0, 6)
        if c == calls // 2:
            p.set_valve_override(np.array([np.nan, 3.0, np.nan, np.nan, -2.0, np.nan]))
        p.advance(n, mode)
    p.set_valve_override(None)
    d = p.data
    return {
        "qpos": d.qpos.copy(),
        "qvel": d.qvel.copy(),
        "ctrl": d.ctrl.copy(),
        "state": p.bank.state_array(),
        "wheel_force": p.wheel_normal_forces(),
    }


@pytest.mark.skipif(not HAS_NUMBA, reason="the .[dev] install has numba; SWCF_NUMBA=0 runs")
@pytest.mark.parametrize("mode", ["stroke", "valve"])
def test_numba_callback_matches_the_python_driver(physics: dict, mode: str) -> None:
    """300 steps of random commands: the compiled callback and the Python driver of the
    same function give the same trajectory to 1e-9 relative."""
    assert physics["numba"].active_backend == "numba"
    assert physics["python"].active_backend == "python"
    ref = _run(physics["python"], mode, seed=2)
    fast = _run(physics["numba"], mode, seed=2)
    for k, v in ref.items():
        scale = max(1.0, float(np.abs(v).max()))
        np.testing.assert_allclose(fast[k], v, rtol=0, atol=1e-9 * scale, err_msg=k)


def test_python_driver_runs_without_numba(monkeypatch: pytest.MonkeyPatch) -> None:
    """``backend="auto"`` without the compiled callback falls back to the Python driver
    and gives its trajectory (bit for bit: it is the same code)."""
    import swcf_env.coupling as coupling

    monkeypatch.setattr(coupling, "_COMPILED", False)
    auto = ChassisPhysics(TERRAIN, frame_skip=20, backend="auto")
    assert auto.active_backend == "python"
    ref = ChassisPhysics(TERRAIN, frame_skip=20, backend="python")
    a, b = _run(auto, "valve", seed=3, calls=4), _run(ref, "valve", seed=3, calls=4)
    for k, v in b.items():
        np.testing.assert_array_equal(a[k], v, err_msg=k)
    with pytest.raises(RuntimeError, match="needs numba"):
        ChassisPhysics(TERRAIN, frame_skip=20, backend="numba").advance(1, "valve")


def test_lengths_to_angles_is_the_cosine_law(physics: dict) -> None:
    """The vectorised target conversion equals kinematics.cylinder_to_angle(clip=True)."""
    p = physics["python"]
    rng = np.random.default_rng(4)
    for _ in range(20):
        x = rng.uniform(p.stroke_min - 0.02, p.stroke_max + 0.02)
        want = [
            float(kin.cylinder_to_angle(m, xi, clip=True))
            for m, xi in zip(CYLINDER_MECHANISMS, x, strict=True)
        ]
        np.testing.assert_allclose(p.lengths_to_angles(x), want, rtol=0, atol=1e-12)


def test_physics_timestep_option_validates_and_keeps_dt() -> None:
    """physics_timestep: [0.1, 2] ms, divides the control period; frame_skip adapts."""
    env = gym.make("SWCF-v0", physics_timestep=0.002)
    u = env.unwrapped
    assert u.model.opt.timestep == 0.002 and u.frame_skip == 10
    assert u.dt == pytest.approx(ASSUMPTIONS.control_period)
    env.close()
    for bad in (0.003, 0.004, 0.005, 0.0, -0.001, 1e-9):
        with pytest.raises(ValueError):
            gym.make("SWCF-v0", physics_timestep=bad)
    with pytest.raises(TypeError):
        check_timestep("2ms")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        ChassisPhysics(TERRAIN, frame_skip=20, backend="fortran")


def _hold(physics_timestep: float | None) -> tuple[float, float, float]:
    """Zero stroke action, wheels stopped, 2 s: (max leg-angle drift rad, base-height drift
    m, kinetic energy at the end J)."""
    import mujoco

    env = gym.make(
        "SWCF-v0",
        physics_timestep=physics_timestep,
        reset_noise_scale=0.0,
        reset_position_noise=0.0,
    )
    u = env.unwrapped
    env.reset(seed=0)
    u.physics.wheel_speed_cmd[:] = 0.0
    angles0 = u.physics.leg_angles()
    z0 = u.physics.base_position()[2]
    for _ in range(100):
        u.physics.wheel_speed_cmd[:] = 0.0
        env.step(np.zeros(6, dtype=np.float32))
    m, d = u.model, u.data
    mv = np.zeros(m.nv)
    mujoco.mj_mulM(m, d, mv, d.qvel)
    ke = 0.5 * float(d.qvel @ mv)
    out = (
        float(np.abs(u.physics.leg_angles() - angles0).max()),
        abs(float(u.physics.base_position()[2] - z0)),
        ke,
    )
    env.close()
    return out


@pytest.mark.parametrize("timestep", [None, 0.002])
def test_held_pose_comes_to_rest_at_each_offered_timestep(timestep: float | None) -> None:
    """A held pose at 1 ms and at the 2 ms option stays still (test_env's bound: 0.2° and
    2 mm over 2 s) and ends at rest."""
    drift, dz, ke = _hold(timestep)
    assert drift < np.radians(0.2), (timestep, np.degrees(drift))
    assert dz < 0.002, (timestep, dz)
    # J: at rest (elliptic friction cones: measured 6e-17 J at 1 ms, 3e-17 J at 2 ms;
    # with pyramidal cones the soft tyres rang on: 0.012 J and 0.09 J)
    assert ke < 1e-6, (timestep, ke)


@pytest.mark.parametrize("timestep", [None, 0.002])
def test_standing_chassis_wheel_loads_are_steady(timestep: float | None) -> None:
    """Valves shut, wheels stopped, after 1 s on flat ground: every wheel's normal force is
    constant to 0.1 % from step to step and the six carry the weight (1 %).  (Pyramidal
    cones with the soft tyre solref chattered here: 15–65 % load ripple.)"""
    from swcf_env.contact import chassis_mass

    p = ChassisPhysics(TERRAIN, frame_skip=20, timestep=timestep)
    p.reset()
    p.wheel_speed_cmd[:] = 0.0
    p.voltage[:] = 0.0
    n = int(round(1.0 / p.model.opt.timestep))
    p.advance(n, "valve")
    forces = []
    for _ in range(n // 2):
        p.advance(1, "valve")
        forces.append(p.wheel_normal_forces_now())
    f = np.array(forces)
    assert np.all(f.std(axis=0) < 1e-3 * f.mean(axis=0)), f.std(axis=0) / f.mean(axis=0)
    assert f.sum(axis=1).mean() == pytest.approx(chassis_mass() * 9.81, rel=0.01)


@pytest.mark.parametrize("timestep", [None, 0.002])
def test_bang_bang_valve_commands_stay_finite(timestep: float | None) -> None:
    """2000 physics steps of full ±10 V valve commands switching every control step
    (random signs, wheels driving): the state stays finite and the pressures inside ±P_s."""
    p = ChassisPhysics(TERRAIN, frame_skip=20, timestep=timestep)
    p.reset()
    rng = np.random.default_rng(7)
    n = int(round(0.02 / p.model.opt.timestep))
    ps = p.bank.supply_pressure_pa
    for _ in range(2000 // n):
        p.voltage[:] = rng.choice([-1.0, 1.0], 6) * p.voltage_limit
        p.advance(n, "valve")  # raises PhysicsDivergedError on a non-finite state
        assert np.all(np.abs(p.bank.pressure_pa) <= ps)
    assert np.isfinite(p.data.qvel).all() and np.abs(p.data.qvel).max() < 100.0


def _valve_step_response(timestep: float | None, seconds: float = 0.6) -> np.ndarray:
    """Cylinder-length changes (m) every 20 ms after a 0.5 V valve step on both AC
    cylinders from the settled pose (the other valves at 0 V)."""
    p = ChassisPhysics(TERRAIN, frame_skip=20, timestep=timestep)
    p.reset()
    start = p.cylinder_lengths()
    p.voltage[:] = 0.0
    p.voltage[:2] = 0.5
    n = int(round(0.02 / p.model.opt.timestep))
    out = []
    for _ in range(int(round(seconds / 0.02))):
        p.advance(n, "valve")
        out.append(p.cylinder_lengths() - start)
    return np.asarray(out)


def test_small_valve_step_in_the_loop_at_2ms_follows_1ms() -> None:
    """The in-loop small-signal response at 2 ms: 0.5 V on the AC valves extends them
    ≈ 5.8 mm in 0.6 s against the chassis' weight; at 2 ms the driven AC cylinders stay
    within 10 % of that excursion of the 1 ms run (measured 7.2 %; 3.6 % on the earlier
    rigid contacts), the others, moved by the legs' coupling through the compliant
    tyres, within 25 % (measured 18.4 %; 7.5 % rigid)."""
    ref, fast = _valve_step_response(None), _valve_step_response(0.002)
    excursion = float(np.abs(ref[:, :2]).max())
    assert excursion > 0.004  # the valves moved the cylinders
    assert np.abs(fast[:, :2] - ref[:, :2]).max() <= 0.10 * excursion
    assert np.abs(fast - ref).max() <= 0.25 * excursion


def test_cached_reset_is_bitwise_the_simulated_one() -> None:
    """The second reset copies the cached settled state: same observation and the same
    trajectory after it as a freshly simulated reset; a changed model re-simulates."""
    env = gym.make("SWCF-v0")
    u = env.unwrapped
    actions = np.random.default_rng(5).uniform(-1, 1, (10, 6)).astype(np.float32)

    def episode() -> list[np.ndarray]:
        obs, _ = env.reset(seed=0)
        out = [obs]
        for a in actions:
            out.append(env.step(a)[0])
        return out

    u.physics._reset_cache = None
    fresh = episode()
    assert u.physics._reset_cache is not None
    cached = episode()
    for a, b in zip(fresh, cached, strict=True):
        np.testing.assert_array_equal(a, b)
    key = u.physics._reset_key(0.3)
    u.model.body_mass[1] *= 1.01  # e.g. domain randomisation
    assert u.physics._reset_key(0.3) != key
    u.model.body_mass[1] /= 1.01
    assert u.physics._reset_key(0.3) == key
    u.model.opt.impratio *= 2.0  # a solver option changed in place
    assert u.physics._reset_key(0.3) != key
    u.model.opt.impratio /= 2.0
    env.close()
