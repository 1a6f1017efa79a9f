"""Transfer functions of the electro-hydraulic chain against hand formulas from Table 2."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.optimize import brentq
from table2 import AP, KQ, hand_wh, hand_xih

from swcf_env.hydraulics import linear
from swcf_env.hydraulics import transfer as T  # noqa: N812
from swcf_env.hydraulics.report import PRINTED_MARGINS, PRINTED_OPEN_LOOP
from swcf_env.params import HYDRAULICS

# Table 2, typed from the paper (independent of swcf_env.params); the cylinder's in table2
M_ARM, KI, KY, KS, R, L, XI_M = 0.5, 192.5, 570.0, 1.0e4, 30.0, 6.6e-2, 0.69
K_LEG = {"AC": 4.50, "DF": 3.77, "KL": 4.77}
GM_TARGET = {"AC": 10.0, "DF": 6.22, "KL": 10.0}
PM_PRINTED = {"AC": 58.3, "DF": 56.7, "KL": 58.5}
MECHS = ("AC", "DF", "KL")


def hand_wm() -> float:
    return math.sqrt((KS + KY) / M_ARM)


def hand_plant(m: str, w: np.ndarray) -> np.ndarray:
    """θ/U (Ke = 1) at s = jw, written from eqs. 34, 39, 40–42."""
    s = 1j * w
    wm, wh, zh = hand_wm(), hand_wh(m), hand_xih(m)
    g1 = 1 / (L * s + R) * (KI / (KS + KY)) / (s**2 / wm**2 + 2 * XI_M / wm * s + 1)
    g2 = (KQ / AP[m]) / (s * (s**2 / wh**2 + 2 * zh / wh * s + 1))
    return g1 * g2 * K_LEG[m]


def hand_ke(m: str) -> float:
    """Ke from eq. 47 with the phase crossover found by root search on the hand plant."""
    # the phase of the plant runs from -90° down; find -180° between 10 and 1000 rad/s
    grid = np.logspace(1, 3, 2000)
    ph = np.unwrap(np.angle(hand_plant(m, grid)))
    k = int(np.argmax(ph < -math.pi))
    w180 = brentq(lambda w: np.interp(w, grid, ph) + math.pi, grid[k - 1], grid[k])
    gm1_db = -20 * math.log10(abs(hand_plant(m, np.array([w180]))[0]))
    return 10 ** ((gm1_db - GM_TARGET[m]) / 20)


def test_omega_m_matches_eq35() -> None:
    assert T.omega_m() == pytest.approx(hand_wm(), rel=1e-12)
    assert T.omega_m() == pytest.approx(145.396, abs=1e-3)


@pytest.mark.parametrize("m", MECHS)
def test_omega_h_xi_h_match_definitions(m: str) -> None:
    assert T.omega_h(m) == pytest.approx(hand_wh(m), rel=1e-12)
    assert T.xi_h(m) == pytest.approx(hand_xih(m), rel=1e-12)
    # the hydraulic mode is much faster than the electromagnet and lightly damped
    assert T.omega_h(m) > T.omega_m() and T.xi_h(m) < 0.05


@pytest.mark.parametrize("m", MECHS)
def test_frequency_response_equals_hand_formula(m: str) -> None:
    w = np.logspace(-1, 4, 50)
    ours = control.frequency_response(T.plant_tf(m), w).complex.ravel()
    np.testing.assert_allclose(ours, hand_plant(m, w), rtol=1e-9)
    g1 = control.frequency_response(T.electromagnet_tf(), w).complex.ravel()
    assert T.electromagnet_tf().dcgain() == pytest.approx(KI / ((KS + KY) * R), rel=1e-12)
    assert abs(g1[0]) == pytest.approx(KI / ((KS + KY) * R), rel=1e-3)  # at w = 0.1 rad/s


@pytest.mark.parametrize("m", MECHS)
def test_amplifier_gain_inverts_margin(m: str) -> None:
    assert T.amplifier_gain(m) == pytest.approx(hand_ke(m), rel=2e-3)
    gm, pm, _, _ = T.loop_margins(T.open_loop_tf(m))
    assert gm == pytest.approx(GM_TARGET[m], abs=0.02)
    # eq. 46 with our Ke, and the phase margin the paper prints, within 1 deg
    assert gm >= 6.0 and 30.0 <= pm <= 60.0
    assert abs(pm - PM_PRINTED[m]) < 1.0


@pytest.mark.parametrize("m", MECHS)
def test_numpy_gain_margin_is_python_controls(m: str) -> None:
    """The env's K_e comes from linear.gain_margin (no python-control on the env's import
    path): the same margin and phase crossover as control.margin, for the K_e = 1 plant,
    the P servo, the PID loops, and a conditionally stable loop that crosses -180 deg
    twice (at two gains: either crossing is the one closest to 0 dB)."""
    loops = [T.plant_tf(m), T.open_loop_tf(m), T.pid_loop(m) * T.plant_tf(m)]
    loops.append(T.pid_loop(m, "retuned") * T.plant_tf(m))
    twice = np.polymul([1.0, 0.0, 0.0, 0.0], np.polymul([1 / 50, 1.0], [1 / 50, 1.0]))
    loops += [control.tf([k, 2 * k, k], twice) for k in (100.0, 3.0)]
    for loop in loops:
        gm_db, _, w_gm, _ = T.loop_margins(loop)
        num, den = (np.asarray(x[0][0], float) for x in control.tfdata(loop))
        ours_db, ours_w = linear.gain_margin(num, den)
        assert ours_db == pytest.approx(gm_db, rel=1e-9, abs=1e-9)
        assert ours_w == pytest.approx(w_gm, rel=1e-9)
    # one L(jw) that never reaches -180 deg: no margin to take
    gm_db, w_gm = linear.gain_margin(np.array([1.0]), np.array([1.0, 1.0]))
    assert math.isinf(gm_db) and math.isnan(w_gm)


@pytest.mark.parametrize("m", MECHS)
def test_normalised_denominator_matches_printed_eq48_50(m: str) -> None:
    num, den = PRINTED_OPEN_LOOP[m]
    printed = np.array(den) / den[-2]  # s^6 ... s^1, s^0 = 0
    # our denominator written by hand: s (tau s + 1)(s²/wm² + 2ξm s/wm + 1)(s²/wh² + ...)
    wm, wh, zh = hand_wm(), hand_wh(m), hand_xih(m)
    ours = np.polymul(
        np.polymul([L / R, 1.0], [1 / wm**2, 2 * XI_M / wm, 1.0]),
        np.polymul([1 / wh**2, 2 * zh / wh, 1.0], [1.0, 0.0]),
    )
    np.testing.assert_allclose(ours[:4], printed[:4], rtol=0.03)  # s^6..s^3
    # and the library TF has the same normalised denominator
    n_lib, d_lib = control.tfdata(T.open_loop_tf(m))
    d_lib = np.asarray(d_lib[0][0], dtype=float)
    np.testing.assert_allclose(d_lib / d_lib[-2], ours, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("m", MECHS)
def test_printed_gain_implies_similar_ke(m: str) -> None:
    num, den = PRINTED_OPEN_LOOP[m]
    k_printed = num[-1] / den[-2]  # velocity constant, 1/s
    k_hand = KI / ((KS + KY) * R) * KQ / AP[m] * K_LEG[m]  # per unit Ke
    assert k_printed / k_hand == pytest.approx(T.amplifier_gain(m), rel=0.03)
    assert PRINTED_MARGINS[m][0] == GM_TARGET[m]


def _hand_closed_loop_poles(m: str, kp: float, ki: float, kd: float, n: float) -> np.ndarray:
    """Roots of 1 + C·G = 0 from hand-built polynomials (numpy only)."""
    wm, wh, zh = hand_wm(), hand_wh(m), hand_xih(m)
    gnum = np.array([KI / (KS + KY) * KQ / AP[m] * K_LEG[m]])
    gden = np.polymul(
        np.polymul([L, R], [1 / wm**2, 2 * XI_M / wm, 1.0]),
        np.polymul([1 / wh**2, 2 * zh / wh, 1.0], [1.0, 0.0]),
    )
    tf_ = kd / (kp * n)
    # C = (kp s (tf s+1) + ki (tf s+1) + kd s²) / (s (tf s + 1))
    cnum = np.polyadd(
        np.polyadd(np.polymul([kp, 0], [tf_, 1]), np.polymul([ki], [tf_, 1])), [kd, 0, 0]
    )
    cden = np.polymul([1.0, 0.0], [tf_, 1.0])
    char = np.polyadd(np.polymul(cden, gden), np.polymul(cnum, gnum))
    return np.roots(char)


@pytest.mark.parametrize("m", MECHS)
def test_paper_pid_closed_loop_stable_in_adopted_convention(m: str) -> None:
    conv = T.pid_convention(m)
    assert conv.error_unit == "rad" and conv.replaces_ke
    poles = _hand_closed_loop_poles(m, conv.kp, conv.ki, conv.kd, conv.derivative_filter_n)
    assert np.all(poles.real < 0)
    fig = T.closed_loop_figures(m)
    assert fig["stable"] == 1.0
    assert 0.005 < fig["rise_time_s"] < 0.5 and fig["settling_time_s"] < 1.0
    # the other readings of Table 3 are unstable: gains too high by Ke or 57.3
    survey = T.convention_survey(m)
    assert survey["rad_replaces_ke"]["stable"] == 1.0
    for other in ("deg_replaces_ke", "rad_series_ke", "deg_series_ke"):
        assert survey[other]["stable"] == 0.0
        kscale = (180 / math.pi if other.startswith("deg") else 1.0) * (
            T.amplifier_gain(m) if "series" in other else 1.0
        )
        p = _hand_closed_loop_poles(
            m, conv.kp * kscale, conv.ki * kscale, conv.kd * kscale, conv.derivative_filter_n
        )
        assert np.max(p.real) > 0


def test_pid_step_response_against_scipy() -> None:
    from scipy import signal

    m = "AC"
    conv = T.pid_convention(m)
    poles = _hand_closed_loop_poles(m, conv.kp, conv.ki, conv.kd, conv.derivative_filter_n)
    assert poles.size == 8
    cl = control.feedback(T.pid_loop(m) * T.plant_tf(m), 1)
    num, den = control.tfdata(cl)
    t = np.linspace(0, 1.0, 5001)
    _, y = signal.step((np.asarray(num[0][0], float), np.asarray(den[0][0], float)), T=t)
    ti = t[np.argmax(y >= 0.9)] - t[np.argmax(y >= 0.1)]
    assert ti == pytest.approx(T.closed_loop_figures(m)["rise_time_s"], abs=2e-3)


@pytest.mark.parametrize("m", MECHS)
def test_digital_pid_at_physics_rate_is_stable(m: str) -> None:
    assert T.closed_loop_figures(m, period_s=1e-3)["stable"] == 1.0
    assert T.closed_loop_figures(m, gains="retuned", period_s=1e-3)["stable"] == 1.0


def test_retuned_meets_eq46_paper_does_not_for_df() -> None:
    paper = T.closed_loop_figures("DF")
    assert paper["gain_margin_db"] < 6.0  # Table 3 Kp 10.39 > Ke 6.26
    for m in MECHS:
        fig = T.closed_loop_figures(m, gains="retuned")
        assert fig["gain_margin_db"] >= 6.0 and 30.0 <= fig["phase_margin_deg"] <= 62.0


def test_capped_gains_lower_only_df_to_ke() -> None:
    """``gains="capped"``: Kp = min(Table 3 Kp, K_e) with Table 3's Ki/Kp and Kd/Kp; only
    DF's Table 3 Kp (10.39 V/rad) is above its K_e, and the capped DF loop then meets eq. 46
    (GM ≥ 6 dB) where Table 3's does not."""
    for m in MECHS:
        kp, ki, kd = HYDRAULICS.pid_gains[m]
        ke = T.amplifier_gain(m)
        ckp, cki, ckd = T.pid_gains(m, "capped")
        if m == "DF":
            assert kp > ke and ckp == pytest.approx(ke, rel=1e-12)
        else:
            assert (ckp, cki, ckd) == (kp, ki, kd)
        assert cki / ckp == pytest.approx(ki / kp, rel=1e-12)
        assert ckd / ckp == pytest.approx(kd / kp, rel=1e-12)
    assert T.closed_loop_figures("DF", gains="capped")["gain_margin_db"] >= 6.0
    with pytest.raises(ValueError, match="capped"):
        T.pid_gains("DF", "tuned")


