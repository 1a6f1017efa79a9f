"""The crossing task: reward terms, success, termination, progress and the paper's metrics.

Pure numpy on quantities the physics layer measures (its public methods); no MuJoCo here.
:class:`CrossingTask` is the task object the env delegates to.

The paper's metrics (§5, Figs. 13–15), as we compute them for one episode:

* ``com_fluctuation_mm`` — CoM vertical fluctuation amplitude (the paper: "the
  fluctuation of the centre of mass in the vertical direction"): peak-to-peak of the
  CoM height's deviation from the profile the geometry prescribes
  (:func:`prescribed_com_profile`: level at its start height until the first wheel
  touches the step, then up by a third of the step height as each wheel pair passes
  the face, level after), in mm.  Its corners are measured events: no free window.
* ``swing_x_deg`` / ``swing_z_deg`` — frame swing amplitudes about the paper's X
  (forward: roll) and Z (lateral: pitch) axes: peak-to-peak of roll / pitch, deg.
* ``response_time_s`` — the paper's "response time", per stage transition: after each
  wheel pair's centres pass the step face (front, middle, rear: the three stages'
  ends), the time until the CoM deviation from the profile is back within
  ±``response_band_m`` (5 mm), s; the longest of the transitions
  (:func:`transition_response_times`).  0 when it never leaves the band.
* ``mean_wheel_load_n`` / ``contact_fraction`` — per wheel pair (front, middle, rear),
  over the crossing (first contact to success or the end): the mean normal force, N,
  and the fraction of control steps with the pair's wheels in contact (force > 50 N),
  the paper's adhesion claim.
* ``peak_wheel_force_n`` — peak normal force per wheel pair (front, middle, rear), N.
* ``airborne_fraction`` — fraction of the episode's control steps with no wheel in
  contact (every normal force ≤ 50 N): the chassis bouncing off its tyres.
* ``crossing_time_s`` — time from the first wheel reaching the obstacle (touching it, or
  on the step terrain its leading edge at the face) to success, s
  (``nan`` without success).
* ``success`` — all six wheels on top of the obstacle with the frame upright.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

PAIRS = ("front", "middle", "rear")
"""Wheel pairs, in the wheel order's pairs."""
CONTACT_FORCE_N = 50.0
"""A wheel counts as in contact above this normal force, N (≈ 3 % of its static load)."""


