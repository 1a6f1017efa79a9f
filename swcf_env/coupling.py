"""The hydraulic bank in MuJoCo's step: actuator force law, control callback, reflected mass.

:class:`HydraulicLoop` ties a :class:`~swcf_env.hydraulics.bank.CylinderBank` to the
cylinder actuators of one ``MjModel``/``MjData``: each actuator is a motor with an affine
velocity bias ``β·v`` (the bank's :attr:`~CylinderBank.beta_n_s_m`, applied implicitly by
MuJoCo's ``implicitfast`` integrator), and before every physics step
:func:`~swcf_env.hydraulics.bank.hydraulic_substep` writes the rest of the force to
``ctrl``.  Two drivers run that one function:

* ``"numba"``: a compiled MuJoCo control callback (``mjcb_control``), so
  ``mj_step(m, d, nstep=n)`` runs a whole control period in C.  The callback is global to
  the process; it finds the loop of the ``mjData`` it is called with in a registry and
  does nothing for any other model or while the loop is not stepping.
* ``"python"``: the same function as plain Python between ``mj_step1`` and ``mj_step2``
  (what ``mj_step`` does), for machines without numba (``SWCF_NUMBA=0``).

Both give the same trajectory (tests/test_fast_path.py).  After the period one function,
:func:`end_period` (compiled with numba when it is installed), averages the touch sensors
and checks that the state is healthy.
"""

from __future__ import annotations

import ctypes
import math
import weakref
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from swcf_env._numba import enabled as numba_enabled
from swcf_env._numba import jit_all
from swcf_env.hydraulics.bank import S_P, CylinderBank, hydraulic_substep

__all__ = ["BACKENDS", "HydraulicLoop", "compiled_callback", "reflected_mass"]

BACKENDS = ("auto", "numba", "python")
"""Drivers of :class:`HydraulicLoop` (``"auto"``: numba when it is available)."""

_MAXREG = 4096
_NF = 28
# registry row fields (int64): data address, armed, stroke, then buffer addresses/sizes
(R_D, R_ARMED, R_STROKE, R_QPOS, R_NQ, R_LEG, R_TARGET, R_GAIN, R_CTL, R_VOLTS,
 R_OVERRIDE, R_TVEL, R_NTEN, R_TEN, R_CTRL, R_NU, R_ACT, R_ST, R_PER, R_NPER, R_SC,
 R_SENS, R_NSENS, R_TOUCH, R_NTOUCH, R_FSUM, R_COUNT, R_NCYL) = range(_NF)  # fmt: skip
_REGISTRY = np.zeros((_MAXREG, _NF), dtype=np.int64)
"""Row 0 holds the high-water mark in column 0; rows 1… one loop each (data address 0: free)."""


def _control_body(
    stroke, qpos, leg, target, gain, ctl, volts, override, tvel, ten, ctrl, act,
    st, per, sc, sens, touch, fsum, count,
):  # type: ignore[no-untyped-def]  # fmt: skip
    """One step of the loop: add the touch sensors of the step just taken (from the second
    call of a control period on), count the call, run :func:`hydraulic_substep`."""
    if count[0] > 0:
        for j in range(touch.shape[0]):
            fsum[j] += sens[touch[j]]
    count[0] += 1
    hydraulic_substep(
        stroke, qpos, leg, target, gain, ctl[0], volts, override, tvel, ten, ctrl, act,
        st, per, sc,
    )  # fmt: skip


def end_period(
    n: int,
    fsum: np.ndarray,
    sensordata: np.ndarray,
    touch: np.ndarray,
    touch_mean: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    pressure: np.ndarray,
    warning_counts: np.ndarray,
    fatal: np.ndarray,
    count: np.ndarray,
    armed: np.ndarray,
) -> int:
    """End of a control period of ``n`` steps: disarm the callback (``armed[0] = 0``); if
    the control body ran ``count[0] ≠ n`` times, return 2 (nothing else done).  Else add the
    touch sensors of the last step to ``fsum``, write their mean into ``touch_mean``, zero
    ``fsum`` and ``count`` for the next period, and return 0 when every ``qpos`` and
    ``qvel`` entry is finite, the load pressures (Pa) have a finite sum and MuJoCo counted
    none of the ``fatal`` warnings (``warning_counts``: ``MjData.warning.number``), else 1."""
    armed[0] = 0
    if count[0] != n:
        return 2
    count[0] = 0
    inv_n = 1.0 / n
    for j in range(touch.shape[0]):
        fsum[j] += sensordata[touch[j]]
        touch_mean[j] = fsum[j] * inv_n
        fsum[j] = 0.0
    for k in range(qpos.shape[0]):
        if not math.isfinite(qpos[k]):
            return 1
    for k in range(qvel.shape[0]):
        if not math.isfinite(qvel[k]):
            return 1
    total = 0.0
    for k in range(pressure.shape[0]):
        total += pressure[k]
    if not math.isfinite(total):
        return 1
    status = 0
    for k in range(fatal.shape[0]):
        if warning_counts[fatal[k]] > 0:
            status = 1
    return status


