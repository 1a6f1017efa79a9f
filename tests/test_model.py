"""Tests of the generated MuJoCo chassis against the independent kinematics."""

from __future__ import annotations

import argparse

import mujoco
import numpy as np
import pytest

from swcf_env import kinematics as kin
from swcf_env.model import builder
from swcf_env.model.cli import run as cli_run
from swcf_env.model.handles import ChassisHandles, set_initial_pose, wheel_normal_forces
from swcf_env.params import ASSUMPTIONS, GEOMETRY, MECHANISMS
from swcf_env.terrain import ForestTerrain, StepTerrain

G, A = GEOMETRY, ASSUMPTIONS
LEG_OF = {"AC": (0, 1), "DF": (2, 3), "KL": (4, 5)}
# PD servo on the cylinder lengths used to hold the legs in these tests (N/m, N*s/m).
# Kd is bounded by explicit stability: the lightest cylinder mode (front leg against
# the DF cylinder, ~50 kg reflected) needs Kd*dt/m < 2.
KP, KD = 1.0e7, 2.0e4


@pytest.fixture(scope="module")
def flat():
    m = builder.build_model()
    return m, ChassisHandles(m)


def to_mujoco(p: np.ndarray) -> np.ndarray:
    """Paper base frame (X fwd, Y up, Z left) -> MuJoCo (x fwd, y left, z up)."""
    return np.array([p[0], p[2], p[1]])


def set_pose(m, d, h, t1, t3, t9):
    h.set_initial_pose(m, d, kin.Pose(t1, t3, t9))


def hold_step(m, d, h, lengths, drive=None):
    L = d.ten_length[h.cyl_tendon_ids]
    V = d.ten_velocity[h.cyl_tendon_ids]
    d.ctrl[h.cyl_actuator_ids] = KP * (lengths - L) - KD * V
    if drive is not None:
        d.ctrl[h.drive_actuator_ids] = drive
    mujoco.mj_step(m, d)


def total_mass() -> float:
    return (
        A.frame_mass
        + A.payload_mass
        + 2 * (A.front_leg_mass + A.herringbone_mass + A.rear_leg_mass)
        + 6 * (A.wheel_mass)
    )


# ------------------------------------------------------------------ geometry
@pytest.mark.parametrize("mech", MECHANISMS)
def test_tendon_length_equals_cosine_law(flat, mech):
    m, h = flat
    d = mujoco.MjData(m)
    lo, hi = kin.angle_limits(mech)
    pose0 = kin.initial_pose()
    errs = []
    for q in np.linspace(lo, hi, 20):
        angles = {"AC": pose0.theta1, "DF": pose0.theta3, "KL": pose0.theta9}
        angles[mech] = q
        set_pose(m, d, h, angles["AC"], angles["DF"], angles["KL"])
        ref = float(kin.angle_to_cylinder(mech, q))
        for k in LEG_OF[mech]:
            errs.append(abs(d.ten_length[h.cyl_tendon_ids[k]] - ref))
    assert max(errs) < 1e-4, f"{mech}: max |tendon - cosine law| = {max(errs) * 1e3:.4f} mm"


def test_stroke_ends_and_joint_ranges(flat):
    m, h = flat
    for mech in MECHANISMS:
        lo, hi = kin.angle_limits(mech)
        for k in LEG_OF[mech]:
            np.testing.assert_allclose(m.jnt_range[h.leg_joint_ids[k]], [lo, hi], atol=1e-12)
            assert m.jnt_limited[h.leg_joint_ids[k]]


def test_qpos0_is_the_paper_initial_pose(flat):
    m, h = flat
    p = kin.initial_pose()
    np.testing.assert_allclose(
        m.qpos0[h.leg_qpos_adr], [p.theta1] * 2 + [p.theta3] * 2 + [p.theta9] * 2, atol=1e-12
    )


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_wheel_sites_match_forward_kinematics(flat, seed):
    m, h = flat
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)
    t1, t3, t9 = (rng.uniform(*kin.angle_limits(x)) for x in MECHANISMS)
    set_pose(m, d, h, t1, t3, t9)
    base = d.site_xpos[h.base_site_id]
    refs = []
    for side in ("left", "right"):
        refs.append(("front", side, kin.front_wheel_center(t1, t3, side)))
        refs.append(("middle", side, kin.middle_wheel_center(t1, t3, side)))
        refs.append(("rear", side, kin.rear_wheel_center(t9, side)))
    for kind, side, p in refs:
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"wheel_{kind}_{side}")
        err = np.abs(d.site_xpos[sid] - base - to_mujoco(p)).max()
        assert err < 1e-4, f"wheel_{kind}_{side}: {err * 1e3:.4f} mm"


