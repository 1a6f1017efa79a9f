"""The action: its space, its checks, and how it becomes a command to the physics.

Stroke mode maps each action in [−1, 1] piecewise linearly around the reset length
(−1: stroke min, 0: reset length, +1: stroke max, m), turns the target lengths into target
leg angles (cosine law, rad) for the physics' amplifier servo, and reports the servo's
normalised command; valve mode scales the action by the voltage limit (V).  With numba the
stroke map runs compiled (:func:`swcf_env.fast_step.stroke_command`) behind
:meth:`ActionMap.apply`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from swcf_env import fast_step
from swcf_env.physics import ChassisPhysics


class ActionBox(spaces.Box):
    """``Box(-1, 1, shape, float32)``, the env's action space, with a faster
    :meth:`sample`: the same numbers from the same ``np_random`` as
    :meth:`gymnasium.spaces.Box.sample` (one uniform draw per entry, cast to float32),
    without its per-call masks over the bound types (≈ 1.5 µs instead of ≈ 17 µs)."""

    def __init__(self, shape: tuple[int, ...], seed: int | None = None) -> None:
        super().__init__(-1.0, 1.0, shape, np.float32, seed=seed)

    def sample(self, mask: None = None, probability: None = None) -> np.ndarray:
        """A uniform sample in [−1, 1) per entry (float32), as ``Box.sample`` draws it."""
        if mask is not None or probability is not None:
            return super().sample(mask, probability)
        return self.np_random.uniform(-1.0, 1.0, self.shape).astype(self.dtype)


def check_action(action: Any, shape: tuple[int, ...]) -> tuple[np.ndarray, int]:
    """``(action as a new float64 array, number of entries clipped to [−1, 1])``.

    NaN/inf or a wrong shape raise ``ValueError``, a non-real dtype ``TypeError``."""
    if type(action) is np.ndarray and action.dtype.kind == "f" and action.shape == shape:
        act = action.astype(np.float64)  # always a copy
        for x in act.tolist():
            if not -1.0 <= x <= 1.0:  # also NaN: every comparison with it is False
                break
        else:
            return act, 0
    try:
        raw = np.asarray(action)
    except (TypeError, ValueError) as exc:  # ragged lists
        raise TypeError(f"action must be a numeric array of shape {shape}, got {action!r}") from exc
    if raw.dtype.kind not in "iuf":
        raise TypeError(
            f"action must be a real numeric array (float or int) of shape {shape}, got "
            f"dtype {raw.dtype} ({action!r})"
        )
    act = raw.astype(np.float64, copy=False)
    if act.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {act.shape}")
    if not np.isfinite(act).all():
        raise ValueError(f"action must be finite (no NaN/inf), got {act}")
    clipped = int(np.count_nonzero(np.abs(act) > 1.0))
    if clipped:
        act = np.minimum(np.maximum(act, -1.0), 1.0)
    elif act is action:
        act = act.copy()
    return act, clipped


class ActionMap:
    """Turns checked actions into the physics' commands for one episode (built after the
    physics' reset: the stroke map is centred on the reset lengths)."""

    def __init__(self, physics: ChassisPhysics, action_mode: str, drive: bool) -> None:
        p = physics
        self.physics, self.action_mode, self.drive = p, action_mode, drive
        mid = p.cylinder_lengths()
        self.reset_lengths = mid
        # (mid, hi − mid, mid − lo) per cylinder, the floats of the array expressions
        self._stroke_map = tuple(
            zip(mid.tolist(), (p.stroke_max - mid).tolist(), (mid - p.stroke_min).tolist(),
                strict=True)
        )  # fmt: skip
        self._ke_list = p.ke.tolist()
        self._dir_list = p.direction.tolist()
        self._vlim = float(p.voltage_limit)
        self._leg = list(p.leg_qpos_adr)
        k = fast_step.kernels()
        self._fk = None
        if k is not None and action_mode == "stroke":
            pq2, twopq, sign, offset = p.cylinders.cosine_law_terms()
            self._cmd = np.zeros(6)
            self._fk = k.stroke_command
            rows = (mid, p.stroke_max - mid, mid - p.stroke_min, p.stroke_min, p.stroke_max,
                    pq2, twopq, sign, offset, p.ke, p.direction)  # fmt: skip
            consts = np.array(rows)  # rows as fast_step.STROKE_ROWS
            self._fk_args = (
                consts, p.data.qpos, np.asarray(self._leg, dtype=np.intp),
                float(p.voltage_limit), p.target_angle, self._cmd,
            )  # fmt: skip

    def apply(self, act: np.ndarray) -> list[float]:
        """Send ``act`` (checked, float64) to the physics; return the six normalised valve
        commands (stroke mode: the servo's ``clip((θ* − θ)·K_e·s / U_max, −1, 1)``)."""
        p = self.physics
        if self._fk is not None:
            self._fk(act, *self._fk_args)  # the expressions below, compiled
            cmd = self._cmd.tolist()
        elif self.action_mode == "stroke":
            a = act.tolist()[:6]
            # target = where(a >= 0, mid + a (hi − mid), mid + a (mid − lo))
            target = [
                m + x * up if x >= 0 else m + x * down
                for x, (m, up, down) in zip(a, self._stroke_map, strict=True)
            ]  # fmt: skip
            angles = p.lengths_to_angles(np.array(target))  # kin.cylinder_to_angle, clip
            p.target_angle[:] = angles
            q = p.data.qpos.tolist()
            cmd = []
            for t, j, ke, s in zip(
                angles.tolist(), self._leg, self._ke_list, self._dir_list, strict=True
            ):
                e = (t - q[j]) * ke * s / self._vlim
                cmd.append(1.0 if e > 1.0 else (-1.0 if e < -1.0 else e))
        else:
            np.multiply(act[:6] if self.drive else act, self._vlim, out=p.voltage)
            cmd = act.tolist()[:6]
        if self.drive:
            speed = 2.0 * p.assumptions.wheel_speed * np.array([act[6], act[7]])
            p.wheel_speed_cmd[:] = np.tile(speed, 3)  # L, R per wheel pair
        return cmd
