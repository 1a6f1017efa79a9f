"""The Gymnasium environments ``SWCF-v0`` (one vertical step) and ``SWCF-Forest-v1``.

:class:`SWCFEnv` is a thin adapter after Gymnasium's MuJoCo v5 environments: it checks
its keywords against one table (:mod:`swcf_env.config`), builds the spaces and
delegates — the physics (:mod:`swcf_env.physics`: MuJoCo + hydraulics), the action map
(:mod:`swcf_env.actions`), the observation (:mod:`swcf_env.observation`), the task
(:class:`swcf_env.task.CrossingTask`: reward, success, termination, metrics), faults
(:mod:`swcf_env.faults`) and rendering (:mod:`swcf_env.render`).  docs/architecture.md
says which module owns what.

## Action space — ``Box(-1, 1, (6,) or (8,), float32)``

Cylinder order everywhere: 0 AC left, 1 AC right, 2 DF left, 3 DF right,
4 KL left, 5 KL right (AC: front-wheel leg on the frame, θ1; DF: herringbone on
the front-wheel leg, θ3; KL: rear-wheel leg on the frame, θ9).

| mode | index | meaning | −1 | 0 | +1 |
|---|---|---|---|---|---|
| ``"stroke"`` (default) | 0–5 | target cylinder length | stroke min | length at reset | stroke max |
| ``"valve"`` | 0–5 | valve command, × ``voltage_limit`` (10 V) | −10 V | spool centred | +10 V |
| ``drive_mode="action"`` | 6, 7 | wheel speed left, right, × 2 × paper speed | −6 rad/s | 0 | +6 rad/s |

Stroke targets are piecewise linear around the reset length, so a zero action
holds the reset pose.  Inside every physics substep the target becomes a target
angle (cosine law), the amplifier servo ``u = K_e·(θ* − θ)`` forms the valve
voltage, and the hydraulic bank turns it into spool motion, flow, pressure and
the force on the cylinder, with the piston velocity taken back from MuJoCo.
Actions outside [−1, 1] are clipped and counted in ``info["action_clipped"]``;
NaN/inf or a wrong shape raise ``ValueError``, a non-real dtype (complex, bool,
object, strings) ``TypeError``; lists and integer or float arrays are accepted.

## Observation space — ``Box(-inf, inf, (obs_dim,), float64)``, SI units¹

| index | name | unit |
|---|---|---|
| 0–5 | cylinder lengths (cylinder order) | m |
| 6–11 | cylinder extension rates | m/s |
| 12–17 | leg angles θ1 L/R, θ3 L/R, θ9 L/R | rad |
| 18, 19 | frame roll (about x, forward), pitch (about y, left; + nose down) | rad |
| 20, 21 | roll rate, pitch rate (body frame) | rad/s |
| 22 | base-origin height above the terrain below it | m |
| 23 | velocity of the base origin along the heading (``heading_velocity``) | m/s |
| 24–29 | wheel contact flags front L/R, middle L/R, rear L/R | 1 |
| 30–35 | wheel normal forces, same order | N |
| 36 … 36+P−1 | terrain height at P points along the heading, from ``profile_start`` (−2 m: behind the rear wheels) every ``profile_spacing`` (0.05 m) to 3 m ahead, relative to the terrain under the base origin | m |
| next 12 (valve mode) | spool position / spool limit (6), coil current / current limit (6) | 1 |
| next 6 (``privileged=True``) | load pressures (6) | Pa |

¹ Timing. What MuJoCo's forward pass computes — tendon lengths and rates (entries 0–11),
the frame's orientation (roll, pitch), positions (base height, terrain profile) and the
base velocity (23) — is that of the start of the control period's last physics step, one
physics step (1 ms at the default timestep) before what is read from ``qpos``/``qvel``
(leg angles, roll and pitch rates); wheel forces are the period's mean.  The end state's
cylinder length is the observed one plus its end-of-step rate × the timestep (the
integrator's position update).  ``info`` alike: ``cylinder_length_m``,
``com_position_m``, ``frame_rpy_rad`` and ``x_position`` are of the last step's start,
``joint_angle_rad`` and ``x_velocity`` of its end.

## Reward

``reward = forward + success + com + tilt + effort + end_stop + tip_over`` (the last
five ≤ 0), each in ``info`` as ``reward_*``; weights are keywords
(:class:`swcf_env.task.RewardWeights`).  ``reward_forward`` pays the world-x velocity of the
base origin (``info["x_velocity"]``, :meth:`ChassisPhysics.x_velocity`: the course runs
along +x); the observation's entry 23 is the same point's velocity along the heading.
``reward_end_stop`` counts cylinders within ``task.END_STOP_MARGIN`` (1 mm) of a stroke
end. In the travel pose both AC cylinders stand 0.82 mm short of full stroke (349.18 of
350 mm), so the zero action pays −0.2 per step without reset noise (−0.1 to −0.2 with it,
or 0 where the noise draws the AC legs in); ``end_stop_cost_weight=0`` switches it off.

## Episode end

``terminated`` on tip-over (|roll| or |pitch| > ``tip_over_angle``), frame or leg
contact with the terrain, or physics divergence; ``info["failure"]`` says which
(``"tip_over"``, ``"frame_contact"``, ``"divergence: …"``).  After a divergence the
state is reset to a finite pose, so the last observation is finite and ``reset()``
works as usual.

## Faults

``reset(options={"faults": SPEC})`` or the ``faults=`` keyword (every episode)
injects hydraulic and sensor faults — a stuck valve, a supply-pressure drop, a leaking
cylinder, sensor dropout or noise — at given episode times; ``info["faults"]`` lists
the active ones.  See :mod:`swcf_env.faults` and docs/reliability.md.  ``"faults"`` is
the only reset option; another key raises ``ValueError``.
``truncated`` when 11 s of simulated time have passed (whatever ``frame_skip`` and
``physics_timestep``), or from a ``max_episode_steps`` given to ``gym.make``.  At the
end ``info["episode_metrics"]`` holds the paper's metrics (see :mod:`swcf_env.task`);
``info["course_progress_m"]`` / ``info["obstacles_passed"]`` say how far along the course
the rearmost wheel is (m past the course start, course elements behind it).

## Version history
* ``SWCF-Forest-v1``: a 2 m course (finish line at x = 3.5 m) the PID finishes on flat ground in 9.5 s of the 11, a new course on every
  reset (seeded resets reproducible), progress in ``info``; ``SWCF-Forest-v0`` (a 40 m
  course no episode could finish, one course per env) is withdrawn.
* ``SWCF-v0``: first release; its observation, reward and defaults are unchanged.  Since
  0.x the env truncates at 11 s itself and ``frame_skip`` counts ``physics_timestep``
  substeps (as in Gymnasium's ``MujocoEnv``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.utils import EzPickle, seeding

from swcf_env import episode_steps
from swcf_env import faults as flt
from swcf_env.actions import ActionBox, ActionMap, check_action
from swcf_env.config import EnvConfig, check_keyword, make_config
from swcf_env.observation import CONTACT_THRESHOLD_N, ObservationLayout, Observer
from swcf_env.physics import ChassisPhysics, PhysicsDivergedError
from swcf_env.render import camera, check_camera, check_display, make_renderer, scene_option
from swcf_env.task import CrossingTask
from swcf_env.terrain import ForestConfig, ForestTerrain, StepTerrain, Terrain

__all__ = ["CONTACT_THRESHOLD_N", "RESET_OPTIONS", "ActionBox", "ObservationLayout", "SWCFEnv"]

RESET_OPTIONS = ("faults",)
"""Keys :meth:`SWCFEnv.reset` accepts in ``options``."""


def _from_config(name: str, doc: str) -> property:
    """A read-only attribute that shows ``config.<name>``."""
    return property(lambda self: getattr(self.config, name), doc=doc)


class SWCFEnv(gym.Env, EzPickle):
    """The SWC&F chassis crossing a step (``terrain="step"``) or a forest course.

    The module docstring has the action/observation tables, reward and episode end;
    :data:`swcf_env.config.KEYWORDS` every keyword with its type, default and range
    (SI units). ``frame_skip`` counts ``physics_timestep`` substeps per control step
    (default: as many as make 20 ms); camera keywords as in Gymnasium's ``MujocoEnv``
    (``camera_name`` or ``camera_id``, ``default_camera_config`` for the free camera,
    ``max_geom``, ``visual_options`` {``mujoco.mjtVisFlag``: bool}).  A wrong type raises
    ``TypeError``, a value out of range ``ValueError``, both naming the keyword.
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 50}

    def __init__(self, **kwargs: Any) -> None:
        EzPickle.__init__(self, **kwargs)
        cfg = make_config(kwargs)
        if cfg.render_mode == "human":
            check_display()
        self.config: EnvConfig = cfg
        self.render_mode = cfg.render_mode
        self.metadata = {**type(self).metadata, "render_fps": int(round(1.0 / cfg.dt))}
        self.observation_layout = ObservationLayout.build(
            cfg.profile_points, cfg.profile_start, cfg.profile_spacing,
            cfg.action_mode == "valve", cfg.privileged,
        )  # fmt: skip
        self._default_faults = flt.parse_faults(cfg.faults)
        flt.FaultSchedule(self._default_faults, self.observation_layout)  # name errors now
        self._terrain = self._make_terrain(np.random.default_rng(0))
        self._build_physics()
        check_camera(self.model, cfg)
        self.action_space = ActionBox((6 + (2 if cfg.drive_mode == "action" else 0),))
        self.observation_space = spaces.Box(
            -np.inf, np.inf, (self.observation_layout.size,), np.float64
        )
        self._renderer: mujoco.Renderer | None = None
        self._viewer: Any = None
        self._rebuild_pending = False
        self._ep: _Episode | None = None
        self.physics.reset()
        self.init_qpos = self.data.qpos.copy()
        """Settled reset pose (before reset noise), MuJoCo ``qpos``."""
        self.init_qvel = self.data.qvel.copy()

    # ------------------------------------------------------------------ read-only views
    @property
    def dt(self) -> float:
        """Control period, s (``frame_skip`` × MuJoCo timestep)."""
        return self.config.dt

    frame_skip = _from_config("frame_skip", "MuJoCo substeps per control step.")
    physics_timestep = _from_config("physics_timestep", "MuJoCo timestep, s.")
    action_mode = _from_config("action_mode", '``"stroke"`` or ``"valve"``.')
    profile_points = _from_config("profile_points", "Terrain-profile points in the observation.")
    profile_start = _from_config("profile_start", "First profile point's offset, m.")
    profile_spacing = _from_config("profile_spacing", "Spacing of the profile points, m.")

    @property
    def obstacle_height(self) -> float:
        """Step height, m (0 on the forest)."""
        return self.config.obstacle_height if self.config.terrain == "step" else 0.0

    @property
    def terrain(self) -> Terrain:
        """The terrain of the current episode."""
        return self._terrain

    @property
    def task(self) -> CrossingTask:
        """The task object of the current terrain (reward, success, termination)."""
        return self._task

    # ------------------------------------------------------------------ set-up
    def _make_terrain(self, rng: np.random.Generator) -> Terrain:
        c = self.config
        if c.terrain == "step":
            return StepTerrain(obstacle_height=c.obstacle_height, distance=c.obstacle_distance)
        return ForestTerrain.generate(rng, ForestConfig(course_length=c.course_length))

    def _build_physics(self) -> None:
        self.physics = ChassisPhysics(
            self._terrain, frame_skip=self.config.frame_skip, timestep=self.config.physics_timestep
        )
        self.model, self.data = self.physics.model, self.physics.data
        self._observer = Observer(
            self.physics, self._terrain, self.observation_layout,
            self.config.profile_start, self.config.profile_spacing,
        )  # fmt: skip
        self._task = CrossingTask(
            self.physics, self._terrain, self.config.weights, self.config.tip_over_angle
        )

    def set_obstacle_height(self, height_m: float) -> None:
        """Change the step height (m); takes effect at the next :meth:`reset` (the terrain
        and the MuJoCo model are rebuilt then), and survives pickling. Step terrain only."""
        if self.config.terrain != "step":
            raise ValueError("set_obstacle_height needs terrain='step'")
        h = check_keyword("obstacle_height", height_m)
        self.config = dataclasses.replace(self.config, obstacle_height=h)
        self._ezpickle_kwargs["obstacle_height"] = h
        self._terrain = self._make_terrain(np.random.default_rng(0))
        self._rebuild_pending = True

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset to the settled initial pose (``seed`` seeds noise, randomisation and the
        forest course; without it a forest reset draws a new course from the env's RNG).

        ``options``: ``{"faults": SPEC}`` (see :mod:`swcf_env.faults`) replaces the
        constructor's faults for this episode (``None`` or ``{}``: none); any other key
        raises ``ValueError``.  The input is checked before anything changes: a reset
        with a bad seed or option leaves the env as it was; a failure after the checks
        leaves it needing a reset.
        """
        faults = self._default_faults
        if options is not None:
            if not isinstance(options, Mapping):
                raise TypeError(f"reset options must be a dict or None, got {options!r}")
            unknown = sorted(set(options) - set(RESET_OPTIONS))
            if unknown:
                raise ValueError(
                    f"unknown reset option(s) {unknown}; allowed: {list(RESET_OPTIONS)}"
                )
            if "faults" in options:
                faults = flt.parse_faults(options["faults"])
        schedule = flt.FaultSchedule(faults, self.observation_layout)
        if seed is not None:
            seeding.np_random(seed)  # raises for a bad seed before anything changes
        self._ep = None  # from here on a failure (not of the input) leaves "reset needed"
        super().reset(seed=seed)
        if self.config.terrain == "forest":
            self._terrain = self._make_terrain(self.np_random)
            self._rebuild_pending = True
        if self._rebuild_pending:
            self._close_renderer()
            self._build_physics()
            self._rebuild_pending = False
        p, c = self.physics, self.config
        p.clear_faults()
        p.randomize(self.np_random, c.domain_randomization)
        p.reset()
        if c.reset_noise_scale > 0 or c.reset_position_noise > 0:
            rng = self.np_random
            noise = rng.uniform(-c.reset_noise_scale, c.reset_noise_scale, 6)
            shift = rng.uniform(-c.reset_position_noise, c.reset_position_noise)
            if c.reset_noise_scale > 0:
                p.target_angle[:] = np.clip(p.target_angle + noise, p.angle_min, p.angle_max)
                p.advance(int(round(0.2 / self.model.opt.timestep)), "stroke")
            if shift:
                p.shift_along_x(shift)
        rise = self._terrain.obstacle_height if isinstance(self._terrain, StepTerrain) else 0.0
        self._task.reset(self.dt, rise)
        self._ep = _Episode(
            ActionMap(p, c.action_mode, c.drive_mode == "action"), schedule, p.time,
            episode_steps(c.frame_skip, c.physics_timestep), self.dt, c.frame_skip,
            c.action_mode,
        )  # fmt: skip
        obs, _ = self._observe()
        return obs, self._info(None, {}, failure=None, clipped=0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply one action for ``frame_skip`` physics substeps. Raises ResetNeeded before
        the first successful :meth:`reset` (also on an unpickled or copied env)."""
        ep = self._ep
        if ep is None:
            raise ResetNeeded(
                "call reset() before step() (a new, unpickled or copied SWCFEnv starts "
                "before its first reset)"
            )
        act, clipped = check_action(action, self.action_space.shape)
        p = self.physics
        if ep.faults.faults:
            ep.faults.start(p, ep.steps * ep.dt)
        ep.steps += 1
        com_z_before = p.com_height()
        ep.command = ep.actions.apply(act)
        failure = None
        try:
            p.advance(ep.frame_skip, ep.mode)
        except PhysicsDivergedError as exc:
            failure = f"divergence: {exc}"
            p.recover_from_divergence()
        obs, rpy = self._observe()
        task = self._task
        if failure is None:
            failure = task.failure(rpy)
        x_velocity = p.x_velocity()
        terms = task.step(
            t=p.time - ep.t0, rpy=rpy, x_velocity=x_velocity,
            com_z_before=com_z_before, dt=ep.dt, valve_command=ep.command, failure=failure,
        )  # fmt: skip
        reward = float(sum(terms.values()))
        terminated = failure is not None
        truncated = not terminated and ep.steps >= ep.horizon
        info = self._info(rpy, terms, failure=failure, clipped=clipped,
                          end=terminated or truncated, x_velocity=x_velocity)  # fmt: skip
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _observe(self) -> tuple[np.ndarray, tuple[float, float, float]]:
        """The observation (with valve states, pressures, noise and sensor faults) and the
        frame's (roll, pitch, yaw), rad."""
        obs, rpy = self._observer.observe()
        if self.config.obs_noise_scale > 0:
            obs = self._observer.add_noise(obs, self.config.obs_noise_scale, self.np_random)
        ep = self._ep
        if ep is not None and ep.faults.sensor:
            ep.faults.corrupt(obs, ep.steps * ep.dt, self.np_random)
        return obs, rpy

    def _info(
        self,
        rpy: tuple[float, float, float] | None,
        terms: dict[str, float],
        *,
        failure: str | None,
        clipped: int,
        end: bool = False,
        x_velocity: float | None = None,
    ) -> dict[str, Any]:
        p, task = self.physics, self._task
        progress, passed = task.last_progress
        ep = self._ep
        info: dict[str, Any] = {
            "cylinder_length_m": p.cylinder_lengths(),
            "joint_angle_rad": p.leg_angles(),
            "com_position_m": p.com_position(),
            "frame_rpy_rad": p.frame_rpy() if rpy is None else np.array(rpy),
            "wheel_normal_force_n": p.wheel_normal_forces() if rpy is not None else np.zeros(6),
            "x_position": p.base_x(),
            "x_velocity": p.x_velocity() if x_velocity is None else x_velocity,
            "course_progress_m": progress,
            "obstacles_passed": passed,
            "is_success": bool(task.success),
            "action_clipped": clipped,
            "failure": failure,
            "faults": [] if ep is None or not ep.faults.faults else self.active_faults(),
        }
        info.update(terms)
        if end:
            info["episode_metrics"] = self.episode_metrics()
        return info

    def active_faults(self) -> list[dict[str, Any]]:
        """The faults acting now (as in ``info["faults"]``): dicts with ``kind`` and the
        fault's parameters; hydraulic faults from their start to the episode's end,
        sensor faults inside their window."""
        ep = self._ep
        return [] if ep is None or not ep.faults.faults else ep.faults.active(ep.steps * self.dt)

    def episode_metrics(self) -> dict[str, object]:
        """The paper's metrics of the episode so far (also in ``info`` at the end), with
        the course progress (m) and course elements passed."""
        rec = self._task.recorder
        if self._ep is None or rec is None or not rec.time:
            raise RuntimeError("episode_metrics() needs at least one step after reset()")
        progress, passed = self._task.progress()
        return {**rec.metrics(), "course_progress_m": progress, "obstacles_passed": passed}

    # ------------------------------------------------------------------ MujocoEnv conventions
    def set_state(self, qpos: Any, qvel: Any) -> None:
        """Set MuJoCo's ``qpos`` (nq,) and ``qvel`` (nv,) (``mj_forward`` after; the
        hydraulic state is kept). Needs a reset first; bad input changes nothing."""
        if self._ep is None:
            raise ResetNeeded("call reset() before set_state()")
        m = self.model
        q = np.asarray(qpos, dtype=float)
        v = np.asarray(qvel, dtype=float)
        if q.shape != (m.nq,) or v.shape != (m.nv,):
            raise ValueError(
                f"qpos must have shape ({m.nq},), qvel ({m.nv},); got {q.shape}, {v.shape}"
            )
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise ValueError("qpos and qvel must be finite")
        self.data.qpos[:] = q
        self.data.qvel[:] = v
        mujoco.mj_forward(m, self.data)

    def state_vector(self) -> np.ndarray:
        """``concatenate([qpos, qvel])`` of the MuJoCo state."""
        return np.concatenate([self.data.qpos.flat, self.data.qvel.flat])

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        """``rgb_array``/``depth_array``: an image from the configured camera; ``human``:
        the passive viewer."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode to gym.make")
            return None
        if self.render_mode == "human":
            if self._viewer is None:
                import mujoco.viewer

                self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
            return None
        c = self.config
        if self._renderer is None:
            self._renderer = make_renderer(self.model, c.width, c.height, c.max_geom)
        r = self._renderer
        if self.render_mode == "depth_array":
            r.enable_depth_rendering()
        r.update_scene(self.data, camera=camera(self.model, c), scene_option=scene_option(c))
        img = r.render()
        if self.render_mode == "depth_array":
            r.disable_depth_rendering()
        return img

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def close(self) -> None:
        """Release renderer and viewer; safe to call twice."""
        self._close_renderer()
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


@dataclasses.dataclass
class _Episode:
    """What one episode adds to the env: made by a successful reset."""

    actions: ActionMap
    faults: flt.FaultSchedule
    t0: float
    """Physics time at the episode's start (after the reset's settling), s."""
    horizon: int
    """Control steps in 11 s of simulated time."""
    dt: float
    """Control period, s."""
    frame_skip: int
    """Physics substeps per control step."""
    mode: str
    """Action mode, ``"stroke"`` or ``"valve"``."""
    steps: int = 0
    command: list[float] = dataclasses.field(default_factory=lambda: [0.0] * 6)
