"""Time-domain model of the six electro-hydraulic cylinders (large-signal, two-way coupled).

States per cylinder (SI): coil current ``i`` (A), spool position ``x_v`` (m) and velocity
(m/s), load pressure ``p_L`` (Pa). Per substep of length ``h = dt/substeps``:

1. Command saturation ``|u| ≤ voltage_limit`` (V).
2. Electromagnet (eqs. 31–33), linear: ``L di/dt + R i = u``,
   ``m ẍ_v + B ẋ_v + (K_s + K_y) x_v = K_I i`` with ``B = 2 ξ_m ω_m m``. Integrated
   **exactly** (zero-order hold on ``u``: ``z⁺ = A_d z + B_d u``, ``A_d = e^{A h}``), so it
   is unconditionally stable. Then ``|i| ≤ current_limit`` and ``|x_v| ≤ spool_limit``
   (the spool stops inelastically at its limit).
3. Load pressure (eq. 37 with an orifice law instead of the linear eq. 36)::

       V_t/(4 β_e) · dp_L/dt = Q(x_v, p_L) − A_p ẋ_p − K_ce' p_L
       Q = K_q x_v sqrt((P_s − sgn(x_v) p_L)/P_s),    K_ce' = K_ce + leakage_coefficient

   ``K_q`` is the no-load flow gain of Table 2, so ``Q`` linearises around the null
   operating point (x_v = 0, p_L = 0) to eq. 36 with ``K_c = 0``; the whole flow–pressure
   coefficient ``K_ce = K_c + C_tp`` of Table 2 acts as a laminar leak, i.e. the model
   linearises to ``Q_L = K_q x_v − K_ce p_L`` as the paper's G2 assumes. ``p_L`` is limited to
   ``[−P_s, P_s]`` (cross-port relief valves set at the supply pressure; neither chamber
   can fall below tank pressure 0 while the other is at most P_s). The update is
   **implicit Euler** in ``p_L`` with ``ẋ_p`` from the physics; its quadratic in
   ``y = sqrt((P_s − sgn(x_v) p_L)/P_s)`` is solved in closed form, so the stiff orifice
   term (its slope is unbounded as p_L → P_s) cannot destabilise it.
4. Force on the cylinder line ``F = p_L A_p − F_c·clip(ẋ_p / v_f, −1, 1)`` (N, positive
   extends), ``F_c = cylinder_friction``, ``v_f = cylinder_friction_velocity``.

Stability of the two-way coupling. Steps 2–3 are unconditionally stable for a given
piston velocity. The loop closed through the mechanics (pressure from ẋ_p(t_n), then a
semi-implicit Euler velocity update from that pressure, as MuJoCo does) is a symplectic
Euler step of the hydraulic spring–mass: stable iff ``h_phys·ω_h < 2``, ω_h from
the mass the physics sees along the cylinder. With Table 2's masses (ω_h = 906 / 192 /
734 rad/s for AC / DF / KL) the largest stable physics step is
``2/906 rad/s = 2.21 ms`` (see :func:`largest_stable_step`); ``dt = 1 ms`` keeps a factor 2.2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.linalg import expm

from swcf_env.hydraulics.transfer import omega_h, omega_m
from swcf_env.params import (
    ASSUMPTIONS,
    GEOMETRY,
    HYDRAULICS,
    Assumptions,
    Geometry,
    HydraulicParams,
    check_mechanism,
)

__all__ = [
    "MECHANISM_ORDER",
    "CylinderBank",
    "StandaloneCylinders",
    "electromagnet_zoh",
    "largest_stable_step",
]

MECHANISM_ORDER: tuple[str, ...] = ("AC", "AC", "DF", "DF", "KL", "KL")
"""Fixed cylinder order of the bank: (left, right) of AC, DF, KL."""


def electromagnet_zoh(h: float, params: HydraulicParams = HYDRAULICS) -> tuple[np.ndarray, ...]:
    """Exact ZOH discretisation of the electromagnet at step ``h`` (s).

    State ``z = (i [A], x_v [m], ẋ_v [m/s])``, input ``u`` (V). Returns ``(A_d, B_d)``,
    shapes (3, 3) and (3,): ``z⁺ = A_d z + B_d u``.
    """
    if not (h > 0.0 and math.isfinite(h)):
        raise ValueError(f"h must be a positive finite step in s, got {h!r}")
    wm = omega_m(params)
    m = params.armature_mass
    a = np.array(
        [
            [-params.R / params.L, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [params.K_I / m, -(params.K_s + params.K_y) / m, -2.0 * params.xi_m * wm],
        ]
    )
    b = np.array([1.0 / params.L, 0.0, 0.0])
    aug = np.zeros((4, 4))
    aug[:3, :3] = a * h
    aug[:3, 3] = b * h
    e = expm(aug)
    return e[:3, :3].copy(), e[:3, 3].copy()


def largest_stable_step(
    mechanisms: Sequence[str] = MECHANISM_ORDER, params: HydraulicParams = HYDRAULICS
) -> float:
    """Largest stable physics step of the hydraulics–mechanics coupling, s: 2/max ω_h.

    Uses Table 2's piston-plus-load masses; a lighter effective mass in the physics
    raises ω_h ∝ m^(−1/2) and lowers the bound accordingly.
    """
    return 2.0 / max(omega_h(m, params) for m in mechanisms)


def _check_vector(name: str, value: object, n: int) -> list[float]:
    """Return ``value`` as a list of ``n`` finite floats, else raise ``ValueError`` naming it."""
    arr = value if isinstance(value, np.ndarray) else np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    out = arr.tolist()
    if not math.isfinite(sum(out)) and not all(math.isfinite(x) for x in out):
        raise ValueError(f"{name} must be finite, got {out}")
    return out


class CylinderBank:
    """Six valve-controlled cylinders as one object (module docstring gives the model).

    Parameters: ``dt`` physics step (s); ``substeps`` internal steps per ``dt`` (the piston
    velocity is held over them); ``friction`` False drops the seal friction; ``mechanisms``
    the mechanism of each cylinder (default :data:`MECHANISM_ORDER`).
    """

    def __init__(
        self,
        dt: float,
        params: HydraulicParams = HYDRAULICS,
        assumptions: Assumptions = ASSUMPTIONS,
        mechanisms: Sequence[str] = MECHANISM_ORDER,
        substeps: int = 1,
        friction: bool = True,
    ) -> None:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive finite time in s, got {dt!r}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        self.mechanisms = tuple(check_mechanism(m) for m in mechanisms)
        self.n = n = len(self.mechanisms)
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.params = params
        self.assumptions = assumptions
        h = self.dt / self.substeps
        self.h = h
        ad, bd = electromagnet_zoh(h, params)
        (self._a00, _, _), (self._a10, self._a11, self._a12), (self._a20, self._a21, self._a22) = (
            ad.tolist()
        )
        self._b0, self._b1, self._b2 = bd.tolist()
        ps = assumptions.supply_pressure
        if not ps > 0.0:
            raise ValueError("assumptions.supply_pressure must be > 0 Pa")
        self._kce = params.K_ce + assumptions.leakage_coefficient
        self.area_m2 = np.array([params.A_p[m] for m in self.mechanisms])
        ap = self.area_m2.tolist()
        a = [h * 4.0 * params.beta_e / params.V_t[m] for m in self.mechanisms]
        self._ap = ap
        self._hc = a
        self._a_ap = [ai * api for ai, api in zip(a, ap, strict=True)]  # h c A_p
        self._akq = [ai * params.K_q for ai in a]  # h c K_q
        self._ps = ps
        self._c_dt = [self.dt * 4.0 * params.beta_e / params.V_t[m] for m in self.mechanisms]
        self._extra_leak = [0.0] * n
        self._pressure_constants()
        self._u_lim = assumptions.voltage_limit
        self._i_lim = assumptions.current_limit
        self._x_lim = assumptions.spool_limit
        self._fc = assumptions.cylinder_friction if friction else 0.0
        self._inv_vf = 1.0 / assumptions.cylinder_friction_velocity
        self._force = np.zeros(n)
        self.reset()

    def _pressure_constants(self) -> None:
        """Recompute the constants that depend on P_s and the leakage (per cylinder)."""
        ps = self._ps
        kce = [self._kce + extra for extra in self._extra_leak]
        self._aq = [ps * (1.0 + ai * ki) for ai, ki in zip(self._hc, kce, strict=True)]
        self._inv_2aq = [0.5 / x for x in self._aq]  # P_s (1 + h c K_ce') and 1/(2·that)
        terms = zip(self._ap, self._c_dt, kce, strict=True)
        self.velocity_stiffness_n_s_m = np.array(
            [api * api * ci / (1.0 + ci * ki) for api, ci, ki in terms]
        )
        """|∂F/∂ẋ_p| over one step ``dt`` (N·s/m): A_p²·c·dt/(1 + c·dt·K_ce'), c = 4β_e/V_t —
        how much the force at the end of a step falls per m/s of piston velocity during it.
        The physics layer applies this part of the force implicitly (see
        :mod:`swcf_env.physics`), which makes the stiff hydraulic spring unconditionally
        stable in the two-way coupling."""

    # ------------------------------------------------------------------ faults
    @property
    def supply_pressure_pa(self) -> float:
        """The supply pressure the bank runs at now, Pa (``assumptions.supply_pressure``
        unless :meth:`set_supply_pressure` changed it)."""
        return self._ps

    @property
    def extra_leakage_m3_s_pa(self) -> np.ndarray:
        """Extra laminar leakage per cylinder on top of K_ce', m³/(s·Pa) (a fault; 0)."""
        return np.array(self._extra_leak)

    def set_supply_pressure(self, pressure_pa: float) -> None:
        """Run at supply pressure ``pressure_pa`` (Pa, > 0) from the next step on (a
        supply-pressure fault); load pressures beyond the new ±P_s are cut to it (relief)."""
        ps = float(pressure_pa)
        if not (ps > 0.0 and math.isfinite(ps)):
            raise ValueError(f"supply pressure must be finite and > 0 Pa, got {pressure_pa!r}")
        self._ps = ps
        self._p = [min(ps, max(-ps, x)) for x in self._p]
        self._pressure_constants()

    def set_extra_leakage(self, leakage_m3_s_pa: Sequence[float]) -> None:
        """Add a laminar leak ``leakage_m3_s_pa[k]`` (m³/(s·Pa), ≥ 0) to cylinder ``k``'s
        flow–pressure coefficient K_ce' (a leaking-seal fault): at load pressure p_L it
        bleeds ``leakage·p_L`` m³/s more, i.e. creeps ``leakage·p_L/A_p`` m/s faster.
        :attr:`velocity_stiffness_n_s_m` changes with it (the caller updates the physics)."""
        extra = _check_vector("leakage_m3_s_pa", leakage_m3_s_pa, self.n)
        if any(x < 0.0 for x in extra):
            raise ValueError(f"leakage_m3_s_pa must be ≥ 0 m³/(s·Pa), got {extra}")
        self._extra_leak = extra
        self._pressure_constants()

    # ------------------------------------------------------------------ state
    def reset(self, pressure_pa: np.ndarray | None = None) -> None:
        """Zero current and spool; set the load pressure (Pa, clipped to ±P_s; default 0).

        Preset ``pressure_pa = F_static / A_p`` (see :meth:`holding_pressure`) so the
        cylinders start holding their static load.
        """
        n = self.n
        self._i = [0.0] * n
        self._x = [0.0] * n
        self._v = [0.0] * n
        if pressure_pa is None:
            self._p = [0.0] * n
        else:
            p = _check_vector("pressure_pa", pressure_pa, n)
            ps = self._ps
            self._p = [min(ps, max(-ps, x)) for x in p]
        self._force[:] = [pi * ai for pi, ai in zip(self._p, self._ap, strict=True)]

    def state_array(self) -> np.ndarray:
        """The states as a (4, n) array: current (A), spool (m), spool velocity (m/s),
        load pressure (Pa) — the layout of compiled kernels (see :meth:`kernel_constants`)."""
        return np.array([self._i, self._x, self._v, self._p])

    def load_state_array(self, state: np.ndarray) -> None:
        """Set the states from a (4, n) array as :meth:`state_array` returns it."""
        self._i, self._x, self._v, self._p = (list(r) for r in state.tolist())

    def kernel_constants(self) -> tuple[np.ndarray, np.ndarray]:
        """The step's constants as arrays for a compiled kernel.

        Returns ``(scalars, per_cylinder)``: ``scalars`` = (a00, a10, a11, a12, a20, a21,
        a22, b0, b1, b2, u_lim, i_lim, x_lim, P_s, F_c, 1/v_f, substeps) and
        ``per_cylinder`` (5, n) = (h c A_p, P_s (1 + h c K_ce'), 1/(2·that), h c K_q, A_p),
        exactly the floats :meth:`advance_lists` uses.
        """
        scalars = np.array(
            [self._a00, self._a10, self._a11, self._a12, self._a20, self._a21, self._a22,
             self._b0, self._b1, self._b2, self._u_lim, self._i_lim, self._x_lim, self._ps,
             self._fc, self._inv_vf, float(self.substeps)]
        )  # fmt: skip
        per = np.array([self._a_ap, self._aq, self._inv_2aq, self._akq, self._ap])
        return scalars, per

    def holding_pressure(self, force_n: np.ndarray) -> np.ndarray:
        """Load pressure (Pa) at which each cylinder pushes with ``force_n`` (N): F / A_p."""
        return np.asarray(force_n, dtype=float) / self.area_m2

    @property
    def current_a(self) -> np.ndarray:
        """Coil currents, A."""
        return np.array(self._i)

    @property
    def spool_m(self) -> np.ndarray:
        """Spool positions, m."""
        return np.array(self._x)

    @property
    def spool_velocity_m_s(self) -> np.ndarray:
        """Spool velocities, m/s."""
        return np.array(self._v)

    @property
    def pressure_pa(self) -> np.ndarray:
        """Load pressures p_L, Pa."""
        return np.array(self._p)

    @property
    def force_n(self) -> np.ndarray:
        """Forces of the last step, N (a copy)."""
        return self._force.copy()

    # ------------------------------------------------------------------- step
    def step(
        self,
        voltage_v: np.ndarray,
        piston_velocity_m_s: np.ndarray,
        piston_position_m: np.ndarray | None = None,
    ) -> np.ndarray:
        """Advance one physics step ``dt``; return the cylinder forces (N, + extends).

        Inputs shape (n,): valve voltages (V), piston velocities from the physics (m/s),
        piston positions (m; accepted for the interface — end stops are the physics' joint
        limits). Non-finite values or wrong shapes raise ``ValueError`` naming the argument.
        The returned array is owned by the bank and overwritten by the next step.
        """
        n = self.n
        u = _check_vector("voltage_v", voltage_v, n)
        v = _check_vector("piston_velocity_m_s", piston_velocity_m_s, n)
        if piston_position_m is not None:
            _check_vector("piston_position_m", piston_position_m, n)
        return self._advance(u, v)

    def step_unchecked(
        self,
        voltage_v: np.ndarray,
        piston_velocity_m_s: np.ndarray,
        piston_position_m: np.ndarray | None = None,
    ) -> np.ndarray:
        """:meth:`step` without input validation (hot path: inputs must be float arrays)."""
        return self._advance(voltage_v.tolist(), piston_velocity_m_s.tolist())

    def _advance(self, u: list[float], vp: list[float]) -> np.ndarray:
        out = self._force
        out[:] = self.advance_lists(u, vp)
        return out

    def advance_lists(self, u: list[float], vp: list[float]) -> list[float]:
        """The hot-path core of :meth:`step`: plain-Python float lists in and out.

        ``u`` valve voltages (V), ``vp`` piston velocities (m/s), each a list of
        :attr:`n` floats (not validated, not copied); returns a new list of the
        cylinder forces (N, + extends).  Unlike :meth:`step` it does not update
        :attr:`force_n`; call :meth:`set_force` with the last result when done.
        """
        a00, a10, a11, a12 = self._a00, self._a10, self._a11, self._a12
        a20, a21, a22 = self._a20, self._a21, self._a22
        b0, b1, b2 = self._b0, self._b1, self._b2
        ulim, ilim, xlim, ps = self._u_lim, self._i_lim, self._x_lim, self._ps
        ci, cx, cv, cp = self._i, self._x, self._v, self._p
        a_ap, aq, inv2aq, akq, ap = self._a_ap, self._aq, self._inv_2aq, self._akq, self._ap
        fc, inv_vf = self._fc, self._inv_vf
        sqrt = math.sqrt
        substeps = range(self.substeps)
        force = [0.0] * self.n
        for k in range(self.n):
            uk = u[k]
            if uk > ulim:
                uk = ulim
            elif uk < -ulim:
                uk = -ulim
            i, x, xd, p, vk = ci[k], cx[k], cv[k], cp[k], vp[k]
            bq_base, aqk, iq, aapk = akq[k], aq[k], inv2aq[k], a_ap[k]
            for _ in substeps:
                # electromagnet: exact ZOH, then current and spool saturation
                i, x, xd = (
                    a00 * i + b0 * uk,
                    a10 * i + a11 * x + a12 * xd + b1 * uk,
                    a20 * i + a21 * x + a22 * xd + b2 * uk,
                )
                if i > ilim:
                    i = ilim
                elif i < -ilim:
                    i = -ilim
                if x >= xlim:
                    x = xlim
                    if xd > 0.0:
                        xd = 0.0
                elif x <= -xlim:
                    x = -xlim
                    if xd < 0.0:
                        xd = 0.0
                # load pressure: implicit Euler, closed-form root in y
                if x >= 0.0:
                    q = p - aapk * vk
                    bq = bq_base * x
                    s = ps
                else:
                    q = aapk * vk - p
                    bq = -bq_base * x
                    s = -ps
                disc = bq * bq + 4.0 * aqk * (aqk - q)
                if disc <= 0.0:
                    p = s  # pushed beyond P_s even with the valve shut: relief
                else:
                    y = (sqrt(disc) - bq) * iq
                    p = s if y <= 0.0 else s * (1.0 - y * y)
                    if p > ps:
                        p = ps
                    elif p < -ps:
                        p = -ps
            ci[k], cx[k], cv[k], cp[k] = i, x, xd, p
            r = vk * inv_vf
            if r > 1.0:
                r = 1.0
            elif r < -1.0:
                r = -1.0
            force[k] = p * ap[k] - fc * r
        return force

    def set_force(self, force_n: Sequence[float] | np.ndarray) -> None:
        """Store ``force_n`` (N) as the forces of the last step (:attr:`force_n`); used by
        callers of :meth:`advance_lists`."""
        self._force[:] = force_n


class StandaloneCylinders:
    """The bank plus the paper's piston mechanics (eq. 38, K = 0) and inelastic end stops.

    ``m ẍ_p = p_L A_p − F_friction − B_m ẋ_p − F_L``, m from Table 2, semi-implicit Euler
    (as MuJoCo integrates) at ``h = dt/substeps``; piston position = cylinder length (m),
    kept inside ``geometry.stroke_range``: at a stop the position is clamped and an
    outward velocity set to 0 (inelastic; the pressure keeps its dynamics).
    """

    def __init__(
        self,
        dt: float,
        params: HydraulicParams = HYDRAULICS,
        assumptions: Assumptions = ASSUMPTIONS,
        mechanisms: Sequence[str] = MECHANISM_ORDER,
        geometry: Geometry = GEOMETRY,
        substeps: int = 1,
        friction: bool = True,
        damping_n_s_m: float = 0.0,
        end_stops: bool = True,
    ) -> None:
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        self.substeps = int(substeps)
        self.bank = CylinderBank(
            dt / self.substeps, params, assumptions, mechanisms, substeps=1, friction=friction
        )
        self.mechanisms = self.bank.mechanisms
        n = self.bank.n
        self.n = n
        self.h = self.bank.dt
        self.mass_kg = np.array([params.load_mass[m] for m in self.mechanisms])
        self.damping_n_s_m = float(damping_n_s_m)
        lo, hi = zip(*(geometry.stroke_range(m) for m in self.mechanisms), strict=True)
        big = math.inf
        self.x_min = np.array(lo) if end_stops else np.full(n, -big)
        self.x_max = np.array(hi) if end_stops else np.full(n, big)
        self.reset()

    def reset(
        self,
        position_m: np.ndarray | None = None,
        velocity_m_s: np.ndarray | None = None,
        pressure_pa: np.ndarray | None = None,
    ) -> None:
        """Set piston positions (m; default mid-stroke), velocities (m/s; 0), pressures (Pa)."""
        n = self.n
        if position_m is None:
            ends = np.isfinite(self.x_min) & np.isfinite(self.x_max)
            self.x = np.zeros(n)
            self.x[ends] = 0.5 * (self.x_min[ends] + self.x_max[ends])
        else:
            self.x = np.array(_check_vector("position_m", position_m, n))
        self.v = (
            np.zeros(n)
            if velocity_m_s is None
            else np.array(_check_vector("velocity_m_s", velocity_m_s, n))
        )
        self.bank.reset(pressure_pa)
        self.force = self.bank.force_n

    def energy_j(self, load_force_n: np.ndarray | float = 0.0) -> np.ndarray:
        """Stored energy per cylinder, J: ½ m v² + V_t p_L²/(8 β_e) + F_L·x (constant F_L)."""
        vt = np.array([self.bank.params.V_t[m] for m in self.mechanisms])
        p = self.bank.pressure_pa
        return (
            0.5 * self.mass_kg * self.v**2
            + vt * p**2 / (8.0 * self.bank.params.beta_e)
            + np.asarray(load_force_n, dtype=float) * self.x
        )

    def step(self, voltage_v: np.ndarray, load_force_n: np.ndarray | float = 0.0) -> np.ndarray:
        """Advance ``dt``; return piston positions (m). ``load_force_n`` (N) opposes extension."""
        n = self.n
        u = np.array(_check_vector("voltage_v", voltage_v, n))
        fl = np.broadcast_to(np.asarray(load_force_n, dtype=float), (n,))
        _check_vector("load_force_n", fl, n)
        h = self.h
        denom = 1.0 + h * self.damping_n_s_m / self.mass_kg
        for _ in range(self.substeps):
            f = self.bank.step_unchecked(u, self.v)
            self.v = (self.v + h * (f - fl) / self.mass_kg) / denom
            x = self.x + h * self.v
            over = x > self.x_max
            under = x < self.x_min
            if over.any() or under.any():
                x = np.minimum(np.maximum(x, self.x_min), self.x_max)
                self.v = np.where((over & (self.v > 0)) | (under & (self.v < 0)), 0.0, self.v)
            self.x = x
        self.force = self.bank.force_n
        return self.x.copy()
