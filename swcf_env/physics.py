"""The physics layer: the MuJoCo chassis coupled two-way with the hydraulic bank.

One :class:`ChassisPhysics` owns the ``MjModel``/``MjData``, the name handles and
the :class:`~swcf_env.hydraulics.bank.CylinderBank`.  Each MuJoCo substep it

1. reads the six cylinder lengths and velocities from the tendons,
2. forms the valve voltage — either given directly (``"valve"`` mode) or by the
   amplifier servo ``u = K_e·s·(θ_target − θ)`` (``"stroke"`` mode: the paper's
   open loop θ/Θ = K_e·G1·G2·k closed with unity feedback; ``s`` is the sign of
   dθ/dL so that a positive error always extends the right way),
3. advances the coil, spool and pressure states with the piston velocity from
   MuJoCo, and
4. applies the resulting cylinder force along the cylinder (tendon actuator)
   before ``mj_step``.

Implicit coupling. Computing the force from the pressure at the start of a step and
holding it over the step (explicit coupling) integrates the oil column — a stiff
spring, 4β_e A_p²/V_t = 2–8·10⁷ N/m — explicitly: with the light leg modes of the
model it is unstable at 1 ms and only stable near 0.25 ms.  We apply the oil
spring implicitly instead: the bank advances the pressure with the velocity ẋ_n at
the start of the step, and the part of the force that the *next* velocity changes,
−k_v·ẋ_{n+1} with ``k_v = A_p²·c·dt/(1 + c·dt·K_ce)`` (the bank's
:attr:`velocity_stiffness_n_s_m`, c = 4β_e/V_t), is an affine velocity bias of the
cylinder actuator that MuJoCo's ``implicitfast`` integrator treats implicitly.  The
force over step n is then the pressure force at the step's end,
F ≈ A_p·p(x_{n+1}) — backward Euler for the oil spring — stable at 1 ms and 2 ms;
its numerical damping is ≈ ω·dt/2 on modes near ω, the usual price of an implicit
scheme, and vanishes for slow motion.

No task logic (reward, success) lives here.
"""

from __future__ import annotations

import math
import os

import mujoco
import numpy as np

from swcf_env import kinematics as kin
from swcf_env._numba import enabled as numba_enabled
from swcf_env.hydraulics.bank import CylinderBank
from swcf_env.hydraulics.transfer import amplifier_gain
from swcf_env.model.builder import build_model
from swcf_env.model.handles import ChassisHandles, wheel_normal_forces
from swcf_env.params import ASSUMPTIONS, HYDRAULICS, Assumptions, HydraulicParams

CYLINDER_MECHANISMS: tuple[str, ...] = ("AC", "AC", "DF", "DF", "KL", "KL")
"""Mechanism of each of the six cylinders, in the project's cylinder order
(AC left, AC right, DF left, DF right, KL left, KL right)."""


BACKENDS = ("auto", "numba", "python", "reference")
"""Substep-loop implementations of :class:`ChassisPhysics` (see its ``backend``)."""
MAX_TIMESTEP = 0.004
"""Largest physics timestep the implicit coupling is offered at, s (checked stable:
1 ms default, 2 ms by the held-pose test; see docs/scaling.md)."""


class PhysicsDivergedError(RuntimeError):
    """The MuJoCo state became non-finite or MuJoCo flagged an instability."""