def test_left_right_mirror(flat):
    m, h = flat
    d = mujoco.MjData(m)
    set_pose(m, d, h, 0.7, 0.2, 2.4)
    n_pairs = 0
    for i in range(m.nsite):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, i)
        if name and name.endswith("_left"):
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name[: -len("left")] + "right")
            pl, pr = d.site_xpos[i], d.site_xpos[j]
            np.testing.assert_allclose(pl * [1, -1, 1], pr, atol=1e-12, err_msg=name)
            n_pairs += 1
    assert (
        n_pairs == 12
    )  # per side: 3 wheel centres, 3 touch spheres, mounting points A, C, D, F, K, L
    np.testing.assert_allclose(m.body_mass.sum(), total_mass(), rtol=1e-12)


def test_cylinder_force_acts_along_cylinder(flat):
    """Generalised force from F on a cylinder = F * dL/dθ (kinematics' lever arm)."""
    m, h = flat
    d = mujoco.MjData(m)
    set_pose(m, d, h, 0.8, 0.1, 2.3)
    force = 1000.0
    for k, mech in enumerate(("AC", "AC", "DF", "DF", "KL", "KL")):
        d.ctrl[:] = 0.0
        d.ctrl[h.cyl_actuator_ids[k]] = force
        mujoco.mj_forward(m, d)
        assert d.actuator_force[h.cyl_actuator_ids[k]] == pytest.approx(force)
        length = d.ten_length[h.cyl_tendon_ids[k]]
        expected = force / float(kin.cylinder_lever_arm(mech, length))
        got = d.qfrc_actuator[h.leg_dof_adr[k]]
        assert got == pytest.approx(expected, rel=1e-6), mech
        others = np.delete(d.qfrc_actuator[h.leg_dof_adr], k)
        np.testing.assert_allclose(others, 0.0, atol=1e-9)


# ------------------------------------------------------------------ dynamics
def settle(m, h, seconds=1.5, drive=0.0):
    d = mujoco.MjData(m)
    set_initial_pose(m, d)
    lengths = h.cylinder_lengths(d)
    for _ in range(round(seconds / m.opt.timestep)):
        hold_step(m, d, h, lengths, drive)
    return d, lengths


def test_settles_on_flat_ground(flat):
    m, h = flat
    d, _ = settle(m, h)
    p = kin.initial_pose()
    depth = -float(kin.front_wheel_center(p.theta1, p.theta3)[1])
    stance = depth + A.wheel_radius
    base_z = d.site_xpos[h.base_site_id, 2]
    sag = stance - base_z
    # MuJoCo's impedance sag (docs/assumptions.md, tyre_contact_impedance): (1 − d)/d · g/k
    # with k = K/(M/6), ≈ 0.5 mm; rigid contacts give 0, real tyres' W/K ≈ 4.4 mm
    d_imp = A.tyre_contact_impedance
    expected = (1 - d_imp) / d_imp * 9.81 / (A.tyre_vertical_stiffness / (total_mass() / 6))
    assert abs(sag - expected) < 0.05e-3, f"sag {sag * 1e3:.3f} mm vs {expected * 1e3:.3f} mm"
    fn = wheel_normal_forces(m, d)
    assert np.all(fn > 0.1 * fn.mean()), fn
    # the compliant tyres (ζ ≈ 0.35) under held legs: at rest, the weight carried
    assert fn.sum() == pytest.approx(total_mass() * 9.81, rel=1e-3)
    np.testing.assert_allclose(fn[0::2], fn[1::2], rtol=1e-3)  # left = right
    assert np.abs(d.qvel).max() < 1e-4  # m/s, rad/s (pyramidal cones: 0.016)
    assert not h.body_terrain_contact(m, d)


def test_body_terrain_contact_detects_frame_on_ground(flat):
    m, h = flat
    d = mujoco.MjData(m)
    set_initial_pose(m, d)
    d.qpos[h.root_qpos_adr + 2] = 0.1  # frame box (half height 0.15) into the ground
    mujoco.mj_forward(m, d)
    assert h.body_terrain_contact(m, d)


def test_drive_speed(flat):
    m, h = flat
    d, lengths = settle(m, h, 0.3)
    for _ in range(1500):
        hold_step(m, d, h, lengths, A.wheel_speed)
    x0, t0 = d.qpos[h.root_qpos_adr], d.time
    for _ in range(1000):
        hold_step(m, d, h, lengths, A.wheel_speed)
    v = (d.qpos[h.root_qpos_adr] - x0) / (d.time - t0)
    assert v == pytest.approx(A.wheel_speed * A.wheel_radius, rel=0.05)
    assert all(w.number == 0 for w in d.warning)


