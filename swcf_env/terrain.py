"""Terrain descriptions for the SWC&F MuJoCo model: flat ground, a step, a forest course.

A terrain object does two things:

* :meth:`Terrain.add_to_spec` adds its geoms (all static, in the world body,
  geom group :data:`TERRAIN_GEOM_GROUP`) to a :class:`mujoco.MjSpec`;
* :meth:`Terrain.heights` / :meth:`Terrain.height_at` /
  :meth:`Terrain.height_profile` give the terrain surface height (m, world z)
  *analytically* for exactly the solids it adds: the upper envelope of the
  union of ground plane (z = 0), boxes and cylinders.  A downward MuJoCo ray
  (``mj_ray``) hits the same surface (tested in ``tests/test_terrain.py``).

World frame (MuJoCo): x forward, y left, z up.  The chassis' base origin
starts at x = 0, y = 0 (see :mod:`swcf_env.model.builder`).  Lengths in m,
angles in rad.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from swcf_env._numba import jit_all
from swcf_env.contact import STEP_PRIORITY, friction, tyre_contact
from swcf_env.kinematics import front_wheel_center, initial_pose
from swcf_env.params import ASSUMPTIONS, DEG, GEOMETRY

FloatArray = NDArray[np.float64]

# --- contact bits shared with the chassis builder ---------------------------
WHEEL_CONTACT_BIT = 1
"""``contype`` bit of the wheel collision geoms."""
CHASSIS_CONTACT_BIT = 2
"""``contype`` bit of the frame and leg collision geoms (frame-ground check)."""
TERRAIN_CONAFFINITY = WHEEL_CONTACT_BIT | CHASSIS_CONTACT_BIT
"""``conaffinity`` of terrain geoms (their ``contype`` is 0): terrain collides
with wheels and chassis, never with itself; chassis geoms have
``conaffinity`` 0, so they never collide with each other."""
TERRAIN_GEOM_GROUP = 0
"""Geom group of every terrain geom (chassis geoms use other groups), so a ray
cast or a renderer can select the terrain alone."""

MAX_OBSTACLE_HEIGHT = 0.6
"""Largest step height accepted by :class:`StepTerrain`, m.  The paper's
front-wheel limit is 411.1 mm; 0.6 m leaves margin for studies beyond it, while
keeping the step below the base origin's stance height (~1.09 m)."""

GROUND_HALF_SIZE = (60.0, 15.0)
"""Half size (x, y) of the rendered ground plane, m (collision is infinite)."""

_GROUND_RGBA = (1.0, 1.0, 1.0, 1.0)  # the checker texture carries the colour
_OBSTACLE_RGBA = (0.50, 0.36, 0.22, 1.0)
_LOG_RGBA = (0.42, 0.28, 0.16, 1.0)
_SLOPE_RGBA = (0.38, 0.45, 0.28, 1.0)


