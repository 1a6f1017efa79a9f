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

Coupling: the bank sub-cycles the chain inside each physics step against a reduced
mechanical model (the mass each cylinder reflects at the reset pose, ``J M⁻¹ Jᵀ``) and
hands MuJoCo an affine force law in the end-of-step velocity, which the ``implicitfast``
integrator applies together with contacts (:mod:`swcf_env.coupling`,
:mod:`swcf_env.hydraulics.bank`, docs/hydraulics.md).

No task logic (reward, success) lives here.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np

from swcf_env import kinematics as kin
from swcf_env.coupling import BACKENDS, HydraulicLoop, reflected_mass
from swcf_env.hydraulics.bank import CylinderBank
from swcf_env.hydraulics.linear import amplifier_gain
from swcf_env.model.builder import build_model
from swcf_env.model.handles import ChassisHandles, wheel_normal_forces
from swcf_env.params import (
    ASSUMPTIONS,
    CYLINDER_MECHANISMS,
    HYDRAULICS,
    Assumptions,
    HydraulicParams,
)

MAX_TIMESTEP = 0.002
"""Largest physics timestep offered, s (1 ms default; 2 ms passes the held-pose and
bang-bang stability tests, tests/test_fast_path.py)."""
MIN_TIMESTEP = 1.0e-4
"""Smallest physics timestep offered, s."""


_SITE = int(mujoco.mjtObj.mjOBJ_SITE)


