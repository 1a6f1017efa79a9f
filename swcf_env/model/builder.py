"""Generate the SWC&F chassis as a :class:`mujoco.MjSpec` from the parameter dataclasses.

Nothing here is a hand-copied coordinate: every position follows from
:class:`~swcf_env.params.Geometry` (the paper) and
:class:`~swcf_env.params.Assumptions` (what the paper leaves open) through
:mod:`swcf_env.kinematics`.  See ``docs/model.md`` for the full description.

Frames.  Paper base frame (X forward, Y up, Z left) maps to MuJoCo
(x, z, y): ``mujoco = (X, Z, Y)``.  The frame body's origin (site ``"base"``)
is the base origin, the midpoint of articulations 1 and 2.

Hinges are built so that each MuJoCo joint value *equals* the paper angle:
the bodies are built in the initial pose and each joint's ``ref`` is the
initial paper angle.  Axis +y rotates +x toward -z ("downward") for θ1 and
θ9; θ3 ("up relative to the front leg") uses axis -y.

Cylinders are spatial tendons between two sites on the two bodies a hinge
joins, in the plane perpendicular to the hinge axis, at the triangle sides of
:func:`swcf_env.kinematics.triangle_sides` from the axis; their body-fixed
directions are chosen so that the included angle at the hinge equals
``(paper angle - offset) / sign`` (:func:`swcf_env.kinematics.angle_offset`).
The tendon length then *is* the cylinder length of the cosine law.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from swcf_env import kinematics as kin
from swcf_env.contact import TYRE_PRIORITY, friction, tyre_contact
from swcf_env.params import ASSUMPTIONS, GEOMETRY, Assumptions, Geometry
from swcf_env.terrain import (
    CHASSIS_CONTACT_BIT,
    WHEEL_CONTACT_BIT,
    FlatTerrain,
    Terrain,
)

# --- names (THE orders of the project) ----------------------------------------
SIDES: tuple[str, str] = ("left", "right")
CYLINDER_NAMES: tuple[str, ...] = (
    "cyl_AC_left",
    "cyl_AC_right",
    "cyl_DF_left",
    "cyl_DF_right",
    "cyl_KL_left",
    "cyl_KL_right",
)
"""Tendon *and* actuator names of the six cylinders, in the project's cylinder order."""
LEG_JOINT_NAMES: tuple[str, ...] = (
    "front_leg_left",
    "front_leg_right",
    "herringbone_left",
    "herringbone_right",
    "rear_leg_left",
    "rear_leg_right",
)
"""Leg hinges (θ1 L/R, θ3 L/R, θ9 L/R), matching :data:`CYLINDER_NAMES`."""
WHEEL_NAMES: tuple[str, ...] = (
    "wheel_front_left",
    "wheel_front_right",
    "wheel_middle_left",
    "wheel_middle_right",
    "wheel_rear_left",
    "wheel_rear_right",
)
"""Wheel body, hinge, geom and centre-site names, in the project's wheel order."""
DRIVE_NAMES: tuple[str, ...] = tuple(n.replace("wheel_", "drive_") for n in WHEEL_NAMES)
"""Wheel-drive (velocity) actuator names, wheel order."""
FRAME_BODY = "frame"
PAYLOAD_GEOM = "col_payload"
"""The engine/payload box on the frame (placed by :func:`_place_payload`)."""
ROOT_JOINT = "root"
BASE_SITE = "base"
CHASSIS_GEOM_PREFIX = "col_"
"""Prefix of the frame/leg collision geoms (the frame-ground check)."""

