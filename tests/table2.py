"""Test helper: the paper's Table 2 hydraulic constants, typed from the paper (independent
of ``swcf_env.params``), and the hand formulas of the valve-controlled cylinder."""

from __future__ import annotations

import math

KQ, KCE, BETA = 2.4, 4.5e-12, 7.0e8
"""Valve flow gain K_q (m²/s, flow per spool metre), K_ce (m³/(s·Pa)), β_e (Pa)."""
MASS = {"AC": 80.0, "DF": 65.0, "KL": 150.0}
"""Load mass m_t per mechanism, kg."""
AP = {"AC": 3.75e-3, "DF": 8.0e-4, "KL": 5.1e-3}
"""Piston area A_p, m²."""
VT = {"AC": 6.0e-4, "DF": 7.5e-4, "KL": 9.0e-4}
"""Total oil volume V_t, m³."""


def hand_wh(m: str) -> float:
    """Hydraulic natural frequency ω_h = sqrt(4 β_e A_p²/(m_t V_t)), rad/s."""
    return math.sqrt(4 * BETA * AP[m] ** 2 / (MASS[m] * VT[m]))


def hand_xih(m: str) -> float:
    """Hydraulic damping ratio ξ_h = (K_ce/A_p)·sqrt(m_t β_e/V_t)."""
    return KCE / AP[m] * math.sqrt(MASS[m] * BETA / VT[m])