def test_discrete_pid_law_is_its_transfer_function_and_saturates() -> None:
    """The one digital PID law: from rest and unsaturated, its outputs over a random error
    sequence are the discrete TF's forced response; the hand recurrence (typed here) gives
    the same numbers; saturation clips at ±voltage_limit and freezes the integral."""
    ts = 0.01
    conv = [T.PIDConvention(kp=2.0, ki=0.5, kd=0.1, voltage_limit=1e9)]
    pid = T.DiscretePID(conv, ts)
    e = np.random.default_rng(0).normal(size=200)
    u = np.array([pid.step(np.array([x]))[0] for x in e])
    tf_out = control.forced_response(pid.transfer_function(0), U=e).outputs
    np.testing.assert_allclose(u, np.asarray(tf_out).ravel(), rtol=1e-9, atol=1e-12)
    # hand recurrence: I_k = I + Ts e, D_k = (Tf D + Kd (e - e_prev))/(Tf + Ts)
    tf_ = 0.1 / (2.0 * 10.0)
    i_acc = d_acc = prev = 0.0
    for k, x in enumerate(e[:20]):
        d_acc = (tf_ * d_acc + 0.1 * (x - prev)) / (tf_ + ts)
        i_acc += ts * x
        prev = x
        assert u[k] == pytest.approx(2.0 * x + 0.5 * i_acc + d_acc, rel=1e-12)
    sat = T.DiscretePID([T.PIDConvention(kp=2.0, ki=0.5, kd=0.0, voltage_limit=10.0)], ts)
    assert sat.step(np.array([100.0]))[0] == 10.0 and sat.integral[0] == 0.0
    deg = T.DiscretePID([T.PIDConvention(kp=1.0, ki=0.0, kd=0.0, error_unit="deg")], ts)
    assert deg.step(np.array([0.01]))[0] == pytest.approx(0.01 * 180 / math.pi)
    with pytest.raises(ValueError, match="period_s"):
        T.DiscretePID(conv, 0.0)
    with pytest.raises(ValueError):
        T.pid_gains("AC", "nonsense")
    with pytest.raises(ValueError):
        T.omega_h("XX")


