"""Kinematics: cosine law, FK/DH agreement, IK round trips, bad input."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from swcf_env import kinematics as kin
from swcf_env.params import GEOMETRY as G
from swcf_env.params import MECHANISMS


def _unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def constructed_length(mechanism: str, leg_angle: float) -> float:
    """Cylinder length from an independent construction: place the hinge, the two
    mounting points at their installation angles relative to the bodies (paper
    x-y plane, y up), and measure the distance between them."""
    if mechanism == "AC":  # hinge B at the origin; A on the frame, C on the front leg
        a = G.L_AB * _unit(G.mount_A)
        c = G.L_BC * _unit(-leg_angle + G.mount_C)
        return float(np.linalg.norm(a - c))
    if mechanism == "DF":  # hinge E at the far end of the front leg, θ1 at its initial value
        back_along_leg = math.pi - G.theta1_init
        front_arm = -(G.theta1_init - leg_angle)
        d = G.L_DE * _unit(back_along_leg + G.mount_D)
        f = G.L_EF * _unit(front_arm - G.mount_F)
        return float(np.linalg.norm(d - f))
    # KL: hinge I; K on the frame behind I, L on the rear leg
    k = G.L_IK * _unit(math.pi - G.mount_K)
    l_pt = G.L_IL * _unit(-leg_angle - G.mount_L)
    return float(np.linalg.norm(k - l_pt))


@pytest.mark.parametrize("mechanism", MECHANISMS)
def test_cosine_law_matches_geometric_construction(mechanism: str) -> None:
    lo, hi = kin.angle_limits(mechanism)
    for angle in np.linspace(lo, hi, 25):
        assert float(kin.angle_to_cylinder(mechanism, angle)) == pytest.approx(
            constructed_length(mechanism, angle), abs=1e-9
        )


@pytest.mark.parametrize("mechanism", MECHANISMS)
def test_round_trip_over_whole_stroke(mechanism: str) -> None:
    lo, hi = G.stroke_range(mechanism)
    lengths = np.linspace(lo, hi, 201)
    back = kin.angle_to_cylinder(mechanism, kin.cylinder_to_angle(mechanism, lengths))
    np.testing.assert_allclose(back, lengths, atol=1e-12)


@pytest.mark.parametrize(("mechanism", "increasing"), [("AC", True), ("DF", True), ("KL", False)])
def test_angle_is_monotonic_over_stroke(mechanism: str, increasing: bool) -> None:
    lo, hi = G.stroke_range(mechanism)
    d = np.diff(kin.cylinder_to_angle(mechanism, np.linspace(lo, hi, 500)))
    assert np.all(d > 0) if increasing else np.all(d < 0)


@pytest.mark.parametrize("mechanism", MECHANISMS)
def test_lever_arm_is_the_derivative(mechanism: str) -> None:
    lo, hi = G.stroke_range(mechanism)
    x = np.linspace(lo + 1e-3, hi - 1e-3, 7)
    h = 1e-6
    numeric = (
        kin.cylinder_to_angle(mechanism, x + h) - kin.cylinder_to_angle(mechanism, x - h)
    ) / (2 * h)
    np.testing.assert_allclose(kin.cylinder_lever_arm(mechanism, x), numeric, rtol=1e-6)


def test_stroke_end_angles_follow_eq25_and_eq28() -> None:
    # θ1 = ∠ABC + 9.9° − 22.5° with ∠ABC from the law of cosines written out here
    cos_abc = (267.42**2 + 348.5**2 - 250.0**2) / (2 * 267.42 * 348.5)
    expected = math.degrees(math.acos(cos_abc)) + 9.9 - 22.5
    assert math.degrees(kin.cylinder_to_angle("AC", 0.250)) == pytest.approx(expected, abs=1e-9)
    cos_kil = (644.21**2 + 321.25**2 - 550.0**2) / (2 * 644.21 * 321.25)
    expected9 = 180.0 - (math.degrees(math.acos(cos_kil)) - 9.16 + 10.76)
    assert math.degrees(kin.cylinder_to_angle("KL", 0.550)) == pytest.approx(expected9, abs=1e-9)


@pytest.mark.parametrize("side", ["left", "right"])
def test_fk_closed_forms_equal_dh_products(side: str) -> None:
    rng = np.random.default_rng(0)
    t1lo, t1hi = kin.angle_limits("AC")
    t3lo, t3hi = kin.angle_limits("DF")
    t9lo, t9hi = kin.angle_limits("KL")
    for _ in range(20):
        t1, t3, t9 = rng.uniform(t1lo, t1hi), rng.uniform(t3lo, t3hi), rng.uniform(t9lo, t9hi)
        np.testing.assert_allclose(
            kin.dh_front_chain(t1, t3, side)[:3, 3],
            kin.front_wheel_center(t1, t3, side),
            atol=1e-12,
        )
        np.testing.assert_allclose(
            kin.dh_middle_chain(t1, t3, side)[:3, 3],
            kin.middle_wheel_center(t1, t3, side),
            atol=1e-12,
        )
        np.testing.assert_allclose(
            kin.dh_rear_chain(t9, side)[:3, 3], kin.rear_wheel_center(t9, side), atol=1e-12
        )
        rot = kin.dh_front_chain(t1, t3, side)[:3, :3]
        np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)


def test_dh_front_matches_paper_eq3_rotation() -> None:
    t1, t3 = 0.9, 0.1
    rot = kin.dh_front_chain(t1, t3)[:2, :2]
    # eq. (3)/(11): n_x5 = c1c3 + s1s3 = cos(θ1 − θ3), o_x5 = −s1c3 + c1s3 = −sin(θ1 − θ3)
    assert rot[0, 0] == pytest.approx(math.cos(t1 - t3))
    assert rot[1, 0] == pytest.approx(-math.sin(t1 - t3))


def test_initial_pose_puts_all_wheels_on_one_line() -> None:
    pose = kin.initial_pose()
    yf = kin.front_wheel_center(pose.theta1, pose.theta3)[1]
    ym = kin.middle_wheel_center(pose.theta1, pose.theta3)[1]
    yr = kin.rear_wheel_center(pose.theta9)[1]
    assert yf == pytest.approx(-0.7924, abs=0.5e-3)  # the paper's 792.4 mm, to its rounding
    assert ym == pytest.approx(yf, abs=1e-9)
    assert yr == pytest.approx(yf, abs=1e-9)
    xf = kin.front_wheel_center(pose.theta1, pose.theta3)[0]
    xm = kin.middle_wheel_center(pose.theta1, pose.theta3)[0]
    xr = kin.rear_wheel_center(pose.theta9)[0]
    assert xf > xm > xr  # front ahead, rear trailing
    from swcf_env.params import ASSUMPTIONS

    assert xf - xm > 2 * ASSUMPTIONS.wheel_radius  # tyres do not overlap


@pytest.mark.parametrize("height", [0.0, 0.05, 0.1, 0.2, 0.3, 0.35, 0.4, 0.4111])
@pytest.mark.parametrize("strategy", ["equal_rate", "equal_stroke"])
def test_front_ik_lands_wheel_at_height(height: float, strategy: str) -> None:
    t1, t3 = kin.front_ik(height, strategy=strategy)
    y = kin.front_wheel_center(t1, t3)[1]
    assert y + kin.initial_depth() == pytest.approx(height, abs=1e-4)
    # and the angles are reachable by the cylinders
    kin.angle_to_cylinder("AC", t1)
    kin.angle_to_cylinder("DF", t3)


@pytest.mark.parametrize("height", [0.0, 0.1, 0.3, 0.4111, 0.47])
def test_rear_ik_lands_wheel_at_height(height: float) -> None:
    t9 = kin.rear_ik(height)
    y0 = kin.rear_wheel_center(kin.initial_pose().theta9)[1]
    assert kin.rear_wheel_center(t9)[1] - y0 == pytest.approx(height, abs=1e-4)


def test_theta3_for_height_solves_eq19() -> None:
    t1 = math.radians(36.58)
    t3 = kin.front_theta3_for_height(t1, 0.3)
    assert float(kin.front_lift(t1, t3)) == pytest.approx(0.3, abs=1e-9)


def test_max_crossing_heights_are_extreme_over_the_box() -> None:
    _, yf = kin.front_max_crossing_height()
    t1 = np.linspace(*kin.angle_limits("AC"), 60)
    t3 = np.linspace(*kin.angle_limits("DF"), 60)
    lifts = kin.front_lift(t1[:, None], t3[None, :])
    assert lifts.max() == pytest.approx(yf, abs=1e-9)
    _, yr = kin.rear_max_crossing_height()
    t9 = np.linspace(*kin.angle_limits("KL"), 200)
    assert (kin.rear_wheel_center(t9)[:, 1] + kin.initial_depth()).max() == pytest.approx(
        yr, abs=1e-9
    )


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: kin.cylinder_to_angle("AC", 0.2), r"\[0.2500, 0.3500\] m"),
        (lambda: kin.cylinder_to_angle("KL", 0.6), r"\[0.3500, 0.5500\] m"),
        (lambda: kin.cylinder_to_angle("DF", float("nan")), "finite"),
        (lambda: kin.angle_to_cylinder("AC", 1.2), "angle_rad for mechanism AC must be in"),
        (lambda: kin.angle_to_cylinder("XY", 0.5), "mechanism must be one of"),
        (lambda: kin.front_ik(0.5), r"height_m for the front wheel must be in \[0, 0.41"),
        (lambda: kin.front_ik(-0.1), "height_m"),
        (lambda: kin.rear_ik(0.6), "height_m for the rear wheel"),
        (lambda: kin.front_ik(0.2, strategy="magic"), "strategy"),
        (lambda: kin.front_wheel_center(0.5, 0.1, side="middle"), "side"),
    ],
)
def test_bad_input_raises_with_range(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()


def test_clip_clips_instead_of_raising() -> None:
    assert float(kin.cylinder_to_angle("AC", 0.2, clip=True)) == pytest.approx(
        float(kin.cylinder_to_angle("AC", 0.25))
    )
    lo, hi = kin.angle_limits("KL")
    assert float(kin.angle_to_cylinder("KL", hi + 0.1, clip=True)) == pytest.approx(0.35)


def test_cylinder_map_is_the_scalar_cosine_law() -> None:
    cmap = kin.CylinderMap()
    mechs = ("AC", "AC", "DF", "DF", "KL", "KL")
    rng = np.random.default_rng(3)
    lengths = np.array([rng.uniform(*G.stroke_range(m)) for m in mechs])
    angles = cmap.to_angles(lengths)
    for m, x, a in zip(mechs, lengths, angles, strict=True):
        assert a == pytest.approx(float(kin.cylinder_to_angle(m, x)), abs=1e-12)
    np.testing.assert_allclose(cmap.to_lengths(angles), lengths, atol=1e-12)
    # clipping matches the scalar functions' clip=True
    assert cmap.to_angles(np.full(6, 10.0))[0] == pytest.approx(
        float(kin.cylinder_to_angle("AC", 10.0, clip=True))
    )


def _best_middle_over_rear(phi: float) -> float:
    """Independent of the grid search: SLSQP maximises the middle-over-rear wheel height
    at frame pitch ``phi`` with the front wheel no lower than the middle one."""
    from scipy.optimize import minimize

    s, c = math.sin(phi), math.cos(phi)

    def world_y(p: np.ndarray) -> float:
        return float(p[0] * s + p[1] * c)

    def rise(x: np.ndarray) -> float:
        m = kin.middle_wheel_center(x[0], x[1])
        return world_y(m) - world_y(kin.rear_wheel_center(x[2]))

    def front_above(x: np.ndarray) -> float:
        return world_y(kin.front_wheel_center(x[0], x[1])) - world_y(
            kin.middle_wheel_center(x[0], x[1])
        )

    bounds = [kin.angle_limits("AC"), kin.angle_limits("DF"), kin.angle_limits("KL")]
    best = -math.inf
    for start in itertools.product(*[np.linspace(lo, hi, 4) for lo, hi in bounds]):
        res = minimize(
            lambda x: -rise(x), np.array(start), method="SLSQP", bounds=bounds,
            constraints=[{"type": "ineq", "fun": front_above}],
        )  # fmt: skip
        if res.success and front_above(res.x) >= -1e-6:
            best = max(best, rise(res.x))
    return best


@pytest.mark.parametrize("height", [0.30, 0.4111])
def test_least_pitch_for_the_middle_wheels_is_tight(height: float) -> None:
    phi = kin.least_pitch_middle_on_step(height)
    assert 0.0 < phi < math.radians(45.0)
    assert _best_middle_over_rear(phi + math.radians(0.5)) >= height
    assert _best_middle_over_rear(phi - math.radians(1.0)) < height


def test_least_pitch_grows_with_the_step_and_is_zero_on_flat_ground() -> None:
    pitches = [kin.least_pitch_middle_on_step(h) for h in (0.0, 0.1, 0.2, 0.3, 0.4)]
    assert pitches[0] == 0.0
    assert all(b > a for a, b in itertools.pairwise(pitches))
    with pytest.raises(ValueError, match="height_m"):
        kin.least_pitch_middle_on_step(float("nan"))