MAX_REWARD_WEIGHT = 1e6
"""Largest reward weight or paid amount: every reward term stays finite (the defaults are
≤ 100)."""


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the named reward terms (Gymnasium v5 style: each a constructor kwarg),
    each in [0, :data:`MAX_REWARD_WEIGHT`].

    reward = forward + success − com − tilt − effort − end_stop − tip_over
    """

    forward_reward_weight: float = 1.0
    """× world-x velocity of the base origin (m/s, ``info["x_velocity"]``)."""
    success_reward: float = 100.0
    """Paid once, the first step the crossing succeeds."""
    com_cost_weight: float = 5.0
    """× squared vertical CoM velocity ((m/s)²)."""
    tilt_cost_weight: float = 2.0
    """× (roll² + pitch²) (rad²)."""
    effort_cost_weight: float = 0.01
    """× mean squared normalised valve command (1)."""
    end_stop_cost_weight: float = 0.1
    """× number of cylinders at a stroke end."""
    tip_over_cost: float = 100.0
    """Paid once on a tip-over or frame collision."""

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            what = f"a finite number in [0, {MAX_REWARD_WEIGHT:g}]"
            if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
                raise TypeError(f"{name} must be {what}, got {value!r}")
            if not (math.isfinite(value) and 0 <= value <= MAX_REWARD_WEIGHT):
                raise ValueError(f"{name} must be {what}, got {value!r}")
            object.__setattr__(self, name, float(value))


def reward_terms(
    weights: RewardWeights,
    *,
    x_velocity: float,
    com_vertical_velocity: float,
    roll: float,
    pitch: float,
    valve_command: np.ndarray,
    end_stops: int,
    newly_successful: bool,
    tipped: bool,
) -> dict[str, float]:
    """The signed reward terms of one step; their sum is the reward.

    ``valve_command`` is a sequence of normalised commands (six in the env)."""
    n = len(valve_command)
    if 0 < n < 8:
        # np.mean(np.square(c)) of fewer than 8 entries: numpy sums them in order from 0
        # (its pairwise sum starts above 8), so this is the same float, without numpy
        sq = 0.0
        for c in valve_command:
            sq += c * c
        mean_sq = float(sq / n)
    else:
        mean_sq = float(np.mean(np.square(valve_command)))
    return {
        "reward_forward": weights.forward_reward_weight * x_velocity,
        "reward_success": weights.success_reward if newly_successful else 0.0,
        "reward_com": -weights.com_cost_weight * com_vertical_velocity**2,
        "reward_tilt": -weights.tilt_cost_weight * (roll * roll + pitch * pitch),
        "reward_effort": -weights.effort_cost_weight * mean_sq,
        "reward_end_stop": -weights.end_stop_cost_weight * end_stops,
        "reward_tip_over": -weights.tip_over_cost if tipped else 0.0,
    }


def detrend(signal: np.ndarray, dt: float, window_s: float) -> np.ndarray:
    """``signal`` minus its centred moving average over ``window_s`` (edges: shrinking window).

    The earlier, windowed CoM-fluctuation definition; kept for the sensitivity rows of
    the reproduction report (how much a free window moves the number)."""
    n = len(signal)
    if n == 0:
        return signal
    half = max(1, int(round(window_s / dt / 2)))
    csum = np.concatenate([[0.0], np.cumsum(signal)])
    idx = np.arange(n)
    lo = np.clip(idx - half, 0, n)
    hi = np.clip(idx + half + 1, 0, n)
    return signal - (csum[hi] - csum[lo]) / (hi - lo)


def prescribed_com_profile(
    time: np.ndarray,
    start_height: float,
    rise: float,
    contact_time: float | None,
    transitions: list[float],
) -> np.ndarray:
    """CoM height (m) the crossing prescribes at ``time`` (s), piecewise linear:
    ``start_height`` until ``contact_time`` (first wheel on the step, or the first
    transition if earlier: a pair lifted clear touches nothing), then a third of
    ``rise`` (m, the step height) more as each wheel pair passes the face (``transitions``,
    s: front, middle, rear), level after the last.  Without a contact it is level."""
    t = np.asarray(time, dtype=float)
    if contact_time is None or len(t) == 0:
        return np.full_like(t, start_height)
    start = min([contact_time, *transitions[:1]])
    knots_t = [start] + [max(x, start) for x in transitions[:3]]
    knots_z = [start_height + rise * k / 3.0 for k in range(len(knots_t))]
    return np.interp(t, knots_t, knots_z)


def transition_response_times(
    time: np.ndarray, deviation: np.ndarray, transitions: list[float], band: float
) -> list[float]:
    """For each transition time (s), the time (s) until ``|deviation|`` (m) is back within
    ``band`` (m) (0 if it already is); a transition not settled by the end counts to the
    end."""
    t = np.asarray(time, dtype=float)
    out = np.abs(np.asarray(deviation, dtype=float)) > band
    times = []
    for t0 in transitions:
        k = int(np.searchsorted(t, t0))
        inside = np.flatnonzero(~out[k:])
        end = t[k + inside[0]] if inside.size else t[-1]
        times.append(float(end - t[min(k, len(t) - 1)]))
    return times


@dataclass
class EpisodeRecorder:
    """Collects per-step signals and reduces them to the paper's metrics."""

    dt: float
    rise_m: float = 0.0
    """Step height the profile rises by, m."""
    response_band_m: float = 0.005
    """Band of :func:`transition_response_times`, m."""
    time: list[float] = field(default_factory=list)
    com_z: list[float] = field(default_factory=list)
    roll: list[float] = field(default_factory=list)
    pitch: list[float] = field(default_factory=list)
    wheel_force: list[np.ndarray] = field(default_factory=list)
    first_contact_time: float | None = None
    success_time: float | None = None
    transition_times: list[float] = field(default_factory=list)
    """When the front, middle, rear pair's centres passed the step face, s."""

    def record(
        self,
        t: float,
        com_z: float,
        roll: float,
        pitch: float,
        wheel_force: np.ndarray,
        touching_obstacle: bool,
        success: bool,
        pairs_past: int = 0,
    ) -> None:
        """Store one control step (SI units); ``pairs_past``: how many wheel pairs (from
        the front) have both centres past the step face."""
        self.time.append(t)
        self.com_z.append(com_z)
        self.roll.append(roll)
        self.pitch.append(pitch)
        self.wheel_force.append(np.array(wheel_force, dtype=float))
        if touching_obstacle and self.first_contact_time is None:
            self.first_contact_time = t
        if success and self.success_time is None:
            self.success_time = t
        while len(self.transition_times) < pairs_past:
            self.transition_times.append(t)

    def metrics(self) -> dict[str, object]:
        """The paper's metrics of the episode so far (report units: mm, deg, s, N)."""
        if not self.time:
            raise RuntimeError("no steps recorded")
        z = np.asarray(self.com_z)
        t = np.asarray(self.time)
        profile = prescribed_com_profile(
            t, z[0], self.rise_m, self.first_contact_time, self.transition_times
        )
        dev = z - profile
        roll = np.degrees(np.asarray(self.roll))
        pitch = np.degrees(np.asarray(self.pitch))
        forces = np.asarray(self.wheel_force)  # (T, 6): front L/R, middle L/R, rear L/R
        peaks = forces.max(axis=0)
        t0 = self.first_contact_time if self.first_contact_time is not None else t[-1]
        t1 = self.success_time if self.success_time is not None else t[-1]
        window = forces[(t >= t0) & (t <= t1)]
        if len(window) == 0:
            window = forces[-1:]
        pair_load = window.reshape(len(window), 3, 2).mean(axis=2)
        in_contact = (window > CONTACT_FORCE_N).reshape(len(window), 3, 2).all(axis=2)
        settle = transition_response_times(t, dev, self.transition_times, self.response_band_m)
        success = self.success_time is not None
        crossing = (
            self.success_time - self.first_contact_time
            if success and self.first_contact_time is not None
            else float("nan")
        )
        return {
            "success": success,
            "com_fluctuation_mm": 1e3 * float(dev.max() - dev.min()),
            "swing_x_deg": float(roll.max() - roll.min()),
            "swing_z_deg": float(pitch.max() - pitch.min()),
            "response_time_s": max(settle) if settle else 0.0,
            "transition_response_s": settle,
            "transition_times_s": list(self.transition_times),
            "first_contact_s": self.first_contact_time,
            "success_s": self.success_time,
            "peak_wheel_force_n": {
                "front": float(peaks[0:2].max()),
                "middle": float(peaks[2:4].max()),
                "rear": float(peaks[4:6].max()),
            },
            "mean_wheel_load_n": dict(
                zip(PAIRS, (float(v) for v in pair_load.mean(axis=0)), strict=True)
            ),
            "contact_fraction": dict(
                zip(PAIRS, (float(v) for v in in_contact.mean(axis=0)), strict=True)
            ),
            "airborne_fraction": float((forces <= CONTACT_FORCE_N).all(axis=1).mean()),
            "crossing_time_s": float(crossing),
            "duration_s": float(self.time[-1]),
        }


