"""Tests of the terrain descriptions: validation, determinism, analytic heights vs mj_ray."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from swcf_env import kinematics as kin
from swcf_env.model.builder import build_model
from swcf_env.params import DEG
from swcf_env.terrain import (
    MAX_OBSTACLE_HEIGHT,
    TERRAIN_GEOM_GROUP,
    FlatTerrain,
    ForestConfig,
    ForestTerrain,
    StepTerrain,
    _forest_heights_numpy,
)

ONE_HOT = {
    "logs": (1, 0, 0, 0, 0),
    "stumps": (0, 1, 0, 0, 0),
    "roots": (0, 0, 1, 0, 0),
    "slopes": (0, 0, 0, 1, 0),
    "rough": (0, 0, 0, 0, 1),
}


def ray_heights(terrain, xs, ys, z0=5.0):
    """Terrain height by casting rays straight down in the compiled model (terrain group only)."""
    m = build_model(terrain)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    group = np.zeros(6, dtype=np.uint8)
    group[TERRAIN_GEOM_GROUP] = 1
    geomid = np.zeros(1, dtype=np.int32)
    out = []
    for x, y in zip(xs, ys, strict=True):
        dist = mujoco.mj_ray(
            m, d, np.array([x, y, z0]), np.array([0.0, 0.0, -1.0]), group, 1, -1, geomid
        )
        assert dist >= 0.0
        out.append(z0 - dist)
    return np.array(out)


# ------------------------------------------------------------------ StepTerrain
@pytest.mark.parametrize("bad", [-0.01, MAX_OBSTACLE_HEIGHT + 1e-3, math.nan, math.inf])
def test_step_rejects_bad_height(bad):
    with pytest.raises(ValueError, match=r"obstacle_height must be in \[0, 0.6\] m"):
        StepTerrain(obstacle_height=bad)


def test_step_rejects_negative_distance():
    with pytest.raises(ValueError, match="distance"):
        StepTerrain(0.3, distance=-1.0)


def test_step_geometry_from_front_contact():
    t = StepTerrain(0.3, distance=1.5)
    p = kin.initial_pose()
    front_x = float(kin.front_wheel_center(p.theta1, p.theta3)[0])
    assert t.face_x == pytest.approx(front_x + 1.5)
    assert t.height_at(t.face_x - 1e-3, 0.0) == 0.0
    assert t.height_at(t.face_x + 1e-3, 0.0) == pytest.approx(0.3)
    assert t.height_at(t.face_x + 10.0, 0.5) == pytest.approx(0.3)  # a step up, not a board
    assert StepTerrain(0.0).height_at(t.face_x + 1.0, 0.0) == 0.0


def test_step_heights_match_ray_cast():
    t = StepTerrain(0.411)
    rng = np.random.default_rng(1)
    xs = rng.uniform(-2.0, t.face_x + 5.0, 60)
    ys = rng.uniform(-4.0, 4.0, 60)
    np.testing.assert_allclose(ray_heights(t, xs, ys), t.heights(xs, ys), atol=1e-6)


def test_step_touching_and_on_top():
    t = StepTerrain(0.3)
    r = 0.3
    wheel_before = np.array([[t.face_x - r - 0.005, 0.24, r]])
    wheel_far = np.array([[t.face_x - r - 0.1, 0.24, r]])
    assert t.any_touching(wheel_before, r)
    assert not t.any_touching(wheel_far, r)
    on_top = np.array([[t.face_x + 0.5 + i, 0.24, 0.3 + r] for i in range(6)])
    assert t.all_on_top(on_top, r)
    one_behind = on_top.copy()
    one_behind[5] = [t.face_x - 1.0, 0.3, r]
    assert not t.all_on_top(one_behind, r)


# ------------------------------------------------------------------ ForestTerrain
def arrays(t: ForestTerrain):
    return [t.boxes, t.ramps, t.logs, t.stumps]


def test_forest_reproducible_from_seed():
    a = ForestTerrain.generate(np.random.default_rng(42))
    b = ForestTerrain.generate(np.random.default_rng(42))
    c = ForestTerrain.generate(np.random.default_rng(43))
    for x, y in zip(arrays(a), arrays(b), strict=True):
        np.testing.assert_array_equal(x, y)
    assert any(
        x.shape != z.shape or not np.array_equal(x, z)
        for x, z in zip(arrays(a), arrays(c), strict=True)
    )
    assert build_model(a).ngeom == build_model(b).ngeom


def test_forest_respects_config_ranges():
    cfg = ForestConfig()
    for seed in range(10):
        t = ForestTerrain.generate(np.random.default_rng(seed), cfg)
        if len(t.ramps):
            assert np.abs(t.ramps[:, 6]).max() <= 20 * DEG + 1e-12
        if len(t.logs):
            assert t.logs[:, 3].min() >= cfg.log_radius[0]
            assert t.logs[:, 3].max() <= cfg.log_radius[1]
        if len(t.stumps):
            assert t.stumps[:, 3].max() <= cfg.stump_height[1]
        xs = np.linspace(-2.0, cfg.clear_start - 0.01, 50)
        np.testing.assert_array_equal(t.heights(xs, 0.0 * xs), 0.0)  # clear start
    with pytest.raises(ValueError, match="slope_angle"):
        ForestConfig(slope_angle=(5 * DEG, 25 * DEG))


@pytest.mark.parametrize("kind", list(ONE_HOT) + ["mixed"])
def test_forest_heights_match_ray_cast(kind):
    cfg = ForestConfig() if kind == "mixed" else ForestConfig(weights=ONE_HOT[kind])
    if kind != "mixed":
        cfg = dataclasses.replace(cfg, course_length=12.0)
    t = ForestTerrain.generate(np.random.default_rng(7), cfg)
    assert t.n_geoms() > 1
    rng = np.random.default_rng(11)
    n = 150
    centres = np.concatenate([a[:, :2] for a in arrays(t)])  # plus points near each element
    near = centres[rng.integers(0, len(centres), n)] + rng.uniform(-0.4, 0.4, (n, 2))
    xs = np.concatenate(
        [rng.uniform(cfg.clear_start - 0.5, cfg.clear_start + cfg.course_length, n), near[:, 0]]
    )
    ys = np.concatenate([rng.uniform(-1.5, 1.5, n), near[:, 1]])
    expected = t.heights(xs, ys)
    np.testing.assert_allclose(ray_heights(t, xs, ys), expected, atol=1e-6)
    assert (expected > 1e-3).sum() >= 20, "too few samples on obstacles to test anything"


def test_height_profile_and_scalar_agree():
    t = ForestTerrain.generate(np.random.default_rng(3))
    yaw = 0.3
    prof = t.height_profile(4.0, 0.2, yaw, 25, 0.1)
    assert prof.shape == (25,)
    for i, hgt in enumerate(prof):
        x, y = 4.0 + i * 0.1 * math.cos(yaw), 0.2 + i * 0.1 * math.sin(yaw)
        assert hgt == t.height_at(x, y)
    with pytest.raises(ValueError, match="n_points"):
        t.height_profile(0.0, 0.0, 0.0, 0, 0.1)


def test_flat_terrain_is_zero():
    t = FlatTerrain()
    np.testing.assert_array_equal(t.height_profile(0.0, 0.0, 1.0, 10, 0.5), 0.0)
    assert not t.all_on_top(np.zeros((6, 3)), 0.3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forest_culled_heights_equal_full_evaluation(seed):
    """ForestTerrain.heights evaluates only the elements near the query's x-range, in a
    compiled loop where numba is installed; on short windows (the env's profile), long
    ones, single points and element edges it gives exactly what the numpy evaluation of
    every element gives."""
    t = ForestTerrain.generate(np.random.default_rng(seed))
    prep = t._prepared()
    assert len(t.boxes) + len(t.logs) + len(t.stumps) + len(t.ramps) > 10
    rng = np.random.default_rng(100 + seed)
    b, lg, st, rp = t.boxes, t.logs, t.stumps, t.ramps
    edges = np.concatenate(
        [b[:, 0] + b[:, 3], lg[:, 0] + lg[:, 3], st[:, 0] - st[:, 2], rp[:, 0] + rp[:, 3]]
    )
    hit = 0
    for k in range(300):
        x0 = rng.uniform(0.0, t.goal_x + 1.0)
        n = int(rng.integers(1, 25))
        span = rng.choice([0.0, 2.0, 10.0])
        xs = x0 + np.sort(rng.uniform(0.0, span, n))
        ys = rng.uniform(-1.5, 1.5, n)
        if k % 4 == 0 and edges.size:
            xs[0] = np.nextafter(rng.choice(edges), rng.choice([-np.inf, np.inf]))
        got = t.heights(xs, ys)
        np.testing.assert_array_equal(got, t._heights(xs, ys, cull=False))
        full = _forest_heights_numpy(xs, ys, t.boxes, prep.box_cs, t.stumps, t.logs,
                                     prep.log_cs, t.ramps, prep.ramp_corners)  # fmt: skip
        np.testing.assert_array_equal(got, full)
        hit += int(np.any(got > 0))
    assert hit > 30  # many queries land on elements