class ChassisPhysics:
    """MuJoCo chassis + hydraulic bank, stepped together (SI units throughout)."""

    def __init__(
        self,
        terrain: object,
        *,
        frame_skip: int,
        assumptions: Assumptions = ASSUMPTIONS,
        hydraulics: HydraulicParams = HYDRAULICS,
        timestep: float | None = None,
        backend: str = "auto",
    ) -> None:
        self.assumptions = assumptions
        self.hydraulics = hydraulics
        self.terrain = terrain
        self.frame_skip = int(frame_skip)
        self.model = build_model(
            terrain, assumptions=assumptions, timestep=check_timestep(timestep)
        )
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.backend = backend
        """Substep loop: ``"reference"`` (:meth:`_advance_reference`, plain numpy),
        ``"python"`` (:meth:`_advance_fast`, fused Python floats), ``"numba"`` (the same
        loop compiled, with ``mj_step`` called from it; needs the optional ``numba``) or
        ``"auto"`` (numba if it imports and ``SWCF_NUMBA`` is not ``0``, else python).  All
        give the same trajectory (tests/test_fast_path.py)."""
        self.data = mujoco.MjData(self.model)
        self.handles = ChassisHandles(self.model)
        self.rebuild_bank(hydraulics, assumptions)
        h = self.handles
        self._ten = np.asarray(h.cyl_tendon_ids)
        self._cyl_act = np.asarray(h.cyl_actuator_ids)
        self._drive_act = np.asarray(h.drive_actuator_ids)
        self._leg_qpos = np.asarray(h.leg_qpos_adr)
        self.ke = np.array([amplifier_gain(m, hydraulics) for m in CYLINDER_MECHANISMS])
        self.cylinders = kin.CylinderMap(CYLINDER_MECHANISMS)
        """Vectorised cosine law and stroke/angle ranges of the six cylinders."""
        self.direction = self.cylinders.direction  # dθ/dL > 0 for AC and DF, < 0 for KL
        self.stroke_min = self.cylinders.length_min
        self.stroke_max = self.cylinders.length_max
        self.angle_min = self.cylinders.angle_min
        self.angle_max = self.cylinders.angle_max
        self.voltage_limit = assumptions.voltage_limit
        self.voltage = np.zeros(6)
        self.target_angle = np.zeros(6)
        self.wheel_speed_cmd = np.full(6, assumptions.wheel_speed)
        self._ustroke = np.zeros(6)
        self._touch = np.asarray(h.touch_sensor_adr)
        self._force_sum = np.zeros(6)
        self._force_mean = np.zeros(6)
        # fast path: contiguous index blocks as slices (views of MjData, no fancy indexing)
        self._ten_sl = _as_slice(self._ten)
        self._act_sl = _as_slice(self._cyl_act)
        self._touch_sl = _as_slice(self._touch)
        self._drive_sl = _as_slice(self._drive_act)
        self._leg_list: list[int] = [int(i) for i in self._leg_qpos]
        # views of MjData made once (its buffers live as long as the MjData)
        d = self.data
        self._v_frame_xmat = d.xmat[h.frame_body_id]
        self._v_com = d.subtree_com[h.frame_body_id]
        self._v_base = d.site_xpos[h.base_site_id]
        self._v_ten_len = d.ten_length[self._ten_sl] if self._ten_sl is not None else None
        W = mujoco.mjtWarning
        self._bad_warnings = tuple(
            (int(w), name)
            for w, name in (
                (W.mjWARN_BADQACC, "bad accelerations (mjWARN_BADQACC)"),
                (W.mjWARN_BADQVEL, "a non-finite or huge velocity (mjWARN_BADQVEL)"),
                (W.mjWARN_BADQPOS, "a non-finite or huge position (mjWARN_BADQPOS)"),
                (W.mjWARN_BADCTRL, "a non-finite control (mjWARN_BADCTRL)"),
            )
        )
        self._valve_override: tuple[tuple[int, float], ...] = ()
        self._gain = self.ke * self.direction
        self._reset_cache: tuple | None = None
        self.ctrl_log: list[np.ndarray] | None = None
        """If a list, the reference loop appends each substep's ``ctrl`` (copy) to it —
        to replay the same controls with plain ``mj_step`` (benchmarks/run.py)."""
        self._kbank: CylinderBank | None = None
        self._kforce = np.zeros(6)
        self._kviews: tuple | None = None

    def rebuild_bank(self, hydraulics: HydraulicParams, assumptions: Assumptions) -> None:
        """Replace the hydraulic bank (e.g. for randomised supply pressure or βe)."""
        self.bank = CylinderBank(
            dt=self.model.opt.timestep, params=hydraulics, assumptions=assumptions
        )
        act = np.asarray(self.handles.cyl_actuator_ids)
        self.model.actuator_biastype[act] = mujoco.mjtBias.mjBIAS_AFFINE
        self.model.actuator_biasprm[act, :] = 0.0
        self._sync_velocity_stiffness()

    def _sync_velocity_stiffness(self) -> None:
        """Copy the bank's implicit velocity stiffness (N·s/m) into the actuator biases and
        drop the compiled kernel's cached bank constants."""
        kv = self.bank.velocity_stiffness_n_s_m
        self._kv = kv
        self.model.actuator_biasprm[np.asarray(self.handles.cyl_actuator_ids), 2] = -kv
        self._kbank = None

    # ------------------------------------------------------------------ fault hooks
    def set_valve_override(self, voltage_v: np.ndarray | None) -> None:
        """Hold valve ``k`` at ``voltage_v[k]`` (V) whatever the command, for the entries
        that are not NaN (a stuck valve; ``None`` clears).  Honoured by the ``"python"``
        and ``"reference"`` loops; while one is set, ``"numba"`` runs the python loop
        (:attr:`active_backend`)."""
        if voltage_v is None:
            self._valve_override = ()
            return
        v = np.asarray(voltage_v, dtype=float)
        if v.shape != (6,):
            raise ValueError(f"voltage_v must have shape (6,), got {v.shape}")
        self._valve_override = tuple((k, float(x)) for k, x in enumerate(v) if not math.isnan(x))

    @property
    def valve_override(self) -> np.ndarray:
        """Per-cylinder valve voltage override, V (NaN: none)."""
        out = np.full(6, np.nan)
        for k, v in self._valve_override:
            out[k] = v
        return out

    def set_supply_pressure(self, pressure_pa: float) -> None:
        """Run the bank at supply pressure ``pressure_pa`` (Pa) from now on (a fault;
        all backends: it is a bank constant)."""
        self.bank.set_supply_pressure(pressure_pa)
        self._kbank = None

    def set_extra_leakage(self, leakage_m3_s_pa: np.ndarray) -> None:
        """Extra leakage per cylinder, m³/(s·Pa) (a fault; all backends)."""
        self.bank.set_extra_leakage(leakage_m3_s_pa)
        self._sync_velocity_stiffness()

    def clear_faults(self) -> None:
        """Undo every fault hook: no valve override, the bank's nominal supply pressure,
        no extra leakage (bitwise the fault-free constants)."""
        self._valve_override = ()
        bank = self.bank
        if bank.supply_pressure_pa != bank.assumptions.supply_pressure:
            bank.set_supply_pressure(bank.assumptions.supply_pressure)
            self._kbank = None
        if any(bank._extra_leak):
            self.set_extra_leakage(np.zeros(bank.n))

    # ------------------------------------------------------------------ state
    def reset(self, settle_s: float = 0.3) -> None:
        """Initial pose on the ground, cylinders holding it, then ``settle_s`` of settling.

        Deterministic, so the settled state is cached: a later reset with the same model
        parameters (:meth:`_reset_key`), bank constants and ``settle_s`` copies it back
        (``mj_copyData``: every MjData field, bit for bit) instead of simulating again.
        """
        key = self._reset_key(settle_s)
        cache = self._reset_cache
        if cache is not None and cache[0] == key:
            _, snap, bank_state, bank_force, target, fmean = cache
            mujoco.mj_copyData(self.data, self.model, snap)
            self.bank.reset()
            self.bank.load_state_array(bank_state)
            self.bank.set_force(bank_force)
            self.target_angle[:] = target
            self._force_mean[:] = fmean
            self._force_sum[:] = 0.0
            self.wheel_speed_cmd[:] = self.assumptions.wheel_speed
            return
        self._reset_uncached(settle_s)
        snap = mujoco.MjData(self.model)
        mujoco.mj_copyData(snap, self.model, self.data)
        self._reset_cache = (
            key,
            snap,
            self.bank.state_array(),
            self.bank.force_n.tolist(),
            self.target_angle.copy(),
            self._force_mean.copy(),
        )

    def _reset_key(self, settle_s: float) -> tuple:
        """What the settled state depends on: ``settle_s``, the bank's constants and the
        model fields an env changes between episodes (friction, masses, inertias,
        actuator and solver parameters)."""
        m = self.model
        sc, per = self.bank.kernel_constants()
        parts = (
            m.opt.timestep, m.opt.gravity, m.geom_friction, m.geom_solref, m.geom_solimp,
            m.geom_size, m.body_mass, m.body_inertia, m.body_ipos, m.actuator_biasprm,
            m.actuator_gainprm, m.actuator_forcerange, m.dof_damping, m.jnt_range, sc, per,
        )  # fmt: skip
        blob = b"".join(np.ascontiguousarray(x).tobytes() for x in parts)
        return (float(settle_s), id(m), self.backend, blob)

    def _reset_uncached(self, settle_s: float) -> None:
        """The simulated reset (pose, bank, ``settle_s`` of stroke-mode settling)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self.handles.set_initial_pose(m, d)  # not the module helper: it caches models
        self.bank.reset()
        mujoco.mj_forward(m, d)
        self.target_angle[:] = d.qpos[self._leg_qpos]
        self.wheel_speed_cmd[:] = 0.0
        n = int(round(settle_s / m.opt.timestep))
        if n:
            self.advance(n, mode="stroke")
        self.wheel_speed_cmd[:] = self.assumptions.wheel_speed

    @property
    def time(self) -> float:
        """Simulation time, s."""
        return float(self.data.time)

    def cylinder_lengths(self) -> np.ndarray:
        """Six cylinder lengths (m), cylinder order."""
        if self._v_ten_len is not None:
            return self._v_ten_len.copy()
        return self.data.ten_length[self._ten].copy()

    def cylinder_lengths_list(self) -> list[float]:
        """:meth:`cylinder_lengths` as a list of floats."""
        if self._v_ten_len is not None:
            return self._v_ten_len.tolist()
        return self.data.ten_length[self._ten].tolist()

    def cylinder_velocities(self) -> np.ndarray:
        """Six cylinder extension rates (m/s)."""
        return self.data.ten_velocity[self._ten].copy()

    def leg_angles(self) -> np.ndarray:
        """θ1 L/R, θ3 L/R, θ9 L/R (rad), the paper's angles."""
        return self.data.qpos[self._leg_qpos].copy()

    def cylinder_forces(self) -> np.ndarray:
        """Force each cylinder applied along its line over the last step (N, + extends)."""
        return self.data.actuator_force[self._cyl_act].copy()

    def wheel_normal_forces(self) -> np.ndarray:
        """Normal contact force per wheel (N), front L/R, middle L/R, rear L/R: the mean
        over the substeps of the last :meth:`advance` (a wheel-load cell's reading over
        the control period; single substeps toggle as rigid tyres micro-bounce)."""
        return self._force_mean.copy()

    def wheel_normal_forces_now(self) -> np.ndarray:
        """Instantaneous normal contact force per wheel (N), from the contact list."""
        return wheel_normal_forces(self.model, self.data)

    def frame_rpy(self) -> np.ndarray:
        """Frame roll, pitch, yaw (rad), ZYX convention, MuJoCo axes."""
        return np.array(self.frame_rpy_floats())

    def frame_rpy_floats(self) -> tuple[float, float, float]:
        """:meth:`frame_rpy` as three floats (roll, pitch, yaw), rad."""
        r = self._v_frame_xmat.tolist()  # the 3 × 3 rotation, row-major
        roll = math.atan2(r[7], r[8])
        pitch = math.asin(max(-1.0, min(1.0, -r[6])))
        yaw = math.atan2(r[3], r[0])
        return roll, pitch, yaw

    def base_position(self) -> np.ndarray:
        """World position of the paper's base origin (m)."""
        return self._v_base.copy()

    def com_position(self) -> np.ndarray:
        """Whole-chassis centre of mass (m), world frame."""
        return self._v_com.copy()

    def com_height(self) -> float:
        """World z of the whole-chassis centre of mass, m."""
        return float(self._v_com[2])

    def lengths_to_angles(self, length_m: np.ndarray) -> np.ndarray:
        """Leg angles (rad) of six cylinder lengths (m, cylinder order), each length clipped
        to its stroke first (:meth:`swcf_env.kinematics.CylinderMap.to_angles`)."""
        return self.cylinders.to_angles(length_m)

    def check_finite(self) -> None:
        """Raise :class:`PhysicsDivergedError` on a non-finite state or MuJoCo warning."""
        d = self.data
        # a NaN/inf entry makes the sum non-finite: the exact check runs only then
        if not math.isfinite(float(d.qpos.sum()) + float(d.qvel.sum())) and not (
            np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
        ):
            raise PhysicsDivergedError("non-finite MuJoCo state")
        if not math.isfinite(sum(self.bank._p)):
            raise PhysicsDivergedError("non-finite hydraulic pressure")
        # MuJoCo resets a non-finite state to qpos0 itself (auto-reset) and only leaves a
        # warning behind: any of these means the trajectory broke off
        counts = d.warning.number.tolist()
        for idx, what in self._bad_warnings:
            if counts[idx] > 0:
                raise PhysicsDivergedError(f"MuJoCo reported {what}")

    # ------------------------------------------------------------------ stepping
    def advance(self, n: int, mode: str) -> None:
        """Run ``n`` MuJoCo substeps with the hydraulics in the loop.

        ``mode="stroke"``: the amplifier servo tracks :attr:`target_angle` (rad);
        ``mode="valve"``: :attr:`voltage` (V) drives the valves directly.  Runs the fused
        fast path (:meth:`_advance_fast`) unless :attr:`reference` is set or the model's
        index blocks are not contiguous; then the plain :meth:`_advance_reference`.
        """
        b = self.active_backend
        if self.ctrl_log is not None:
            b = "reference"
        if b == "numba":
            # the kernel returns the sum of qpos, qvel and the pressures, NaN on a bad
            # MuJoCo warning: finite means check_finite would pass
            if not math.isfinite(self._advance_numba(n, mode)):
                self.check_finite()
            return
        if b == "python":
            self._advance_fast(n, mode)
        else:
            self._advance_reference(n, mode)
        self.check_finite()

    @property
    def active_backend(self) -> str:
        """The substep loop :meth:`advance` runs: ``"numba"``, ``"python"`` or
        ``"reference"`` (:attr:`backend` resolved; the fast loops need the cylinder
        tendons, actuators and touch sensors as contiguous index blocks)."""
        if self.backend == "reference" or None in (self._ten_sl, self._act_sl, self._touch_sl):
            return "reference"
        if self.backend in ("auto", "numba") and fused_kernel() is not None:
            return "python" if self._valve_override else "numba"
        if self.backend == "numba":
            raise RuntimeError("backend='numba' needs numba (pip install numba)")
        return "python"

    def _advance_reference(self, n: int, mode: str) -> None:
        """The substep loop written plainly with numpy (the reference for the fast path)."""
        m, d, bank = self.model, self.data, self.bank
        ten, leg, act = self._ten, self._leg_qpos, self._cyl_act
        d.ctrl[self._drive_act] = self.wheel_speed_cmd
        stroke = mode == "stroke"
        gain = self.ke * self.direction
        u = self._ustroke
        vlim = self.voltage_limit
        fsum, touch, sensordata = self._force_sum, self._touch, d.sensordata
        fsum[:] = 0.0
        for _ in range(n):
            if stroke:
                np.subtract(self.target_angle, d.qpos[leg], out=u)
                u *= gain
                np.clip(u, -vlim, vlim, out=u)
                volts = u
            else:
                volts = self.voltage
            if self._valve_override:
                volts = volts.copy()
                for k, v in self._valve_override:
                    volts[k] = v
            vel = d.ten_velocity[ten]
            force = bank.step_unchecked(volts, vel)
            d.ctrl[act] = force
            if self.ctrl_log is not None:
                self.ctrl_log.append(d.ctrl.copy())
            mujoco.mj_step(m, d)
            fsum += sensordata[touch]
        if n:
            np.multiply(fsum, 1.0 / n, out=self._force_mean)

    def _advance_fast(self, n: int, mode: str) -> None:
        """The same loop as :meth:`_advance_reference`, with the same floating-point
        operations in the same order, but plain-Python floats: per substep one ``tolist``
        of ``qpos`` (stroke mode) and of the six tendon velocities (slice views made once),
        the servo fused into a list, the bank's :meth:`CylinderBank.advance_lists`, one
        slice write of ``ctrl`` and an in-place add of the touch sensors: no fancy
        indexing and no array allocation per substep."""
        m, d, bank = self.model, self.data, self.bank
        d.ctrl[self._drive_act] = self.wheel_speed_cmd
        qpos = d.qpos
        tvel = d.ten_velocity[self._ten_sl]
        ctrl = d.ctrl[self._act_sl]
        touch = d.sensordata[self._touch_sl]
        fsum = self._force_sum
        fsum[:] = 0.0
        add = np.add
        step = bank.advance_lists
        mj_step = mujoco.mj_step
        vlim = float(self.voltage_limit)
        nvlim = -vlim
        force: list[float] | None = None
        override = self._valve_override
        if mode == "stroke":
            servo = tuple(
                zip(self._leg_list, self.target_angle.tolist(), self._gain.tolist(), strict=True)
            )
            for _ in range(n):
                q = qpos.tolist()
                u = []
                for j, t, g in servo:
                    e = (t - q[j]) * g
                    u.append(vlim if e > vlim else (nvlim if e < nvlim else e))
                if override:
                    for k, v in override:
                        u[k] = v
                force = step(u, tvel.tolist())
                ctrl[:] = force
                mj_step(m, d)
                add(fsum, touch, out=fsum)
        else:
            volts = self.voltage.tolist()
            for k, v in override:
                volts[k] = v
            for _ in range(n):
                force = step(volts, tvel.tolist())
                ctrl[:] = force
                mj_step(m, d)
                add(fsum, touch, out=fsum)
        if force is not None:
            bank.set_force(force)
            np.multiply(fsum, 1.0 / n, out=self._force_mean)

    def _advance_numba(self, n: int, mode: str) -> float:
        """:meth:`_advance_fast` compiled by numba (:func:`_fused_substeps`): one call per
        control step runs all ``n`` substeps, ``mj_step`` included.  Returns the kernel's
        health sum (finite: the state is finite and MuJoCo raised no bad warning)."""
        kernel, fptr = fused_kernel()  # type: ignore[misc]
        bank = self.bank
        kv = self._kviews
        if kv is None:
            kv = self._kviews = self._kernel_views()
        drive, qpos, qvel, tvel, ctrl, touch, warn, maddr, daddr = kv
        if drive is None:  # the drive actuators are not one contiguous block
            self.data.ctrl[self._drive_act] = self.wheel_speed_cmd
        else:
            drive[:] = self.wheel_speed_cmd
        if bank is not self._kbank:
            self._kbank = bank
            self._ksc, self._kper = bank.kernel_constants()
        state = bank.state_array()
        force = self._kforce
        health = kernel(
            fptr, maddr, daddr, int(n), mode == "stroke",
            qpos, self._leg_qpos, self.target_angle, self._gain, float(self.voltage_limit),
            self.voltage, tvel, ctrl, touch, self._force_sum, state, self._kper, self._ksc,
            force, qvel, warn, self._force_mean,
        )  # fmt: skip
        bank.load_state_array(state)
        if n:
            bank.set_force(force)
        return health

    def _kernel_views(self) -> tuple:
        """Views of this physics' MjData the kernel reads and writes (made once: the
        buffers live as long as the MjData) and the model/data addresses."""
        d = self.data
        drive = d.ctrl[self._drive_sl] if self._drive_sl is not None else None
        warn_ids = [idx for idx, _ in self._bad_warnings]
        lo, hi = min(warn_ids), max(warn_ids) + 1
        if hi - lo != len(warn_ids):  # pragma: no cover - MuJoCo's enum has them adjacent
            raise RuntimeError("bad-warning indices are not contiguous")
        return (
            drive, d.qpos, d.qvel, d.ten_velocity[self._ten_sl], d.ctrl[self._act_sl],
            d.sensordata[self._touch_sl], d.warning.number[lo:hi], self.model._address,
            d._address,
        )  # fmt: skip


