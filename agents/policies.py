"""The paper's reference controllers as policies with SB3's ``predict`` signature.

Both run the same **crossing sequence** (paper Fig. 5, §2.4) and differ only in how a
target leg angle becomes a cylinder command:

* :class:`PIDPolicy` — Table 3's PID per mechanism closes the joint-angle loop through
  the valve command (``action_mode="valve"``), in the unit convention of
  :mod:`swcf_env.hydraulics.transfer` (error in rad, PID output = valve voltage).
* :class:`OpenLoopPolicy` — the paper's "conventional control" (without PID): the same
  stage targets reached by a timed valve schedule (``action_mode="valve"``), each valve
  held open for the stroke change divided by the cylinder's nominal no-load speed; no
  angle feedback.
* :class:`ServoPolicy` — a third reading: the stage targets sent as stroke commands
  (``action_mode="stroke"``), so the environment's amplifier servo (K_e, no PID) moves
  the legs, a proportional angle loop.

They read only the observation (through the env's public
:class:`~swcf_env.env.ObservationLayout`) and the obstacle height when the task states
it (``obstacle_height`` given, or the env's declared height when it is > 0; otherwise, as
on a forest course, the first edge's rise in the observed profile); no simulator
internals.  The sequence crosses one obstacle: after ``rear_on`` it stays in the travel
posture.

Crossing sequence (stage switching from observed wheel/terrain positions, not a clock):

1. ``approach`` — travel posture (the initial pose).
2. ``front_lift`` — the front wheels come within ``lead_m`` of the step face: the
   herringbone front mechanism (AC with DF) lifts them ``h + clearance`` above the
   middle wheels (the frame stays level on the middle and rear wheels).
3. ``front_on`` — front wheel centres past the edge: put them down on the step.
4. ``middle_lift`` — the middle wheels near the face: the herringbone rear mechanism
   (DF, with AC) rotates the herringbone about the front wheels to lift the middle
   wheels, the rear legs extend to raise the frame's rear.
5. ``middle_on`` — middle wheel centres past the edge: herringbone level on the step.
6. ``rear_climb`` — the rear wheels near the face: the rear legs (KL) stay fully
   extended, holding the frame's rear up (less pitch), while the rear wheels climb the
   face on traction.  The paper lifts them clear with KL; in our model the frame is
   still pitched nose-up here (the front and middle wheels can share the step top only
   below about 5° of pitch, :func:`swcf_env.kinematics.least_pitch_middle_on_step`), so
   the front wheels hang in the air and the rear wheels carry load: KL raising them
   lowers the frame's rear and pitched it past the 35° tip-over limit at 411.1 mm.
7. ``rear_on`` / ``done`` — past the edge: back to the travel posture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from swcf_env import kinematics as kin
from swcf_env.hydraulics.pid import DiscretePID, PIDConvention, pid_convention
from swcf_env.params import ASSUMPTIONS, GEOMETRY, HYDRAULICS
from swcf_env.physics import CYLINDER_MECHANISMS

STAGES = (
    "approach",
    "front_lift",
    "front_on",
    "middle_lift",
    "middle_on",
    "rear_climb",
    "rear_on",
)


@dataclass(frozen=True)
class SequenceConfig:
    """Distances (m) and rates of the crossing sequence.

    ``lead_m`` and ``cylinder_speed_m_s`` are chosen so the front wheels are lifted
    clear before they reach the step face at the default drive speed (0.5 m/s): AC's
    full 100 mm stroke takes 0.67 s at 0.15 m/s, in which the chassis covers 0.33 of the
    0.6 m lead.  Measured (PID, 411.1 mm, seeds 0–4, elliptic cones, step μ 0.7): 0.10 m/s
    crossed on 0 of 5 (the rear wheels reach the face too late to climb it within the
    11 s), 0.15 m/s on 5 of 5, θ1 fraction 0.9 on none; with step μ 1.0, lead 0.6 or
    0.8 m and ``rear_lead_m`` 0.1 or 0.3 m made no difference
    (``benchmarks/sequence_sweep.py``).
    """

    clearance_m: float = 0.05
    """Extra lift above the step top."""
    press_m: float = 0.03
    """How far a wheel put down on the step is commanded below the top (it takes load)."""
    lead_m: float = 0.60
    """Start lifting when a wheel's leading edge is this far from the step face."""
    cylinder_speed_m_s: float = 0.15
    """Rate at which the reference cylinder lengths move to a new stage's targets
    ("the hydraulic cylinders AC and DF moving at the same speed", §4.2)."""
    rear_lead_m: float = 0.10
    """``lead_m`` for the rear wheels: the ``rear_climb`` stage (same targets as
    ``middle_on``) is entered this far from the face; it marks the timeline."""
    past_m: float = 0.12
    """A wheel counts as over the step when its centre is this far past the edge."""
    edge_threshold_m: float = 0.05
    """Smallest rise in the terrain profile that counts as a step."""
    middle_lift_theta1_fraction: float = 0.75
    """θ1 while the middle wheels are lifted, as a fraction of the AC range (1 = AC fully
    out: the frame's front pushed up most).  Measured (PID, 411.1 mm, seeds 0–4, default
    reset noise, 0.15 m/s): 0.75 crosses on 5 of 5, 0.9 on none."""