# --- modelling constants (used only here; see docs/model.md) ------------------
FRONT_LEG_RADIUS = 0.05
"""Capsule radius of the front-wheel leg, m (collision + inertia)."""
HERRINGBONE_RADIUS = 0.045
"""Capsule radius of each herringbone arm, m."""
REAR_LEG_RADIUS = 0.055
"""Capsule radius of the rear-wheel leg, m."""
CYLINDER_WIDTH = 0.035
"""Drawn width (radius) of the cylinder tendons, m (visual only)."""
IMPRATIO = 10.0
"""Friction-to-normal impedance ratio (elliptic cones): stiffer friction directions than
the soft normal one, so a held wheel creeps less on the tyres' soft solref."""
CONE = mujoco.mjtCone.mjCONE_ELLIPTIC
"""Friction cone.  Elliptic: the rolling torque reaches μ_roll·N exactly, and a standing
chassis comes to rest.  Pyramidal cones with the tyres' soft direct solref and the oil
columns in the loop rang at rest (15–65 % wheel-load ripple at 1–2 ms;
tests/test_fast_path.py); elliptic costs ≈ 6 % per step here (docs/model.md)."""
DEFAULT_TYRE = "cylinder"
"""Tyre shape of models built without ``tyre=`` (the env's): see :data:`TYRE_SHAPES`."""
TYRE_SHAPES = ("cylinder", "ellipsoid")
"""Tyre collision shapes: ``"cylinder"`` (default, 2 contacts per wheel on flat
ground) or ``"ellipsoid"`` (radii r, r, w/2: same profile in the wheel plane, a
rounded tyre, 1 contact per wheel, ~1.5x faster)."""
VISUAL_GROUP = 2
"""Geom group of purely visual geoms (no mass, no contact)."""
COLLISION_GROUP = 1
"""Geom group of chassis collision geoms (the terrain uses group 0)."""

_FRAME_RGBA = (0.25, 0.35, 0.55, 1.0)
_PAYLOAD_RGBA = (0.85, 0.45, 0.1, 1.0)
_LEG_RGBA = (0.75, 0.55, 0.15, 1.0)
_WHEEL_RGBA = (0.12, 0.12, 0.12, 1.0)
_CYL_RGBA = (0.85, 0.15, 0.15, 1.0)
_SITE_RGBA = (0.9, 0.9, 0.9, 1.0)


# --- small geometry helpers ------------------------------------------------------
def _quat_axis(axis: tuple[float, float, float], angle: float) -> list[float]:
    """Quaternion (w, x, y, z) of a rotation by ``angle`` (rad) about unit ``axis``."""
    s = math.sin(0.5 * angle)
    return [math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s]


def _dir(alpha: float) -> np.ndarray:
    """Unit vector in a body's x-z plane at ``alpha`` (rad) counter-clockwise from
    +x toward +z (i.e. 'up' from the body's x axis, seen from -y)."""
    return np.array([math.cos(alpha), 0.0, math.sin(alpha)])


def _look_at_quat(pos: np.ndarray, target: np.ndarray) -> list[float]:
    """Camera quaternion looking from ``pos`` at ``target`` with world +z up."""
    fwd = target - pos
    fwd = fwd / np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right = right / np.linalg.norm(right)
    up = np.cross(right, fwd)
    mat = np.column_stack([right, up, -fwd]).ravel()
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, mat)
    return q.tolist()


def stance_depth(geometry: Geometry = GEOMETRY, assumptions: Assumptions = ASSUMPTIONS) -> float:
    """Depth (m) of the lowest wheel centre below the base origin in the initial pose."""
    pose = kin.initial_pose(geometry)
    ys = [
        kin.front_wheel_center(pose.theta1, pose.theta3, geometry=geometry)[1],
        kin.middle_wheel_center(
            pose.theta1, pose.theta3, geometry=geometry, assumptions=assumptions
        )[1],
        kin.rear_wheel_center(pose.theta9, geometry=geometry)[1],
    ]
    return float(-min(ys))


def stance_height(geometry: Geometry = GEOMETRY, assumptions: Assumptions = ASSUMPTIONS) -> float:
    """Base-origin height (m) above flat ground with all wheels touching, initial pose."""
    return stance_depth(geometry, assumptions) + assumptions.wheel_radius