def _as_points(x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
    if (
        type(x) is np.ndarray
        and type(y) is np.ndarray
        and x.dtype == np.float64
        and y.dtype == np.float64
        and x.shape == y.shape
    ):
        return x, y  # nothing to convert or broadcast (the per-step observation's case)
    xa, ya = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return xa, ya


def _quat_mul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product a ⊗ b of (w, x, y, z) quaternions."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _quat_axis(axis: tuple[float, float, float], angle: float) -> FloatArray:
    """Quaternion (w, x, y, z) of a rotation by ``angle`` (rad) about unit ``axis``."""
    s = math.sin(0.5 * angle)
    return np.array([math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s])


class Terrain(ABC):
    """Base class: static geoms plus their analytic height field."""

    @abstractmethod
    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add this terrain's geoms (world body, group :data:`TERRAIN_GEOM_GROUP`) to ``spec``."""

    @abstractmethod
    def heights(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Terrain surface height (m, world z) at world points ``(x, y)`` (m), vectorised."""

    def heights_into(self, x: FloatArray, y: FloatArray, out: FloatArray) -> None:
        """:meth:`heights` (m) at 1-D float64 world points ``x``, ``y`` (m), written into
        ``out``: for per-step callers with preallocated buffers."""
        out[:] = self.heights(x, y)

    def height_at(self, x: float, y: float) -> float:
        """Terrain surface height (m) at the world point ``(x, y)`` (m)."""
        return float(self.heights(x, y))

    def height_profile(
        self, x0: float, y0: float, yaw: float, n_points: int, spacing: float
    ) -> FloatArray:
        """Heights (m) at ``n_points`` points ahead of ``(x0, y0)`` along heading ``yaw``.

        Point ``i`` (``i = 0 .. n_points-1``) lies ``i * spacing`` metres from
        ``(x0, y0)`` in direction ``(cos yaw, sin yaw)``; the first point is
        ``(x0, y0)`` itself.  Shape ``(n_points,)``.
        """
        if n_points < 1:
            raise ValueError(f"n_points must be >= 1, got {n_points}")
        d = np.arange(n_points, dtype=float) * spacing
        return self.heights(x0 + d * math.cos(yaw), y0 + d * math.sin(yaw))

    @property
    def goal_x(self) -> float:
        """World x (m) every wheel must pass for :meth:`all_on_top` (inf: no goal)."""
        return math.inf

    def any_touching(
        self, wheel_positions: ArrayLike, radius: float, tol: float = 0.01, n: int = 81
    ) -> bool:
        """True if any wheel (centre rows of ``wheel_positions`` (k, 3), m; tyre
        ``radius`` m) comes within ``tol`` m of an obstacle, i.e. of terrain above
        z = 1 mm, in the wheel's x-z plane.  The obstacle profile is sampled in
        ``n`` columns across the wheel's reach (resolution 2 (r + tol) / n)."""
        w = np.atleast_2d(np.asarray(wheel_positions, dtype=float))
        reach = radius + tol
        offs = np.linspace(-reach, reach, n)
        half = 0.5 * (offs[1] - offs[0])
        xs = w[:, :1] + offs
        hs = self.heights(xs, np.broadcast_to(w[:, 1:2], xs.shape))
        dx = np.maximum(np.abs(offs) - half, 0.0)
        dz = np.maximum(w[:, 2:3] - hs, 0.0)
        near = (np.hypot(dx, dz) <= reach) & (hs > 1e-3)
        return bool(near.any())

    def all_on_top(self, wheel_positions: ArrayLike, radius: float, tol: float = 0.05) -> bool:
        """True if every wheel centre is past :attr:`goal_x` and rests on the
        terrain there (centre at most ``radius + tol`` m above the surface)."""
        w = wheel_positions
        if not (type(w) is np.ndarray and w.ndim == 2 and w.dtype == np.float64):
            w = np.atleast_2d(np.asarray(wheel_positions, dtype=float))
        goal = self.goal_x
        for x in w[:, 0].tolist():  # plain floats: most calls stop here, short of the goal
            if not x >= goal:
                return False
        h = self.heights(w[:, 0], w[:, 1])
        return bool(np.all(w[:, 2] - h <= radius + tol))

    # shared helpers ---------------------------------------------------------
    @staticmethod
    def _add_ground(spec: mujoco.MjSpec) -> None:
        tex = spec.add_texture()
        tex.name = "ground_tex"
        tex.type = mujoco.mjtTexture.mjTEXTURE_2D
        tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
        tex.width = tex.height = 256
        tex.rgb1 = [0.62, 0.56, 0.44]
        tex.rgb2 = [0.52, 0.47, 0.37]
        mat = spec.add_material()
        mat.name = "ground_mat"
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "ground_tex"
        mat.texrepeat = [1.0, 1.0]
        mat.texuniform = True
        g = spec.worldbody.add_geom()
        g.name = "ground"
        g.type = mujoco.mjtGeom.mjGEOM_PLANE
        g.size = [GROUND_HALF_SIZE[0], GROUND_HALF_SIZE[1], 0.1]
        g.pos = [GROUND_HALF_SIZE[0] - 10.0, 0.0, 0.0]
        g.material = "ground_mat"
        g.rgba = list(_GROUND_RGBA)
        _terrain_contact(g)


def _step_material(g: mujoco.MjsGeom) -> None:
    """The step block's contact: ``step_friction`` with the tyres' compliance (it has the
    higher priority, so these are the parameters of every contact with it)."""
    solref, solimp = tyre_contact()
    g.priority = STEP_PRIORITY
    g.condim = 6
    g.friction = list(friction(ASSUMPTIONS.step_friction))
    g.solref = list(solref)
    g.solimp = list(solimp)


def _terrain_contact(g: mujoco.MjsGeom) -> None:
    g.contype = 0
    g.conaffinity = TERRAIN_CONAFFINITY
    g.group = TERRAIN_GEOM_GROUP


@dataclass(frozen=True)
class FlatTerrain(Terrain):
    """Flat ground plane at z = 0."""

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the ground plane to ``spec``."""
        self._add_ground(spec)

    def heights(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Zero everywhere (m)."""
        xa, _ = _as_points(x, y)
        return np.zeros(xa.shape)


def default_front_contact_x() -> float:
    """World x (m) of the front wheels' ground contact at reset: the front wheel
    centre's x in the initial pose (:func:`swcf_env.kinematics.initial_pose`),
    base origin at x = 0."""
    pose = initial_pose(GEOMETRY)
    return float(front_wheel_center(pose.theta1, pose.theta3, geometry=GEOMETRY)[0])


@dataclass(frozen=True)
class StepTerrain(Terrain):
    """Flat ground plus a vertical step up of ``obstacle_height`` (m).

    The step is one box with sharp edges: its face is at world
    ``x = face_x = front_contact_x + distance``, its top (at z =
    ``obstacle_height``) extends ``top_length`` m forward, ``width`` m wide,
    centred on y = 0.  ``obstacle_height = 0`` gives flat ground (no box).

    Raises ``ValueError`` if ``obstacle_height`` is outside
    ``[0, MAX_OBSTACLE_HEIGHT]`` m or ``distance`` is negative.
    """

    obstacle_height: float
    """Step height, m."""
    distance: float = ASSUMPTIONS.obstacle_distance
    """Distance from the front wheels' contact point to the step face, m."""
    front_contact_x: float = field(default_factory=default_front_contact_x)
    """World x of the front wheels' contact point at reset, m."""
    top_length: float = 25.0
    """Length of the step top in x, m (a step up, not a board)."""
    width: float = 6.0
    """Lateral width of the step, m."""

    def __post_init__(self) -> None:
        h = self.obstacle_height
        if not (math.isfinite(h) and 0.0 <= h <= MAX_OBSTACLE_HEIGHT):
            raise ValueError(f"obstacle_height must be in [0, {MAX_OBSTACLE_HEIGHT}] m, got {h!r}")
        if not (math.isfinite(self.distance) and self.distance >= 0.0):
            raise ValueError(f"distance must be a finite value >= 0 m, got {self.distance!r}")
        if self.top_length <= 0.0 or self.width <= 0.0:
            raise ValueError(
                f"top_length and width must be > 0 m, got {self.top_length!r}, {self.width!r}"
            )

    @property
    def face_x(self) -> float:
        """World x of the step face, m."""
        return self.front_contact_x + self.distance

    @property
    def goal_x(self) -> float:
        """The step face: all wheels on top means all centres beyond it, m."""
        return self.face_x

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the ground plane and (if ``obstacle_height > 0``) the step box ``"step"``."""
        self._add_ground(spec)
        h = self.obstacle_height
        if h <= 0.0:
            return
        g = spec.worldbody.add_geom()
        g.name = "step"
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [0.5 * self.top_length, 0.5 * self.width, 0.5 * h]
        g.pos = [self.face_x + 0.5 * self.top_length, 0.0, 0.5 * h]
        g.rgba = list(_OBSTACLE_RGBA)
        _terrain_contact(g)
        _step_material(g)

    def heights(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """``obstacle_height`` on the step top, 0 elsewhere (m): on the top means
        ``face_x ≤ x ≤ face_x + top_length`` and ``|y| ≤ width / 2`` (compiled for 1-D
        points with numba, the same comparisons)."""
        xa, ya = _as_points(x, y)
        k = _step_kernel() if xa.ndim == 1 else None
        if k is not None:
            out = np.empty(xa.shape[0])
            lo = self.face_x
            k(np.ascontiguousarray(xa), np.ascontiguousarray(ya), lo, lo + self.top_length,
              0.5 * self.width, self.obstacle_height, out)  # fmt: skip
            return out
        on = (
            (xa >= self.face_x)
            & (xa <= self.face_x + self.top_length)
            & (np.abs(ya) <= 0.5 * self.width)
        )
        return np.where(on, self.obstacle_height, 0.0)

    def heights_into(self, x: FloatArray, y: FloatArray, out: FloatArray) -> None:
        """:meth:`heights` (m) at 1-D float64 world points ``x``, ``y`` (m), into ``out``."""
        k = _step_kernel()
        if k is None:
            out[:] = self.heights(x, y)
            return
        k(x, y, *self.step_parameters(), out)

    def step_parameters(self) -> tuple[float, float, float, float]:
        """``(face x, far end x, half width, height)`` (m): the step as :func:`step_heights`
        takes it."""
        lo = self.face_x
        return lo, lo + self.top_length, 0.5 * self.width, self.obstacle_height


@dataclass(frozen=True)
class ForestConfig:
    """Size ranges (m, rad) of the procedural forest course; ``(lo, hi)`` are uniform ranges."""

    clear_start: float = 1.5
    """No obstacle before this world x, m.  At reset the front tyres reach x ≈ 0.89 m
    (base origin at x = 0), so 1.5 m leaves a 0.6 m run-in and puts the first obstacle
    inside a 2 m look-ahead height profile."""
    course_length: float = 40.0
    """Obstacles are placed in x ∈ [clear_start, clear_start + course_length], m."""
    gap: tuple[float, float] = (1.5, 4.0)
    """Free gap between consecutive obstacles along x, m."""
    weights: tuple[float, float, float, float, float] = (0.3, 0.2, 0.2, 0.15, 0.15)
    """Relative frequency of (log, stump, root plate, slope, rough patch)."""
    lateral_jitter: float = 0.3
    """Lateral offset range ± of logs, root plates and patches from y = 0, m."""
    log_radius: tuple[float, float] = (0.05, 0.20)
    """Log radius, m."""
    log_length: tuple[float, float] = (2.0, 4.0)
    """Log length, m (the track is 2 b3 + wheel width ≈ 0.83 m wide)."""
    log_yaw: float = 20.0 * DEG
    """Largest deviation of a log's axis from lying square across the path, rad."""
    log_embed: tuple[float, float] = (0.0, 0.4)
    """Fraction of the radius sunk into the ground, 1."""
    stump_radius: tuple[float, float] = (0.12, 0.30)
    """Stump radius, m."""
    stump_height: tuple[float, float] = (0.10, 0.35)
    """Stump height, m."""
    stump_y: tuple[float, float] = (-0.5, 0.5)
    """Lateral stump position, m (within the wheel tracks' reach)."""
    root_length: tuple[float, float] = (0.4, 1.2)
    """Root-plate length (x before yaw), m."""
    root_width: tuple[float, float] = (0.3, 1.0)
    """Root-plate width (y before yaw), m."""
    root_thickness: tuple[float, float] = (0.03, 0.12)
    """Root-plate thickness (its top height), m."""
    root_yaw: float = 45.0 * DEG
    """Largest yaw of a root plate, rad."""
    slope_angle: tuple[float, float] = (5.0 * DEG, 20.0 * DEG)
    """Ramp inclination, rad (forest slopes up to 20°)."""
    slope_height: tuple[float, float] = (0.1, 0.5)
    """Height of the plateau a slope leads up to, m."""
    slope_top_length: tuple[float, float] = (1.0, 3.0)
    """Plateau length between the up and the down ramp, m."""
    slope_width: float = 4.0
    """Lateral width of slopes, m."""
    slope_thickness: float = 0.3
    """Thickness of the inclined ramp boxes, m (a solid slab, buried at its low end)."""
    rough_length: tuple[float, float] = (1.5, 3.0)
    """Length of a rough-ground patch, m."""
    rough_width: float = 2.4
    """Width of a rough-ground patch, m."""
    rough_cell: float = 0.4
    """Cell size of the rough-ground boxes, m."""
    rough_height: tuple[float, float] = (0.01, 0.06)
    """Height of each rough-ground box, m."""

    def __post_init__(self) -> None:
        if not 0.0 < self.slope_angle[1] <= 20.0 * DEG + 1e-12:
            raise ValueError(
                f"slope_angle upper bound must be in (0, 20°], got {self.slope_angle[1]!r} rad"
            )
        if len(self.weights) != 5 or min(self.weights) < 0.0 or sum(self.weights) <= 0.0:
            raise ValueError(f"weights must be 5 non-negative numbers, got {self.weights!r}")


@dataclass(frozen=True)
class ForestTerrain(Terrain):
    """Procedural forest course: logs, stumps, root plates, slopes and rough ground.

    Build it with :meth:`generate`.  Elements are stored as arrays:

    * ``boxes`` (N, 7): upright yawed boxes ``(x, y, z, hx, hy, hz, yaw)`` —
      root plates, slope plateaus, rough-ground cells (centre, half sizes);
    * ``ramps`` (N, 7): pitched boxes ``(x, y, z, hx, hy, hz, pitch)``, pitch
      about +y (rad, positive tilts +x down, MuJoCo's convention);
    * ``logs`` (N, 6): lying cylinders ``(x, y, z, radius, half_length, yaw)``,
      axis along ``(-sin yaw, cos yaw, 0)``;
    * ``stumps`` (N, 4): vertical cylinders ``(x, y, radius, height)`` on z = 0.
    """

    boxes: FloatArray
    ramps: FloatArray
    logs: FloatArray
    stumps: FloatArray
    config: ForestConfig = field(default_factory=ForestConfig)

    @classmethod
    def generate(
        cls, rng: np.random.Generator, config: ForestConfig | None = None
    ) -> ForestTerrain:
        """A course drawn from ``rng`` (the episode's generator) with ``config``'s ranges."""
        c = config if config is not None else ForestConfig()
        boxes: list[list[float]] = []
        ramps: list[list[float]] = []
        logs: list[list[float]] = []
        stumps: list[list[float]] = []
        p = np.asarray(c.weights, dtype=float)
        p = p / p.sum()
        x = c.clear_start
        x_end = c.clear_start + c.course_length

        def u(r: tuple[float, float]) -> float:
            return float(rng.uniform(r[0], r[1]))

        def jitter() -> float:
            return float(rng.uniform(-c.lateral_jitter, c.lateral_jitter))

        while True:
            kind = int(rng.choice(5, p=p))
            if kind == 0:  # log
                r, half = u(c.log_radius), 0.5 * u(c.log_length)
                yaw = float(rng.uniform(-c.log_yaw, c.log_yaw))
                reach = r * abs(math.cos(yaw)) + half * abs(math.sin(yaw))
                if x + 2 * reach > x_end:
                    break
                logs.append([x + reach, jitter(), r * (1.0 - u(c.log_embed)), r, half, yaw])
                x += 2 * reach
            elif kind == 1:  # stump
                r, h = u(c.stump_radius), u(c.stump_height)
                if x + 2 * r > x_end:
                    break
                stumps.append([x + r, u(c.stump_y), r, h])
                x += 2 * r
            elif kind == 2:  # root plate
                hx, hy = 0.5 * u(c.root_length), 0.5 * u(c.root_width)
                t = u(c.root_thickness)
                yaw = float(rng.uniform(-c.root_yaw, c.root_yaw))
                reach = hx * abs(math.cos(yaw)) + hy * abs(math.sin(yaw))
                if x + 2 * reach > x_end:
                    break
                boxes.append([x + reach, jitter(), 0.5 * t, hx, hy, 0.5 * t, yaw])
                x += 2 * reach
            elif kind == 3:  # slope: up ramp, plateau, down ramp
                a, h, top = u(c.slope_angle), u(c.slope_height), u(c.slope_top_length)
                run = h / math.tan(a)
                if x + 2 * run + top > x_end:
                    break
                hw, th = 0.5 * c.slope_width, c.slope_thickness
                for x_low, pitch in ((x, -a), (x + run + top + run, a)):
                    # top face from (x_low, 0) to the plateau edge; slab below it
                    x_mid = x_low + (0.5 * run if pitch < 0 else -0.5 * run)
                    n_x = -math.sin(a) if pitch < 0 else math.sin(a)  # top-face normal x
                    ramps.append(
                        [
                            x_mid - 0.5 * th * n_x,
                            0.0,
                            0.5 * h - 0.5 * th * math.cos(a),
                            0.5 * h / math.sin(a),
                            hw,
                            0.5 * th,
                            pitch,
                        ]
                    )
                boxes.append([x + run + 0.5 * top, 0.0, 0.5 * h, 0.5 * top, hw, 0.5 * h, 0.0])
                x += 2 * run + top
            else:  # rough patch of small boxes
                length = u(c.rough_length)
                if x + length > x_end:
                    break
                nx = max(1, round(length / c.rough_cell))
                ny = max(1, round(c.rough_width / c.rough_cell))
                cx, cy = length / nx, c.rough_width / ny
                y0 = jitter() - 0.5 * c.rough_width
                hs = rng.uniform(c.rough_height[0], c.rough_height[1], size=(nx, ny))
                for i in range(nx):
                    for j in range(ny):
                        h = float(hs[i, j])
                        boxes.append(
                            [
                                x + (i + 0.5) * cx,
                                y0 + (j + 0.5) * cy,
                                0.5 * h,
                                0.5 * cx,
                                0.5 * cy,
                                0.5 * h,
                                0.0,
                            ]
                        )
                x += length
            x += u(c.gap)
            if x >= x_end:
                break

        def arr(rows: list[list[float]], n: int) -> FloatArray:
            return np.asarray(rows, dtype=float).reshape(-1, n)

        return cls(arr(boxes, 7), arr(ramps, 7), arr(logs, 6), arr(stumps, 4), c)

    @property
    def goal_x(self) -> float:
        """End of the obstacle course (``clear_start + course_length``), m."""
        return self.config.clear_start + self.config.course_length

    def obstacle_ends_x(self) -> FloatArray:
        """World x (m) of the far end of each course element (boxes, ramps, logs, stumps),
        from its centre and half extents along x."""
        b, r, lg, st = self.boxes, self.ramps, self.logs, self.stumps
        return np.concatenate([
            b[:, 0] + np.abs(b[:, 3] * np.cos(b[:, 6])) + np.abs(b[:, 4] * np.sin(b[:, 6])),
            r[:, 0] + np.abs(r[:, 3] * np.cos(r[:, 6])) + np.abs(r[:, 5] * np.sin(r[:, 6])),
            lg[:, 0] + np.abs(lg[:, 4] * np.sin(lg[:, 5])) + lg[:, 3],
            st[:, 0] + st[:, 2],
        ])  # fmt: skip

    # --- MuJoCo geoms --------------------------------------------------------
    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the ground plane and every element as a static geom of the world body."""
        self._add_ground(spec)
        wb = spec.worldbody
        for i, (x, y, z, hx, hy, hz, yaw) in enumerate(self.boxes):
            g = wb.add_geom()
            g.name = f"box_{i}"
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            g.size, g.pos = [hx, hy, hz], [x, y, z]
            g.quat = _quat_axis((0.0, 0.0, 1.0), yaw)
            g.rgba = list(_OBSTACLE_RGBA)
            _terrain_contact(g)
        for i, (x, y, z, hx, hy, hz, pitch) in enumerate(self.ramps):
            g = wb.add_geom()
            g.name = f"ramp_{i}"
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            g.size, g.pos = [hx, hy, hz], [x, y, z]
            g.quat = _quat_axis((0.0, 1.0, 0.0), pitch)
            g.rgba = list(_SLOPE_RGBA)
            _terrain_contact(g)
        for i, (x, y, z, r, half, yaw) in enumerate(self.logs):
            g = wb.add_geom()
            g.name = f"log_{i}"
            g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            g.size, g.pos = [r, half, 0.0], [x, y, z]
            # local z (cylinder axis) -> +y by Rx(-90°), then yaw about z
            g.quat = _quat_mul(
                _quat_axis((0.0, 0.0, 1.0), yaw), _quat_axis((1.0, 0.0, 0.0), -0.5 * math.pi)
            )
            g.rgba = list(_LOG_RGBA)
            _terrain_contact(g)
        for i, (x, y, r, h) in enumerate(self.stumps):
            g = wb.add_geom()
            g.name = f"stump_{i}"
            g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            g.size, g.pos = [r, 0.5 * h, 0.0], [x, y, 0.5 * h]
            g.rgba = list(_LOG_RGBA)
            _terrain_contact(g)

    # --- analytic heights ------------------------------------------------------
    def _prepared(self) -> _ForestArrays:
        """Per-element constants of :meth:`heights`, made once: each element's world-x
        interval ``(lo, hi)`` (m) outside of which it has no height — boxes and logs
        within their half-diagonal of the centre, stumps within their radius, ramps
        between their corners, widened by 1e-9 m against rounding — the cosines and
        sines of the yaws, and the ramps' x-z corners."""
        cached = self.__dict__.get("_prep")
        if cached is not None:
            return cached
        eps = 1e-9
        b, st, lg, rp = self.boxes, self.stumps, self.logs, self.ramps
        rb = np.hypot(b[:, 3], b[:, 4]) + eps
        rl = np.hypot(lg[:, 3], lg[:, 4]) + eps
        c, s = np.cos(rp[:, 6]), np.sin(rp[:, 6])
        hx, hz = rp[:, 3], rp[:, 5]
        # corners in world x-z: rotation about +y by pitch maps (u, w) -> (u c + w s, -u s + w c)
        corners = np.empty((rp.shape[0], 4, 2))
        for k, (su, sw) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
            u, w = su * hx, sw * hz
            corners[:, k, 0] = rp[:, 0] + u * c + w * s
            corners[:, k, 1] = rp[:, 2] - u * s + w * c
        reach = np.abs(hx * c) + np.abs(hz * s) + eps
        out = _ForestArrays(
            bounds=(
                (b[:, 0] - rb, b[:, 0] + rb),
                (st[:, 0] - st[:, 2] - eps, st[:, 0] + st[:, 2] + eps),
                (lg[:, 0] - rl, lg[:, 0] + rl),
                (rp[:, 0] - reach, rp[:, 0] + reach),
            ),
            box_cs=np.stack([np.cos(b[:, 6]), np.sin(b[:, 6])], axis=1),
            log_cs=np.stack([np.cos(lg[:, 5]), np.sin(lg[:, 5])], axis=1),
            ramp_corners=corners,
        )
        object.__setattr__(self, "_prep", out)  # frozen dataclass: a cache, not a field
        return out

    def heights(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Upper envelope (m) of ground (0) and all elements at world points ``(x, y)``.

        Only the elements whose x-interval (:meth:`_prepared`) meets the points' x-range
        are evaluated; the others are −inf at every point, so the envelope is the same
        (tests/test_terrain.py compares it with ``cull=False`` evaluation)."""
        return self._heights(x, y, cull=True)

    def _heights(self, x: ArrayLike, y: ArrayLike, cull: bool) -> FloatArray:
        """:meth:`heights`, over the elements near the points (``cull``) or all of them;
        compiled (:func:`_forest_heights`) with numba, numpy otherwise."""
        xa, ya = _as_points(x, y)
        shape = xa.shape
        px = xa.reshape(-1)
        py = ya.reshape(-1)
        if px.shape[0] == 0:
            return np.zeros(shape)
        prep = self._prepared()
        boxes, stumps, logs, ramps = self.boxes, self.stumps, self.logs, self.ramps
        bcs, lcs, corners = prep.box_cs, prep.log_cs, prep.ramp_corners
        if cull:
            x_lo, x_hi = float(px.min()), float(px.max())
            (bl, bh), (sl, sh), (ll, lh), (rl, rh) = prep.bounds
            kb = (bh >= x_lo) & (bl <= x_hi)
            kl = (lh >= x_lo) & (ll <= x_hi)
            kr = (rh >= x_lo) & (rl <= x_hi)
            boxes, bcs = boxes[kb], bcs[kb]
            stumps = stumps[(sh >= x_lo) & (sl <= x_hi)]
            logs, lcs = logs[kl], lcs[kl]
            ramps, corners = ramps[kr], corners[kr]
        compiled = _forest_kernel()
        if compiled is not None:
            h = np.zeros(px.shape[0])
            compiled(np.ascontiguousarray(px), np.ascontiguousarray(py), boxes, bcs, stumps,
                     logs, lcs, ramps, corners, h)  # fmt: skip
            return h.reshape(shape)
        return _forest_heights_numpy(px, py, boxes, bcs, stumps, logs, lcs, ramps, corners).reshape(
            shape
        )

    def n_geoms(self) -> int:
        """Number of geoms :meth:`add_to_spec` adds (ground plane included)."""
        return 1 + len(self.boxes) + len(self.ramps) + len(self.logs) + len(self.stumps)


@dataclass(frozen=True)
class _ForestArrays:
    """Constants of :meth:`ForestTerrain.heights` (see :meth:`ForestTerrain._prepared`)."""

    bounds: tuple[tuple[FloatArray, FloatArray], ...]
    box_cs: FloatArray
    log_cs: FloatArray
    ramp_corners: FloatArray


def _forest_heights_numpy(
    px: FloatArray,
    py: FloatArray,
    boxes: FloatArray,
    box_cs: FloatArray,
    stumps: FloatArray,
    logs: FloatArray,
    log_cs: FloatArray,
    ramps: FloatArray,
    corners: FloatArray,
) -> FloatArray:
    """Upper envelope (m) of ground (0) and the given elements at the points ``(px, py)``
    (1-D), vectorised over points × elements (the reference for :func:`_forest_heights`)."""
    px2, py2 = px[:, None], py[:, None]
    h = np.zeros(px.shape[0])
    neg = -np.inf
    if len(boxes):
        b, c, s = boxes, box_cs[:, 0], box_cs[:, 1]
        dx, dy = px2 - b[:, 0], py2 - b[:, 1]
        lx = dx * c + dy * s
        ly = -dx * s + dy * c
        inside = (np.abs(lx) <= b[:, 3]) & (np.abs(ly) <= b[:, 4])
        h = np.maximum(h, np.where(inside, b[:, 2] + b[:, 5], neg).max(axis=1))
    if len(stumps):
        st = stumps
        inside = (px2 - st[:, 0]) ** 2 + (py2 - st[:, 1]) ** 2 <= st[:, 2] ** 2
        h = np.maximum(h, np.where(inside, st[:, 3], neg).max(axis=1))
    if len(logs):
        lg, c, s = logs, log_cs[:, 0], log_cs[:, 1]
        dx, dy = px2 - lg[:, 0], py2 - lg[:, 1]
        d = dx * c + dy * s  # horizontal distance perpendicular to the axis
        along = -dx * s + dy * c
        r2 = lg[:, 3] ** 2 - d * d
        inside = (r2 >= 0.0) & (np.abs(along) <= lg[:, 4])
        top = lg[:, 2] + np.sqrt(np.where(inside, r2, 0.0))
        h = np.maximum(h, np.where(inside, top, neg).max(axis=1))
    if len(ramps):
        # the highest edge of each pitched box's x-z rectangle crossing the line x = px
        best = np.full((px.shape[0], ramps.shape[0]), -np.inf)
        for k in range(4):
            xa, za = corners[:, k, 0], corners[:, k, 1]
            xb, zb = corners[:, (k + 1) % 4, 0], corners[:, (k + 1) % 4, 1]
            lo, hi = np.minimum(xa, xb), np.maximum(xa, xb)
            span = xb - xa
            safe = np.where(np.abs(span) > 1e-12, span, 1.0)
            t = (px2 - xa) / safe
            z = za + t * (zb - za)
            ok = (px2 >= lo) & (px2 <= hi) & (np.abs(span) > 1e-12)
            best = np.maximum(best, np.where(ok, z, -np.inf))
        in_y = np.abs(py2 - ramps[:, 1]) <= ramps[:, 4]
        h = np.maximum(h, np.where(in_y, best, -np.inf).max(axis=1))
    return h


def _forest_heights(
    px: FloatArray,
    py: FloatArray,
    boxes: FloatArray,
    box_cs: FloatArray,
    stumps: FloatArray,
    logs: FloatArray,
    log_cs: FloatArray,
    ramps: FloatArray,
    corners: FloatArray,
    h: FloatArray,
) -> None:
    """:func:`_forest_heights_numpy` as loops (compiled by numba), the same floating-point
    operations per point and element; writes the heights into ``h`` (zeros on entry)."""
    for i in range(px.shape[0]):
        x = px[i]
        y = py[i]
        top = h[i]
        for j in range(boxes.shape[0]):
            dx = x - boxes[j, 0]
            dy = y - boxes[j, 1]
            c = box_cs[j, 0]
            s = box_cs[j, 1]
            if abs(dx * c + dy * s) <= boxes[j, 3] and abs(-dx * s + dy * c) <= boxes[j, 4]:
                top = max(top, boxes[j, 2] + boxes[j, 5])
        for j in range(stumps.shape[0]):
            dx = x - stumps[j, 0]
            dy = y - stumps[j, 1]
            if dx * dx + dy * dy <= stumps[j, 2] * stumps[j, 2]:
                top = max(top, stumps[j, 3])
        for j in range(logs.shape[0]):
            dx = x - logs[j, 0]
            dy = y - logs[j, 1]
            c = log_cs[j, 0]
            s = log_cs[j, 1]
            d = dx * c + dy * s
            r2 = logs[j, 3] * logs[j, 3] - d * d
            if r2 >= 0.0 and abs(-dx * s + dy * c) <= logs[j, 4]:
                top = max(top, logs[j, 2] + math.sqrt(r2))
        for j in range(ramps.shape[0]):
            if not abs(y - ramps[j, 1]) <= ramps[j, 4]:
                continue
            for k in range(4):
                xa = corners[j, k, 0]
                za = corners[j, k, 1]
                xb = corners[j, (k + 1) % 4, 0]
                zb = corners[j, (k + 1) % 4, 1]
                span = xb - xa
                if abs(span) > 1e-12 and min(xa, xb) <= x <= max(xa, xb):
                    top = max(top, za + (x - xa) / span * (zb - za))
        h[i] = top


_KERNELS: dict[object, object] = {}


def _compiled(fn: object) -> object:
    """``fn`` compiled by ``swcf_env._numba`` (once per process), or ``None`` (no numba,
    ``SWCF_NUMBA=0``): the plain function is then the path."""
    if fn not in _KERNELS:
        compiled = jit_all(fn)
        _KERNELS[fn] = compiled[0] if compiled is not None else None
    return _KERNELS[fn]


def _forest_kernel() -> object:
    """The compiled :func:`_forest_heights`, or ``None``."""
    return _compiled(_forest_heights)


def step_heights(
    x: FloatArray, y: FloatArray, lo: float, hi: float, half: float, h: float, out: FloatArray
) -> None:
    """:meth:`StepTerrain.heights` per point: ``h`` where ``lo ≤ x ≤ hi`` and ``|y| ≤ half``,
    else 0 (m), into ``out`` (:meth:`StepTerrain.step_parameters` gives ``lo, hi, half,
    h``)."""
    for k in range(x.shape[0]):
        out[k] = h if (x[k] >= lo and x[k] <= hi and abs(y[k]) <= half) else 0.0


def _step_kernel() -> object:
    """The compiled :func:`step_heights`, or ``None``."""
    return _compiled(step_heights)