class CrossingSequence:
    """Observation → six target leg angles (rad, cylinder order), stage by stage."""

    def __init__(
        self,
        layout: Any,
        obstacle_height: float | None,
        config: SequenceConfig = SequenceConfig(),
    ) -> None:
        self.layout = layout
        self.known_height = obstacle_height
        self.cfg = config
        self.profile_x = np.asarray(layout.profile_x)
        pose = kin.initial_pose()
        self.travel = np.array([pose.theta1] * 2 + [pose.theta3] * 2 + [pose.theta9] * 2)
        self.depth0 = kin.initial_depth()
        self.radius = ASSUMPTIONS.wheel_radius
        self.cylinders = kin.CylinderMap(CYLINDER_MECHANISMS)
        g = GEOMETRY
        self._a1, self._a3 = g.a1, g.a3
        self._am = kin.middle_arm_length()
        self._gamma = kin.middle_arm_included_angle()
        self._x9 = -g.L1
        self._cache: dict[tuple[str, float], tuple[np.ndarray, np.ndarray]] = {}
        self._profile, self._legs = layout.profile, layout.leg_angles
        self._pitch = layout.roll_pitch.start + 1
        self._px = tuple(float(x) for x in layout.profile_x)
        self.reset()

    def reset(self) -> None:
        """Start a new episode at ``approach``."""
        self.stage = 0
        self.height = self.known_height
        self.reference_lengths: np.ndarray | None = None
        self._ref: list[float] = []  # reference_lengths as floats
        self._ref_angles: np.ndarray | None = None  # their angles (rad)
        self._goal_key: tuple[int, float] | None = None
        self._goal_now: tuple[np.ndarray, np.ndarray, list[float]] | None = None

    @property
    def stage_name(self) -> str:
        """Name of the current stage."""
        return STAGES[self.stage]

    # ------------------------------------------------------------------ perception
    def _edge(self, obs: np.ndarray) -> tuple[float, float] | None:
        """(edge x from the base origin along the heading (m), step height (m)) or None."""
        prof = obs[self._profile]
        rise = prof[1:] - prof[:-1]
        k = int(rise.argmax())
        top = rise.item(k)
        if top < self.cfg.edge_threshold_m:
            return None
        return 0.5 * (self._px[k] + self._px[k + 1]), top

    def _wheel_x(self, obs: np.ndarray) -> tuple[float, float, float]:
        """Horizontal offset (m) of each wheel pair's centre from the base origin: the
        closed forms of :func:`swcf_env.kinematics.wheel_centers` (eqs. 5, 9 and the
        middle arm), averaged left/right and turned by the observed pitch."""
        a = obs[self._legs].tolist()
        t1, t3, t9 = 0.5 * (a[0] + a[1]), 0.5 * (a[2] + a[3]), 0.5 * (a[4] + a[5])
        c1, s1 = math.cos(t1), math.sin(t1)
        psi = t1 - t3
        front = (
            self._a1 * c1 + self._a3 * math.cos(psi),
            -self._a1 * s1 - self._a3 * math.sin(psi),
        )
        phi = -psi - self._gamma
        middle = (
            self._a1 * c1 + self._am * math.cos(phi),
            -self._a1 * s1 + self._am * math.sin(phi),
        )
        rear = (self._x9 + GEOMETRY.a5 * math.cos(t9), -GEOMETRY.a5 * math.sin(t9))
        pitch = obs.item(self._pitch)
        cp, sp = math.cos(pitch), math.sin(pitch)
        xf, xm, xr = (x * cp + y * sp for x, y in (front, middle, rear))
        return xf, xm, xr

    # ------------------------------------------------------------------ targets
    def _goal(self, stage: str, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(target angles (rad), their cylinder lengths (m)) of ``stage``, cached."""
        key = (stage, round(h, 4))
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        c, p, d0 = self.cfg.clearance_m, self.cfg.press_m, self.depth0
        t9_0 = self.travel[4]
        t9_low = kin.angle_limits("KL")[0]  # rear leg fully down: raises the frame's rear
        if stage in ("approach", "rear_on"):
            t1, t3, _ = kin.herringbone_angles(d0, d0)
            t9 = t9_0
        elif stage in ("front_lift", "front_on"):
            # frame level on the middle and rear wheels; front wheels up, then put down
            front = d0 - (h + c) if stage == "front_lift" else d0 - h + p
            t1, t3, _ = kin.herringbone_angles(front, d0)
            t9 = t9_0
        elif stage == "middle_lift":
            # the herringbone rear mechanism at its end: DF fully in (θ3 min) turns the
            # herringbone about the front wheels on the step, AC fully out (θ1 max) pushes
            # the frame's front up, the rear legs fully down raise its rear
            lo, hi = kin.angle_limits("AC")
            t1 = lo + self.cfg.middle_lift_theta1_fraction * (hi - lo)
            t3, t9 = kin.angle_limits("DF")[0], t9_low
        else:  # middle_on, rear_climb: herringbone back to travel, rear legs extended
            t1, t3, _ = kin.herringbone_angles(d0, d0)
            t9 = t9_low
        out = np.array([t1, t1, t3, t3, t9, t9])
        self._cache[key] = (out, self.cylinders.to_lengths(out))
        return self._cache[key]

    def reference(self, obs: np.ndarray, dt: float) -> np.ndarray:
        """Advance the stage machine; return reference angles (rad) that move towards the
        stage targets with every cylinder at ≤ ``cylinder_speed_m_s``."""
        goal = self._advance_floats(obs)[2]
        ref = self.reference_lengths
        if ref is None:
            ref = self.reference_lengths = self.cylinders.to_lengths(self.travel)
            self._ref = ref.tolist()
        if self._ref_angles is not None and self._ref == goal:  # at the goal: no move
            return self._ref_angles.copy()
        step = self.cfg.cylinder_speed_m_s * dt
        # ref += clip(goal − ref, −step, step), per cylinder in floats (np.clip's rule)
        lo, moved, new = -step, False, []
        for g, r in zip(goal, self._ref, strict=True):
            m = g - r
            if m == m:
                m = m if m > lo else lo
                m = m if m < step else step
            x = r + m
            moved = moved or x != r
            new.append(x)
        if moved or self._ref_angles is None:
            self._ref = new
            ref[:] = new
            self._ref_angles = self.cylinders.to_angles(ref)
        return self._ref_angles.copy()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Advance the stage machine on ``obs``; return the six target angles (rad)."""
        return self._advance(obs)[0]

    def _advance(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance the stage machine on ``obs``; return the stage's (angles, lengths)."""
        angles, lengths, _ = self._advance_floats(obs)
        return angles, lengths

    def _advance_floats(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[float]]:
        """:meth:`_advance`, with the lengths also as floats."""
        edge = self._edge(obs)
        s = self.stage
        if edge is not None:
            x_edge, rise = edge
            if self.height is None:
                self.height = rise
            if s < 6:
                xf, xm, xr = self._wheel_x(obs)
                r, lead, past = self.radius, self.cfg.lead_m, self.cfg.past_m
                while s < 6:  # stage s ends when its wheel pair reaches its mark
                    if s == 0:
                        go = x_edge - xf < r + lead
                    elif s == 1:
                        go = xf - x_edge > past
                    elif s == 2:
                        go = x_edge - xm < r + lead
                    elif s == 3:
                        go = xm - x_edge > past
                    elif s == 4:
                        go = x_edge - xr < r + self.cfg.rear_lead_m
                    else:
                        go = xr - x_edge > past
                    if not go:
                        break
                    s += 1
                self.stage = s
        h = self.height if self.height is not None else 0.0
        key = (s, h)
        if key != self._goal_key or self._goal_now is None:
            angles, lengths = self._goal(STAGES[s], h)
            self._goal_key, self._goal_now = key, (angles, lengths, lengths.tolist())
        return self._goal_now


class _ReferencePolicy:
    """Shared SB3-style ``predict`` plumbing (batched or single observations)."""

    env_kwargs: dict[str, Any] = {}

    def __init__(
        self,
        env: Any,
        obstacle_height: float | None = None,
        config: SequenceConfig = SequenceConfig(),
    ) -> None:
        self.layout = env.get_wrapper_attr("observation_layout")
        self.dt = float(env.get_wrapper_attr("dt"))
        mode = env.get_wrapper_attr("action_mode")
        if mode != self.required_mode:
            raise ValueError(
                f"{type(self).__name__} needs action_mode={self.required_mode!r}, env has {mode!r}"
            )
        if obstacle_height is None:
            declared = float(env.get_wrapper_attr("obstacle_height"))
            # no declared step (a forest course): each edge's height is read off the profile
            obstacle_height = declared if declared > 0.0 else None
        self.sequence = CrossingSequence(self.layout, obstacle_height, config)
        self.sign = self.sequence.cylinders.direction
        self._started = False

    required_mode = "stroke"

    def reset(self) -> None:
        """Forget the episode (stage machine and controller states)."""
        self.sequence.reset()
        self._started = False

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3's signature: ``(action, state)``; observation shape (obs_dim,) or (1, obs_dim)."""
        obs = np.asarray(observation, dtype=float)
        batched = obs.ndim == 2
        if batched and obs.shape[0] != 1:
            raise ValueError(f"reference policies act on one env; got a batch of {obs.shape[0]}")
        o = obs[0] if batched else obs
        if episode_start is not None and bool(np.asarray(episode_start).ravel()[0]):
            self.reset()
        if not self._started:
            self._start(o)
            self._started = True
        action = self._act(o, self.sequence.reference(o, self.dt)).astype(np.float32)
        return (action[None] if batched else action), state

    def _start(self, obs: np.ndarray) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _act(self, obs: np.ndarray, target: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError


class ServoPolicy(_ReferencePolicy):
    """The crossing sequence as stroke commands (``action_mode="stroke"``): the env's
    K_e proportional servo closes the angle loop."""

    env_kwargs: dict[str, Any] = {"action_mode": "stroke"}
    required_mode = "stroke"

    def _start(self, obs: np.ndarray) -> None:
        # the stroke action is piecewise linear around the reset lengths (env docs)
        self.reset_lengths = obs[self.layout.cylinder_lengths].copy()
        self.stroke_lo = self.sequence.cylinders.length_min
        self.stroke_hi = self.sequence.cylinders.length_max

    def _act(self, obs: np.ndarray, target: np.ndarray) -> np.ndarray:
        length = self.sequence.cylinders.to_lengths(target)
        mid = self.reset_lengths
        up = (length - mid) / np.maximum(self.stroke_hi - mid, 1e-9)
        down = (length - mid) / np.maximum(mid - self.stroke_lo, 1e-9)
        return np.clip(np.where(length >= mid, up, down), -1.0, 1.0)


def no_load_speed_per_volt(mechanism: str) -> float:
    """Steady no-load piston speed per valve volt, m/(s·V): the spool's static gain
    (G1 at s = 0, eq. 34) times K_q / A_p (eq. 39 without load pressure)."""
    h = HYDRAULICS
    spool_m_per_v = (1.0 / h.R) * h.K_I / (h.K_s + h.K_y)
    return spool_m_per_v * h.K_q / h.A_p[mechanism]


class OpenLoopPolicy(_ReferencePolicy):
    """The paper's "without PID": a timed valve schedule, no angle feedback.

    Each control step the crossing sequence's reference cylinder lengths move towards
    the stage targets at ``cylinder_speed_m_s`` (:meth:`CrossingSequence.reference`); the
    valve gets the voltage whose *nominal no-load* speed is that reference speed,
    ``u = v_ref / (no-load speed per volt)`` (:func:`no_load_speed_per_volt`), so each
    valve stays open for stroke change / speed and closes when the reference stops.
    Under load the pistons run slower than nominal and nothing corrects the lag; the
    stage switching still reads the observed wheel positions (as the PID's does).
    """

    env_kwargs: dict[str, Any] = {"action_mode": "valve", "frame_skip": 10}
    required_mode = "valve"

    def _start(self, obs: np.ndarray) -> None:
        self.gain = np.array([no_load_speed_per_volt(m) for m in CYLINDER_MECHANISMS])
        self.vlim = ASSUMPTIONS.voltage_limit
        self.previous: np.ndarray | None = None

    def _act(self, obs: np.ndarray, target: np.ndarray) -> np.ndarray:
        ref = self.sequence.reference_lengths
        now = np.array(ref, dtype=float)
        speed = np.zeros(6) if self.previous is None else (now - self.previous) / self.dt
        self.previous = now
        return (speed / self.gain / self.vlim).clip(-1.0, 1.0)


class PIDPolicy(_ReferencePolicy):
    """Table 3's PID on each leg angle, output through the valve (``action_mode="valve"``).

    ``gains="paper"`` (default) uses Table 3; ``"retuned"`` and ``"capped"`` are the
    named variants of :func:`swcf_env.hydraulics.transfer.pid_gains`.  Run it at a control
    period of 10 ms or less (``frame_skip=10``): the paper's THRW&M gains are unstable
    when sampled at the default 20 ms (see ``docs/hydraulics.md``).  In the env, Table 3's
    DF gain also sustains a ≈ 7 Hz bounce of the chassis on its tyres once a crossing
    event has excited it; ``"capped"`` (DF's Kp at K_e) does not (docs/paper-reproduction.md,
    ``task.pid_capped_*``).
    """

    env_kwargs: dict[str, Any] = {"action_mode": "valve", "frame_skip": 10}
    required_mode = "valve"

    def __init__(
        self,
        env: Any,
        gains: str = "paper",
        obstacle_height: float | None = None,
        config: SequenceConfig = SequenceConfig(),
    ) -> None:
        super().__init__(env, obstacle_height, config)
        self.gains = gains
        self.conventions: list[PIDConvention] = [
            pid_convention(m, gains) for m in CYLINDER_MECHANISMS
        ]
        self.pid = DiscretePID(self.conventions, self.dt)
        """The digital PID law (the one :func:`~swcf_env.hydraulics.transfer.closed_loop_figures`
        analyses), one channel per cylinder, at the control period."""

    def _start(self, obs: np.ndarray) -> None:
        self._fresh = True

    def _act(self, obs: np.ndarray, target: np.ndarray) -> np.ndarray:
        error = (target - obs[self.layout.leg_angles]) * self.sign  # rad, + extends
        if self._fresh:  # bumpless start: no derivative kick from the first error
            self.pid.reset(error)
            self._fresh = False
        return self.pid.step(error) / self.pid.vlim


class CappedPIDPolicy(PIDPolicy):
    """:class:`PIDPolicy` with ``gains="capped"``: Table 3, DF's Kp lowered to K_e."""

    def __init__(
        self,
        env: Any,
        obstacle_height: float | None = None,
        config: SequenceConfig = SequenceConfig(),
    ) -> None:
        super().__init__(env, "capped", obstacle_height, config)


class ZeroAction:
    """The policy of the zero action (SB3's ``predict``), in whatever the env's action
    space means: base of :class:`HoldPolicy` and of ``agents.residual.ZeroResidual``."""

    def __init__(self, env: Any) -> None:
        self.shape = env.action_space.shape

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Zero action (batched when the observation is)."""
        obs = np.asarray(observation)
        zeros = np.zeros(self.shape, dtype=np.float32)
        return (zeros[None] if obs.ndim == 2 else zeros), state


class HoldPolicy(ZeroAction):
    """Baseline: legs held at their reset lengths (zero stroke action), wheels driving.

    Shows what the chassis does with no crossing sequence at all: it climbs neither the
    300 mm nor the 411.1 mm step (tests/test_policies.py), so the reference policies'
    crossing sequence is what gets it over.
    """

    env_kwargs: dict[str, Any] = {"action_mode": "stroke"}
