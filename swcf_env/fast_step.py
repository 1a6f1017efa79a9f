"""Compiled per-step helpers of the env layer: the stroke-action map and the observation.

:class:`swcf_env.env.SWCFEnv` spends most of its non-physics time per control step on two
jobs: turning a stroke action into target angles and servo commands
(:class:`swcf_env.actions.ActionMap`), and assembling the observation
(:class:`swcf_env.observation.Observer`).
With numba installed both run as one compiled call each (on the step terrain
:func:`observe_on_step`, which composes the frame angles, the profile points, the step's
height rule and :func:`fill_observation`); the functions here do the same
floating-point operations in the same order as the plain-Python/numpy code they replace
(no fast-math): the observation is bit for bit the same, the target angles agree to
1e-15 rad (libm's ``acos`` and numpy's ``arccos`` can differ in the last bit) —
tests/test_env_fast_step.py compares both with the plain expressions on random episodes.

Without numba (or with ``SWCF_NUMBA=0``) :func:`kernels` returns ``None`` and the same
functions run as Python. Units: SI (m, rad, s, N).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from swcf_env._numba import jit_all, jit_composed
from swcf_env.hydraulics.bank import S_I, S_P, S_X
from swcf_env.physics import rpy_from_rotation
from swcf_env.terrain import step_heights

STROKE_ROWS = ("mid", "up", "down", "lmin", "lmax", "pq2", "twopq", "sign", "offset", "ke",
               "direction")  # fmt: skip
"""Rows of :func:`stroke_command`'s ``consts`` (one column per cylinder)."""


def stroke_command(
    a: np.ndarray,
    consts: np.ndarray,
    qpos: np.ndarray,
    leg_qpos: np.ndarray,
    vlim: float,
    target_angle: np.ndarray,
    command: np.ndarray,
) -> None:
    """Stroke actions ``a`` (six, in [−1, 1]) → ``target_angle`` (rad) and the servo's
    normalised ``command``, written in place; ``consts`` rows as :data:`STROKE_ROWS`.

    Per cylinder: target length ``mid + a·up`` (a ≥ 0) or ``mid + a·down`` (m), clipped to
    ``[lmin, lmax]``; the cosine law ``sign·acos((pq2 − x²)/twopq) + offset``
    (:meth:`swcf_env.kinematics.CylinderMap.to_angles`); the command
    ``clip((target − θ)·ke·direction / vlim, −1, 1)`` with θ = ``qpos[leg_qpos]``."""
    for k in range(6):
        x = a[k]
        t = consts[0, k] + x * consts[1, k] if x >= 0 else consts[0, k] + x * consts[2, k]
        xc = min(max(t, consts[3, k]), consts[4, k])  # np.clip = minimum(maximum(x, lo), hi)
        ang = consts[7, k] * math.acos((consts[5, k] - xc * xc) / consts[6, k]) + consts[8, k]
        target_angle[k] = ang
        e = (ang - qpos[leg_qpos[k]]) * consts[9, k] * consts[10, k] / vlim
        command[k] = 1.0 if e > 1.0 else (-1.0 if e < -1.0 else e)


def profile_points(
    xs: np.ndarray,
    ys: np.ndarray,
    offsets: np.ndarray,
    bx: float,
    by: float,
    start: float,
    cos_yaw: float,
    sin_yaw: float,
) -> None:
    """World x, y (m) of the profile points (``offsets`` from the first, which lies
    ``start`` m along the heading from the base origin ``(bx, by)``), then of the base
    origin itself, into ``xs``/``ys`` (len(offsets) + 1), for
    :meth:`swcf_env.observation.Observer.observe`."""
    x0 = bx + start * cos_yaw
    y0 = by + start * sin_yaw
    n = offsets.shape[0]
    for k in range(n):
        xs[k] = offsets[k] * cos_yaw + x0
        ys[k] = offsets[k] * sin_yaw + y0
    xs[n] = bx
    ys[n] = by