_END_PERIOD: Any = None


def _end_period() -> Any:
    """:func:`end_period` compiled by numba (once per process), or the function itself
    without numba or with ``SWCF_NUMBA=0``."""
    global _END_PERIOD
    if _END_PERIOD is None:
        compiled = jit_all(end_period)
        _END_PERIOD = compiled[0] if compiled is not None else end_period
    return _END_PERIOD


_COMPILED: Any = None
_REGISTRY_HOLDER = ctypes.c_int64(int(_REGISTRY.ctypes.data))


def compiled_callback() -> Any:
    """The compiled control callback (a ctypes function pointer), or ``None`` without numba
    or with ``SWCF_NUMBA=0``.  Compiled once and cached on disk by numba."""
    global _COMPILED
    if _COMPILED is None:
        _COMPILED = False
        if numba_enabled():
            try:
                _COMPILED = _compile()
            except Exception:  # noqa: BLE001 - optional accelerator: any failure → Python
                _COMPILED = False
    return _COMPILED or None


def _compile() -> Any:
    """Compile the callback (:mod:`swcf_env._mjcb`, which imports numba)."""
    from swcf_env import _mjcb

    return _mjcb.compile_callback(ctypes.addressof(_REGISTRY_HOLDER))


def _install(callback: Any) -> None:
    """Install ``callback`` as MuJoCo's control callback, refusing to replace another."""
    current = mujoco.get_mjcb_control()
    if current is callback:
        return
    if current is not None:
        raise RuntimeError(
            "another MuJoCo control callback (mjcb_control) is installed; swcf-env's "
            "compiled hydraulics need it — use backend='python' or SWCF_NUMBA=0"
        )
    mujoco.set_mjcb_control(callback)


def _release_row(row: int) -> None:
    _REGISTRY[row, :] = 0


def tendon_jacobian(
    model: mujoco.MjModel, data: mujoco.MjData, tendon_ids: Sequence[int]
) -> np.ndarray:
    """Dense rows of the tendon Jacobian ``∂L/∂qvel`` (m per joint velocity unit) of the
    current ``mj_forward`` (MuJoCo 3 stores it dense, MuJoCo 4 sparse)."""
    ten_j = np.asarray(data.ten_J)
    out = np.zeros((len(tendon_ids), model.nv))
    if ten_j.ndim == 2:
        out[:] = ten_j[list(tendon_ids)]
        return out
    src = data if hasattr(data, "ten_J_rownnz") else model
    for r, t in enumerate(tendon_ids):
        a, nnz = int(src.ten_J_rowadr[t]), int(src.ten_J_rownnz[t])
        out[r, src.ten_J_colind[a : a + nnz]] = ten_j[a : a + nnz]
    return out


def reflected_mass(
    model: mujoco.MjModel, data: mujoco.MjData, tendon_ids: Sequence[int]
) -> np.ndarray:
    """Mass each cylinder tendon sees at the current pose with every other joint free, kg:
    ``1 / diag(J M⁻¹ Jᵀ)`` (``mj_solveM``; contacts not included).  Runs ``mj_forward``."""
    mujoco.mj_forward(model, data)
    j = tendon_jacobian(model, data, tendon_ids)
    minv_jt = np.zeros_like(j)
    mujoco.mj_solveM(model, data, minv_jt, j)
    return 1.0 / np.einsum("ij,ij->i", j, minv_jt)


