"""Small-signal figures of the electro-hydraulic chain from the parameters, with NumPy
only: natural frequencies, damping, the plant's polynomials and the amplifier gain K_e.

The env needs ω_m (the electromagnet's damping) and K_e (the stroke servo) at every
construction; :mod:`swcf_env.hydraulics.transfer` builds its python-control transfer
functions from the same polynomials.  Chain and equations: that module's docstring.
Polynomials are coefficient lists in descending powers of s (NumPy's convention).
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from swcf_env.params import HYDRAULICS, HydraulicParams, check_mechanism

__all__ = [
    "amplifier_gain",
    "electromagnet_polynomials",
    "gain_margin",
    "leg_gain",
    "omega_h",
    "omega_m",
    "plant_polynomials",
    "valve_cylinder_polynomials",
    "xi_h",
]

Polynomials = tuple[np.ndarray, np.ndarray]
"""``(numerator, denominator)`` of a rational function of s, descending powers."""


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


def electromagnet_polynomials(params: HydraulicParams = HYDRAULICS) -> list[Polynomials]:
    """G1(s) = X_v/U (eq. 34), m/V, as its two factors: the coil 1/(Ls+R) (A/V) and the
    armature K_I/(K_s+K_y)/(s²/ω_m² + 2ξ_m s/ω_m + 1) (m/A)."""
    wm = omega_m(params)
    coil = (np.array([1.0]), np.array([params.L, params.R]))
    armature = (
        np.array([params.K_I / (params.K_s + params.K_y)]),
        np.array([1.0 / wm**2, 2.0 * params.xi_m / wm, 1.0]),
    )
    return [coil, armature]


def valve_cylinder_polynomials(mechanism: str, params: HydraulicParams = HYDRAULICS) -> Polynomials:
    """G2(s) = X_p/X_v (eq. 39 with ω_h, ξ_h), m/m: integrator and hydraulic resonance."""
    wh = omega_h(mechanism, params)
    zh = xi_h(mechanism, params)
    return (
        np.array([params.K_q / params.A_p[mechanism]]),
        np.array([1.0 / wh**2, 2.0 * zh / wh, 1.0, 0.0]),
    )


def plant_polynomials(mechanism: str, params: HydraulicParams = HYDRAULICS) -> Polynomials:
    """θ(s)/U(s) = G1·G2·k, rad/V: voltage to leg angle (no amplifier), multiplied out in
    the order coil · armature · valve–cylinder · k."""
    factors = [
        *electromagnet_polynomials(params),
        valve_cylinder_polynomials(mechanism, params),
        (np.array([leg_gain(mechanism, params)]), np.array([1.0])),
    ]
    num, den = factors[0]
    for n, d in factors[1:]:
        num, den = np.polymul(num, n), np.polymul(den, d)
    return num, den


def gain_margin(num: np.ndarray, den: np.ndarray) -> tuple[float, float]:
    """``(gain_margin_db, phase_crossover_rad_s)`` of the continuous open loop
    ``num(s)/den(s)``: at the frequencies ω > 0 where L(jω) is real and ≤ 0, the margin
    1/|L(jω)| closest to 1 (0 dB), in dB; ``(inf, nan)`` where L never crosses −180°.
    python-control's ``margin`` picks the same one (tests/test_hydraulics_tf.py)."""
    num_iw = np.asarray(num, float) * 1j ** np.arange(len(num) - 1, -1, -1)
    den_iw = np.asarray(den, float) * 1j ** np.arange(len(den) - 1, -1, -1)
    imag = np.polysub(np.polymul(num_iw.imag, den_iw.real), np.polymul(num_iw.real, den_iw.imag))
    roots = np.roots(imag)
    w = np.real(roots[np.isreal(roots)])
    w = w[w > 0.0]
    resp = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
    keep = resp.real <= 0.0
    w, resp = w[keep], resp[keep]
    if w.size == 0:
        return math.inf, math.nan
    gm = 1.0 / np.abs(resp)
    best = int(np.argmin(np.abs(np.log(gm))))
    return 20.0 * math.log10(float(gm[best])), float(w[best])


def _amplifier_gain(mechanism: str, params: HydraulicParams) -> float:
    gm1_db, _ = gain_margin(*plant_polynomials(mechanism, params))
    return 10.0 ** ((gm1_db - params.target_gain_margin_db[mechanism]) / 20.0)


@cache
def _amplifier_gain_default(mechanism: str) -> float:
    return _amplifier_gain(mechanism, HYDRAULICS)


def amplifier_gain(mechanism: str, params: HydraulicParams = HYDRAULICS) -> float:
    """Amplifier gain K_e, V/rad, inverted from the paper's gain margin by eq. 47.

    ``K_e = 10**((GM_1 − GM_target)/20)``, GM_1 the gain margin (dB) of the K_e = 1 loop
    G1·G2·k (:func:`gain_margin`), GM_target = 10 / 6.22 / 10 dB (AC / DF / KL). Cached for
    the default params (``HydraulicParams`` holds dicts, so it is not hashable).
    """
    check_mechanism(mechanism)
    if params is HYDRAULICS:
        return _amplifier_gain_default(mechanism)
    return _amplifier_gain(mechanism, params)