# Parent-side directions (rad, 'up' from the parent body's x axis) of the cylinder
# mounting points; the child-side direction follows from kinematics' (sign, offset).
def _parent_direction(mechanism: str, g: Geometry) -> float:
    if mechanism == "AC":  # A: mount_A above the forward horizontal of the frame
        return g.mount_A
    if mechanism == "DF":  # D: back along the front leg, turned by mount_D
        return math.pi + g.mount_D
    return -g.mount_K  # K: forward along the frame, mount_K below the horizontal


_KAPPA = {"AC": -1.0, "DF": 1.0, "KL": -1.0}
"""d(child pitch-up angle)/d(joint value): -1 for axis +y (θ1, θ9), +1 for axis -y (θ3)."""


def cylinder_directions(mechanism: str, geometry: Geometry = GEOMETRY) -> tuple[float, float]:
    """(parent, child) body-fixed directions (rad, 'up' from each body's x axis in its
    zero-angle frame) of the cylinder's two mounting points.

    With child pitch ψ_c = ψ_p + κ·q, the signed angle between them is
    β_p - β_c - κ q; choosing β_c = β_p - κ·offset makes its magnitude
    (q - offset)/sign, the included angle of kinematics (eqs. 25, 28).
    """
    sign, offset = kin.angle_offset(mechanism, geometry)
    del sign  # the cosine law is even in the angle: only the offset matters
    bp = _parent_direction(mechanism, geometry)
    return bp, bp - _KAPPA[mechanism] * offset


# --- the builder -------------------------------------------------------------------
def _visual(g: mujoco.MjsGeom) -> None:
    g.contype = 0
    g.conaffinity = 0
    g.density = 0.0
    g.group = VISUAL_GROUP


def _collider(g: mujoco.MjsGeom, mass: float) -> None:
    g.contype = CHASSIS_CONTACT_BIT
    g.conaffinity = 0
    g.group = COLLISION_GROUP
    g.mass = mass


def _capsule(
    body: mujoco.MjsBody, name: str, p0: np.ndarray, p1: np.ndarray, radius: float, mass: float
) -> None:
    g = body.add_geom()
    g.name = name
    g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
    g.fromto = [*p0, *p1]
    g.size = [radius, 0.0, 0.0]
    g.rgba = list(_LEG_RGBA)
    if mass > 0:
        _collider(g, mass)
    else:
        _visual(g)


def _site(body: mujoco.MjsBody, name: str, pos: np.ndarray, size: float = 0.02) -> None:
    s = body.add_site()
    s.name = name
    s.pos = [float(v) for v in pos]
    s.size = [size, 0.0, 0.0]
    s.rgba = list(_SITE_RGBA)
    s.group = VISUAL_GROUP


