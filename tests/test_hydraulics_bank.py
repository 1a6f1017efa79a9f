"""Time-domain cylinder bank: saturation, end stops, small-signal agreement, stability."""

from __future__ import annotations

import control
import numpy as np
import pytest
from table2 import AP, KCE, KQ, hand_wh, hand_xih

from swcf_env.hydraulics import (
    MECHANISM_ORDER,
    CylinderBank,
    StandaloneCylinders,
    electromagnet_tf,
    valve_cylinder_tf,
)
from swcf_env.params import ASSUMPTIONS, GEOMETRY

AP6 = np.array([AP[m] for m in MECHANISM_ORDER])
PS = ASSUMPTIONS.supply_pressure


def _run_small_signal(u: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    sim = StandaloneCylinders(dt, friction=False, end_stops=False, substeps=substeps)
    x0 = sim.x.copy()
    out = np.zeros((len(u), 6))
    for k in range(len(u) - 1):
        out[k + 1] = sim.step(np.full(6, u[k])) - x0
    return out


@pytest.mark.parametrize(("kind", "substeps"), [("step", 1), ("sine", 4), ("slow_sine", 1)])
def test_small_signal_agrees_with_transfer_functions(kind: str, substeps: int) -> None:
    dt = ASSUMPTIONS.timestep
    t = np.arange(0.0, 1.0 + dt / 2, dt)
    amp = 0.1  # V: spool 61 µm, far inside the 1 mm limit
    u = {
        "step": np.full_like(t, amp),
        "sine": amp * np.sin(30.0 * t),
        "slow_sine": amp * np.sin(8.0 * t),
    }[kind]
    x = _run_small_signal(u, dt, substeps)
    after = t > 0.4
    for j in (0, 2, 4):
        mech = MECHANISM_ORDER[j]
        ref = control.forced_response(electromagnet_tf() * valve_cylinder_tf(mech), t, u).outputs
        scale = np.max(np.abs(ref[after])) if kind == "step" else np.ptp(ref[after])
        err = np.max(np.abs(x[after, j] - ref[after]))
        assert err <= 0.02 * scale, (mech, err / scale)
        assert np.array_equal(x[:, j], x[:, j + 1])  # left == right


def test_saturations_hold_under_huge_command() -> None:
    # raise the voltage limit so that the current limit has to act
    a = ASSUMPTIONS.replace(voltage_limit=1000.0)
    bank = CylinderBank(1e-3, assumptions=a)
    u = np.array([1e6, -1e6, 1e6, -1e6, 1e6, -1e6])
    v = np.array([2.0, -2.0, -2.0, 2.0, 0.0, 0.0])  # m/s, some against the flow
    peak_i = peak_x = peak_p = 0.0
    for _ in range(2000):
        bank.step(u, v)
        peak_i = max(peak_i, float(np.max(np.abs(bank.current_a))))
        peak_x = max(peak_x, float(np.max(np.abs(bank.spool_m))))
        peak_p = max(peak_p, float(np.max(np.abs(bank.pressure_pa))))
    assert peak_i <= a.current_limit and peak_i == pytest.approx(a.current_limit)
    assert peak_x <= a.spool_limit and peak_x == pytest.approx(a.spool_limit)
    assert peak_p <= PS
    # default limits: the voltage clamp gives at most 10 V / 30 Ω
    bank = CylinderBank(1e-3)
    for _ in range(500):
        bank.step(u, np.zeros(6))
    assert np.max(np.abs(bank.current_a)) <= ASSUMPTIONS.voltage_limit / 30.0 + 1e-12


def test_no_load_velocity_and_load_flow_characteristic() -> None:
    """Full spool, no end stops: v = Kq x_lim sqrt(1 - F/(Ap Ps))/Ap - Kce F/Ap² (hand)."""
    fl = np.array([0.0, 20e3, 0.0, 5e3, 0.0, 40e3])  # N opposing extension
    sim = StandaloneCylinders(1e-3, friction=False, end_stops=False)
    for _ in range(2000):
        sim.step(np.full(6, 10.0), fl)
    p = fl / AP6
    xl = ASSUMPTIONS.spool_limit
    v_hand = KQ * xl * np.sqrt(1 - p / PS) / AP6 - KCE * p / AP6
    np.testing.assert_allclose(sim.v, v_hand, rtol=2e-3)
    np.testing.assert_allclose(sim.bank.pressure_pa, p, rtol=2e-3, atol=1.0)


def test_preset_pressure_holds_load_up_to_leakage() -> None:
    fl = np.array([8e3, 8e3, 2e3, 2e3, 15e3, 15e3])
    sim = StandaloneCylinders(1e-3, friction=False, end_stops=False)
    sim.reset(pressure_pa=sim.bank.holding_pressure(fl))
    x0 = sim.x.copy()
    for _ in range(1000):
        sim.step(np.zeros(6), fl)
    # leak-down: Ap v = -Kce p  ->  v = -Kce F / Ap²
    v_leak = -KCE * fl / AP6**2
    np.testing.assert_allclose(sim.v, v_leak, rtol=0.02)
    np.testing.assert_allclose(sim.x - x0, v_leak * 1.0, rtol=0.05)  # drift over 1 s
    np.testing.assert_allclose(sim.bank.pressure_pa * AP6, fl, rtol=1e-3)


def test_end_stops_no_penetration_under_full_command() -> None:
    sim = StandaloneCylinders(1e-3)
    lo = np.array([GEOMETRY.stroke_range(m)[0] for m in MECHANISM_ORDER])
    hi = np.array([GEOMETRY.stroke_range(m)[1] for m in MECHANISM_ORDER])
    u = np.array([10.0, -10.0] * 3)
    for _ in range(3000):
        x = sim.step(u, np.zeros(6))
        assert np.all(x <= hi) and np.all(x >= lo)
    np.testing.assert_array_equal(x[0::2], hi[0::2])
    np.testing.assert_array_equal(x[1::2], lo[1::2])
    assert np.all(sim.v == 0.0)
    # pushing into the stop builds pressure up to, not beyond, the supply pressure
    p = sim.bank.pressure_pa
    assert np.all(np.abs(p) <= PS) and np.all(np.abs(p) > 0.9 * PS)


def test_energy_does_not_grow_at_end_stop() -> None:
    """Valve shut, piston thrown at its upper stop: energy after impact ≤ before."""
    dt = 2e-5  # fine step so the integrator's energy error is << 1 %
    sim = StandaloneCylinders(dt, friction=False)
    hi = np.array([GEOMETRY.stroke_range(m)[1] for m in MECHANISM_ORDER])
    v0 = np.full(6, 0.2)
    sim.reset(position_m=hi - 1e-5, velocity_m_s=v0)
    e0 = sim.energy_j()
    hit = np.zeros(6, bool)
    e_max = np.zeros(6)
    for _ in range(5000):
        x = sim.step(np.zeros(6))
        assert np.all(x <= hi)
        hit |= x == hi
        e_max = np.maximum(e_max, sim.energy_j())
    assert hit.all()
    assert np.all(e_max <= e0 * 1.005)
    assert np.all(sim.energy_j() < e0)  # the inelastic stop removed kinetic energy


@pytest.mark.parametrize("dt", [1e-3, 2e-3])
def test_free_oscillation_has_the_physical_frequency_and_damping(dt: float) -> None:
    """Valve shut, no friction, pistons of Table 2's masses kicked at 10 mm/s: the oil
    column rings at ω_h = sqrt(4 β_e A_p²/(m V_t)) (within 0.5 %) and decays with
    ξ_h = (K_ce/A_p)·sqrt(m β_e/V_t) (within 5 % of ξ_h) at both offered physics steps — a
    backward-Euler oil spring would add ≈ ω_h·dt/2 = 0.45 (AC at 1 ms)."""
    sim = StandaloneCylinders(dt, friction=False, end_stops=False)
    sim.reset(velocity_m_s=np.full(6, 0.01))
    n = int(round(0.6 / dt))
    v = np.zeros((n, 6))
    for k in range(n):
        sim.step(np.zeros(6))
        v[k] = sim.v
    for j in (0, 2, 4):
        mech = MECHANISM_ORDER[j]
        wh, zh = hand_wh(mech), hand_xih(mech)
        # Prony: a sampled damped mode obeys v[k+1] = c1 v[k] + c2 v[k-1] exactly
        x = v[:, j]
        c1, c2 = np.linalg.lstsq(np.column_stack([x[1:-1], x[:-2]]), x[2:], rcond=None)[0]
        pole = np.log(complex(np.roots([1.0, -c1, -c2])[0])) / dt
        w_fit, z_fit = abs(pole), -pole.real / abs(pole)
        assert w_fit == pytest.approx(wh, rel=5e-3), (mech, dt, w_fit, wh)
        assert z_fit == pytest.approx(zh, rel=0.05), (mech, dt, z_fit, zh)


def test_bounded_long_run_with_friction_and_random_commands() -> None:
    rng = np.random.default_rng(0)
    sim = StandaloneCylinders(ASSUMPTIONS.timestep)
    lo = np.array([GEOMETRY.stroke_range(m)[0] for m in MECHANISM_ORDER])
    hi = np.array([GEOMETRY.stroke_range(m)[1] for m in MECHANISM_ORDER])
    u = np.zeros(6)
    for k in range(20000):
        if k % 200 == 0:
            u = rng.uniform(-10, 10, 6)
        x = sim.step(u, 1e3 * np.sin(k * 1e-3))
        assert np.all(np.isfinite(x))
    assert np.all(x >= lo) and np.all(x <= hi)
    assert np.all(np.abs(sim.v) < 2.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_inputs_raise(bad: float) -> None:
    bank = CylinderBank(1e-3)
    good = np.zeros(6)
    worse = good.copy()
    worse[3] = bad
    with pytest.raises(ValueError, match="voltage_v"):
        bank.step(worse, good)
    with pytest.raises(ValueError, match="piston_velocity_m_s"):
        bank.step(good, worse)
    with pytest.raises(ValueError, match="pressure_pa"):
        bank.reset(worse)
    with pytest.raises(ValueError, match="voltage_v"):
        bank.step(np.zeros(5), good)
    with pytest.raises(ValueError, match="model_mass_kg"):
        CylinderBank(1e-3, model_mass_kg=np.full(6, -1.0))
    # a state left untouched by the rejected calls
    assert np.all(bank.pressure_pa == 0.0)


def test_large_finite_inputs_are_not_rejected() -> None:
    bank = CylinderBank(1e-3)
    f = bank.step(np.full(6, 1e308), np.zeros(6))  # sum overflows; values are finite
    assert np.all(np.isfinite(f))
    with pytest.raises(ValueError):
        CylinderBank(0.0)