@pytest.mark.parametrize("c_rr", [0.025, 0.05])
def test_rolling_resistance_deceleration(c_rr):
    """Passive roll-out (drives off, legs held): a = c_rr g M / (M + Σ I_w / r²)."""
    a_ = A.replace(rolling_resistance=c_rr)
    m = builder.build_model(assumptions=a_)
    h = ChassisHandles(m)
    m.actuator_gainprm[h.drive_actuator_ids, 0] = 0.0  # drives off: free wheels
    m.actuator_biasprm[h.drive_actuator_ids, 2] = 0.0
    d, lengths = settle(m, h, 0.5)
    v0 = 1.0
    d.qvel[h.root_dof_adr] = v0
    d.qvel[h.wheel_dof_adr] = v0 / A.wheel_radius
    for _ in range(200):
        hold_step(m, d, h, lengths)
    ts, vs = [], []
    for _ in range(1000):
        hold_step(m, d, h, lengths)
        ts.append(d.time)
        vs.append(d.qvel[h.root_dof_adr])
    decel = -np.polyfit(ts, vs, 1)[0]
    big_m = total_mass()
    inertia = 0.5 * A.wheel_mass * A.wheel_radius**2  # solid cylinder about its axle
    ref = c_rr * 9.81 * big_m / (big_m + 6 * inertia / A.wheel_radius**2)
    assert decel == pytest.approx(ref, rel=0.10), f"measured {decel:.4f}, expected {ref:.4f}"


@pytest.mark.parametrize(
    "terrain",
    [None, StepTerrain(0.3), ForestTerrain.generate(np.random.default_rng(5))],
    ids=["flat", "step", "forest"],
)
def test_no_warnings_after_two_seconds(terrain):
    m = builder.build_model(terrain)
    h = ChassisHandles(m)
    d, _ = settle(m, h, 2.0, drive=A.wheel_speed)
    assert all(w.number == 0 for w in d.warning), [w.number for w in d.warning]
    assert np.all(np.isfinite(d.qpos))


def test_ellipsoid_tyre_option_rolls_at_the_same_speed():
    m = builder.build_model(tyre="ellipsoid")
    h = ChassisHandles(m)
    d, _ = settle(m, h, 1.5, drive=A.wheel_speed)
    assert d.qvel[h.root_dof_adr] == pytest.approx(A.wheel_speed * A.wheel_radius, rel=0.05)
    with pytest.raises(ValueError, match="tyre"):
        builder.build_model(tyre="square")


def test_handles_orders(flat):
    m, h = flat
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in h.cyl_actuator_ids]
    assert names == list(builder.CYLINDER_NAMES)
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TENDON, i) for i in h.cyl_tendon_ids] == [
        "cyl_AC_left",
        "cyl_AC_right",
        "cyl_DF_left",
        "cyl_DF_right",
        "cyl_KL_left",
        "cyl_KL_right",
    ]
    drives = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in h.drive_actuator_ids]
    assert drives == [
        f"drive_{k}_{s}" for k in ("front", "middle", "rear") for s in ("left", "right")
    ]
    np.testing.assert_allclose(m.actuator_forcerange[h.drive_actuator_ids], [[-1500, 1500]] * 6)
    assert h.wheel_radius == A.wheel_radius


# ------------------------------------------------------------------ CLI / rendering
def test_cli_writes_loadable_xml(tmp_path):
    out = tmp_path / "chassis.xml"
    ns = argparse.Namespace(
        xml=str(out), image=None, obstacle_height_mm=300.0, terrain="step", seed=0,
        camera="side", width=64, height=48,
    )  # fmt: skip
    assert cli_run(ns) == 0
    m2 = mujoco.MjModel.from_xml_path(str(out))
    m1 = builder.build_model(StepTerrain(0.3))
    assert (m2.nq, m2.ntendon, m2.nu, m2.ngeom) == (m1.nq, m1.ntendon, m1.nu, m1.ngeom)
    d = mujoco.MjData(m2)
    mujoco.mj_forward(m2, d)
    lengths = kin.initial_pose().cylinder_lengths()
    ref = [lengths[k] for k in ("AC", "AC", "DF", "DF", "KL", "KL")]
    np.testing.assert_allclose(d.ten_length[:6], ref, atol=1e-5)  # MJCF prints ~7 digits