def _add_wheel(
    spec: mujoco.MjSpec,
    parent: mujoco.MjsBody,
    name: str,
    pos: np.ndarray,
    a: Assumptions,
    tyre: str,
) -> None:
    body = parent.add_body()
    body.name = name
    body.pos = [float(v) for v in pos]
    j = body.add_joint()
    j.name = name
    j.type = mujoco.mjtJoint.mjJNT_HINGE
    j.axis = [0.0, 1.0, 0.0]  # +y: positive speed rolls the chassis forward (+x)
    axis_quat = _quat_axis((1.0, 0.0, 0.0), 0.5 * math.pi)  # local z (axis) -> y
    # the solid cylinder carries the wheel's mass and inertia (I_axle = m r^2 / 2)
    cyl = body.add_geom()
    cyl.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    cyl.size = [a.wheel_radius, 0.5 * a.wheel_width, 0.0]
    cyl.quat = axis_quat
    cyl.mass = a.wheel_mass
    cyl.rgba = list(_WHEEL_RGBA)
    if tyre == "cylinder":
        g = cyl
    else:
        cyl.name = f"{name}_visual"
        cyl.contype = cyl.conaffinity = 0
        cyl.group = VISUAL_GROUP
        g = body.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_ELLIPSOID
        g.size = [a.wheel_radius, a.wheel_radius, 0.5 * a.wheel_width]
        g.quat = axis_quat
        g.density = 0.0
        g.rgba = [0.1, 0.1, 0.1, 0.0]  # invisible: the cylinder is drawn
    g.name = name
    g.contype = WHEEL_CONTACT_BIT
    g.conaffinity = 0
    g.group = COLLISION_GROUP
    g.condim = 6
    g.priority = TYRE_PRIORITY  # the tyre's friction/solref win over the ground's
    g.friction = list(friction(a.tyre_friction, a))
    solref, solimp = tyre_contact(a)
    g.solref = list(solref)
    g.solimp = list(solimp)
    for k, ang in enumerate((0.0, 0.5 * math.pi)):  # two spokes show the rotation
        sp = body.add_geom()
        sp.name = f"{name}_spoke{k}"
        sp.type = mujoco.mjtGeom.mjGEOM_BOX
        sp.size = [0.9 * a.wheel_radius, 0.5 * a.wheel_width + 0.005, 0.02]
        sp.quat = _quat_axis((0.0, 1.0, 0.0), ang)
        sp.rgba = [0.8, 0.8, 0.8, 1.0]
        _visual(sp)
    _site(body, name, np.zeros(3), 0.03)
    touch = body.add_site()  # a sphere enclosing the tyre: its touch sensor sums the
    touch.name = f"touch_{name}"  # normal forces of every contact on the wheel
    touch.size = [1.05 * math.hypot(a.wheel_radius, 0.5 * a.wheel_width), 0.0, 0.0]
    touch.rgba = [0.0, 0.0, 0.0, 0.0]
    touch.group = VISUAL_GROUP + 1
    sensor = spec.add_sensor()
    sensor.name = f"touch_{name}"
    sensor.type = mujoco.mjtSensor.mjSENS_TOUCH
    sensor.objtype = mujoco.mjtObj.mjOBJ_SITE
    sensor.objname = touch.name
    act = spec.add_actuator()
    act.name = name.replace("wheel_", "drive_")
    act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    act.target = name
    act.set_to_velocity(kv=a.wheel_drive_gain)
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-a.wheel_torque_limit, a.wheel_torque_limit]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _hinge(body: mujoco.MjsBody, name: str, axis_sign: float, ref: float, mech: str, g: Geometry):
    j = body.add_joint()
    j.name = name
    j.type = mujoco.mjtJoint.mjJNT_HINGE
    j.axis = [0.0, axis_sign, 0.0]
    j.ref = ref
    j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    j.range = list(kin.angle_limits(mech, g))


def _add_cylinder(
    spec: mujoco.MjSpec,
    mech: str,
    side: str,
    parent: mujoco.MjsBody,
    parent_hinge_pos: np.ndarray,
    child: mujoco.MjsBody,
    child_hinge_pos: np.ndarray,
    g: Geometry,
) -> tuple[str, str]:
    """Sites on ``parent``/``child`` (positions given relative to the hinge, in each
    body's frame) and the tendon + motor named ``cyl_{mech}_{side}``."""
    p_len, c_len = _sides_parent_child(mech, g)
    bp, bc = cylinder_directions(mech, g)
    pname, cname = {"AC": ("A", "C"), "DF": ("D", "F"), "KL": ("K", "L")}[mech]
    sp, sc = f"{pname}_{side}", f"{cname}_{side}"
    _site(parent, sp, parent_hinge_pos + p_len * _dir(bp))
    _site(child, sc, child_hinge_pos + c_len * _dir(bc))
    name = f"cyl_{mech}_{side}"
    t = spec.add_tendon()
    t.name = name
    t.width = CYLINDER_WIDTH
    t.rgba = list(_CYL_RGBA)
    t.wrap_site(sp)
    t.wrap_site(sc)
    act = spec.add_actuator()
    act.name = name
    act.trntype = mujoco.mjtTrn.mjTRN_TENDON
    act.target = name
    act.set_to_motor()  # force = ctrl (N) along the cylinder, + extends
    act.gear = [1.0, 0, 0, 0, 0, 0]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    return sp, sc


