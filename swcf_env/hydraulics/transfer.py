"""Linear (small-signal) model of the electro-hydraulic chain, paper §3.1–3.2.

Chain (all SI): angle error Θ (rad) → amplifier K_e (V/rad) → coil 1/(Ls+R) (A/V) →
armature K_I/(K_s+K_y) with (ω_m, ξ_m) (m/A) → spool x_v (m) → valve–cylinder
(K_q/A_p)/(s(s²/ω_h² + 2ξ_h s/ω_h + 1)) (m/m) → piston x_p (m) → leg angle θ = k·x_p (rad).

* ``G1 = X_v/U`` (eq. 34), m/V; ``G2 = X_p/X_v`` (eq. 39), m/m; ``k`` (eqs. 40–42), rad/m.
  The paper typesets eq. 39 with ω and ξ_m; it means ω_h and ξ_h (defined after eq. 38).
* ``K_e`` is not printed; it is inverted from the printed gain margins with eq. 47:
  ``K_e = 10**((GM_1 − GM_target)/20)`` where GM_1 is the gain margin (dB) of the K_e = 1 loop.

PID convention (Table 3), established in :func:`pid_convention` and ``docs/hydraulics.md``:
the PID **replaces** K_e — it maps the joint-angle error in **radians** to the valve voltage
in volts, ``u = Kp·e + Ki·∫e dt + Kd·de/dt`` (e in rad, t in s), with the derivative
filtered by a first-order low-pass of time constant ``Kd/(Kp·N)``, N = 10
(``Assumptions.pid_derivative_filter_n``). Under this reading Table 3 gives stable loops
for all three mechanisms (AC, KL well damped; DF GM 1.9 dB, 78 % overshoot); every other
reading (PID in series before K_e, or the error in degrees) is unstable — see
:func:`convention_survey`. ``gains="retuned"`` (Kp = K_e) and ``gains="capped"``
(Kp = min(Kp, K_e): only DF changes) are offered as named variants.

This module is python-control's view of the chain (transfer functions, margins, step
figures). What the env needs at construction — ω_m, ω_h, ξ_h, k, the plant's polynomials
and K_e — is in :mod:`swcf_env.hydraulics.linear`, the PID law in
:mod:`swcf_env.hydraulics.pid` (NumPy only, so ``import control`` stays off the env's
import path); both are re-exported here.
"""

from __future__ import annotations

import math
import warnings

import control
import numpy as np

from swcf_env.hydraulics.linear import (
    amplifier_gain,
    electromagnet_polynomials,
    leg_gain,
    omega_h,
    omega_m,
    plant_polynomials,
    valve_cylinder_polynomials,
    xi_h,
)
from swcf_env.hydraulics.pid import (
    PID_GAINS,
    DiscretePID,
    PIDConvention,
    pid_convention,
    pid_gains,
)
from swcf_env.params import ASSUMPTIONS, HYDRAULICS, Assumptions, HydraulicParams, check_mechanism

__all__ = [
    "PID_GAINS",
    "DiscretePID",
    "PIDConvention",
    "amplifier_gain",
    "closed_loop_figures",
    "convention_survey",
    "electromagnet_tf",
    "ke_from_printed_numerator",
    "leg_gain",
    "loop_margins",
    "omega_h",
    "omega_m",
    "open_loop_tf",
    "pid_convention",
    "pid_gains",
    "p_servo_figures",
    "pid_loop",
    "plant_tf",
    "valve_cylinder_tf",
    "xi_h",
]


def electromagnet_tf(params: HydraulicParams = HYDRAULICS) -> control.TransferFunction:
    """G1(s) = X_v/U (eq. 34): coil 1/(Ls+R) times the armature second order, m/V."""
    coil, armature = (control.tf(n, d) for n, d in electromagnet_polynomials(params))
    return coil * armature


def valve_cylinder_tf(
    mechanism: str, params: HydraulicParams = HYDRAULICS
) -> control.TransferFunction:
    """G2(s) = X_p/X_v (eq. 39 with ω_h, ξ_h), m/m: integrator and hydraulic resonance."""
    return control.tf(*valve_cylinder_polynomials(mechanism, params))