def test_render_side_view(tmp_path):
    from swcf_env.render import gl_available, render_image

    if not gl_available():
        pytest.skip("no OpenGL backend (egl/osmesa) available for offscreen rendering")
    m = builder.build_model(StepTerrain(0.3))
    d = mujoco.MjData(m)
    set_initial_pose(m, d)
    img = render_image(m, d, "side", 160, 120)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert img.std() > 10.0  # not a blank frame
    ns = argparse.Namespace(
        xml=None, image=str(tmp_path / "x.png"), obstacle_height_mm=0.0, terrain="step",
        seed=0, camera="chase", width=80, height=60,
    )  # fmt: skip
    assert cli_run(ns) == 0 and (tmp_path / "x.png").stat().st_size > 0


def test_chassis_com_sits_where_assumed_near_the_middle_axle(flat):
    """The payload placement puts the CoM at ``chassis_com_x``: just ahead of the middle
    wheels in the travel pose, behind them once the herringbone has lifted the front
    wheels 0.35 m (stage 1 stands on the middle and rear wheels), and ahead of the
    rearmost reach of the middle wheels (what ``Assumptions.chassis_com_x`` says)."""
    from swcf_env import kinematics as kin

    m, _ = flat
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    fid = m.body("frame").id
    com_x = d.subtree_com[fid][0] - d.site_xpos[m.site("base").id][0]
    assert com_x == pytest.approx(A.chassis_com_x, abs=1e-6)
    depth = kin.initial_depth()
    pose = kin.initial_pose()
    x_travel = kin.middle_wheel_center(pose.theta1, pose.theta3)[0]
    assert x_travel < com_x < x_travel + 0.05
    t1, t3, _ = kin.herringbone_angles(depth - 0.35, depth)
    assert com_x < kin.middle_wheel_center(t1, t3)[0] - 0.1
    lo1, hi1 = kin.angle_limits("AC")
    lo3, hi3 = kin.angle_limits("DF")
    rearmost = min(
        kin.middle_wheel_center(a, b)[0]
        for a in np.linspace(lo1, hi1, 9)
        for b in np.linspace(lo3, hi3, 9)
    )
    assert rearmost < com_x


def _contacts(d: mujoco.MjData) -> dict[str, np.ndarray]:
    c = d.contact
    keys = ("geom", "dim", "dist", "pos", "frame", "friction", "solref", "solimp", "mu")
    return {k: np.array(getattr(c, k)) for k in keys}


def test_explicit_pairs_give_the_broad_phase_contacts(monkeypatch):
    """The env's model lists its collision pairs explicitly (no broad phase); driving
    into the 300 mm step under random cylinder commands for 1.6 s, it has the broad-phase
    model's contacts — same geoms in the same order, same parameters — and the same
    trajectory, substep block by substep block."""
    from swcf_env import physics as phys

    terrain = StepTerrain(obstacle_height=0.3)
    fast = phys.ChassisPhysics(terrain, frame_skip=20, backend="python")
    monkeypatch.setattr(
        phys, "build_model", lambda *a, **k: builder.build_model(*a, explicit_pairs=False, **k)
    )
    broad = phys.ChassisPhysics(terrain, frame_skip=20, backend="python")
    assert fast.model.npair > 0 and not fast.model.geom_contype.any()
    assert broad.model.npair == 0 and broad.model.geom_contype.any()
    rng = np.random.default_rng(5)
    for p in (fast, broad):
        p.reset(settle_s=0.05)
    seen_step = False
    for _ in range(80):
        target = np.clip(fast.target_angle + rng.uniform(-0.05, 0.05, 6), fast.angle_min,
                         fast.angle_max)  # fmt: skip
        for p in (fast, broad):
            p.target_angle[:] = target
            p.wheel_speed_cmd[:] = 6.0
            p.advance(20, "stroke")
        assert fast.data.ncon == broad.data.ncon
        a, b = _contacts(fast.data), _contacts(broad.data)
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        np.testing.assert_array_equal(fast.data.qpos, broad.data.qpos)
        seen_step = seen_step or bool(np.any(a["geom"] == fast.handles.terrain_geom_ids[1]))
    assert seen_step  # the wheels reached the step: its face/top contacts were compared


def test_explicit_pairs_only_for_few_candidates():
    """Flat ground and the step get explicit pairs; a forest's many obstacles keep the
    broad phase (more than MAX_EXPLICIT_PAIRS candidates)."""
    flat = builder.build_model()
    forest = builder.build_model(ForestTerrain.generate(np.random.default_rng(0)))
    assert 0 < flat.npair <= builder.MAX_EXPLICIT_PAIRS
    assert forest.npair == 0 and forest.geom_contype.any()
