"""The electro-hydraulic chain: linear transfer functions (paper §3.1–3.2) and the
time-domain six-cylinder bank that runs inside the physics substeps.

See :mod:`swcf_env.hydraulics.linear` (ω_m, ω_h, ξ_h, K_e from the parameters),
:mod:`swcf_env.hydraulics.pid` (the PID law), :mod:`swcf_env.hydraulics.transfer`
(python-control transfer functions, margins, PID figures) and
:mod:`swcf_env.hydraulics.bank` (:class:`CylinderBank`, :class:`StandaloneCylinders`).
The names of ``transfer`` load it (and python-control) on first use only.
"""

from __future__ import annotations

from typing import Any

from swcf_env.hydraulics.bank import (
    MECHANISM_ORDER,
    CylinderBank,
    StandaloneCylinders,
    electromagnet_zoh,
    hydraulic_substep,
)
from swcf_env.hydraulics.linear import amplifier_gain, leg_gain, omega_h, omega_m, xi_h
from swcf_env.hydraulics.pid import PIDConvention, pid_convention, pid_gains

_FROM_TRANSFER = (
    "closed_loop_figures",
    "convention_survey",
    "electromagnet_tf",
    "loop_margins",
    "open_loop_tf",
    "p_servo_figures",
    "pid_loop",
    "plant_tf",
    "valve_cylinder_tf",
)


def __getattr__(name: str) -> Any:
    if name in _FROM_TRANSFER:
        from swcf_env.hydraulics import transfer

        return getattr(transfer, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "MECHANISM_ORDER",
    "CylinderBank",
    "PIDConvention",
    "StandaloneCylinders",
    "amplifier_gain",
    "closed_loop_figures",
    "convention_survey",
    "electromagnet_tf",
    "electromagnet_zoh",
    "hydraulic_substep",
    "leg_gain",
    "loop_margins",
    "omega_h",
    "omega_m",
    "open_loop_tf",
    "p_servo_figures",
    "pid_convention",
    "pid_gains",
    "pid_loop",
    "plant_tf",
    "valve_cylinder_tf",
    "xi_h",
]