def fill_observation(
    obs: np.ndarray,
    heights: np.ndarray,
    ten_len: np.ndarray,
    ten_vel: np.ndarray,
    qpos: np.ndarray,
    leg_qpos: np.ndarray,
    qvel: np.ndarray,
    rate_dof: int,
    roll: float,
    pitch: float,
    cos_yaw: float,
    sin_yaw: float,
    base_z: float,
    vel6: np.ndarray,
    forces: np.ndarray,
    threshold: float,
    bank_state: np.ndarray,
    valve_at: int,
    spool_limit: float,
    current_limit: float,
    pressure_at: int,
) -> None:
    """Write the observation into ``obs`` for
    :meth:`swcf_env.observation.Observer.observe` (entry 23: the base origin's velocity
    along the heading, the one definition of it).

    ``heights``: terrain heights (m) at the profile points, then under the base origin
    (from :meth:`swcf_env.terrain.Terrain.heights`); ``vel6``: the base origin's world
    [angular, linear] velocity; ``forces``: wheel normal forces, N; ``bank_state``: the
    hydraulic bank's state (:attr:`~swcf_env.hydraulics.bank.CylinderBank.state`), read
    for the valve states (spool / ``spool_limit`` (m), coil current / ``current_limit``
    (A)) from entry ``valve_at`` and the load pressures (Pa) from entry ``pressure_at``
    (each skipped when negative)."""
    ground = heights[heights.shape[0] - 1]
    for k in range(6):
        obs[k] = ten_len[k]
        obs[6 + k] = ten_vel[k]
        obs[12 + k] = qpos[leg_qpos[k]]
        f = forces[k]
        obs[24 + k] = 1.0 if f > threshold else 0.0
        obs[30 + k] = f
    obs[18] = roll
    obs[19] = pitch
    obs[20] = qvel[rate_dof]
    obs[21] = qvel[rate_dof + 1]
    obs[22] = base_z - ground
    obs[23] = vel6[3] * cos_yaw + vel6[4] * sin_yaw
    for k in range(heights.shape[0] - 1):
        obs[36 + k] = heights[k] - ground
    n = bank_state.shape[1]
    if valve_at >= 0:
        for k in range(n):
            obs[valve_at + k] = bank_state[S_X, k] / spool_limit
            obs[valve_at + n + k] = bank_state[S_I, k] / current_limit
    if pressure_at >= 0:
        for k in range(n):
            obs[pressure_at + k] = bank_state[S_P, k]


def observe_on_step(
    obs: np.ndarray,
    xs: np.ndarray,
    ys: np.ndarray,
    heights: np.ndarray,
    offsets: np.ndarray,
    start: float,
    frame_xmat: np.ndarray,
    base: np.ndarray,
    step: np.ndarray,
    ten_len: np.ndarray,
    ten_vel: np.ndarray,
    qpos: np.ndarray,
    leg_qpos: np.ndarray,
    qvel: np.ndarray,
    rate_dof: int,
    vel6: np.ndarray,
    forces: np.ndarray,
    threshold: float,
    bank_state: np.ndarray,
    valve_at: int,
    spool_limit: float,
    current_limit: float,
    pressure_at: int,
    rpy: np.ndarray,
) -> None:
    """The observation on the step terrain in one call: the frame's (roll, pitch, yaw)
    (rad, :func:`~swcf_env.physics.rpy_from_rotation` of ``frame_xmat``) into ``rpy``,
    :func:`profile_points` from the base origin ``base`` (m) into ``xs``/``ys``, the
    terrain heights there (:func:`~swcf_env.terrain.step_heights` with ``step``, the
    step's :meth:`~swcf_env.terrain.StepTerrain.step_parameters`) into ``heights``, and
    :func:`fill_observation` into ``obs``."""
    roll, pitch, yaw = rpy_from_rotation(frame_xmat)
    c, sn = math.cos(yaw), math.sin(yaw)
    profile_points(xs, ys, offsets, base[0], base[1], start, c, sn)
    step_heights(xs, ys, step[0], step[1], step[2], step[3], heights)
    fill_observation(
        obs, heights, ten_len, ten_vel, qpos, leg_qpos, qvel, rate_dof, roll, pitch, c, sn,
        base[2], vel6, forces, threshold, bank_state, valve_at, spool_limit, current_limit,
        pressure_at,
    )  # fmt: skip
    rpy[0] = roll
    rpy[1] = pitch
    rpy[2] = yaw


class Kernels(NamedTuple):
    """The compiled helpers (numba dispatchers with this module's signatures)."""

    stroke_command: Any
    profile_points: Any
    fill_observation: Any
    observe_on_step: Any


_KERNELS: Kernels | None | bool = None


def kernels() -> Kernels | None:
    """The numba-compiled :func:`stroke_command`, :func:`profile_points`,
    :func:`fill_observation` and :func:`observe_on_step`, or ``None`` without numba or
    with ``SWCF_NUMBA=0`` (compiled once per process, cached on disk by numba)."""
    global _KERNELS
    if _KERNELS is None:
        compiled = jit_all(stroke_command, profile_points, fill_observation)
        fused = jit_composed(
            observe_on_step, rpy_from_rotation, profile_points, step_heights, fill_observation
        )
        ok = compiled is not None and fused is not None
        _KERNELS = Kernels(*compiled, fused) if ok else False
    return _KERNELS or None
