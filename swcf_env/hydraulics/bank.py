"""Time-domain model of the six electro-hydraulic cylinders, two-way coupled with the physics.

States per cylinder (SI): coil current ``i`` (A), spool position ``x_v`` (m) and velocity
(m/s), load pressure ``p_L`` (Pa).  The chain (paper §3.1):

1. Command saturation ``|u| ≤ voltage_limit`` (V).
2. Electromagnet (eqs. 31–33), linear: ``L di/dt + R i = u``,
   ``m ẍ_v + B ẋ_v + (K_s + K_y) x_v = K_I i`` with ``B = 2 ξ_m ω_m m``, integrated
   **exactly** (zero-order hold on ``u``), then ``|i| ≤ current_limit`` and
   ``|x_v| ≤ spool_limit`` (inelastic spool stop).
3. Load pressure (eq. 37 with an orifice law in place of the linear eq. 36)::

       V_t/(4 β_e) · dp_L/dt = Q(x_v, p_L) − A_p ẋ_p − K_ce' p_L
       Q = K_q x_v sqrt((P_s − sgn(x_v) p_L)/P_s),    K_ce' = K_ce + leakage_coefficient

   which linearises at the null point to ``Q_L = K_q x_v − K_ce p_L`` as the paper's G2
   assumes; ``|p_L| ≤ P_s`` (cross-port relief).  Implicit Euler in ``p_L``, solved in
   closed form.
4. Force on the cylinder line ``F = p_L A_p − F_c·clip(ẋ_p / v_f, −1, 1)`` (N, + extends).

Coupling with the mechanics (one scheme, docs/hydraulics.md).  Within each physics step
``dt`` the bank **sub-cycles** the chain ``N`` times (``h = dt/N``, ``ω·h ≤ 0.1`` for the
stiffest oil column) against a *reduced mechanical model* of each cylinder: a mass
``m_k`` (the mass the mechanism reflects onto the cylinder) under the cylinder force and
a load ``F_e`` held over the step — leapfrog (velocity Verlet): pressures at the
sub-cycle ends, velocities at their midpoints.  The trapezoidal mean pressure over the
sub-cycles gives the force over the step.  The load is not known in advance, so
the force is handed to the physics as an **affine law in the end-of-step velocity**,
``F = ctrl + β·v_{n+1}``, from the exact sensitivities of the sub-cycle to ``F_e``
(:attr:`CylinderBank.beta_n_s_m`); MuJoCo's implicit integrator solves it together with
contacts and joints.  At the next step the measured ``v_{n+1}`` fixes ``F_e`` and the end
pressure of the step just taken (linear correction).  For a rigid load of mass ``m_k`` the
result is the sub-cycled trajectory itself, so the oil column keeps its physical damping
ξ_h (tests/test_hydraulic_rig.py) instead of the ≈ ω·dt/2 of a backward-Euler spring.

:func:`hydraulic_substep` is the one implementation of a step: numba compiles it for the
physics' control callback, and the same function runs as Python without numba.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.linalg import expm

from swcf_env.hydraulics.linear import omega_m
from swcf_env.params import (
    ASSUMPTIONS,
    CYLINDER_MECHANISMS,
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
    "hydraulic_substep",
]

MECHANISM_ORDER: tuple[str, ...] = CYLINDER_MECHANISMS
"""Fixed cylinder order of the bank (:data:`swcf_env.params.CYLINDER_MECHANISMS`)."""

SUBCYCLE_OMEGA_H = 0.1
"""Largest ω·h of the oil column per sub-cycle (rad); the leapfrog's frequency error is
≈ (ω h)²/24 = 4e-4."""
MAX_SUBCYCLES = 64
"""Cap on the sub-cycles per physics step."""

# rows of the state array (CylinderBank.state)
S_I, S_X, S_XD, S_P, S_FE, S_V0, S_PEND, S_F = range(8)
N_STATE = 8
# rows of the per-cylinder constants (CylinderBank.per)
C_HCA, C_AQ, C_INV2AQ, C_HCKQ, C_AP, C_HM, C_SV, C_SEND, C_BETA = range(9)
N_PER = 9
# scalar constants (CylinderBank.sc)
(K_A00, K_A10, K_A11, K_A12, K_A20, K_A21, K_A22, K_B0, K_B1, K_B2,
 K_ULIM, K_ILIM, K_XLIM, K_PS, K_FC, K_INVVF, K_NSUB) = range(17)  # fmt: skip
N_SC = 17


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


def hydraulic_substep(
    stroke: bool,
    qpos: np.ndarray,
    leg: np.ndarray,
    target: np.ndarray,
    gain: np.ndarray,
    vlim: float,
    volts: np.ndarray,
    override: np.ndarray,
    tvel: np.ndarray,
    ten: np.ndarray,
    ctrl: np.ndarray,
    act: np.ndarray,
    st: np.ndarray,
    per: np.ndarray,
    sc: np.ndarray,
) -> None:
    """One physics step of the six cylinders (the module docstring gives the scheme).

    Reads the piston velocities ``tvel[ten[k]]`` (m/s) at the start of the step; with a
    pending step (``st[S_PEND]``) first corrects its end pressure and load estimate by
    them.  Valve command: ``stroke`` True → the amplifier servo
    ``clip(gain·(target − qpos[leg]), ±vlim)`` (V, gain = K_e·sign(dθ/dL)), else
    ``volts``; a non-NaN ``override[k]`` replaces it (stuck valve).  Sub-cycles the chain
    and writes the constant part of the affine force law to ``ctrl[act[k]]`` (N; the
    physics adds ``β·v``).  ``st`` (8, n), ``per`` (9, n) and ``sc`` (17,) are
    :class:`CylinderBank`'s arrays; ``st`` is updated in place.
    """
    a00, a10, a11, a12 = sc[K_A00], sc[K_A10], sc[K_A11], sc[K_A12]
    a20, a21, a22 = sc[K_A20], sc[K_A21], sc[K_A22]
    b0, b1, b2 = sc[K_B0], sc[K_B1], sc[K_B2]
    ulim, ilim, xlim, ps = sc[K_ULIM], sc[K_ILIM], sc[K_XLIM], sc[K_PS]
    fc, inv_vf = sc[K_FC], sc[K_INVVF]
    nsub = int(sc[K_NSUB])
    inv_nsub = 1.0 / nsub
    for k in range(st.shape[1]):
        vk = tvel[ten[k]]
        p = st[S_P, k]
        fe = st[S_FE, k]
        if st[S_PEND, k] != 0.0:
            dfe = (vk - st[S_V0, k]) / per[C_SV, k]
            fe += dfe
            p += per[C_SEND, k] * dfe
            if p > ps:
                p = ps
            elif p < -ps:
                p = -ps
        if stroke:
            uk = (target[k] - qpos[leg[k]]) * gain[k]
            if uk > vlim:
                uk = vlim
            elif uk < -vlim:
                uk = -vlim
        else:
            uk = volts[k]
        ov = override[k]
        if ov == ov:  # not NaN: a stuck valve
            uk = ov
        if uk > ulim:
            uk = ulim
        elif uk < -ulim:
            uk = -ulim
        r = vk * inv_vf
        if r > 1.0:
            r = 1.0
        elif r < -1.0:
            r = -1.0
        fric = fc * r
        i, x, xd = st[S_I, k], st[S_X, k], st[S_XD, k]
        hca, aqk, iq, hckq = per[C_HCA, k], per[C_AQ, k], per[C_INV2AQ, k], per[C_HCKQ, k]
        ap, hm = per[C_AP, k], per[C_HM, k]
        load = fric + fe
        # velocity Verlet (leapfrog): the pressure at the sub-cycle ends, the model
        # velocity at their midpoints, half kicks at the step's two ends
        v = vk + 0.5 * hm * (ap * p - load)
        psum = 0.5 * p
        for s_ in range(nsub):
            x0 = x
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
            # load pressure: implicit Euler with the mid-step velocity and spool,
            # closed-form root
            xm = 0.5 * (x0 + x)
            if xm >= 0.0:
                q = p - hca * v
                bq = hckq * xm
                s = ps
            else:
                q = hca * v - p
                bq = -hckq * xm
                s = -ps
            disc = bq * bq + 4.0 * aqk * (aqk - q)
            if disc <= 0.0:
                p = s  # pushed beyond P_s even with the valve shut: relief
            else:
                y = (math.sqrt(disc) - bq) * iq
                p = s if y <= 0.0 else s * (1.0 - y * y)
                if p > ps:
                    p = ps
                elif p < -ps:
                    p = -ps
            # reduced mechanics: the piston under the new pressure and the held load
            if s_ < nsub - 1:
                v += hm * (ap * p - load)
                psum += p
            else:
                v += 0.5 * hm * (ap * p - load)
                psum += 0.5 * p
        force = ap * (psum * inv_nsub) - fric
        st[S_I, k], st[S_X, k], st[S_XD, k], st[S_P, k] = i, x, xd, p
        st[S_FE, k], st[S_V0, k], st[S_PEND, k], st[S_F, k] = fe, v, 1.0, force
        ctrl[act[k]] = force - per[C_BETA, k] * v


def _check_vector(name: str, value: object, n: int) -> np.ndarray:
    """Return ``value`` as a float array of shape (n,), finite, else raise ``ValueError``."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