def _fused_substeps(
    fptr: int,
    mptr: int,
    dptr: int,
    n: int,
    stroke: bool,
    qpos: np.ndarray,
    leg: np.ndarray,
    target: np.ndarray,
    gain: np.ndarray,
    vlim: float,
    volts: np.ndarray,
    tvel: np.ndarray,
    ctrl: np.ndarray,
    touch: np.ndarray,
    fsum: np.ndarray,
    st: np.ndarray,
    per: np.ndarray,
    sc: np.ndarray,
    force: np.ndarray,
    qvel: np.ndarray,
    warn: np.ndarray,
    fmean: np.ndarray,
) -> float:  # pragma: no cover - compiled by numba (fused_kernel), never run as Python
    """``n`` substeps of servo + bank + ``mj_step`` + touch sum, for numba.

    Line by line the float operations of :meth:`ChassisPhysics._advance_reference` and
    :meth:`CylinderBank.advance_lists` (same order, no fast-math), on the bank's state
    array ``st`` (4, 6) and constants ``per``/``sc`` (:meth:`CylinderBank.kernel_constants`);
    ``qpos``, ``qvel``, ``tvel``, ``ctrl``, ``touch`` and ``warn`` (MuJoCo's counts of the
    bad warnings) are views of the MjData at ``dptr``.  Zeroes ``fsum`` first, writes the
    substep mean of the touch sensors to ``fmean`` (``n > 0``) and returns the health
    sum: qpos + qvel + pressures summed, NaN if a bad warning was counted.
    """
    for k in range(fsum.shape[0]):
        fsum[k] = 0.0
    a00, a10, a11, a12 = sc[0], sc[1], sc[2], sc[3]
    a20, a21, a22 = sc[4], sc[5], sc[6]
    b0, b1, b2 = sc[7], sc[8], sc[9]
    ulim, ilim, xlim, ps, fc, inv_vf = sc[10], sc[11], sc[12], sc[13], sc[14], sc[15]
    nsub = int(sc[16])
    ncyl = force.shape[0]
    for _ in range(n):
        for k in range(ncyl):
            if stroke:
                uk = (target[k] - qpos[leg[k]]) * gain[k]
                if uk > vlim:
                    uk = vlim
                elif uk < -vlim:
                    uk = -vlim
            else:
                uk = volts[k]
            if uk > ulim:
                uk = ulim
            elif uk < -ulim:
                uk = -ulim
            i, x, xd, p, vk = st[0, k], st[1, k], st[2, k], st[3, k], tvel[k]
            aapk, aqk, iq, bq_base = per[0, k], per[1, k], per[2, k], per[3, k]
            for _s in range(nsub):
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
                    p = s
                else:
                    y = (math.sqrt(disc) - bq) * iq
                    p = s if y <= 0.0 else s * (1.0 - y * y)
                    if p > ps:
                        p = ps
                    elif p < -ps:
                        p = -ps
            st[0, k], st[1, k], st[2, k], st[3, k] = i, x, xd, p
            r = vk * inv_vf
            if r > 1.0:
                r = 1.0
            elif r < -1.0:
                r = -1.0
            force[k] = p * per[4, k] - fc * r
        for k in range(ncyl):
            ctrl[k] = force[k]
        _call_mj_step(fptr, mptr, dptr)
        for k in range(touch.shape[0]):
            fsum[k] += touch[k]
    if n > 0:
        for k in range(fsum.shape[0]):
            fmean[k] = fsum[k] * (1.0 / n)
    health = 0.0
    for j in range(qpos.shape[0]):
        health += qpos[j]
    for j in range(qvel.shape[0]):
        health += qvel[j]
    for k in range(ncyl):
        health += st[3, k]
    for j in range(warn.shape[0]):
        if warn[j] > 0:
            health = math.nan
    return health