UPRIGHT_ANGLE = math.radians(10.0)
"""Success needs |roll| and |pitch| below this, rad."""
TOUCH_TOL = 0.01
"""Reach beyond the tyre radius within which a wheel touches an obstacle, m."""
END_STOP_MARGIN = 1e-3
"""A cylinder within this of a stroke end counts as at the end stop, m."""


class CrossingTask:
    """The crossing task on one physics and terrain: reward terms, success, termination,
    course progress and the paper's metrics (:class:`EpisodeRecorder`).

    Reads the physics only through its public methods.  Success: every wheel centre past
    the terrain's goal line (:attr:`~swcf_env.terrain.Terrain.goal_x`: the step face, or
    the forest course's finish line) and resting on the terrain there, the frame upright;
    termination: |roll| or |pitch| over ``tip_over_angle`` (rad), or a frame/leg contact
    with the terrain.
    """

    def __init__(
        self, physics: Any, terrain: Any, weights: RewardWeights, tip_over_angle: float
    ) -> None:
        self.physics, self.terrain = physics, terrain
        self.weights, self.tip_over_angle = weights, float(tip_over_angle)
        self.radius = physics.assumptions.wheel_radius
        self._end_lo = (physics.stroke_min + END_STOP_MARGIN).tolist()
        self._end_hi = (physics.stroke_max - END_STOP_MARGIN).tolist()
        # the step's crossing starts when a wheel's leading edge reaches its face, lifted
        # clear or not (x + radius + tol ≥ face; 1e-9 absorbs rounding)
        face = getattr(terrain, "face_x", None)
        self._face = None if face is None else float(face)
        self._reach = self.radius + TOUCH_TOL + 1e-9
        start = getattr(getattr(terrain, "config", None), "clear_start", None)
        self.course_start = 0.0 if start is None else float(start)
        ends = getattr(terrain, "obstacle_ends_x", None)
        self._ends = np.sort(ends()) if callable(ends) else np.zeros(0)
        self._goal = float(terrain.goal_x)  # a terrain's goal line is fixed
        self.recorder: EpisodeRecorder | None = None
        self.success = False
        self.last_progress: tuple[float, int] = (0.0, 0)

    def reset(self, dt: float, rise_m: float) -> None:
        """Start an episode of control period ``dt`` (s) on a step of ``rise_m`` (m)."""
        self.recorder = EpisodeRecorder(dt=dt, rise_m=rise_m)
        self.success = False
        self.last_progress = self.progress()
        """``progress()`` after the last :meth:`step` (or the reset)."""

    def failure(self, rpy: tuple[float, float, float]) -> str | None:
        """``"tip_over"``, ``"frame_contact"`` or ``None`` for the frame's (roll, pitch,
        yaw), rad."""
        if abs(rpy[0]) > self.tip_over_angle or abs(rpy[1]) > self.tip_over_angle:
            return "tip_over"
        if self.physics.body_terrain_contact():
            return "frame_contact"
        return None

    def is_success(self, rpy: tuple[float, float, float], wheels: np.ndarray | None = None) -> bool:
        """All wheels past the goal line and on the terrain there, the frame upright
        (``wheels``: the wheel centres (6, 3), m, if already read)."""
        if not (abs(rpy[0]) < UPRIGHT_ANGLE and abs(rpy[1]) < UPRIGHT_ANGLE):
            return False
        w = self.physics.wheel_positions() if wheels is None else wheels
        return self.terrain.all_on_top(w, self.radius)

    def touching_obstacle(self, wheels: np.ndarray | None = None) -> bool:
        """True once a wheel reaches an obstacle (on a step: its face)."""
        if self._face is not None:
            x = self.physics.wheel_x() if wheels is None else wheels[:, 0].tolist()
            return self._touching_face(x)
        w = self.physics.wheel_positions() if wheels is None else wheels
        return bool(self.terrain.any_touching(w, self.radius, TOUCH_TOL))

    def _touching_face(self, x: Sequence[float]) -> bool:
        """:meth:`touching_obstacle` on a step, from the wheel centres' x (m)."""
        return max(x) + self._reach >= self._face

    def pairs_past(self, wheels: np.ndarray | None = None) -> int:
        """Wheel pairs (from the front) with both centres past the goal line."""
        return self._pairs_past(self.physics.wheel_x() if wheels is None else wheels[:, 0].tolist())

    def _pairs_past(self, x: Sequence[float]) -> int:
        """:meth:`pairs_past` from the wheel centres' x (m)."""
        goal = self._goal
        n = 0
        while n < 3 and x[2 * n] >= goal and x[2 * n + 1] >= goal:
            n += 1
        return n

    def end_stops(self) -> int:
        """Number of cylinders within :data:`END_STOP_MARGIN` of a stroke end."""
        n = 0
        for x, lo, hi in zip(
            self.physics.cylinder_lengths_list(), self._end_lo, self._end_hi, strict=True
        ):
            if x < lo or x > hi:
                n += 1
        return n

    def progress(self, wheels: np.ndarray | None = None) -> tuple[float, int]:
        """``(distance of the rearmost wheel centre past the course start, m (≥ 0),
        course elements whose far end it has passed)``."""
        return self._progress(self.physics.wheel_x() if wheels is None else wheels[:, 0].tolist())

    def _progress(self, x: Sequence[float]) -> tuple[float, int]:
        """:meth:`progress` from the wheel centres' x (m)."""
        rear = min(x)
        passed = int(np.searchsorted(self._ends, rear)) if self._ends.size else 0
        return max(0.0, rear - self.course_start), passed

    def step(
        self,
        *,
        t: float,
        rpy: tuple[float, float, float],
        x_velocity: float,
        com_z_before: float,
        dt: float,
        valve_command: list[float],
        failure: str | None,
    ) -> dict[str, float]:
        """Score one control step ending at episode time ``t`` (s); record it; return the
        reward terms (their sum is the reward). ``failure``: from :meth:`failure` or a
        divergence."""
        p = self.physics
        com_z = p.com_height()
        x = p.wheel_x()
        pairs = self._pairs_past(x)
        if self.success:
            newly = False  # success is paid once: it need not be tested again
        else:
            # success needs every wheel centre past the goal line: all three pairs past it
            newly = failure is None and pairs == 3 and self.is_success(rpy)
            self.success = newly
        terms = reward_terms(
            self.weights,
            x_velocity=x_velocity,
            com_vertical_velocity=(com_z - com_z_before) / dt,
            roll=rpy[0],
            pitch=rpy[1],
            valve_command=valve_command,
            end_stops=self.end_stops(),
            newly_successful=newly,
            tipped=failure is not None,
        )
        rec = self.recorder
        # the recorder only reads the contact flag until the first contact
        touching = rec.first_contact_time is None and (
            self._touching_face(x) if self._face is not None else self.touching_obstacle()
        )
        rec.record(t, com_z, rpy[0], rpy[1], p.wheel_normal_forces(), touching, self.success,
                   pairs)  # fmt: skip
        self.last_progress = self._progress(x)
        return terms