class CylinderBank:
    """Six valve-controlled cylinders as one object (module docstring gives the model).

    ``dt`` physics step (s); ``model_mass_kg`` the reduced mechanical model's mass per
    cylinder (kg; default Table 2's load masses m1..m3; the physics passes the masses its
    mechanism reflects); ``friction`` False drops the seal friction; ``mechanisms`` the
    mechanism of each cylinder (default :data:`MECHANISM_ORDER`).
    """

    def __init__(
        self,
        dt: float,
        params: HydraulicParams = HYDRAULICS,
        assumptions: Assumptions = ASSUMPTIONS,
        mechanisms: Sequence[str] = MECHANISM_ORDER,
        friction: bool = True,
        model_mass_kg: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive finite time in s, got {dt!r}")
        self.mechanisms = tuple(check_mechanism(m) for m in mechanisms)
        self.n = n = len(self.mechanisms)
        self.dt = float(dt)
        self.params = params
        self.assumptions = assumptions
        if model_mass_kg is None:
            mass = np.array([params.load_mass[m] for m in self.mechanisms])
        else:
            mass = _check_vector("model_mass_kg", model_mass_kg, n)
            if not (mass > 0.0).all():
                raise ValueError(f"model_mass_kg must be > 0 kg, got {mass.tolist()}")
        self.model_mass_kg = mass
        """Mass of the reduced mechanical model per cylinder, kg."""
        ps = assumptions.supply_pressure
        if not ps > 0.0:
            raise ValueError("assumptions.supply_pressure must be > 0 Pa")
        self.area_m2 = np.array([params.A_p[m] for m in self.mechanisms])
        self._c = np.array([4.0 * params.beta_e / params.V_t[m] for m in self.mechanisms])
        omega = np.sqrt(self.area_m2**2 * self._c / mass)
        need = math.ceil(float(omega.max()) * dt / SUBCYCLE_OMEGA_H)
        self.substeps = int(min(MAX_SUBCYCLES, max(1, need)))
        """Sub-cycles of the chain per physics step."""
        h = self.dt / self.substeps
        self.h = h
        ad, bd = electromagnet_zoh(h, params)
        self.sc = np.zeros(N_SC)
        """Scalar constants of :func:`hydraulic_substep`."""
        self.sc[K_A00], self.sc[K_A10], self.sc[K_A11], self.sc[K_A12] = (
            ad[0, 0], ad[1, 0], ad[1, 1], ad[1, 2],
        )  # fmt: skip
        self.sc[K_A20], self.sc[K_A21], self.sc[K_A22] = ad[2, 0], ad[2, 1], ad[2, 2]
        self.sc[K_B0], self.sc[K_B1], self.sc[K_B2] = bd
        self.sc[K_ULIM] = assumptions.voltage_limit
        self.sc[K_ILIM] = assumptions.current_limit
        self.sc[K_XLIM] = assumptions.spool_limit
        self.sc[K_PS] = ps
        self.sc[K_FC] = assumptions.cylinder_friction if friction else 0.0
        self.sc[K_INVVF] = 1.0 / assumptions.cylinder_friction_velocity
        self.sc[K_NSUB] = self.substeps
        self.per = np.zeros((N_PER, n))
        """Per-cylinder constants of :func:`hydraulic_substep`."""
        self.per[C_AP] = self.area_m2
        self.per[C_HCA] = h * self._c * self.area_m2
        self.per[C_HCKQ] = h * self._c * params.K_q
        self.per[C_HM] = h / mass
        self._kce = params.K_ce + assumptions.leakage_coefficient
        self._extra_leak = np.zeros(n)
        self.state = np.zeros((N_STATE, n))
        """Hydraulic state (rows S_I … S_F of this module), updated in place."""
        self._pressure_constants()
        self.reset()

    def _pressure_constants(self) -> None:
        """Constants that depend on P_s and the leakage, and the sub-cycle's sensitivities
        to the load (:attr:`beta_n_s_m`)."""
        ps = self.sc[K_PS]
        h, n = self.h, self.n
        kce = self._kce + self._extra_leak
        hc = h * self._c
        self.per[C_AQ] = ps * (1.0 + hc * kce)
        self.per[C_INV2AQ] = 0.5 / self.per[C_AQ]
        # derivative of the sub-cycle w.r.t. the held load F_e (linear part: valve shut)
        hca, hm, ap = self.per[C_HCA], self.per[C_HM], self.per[C_AP]
        dp, dpsum = np.zeros(n), np.zeros(n)
        dv = -0.5 * hm  # the first half kick (dp = 0 at the step's start)
        for s_ in range(self.substeps):
            dp = (dp - hca * dv) / (1.0 + hc * kce)
            w = 1.0 if s_ < self.substeps - 1 else 0.5
            dv = dv + w * hm * (ap * dp - 1.0)
            dpsum = dpsum + w * dp
        self.per[C_SV] = dv
        self.per[C_SEND] = dp
        self.per[C_BETA] = ap * (dpsum / self.substeps) / dv

    @property
    def beta_n_s_m(self) -> np.ndarray:
        """Velocity coefficient β of the force law ``F = ctrl + β·v_{n+1}``, N·s/m (< 0)."""
        return self.per[C_BETA].copy()

    # ------------------------------------------------------------------ faults
    @property
    def supply_pressure_pa(self) -> float:
        """The supply pressure the bank runs at now, Pa."""
        return float(self.sc[K_PS])

    @property
    def extra_leakage_m3_s_pa(self) -> np.ndarray:
        """Extra laminar leakage per cylinder on top of K_ce', m³/(s·Pa) (a fault; 0)."""
        return self._extra_leak.copy()

    def set_supply_pressure(self, pressure_pa: float) -> None:
        """Run at supply pressure ``pressure_pa`` (Pa, > 0) from the next step on (a
        supply-pressure fault); load pressures beyond the new ±P_s are cut to it (relief)."""
        ps = float(pressure_pa)
        if not (ps > 0.0 and math.isfinite(ps)):
            raise ValueError(f"supply pressure must be finite and > 0 Pa, got {pressure_pa!r}")
        self.sc[K_PS] = ps
        np.clip(self.state[S_P], -ps, ps, out=self.state[S_P])
        self._pressure_constants()

    def set_extra_leakage(self, leakage_m3_s_pa: Sequence[float] | np.ndarray) -> None:
        """Add a laminar leak ``leakage_m3_s_pa[k]`` (m³/(s·Pa), ≥ 0) to cylinder ``k``'s
        K_ce' (a leaking-seal fault): at load pressure p_L it bleeds ``leakage·p_L`` m³/s
        more.  :attr:`beta_n_s_m` changes with it (the caller updates the physics)."""
        extra = _check_vector("leakage_m3_s_pa", leakage_m3_s_pa, self.n)
        if (extra < 0.0).any():
            raise ValueError(f"leakage_m3_s_pa must be ≥ 0 m³/(s·Pa), got {extra.tolist()}")
        self._extra_leak = extra
        self._pressure_constants()

    # ------------------------------------------------------------------ state
    def reset(self, pressure_pa: np.ndarray | None = None) -> None:
        """Zero current, spool and load estimate, no pending step; set the load pressure
        (Pa, clipped to ±P_s; default 0).  ``pressure_pa = F / A_p`` (:meth:`holding_pressure`)
        starts the cylinders holding a load."""
        self.state[:] = 0.0
        if pressure_pa is not None:
            ps = self.sc[K_PS]
            self.state[S_P] = np.clip(_check_vector("pressure_pa", pressure_pa, self.n), -ps, ps)
            self.state[S_FE] = self.state[S_P] * self.area_m2
        self.state[S_F] = self.state[S_P] * self.area_m2

    def state_array(self) -> np.ndarray:
        """A copy of the (8, n) state (see :attr:`state`)."""
        return self.state.copy()

    def load_state_array(self, state: np.ndarray) -> None:
        """Set the state from an (8, n) array as :meth:`state_array` returns it."""
        self.state[:] = state

    def holding_pressure(self, force_n: np.ndarray) -> np.ndarray:
        """Load pressure (Pa) at which each cylinder pushes with ``force_n`` (N): F / A_p."""
        return np.asarray(force_n, dtype=float) / self.area_m2

    def step(self, voltage_v: np.ndarray, piston_velocity_m_s: np.ndarray) -> np.ndarray:
        """One physics step with the valves at ``voltage_v`` (V) and the pistons measured at
        ``piston_velocity_m_s`` (m/s) at its start; returns the mean cylinder forces over the
        step at the predicted end velocity, N (+ extends).  Inputs of shape (n,), finite,
        else ``ValueError`` naming the argument (the state is then unchanged)."""
        u = _check_vector("voltage_v", voltage_v, self.n)
        v = _check_vector("piston_velocity_m_s", piston_velocity_m_s, self.n)
        idx = np.arange(self.n)
        zero = np.zeros(self.n)
        hydraulic_substep(
            False, zero, idx, zero, zero, 0.0, u, np.full(self.n, np.nan), v, idx,
            np.zeros(self.n), idx, self.state, self.per, self.sc,
        )  # fmt: skip
        return self.force_n

    @property
    def current_a(self) -> np.ndarray:
        """Coil currents, A."""
        return self.state[S_I].copy()

    @property
    def spool_m(self) -> np.ndarray:
        """Spool positions, m."""
        return self.state[S_X].copy()

    @property
    def spool_velocity_m_s(self) -> np.ndarray:
        """Spool velocities, m/s."""
        return self.state[S_XD].copy()

    @property
    def pressure_pa(self) -> np.ndarray:
        """Load pressures p_L at the end of the last sub-cycled step, Pa."""
        return self.state[S_P].copy()

    @property
    def load_estimate_n(self) -> np.ndarray:
        """Load force on each piston estimated from the last step, N (+ opposes extension)."""
        return self.state[S_FE].copy()

    @property
    def force_n(self) -> np.ndarray:
        """Mean cylinder force over the last step at the predicted velocity, N (+ extends)."""
        return self.state[S_F].copy()


class StandaloneCylinders:
    """The bank driving six rigid pistons of Table 2's masses (eq. 38, K = 0), end stops.

    Each physics step ``h = dt/substeps`` applies the bank's force law
    ``F = ctrl + β·v_{n+1}`` implicitly (semi-implicit Euler, as MuJoCo's implicit
    integrator does): ``m (v_{n+1} − v_n)/h = F − B_m v_{n+1} − F_L``.  Piston position =
    cylinder length (m), kept inside ``geometry.stroke_range``: at a stop the position is
    clamped and an outward velocity set to 0.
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
        self.bank = CylinderBank(dt / self.substeps, params, assumptions, mechanisms, friction)
        self.mechanisms = self.bank.mechanisms
        n = self.bank.n
        self.n = n
        self.h = self.bank.dt
        self.mass_kg = np.array([params.load_mass[m] for m in self.mechanisms])
        self.damping_n_s_m = float(damping_n_s_m)
        lo, hi = zip(*(geometry.stroke_range(m) for m in self.mechanisms), strict=True)
        self.x_min = np.array(lo) if end_stops else np.full(n, -math.inf)
        self.x_max = np.array(hi) if end_stops else np.full(n, math.inf)
        self._idx = np.arange(n)
        self._ctrl = np.zeros(n)
        self._nan = np.full(n, np.nan)
        self._zero = np.zeros(n)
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
            self.x = _check_vector("position_m", position_m, n).copy()
        if velocity_m_s is None:
            self.v = np.zeros(n)
        else:
            self.v = _check_vector("velocity_m_s", velocity_m_s, n).copy()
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
        u = _check_vector("voltage_v", voltage_v, n)
        fl = np.broadcast_to(np.asarray(load_force_n, dtype=float), (n,))
        fl = _check_vector("load_force_n", fl, n)
        h, m, bank = self.h, self.mass_kg, self.bank
        beta = bank.per[C_BETA]
        for _ in range(self.substeps):
            hydraulic_substep(
                False, self._zero, self._idx, self._zero, self._zero, 0.0, u, self._nan,
                self.v, self._idx, self._ctrl, self._idx, bank.state, bank.per, bank.sc,
            )  # fmt: skip
            self.v = (self.v + h * (self._ctrl - fl) / m) / (
                1.0 + h * (self.damping_n_s_m - beta) / m
            )
            x = self.x + h * self.v
            over = x > self.x_max
            under = x < self.x_min
            if over.any() or under.any():
                x = np.minimum(np.maximum(x, self.x_min), self.x_max)
                self.v = np.where((over & (self.v > 0)) | (under & (self.v < 0)), 0.0, self.v)
            self.x = x
        self.force = bank.force_n
        return self.x.copy()
