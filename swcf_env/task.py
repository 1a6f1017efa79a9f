"""The crossing task: reward terms, success, termination and the paper's metrics.

Pure numpy on quantities the physics layer measures; no MuJoCo here.

The paper's metrics (§5, Figs. 13–15), as we compute them for one episode:

* ``com_fluctuation_mm`` — CoM vertical fluctuation amplitude: peak-to-peak of the
  CoM height after removing its slow rise onto the step (a centred moving average
  over ``trend_window_s``), in mm.
* ``swing_x_deg`` / ``swing_z_deg`` — frame swing amplitudes about the paper's X
  (forward: roll) and Z (lateral: pitch) axes: peak-to-peak of roll / pitch, deg.
* ``response_time_s`` — the longest time the detrended CoM height needs, after an
  excursion beyond ``response_band_m``, to come back within that band, s (0 when
  it never leaves the band).
* ``peak_wheel_force_n`` — peak normal force per wheel pair (front, middle, rear), N.
* ``crossing_time_s`` — time from the first wheel touching the obstacle to success, s
  (``nan`` without success).
* ``success`` — all six wheels on top of the obstacle with the frame upright.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the named reward terms (Gymnasium v5 style: each a constructor kwarg).

    reward = forward + success − com − tilt − effort − end_stop − tip_over
    """

    forward_reward_weight: float = 1.0
    """× forward base velocity (m/s)."""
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
            if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number ≥ 0, got {value!r}")


def reward_terms(
    weights: RewardWeights,
    *,
    forward_velocity: float,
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
        "reward_forward": weights.forward_reward_weight * forward_velocity,
        "reward_success": weights.success_reward if newly_successful else 0.0,
        "reward_com": -weights.com_cost_weight * com_vertical_velocity**2,
        "reward_tilt": -weights.tilt_cost_weight * (roll * roll + pitch * pitch),
        "reward_effort": -weights.effort_cost_weight * mean_sq,
        "reward_end_stop": -weights.end_stop_cost_weight * end_stops,
        "reward_tip_over": -weights.tip_over_cost if tipped else 0.0,
    }


def detrend(signal: np.ndarray, dt: float, window_s: float) -> np.ndarray:
    """``signal`` minus its centred moving average over ``window_s`` (edges: shrinking window)."""
    n = len(signal)
    if n == 0:
        return signal
    half = max(1, int(round(window_s / dt / 2)))
    csum = np.concatenate([[0.0], np.cumsum(signal)])
    idx = np.arange(n)
    lo = np.clip(idx - half, 0, n)
    hi = np.clip(idx + half + 1, 0, n)
    return signal - (csum[hi] - csum[lo]) / (hi - lo)


def response_time(deviation: np.ndarray, dt: float, band: float) -> float:
    """Longest time (s) from leaving ``[-band, band]`` until coming back inside it.

    An excursion still open at the end counts up to the end.
    """
    outside = np.abs(deviation) > band
    if not outside.any():
        return 0.0
    longest = 0
    run = 0
    for flag in outside:
        run = run + 1 if flag else 0
        longest = max(longest, run)
    return longest * dt


@dataclass
class EpisodeRecorder:
    """Collects per-step signals and reduces them to the paper's metrics."""

    dt: float
    trend_window_s: float = 1.0
    response_band_m: float = 0.005
    time: list[float] = field(default_factory=list)
    com_z: list[float] = field(default_factory=list)
    roll: list[float] = field(default_factory=list)
    pitch: list[float] = field(default_factory=list)
    wheel_force: list[np.ndarray] = field(default_factory=list)
    first_contact_time: float | None = None
    success_time: float | None = None

    def record(
        self,
        t: float,
        com_z: float,
        roll: float,
        pitch: float,
        wheel_force: np.ndarray,
        touching_obstacle: bool,
        success: bool,
    ) -> None:
        """Store one control step (SI units)."""
        self.time.append(t)
        self.com_z.append(com_z)
        self.roll.append(roll)
        self.pitch.append(pitch)
        self.wheel_force.append(np.array(wheel_force, dtype=float))
        if touching_obstacle and self.first_contact_time is None:
            self.first_contact_time = t
        if success and self.success_time is None:
            self.success_time = t

    def metrics(self) -> dict[str, object]:
        """The paper's metrics of the episode so far (report units: mm, deg, s, N)."""
        if not self.time:
            raise RuntimeError("no steps recorded")
        z = np.asarray(self.com_z)
        dev = detrend(z, self.dt, self.trend_window_s)
        roll = np.degrees(np.asarray(self.roll))
        pitch = np.degrees(np.asarray(self.pitch))
        forces = np.asarray(self.wheel_force)  # (T, 6): front L/R, middle L/R, rear L/R
        peaks = forces.max(axis=0)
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
            "response_time_s": response_time(dev, self.dt, self.response_band_m),
            "peak_wheel_force_n": {
                "front": float(peaks[0:2].max()),
                "middle": float(peaks[2:4].max()),
                "rear": float(peaks[4:6].max()),
            },
            "crossing_time_s": float(crossing),
            "duration_s": float(self.time[-1]),
        }
