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
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import cache
from typing import Any

import control
import numpy as np

from swcf_env._numba import jit_all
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


def omega_m(params: HydraulicParams = HYDRAULICS) -> float:
    """Electromagnet natural frequency ω_m = sqrt((K_s + K_y)/m), rad/s (eq. 35)."""
    return math.sqrt((params.K_s + params.K_y) / params.armature_mass)


def omega_h(mechanism: str, params: HydraulicParams = HYDRAULICS) -> float:
    """Hydraulic natural frequency ω_h = sqrt(4 β_e A_p² / (m V_t)), rad/s (after eq. 38)."""
    check_mechanism(mechanism)
    ap = params.A_p[mechanism]
    return math.sqrt(
        4.0 * params.beta_e * ap * ap / (params.load_mass[mechanism] * params.V_t[mechanism])
    )


def xi_h(mechanism: str, params: HydraulicParams = HYDRAULICS) -> float:
    """Hydraulic damping ratio ξ_h = (K_ce/A_p)·sqrt(m β_e / V_t), 1 (after eq. 38)."""
    check_mechanism(mechanism)
    m = params.load_mass[mechanism]
    return (params.K_ce / params.A_p[mechanism]) * math.sqrt(
        m * params.beta_e / params.V_t[mechanism]
    )


def leg_gain(mechanism: str, params: HydraulicParams = HYDRAULICS) -> float:
    """Leg gain k (θ per piston displacement), rad/m (eqs. 40–42)."""
    check_mechanism(mechanism)
    return params.leg_gain[mechanism]


def electromagnet_tf(params: HydraulicParams = HYDRAULICS) -> control.TransferFunction:
    """G1(s) = X_v/U (eq. 34): coil 1/(Ls+R) times the armature second order, m/V."""
    wm = omega_m(params)
    coil = control.tf([1.0], [params.L, params.R])
    armature = control.tf(
        [params.K_I / (params.K_s + params.K_y)],
        [1.0 / wm**2, 2.0 * params.xi_m / wm, 1.0],
    )
    return coil * armature


def valve_cylinder_tf(
    mechanism: str, params: HydraulicParams = HYDRAULICS
) -> control.TransferFunction:
    """G2(s) = X_p/X_v (eq. 39 with ω_h, ξ_h), m/m: integrator and hydraulic resonance."""
    wh = omega_h(mechanism, params)
    zh = xi_h(mechanism, params)
    return control.tf(
        [params.K_q / params.A_p[mechanism]],
        [1.0 / wh**2, 2.0 * zh / wh, 1.0, 0.0],
    )


def plant_tf(mechanism: str, params: HydraulicParams = HYDRAULICS) -> control.TransferFunction:
    """θ(s)/U(s) = G1·G2·k, rad/V: voltage to leg angle (no amplifier)."""
    return (
        electromagnet_tf(params)
        * valve_cylinder_tf(mechanism, params)
        * leg_gain(mechanism, params)
    )


def loop_margins(loop: control.LTI) -> tuple[float, float, float, float]:
    """Return ``(gm_db, pm_deg, w_gm_rad_s, w_pm_rad_s)`` of an open loop (control.margin)."""
    gm, pm, wcg, wcp = control.margin(loop)
    gm_db = 20.0 * math.log10(gm) if gm > 0 and math.isfinite(gm) else math.inf
    return gm_db, float(pm), float(wcg), float(wcp)


def _amplifier_gain(mechanism: str, params: HydraulicParams) -> float:
    gm1_db, _, _, _ = loop_margins(plant_tf(mechanism, params))
    return 10.0 ** ((gm1_db - params.target_gain_margin_db[mechanism]) / 20.0)


@cache
def _amplifier_gain_default(mechanism: str) -> float:
    return _amplifier_gain(mechanism, HYDRAULICS)


def amplifier_gain(mechanism: str, params: HydraulicParams = HYDRAULICS) -> float:
    """Amplifier gain K_e, V/rad, inverted from the paper's gain margin by eq. 47.

    ``K_e = 10**((GM_1 − GM_target)/20)``, GM_1 the gain margin (dB) of the K_e = 1 loop
    G1·G2·k, GM_target = 10 / 6.22 / 10 dB (AC / DF / KL). Cached for the default params
    (``HydraulicParams`` holds dicts, so it is not hashable).
    """
    check_mechanism(mechanism)
    if params is HYDRAULICS:
        return _amplifier_gain_default(mechanism)
    return _amplifier_gain(mechanism, params)


