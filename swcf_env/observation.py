"""The observation: its layout (:class:`ObservationLayout`) and how it is read
(:class:`Observer`) from the physics' public read API and the terrain's heights.

The table of entries is in :mod:`swcf_env.env`'s docstring. Terrain heights come from
the terrain's own rule (:meth:`swcf_env.terrain.Terrain.heights`). The entries are written
by one function, :func:`swcf_env.fast_step.fill_observation` (with the profile points of
:func:`swcf_env.fast_step.profile_points`), behind :meth:`Observer.observe`: compiled with
numba, the same function as Python without it; on the step terrain one call
(:func:`swcf_env.fast_step.observe_on_step`) runs the frame angles, the profile points,
:func:`swcf_env.terrain.step_heights` and the fill. SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swcf_env import fast_step
from swcf_env.physics import ChassisPhysics
from swcf_env.terrain import StepTerrain, Terrain

CONTACT_THRESHOLD_N = 1.0
"""A wheel counts as touching (observation flag) when its normal force exceeds this, N."""
_SIX = np.arange(6)
"""Indices of the six leg angles in :meth:`~swcf_env.physics.ChassisPhysics.leg_angles`."""


@dataclass(frozen=True)
class ObservationLayout:
    """Where each quantity sits in the observation vector (see :mod:`swcf_env.env`).

    Public so that policies can read observations by name without touching the
    simulator: ``obs[layout.leg_angles]`` etc.  ``profile_x`` are the offsets (m) of the
    terrain-profile points along the heading from the base origin.
    """

    cylinder_lengths: slice
    cylinder_velocities: slice
    leg_angles: slice
    roll_pitch: slice
    roll_pitch_rates: slice
    base_height: int
    heading_velocity: int
    contact_flags: slice
    wheel_forces: slice
    profile: slice
    profile_x: tuple[float, ...]
    valve_states: slice | None
    pressures: slice | None
    size: int

    @classmethod
    def build(
        cls,
        profile_points: int,
        profile_start: float,
        profile_spacing: float,
        valve: bool,
        privileged: bool,
    ) -> ObservationLayout:
        """The layout for the given profile (m) and mode options."""
        n = 36 + profile_points
        valve_sl = slice(n, n + 12) if valve else None
        n += 12 if valve else 0
        press_sl = slice(n, n + 6) if privileged else None
        n += 6 if privileged else 0
        xs = tuple(profile_start + k * profile_spacing for k in range(profile_points))
        return cls(slice(0, 6), slice(6, 12), slice(12, 18), slice(18, 20), slice(20, 22), 22,
                   23, slice(24, 30), slice(30, 36), slice(36, 36 + profile_points), xs,
                   valve_sl, press_sl, n)  # fmt: skip


class Observer:
    """Reads the observation of one physics on one terrain (both fixed for its life)."""

    def __init__(
        self,
        physics: ChassisPhysics,
        terrain: Terrain,
        layout: ObservationLayout,
        profile_start: float,
        profile_spacing: float,
    ) -> None:
        self.physics, self.terrain, self.layout = physics, terrain, layout
        self.profile_start = float(profile_start)
        n = layout.profile.stop - layout.profile.start
        self._offs = np.arange(n, dtype=float) * float(profile_spacing)
        self._xs, self._ys, self._hs = np.empty(n + 1), np.empty(n + 1), np.empty(n + 1)
        self._vel6 = np.zeros(6)
        k = fast_step.kernels()
        self._fill = fast_step.fill_observation if k is None else k.fill_observation
        self._points = fast_step.profile_points if k is None else k.profile_points
        self._heights_into = terrain.heights_into
        self._live = lv = physics.live_arrays()
        self._state = None if lv is None else (
            lv.cylinder_length, lv.cylinder_velocity, lv.qpos, lv.leg_qpos_adr, lv.qvel,
            lv.roll_rate_dof,
        )  # fmt: skip
        a = physics.assumptions
        self._valve_at = -1 if layout.valve_states is None else layout.valve_states.start
        self._pressure_at = -1 if layout.pressures is None else layout.pressures.start
        self._limits = (float(a.spool_limit), float(a.current_limit))
        # the step terrain: the whole observation in one call
        self._on_step = None
        if lv is not None and isinstance(terrain, StepTerrain):
            self._on_step = fast_step.observe_on_step if k is None else k.observe_on_step
            self._rpy = np.zeros(3)
            self._step_args = (
                self._xs, self._ys, self._hs, self._offs, self.profile_start, lv.frame_xmat,
                lv.base_position, np.array(terrain.step_parameters()), *self._state,
            )  # fmt: skip

    def base_velocity(self) -> np.ndarray:
        """The base origin's world ``[angular, linear]`` velocity of the last
        :meth:`observe` (6,), rad/s and m/s (a buffer: copy to keep)."""
        return self._vel6

    def observe(self) -> tuple[np.ndarray, tuple[float, float, float]]:
        """``(observation without noise or sensor faults, frame (roll, pitch, yaw), rad)``
        of the current state."""
        p = self.physics
        if self._on_step is not None:
            obs = np.zeros(self.layout.size)
            self._on_step(
                obs, *self._step_args, p.base_velocity(self._vel6), self._live.wheel_normal_force,
                CONTACT_THRESHOLD_N, p.bank.state, self._valve_at, *self._limits,
                self._pressure_at, self._rpy,
            )  # fmt: skip
            return obs, tuple(self._rpy.tolist())
        rpy = p.frame_rpy_floats()
        roll, pitch, yaw = rpy
        c, sn = math.cos(yaw), math.sin(yaw)
        xs, ys, hs = self._xs, self._ys, self._hs
        obs = np.zeros(self.layout.size)
        vel = p.base_velocity(self._vel6)
        lv = self._live
        if lv is not None:
            bx, by, bz = lv.base_position.tolist()
            state = self._state
            forces = lv.wheel_normal_force
        else:  # the tendons are not one block: the same function on the copying readers
            bx, by, bz = p.base_position().tolist()
            state = (p.cylinder_lengths(), p.cylinder_velocities(), p.leg_angles(), _SIX,
                     p.roll_pitch_rates(), 0)  # fmt: skip
            forces = p.wheel_normal_forces()
        self._points(xs, ys, self._offs, bx, by, self.profile_start, c, sn)
        # one terrain query: the profile points, then the point under the base origin
        self._heights_into(xs, ys, hs)
        self._fill(obs, hs, *state, roll, pitch, c, sn, bz, vel, forces, CONTACT_THRESHOLD_N,
                   p.bank.state, self._valve_at, *self._limits, self._pressure_at)  # fmt: skip
        return obs, rpy

    @staticmethod
    def add_noise(obs: np.ndarray, scale: float, rng: np.random.Generator) -> np.ndarray:
        """``obs`` plus Gaussian noise of ``scale`` × |entry| (at least 1e-3) per entry
        (a new array)."""
        return obs + scale * np.abs(obs).clip(1e-3) * rng.standard_normal(obs.shape)