class HydraulicLoop:
    """One bank driving the cylinder actuators of one model (module docstring).

    ``tendon_ids``: the tendon whose velocity is each cylinder's piston velocity;
    ``actuator_ids``: the cylinder motors; ``leg_qpos``: the qpos address each cylinder's
    stroke servo reads; ``gain``: the servo gain, V/rad (K_e·sign(dθ/dL)); ``touch_adr``:
    sensordata addresses summed over a control period (:attr:`touch_mean`);
    ``fatal_warnings``: ``mujoco.mjtWarning`` values that :meth:`advance` reports as an
    unhealthy state.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        bank: CylinderBank,
        *,
        tendon_ids: Sequence[int],
        actuator_ids: Sequence[int],
        leg_qpos: Sequence[int],
        gain: np.ndarray,
        voltage_limit: float,
        touch_adr: Sequence[int] = (),
        fatal_warnings: Sequence[int] = (),
        backend: str = "auto",
    ) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.model, self.data = model, data
        n = bank.n
        self.ten = np.asarray(tendon_ids, dtype=np.int64)
        self.act = np.asarray(actuator_ids, dtype=np.int64)
        self.leg = np.asarray(leg_qpos, dtype=np.int64)
        self.touch = np.asarray(touch_adr, dtype=np.int64)
        named = (("tendon_ids", self.ten), ("actuator_ids", self.act), ("leg_qpos", self.leg))
        for name, a in named:
            if a.shape != (n,):
                raise ValueError(f"{name} must have {n} entries, got {a.shape}")
        self.gain = np.array(gain, dtype=float)
        self.ctl = np.array([float(voltage_limit)])
        self.target = np.zeros(n)
        """Stroke-servo targets, rad (``qpos`` of :attr:`leg`)."""
        self.voltage = np.zeros(n)
        """Valve voltages of ``"valve"`` mode, V."""
        self.override = np.full(n, np.nan)
        """Per-valve stuck voltage, V (NaN: none)."""
        self.fsum = np.zeros(len(self.touch))
        self.touch_mean = np.zeros(len(self.touch))
        """Mean of the touch sensors over the last :meth:`advance`."""
        self._count = np.zeros(1, dtype=np.int64)
        """Calls of the control body in the running period (0 between periods)."""
        self._fatal = np.asarray(fatal_warnings, dtype=np.int64)
        self._end = _end_period()
        self.backend = backend
        self._row = 0
        self._reg: memoryview | None = None
        self._reg_key: tuple[int, int] = (0, 0)
        self._reg_bank: CylinderBank | None = None
        self._finalizer: Any = None
        self._armed = np.zeros(1, dtype=np.int64)  # the registry's flag once registered
        self.set_bank(bank)

    # ------------------------------------------------------------------ wiring
    def set_bank(self, bank: CylinderBank) -> None:
        """Drive the actuators from ``bank`` (e.g. after randomising its parameters)."""
        self.bank = bank
        self._end_args()
        m = self.model
        m.actuator_gaintype[self.act] = mujoco.mjtGain.mjGAIN_FIXED
        m.actuator_gainprm[self.act, 0] = 1.0
        m.actuator_biastype[self.act] = mujoco.mjtBias.mjBIAS_AFFINE
        self.sync_bias()

    def sync_bias(self) -> None:
        """Copy the bank's velocity coefficient β (N·s/m) into the actuator biases (after a
        change of the bank's leakage)."""
        m = self.model
        m.actuator_biasprm[self.act, :] = 0.0
        m.actuator_biasprm[self.act, 2] = self.bank.beta_n_s_m

    def _end_args(self) -> None:
        """The arguments of :func:`end_period` after ``n`` (views; remade when the bank or
        the registry row changes)."""
        d = self.data
        self._end_with = (
            self.fsum, d.sensordata, self.touch, self.touch_mean, d.qpos, d.qvel,
            self.bank.state[S_P], d.warning.number, self._fatal, self._count, self._armed,
        )  # fmt: skip

    @property
    def active_backend(self) -> str:
        """The driver :meth:`advance` runs: ``"numba"`` or ``"python"``."""
        return "python" if self._callback() is None else "numba"

    def _callback(self) -> Any:
        """The compiled callback this loop runs (``backend`` ``"auto"`` with numba, or
        ``"numba"``), else ``None``; raises for ``"numba"`` without numba."""
        if self.backend == "python":
            return None
        cb = compiled_callback()
        if cb is None and self.backend == "numba":
            raise RuntimeError("backend='numba' needs numba (pip install numba)")
        return cb

    def _register(self) -> memoryview:
        """This loop's registry row as a memoryview (made on first use and after a copy of
        the loop or a new bank)."""
        d = self.data
        bank = self.bank
        reg = self._reg
        if reg is not None and self._reg_bank is bank and self._reg_key == (id(d), reg[R_D]):
            return reg
        addr = int(d._address)
        if self._row:
            row = self._row
        else:
            hw = int(_REGISTRY[0, 0])
            free = [r for r in range(1, hw + 1) if _REGISTRY[r, R_D] == 0]
            if free:
                row = free[0]
            else:
                row = hw + 1
                if row >= _MAXREG:
                    raise RuntimeError(
                        f"more than {_MAXREG - 1} live hydraulic loops in one process"
                    )
                _REGISTRY[0, 0] = row
        fields = {
            R_D: addr, R_ARMED: 0, R_STROKE: 0,
            R_QPOS: d.qpos.ctypes.data, R_NQ: d.qpos.size, R_LEG: self.leg.ctypes.data,
            R_TARGET: self.target.ctypes.data, R_GAIN: self.gain.ctypes.data,
            R_CTL: self.ctl.ctypes.data, R_VOLTS: self.voltage.ctypes.data,
            R_OVERRIDE: self.override.ctypes.data, R_TVEL: d.ten_velocity.ctypes.data,
            R_NTEN: d.ten_velocity.size, R_TEN: self.ten.ctypes.data,
            R_CTRL: d.ctrl.ctypes.data, R_NU: d.ctrl.size, R_ACT: self.act.ctypes.data,
            R_ST: bank.state.ctypes.data, R_PER: bank.per.ctypes.data,
            R_NPER: bank.per.shape[0], R_SC: bank.sc.ctypes.data,
            R_SENS: d.sensordata.ctypes.data, R_NSENS: d.sensordata.size,
            R_TOUCH: self.touch.ctypes.data, R_NTOUCH: self.touch.size,
            R_FSUM: self.fsum.ctypes.data, R_COUNT: self._count.ctypes.data, R_NCYL: bank.n,
        }  # fmt: skip
        for k, v in fields.items():
            _REGISTRY[row, k] = int(v)
        if self._row != row:
            if self._finalizer is not None:
                self._finalizer.detach()
            self._finalizer = weakref.finalize(self, _release_row, row)
        self._row = row
        self._reg_bank = bank
        self._reg = reg = memoryview(_REGISTRY[row])
        self._reg_key = (id(d), addr)
        self._armed = _REGISTRY[row, R_ARMED : R_ARMED + 1]
        self._end_args()
        return reg

    def _clear_period(self) -> None:
        """Disarm and zero the period's sums (after a period that did not end normally)."""
        self._armed[0] = 0
        self.fsum.fill(0.0)
        self._count[0] = 0

    # ------------------------------------------------------------------ stepping
    def advance(self, n: int, stroke: bool, ctrl_log: list[np.ndarray] | None = None) -> bool:
        """Run ``n`` physics steps with the chain in the loop: the stroke servo on
        :attr:`target` (``stroke``) or the valves at :attr:`voltage`.  With a list
        ``ctrl_log``, the Python driver runs and appends each step's ``ctrl`` to it.

        Returns True when the state after it is healthy (:func:`end_period`: finite
        ``qpos``, ``qvel`` and pressure sum, none of the ``fatal_warnings``); False also
        for ``n ≤ 0``, where nothing is checked."""
        m, d = self.model, self.data
        if n <= 0:
            return False
        cb = None if ctrl_log is not None else self._callback()
        if cb is not None:
            _install(cb)
            reg = self._register()
            reg[R_STROKE] = 1 if stroke else 0
            reg[R_ARMED] = 1
            try:
                mujoco.mj_step(m, d, nstep=n)
            except BaseException:
                self._clear_period()
                raise
        else:
            args = (
                stroke, d.qpos, self.leg, self.target, self.gain, self.ctl, self.voltage,
                self.override, d.ten_velocity, self.ten, d.ctrl, self.act, self.bank.state,
                self.bank.per, self.bank.sc, d.sensordata, self.touch, self.fsum, self._count,
            )  # fmt: skip
            step1, step2, body = mujoco.mj_step1, mujoco.mj_step2, _control_body
            try:
                for _ in range(n):
                    step1(m, d)
                    body(*args)
                    if ctrl_log is not None:
                        ctrl_log.append(d.ctrl.copy())
                    step2(m, d)
            except BaseException:
                self._clear_period()
                raise
        status = self._end(n, *self._end_with)
        if status == 2:
            ran = int(self._count[0])
            self._clear_period()
            raise RuntimeError(
                f"the hydraulic control callback ran {ran} of {n} steps "
                "(was mjcb_control replaced?)"
            )
        return status == 0

    def health(self) -> float:
        """Sum of the load pressures (non-finite if any is)."""
        return float(np.sum(self.bank.state[S_P]))