def _sides_parent_child(mech: str, g: Geometry) -> tuple[float, float]:
    """(parent-side, child-side) triangle sides (m) for ``mech`` from kinematics."""
    p, q = kin.triangle_sides(mech, g)
    # triangle_sides: AC (L_AB frame, L_BC leg), DF (L_DE front leg, L_EF herringbone),
    # KL (L_IK frame, L_IL rear leg): always (parent, child).
    return p, q


def build_spec(
    terrain: Terrain | None = None,
    geometry: Geometry = GEOMETRY,
    assumptions: Assumptions = ASSUMPTIONS,
    *,
    tyre: str | None = None,
    timestep: float | None = None,
) -> mujoco.MjSpec:
    """The chassis (initial pose, wheels on the ground at z = 0) plus ``terrain``.

    ``terrain`` defaults to :class:`~swcf_env.terrain.FlatTerrain`; ``tyre`` is one
    of :data:`TYRE_SHAPES` (default :data:`DEFAULT_TYRE`); ``timestep`` (s) overrides
    ``assumptions.timestep``.  All lengths m, angles rad, masses kg.
    """
    tyre = DEFAULT_TYRE if tyre is None else tyre
    if tyre not in TYRE_SHAPES:
        raise ValueError(f"tyre must be one of {TYRE_SHAPES}, got {tyre!r}")
    if timestep is not None and not (math.isfinite(timestep) and timestep > 0.0):
        raise ValueError(f"timestep must be a positive finite time in s, got {timestep!r}")
    g, a = geometry, assumptions
    pose = kin.initial_pose(g)
    spec = mujoco.MjSpec()
    spec.modelname = "swcf_chassis"
    spec.compiler.degree = False
    spec.option.timestep = a.timestep if timestep is None else float(timestep)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -9.81]
    spec.option.cone = CONE
    spec.option.impratio = IMPRATIO
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.stat.extent = 3.0
    spec.stat.center = [0.0, 0.0, 0.5]

    sky = spec.add_texture()
    sky.name = "sky"
    sky.type = mujoco.mjtTexture.mjTEXTURE_SKYBOX
    sky.builtin = mujoco.mjtBuiltin.mjBUILTIN_GRADIENT
    sky.rgb1, sky.rgb2 = [0.6, 0.75, 0.9], [0.95, 0.95, 0.95]
    sky.width = sky.height = 256
    light = spec.worldbody.add_light()
    light.name = "sun"
    light.pos = [0.0, -3.0, 6.0]
    light.dir = [0.2, 0.4, -1.0]
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    light.castshadow = False
    light.diffuse = [0.6, 0.6, 0.6]

    (terrain if terrain is not None else FlatTerrain()).add_to_spec(spec)

    # --- frame ---------------------------------------------------------------
    frame = spec.worldbody.add_body()
    frame.name = FRAME_BODY
    frame.pos = [0.0, 0.0, stance_height(g, a)]
    fj = frame.add_freejoint()
    fj.name = ROOT_JOINT
    fx, fy, fz = a.frame_size
    box = frame.add_geom()
    box.name = f"{CHASSIS_GEOM_PREFIX}frame"
    box.type = mujoco.mjtGeom.mjGEOM_BOX
    box.size = [0.5 * fx, 0.5 * fy, 0.5 * fz]
    box.pos = [a.frame_center_x, 0.0, 0.0]
    box.rgba = list(_FRAME_RGBA)
    _collider(box, a.frame_mass)
    payload = frame.add_geom()
    payload.name = PAYLOAD_GEOM
    payload.type = mujoco.mjtGeom.mjGEOM_BOX
    payload.size = [0.5 * v for v in a.payload_size]
    payload.pos = [0.0, 0.0, 0.5 * (fz + a.payload_size[2])]  # x set by _place_payload
    payload.rgba = list(_PAYLOAD_RGBA)
    _collider(payload, a.payload_mass)
    _site(frame, BASE_SITE, np.zeros(3), 0.04)
    for cam_name, pos, target in (
        ("side", np.array([-0.3 * g.L1, -5.5, 0.2]), np.array([-0.3 * g.L1, 0.0, -0.45])),
        ("chase", np.array([-6.0, -2.0, 1.8]), np.array([0.0, 0.0, -0.5])),
    ):
        cam = frame.add_camera()
        cam.name = cam_name
        cam.pos = [float(v) for v in pos]
        cam.quat = _look_at_quat(pos, target)
        cam.mode = mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
        cam.fovy = 40.0

    gamma = kin.middle_arm_included_angle(g, a)
    bodies: dict[str, tuple] = {}
    for side in SIDES:
        s = 1.0 if side == "left" else -1.0
        # front-wheel leg, hinge at articulation 1/2, θ1 downward (axis +y)
        art1 = np.array([0.0, s * g.b1, 0.0])
        leg = frame.add_body()
        leg.name = f"front_leg_{side}"
        leg.pos = art1.tolist()
        leg.quat = _quat_axis((0.0, 1.0, 0.0), pose.theta1)
        _hinge(leg, f"front_leg_{side}", 1.0, pose.theta1, "AC", g)
        joint3 = np.array([g.a1, 0.0, 0.0])
        _capsule(
            leg,
            f"{CHASSIS_GEOM_PREFIX}front_leg_{side}",
            np.zeros(3),
            joint3,
            FRONT_LEG_RADIUS,
            a.front_leg_mass,
        )
        # herringbone, hinge at joint 3/4, θ3 up relative to the front leg (axis -y)
        hb = leg.add_body()
        hb.name = f"herringbone_{side}"
        hb.pos = joint3.tolist()
        hb.quat = _quat_axis((0.0, -1.0, 0.0), pose.theta3)
        _hinge(hb, f"herringbone_{side}", -1.0, pose.theta3, "DF", g)
        front_c = g.a3 * _dir(0.0)
        middle_c = kin.middle_arm_length(g, a) * _dir(-gamma)
        _capsule(
            hb,
            f"{CHASSIS_GEOM_PREFIX}herringbone_front_{side}",
            np.zeros(3),
            front_c,
            HERRINGBONE_RADIUS,
            0.5 * a.herringbone_mass,
        )
        _capsule(
            hb,
            f"{CHASSIS_GEOM_PREFIX}herringbone_middle_{side}",
            np.zeros(3),
            middle_c,
            HERRINGBONE_RADIUS,
            0.5 * a.herringbone_mass,
        )
        # rear-wheel leg, hinge at articulation 9/10, θ9 downward (axis +y)
        art9 = np.array([-g.L1, s * g.b3, 0.0])
        rl = frame.add_body()
        rl.name = f"rear_leg_{side}"
        rl.pos = art9.tolist()
        rl.quat = _quat_axis((0.0, 1.0, 0.0), pose.theta9)
        _hinge(rl, f"rear_leg_{side}", 1.0, pose.theta9, "KL", g)
        _capsule(
            rl,
            f"{CHASSIS_GEOM_PREFIX}rear_leg_{side}",
            np.zeros(3),
            g.a5 * _dir(0.0),
            REAR_LEG_RADIUS,
            a.rear_leg_mass,
        )

        bodies[side] = (leg, hb, rl, art1, joint3, art9, front_c, middle_c)
        # visual brackets from the link lines to the mounting points
        c_pos = kin.triangle_sides("AC", g)[1] * _dir(cylinder_directions("AC", g)[1])
        _capsule(leg, f"bracket_C_{side}", np.array([c_pos[0], 0, 0]), c_pos, 0.02, 0.0)
        d_pos = joint3 + kin.triangle_sides("DF", g)[0] * _dir(cylinder_directions("DF", g)[0])
        _capsule(leg, f"bracket_D_{side}", np.array([d_pos[0], 0, 0]), d_pos, 0.02, 0.0)
        f_pos = kin.triangle_sides("DF", g)[1] * _dir(cylinder_directions("DF", g)[1])
        _capsule(hb, f"bracket_F_{side}", np.zeros(3), f_pos, 0.025, 0.0)
        l_pos = kin.triangle_sides("KL", g)[1] * _dir(cylinder_directions("KL", g)[1])
        _capsule(rl, f"bracket_L_{side}", np.zeros(3), l_pos, 0.03, 0.0)

    # cylinders (sites relative to the hinge, in each body's own frame), then the
    # wheels: actuators 0-5 are the cylinders and 6-11 the drives, in the project orders
    for mech in ("AC", "DF", "KL"):
        for side in SIDES:
            leg, hb, rl, art1, joint3, art9, _, _ = bodies[side]
            parent, p_pos, child = {
                "AC": (frame, art1, leg),
                "DF": (leg, joint3, hb),
                "KL": (frame, art9, rl),
            }[mech]
            _add_cylinder(spec, mech, side, parent, p_pos, child, np.zeros(3), g)
    for kind in ("front", "middle", "rear"):
        for side in SIDES:
            leg, hb, rl, _, _, _, front_c, middle_c = bodies[side]
            parent, pos = {
                "front": (hb, front_c),
                "middle": (hb, middle_c),
                "rear": (rl, g.a5 * _dir(0.0)),
            }[kind]
            _add_wheel(spec, parent, f"wheel_{kind}_{side}", pos, a, tyre)
    _place_payload(spec, a)
    return spec