def open_loop_tf(
    mechanism: str, ke: float | None = None, params: HydraulicParams = HYDRAULICS
) -> control.TransferFunction:
    """Open loop θ(s)/Θ(s) = K_e·G1·G2·k, rad/rad; ``ke=None`` uses :func:`amplifier_gain`."""
    gain = amplifier_gain(mechanism, params) if ke is None else float(ke)
    return gain * plant_tf(mechanism, params)


# --------------------------------------------------------------------------- PID


@dataclass(frozen=True)
class PIDConvention:
    """How Table 3's PID turns a joint-angle error into a valve voltage.

    ``voltage_V = Kp·e + Ki·∫e dt + Kd·ė_f`` where ``e = (θ_target − θ)`` in
    ``error_unit`` (``"rad"``), t in s, and ``ė_f`` the derivative low-passed with time
    constant ``Kd/(Kp·derivative_filter_n)`` (s). ``replaces_ke=True``: the PID output *is*
    the voltage (no K_e in series). ``voltage_limit`` (V) saturates it.
    """

    kp: float
    """Proportional gain, V/rad."""
    ki: float
    """Integral gain, V/(rad·s)."""
    kd: float
    """Derivative gain, V·s/rad."""
    error_unit: str = "rad"
    """Unit of the angle error fed to the PID."""
    replaces_ke: bool = True
    """True: the PID output is the valve voltage; False: it is multiplied by K_e."""
    ke: float = 1.0
    """Gain in series after the PID (1.0 when ``replaces_ke``), V per PID-output unit."""
    derivative_filter_n: float = 10.0
    """Derivative filter ratio N (filter time constant Kd/(Kp·N)), 1."""
    voltage_limit: float = ASSUMPTIONS.voltage_limit
    """Valve command saturation, V."""

    @property
    def derivative_time_constant(self) -> float:
        """Derivative low-pass time constant T_f = Kd/(Kp·N), s."""
        return self.kd / (self.kp * self.derivative_filter_n) if self.kp > 0 else 0.0

    @property
    def error_scale(self) -> float:
        """Factor converting an error in rad to ``error_unit``."""
        return 1.0 if self.error_unit == "rad" else 180.0 / math.pi


def pid_law(
    error: np.ndarray, state: np.ndarray, gains: np.ndarray, period_s: float, out: np.ndarray
) -> None:
    """One sample of :class:`DiscretePID`'s law per channel ``k``, in place: ``error[k]``
    (rad) → ``out[k]`` (V); ``state`` rows integral, filtered derivative, previous error;
    ``gains`` rows Kp, Ki, Kd, T_f, scale, voltage limit (the numpy expressions' floating-
    point operations, in their order; compiled with numba when it is installed)."""
    ts = period_s
    for k in range(error.shape[0]):
        e = error[k]
        tf_ = gains[3, k]
        d = (tf_ * state[1, k] + gains[2, k] * (e - state[2, k])) / (tf_ + ts)
        state[1, k] = d
        state[2, k] = e
        i = state[0, k] + ts * e
        u = gains[4, k] * (gains[0, k] * e + gains[1, k] * i + d)
        v = gains[5, k]
        if not abs(u) >= v:  # conditional integration: not on a saturated sample
            state[0, k] = i
        if u == u:  # np.clip(u, -v, v); NaN stays NaN
            u = u if u > -v else -v
            u = u if u < v else v
        out[k] = u


_PID_LAW: Any = None


def _pid_law() -> Any:
    """:func:`pid_law` compiled by numba (once per process), or the function itself."""
    global _PID_LAW
    if _PID_LAW is None:
        compiled = jit_all(pid_law)
        _PID_LAW = compiled[0] if compiled is not None else pid_law
    return _PID_LAW


