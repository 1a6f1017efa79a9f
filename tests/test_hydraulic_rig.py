"""The hydraulic chain in the loop against its references (issue #14).

* The rig (one MuJoCo slider of Table 2's mass per cylinder, the env's coupling code):
  its identified velocity-per-volt response is G1·G2·s of Table 2, ZOH-discretised —
  resonance within 0.5 % of ω_h, damping within 5 % of ξ_h, magnitude within 0.3 dB and
  phase within 2° over 0.1–2 ω_h — at 1 ms and at the 2 ms option (the issue asks 3 %,
  ±0.01, 1 dB and 5°).
* The loop's ingredients in place: the reflected mass equals a unit-force experiment,
  the lever arm equals the tendon Jacobian.
* Volume balance of a held cylinder: A_p·Δx + V_t/(4β_e)·Δp = −K_ce·∫p dt.
* The in-loop stroke step equals the Table 2 servo TF with the in-place mass and lever arm.
"""

from __future__ import annotations

import dataclasses
import math

import control
import mujoco
import numpy as np
import pytest
from table2 import AP, BETA, KCE, MASS, VT, hand_wh, hand_xih

from swcf_env import kinematics as kin
from swcf_env.coupling import tendon_jacobian
from swcf_env.hydraulics import transfer as T  # noqa: N812
from swcf_env.params import HYDRAULICS
from swcf_env.physics import CYLINDER_MECHANISMS, ChassisPhysics
from swcf_env.rig import rig_figures
from swcf_env.terrain import FlatTerrain


@pytest.fixture(scope="module", params=[None, 0.002], ids=["1ms", "2ms"])
def rig(request: pytest.FixtureRequest) -> dict:
    return rig_figures(request.param)


@pytest.mark.parametrize("mech", ["AC", "DF", "KL"])
def test_rig_response_is_table2_transfer_function(rig: dict, mech: str) -> None:
    f = rig[mech]
    wh, zh = hand_wh(mech), hand_xih(mech)
    # the acceptance bounds are 3 %, ±0.01, 1 dB and 5°; ξ_h is only 0.0095-0.044,
    # so the damping is held to 5 % of itself and the rest to a fifth of those bounds
    assert f["omega_peak_rad_s"] == pytest.approx(wh, rel=5e-3)
    assert f["zeta_identified"] == pytest.approx(zh, rel=0.05)
    assert f["max_mag_err_db"] <= 0.3
    assert f["max_phase_err_deg"] <= 2.0
    assert f["band_top_rad_s"] >= min(2.0 * wh, 0.9 * math.pi / 0.002)


@pytest.fixture(scope="module")
def standing() -> ChassisPhysics:
    p = ChassisPhysics(FlatTerrain(), frame_skip=20)
    p.reset()
    return p


def test_reflected_mass_is_the_unit_force_response(standing: ChassisPhysics) -> None:
    """A unit force along one cylinder (gravity, contacts and other forces off) accelerates
    it at 1/m: m from ``mj_forward``'s qacc equals the J M⁻¹ Jᵀ figure."""
    p = standing
    m = p.model
    d = mujoco.MjData(m)
    p.handles.set_initial_pose(m, d)
    saved = m.opt.disableflags
    off = mujoco.mjtDisableBit
    m.opt.disableflags = saved | int(off.mjDSBL_GRAVITY) | int(off.mjDSBL_CONTACT)
    try:
        mujoco.mj_forward(m, d)
        jac = tendon_jacobian(m, d, p.handles.cyl_tendon_ids)
        base = d.qacc.copy()  # whatever else acts (nothing moves: no velocity forces)
        for k in range(6):
            d.qfrc_applied[:] = jac[k]  # 1 N along cylinder k
            mujoco.mj_forward(m, d)
            accel = float(jac[k] @ (d.qacc - base))
            assert 1.0 / accel == pytest.approx(p.reflected_mass_kg[k], rel=1e-6)
        d.qfrc_applied[:] = 0.0
    finally:
        m.opt.disableflags = saved
    assert p.reflected_mass_kg[0] > 2.5 * MASS["AC"]  # the chassis is heavier than Table 2