def _place_payload(spec: mujoco.MjSpec, a: Assumptions) -> None:
    """Move the payload along x so the chassis CoM (initial pose) is at ``chassis_com_x``.

    Compiles once with the payload at x = 0, reads the CoM of the frame's subtree, and
    shifts the payload by (target − CoM)·M/m_payload (the CoM moves linearly with it).
    """
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    frame_id = model.body(FRAME_BODY).id
    com_x = float(data.subtree_com[frame_id][0] - data.xpos[frame_id][0])
    total = float(model.body_subtreemass[frame_id])
    geom = spec.geom(PAYLOAD_GEOM)
    shift = (a.chassis_com_x - com_x) * total / a.payload_mass
    half = 0.5 * (a.frame_size[0] - a.payload_size[0])
    centre = a.frame_center_x
    x = float(np.clip(geom.pos[0] + shift, centre - half, centre + half))
    if abs(x - (geom.pos[0] + shift)) > 1e-9:
        raise ValueError(
            f"chassis_com_x={a.chassis_com_x} m needs the payload at x={geom.pos[0] + shift:.3f} "
            f"m, off the frame ([{centre - half:.3f}, {centre + half:.3f}] m)"
        )
    geom.pos = [x, geom.pos[1], geom.pos[2]]


DEFAULT_EXPLICIT_PAIRS = True
"""Whether models built without ``explicit_pairs=`` (the env's) list their collision
pairs explicitly (:func:`use_explicit_pairs`); the benchmark switches it off to measure
the broad phase."""
MAX_EXPLICIT_PAIRS = 64
"""Most geom pairs :func:`use_explicit_pairs` lists explicitly (the step terrain has 32,
flat ground 16; a forest's many obstacle geoms stay with the broad phase)."""