class DiscretePID:
    """The digital PID law of :class:`PIDConvention`, one implementation for the policy and
    the analysis, vectorised over channels.

    Per sample (period ``period_s``, error ``e`` in rad): ``D_k = (T_f·D_{k−1} +
    Kd·(e_k − e_{k−1}))/(T_f + Ts)`` (backward-Euler filtered derivative), ``I_k = I_{k−1}
    + Ts·e_k`` (rectangle rule), ``u_k = c·(Kp·e_k + Ki·I_k) + c·D_k`` with ``c`` the
    convention's ``ke·error_scale``; saturated to ±``voltage_limit`` (V), and the integral
    is not advanced on a saturated sample (conditional integration).  Unsaturated and from
    rest it is :meth:`transfer_function` exactly (tests/test_hydraulics_tf.py).  The
    sample itself is :func:`pid_law`.
    """

    def __init__(self, conventions: list[PIDConvention], period_s: float) -> None:
        if not (period_s > 0.0 and math.isfinite(period_s)):
            raise ValueError(f"period_s must be a positive finite time in s, got {period_s!r}")
        self.conventions = list(conventions)
        self.period_s = float(period_s)
        self._gains = np.array(
            [
                [c.kp for c in conventions],
                [c.ki for c in conventions],
                [c.kd for c in conventions],
                [c.derivative_time_constant for c in conventions],
                [c.ke * c.error_scale for c in conventions],
                [c.voltage_limit for c in conventions],
            ],
            dtype=float,
        )
        self.kp, self.ki, self.kd, self.tf, self.scale, self.vlim = self._gains
        self._state = np.zeros((3, len(self.conventions)))
        self.integral, self.derivative, self.prev_error = self._state
        """Integral (rad·s), filtered derivative term (V) and previous error (rad) per
        channel (views of one state array, changed in place)."""
        self._law = _pid_law()
        self.reset()

    def reset(self, error_rad: np.ndarray | None = None) -> None:
        """Zero integral and derivative; the previous error is ``error_rad`` (rad; default
        0 — the transfer function's rest state; pass the first error for a bumpless start)."""
        self._state[:2] = 0.0
        self.prev_error[:] = 0.0 if error_rad is None else np.asarray(error_rad, dtype=float)

    def step(self, error_rad: np.ndarray) -> np.ndarray:
        """One sample: error (rad) → valve voltage (V, saturated), a new array."""
        e = np.asarray(error_rad, dtype=float)
        out = np.empty(e.shape[0])
        self._law(e, self._state, self._gains, self.period_s, out)
        return out

    def transfer_function(self, channel: int) -> control.TransferFunction:
        """The unsaturated law of ``channel`` as a discrete TF (V per rad, dt = period)."""
        ts = self.period_s
        kp, ki, kd, tf_ = self.kp[channel], self.ki[channel], self.kd[channel], self.tf[channel]
        c = control.tf([kp], [1.0], ts) + control.tf([ki * ts, 0.0], [1.0, -1.0], ts)
        if kd > 0.0:
            c = c + control.tf([kd, -kd], [tf_ + ts, -tf_], ts)
        return c * float(self.scale[channel])


PID_GAINS = ("paper", "retuned", "capped")
"""Names of the PID gain sets of :func:`pid_gains`."""


def pid_gains(mechanism: str, gains: str = "paper") -> tuple[float, float, float]:
    """Return ``(Kp, Ki, Kd)`` (V/rad, V/(rad·s), V·s/rad) for ``mechanism``.

    ``gains="paper"``: Table 3. ``gains="retuned"``: Kp = K_e (the eq. 47 amplifier gain,
    so each loop has the paper's 10 / 6.22 / 10 dB gain margins) with Table 3's ratios
    Ki/Kp and Kd/Kp kept; this raises AC's and KL's Kp (12.45 → 26.4, 8.43 → 33.5) and
    lowers DF's.  ``gains="capped"``: Kp = min(Table 3 Kp, K_e), ratios kept: Table 3
    except THRW&M, whose Kp (10.39) exceeds K_e (6.26) and leaves a 1.9 dB gain margin.
    """
    check_mechanism(mechanism)
    kp, ki, kd = HYDRAULICS.pid_gains[mechanism]
    if gains == "paper":
        return kp, ki, kd
    if gains in ("retuned", "capped"):
        ke = amplifier_gain(mechanism)
        if gains == "capped":
            ke = min(ke, kp)
        return ke, ki * ke / kp, kd * ke / kp
    raise ValueError(f"gains must be one of {PID_GAINS}, got {gains!r}")


def pid_convention(
    mechanism: str, gains: str = "paper", assumptions: Assumptions = ASSUMPTIONS
) -> PIDConvention:
    """The adopted PID convention with the gains of ``mechanism`` (see module docstring)."""
    kp, ki, kd = pid_gains(mechanism, gains)
    return PIDConvention(
        kp=kp,
        ki=ki,
        kd=kd,
        derivative_filter_n=assumptions.pid_derivative_filter_n,
        voltage_limit=assumptions.voltage_limit,
    )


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