def plant_tf(mechanism: str, params: HydraulicParams = HYDRAULICS) -> control.TransferFunction:
    """θ(s)/U(s) = G1·G2·k, rad/V: voltage to leg angle (no amplifier)."""
    return control.tf(*plant_polynomials(mechanism, params))


def loop_margins(loop: control.LTI) -> tuple[float, float, float, float]:
    """Return ``(gm_db, pm_deg, w_gm_rad_s, w_pm_rad_s)`` of an open loop (control.margin)."""
    gm, pm, wcg, wcp = control.margin(loop)
    gm_db = 20.0 * math.log10(gm) if gm > 0 and math.isfinite(gm) else math.inf
    return gm_db, float(pm), float(wcg), float(wcp)


def open_loop_tf(
    mechanism: str, ke: float | None = None, params: HydraulicParams = HYDRAULICS
) -> control.TransferFunction:
    """Open loop θ(s)/Θ(s) = K_e·G1·G2·k, rad/rad; ``ke=None`` uses :func:`amplifier_gain`."""
    gain = amplifier_gain(mechanism, params) if ke is None else float(ke)
    return gain * plant_tf(mechanism, params)


def _pid_tf(kp: float, ki: float, kd: float, n: float) -> control.TransferFunction:
    """C(s) = Kp + Ki/s + Kd·s/(T_f s + 1), T_f = Kd/(Kp·N)."""
    s = control.tf("s")
    c = kp + ki / s
    if kd > 0.0:
        tf_ = kd / (kp * n) if n > 0 else 0.0
        c = c + kd * s / (tf_ * s + 1.0)
    return control.minreal(c, verbose=False) if kd > 0.0 else c


def pid_loop(
    mechanism: str, gains: str = "paper", assumptions: Assumptions = ASSUMPTIONS
) -> control.TransferFunction:
    """PID controller C(s) in the adopted convention: V per rad of angle error."""
    conv = pid_convention(mechanism, gains, assumptions)
    return _pid_tf(conv.kp, conv.ki, conv.kd, conv.derivative_filter_n) * (
        conv.ke * conv.error_scale
    )


STEP_HORIZON_S = 3.0
"""Horizon of the closed-loop step simulations, s (dominant poles are 20–90 rad/s)."""


def _figures(loop: control.TransferFunction) -> dict[str, float]:
    sys_ss = control.ss(loop)
    cl = control.feedback(sys_ss, 1)
    poles = np.linalg.eigvals(cl.A) if cl.nstates else np.zeros(0)
    if sys_ss.isdtime(strict=True):
        stable = bool(np.all(np.abs(poles) < 1.0))
        worst = float(np.max(np.abs(poles)))
        t = np.arange(0.0, STEP_HORIZON_S + sys_ss.dt / 2, sys_ss.dt)
    else:
        stable = bool(np.all(poles.real < 0))
        worst = float(np.max(poles.real))
        t = np.linspace(0.0, STEP_HORIZON_S, 30001)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if sys_ss.isdtime(strict=True):  # tf margins of sampled loops are ill-conditioned
            w = np.logspace(-2.0, math.log10(math.pi / sys_ss.dt) - 1e-3, 6000)
            gm_db, pm_deg, wgm, wpm = loop_margins(control.frd(sys_ss, w))
        else:
            gm_db, pm_deg, wgm, wpm = loop_margins(loop)
    out: dict[str, float] = {
        "stable": float(stable),
        "worst_pole": worst,
        "gain_margin_db": gm_db,
        "phase_margin_deg": pm_deg,
        "gain_crossover_rad_s": wpm,
        "phase_crossover_rad_s": wgm,
    }
    if stable:
        try:
            info = control.step_info(cl, T=t, yfinal=1.0)
        except IndexError:  # the response stays below 90 % within the horizon
            info = {"RiseTime": math.nan, "SettlingTime": math.nan, "Overshoot": math.nan}
        out.update(
            rise_time_s=float(info["RiseTime"]),
            settling_time_s=float(info["SettlingTime"]),
            overshoot_pct=float(info["Overshoot"]),
        )
        y = control.step_response(cl, T=t).outputs
        y = np.asarray(y).reshape(-1)
        above = np.nonzero(y >= 0.9)[0]
        out["rise_90_s"] = float(t[above[0]]) if above.size else math.nan
    return out