def test_pid_policy_runs_the_analysed_law() -> None:
    """PIDPolicy's actions are the DiscretePID law of closed_loop_figures (same class,
    same gains, the control period), fed the policy's angle errors."""
    import gymnasium as gym

    import swcf_env  # noqa: F401
    from agents import PIDPolicy

    env = gym.make("SWCF-v0", obstacle_height=0.3, **PIDPolicy.env_kwargs)
    pol = PIDPolicy(env)
    assert isinstance(pol.pid, T.DiscretePID) and pol.pid.period_s == env.unwrapped.dt
    mirror = T.DiscretePID([T.pid_convention(m) for m in ("AC", "AC", "DF", "DF", "KL", "KL")],
                           env.unwrapped.dt)  # fmt: skip
    obs, _ = env.reset(seed=0)
    layout = env.unwrapped.observation_layout
    for k in range(30):
        action, _ = pol.predict(obs, episode_start=np.array([k == 0]))
        target = pol.sequence.reference(obs, 0.0)  # the stage machine has just stepped
        err = (target - obs[layout.leg_angles]) * pol.sign
        if k == 0:
            mirror.reset(err)
        np.testing.assert_allclose(action, mirror.step(err) / mirror.vlim, rtol=1e-6, atol=1e-7)
        obs, *_ = env.step(action)
    env.close()