def _call_mj_step(fptr: int, mptr: int, dptr: int) -> None:  # pragma: no cover
    """Placeholder; :func:`fused_kernel` replaces it by a numba intrinsic that calls the C
    function at address ``fptr`` with ``(mjModel*, mjData*)``."""
    raise RuntimeError("only callable from the numba-compiled kernel")


_FUSED: tuple[object, int] | None | bool = None


def fused_kernel() -> tuple[object, int] | None:
    """``(compiled _fused_substeps, address of C mj_step)``, or ``None`` without numba.

    Compiled once per process (cached on disk by numba).  ``SWCF_NUMBA=0`` disables it.
    The kernel calls ``libmujoco``'s ``mj_step`` directly (the library the bindings
    loaded), so a MuJoCo *error* inside it aborts instead of raising.  Bad numbers are
    not errors: MuJoCo turns a non-finite or huge position, velocity, acceleration or
    control into a warning in ``MjData.warning`` plus an automatic reset, and
    :meth:`ChassisPhysics.check_finite` raises :class:`PhysicsDivergedError` on any of
    them after the kernel returns (tests/test_reliability.py drives NaN through it).
    """
    global _FUSED, _call_mj_step
    if _FUSED is None:
        _FUSED = False
        if numba_enabled():
            try:
                _FUSED = _compile_fused()
            except Exception:  # noqa: BLE001 - optional accelerator: any failure → Python
                _FUSED = False
    return _FUSED or None  # type: ignore[return-value]