class LiveArrays(NamedTuple):
    """Views of the state that :meth:`ChassisPhysics.advance` updates in place (read them,
    never write): for compiled readers that take arrays once per episode."""

    cylinder_length: np.ndarray
    """Six cylinder lengths, m (a view of ``MjData.ten_length``)."""
    cylinder_velocity: np.ndarray
    """Six cylinder extension rates, m/s."""
    qpos: np.ndarray
    qvel: np.ndarray
    leg_qpos_adr: np.ndarray
    """``qpos`` addresses of θ1 L/R, θ3 L/R, θ9 L/R (contiguous intp)."""
    roll_rate_dof: int
    """``qvel`` address of the frame's roll rate (pitch rate follows), rad/s."""
    frame_xmat: np.ndarray
    """The frame's rotation matrix, row-major (9,)."""
    base_position: np.ndarray
    """World position of the base origin, m (3,)."""
    wheel_normal_force: np.ndarray
    """Mean wheel normal forces over the last :meth:`ChassisPhysics.advance`, N (6,)."""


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
        self.data = mujoco.MjData(self.model)
        self.handles = ChassisHandles(self.model)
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
        self.wheel_speed_cmd = np.full(6, assumptions.wheel_speed)
        self._touch = np.asarray(h.touch_sensor_adr)
        probe = mujoco.MjData(self.model)
        h.set_initial_pose(self.model, probe)
        self.reflected_mass_kg = reflected_mass(self.model, probe, self._ten)
        """Mass each cylinder sees at the reset pose (``1/diag(J M⁻¹ Jᵀ)``), kg: the bank's
        reduced mechanical model."""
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
        self.loop = HydraulicLoop(
            self.model,
            self.data,
            self._make_bank(hydraulics, assumptions),
            tendon_ids=self._ten,
            actuator_ids=self._cyl_act,
            leg_qpos=self._leg_qpos,
            gain=self.ke * self.direction,
            voltage_limit=self.voltage_limit,
            touch_adr=self._touch,
            fatal_warnings=[w for w, _ in self._bad_warnings],
            backend=backend,
        )
        self.voltage = self.loop.voltage
        """Valve voltages of ``"valve"`` mode, V (the loop's array: write in place)."""
        self.target_angle = self.loop.target
        """Stroke-servo target angles, rad (the loop's array: write in place)."""
        self._force_mean = self.loop.touch_mean
        d = self.data
        self._ten_sl = _as_slice(self._ten)
        self._leg_list: list[int] = [int(i) for i in self._leg_qpos]
        self._v_frame_xmat = d.xmat[h.frame_body_id]
        self._v_com = d.subtree_com[h.frame_body_id]
        self._v_base = d.site_xpos[h.base_site_id]
        self._v_ten_len = d.ten_length[self._ten_sl] if self._ten_sl is not None else None
        self._v_qpos, self._v_qvel = d.qpos, d.qvel
        self._contacts = d.contact  # follows d.ncon
        self._root_dof = int(h.root_dof_adr)
        drive = _as_slice(self._drive_act)
        self._v_drive_ctrl = d.ctrl[drive] if drive is not None else None
        self._wheel_sites = np.asarray(h.wheel_site_ids)
        self._v_site_x = d.site_xpos[:, 0]
        self._wheel_x_of = operator.itemgetter(*(int(i) for i in h.wheel_site_ids))
        self._base_site = int(h.base_site_id)
        m = self.model
        self._nominal = {
            "friction": m.geom_friction.copy(),
            "mass": m.body_mass.copy(),
            "inertia": m.body_inertia.copy(),
        }
        self._reset_cache: tuple | None = None
        self.ctrl_log: list[np.ndarray] | None = None
        """If a list, :meth:`advance` runs the Python driver and appends each step's
        ``ctrl`` (copy) to it — to replay the same controls with plain ``mj_step``
        (benchmarks/run.py)."""

    @property
    def backend(self) -> str:
        """Driver of the hydraulic loop: ``"auto"``, ``"numba"`` or ``"python"``
        (:mod:`swcf_env.coupling`)."""
        return self.loop.backend

    @backend.setter
    def backend(self, value: str) -> None:
        if value not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {value!r}")
        self.loop.backend = value

    @property
    def bank(self) -> CylinderBank:
        """The hydraulic bank in the loop."""
        return self.loop.bank

    def _make_bank(self, hydraulics: HydraulicParams, assumptions: Assumptions) -> CylinderBank:
        return CylinderBank(
            dt=self.model.opt.timestep,
            params=hydraulics,
            assumptions=assumptions,
            model_mass_kg=self.reflected_mass_kg,
        )

    def rebuild_bank(self, hydraulics: HydraulicParams, assumptions: Assumptions) -> None:
        """Replace the hydraulic bank (e.g. for randomised supply pressure or βe)."""
        self.loop.set_bank(self._make_bank(hydraulics, assumptions))

    # ------------------------------------------------------------------ fault hooks
    def set_valve_override(self, voltage_v: np.ndarray | None) -> None:
        """Hold valve ``k`` at ``voltage_v[k]`` (V) whatever the command, for the entries
        that are not NaN (a stuck valve; ``None`` clears)."""
        if voltage_v is None:
            self.loop.override[:] = np.nan
            return
        v = np.asarray(voltage_v, dtype=float)
        if v.shape != (6,):
            raise ValueError(f"voltage_v must have shape (6,), got {v.shape}")
        self.loop.override[:] = v

    @property
    def valve_override(self) -> np.ndarray:
        """Per-cylinder valve voltage override, V (NaN: none)."""
        return self.loop.override.copy()

    def set_supply_pressure(self, pressure_pa: float) -> None:
        """Run the bank at supply pressure ``pressure_pa`` (Pa) from now on (a fault)."""
        self.bank.set_supply_pressure(pressure_pa)

    def set_extra_leakage(self, leakage_m3_s_pa: np.ndarray) -> None:
        """Extra leakage per cylinder, m³/(s·Pa) (a fault)."""
        self.bank.set_extra_leakage(leakage_m3_s_pa)
        self.loop.sync_bias()

    def clear_faults(self) -> None:
        """Undo every fault hook: no valve override, the bank's nominal supply pressure,
        no extra leakage (bitwise the fault-free constants)."""
        self.loop.override[:] = np.nan
        bank = self.bank
        if bank.supply_pressure_pa != bank.assumptions.supply_pressure:
            bank.set_supply_pressure(bank.assumptions.supply_pressure)
        if bank.extra_leakage_m3_s_pa.any():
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
            _, snap, bank_state, target, fmean = cache
            mujoco.mj_copyData(self.data, self.model, snap)
            self.bank.load_state_array(bank_state)
            self.target_angle[:] = target
            self._force_mean[:] = fmean
            self.wheel_speed_cmd[:] = self.assumptions.wheel_speed
            return
        self._reset_uncached(settle_s)
        snap = mujoco.MjData(self.model)
        mujoco.mj_copyData(snap, self.model, self.data)
        self._reset_cache = (
            key,
            snap,
            self.bank.state_array(),
            self.target_angle.copy(),
            self._force_mean.copy(),
        )

    def _reset_key(self, settle_s: float) -> tuple:
        """What the settled state depends on: ``settle_s``, the bank's constants and the
        model fields an env changes between episodes (friction, masses, inertias,
        actuator and solver parameters, the contact options of ``opt``)."""
        m = self.model
        sc, per = self.bank.sc, self.bank.per
        o = m.opt
        solver = np.array(
            [o.cone, o.impratio, o.integrator, o.solver, o.iterations, o.tolerance,
             o.noslip_iterations, o.jacobian, o.disableflags, o.enableflags], dtype=float,
        )  # fmt: skip
        parts = (
            solver, o.timestep, o.gravity, m.geom_friction, m.geom_solref, m.geom_solimp,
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

    # ------------------------------------------------------------------ public read API
    def live_arrays(self) -> LiveArrays | None:
        """Views of the per-step state (:class:`LiveArrays`), or ``None`` where the cylinder
        tendons are not one contiguous block (then read through the copying methods)."""
        if self._v_ten_len is None:
            return None
        d = self.data
        return LiveArrays(
            self._v_ten_len, d.ten_velocity[self._ten_sl], d.qpos, d.qvel,
            np.ascontiguousarray(self._leg_qpos), int(self.handles.root_dof_adr + 3),
            self._v_frame_xmat, self._v_base, self._force_mean,
        )  # fmt: skip

    @property
    def leg_qpos_adr(self) -> tuple[int, ...]:
        """``qpos`` addresses of the six leg angles (cylinder order)."""
        return tuple(self._leg_list)

    def x_velocity(self) -> float:
        """World-x velocity of the base origin (the frame's free joint), m/s: the course
        runs along +x, so this is the chassis' progress rate."""
        return float(self._v_qvel[self._root_dof])

    def roll_pitch_rates(self) -> np.ndarray:
        """Frame roll and pitch rates (body frame), rad/s."""
        a = self.handles.root_dof_adr + 3
        return self.data.qvel[a : a + 2].copy()

    def base_velocity(self, out: np.ndarray | None = None) -> np.ndarray:
        """World ``[angular (rad/s), linear (m/s)]`` velocity of the base origin (6,),
        written into ``out`` when given."""
        out = np.zeros(6) if out is None else out
        mujoco.mj_objectVelocity(self.model, self.data, _SITE, self._base_site, out, 0)
        return out

    def wheel_positions(self) -> np.ndarray:
        """World positions of the six wheel centres (6, 3), m, wheel order."""
        return self.data.site_xpos[self._wheel_sites]

    def wheel_x(self) -> tuple[float, ...]:
        """World x of the six wheel centres (m), wheel order: ``wheel_positions()[:, 0]``
        as floats."""
        return self._wheel_x_of(self._v_site_x.tolist())

    def body_terrain_contact(self) -> bool:
        """True if the frame or a leg (anything but a tyre) touches the terrain."""
        return self.handles.body_terrain_contact(self.model, self.data, self._contacts)

    def shift_along_x(self, dx: float) -> None:
        """Move the chassis ``dx`` m along world x (reset noise), then ``mj_forward``."""
        self.data.qpos[self.handles.root_qpos_adr] += dx
        mujoco.mj_forward(self.model, self.data)

    def recover_from_divergence(self) -> None:
        """Leave a finite state behind after divergence: the initial pose, bank reset."""
        mujoco.mj_resetData(self.model, self.data)
        self.handles.set_initial_pose(self.model, self.data)
        self.bank.reset()
        mujoco.mj_forward(self.model, self.data)

    def randomize(self, rng: np.random.Generator, spreads: dict[str, float]) -> None:
        """Restore the nominal model, then scale it by uniform draws from ``rng`` within the
        relative ``spreads`` (keys ``friction``, ``mass``, ``supply_pressure``,
        ``bulk_modulus``; the last two rebuild the bank)."""
        m = self.model
        m.geom_friction[:] = self._nominal["friction"]
        m.body_mass[:] = self._nominal["mass"]
        m.body_inertia[:] = self._nominal["inertia"]
        if s := spreads.get("friction", 0.0):
            m.geom_friction[:, 0] *= rng.uniform(1 - s, 1 + s)
        if s := spreads.get("mass", 0.0):
            scale = rng.uniform(1 - s, 1 + s, m.nbody)
            m.body_mass[:] *= scale
            m.body_inertia[:] *= scale[:, None]
        ps = spreads.get("supply_pressure", 0.0)
        be = spreads.get("bulk_modulus", 0.0)
        if ps or be:
            hyd, asm = self.hydraulics, self.assumptions
            self.rebuild_bank(
                dataclasses.replace(hyd, beta_e=hyd.beta_e * rng.uniform(1 - be, 1 + be)),
                asm.replace(supply_pressure=asm.supply_pressure * rng.uniform(1 - ps, 1 + ps)),
            )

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
        return self._v_qpos[self._leg_qpos]  # a new array (integer indexing copies)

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
        return rpy_from_rotation(self._v_frame_xmat.tolist())

    def base_position(self) -> np.ndarray:
        """World position of the paper's base origin (m)."""
        return self._v_base.copy()

    def base_x(self) -> float:
        """World x of the paper's base origin, m: ``base_position()[0]``."""
        return float(self._v_base[0])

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
        if not math.isfinite(self.loop.health()):
            raise PhysicsDivergedError("non-finite hydraulic pressure")
        # MuJoCo resets a non-finite state to qpos0 itself (auto-reset) and only leaves a
        # warning behind: any of these means the trajectory broke off
        counts = d.warning.number.tolist()
        for idx, what in self._bad_warnings:
            if counts[idx] > 0:
                raise PhysicsDivergedError(f"MuJoCo reported {what}")

    # ------------------------------------------------------------------ stepping
    def advance(self, n: int, mode: str) -> None:
        """Run ``n`` MuJoCo steps with the hydraulics in the loop.

        ``mode="stroke"``: the amplifier servo tracks :attr:`target_angle` (rad);
        ``mode="valve"``: :attr:`voltage` (V) drives the valves directly.  Raises
        :class:`PhysicsDivergedError` if the state broke off.
        """
        if self._v_drive_ctrl is not None:
            self._v_drive_ctrl[:] = self.wheel_speed_cmd
        else:
            self.data.ctrl[self._drive_act] = self.wheel_speed_cmd
        if not self.loop.advance(n, mode == "stroke", ctrl_log=self.ctrl_log):
            self.check_finite()  # the loop's check found something: name it (or pass)

    @property
    def active_backend(self) -> str:
        """The driver :meth:`advance` runs: ``"numba"`` or ``"python"``."""
        return self.loop.active_backend


def rpy_from_rotation(r: Sequence[float]) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad; ZYX convention, MuJoCo axes) of a 3 × 3 rotation matrix
    given row-major (nine entries)."""
    roll = math.atan2(r[7], r[8])
    pitch = math.asin(max(-1.0, min(1.0, -r[6])))
    yaw = math.atan2(r[3], r[0])
    return roll, pitch, yaw


def check_timestep(timestep: float | None) -> float | None:
    """Validate a physics timestep (s): ``None`` (the default, 1 ms) or in [0.1, 2] ms."""
    if timestep is None:
        return None
    if isinstance(timestep, bool) or not isinstance(timestep, int | float):
        raise TypeError(f"physics timestep must be a number (s), got {timestep!r}")
    if not (math.isfinite(timestep) and MIN_TIMESTEP <= timestep <= MAX_TIMESTEP):
        raise ValueError(
            f"physics timestep must be in [{MIN_TIMESTEP}, {MAX_TIMESTEP}] s, got {timestep!r}"
        )
    return float(timestep)


def _as_slice(ids: np.ndarray) -> slice | None:
    """``slice(a, a + n)`` if the ``n`` indices are ``a, a+1, …``; else ``None``."""
    ids = np.asarray(ids)
    if ids.size and np.array_equal(ids, np.arange(ids[0], ids[0] + ids.size)):
        return slice(int(ids[0]), int(ids[0]) + int(ids.size))
    return None
