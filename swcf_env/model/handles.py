"""Name -> index handles of the generated chassis model, resolved once, plus helpers.

Orders (the project's):

* cylinders / leg joints: AC L, AC R, DF L, DF R, KL L, KL R
  (θ1 L, θ1 R, θ3 L, θ3 R, θ9 L, θ9 R);
* wheels / drives: front L, front R, middle L, middle R, rear L, rear R.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from swcf_env.kinematics import Pose, initial_pose
from swcf_env.model.builder import (
    BASE_SITE,
    CHASSIS_GEOM_PREFIX,
    CYLINDER_NAMES,
    DRIVE_NAMES,
    FRAME_BODY,
    LEG_JOINT_NAMES,
    ROOT_JOINT,
    WHEEL_NAMES,
)

IntArray = NDArray[np.int64]
_OBJ = mujoco.mjtObj


def _ids(model: mujoco.MjModel, obj: mujoco.mjtObj, names: tuple[str, ...]) -> IntArray:
    out = []
    for n in names:
        i = mujoco.mj_name2id(model, obj, n)
        if i < 0:
            raise ValueError(f"model has no {obj.name} named {n!r}")
        out.append(i)
    return np.asarray(out, dtype=np.int64)


@dataclass(init=False)
class ChassisHandles:
    """Index arrays into ``MjModel``/``MjData`` for the chassis: ``ChassisHandles(model)``."""

    leg_joint_ids: IntArray
    """(6,) leg hinge joint ids, cylinder order."""
    leg_qpos_adr: IntArray
    """(6,) ``qpos`` addresses of the leg hinges (values are the paper angles, rad)."""
    leg_dof_adr: IntArray
    """(6,) ``qvel`` addresses of the leg hinges."""
    cyl_tendon_ids: IntArray
    """(6,) cylinder tendon ids (``ten_length`` = cylinder length, m)."""
    cyl_actuator_ids: IntArray
    """(6,) cylinder force actuator ids (``ctrl`` = force, N, + extends)."""
    drive_actuator_ids: IntArray
    """(6,) wheel velocity actuator ids, wheel order (``ctrl`` = wheel speed, rad/s)."""
    wheel_joint_ids: IntArray
    """(6,) wheel hinge ids, wheel order."""
    wheel_qpos_adr: IntArray
    """(6,) wheel hinge ``qpos`` addresses."""
    wheel_dof_adr: IntArray
    """(6,) wheel hinge ``qvel`` addresses."""
    wheel_body_ids: IntArray
    """(6,) wheel body ids."""
    wheel_geom_ids: IntArray
    """(6,) wheel (tyre) collision geom ids."""
    wheel_site_ids: IntArray
    """Sites at the wheel centres, wheel order."""
    touch_sensor_adr: IntArray
    """(6,) wheel-centre site ids."""
    frame_body_id: int
    """Frame (free) body id."""
    root_joint_id: int
    """Free joint id."""
    root_qpos_adr: int
    """First ``qpos`` address of the free joint (x, y, z, qw, qx, qy, qz)."""
    root_dof_adr: int
    """First ``qvel`` address of the free joint (vx, vy, vz, wx, wy, wz)."""
    base_site_id: int
    """Site at the base origin (midpoint of articulations 1 and 2)."""
    terrain_geom_ids: IntArray
    """Ids of all terrain geoms (geoms of the world body)."""
    chassis_geom_ids: IntArray
    """Ids of the frame and leg collision geoms (frame-ground check)."""
    wheel_radius: float
    """Tyre radius read from the model, m."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.leg_joint_ids = _ids(model, _OBJ.mjOBJ_JOINT, LEG_JOINT_NAMES)
        self.leg_qpos_adr = model.jnt_qposadr[self.leg_joint_ids].astype(np.int64)
        self.leg_dof_adr = model.jnt_dofadr[self.leg_joint_ids].astype(np.int64)
        self.cyl_tendon_ids = _ids(model, _OBJ.mjOBJ_TENDON, CYLINDER_NAMES)
        self.cyl_actuator_ids = _ids(model, _OBJ.mjOBJ_ACTUATOR, CYLINDER_NAMES)
        self.drive_actuator_ids = _ids(model, _OBJ.mjOBJ_ACTUATOR, DRIVE_NAMES)
        self.wheel_joint_ids = _ids(model, _OBJ.mjOBJ_JOINT, WHEEL_NAMES)
        self.wheel_qpos_adr = model.jnt_qposadr[self.wheel_joint_ids].astype(np.int64)
        self.wheel_dof_adr = model.jnt_dofadr[self.wheel_joint_ids].astype(np.int64)
        self.wheel_body_ids = _ids(model, _OBJ.mjOBJ_BODY, WHEEL_NAMES)
        self.wheel_geom_ids = _ids(model, _OBJ.mjOBJ_GEOM, WHEEL_NAMES)
        self.wheel_site_ids = _ids(model, _OBJ.mjOBJ_SITE, WHEEL_NAMES)
        touch = _ids(model, _OBJ.mjOBJ_SENSOR, tuple(f"touch_{n}" for n in WHEEL_NAMES))
        self.touch_sensor_adr = model.sensor_adr[touch].astype(np.int64)
        self.frame_body_id = int(_ids(model, _OBJ.mjOBJ_BODY, (FRAME_BODY,))[0])
        self.root_joint_id = int(_ids(model, _OBJ.mjOBJ_JOINT, (ROOT_JOINT,))[0])
        self.root_qpos_adr = int(model.jnt_qposadr[self.root_joint_id])
        self.root_dof_adr = int(model.jnt_dofadr[self.root_joint_id])
        self.base_site_id = int(_ids(model, _OBJ.mjOBJ_SITE, (BASE_SITE,))[0])
        self.terrain_geom_ids = np.flatnonzero(model.geom_bodyid == 0).astype(np.int64)
        names = [mujoco.mj_id2name(model, _OBJ.mjOBJ_GEOM, i) or "" for i in range(model.ngeom)]
        self.chassis_geom_ids = np.asarray(
            [i for i, n in enumerate(names) if n.startswith(CHASSIS_GEOM_PREFIX)], dtype=np.int64
        )
        self.wheel_radius = float(model.geom_size[self.wheel_geom_ids[0], 0])
        self._geom_wheel = np.full(model.ngeom, -1, dtype=np.int64)
        self._geom_wheel[self.wheel_geom_ids] = np.arange(6)
        self._is_terrain = np.zeros(model.ngeom, dtype=bool)
        self._is_terrain[self.terrain_geom_ids] = True
        self._is_chassis = np.zeros(model.ngeom, dtype=bool)
        self._is_chassis[self.chassis_geom_ids] = True
        # (ngeom, ngeom) table: True where a geom pair is chassis–terrain, either order
        ch, te = self._is_chassis, self._is_terrain
        self._bad_pair = (ch[:, None] & te[None, :]) | (te[:, None] & ch[None, :])
        self._bad_rows = self._bad_pair.tolist()  # nested lists: per-contact lookups

    # ------------------------------------------------------------------ readers
    def cylinder_lengths(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """(6,) cylinder lengths (m), cylinder order."""
        return data.ten_length[self.cyl_tendon_ids].copy()

    def cylinder_velocities(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """(6,) cylinder extension rates (m/s), cylinder order."""
        return data.ten_velocity[self.cyl_tendon_ids].copy()

    def leg_angles(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """(6,) paper leg angles θ1 L/R, θ3 L/R, θ9 L/R (rad)."""
        return data.qpos[self.leg_qpos_adr].copy()

    def wheel_speeds(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """(6,) wheel angular speeds (rad/s, + rolls forward), wheel order."""
        return data.qvel[self.wheel_dof_adr].copy()

    def wheel_normal_forces(
        self, model: mujoco.MjModel, data: mujoco.MjData
    ) -> NDArray[np.float64]:
        """(6,) summed contact normal force on each wheel (N), wheel order."""
        out = np.zeros(6)
        f6 = np.zeros(6)
        for i in range(data.ncon):
            c = data.contact[i]
            w = self._geom_wheel[c.geom1]
            if w < 0:
                w = self._geom_wheel[c.geom2]
            if w < 0:
                continue
            mujoco.mj_contactForce(model, data, i, f6)
            out[w] += f6[0]
        return out

    def body_terrain_contact(
        self, model: mujoco.MjModel, data: mujoco.MjData, contacts: Any = None
    ) -> bool:
        """True if any frame/leg collision geom touches a terrain geom (wheels excluded);
        ``contacts``: ``data.contact`` if already at hand (it follows ``data.ncon``)."""
        del model
        bad = self._bad_rows  # a Python loop over the few contacts beats fancy indexing
        for a, b in (data.contact if contacts is None else contacts).geom.tolist():
            if bad[a][b]:
                return True
        return False

    # ------------------------------------------------------------------ writers
    def set_initial_pose(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        pose: Pose | None = None,
        *,
        x: float = 0.0,
        ground_height: float = 0.0,
    ) -> None:
        """Put the chassis in ``pose`` (both sides), level, at rest, base origin at
        world ``(x, 0)``, raised so the lowest wheel just touches ground at
        ``ground_height`` (m).  Wheel angles and velocities are zeroed; ends with
        ``mj_forward``."""
        p = pose if pose is not None else initial_pose()
        q = data.qpos
        r = self.root_qpos_adr
        q[r : r + 7] = [x, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        q[self.leg_qpos_adr] = [p.theta1, p.theta1, p.theta3, p.theta3, p.theta9, p.theta9]
        q[self.wheel_qpos_adr] = 0.0
        data.qvel[:] = 0.0
        if model.na:
            data.act[:] = 0.0
        mujoco.mj_kinematics(model, data)
        lowest = float(data.site_xpos[self.wheel_site_ids, 2].min())
        q[r + 2] = ground_height + self.wheel_radius - lowest
        mujoco.mj_forward(model, data)


_CACHE: dict[int, tuple[mujoco.MjModel, ChassisHandles]] = {}


def handles_for(model: mujoco.MjModel) -> ChassisHandles:
    """Cached :class:`ChassisHandles` of ``model`` (a few models are kept)."""
    hit = _CACHE.get(id(model))
    if hit is not None and hit[0] is model:
        return hit[1]
    if len(_CACHE) > 16:
        _CACHE.clear()
    h = ChassisHandles(model)
    _CACHE[id(model)] = (model, h)
    return h


def set_initial_pose(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    pose: Pose | None = None,
    *,
    x: float = 0.0,
    ground_height: float = 0.0,
) -> None:
    """Module-level form of :meth:`ChassisHandles.set_initial_pose` (default: the
    paper's initial pose, :func:`swcf_env.kinematics.initial_pose`)."""
    handles_for(model).set_initial_pose(model, data, pose, x=x, ground_height=ground_height)


def wheel_normal_forces(model: mujoco.MjModel, data: mujoco.MjData) -> NDArray[np.float64]:
    """(6,) contact normal force per wheel (N), wheel order (front L/R, middle L/R, rear L/R)."""
    return handles_for(model).wheel_normal_forces(model, data)


def cylinder_lengths(model: mujoco.MjModel, data: mujoco.MjData) -> NDArray[np.float64]:
    """(6,) cylinder lengths (m), cylinder order."""
    return handles_for(model).cylinder_lengths(data)


def cylinder_velocities(model: mujoco.MjModel, data: mujoco.MjData) -> NDArray[np.float64]:
    """(6,) cylinder extension rates (m/s), cylinder order."""
    return handles_for(model).cylinder_velocities(data)