def _sampled(
    c: control.TransferFunction, g: control.TransferFunction, period_s: float | None
) -> control.TransferFunction:
    """C·G continuous, or G ZOH-sampled at ``period_s`` times the digital ``c``."""
    if period_s is None:
        return c * g
    return c * control.sample_system(g, period_s, "zoh")


def closed_loop_figures(
    mechanism: str,
    gains: str = "paper",
    period_s: float | None = None,
    assumptions: Assumptions = ASSUMPTIONS,
) -> dict[str, float]:
    """Figures of the unity-feedback loop C·G1·G2·k in the adopted convention.

    ``period_s=None``: continuous C(s) of :func:`pid_loop`; otherwise the plant is
    ZOH-sampled and the digital PID of :class:`PIDConvention` runs at that period (s).
    Keys: ``stable`` (1.0/0.0), ``worst_pole`` (max real part, 1/s; max |z| when sampled),
    ``gain_margin_db`` (dB), ``phase_margin_deg`` (deg), ``gain_crossover_rad_s``,
    ``phase_crossover_rad_s`` (rad/s) and, when stable, ``rise_90_s`` (0–90 %),
    ``rise_time_s`` (10–90 %), ``settling_time_s`` (2 %) in s and ``overshoot_pct`` (%).
    """
    if period_s is None:
        c = pid_loop(mechanism, gains, assumptions)
    else:
        pid = DiscretePID([pid_convention(mechanism, gains, assumptions)], period_s)
        c = pid.transfer_function(0)
    return _figures(_sampled(c, plant_tf(mechanism), period_s))


def p_servo_figures(mechanism: str, period_s: float | None = None) -> dict[str, float]:
    """Same figures for the P-only servo K_e·G1·G2·k (the paper's corrected open loop)."""
    ke = amplifier_gain(mechanism)
    c = control.tf([ke], [1.0]) if period_s is None else control.tf([ke], [1.0], period_s)
    return _figures(_sampled(c, plant_tf(mechanism), period_s))


def convention_survey(
    mechanism: str, assumptions: Assumptions = ASSUMPTIONS
) -> dict[str, dict[str, float]]:
    """Continuous closed-loop figures of Table 3's gains under each candidate reading.

    Keys: ``"rad_replaces_ke"`` (adopted), ``"deg_replaces_ke"``, ``"rad_series_ke"``,
    ``"deg_series_ke"``: error in rad or deg; PID output is the voltage, or is multiplied
    by K_e (Table 2 plant G1·G2·k).  ``"deg_printed_plant"``: the PID in series with the
    printed open loop of eqs. 48–50 and the angle taken in degrees at the plant output, i.e.
    the loop gain ÷ 57.3.  Derivative filtered with N = ``pid_derivative_filter_n``.
    """
    from swcf_env.hydraulics.report import PRINTED_OPEN_LOOP

    kp, ki, kd = pid_gains(mechanism)
    c = _pid_tf(kp, ki, kd, assumptions.pid_derivative_filter_n)
    g = plant_tf(mechanism)
    ke = amplifier_gain(mechanism)
    deg = 180.0 / math.pi
    num, den = PRINTED_OPEN_LOOP[mechanism]
    printed = control.tf(list(num), list(den))
    return {
        "rad_replaces_ke": _figures(c * g),
        "deg_replaces_ke": _figures(c * deg * g),
        "rad_series_ke": _figures(c * ke * g),
        "deg_series_ke": _figures(c * (deg * ke) * g),
        "deg_printed_plant": _figures(c * printed * (1.0 / deg)),
    }


def ke_from_printed_numerator(mechanism: str, params: HydraulicParams = HYDRAULICS) -> float:
    """K_e (V/rad) implied by the printed three-digit numerator of eqs. 48–50: the
    numerator is K_e·K_I/(K_s+K_y)·K_q·k (the denominator carries R and A_p)."""
    from swcf_env.hydraulics.report import PRINTED_OPEN_LOOP

    check_mechanism(mechanism)
    num = PRINTED_OPEN_LOOP[mechanism][0][-1]
    per_ke = params.K_I / (params.K_s + params.K_y) * params.K_q * params.leg_gain[mechanism]
    return num / per_ke