# Issue #14's survey figures, computed independently of this code base by the filer
PRINTED_READING_RISE90 = {"AC": 0.21, "DF": 0.27, "KL": 0.32}
KE_UNROUNDED = {"AC": 26.34, "DF": 6.372, "KL": 33.53}
KE_UNROUNDED_MARGINS = {"AC": (10.02, 58.33), "DF": (6.07, 56.9), "KL": (10.01, 58.54)}


@pytest.mark.parametrize("m", MECHS)
def test_degree_reading_with_printed_plants_is_stable(m: str) -> None:
    """Table 3 with the angle in degrees at the printed plant's output (loop ÷ 57.3) is
    stable, with a 0–90 % rise of 0.21 / 0.27 / 0.32 s."""
    f = T.convention_survey(m)["deg_printed_plant"]
    assert f["stable"] == 1.0
    assert f["rise_90_s"] == pytest.approx(PRINTED_READING_RISE90[m], abs=0.01)


@pytest.mark.parametrize("m", MECHS)
def test_ke_from_unrounded_numerators_gives_the_claimed_margins(m: str) -> None:
    num = PRINTED_OPEN_LOOP[m][0][0]
    hand = num / (KI / (KS + KY) * KQ * K_LEG[m])
    ke = T.ke_from_printed_numerator(m)
    assert ke == pytest.approx(hand, rel=1e-12)
    assert ke == pytest.approx(KE_UNROUNDED[m], rel=1e-3)
    gm, pm, _, _ = T.loop_margins(ke * T.plant_tf(m))
    assert gm == pytest.approx(KE_UNROUNDED_MARGINS[m][0], abs=0.01)
    assert pm == pytest.approx(KE_UNROUNDED_MARGINS[m][1], abs=0.05)
