"""Leg kinematics of the SWC&F: cosine law, forward and inverse kinematics.

Pure functions, SI units (m, rad), vectorised over numpy arrays.

Frames. The paper's base frame x0y0z0 sits at the midpoint of articulations
1 and 2, with X forward, Y up and Z lateral (Z = +b1 is the *left* side, wheel
5).  All positions returned here are in that frame, as ``(x, y, z)`` arrays in
metres.  The MuJoCo model maps paper X -> x, Y -> z, Z -> y (left).

Angles. θ1 (front-wheel leg) is measured downward from +X; θ3 (herringbone
leg) is the herringbone front arm's rotation *up* relative to the front leg,
so the front arm points at -(θ1 - θ3); θ9 (rear-wheel leg) is measured
downward from +X, so the rear leg, at θ9 > 90°, trails backward-down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swcf_env.params import (
    ASSUMPTIONS,
    CYLINDER_MECHANISMS,
    GEOMETRY,
    Assumptions,
    Geometry,
    check_mechanism,
)

FloatArray = NDArray[np.float64]

# ---------------------------------------------------------------------------
# cosine law (eq. 1) and mounting-angle relations (eqs. 25, 28)
# ---------------------------------------------------------------------------


def triangle_sides(mechanism: str, geometry: Geometry = GEOMETRY) -> tuple[float, float]:
    """The two fixed sides (m) of the cylinder triangle of ``mechanism``.

    AC: (L_AB, L_BC); DF: (L_DE, L_EF); KL: (L_IK, L_IL).
    """
    check_mechanism(mechanism)
    g = geometry
    return {
        "AC": (g.L_AB, g.L_BC),
        "DF": (g.L_DE, g.L_EF),
        "KL": (g.L_IK, g.L_IL),
    }[mechanism]


def included_angle(
    mechanism: str, length_m: ArrayLike, geometry: Geometry = GEOMETRY
) -> FloatArray:
    """Included angle (rad) opposite the cylinder, by the cosine law (eq. 1).

    ∠ABC for AC, ∠DEF for DF, ∠KIL for KL.  No stroke check: any length the
    triangle inequality admits is accepted.
    """
    p, q = triangle_sides(mechanism, geometry)
    length = np.asarray(length_m, dtype=float)
    cos_angle = (p * p + q * q - length * length) / (2.0 * p * q)
    if np.any(np.abs(cos_angle) > 1.0):
        raise ValueError(
            f"length_m for {mechanism} must lie in [{abs(p - q):.6f}, {p + q:.6f}] m "
            f"(triangle inequality), got {length_m}"
        )
    return np.arccos(cos_angle)


def angle_offset(mechanism: str, geometry: Geometry) -> tuple[float, float]:
    """(sign, offset) with leg angle = sign * included_angle + offset (eqs. 25, 28)."""
    g = geometry
    if mechanism == "AC":  # θ1 = ∠ABC + 9.9° − 22.5°
        return 1.0, g.mount_C - g.mount_A
    if mechanism == "DF":  # θ3 = 11.7° + ∠DEF + 130.93° − 180°
        return 1.0, g.mount_D + g.mount_F - np.pi
    # KL: θ9 = 180° − (∠KIL − 9.16° + 10.76°)
    return -1.0, np.pi + g.mount_K - g.mount_L


def stroke_limits(mechanism: str, geometry: Geometry = GEOMETRY) -> tuple[float, float]:
    """Cylinder stroke range ``(min_m, max_m)`` of ``mechanism``."""
    return geometry.stroke_range(mechanism)


def angle_limits(mechanism: str, geometry: Geometry = GEOMETRY) -> tuple[float, float]:
    """Leg-angle range ``(min_rad, max_rad)`` reachable over the stroke."""
    lo, hi = stroke_limits(mechanism, geometry)
    a, b = cylinder_to_angle(mechanism, np.array([lo, hi]), geometry)
    return (float(min(a, b)), float(max(a, b)))


def cylinder_to_angle(
    mechanism: str, length_m: ArrayLike, geometry: Geometry = GEOMETRY, *, clip: bool = False
) -> FloatArray:
    """Leg angle (rad) for a cylinder length (m): θ1 (AC), θ3 (DF) or θ9 (KL).

    Raises ``ValueError`` naming the stroke range when a length is outside it,
    unless ``clip=True`` (then the length is clipped to the stroke first).
    """
    check_mechanism(mechanism)
    length = np.asarray(length_m, dtype=float)
    if not np.all(np.isfinite(length)):
        raise ValueError(f"length_m must be finite, got {length_m}")
    lo, hi = stroke_limits(mechanism, geometry)
    if clip:
        length = np.clip(length, lo, hi)
    elif np.any((length < lo - 1e-12) | (length > hi + 1e-12)):
        raise ValueError(
            f"length_m for cylinder {mechanism} must be in [{lo:.4f}, {hi:.4f}] m, got {length_m}"
        )
    sign, offset = angle_offset(mechanism, geometry)
    return sign * included_angle(mechanism, length, geometry) + offset


def angle_to_cylinder(
    mechanism: str, angle_rad: ArrayLike, geometry: Geometry = GEOMETRY, *, clip: bool = False
) -> FloatArray:
    """Cylinder length (m) that gives the leg angle ``angle_rad`` (inverse of
    :func:`cylinder_to_angle`).  Unreachable angles raise ``ValueError`` naming
    the reachable range, unless ``clip=True``."""
    check_mechanism(mechanism)
    angle = np.asarray(angle_rad, dtype=float)
    if not np.all(np.isfinite(angle)):
        raise ValueError(f"angle_rad must be finite, got {angle_rad}")
    amin, amax = angle_limits(mechanism, geometry)
    if clip:
        angle = np.clip(angle, amin, amax)
    elif np.any((angle < amin - 1e-12) | (angle > amax + 1e-12)):
        raise ValueError(
            f"angle_rad for mechanism {mechanism} must be in [{amin:.6f}, {amax:.6f}] rad "
            f"([{np.degrees(amin):.3f}, {np.degrees(amax):.3f}] deg), got {angle_rad}"
        )
    sign, offset = angle_offset(mechanism, geometry)
    inc = (angle - offset) / sign
    p, q = triangle_sides(mechanism, geometry)
    return np.sqrt(p * p + q * q - 2.0 * p * q * np.cos(inc))


def cylinder_lever_arm(
    mechanism: str, length_m: ArrayLike, geometry: Geometry = GEOMETRY
) -> FloatArray:
    """d(angle)/d(length) (rad/m) at ``length_m``: the local leg gain.

    The paper's k1..k3 (eqs. 40-42) are a constant approximation of this.
    """
    p, q = triangle_sides(mechanism, geometry)
    length = np.asarray(length_m, dtype=float)
    inc = included_angle(mechanism, length, geometry)
    sign, _ = angle_offset(mechanism, geometry)
    # L² = p² + q² − 2pq cos(inc)  →  dL/dinc = pq sin(inc) / L
    return sign * length / (p * q * np.sin(inc))


# ---------------------------------------------------------------------------
# forward kinematics, closed forms (eqs. 5, 6, 9, 10)
# ---------------------------------------------------------------------------


def _side_sign(side: str) -> float:
    if side not in ("left", "right"):
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return 1.0 if side == "left" else -1.0


def front_wheel_center(
    theta1: ArrayLike, theta3: ArrayLike, side: str = "left", geometry: Geometry = GEOMETRY
) -> FloatArray:
    """Wheel centre 5 (left) / 6 (right), eqs. (5)/(6), base frame, m. Shape (..., 3)."""
    g = geometry
    t1 = np.asarray(theta1, dtype=float)
    t3 = np.asarray(theta3, dtype=float)
    x = g.a3 * np.cos(t1 - t3) + g.a1 * np.cos(t1)
    y = -g.a3 * np.sin(t1 - t3) - g.a1 * np.sin(t1)
    z = np.full(np.broadcast(x, y).shape, _side_sign(side) * g.b1)
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def middle_arm_length(
    geometry: Geometry = GEOMETRY, assumptions: Assumptions = ASSUMPTIONS
) -> float:
    """Length (m) of the herringbone's rear arm (joint 3 to the middle wheel centre).

    ``assumptions.middle_arm_length`` when set (> 0); otherwise derived so that the
    middle wheel centre lies ``middle_wheel_fraction`` of the way from the front to the
    rear wheel centre in the initial pose, on the same wheel-centre line.
    """
    if assumptions.middle_arm_length > 0:
        return float(assumptions.middle_arm_length)
    g = geometry
    front = front_wheel_center(g.theta1_init, g.theta3_init, geometry=g)
    rear = rear_wheel_center(rear_angle_for_depth(initial_depth(g), g), geometry=g)
    f = assumptions.middle_wheel_fraction
    if not 0.0 < f < 1.0:
        raise ValueError(f"middle_wheel_fraction must be in (0, 1), got {f}")
    x_mid = front[0] + f * (rear[0] - front[0])
    joint3 = np.array([g.a1 * np.cos(g.theta1_init), -g.a1 * np.sin(g.theta1_init)])
    return float(np.hypot(x_mid - joint3[0], -initial_depth(g) - joint3[1]))


def middle_arm_included_angle(
    geometry: Geometry = GEOMETRY, assumptions: Assumptions = ASSUMPTIONS
) -> float:
    """Included angle γ (rad) between the herringbone's front and rear arms.

    Assumed (the paper gives no middle arm): if ``assumptions.middle_arm_angle``
    is 0, γ is derived so the middle wheel centre lies at the same depth as the
    front wheel centre in the initial pose (all wheels on flat ground).
    """
    if assumptions.middle_arm_angle:
        return float(assumptions.middle_arm_angle)
    g = geometry
    drop = initial_depth(g) - g.a1 * np.sin(g.theta1_init)  # joint 3 to the wheel-centre line
    am = middle_arm_length(g, assumptions)
    if not 0.0 < drop < am:
        raise ValueError(
            f"middle_arm_length must exceed {drop:.4f} m for the middle wheel to reach "
            f"the ground line, got {am}"
        )
    phi_front = -(g.theta1_init - g.theta3_init)
    phi_middle = -np.pi + np.arcsin(drop / am)  # backward-down branch
    return float(phi_front - phi_middle)


def middle_wheel_center(
    theta1: ArrayLike,
    theta3: ArrayLike,
    side: str = "left",
    geometry: Geometry = GEOMETRY,
    assumptions: Assumptions = ASSUMPTIONS,
) -> FloatArray:
    """Middle wheel centre (on the herringbone's rear arm, our assumption), m."""
    g = geometry
    t1 = np.asarray(theta1, dtype=float)
    t3 = np.asarray(theta3, dtype=float)
    gamma = middle_arm_included_angle(g, assumptions)
    am = middle_arm_length(g, assumptions)
    phi = -(t1 - t3) - gamma
    x = g.a1 * np.cos(t1) + am * np.cos(phi)
    y = -g.a1 * np.sin(t1) + am * np.sin(phi)
    z = np.full(np.broadcast(x, y).shape, _side_sign(side) * g.b1)
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def rear_wheel_center(
    theta9: ArrayLike, side: str = "left", geometry: Geometry = GEOMETRY
) -> FloatArray:
    """Wheel centre 11 (left) / 12 (right), eqs. (9)/(10) with the rear
    articulation at x = -L1 (behind the base origin), m."""
    g = geometry
    t9 = np.asarray(theta9, dtype=float)
    x = -g.L1 + g.a5 * np.cos(t9)
    y = -g.a5 * np.sin(t9)
    z = np.full(x.shape, _side_sign(side) * g.b3)
    return np.stack([x, y, z], axis=-1)


# ---------------------------------------------------------------------------
# Denavit-Hartenberg transforms of Table 1
# ---------------------------------------------------------------------------


def dh_transform(theta: float, d: float, a: float, alpha: float = 0.0) -> FloatArray:
    """Standard DH link transform Rz(θ)·Tz(d)·Tx(a)·Rx(α) as a 4×4 matrix (m, rad)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_front_chain(
    theta1: float, theta3: float, side: str = "left", geometry: Geometry = GEOMETRY
) -> FloatArray:
    """⁰₅T (left) / ⁰₆T (right) from Table 1: joints 1→3→5 (or 2→4→6)."""
    g = geometry
    s = _side_sign(side)
    return (
        dh_transform(0.0, s * g.b1, 0.0)
        @ dh_transform(-theta1, 0.0, g.a1)
        @ dh_transform(theta3, 0.0, g.a3)
    )


def dh_middle_chain(
    theta1: float,
    theta3: float,
    side: str = "left",
    geometry: Geometry = GEOMETRY,
    assumptions: Assumptions = ASSUMPTIONS,
) -> FloatArray:
    """Transform to the middle wheel centre: Table 1's joints 1→3, then the
    assumed rear arm of the herringbone (rotated by -γ from the front arm)."""
    g = geometry
    s = _side_sign(side)
    gamma = middle_arm_included_angle(g, assumptions)
    return (
        dh_transform(0.0, s * g.b1, 0.0)
        @ dh_transform(-theta1, 0.0, g.a1)
        @ dh_transform(theta3 - gamma, 0.0, middle_arm_length(g, assumptions))
    )


def dh_rear_chain(theta9: float, side: str = "left", geometry: Geometry = GEOMETRY) -> FloatArray:
    """⁰₁₁T (left) / ⁰₁₂T (right) from Table 1, with a = -L1 for joint 9/10."""
    g = geometry
    s = _side_sign(side)
    return dh_transform(0.0, s * g.b3, -g.L1) @ dh_transform(-theta9, 0.0, g.a5)


# ---------------------------------------------------------------------------
# initial pose and inverse kinematics (eqs. 19, 24)
# ---------------------------------------------------------------------------


def rear_angle_for_depth(depth_m: float, geometry: Geometry = GEOMETRY) -> float:
    """θ9 (rad, the trailing branch > 90°) that puts the rear wheel centre
    ``depth_m`` below the base origin: sin θ9 = depth / a5 (eq. 24 solved)."""
    g = geometry
    ratio = depth_m / g.a5
    lo, hi = angle_limits("KL", g)
    if not -1.0 <= ratio <= 1.0:
        raise ValueError(f"depth_m must be in [-{g.a5}, {g.a5}] m, got {depth_m}")
    theta9 = np.pi - np.arcsin(ratio)
    if not lo - 1e-12 <= theta9 <= hi + 1e-12:
        dmin = g.a5 * np.sin(hi)
        dmax = g.a5 * np.sin(lo)
        raise ValueError(
            f"depth_m for the rear wheel must be in [{dmin:.4f}, {dmax:.4f}] m "
            f"(θ9 in [{np.degrees(lo):.2f}, {np.degrees(hi):.2f}] deg), got {depth_m}"
        )
    return float(theta9)


@dataclass(frozen=True)
class Pose:
    """Leg angles (rad) of one side; both sides are equal in the symmetric poses here."""

    theta1: float
    theta3: float
    theta9: float

    def cylinder_lengths(self, geometry: Geometry = GEOMETRY) -> dict[str, float]:
        """Cylinder lengths (m) for this pose, keyed by mechanism."""
        return {
            "AC": float(angle_to_cylinder("AC", self.theta1, geometry)),
            "DF": float(angle_to_cylinder("DF", self.theta3, geometry)),
            "KL": float(angle_to_cylinder("KL", self.theta9, geometry)),
        }


def initial_pose(geometry: Geometry = GEOMETRY) -> Pose:
    """The paper's initial pose: θ1 = 55°, θ3 = 2.95°, and θ9 derived so the
    rear wheel centre sits at the same depth (792.4 mm) as the front one."""
    g = geometry
    return Pose(g.theta1_init, g.theta3_init, rear_angle_for_depth(initial_depth(g), g))


def initial_depth(geometry: Geometry = GEOMETRY) -> float:
    """Depth (m) of the wheel centres below the base origin in the initial pose,
    by eq. 5 at θ1 = 55°, θ3 = 2.95° (the paper rounds it to 792.4 mm)."""
    g = geometry
    return -float(front_wheel_center(g.theta1_init, g.theta3_init, geometry=g)[1])


def front_lift(theta1: ArrayLike, theta3: ArrayLike, geometry: Geometry = GEOMETRY) -> FloatArray:
    """Front-wheel crossing height Y_F (m) = rise of wheel centre 5 above its
    initial depth (eq. 19, first line, with the computed depth)."""
    return initial_depth(geometry) + front_wheel_center(theta1, theta3, geometry=geometry)[..., 1]


def front_max_crossing_height(geometry: Geometry = GEOMETRY) -> tuple[float, float]:
    """(p_y1max, Y_F max) in m, eqs. (26)-(27): θ1 at its minimum, θ3 at its maximum."""
    t1min, _ = angle_limits("AC", geometry)
    _, t3max = angle_limits("DF", geometry)
    py = float(front_wheel_center(t1min, t3max, geometry=geometry)[1])
    return py, py + initial_depth(geometry)


def rear_max_crossing_height(geometry: Geometry = GEOMETRY) -> tuple[float, float]:
    """(p_y2max, Y_F max) in m, eqs. (29)-(30): θ9 at the end nearest 180°."""
    _, t9max = angle_limits("KL", geometry)
    py = float(rear_wheel_center(t9max, geometry=geometry)[1])
    return py, py + initial_depth(geometry)


def front_ik(
    height_m: float, geometry: Geometry = GEOMETRY, *, strategy: str = "equal_rate"
) -> tuple[float, float]:
    """(θ1, θ3) in rad that lift the front wheel centre by ``height_m`` (eq. 19).

    One height, two angles: a second condition picks the solution.
    ``strategy="equal_rate"`` (default) moves θ1 down and θ3 up from the initial
    pose by the same fraction of their travel to the crossing corner
    (θ1 min, θ3 max) — the reading of the paper's "AC and DF moving at the same
    speed simultaneously" that we use; ``"equal_stroke"`` moves both cylinders
    by the same fraction of their own stroke ranges instead.
    Raises ``ValueError`` when the height is out of reach.
    """
    g = geometry
    if not np.isfinite(height_m):
        raise ValueError(f"height_m must be finite, got {height_m}")
    _, ymax = front_max_crossing_height(g)
    if not 0.0 <= height_m <= ymax + 1e-12:
        raise ValueError(
            f"height_m for the front wheel must be in [0, {ymax:.4f}] m, got {height_m}"
        )
    t1min, _ = angle_limits("AC", g)
    _, t3max = angle_limits("DF", g)
    t10, t30 = g.theta1_init, g.theta3_init
    if strategy == "equal_rate":

        def angles(u: float) -> tuple[float, float]:
            return t10 + u * (t1min - t10), t30 + u * (t3max - t30)

    elif strategy == "equal_stroke":
        ac0 = float(angle_to_cylinder("AC", t10, g))
        df0 = float(angle_to_cylinder("DF", t30, g))
        ac_lo, _ = stroke_limits("AC", g)
        _, df_hi = stroke_limits("DF", g)

        def angles(u: float) -> tuple[float, float]:
            return (
                float(cylinder_to_angle("AC", ac0 + u * (ac_lo - ac0), g)),
                float(cylinder_to_angle("DF", df0 + u * (df_hi - df0), g)),
            )

    else:
        raise ValueError(f"strategy must be 'equal_rate' or 'equal_stroke', got {strategy!r}")

    def residual(u: float) -> float:
        return float(front_lift(*angles(u), geometry=g)) - height_m

    lift0 = residual(0.0) + height_m
    if height_m <= lift0:
        return t10, t30
    from scipy.optimize import brentq  # imported here: slow to import, needed only here

    u = brentq(residual, 0.0, 1.0, xtol=1e-14)
    return angles(u)


def front_theta3_for_height(theta1: float, height_m: float, geometry: Geometry = GEOMETRY) -> float:
    """θ3 (rad) that, with θ1 given, lifts the front wheel by ``height_m``
    (eq. 19, third line, solved for θ3): θ3 = θ1 − asin((H − Y_F − a1 sin θ1)/a3),
    H the initial depth."""
    g = geometry
    ratio = (initial_depth(g) - height_m - g.a1 * np.sin(theta1)) / g.a3
    if not -1.0 <= ratio <= 1.0:
        raise ValueError(f"height_m={height_m} is out of reach with theta1={theta1} rad")
    return float(theta1 - np.arcsin(ratio))


def rear_ik(height_m: float, geometry: Geometry = GEOMETRY) -> float:
    """θ9 (rad) that lifts the rear wheel centre by ``height_m`` (eq. 24)."""
    g = geometry
    if not np.isfinite(height_m):
        raise ValueError(f"height_m must be finite, got {height_m}")
    _, ymax = rear_max_crossing_height(g)
    depth0 = initial_depth(g)
    if not 0.0 <= height_m <= ymax + 1e-12:
        raise ValueError(
            f"height_m for the rear wheel must be in [0, {ymax:.4f}] m, got {height_m}"
        )
    return rear_angle_for_depth(depth0 - height_m, g)


# ---------------------------------------------------------------------------
# herringbone poses for the crossing sequence
# ---------------------------------------------------------------------------


def herringbone_angles(
    front_depth_m: float,
    middle_depth_m: float,
    geometry: Geometry = GEOMETRY,
    assumptions: Assumptions = ASSUMPTIONS,
) -> tuple[float, float, float]:
    """(θ1, θ3, residual) putting the front and middle wheel centres at the given depths
    below the base origin (m, frame level), the closest reachable pose when not exact.

    The herringbone's world orientation ψ = θ1 − θ3 alone sets the front-minus-middle
    height Δ(ψ) = −a3 sin ψ + a_m sin(ψ + γ); θ1 then sets the depth.  Solved by bounded
    least squares over the joint ranges; ``residual`` (m) is the RMS depth error (0 when
    the pose is reachable).
    """
    from scipy.optimize import least_squares

    t1lo, t1hi = angle_limits("AC", geometry)
    t3lo, t3hi = angle_limits("DF", geometry)

    def err(x: np.ndarray) -> np.ndarray:
        yf = front_wheel_center(x[0], x[1], geometry=geometry)[1]
        ym = middle_wheel_center(x[0], x[1], geometry=geometry, assumptions=assumptions)[1]
        return np.array([yf + front_depth_m, ym + middle_depth_m])

    x0 = np.array([geometry.theta1_init, geometry.theta3_init])
    sol = least_squares(err, x0, bounds=([t1lo, t3lo], [t1hi, t3hi]), xtol=1e-12, ftol=1e-12)
    return float(sol.x[0]), float(sol.x[1]), float(np.sqrt(np.mean(sol.fun**2)))


def wheel_centers(
    angles: ArrayLike,
    geometry: Geometry = GEOMETRY,
    assumptions: Assumptions = ASSUMPTIONS,
) -> FloatArray:
    """Six wheel centres (m, base frame, paper axes) from the six leg angles in cylinder
    order (θ1 L/R, θ3 L/R, θ9 L/R); rows in wheel order front L/R, middle L/R, rear L/R."""
    a = np.asarray(angles, dtype=float)
    out = np.empty((6, 3))
    for k, side in enumerate(("left", "right")):
        out[k] = front_wheel_center(a[k], a[2 + k], side, geometry)
        out[2 + k] = middle_wheel_center(a[k], a[2 + k], side, geometry, assumptions)
        out[4 + k] = rear_wheel_center(a[4 + k], side, geometry)
    return out


class CylinderMap:
    """Vectorised cosine law for a fixed list of cylinders (default: the project's six,
    AC L/R, DF L/R, KL L/R): :meth:`to_angles` and :meth:`to_lengths` clip to the stroke
    like ``cylinder_to_angle(..., clip=True)`` / ``angle_to_cylinder(..., clip=True)`` but
    take all cylinders in one call (for per-step use in policies)."""

    def __init__(
        self,
        mechanisms: tuple[str, ...] = CYLINDER_MECHANISMS,
        geometry: Geometry = GEOMETRY,
    ) -> None:
        sides = np.array([triangle_sides(m, geometry) for m in mechanisms])
        offs = np.array([angle_offset(m, geometry) for m in mechanisms])
        self._pq2 = sides[:, 0] ** 2 + sides[:, 1] ** 2
        self._2pq = 2.0 * sides[:, 0] * sides[:, 1]
        self._sign, self._offset = offs[:, 0], offs[:, 1]
        self.length_min = np.array([stroke_limits(m, geometry)[0] for m in mechanisms])
        self.length_max = np.array([stroke_limits(m, geometry)[1] for m in mechanisms])
        self.angle_min = np.array([angle_limits(m, geometry)[0] for m in mechanisms])
        self.angle_max = np.array([angle_limits(m, geometry)[1] for m in mechanisms])

    @property
    def direction(self) -> FloatArray:
        """Sign of dθ/dL per cylinder (+1 for AC and DF, −1 for KL)."""
        return self._sign.copy()

    def cosine_law_terms(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(p² + q², 2pq, sign, offset)`` per cylinder (m², m², 1, rad), copies: the angle
        of a (clipped) length ``x`` is ``sign·acos((p² + q² − x²)/(2pq)) + offset``, as
        :meth:`to_angles` computes it."""
        return self._pq2.copy(), self._2pq.copy(), self._sign.copy(), self._offset.copy()

    def to_angles(self, length_m: ArrayLike) -> FloatArray:
        """Leg angles (rad) of the cylinder lengths (m), lengths clipped to the stroke."""
        x = np.clip(np.asarray(length_m, dtype=float), self.length_min, self.length_max)
        return self._sign * np.arccos((self._pq2 - x * x) / self._2pq) + self._offset

    def to_lengths(self, angle_rad: ArrayLike) -> FloatArray:
        """Cylinder lengths (m) of the leg angles (rad), angles clipped to their range."""
        a = np.clip(np.asarray(angle_rad, dtype=float), self.angle_min, self.angle_max)
        inc = (a - self._offset) / self._sign
        return np.sqrt(self._pq2 - self._2pq * np.cos(inc))


def least_pitch_middle_on_step(
    height_m: float,
    geometry: Geometry = GEOMETRY,
    assumptions: Assumptions = ASSUMPTIONS,
    grid: int = 61,
    step_rad: float = math.radians(0.05),
) -> float:
    """Smallest nose-up frame pitch (rad) at which the middle wheels can stand on a step
    ``height_m`` (m) high while the rear wheels still stand on the ground below it.

    Rigid frame pitched by φ (world height of a base-frame point: x·sin φ + y·cos φ); the
    herringbone (θ1, θ3) puts the middle wheel centre ``height_m`` above the rear one
    (θ9), with the front wheel no lower than the middle one (it is above the step top,
    not inside it).  Searched over the joint ranges (``grid`` points each) and over φ in
    ``step_rad`` steps up to 60°; ``nan`` if no pitch up to 60° does it.  This is the
    least pitch any controller needs to get the middle wheels on the step.
    """
    if not (math.isfinite(height_m) and 0.0 <= height_m <= 2.0):
        raise ValueError(f"height_m must be in [0, 2] m, got {height_m!r}")
    t1 = np.linspace(*angle_limits("AC", geometry), grid)[:, None]
    t3 = np.linspace(*angle_limits("DF", geometry), grid)[None, :]
    t9 = np.linspace(*angle_limits("KL", geometry), 2 * grid)
    f = front_wheel_center(t1, t3, geometry=geometry)
    m = middle_wheel_center(t1, t3, geometry=geometry, assumptions=assumptions)
    r = rear_wheel_center(t9, geometry=geometry)
    for phi in np.arange(0.0, math.radians(60.0), step_rad):
        s, c = math.sin(phi), math.cos(phi)
        ym = m[..., 0] * s + m[..., 1] * c
        ok = f[..., 0] * s + f[..., 1] * c >= ym
        if ok.any() and ym[ok].max() - (r[:, 0] * s + r[:, 1] * c).min() >= height_m:
            return float(phi)
    return math.nan