def test_lever_arm_is_the_tendon_jacobian(standing: ChassisPhysics) -> None:
    """dθ/dL of the cosine law equals 1/(∂L/∂θ) of the MuJoCo tendon on its hinge."""
    p = standing
    mujoco.mj_forward(p.model, p.data)
    jac = tendon_jacobian(p.model, p.data, p.handles.cyl_tendon_ids)
    dof = [int(p.model.jnt_dofadr[p.model.jnt_qposadr.tolist().index(a)]) for a in p._leg_qpos]
    for k, mech in enumerate(CYLINDER_MECHANISMS):
        arm = float(kin.cylinder_lever_arm(mech, p.cylinder_lengths()[k]))
        assert 1.0 / jac[k, dof[k]] == pytest.approx(arm, rel=1e-6)


def test_held_cylinders_balance_oil_volume() -> None:
    """Valves at 0 V, wheels still, spool settled: each cylinder's volume change and oil
    compression add up to the leak flow K_ce·p integrated over 0.5 s (within 5 % of the
    leak volume).  A model without leakage would creep only by the compression term."""
    p = ChassisPhysics(FlatTerrain(), frame_skip=20)
    p.reset()
    p.wheel_speed_cmd[:] = 0.0
    p.voltage[:] = 0.0
    p.advance(100, "valve")  # spool decays to ~0 (ω_m = 145 rad/s)
    area = np.array([AP[m] for m in CYLINDER_MECHANISMS])
    vt = np.array([VT[m] for m in CYLINDER_MECHANISMS])
    x0, p0 = p.cylinder_lengths(), p.bank.pressure_pa
    leak = np.zeros(6)
    prev = p0
    for _ in range(500):
        p.advance(1, "valve")
        now = p.bank.pressure_pa
        leak += KCE * 0.5 * (prev + now) * 1e-3  # m³
        prev = now
    dx = p.cylinder_lengths() - x0
    compression = vt / (4 * BETA) * (p.bank.pressure_pa - p0)
    balance = area * dx + compression + leak
    assert np.all(np.abs(leak) > 1e-8)  # a real leak: ≥ 10 mm³ in 0.5 s
    assert np.all(np.abs(balance) <= 0.05 * np.abs(leak)), (balance, leak)


@pytest.mark.parametrize(("mech", "cols", "tol"), [("KL", [4, 5], 0.05), ("AC", [0, 1], 0.15)])
def test_in_loop_stroke_step_follows_the_servo_tf(mech: str, cols: list, tol: float) -> None:
    """A 5 mrad stroke-target step on the standing chassis: the mean leg angle follows the
    unit step of K_e·G1·G2·k closed loop with the mass reflected in place and the local
    lever arm, within ``tol`` of the step over 0.3 s (KL 5 %; AC 15 %: it carries the
    front, and under that load the leak leaves a 5 % steady error of the P servo)."""
    p = ChassisPhysics(FlatTerrain(), frame_skip=20)
    p.reset()
    p.wheel_speed_cmd[:] = 0.0
    th0 = p.leg_angles()[cols].mean()
    step = 0.005
    p.target_angle[cols] += step
    y = []
    for _ in range(300):
        p.advance(1, "stroke")
        y.append((p.leg_angles()[cols].mean() - th0) / step)
    t = 1e-3 * np.arange(1, 301)
    arm = abs(float(kin.cylinder_lever_arm(mech, p.cylinder_lengths()[cols[0]])))
    params = dataclasses.replace(
        HYDRAULICS,
        load_mass={**HYDRAULICS.load_mass, mech: float(p.reflected_mass_kg[cols[0]])},
        leg_gain={**HYDRAULICS.leg_gain, mech: arm},
    )
    cl = control.feedback(T.amplifier_gain(mech) * T.plant_tf(mech, params), 1)
    ref = np.asarray(control.step_response(cl, T=t).outputs).ravel()
    assert np.abs(np.array(y) - ref).max() <= tol