def _compile_fused() -> tuple[object, int]:
    """Build the numba intrinsic for ``mj_step`` and compile :func:`_fused_substeps`."""
    global _call_mj_step
    import ctypes
    import glob

    import numba
    from llvmlite import ir
    from numba.core import types
    from numba.extending import intrinsic

    libdir = os.path.dirname(mujoco.__file__)
    names = sorted(glob.glob(os.path.join(libdir, "libmujoco.so*")))
    names += sorted(glob.glob(os.path.join(libdir, "libmujoco*.dylib")))
    names += sorted(glob.glob(os.path.join(libdir, "mujoco.dll")))
    if not names:
        raise ImportError("libmujoco not found next to the mujoco package")
    lib = ctypes.CDLL(names[0])
    fptr = int(ctypes.cast(lib.mj_step, ctypes.c_void_p).value or 0)

    @intrinsic
    def call_mj_step(typingctx, fp, mp, dp):  # type: ignore[no-untyped-def]
        sig = types.void(types.intp, types.intp, types.intp)

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            i8p = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [i8p, i8p])
            f = builder.inttoptr(args[0], fnty.as_pointer())
            builder.call(f, [builder.inttoptr(args[1], i8p), builder.inttoptr(args[2], i8p)])
            return context.get_dummy_value()

        return sig, codegen

    _call_mj_step = call_mj_step
    kernel = numba.njit(cache=True, nogil=False)(_fused_substeps)
    return kernel, fptr


def check_timestep(timestep: float | None) -> float | None:
    """Validate a physics timestep (s): ``None`` (the default, 1 ms) or in (0, 4 ms]."""
    if timestep is None:
        return None
    if isinstance(timestep, bool) or not isinstance(timestep, int | float):
        raise TypeError(f"physics timestep must be a number (s), got {timestep!r}")
    if not (math.isfinite(timestep) and 0.0 < timestep <= MAX_TIMESTEP):
        raise ValueError(f"physics timestep must be in (0, {MAX_TIMESTEP}] s, got {timestep!r}")
    return float(timestep)


def _as_slice(ids: np.ndarray) -> slice | None:
    """``slice(a, a + n)`` if the ``n`` indices are ``a, a+1, …``; else ``None``."""
    ids = np.asarray(ids)
    if ids.size and np.array_equal(ids, np.arange(ids[0], ids[0] + ids.size)):
        return slice(int(ids[0]), int(ids[0]) + int(ids.size))
    return None