def _mixed_pair_params(g1: mujoco.MjsGeom, g2: mujoco.MjsGeom) -> dict | None:
    """Contact parameters MuJoCo's dynamic collision gives geoms ``g1``, ``g2`` where no
    mixing rule is involved: those of the higher ``priority``, or the common ones when
    both geoms have the same condim, friction, solref and solimp (margin and gap: the
    larger).  ``None`` otherwise — the mixing rules differ between MuJoCo versions
    (4.1 has friction-mixing modes and no ``solmix``), so such a pair stays dynamic."""
    if g1.priority != g2.priority:
        w = g1 if g1.priority > g2.priority else g2
    else:
        same = g1.condim == g2.condim and all(
            list(getattr(g1, k)) == list(getattr(g2, k)) for k in ("friction", "solref", "solimp")
        )
        if not same:
            return None
        w = g1
    fr = list(w.friction)
    return {
        "condim": w.condim,
        "friction": [fr[0], fr[0], fr[1], fr[2], fr[2]],
        "solref": list(w.solref),
        "solimp": list(w.solimp),
        "margin": max(g1.margin, g2.margin),
        "gap": max(g1.gap, g2.gap),
    }


def use_explicit_pairs(spec: mujoco.MjSpec, max_pairs: int = MAX_EXPLICIT_PAIRS) -> int:
    """Replace the dynamic (broad-phase) collision of ``spec`` by explicit ``<pair>``s when
    it has at most ``max_pairs`` candidate pairs; returns the number listed (0: unchanged).

    The pairs are the ones the broad phase would test — ``contype``/``conaffinity``
    bits match, different bodies, not parent and child unless one is the world — in
    its order (by body pair, then geom), with the parameters it would give them
    (:func:`_mixed_pair_params`; a pair that needs a mixing rule leaves the spec
    unchanged); every geom's ``contype``/``conaffinity`` is then 0.
    The contacts, and so the trajectory, are the same (tests/test_model.py compares
    them along an episode); ``mj_step`` saves the broad phase, ≈ 2–10 % of its time here
    (``raw_mj_step_per_s.broad_phase`` in benchmarks/results.md)."""
    m = spec.compile()
    geoms = list(spec.geoms)
    ids = [g.id for g in geoms]
    by_id = dict(zip(ids, geoms, strict=True))
    body, parent = m.geom_bodyid, m.body_parentid
    ct, ca = m.geom_contype, m.geom_conaffinity
    pairs = []
    for i in range(m.ngeom):
        for j in range(i + 1, m.ngeom):
            bi, bj = int(body[i]), int(body[j])
            if not (ct[i] & ca[j] or ct[j] & ca[i]) or bi == bj:
                continue
            if (parent[bi] == bj and bj != 0) or (parent[bj] == bi and bi != 0):
                continue
            pairs.append((min(bi, bj), max(bi, bj), i, j))
    if not pairs or len(pairs) > max_pairs:
        return 0
    pairs.sort()
    params = [_mixed_pair_params(by_id[i], by_id[j]) for _, _, i, j in pairs]
    if any(p is None for p in params):
        return 0
    for (_, _, i, j), values in zip(pairs, params, strict=True):
        g1, g2 = by_id[i], by_id[j]
        pair = spec.add_pair()
        pair.name = f"pair_{g1.name}_{g2.name}"
        pair.geomname1, pair.geomname2 = g1.name, g2.name
        for key, value in values.items():  # type: ignore[union-attr]
            setattr(pair, key, value)
    for g in geoms:
        g.contype = g.conaffinity = 0
    return len(pairs)


