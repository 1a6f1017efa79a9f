"""The PID of Table 3 as the policies run it: its convention, the digital law and the
named gain sets (NumPy only; python-control's view of it is in
:mod:`swcf_env.hydraulics.transfer`).

Convention: the PID **replaces** K_e — it maps the joint-angle error in **radians** to the
valve voltage in volts, ``u = Kp·e + Ki·∫e dt + Kd·de/dt`` (e in rad, t in s), with the
derivative filtered by a first-order low-pass of time constant ``Kd/(Kp·N)``
(:mod:`swcf_env.hydraulics.transfer` says why this reading).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from swcf_env._numba import jit_all
from swcf_env.hydraulics.linear import amplifier_gain
from swcf_env.params import ASSUMPTIONS, HYDRAULICS, Assumptions, check_mechanism

if TYPE_CHECKING:
    import control

__all__ = [
    "PID_GAINS",
    "DiscretePID",
    "PIDConvention",
    "pid_convention",
    "pid_gains",
    "pid_law",
]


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
        import control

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