def build_model(
    terrain: Terrain | None = None,
    geometry: Geometry = GEOMETRY,
    assumptions: Assumptions = ASSUMPTIONS,
    *,
    tyre: str | None = None,
    timestep: float | None = None,
    explicit_pairs: bool | None = None,
) -> mujoco.MjModel:
    """Compiled :class:`mujoco.MjModel` of :func:`build_spec`; with ``explicit_pairs``
    (default :data:`DEFAULT_EXPLICIT_PAIRS`) the collision pairs are listed explicitly
    where there are few (:func:`use_explicit_pairs`: the same contacts, a cheaper
    ``mj_step``)."""
    spec = build_spec(terrain, geometry, assumptions, tyre=tyre, timestep=timestep)
    if DEFAULT_EXPLICIT_PAIRS if explicit_pairs is None else explicit_pairs:
        use_explicit_pairs(spec)
    return spec.compile()


def to_xml(
    terrain: Terrain | None = None,
    geometry: Geometry = GEOMETRY,
    assumptions: Assumptions = ASSUMPTIONS,
    *,
    tyre: str | None = None,
) -> str:
    """MJCF text of :func:`build_spec` (open with ``python -m mujoco.viewer --mjcf``)."""
    spec = build_spec(terrain, geometry, assumptions, tyre=tyre)
    spec.compile()
    return spec.to_xml()
