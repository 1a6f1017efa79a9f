"""Every parameter of the chassis in one place, in SI units.

Two kinds of values live here and are kept apart:

* :class:`Geometry` and :class:`HydraulicParams` hold what the paper prints
  (Gao, Zeng, Kan 2023, "Design of a Six-Swing-Arm Wheel-Legged Chassis for
  Forestry ...", Croat. J. For. Eng. 44(1)).  Each field names its source.
* :class:`Assumptions` holds what the paper leaves open (wheel radius, masses,
  supply pressure, ...).  Every field there is listed with its reason in
  ``docs/assumptions.md`` (generated from the field docstrings by
  ``swcf docs``), and no other module may hard-code such a value.

Lengths are metres, angles radians, masses kilograms, pressures pascals.
Degrees and millimetres appear only in the paper-value tables used for the
reproduction report (``PAPER_PRINTED``), which are *never* read by the
physics.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

MM = 1e-3
DEG = math.pi / 180.0

MECHANISMS: tuple[str, ...] = ("AC", "DF", "KL")
"""The three cylinder mechanisms: AC = THFW&M (front-wheel leg on the frame),
DF = THRW&M (herringbone leg on the front-wheel leg), KL = TRW&M (rear-wheel
leg on the frame)."""

CYLINDER_MECHANISMS: tuple[str, ...] = ("AC", "AC", "DF", "DF", "KL", "KL")
"""The project's cylinder order (every array of six cylinders): AC left, AC right, DF left,
DF right, KL left, KL right — the mechanism of each."""


@dataclass(frozen=True)
class Geometry:
    """Paper geometry, SI units (m, rad). Defaults are the paper's values."""

    # --- cylinder triangles, §2.1.2 eq. (1) ---------------------------------
    L_AB: float = 267.42 * MM
    """Frame-side arm of triangle ABC (B = articulation 1/2), m. §2.1.2."""
    L_BC: float = 348.5 * MM
    """Leg-side arm of triangle ABC, m. §2.1.2."""
    L_DE: float = 295.3 * MM
    """Front-leg-side arm of triangle DEF (E = joint 3/4), m. §2.1.2."""
    L_EF: float = 217.48 * MM
    """Herringbone-side arm of triangle DEF, m. §2.1.2."""
    L_IL: float = 321.25 * MM
    """Leg-side arm of triangle KIL (I = articulation 9/10), m. §2.1.2."""
    L_IK: float = 644.21 * MM
    """Frame-side arm of triangle KIL, m. §2.1.2."""

    # --- mounting angles, §2.4.1 eq. (25) and §2.4.2 eq. (28) ---------------
    mount_A: float = 22.5 * DEG
    """Installation angle of point A, rad. §2.4.1, eq. (25)."""
    mount_C: float = 9.9 * DEG
    """Installation angle of point C, rad. §2.4.1, eq. (25)."""
    mount_D: float = 11.7 * DEG
    """Installation angle of point D, rad. §2.4.1, eq. (25)."""
    mount_F: float = 130.93 * DEG
    """Installation angle of point F, rad. §2.4.1, eq. (25)."""
    mount_K: float = 9.16 * DEG
    """Installation angle of point K, rad. §2.4.2, eq. (28)."""
    mount_L: float = 10.76 * DEG
    """Installation angle of point L, rad. §2.4.2, eq. (28)."""

    # --- stroke ranges (cylinder length between mounting points) -----------
    AC_min: float = 250.0 * MM
    """Shortest cylinder AC, m. §2.4.1 (AC_min = 250 mm)."""
    AC_max: float = 350.0 * MM
    """Longest cylinder AC, m. §2.4.1 (AC_max = 350 mm)."""
    DF_min: float = 175.0 * MM
    """Shortest cylinder DF, m. §2.4.1 (DF_min = 175 mm)."""
    DF_max: float = 250.0 * MM
    """Longest cylinder DF, m. §2.4.1 (DF_max = 250 mm)."""
    KL_min: float = 350.0 * MM
    """Shortest cylinder KL (the paper also writes KJ), m. §2.4.2."""
    KL_max: float = 550.0 * MM
    """Longest cylinder KL, m. §2.4.2."""

    # --- link lengths and offsets, §2.2.1 and Table 1 -----------------------
    a1: float = 457.0 * MM
    """Front-wheel leg length (articulation 1 to joint 3), m. §2.2.1 (a1 = a2)."""
    a3: float = 530.0 * MM
    """Herringbone front arm (joint 3 to wheel centre 5), m. §2.2.1 (a3 = a4)."""
    a5: float = 977.0 * MM
    """Rear-wheel leg length (articulation 9 to wheel centre 11), m. §2.2.1 (a5 = a6)."""
    b1: float = 238.0 * MM
    """Lateral offset of articulations 1/2 from the base origin, m. §2.2.1 (b1 = b2)."""
    b3: float = 315.0 * MM
    """Lateral offset of articulations 9/10 from the base origin, m. §2.2.1 (b3 = b4)."""
    L1: float = 759.0 * MM
    """Longitudinal distance base origin to articulations 9/10, m. §2.2.1, Table 1.
    We place the rear articulation *behind* the base origin (x = -L1); see
    ``docs/paper-reproduction.md`` for why."""

    # --- initial pose, §2.4.1 ----------------------------------------------
    theta1_init: float = 55.0 * DEG
    """Initial front-leg angle θ1, rad. §2.4.1."""
    theta3_init: float = 2.95 * DEG
    """Initial herringbone angle θ3, rad. §2.4.1."""
    base_height: float = 792.4 * MM
    """Initial depth of the wheel centres below the base origin, m. §2.3.1, eq. (19)."""

    def stroke_range(self, mechanism: str) -> tuple[float, float]:
        """Return ``(min_m, max_m)`` cylinder length of ``mechanism``."""
        check_mechanism(mechanism)
        return getattr(self, f"{mechanism}_min"), getattr(self, f"{mechanism}_max")


@dataclass(frozen=True)
class HydraulicParams:
    """Control-system parameters of Table 2 (SI), plus the leg gains k1..k3.

    Per-mechanism values are dicts keyed by ``"AC"``, ``"DF"``, ``"KL"``.
    """

    armature_mass: float = 0.5
    """Armature mass m, kg. Table 2."""
    K_I: float = 192.5
    """Electromagnetic force conversion factor K_I, N/A. Table 2."""
    K_y: float = 570.0
    """Displacement-force conversion factor K_y, N/m. Table 2."""
    K_s: float = 1.0e4
    """Armature assembly spring stiffness K_s, N/m. Table 2."""
    R: float = 30.0
    """Electromagnet internal resistance R, Ω. Table 2."""
    L: float = 6.6e-2
    """Electromagnet inductance L, H. Table 2."""
    xi_m: float = 0.69
    """Proportional-valve (electromagnet) damping ratio ξm, 1. Table 2."""
    K_q: float = 2.4
    """Valve flow gain K_q, m²/s (flow per spool metre). Table 2."""
    K_ce: float = 4.5e-12
    """Total flow-pressure coefficient K_ce, m³/(s·Pa). Table 2."""
    beta_e: float = 7.0e8
    """Effective bulk modulus βe, Pa. Table 2."""
    load_mass: dict[str, float] = field(
        default_factory=lambda: {"AC": 80.0, "DF": 65.0, "KL": 150.0}
    )
    """Piston-plus-load mass m1..m3, kg. Table 2."""
    A_p: dict[str, float] = field(
        default_factory=lambda: {"AC": 3.75e-3, "DF": 8.0e-4, "KL": 5.1e-3}
    )
    """Load-flow equivalent piston area A_p1..A_p3, m². Table 2."""
    V_t: dict[str, float] = field(
        default_factory=lambda: {"AC": 6.0e-4, "DF": 7.5e-4, "KL": 9.0e-4}
    )
    """Total cylinder volume V_t1..V_t3, m³. Table 2."""
    leg_gain: dict[str, float] = field(default_factory=lambda: {"AC": 4.50, "DF": 3.77, "KL": 4.77})
    """Leg gains k1..k3 (θ per piston displacement), rad/m. Eqs. (40)-(42)."""
    target_gain_margin_db: dict[str, float] = field(
        default_factory=lambda: {"AC": 10.0, "DF": 6.22, "KL": 10.0}
    )
    """Gain margins the amplifier gains Ke1..Ke3 are chosen for, dB. §3.2."""
    pid_gains: dict[str, tuple[float, float, float]] = field(
        default_factory=lambda: {
            "AC": (12.45, 0.0072, 0.0024),
            "DF": (10.39, 0.0102, 0.0034),
            "KL": (8.43, 0.0108, 0.0036),
        }
    )
    """PID gains (Kp, Ki, Kd) per mechanism. Table 3 (units: see hydraulics docs)."""


@dataclass(frozen=True)
class Assumptions:
    """Values the paper does not give. Each is argued in ``docs/assumptions.md``."""

    wheel_radius: float = 0.40
    """Wheel radius, m. Forestry chassis of this class run 0.7–1.0 m tyres; 0.8 m lets a
    wheel roll onto a 300 mm edge once lifted ~0.15 m (edge contact well below the axle).
    Kept (issue #15): the steps of the task, 300 and 411.1 mm, are 0.75 and 1.03 wheel
    radii; with the traction below, the wheels alone climb up to 230 mm (0.58 r,
    ``task.wheels_only_limit_mm``)."""
    wheel_width: float = 0.20
    """Wheel (tyre) width, m."""
    middle_wheel_fraction: float = 0.5
    """Where the middle wheel sits between the front (0) and rear (1) wheel centres in the
    initial pose: midway, the usual evenly spaced six-wheel layout. The herringbone's rear
    arm (length and angle, not given by the paper) is derived from it."""
    middle_arm_length: float = 0.0
    """Herringbone rear arm (joint 3 to middle wheel centre), m; 0 = derived from
    ``middle_wheel_fraction`` (see :func:`swcf_env.kinematics.middle_arm_length`)."""
    middle_arm_angle: float = 0.0
    """Included angle between the herringbone's front and rear arms, rad.
    0 means: derived so the middle wheel touches flat ground in the initial pose
    (see :func:`swcf_env.kinematics.middle_arm_included_angle`)."""
    frame_mass: float = 250.0
    """Frame structure (front + rear frame), kg; uniform box of ``frame_size``."""
    payload_mass: float = 350.0
    """Engine, hydraulic power unit and tank, a box on the frame, kg. Its position along
    the frame is *derived* (see ``chassis_com_x``), not assumed."""
    payload_size: tuple[float, float, float] = (0.6, 0.28, 0.25)
    """Payload box full size (length, width, height), m."""
    chassis_com_x: float = -0.33
    """Where the whole chassis's centre of mass sits in the initial pose, m along x from the
    base origin (the front articulations). The payload is placed to put it there. Reason: 4
    cm ahead of the middle axle (middle wheels at −0.371 m in the travel pose, midway
    between front and rear), the balance of a six-wheeler with its engine and tank over the
    middle axle. Stage 1 was meant to stand on the middle and rear wheels: lifting the front
    wheels swings the middle wheels forward (to about −0.1 m), so the CoM ends behind them,
    but only as the lift goes on; until then the chassis pitches on its middle wheels with
    the rear wheels off the ground (``python -m benchmarks.force_peaks``, docs/model.md); in
    the rear stage the middle wheels are back near −0.34 … −0.40 m, just behind the CoM, so
    the rear wheels carry little load while they climb the step face. Evidence: ``python -m
    benchmarks.com_sweep`` (the PID with the default crossing sequence, 5 seeds with 0.01
    rad reset noise) crosses 300 mm at every value from −0.55 to −0.30 m but 411.1 mm only
    from −0.40 m forward (−0.55 m, our first choice: 0 of 5; −0.45: 1 of 5; −0.40 … −0.30: 5
    of 5, pitch swing 25°); −0.33 m keeps 7 cm from that edge. (That sweep ran on the
    earlier rigid-tyre, 1.2 m/s physics; with issue #15's physics −0.20 m tipped the chassis
    forward onto the step face in the front stage, seed 0.)"""
    front_leg_mass: float = 40.0
    """Front-wheel leg, kg (each)."""
    herringbone_mass: float = 50.0
    """Herringbone leg, kg (each)."""
    rear_leg_mass: float = 60.0
    """Rear-wheel leg, kg (each)."""
    wheel_mass: float = 30.0
    """Wheel with hub motor, kg (each)."""
    frame_size: tuple[float, float, float] = (2.4, 0.30, 0.30)
    """Frame box full size (length, width, height), m: from behind the rear cylinders'
    frame mounts K (x ≈ −1.40 m) to an engine bay ahead of the front articulations."""
    frame_center_x: float = -0.25
    """x of the frame box centre from the base origin, m (box spans −1.45 … +0.95 m)."""
    wheel_speed: float = 1.25
    """Wheel angular speed, rad/s: 0.5 m/s on the 0.4 m wheel, an obstacle-negotiation
    crawl.  The paper's "vehicle speed 3 r/s" cannot be what its own timeline drove: read
    as rad/s it is 1.2 m/s (rev/s: 7.5 m/s), but Fig. 13's stages start 3 s apart, about
    one wheel spacing (0.96 m) each, i.e. ≈ 0.3–0.4 m/s.  At 1.2 m/s the chassis's
    momentum carried the wheels up the step face and constant leg poses crossed
    (issue #15); at 0.5 m/s the stages start 2.5 / 2.5 / 3.4 s apart (paper pace:
    ``task.timeline_paper_pace.*``) and the 11 s episode keeps ≈ 3 s of slack."""
    wheel_torque_limit: float = 1500.0
    """Drive torque limit per wheel, N·m."""
    tyre_friction: float = 0.6
    """Sliding (traction) coefficient tyre–forest floor, 1. Forestry tyres on forest soil
    reach net traction ratios of about 0.4–0.7 (Saarilahti 2002, ECOWOOD deliverable D2,
    "Soil interaction model"); 0.6 for firm, moist soil.  The other wheels' ground
    traction is what pushes a wheel up a step face, so this bounds the wheels-only
    climbing height (was 0.9, dry soil: constant poses then crossed 300 mm)."""
    tyre_vertical_stiffness: float = 4.0e5
    """Radial (vertical) stiffness of one tyre, N/m. Measured agricultural/forestry tyres of
    0.7–1.2 m diameter run about 200–800 kN/m at field inflation (Lines & Murphy 1991,
    "The stiffness of agricultural tractor tyres", J. Terramechanics 28(1):49–64); 400 kN/m
    is the middle of that range for a 0.8 m × 0.2 m tyre carrying ≈ 1.8 kN. Made the
    contact's dynamic stiffness through MuJoCo's direct ``solref`` (see
    :func:`swcf_env.contact.tyre_contact`)."""
    tyre_vertical_damping: float = 6.0e3
    """Radial damping of one tyre, N·s/m (ζ ≈ 0.35 on the static wheel load). Measured
    tractor tyres: about 1–4 kN·s/m rolling, rising towards standstill (Lines & Murphy
    1991, "The radial damping of agricultural tractor tyres", J. Terramechanics
    28(2-3):229–241); 6 kN·s/m, the slow-rolling end.  MuJoCo applies one solref to the
    contact's normal and friction directions; with pyramidal cones (the earlier choice)
    the chassis rang at rest at this damping and came to rest only at the critical
    17 kN·s/m, where a constant leg pose (AC/DF/KL +0.6/−0.6/−0.6) climbed 300 mm on
    seed 0; with the elliptic cones now used it comes to rest at 6 kN·s/m
    (tests/test_fast_path.py).  The wheels-only limit moves with this value (issue #15)."""
    tyre_contact_impedance: float = 0.9
    """MuJoCo contact impedance d (solimp dmin = dmax), 1. The direct solref gives the
    dynamic stiffness and damping above at the static wheel load; d sets only the static
    sag, (1 − d)/d · g/k ≈ 0.5 mm, so the chassis stands ≈ 4 mm higher than on real
    tyres (sag W/K ≈ 4.4 mm)."""
    step_friction: float = 0.7
    """Sliding friction tyre–step block, 1: the step stands for a wet rock ledge or a
    log's bark, which rubber grips at about 0.5–0.8 (wet, rough surfaces; dry rough rock
    0.8–1.0).  On the step top it lets the wheels already up pull the rest of the chassis
    over; at the edge it lets a wheel placed high on the edge by the legs climb.  With the
    elliptic friction cones (exact μ) 1.0 let a constant leg pose's wheels climb 300 mm on
    traction (4 of 5 seeds; issue #15: the legs must be needed); at 0.7 no constant pose
    crosses (of the 300 null episodes on seeds 0–4, one untrained-network episode crosses
    300 mm under MuJoCo 4.2.0, none under 4.1.0; tests/test_null_baselines.py) while the
    PID sequence crosses 300 mm on every
    seed and 411.1 mm on 14 of seeds 0–19 with MuJoCo 4.1.0 and 18 with 4.2.0 (a last-bit
    matter at the limit step: docs/reliability.md, "What changes across machines")."""
    rolling_resistance: float = 0.025
    """Rolling-resistance coefficient (paper §4.2, §6), 1 (force per normal force)."""
    supply_pressure: float = 16.0e6
    """Hydraulic supply pressure P_s, Pa. Common mobile-hydraulics value."""
    return_pressure: float = 0.0
    """Tank pressure, Pa."""
    spool_limit: float = 1.0e-3
    """Spool stroke limit |x_v|, m (1 mm, a typical small proportional valve)."""
    voltage_limit: float = 10.0
    """Valve command saturation |u|, V (±10 V industrial standard)."""
    current_limit: float = 0.8
    """Coil current saturation |i|, A."""
    leakage_coefficient: float = 0.0
    """Extra internal leakage C_tp beyond K_ce, m³/(s·Pa). K_ce already includes it."""
    cylinder_friction: float = 200.0
    """Coulomb seal friction per cylinder, N."""
    timestep: float = 1.0e-3
    """MuJoCo physics timestep, s."""
    control_period: float = 0.02
    """Agent/PID control period, s (50 Hz)."""
    episode_duration: float = 11.0
    """Episode length, s (paper §4.2: 'simulation time is 11 s')."""
    reset_angle_noise: float = 0.01
    """Default reset noise on each leg angle, rad (uniform ±): ±0.6°, about ±2 mm of
    cylinder stroke, the levelling/sensor tolerance of a hydraulic leg at rest."""
    reset_position_noise: float = 0.05
    """Default reset noise on where the chassis starts, m (uniform ±): the step's
    distance is not known to better than a wheel's footprint."""
    obstacle_distance: float = 1.4
    """Distance from the front wheel's contact point to the step face at reset, m: the
    front stage starts after ≈ 0.7 s of approach at 0.5 m/s (the paper-pace scenario,
    2.25 m, starts it near the paper's 2.5 s and ends the crossing by its 10 s)."""
    pid_derivative_filter_n: float = 10.0
    """Derivative-filter ratio N of the PID, 1: D term Kd*s/(Tf*s+1), Tf = Kd/(Kp*N).
    N = 10 is the textbook choice; Table 3's Kd/Kp (< 0.5 ms) makes the filter, and the
    D term itself, negligible below 100 Hz (see docs/hydraulics.md)."""
    cylinder_friction_velocity: float = 0.01
    """Velocity scale of the regularised Coulomb seal friction, m/s:
    F_f = cylinder_friction * clip(v / scale, -1, 1). 10 mm/s keeps the friction slope
    (200 N / 0.01 m/s = 2e4 N*s/m) explicit-stable at dt = 1 ms for piston masses > 10 kg."""

    wheel_drive_gain: float = 5000.0
    """Velocity-servo gain kv of each wheel drive, N*m*s/rad: torque = kv*(w_cmd - w),
    clipped to +-wheel_torque_limit. A stalled wheel (blocked by the step) then gets the
    full 1500 N*m at 0.3 rad/s error, as a hub motor gives its stall torque (at kv =
    1000 and 1.25 rad/s it got 1250 N*m); rolling resistance (~14 N*m per wheel) costs
    < 0.3 % of the speed. Integrated implicitly (implicitfast), so it is stable at
    dt = 1 ms although kv*dt/I = 2.1 on the wheel's 2.4 kg*m^2 axle inertia (explicit
    Euler needs < 2)."""

    def replace(self, **changes: object) -> Assumptions:
        """Return a copy with ``changes``; unknown names raise ``TypeError``."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise TypeError(f"unknown assumption(s) {unknown}; allowed: {sorted(names)}")
        return dataclasses.replace(self, **changes)


def check_mechanism(mechanism: str) -> str:
    """Return ``mechanism`` if it is one of :data:`MECHANISMS`, else raise ``ValueError``."""
    if mechanism not in MECHANISMS:
        raise ValueError(f"mechanism must be one of {MECHANISMS}, got {mechanism!r}")
    return mechanism


GEOMETRY = Geometry()
HYDRAULICS = HydraulicParams()
ASSUMPTIONS = Assumptions()

# Values the paper prints as *results* (never read by the physics; the
# reproduction report compares our computed values against them).
PAPER_PRINTED: dict[str, float] = {
    "cos_ABC_at_AC_max": 0.38,
    "cos_ABC_at_AC_min": 0.70,
    "theta1_deg_at_AC_max": 55.1,
    "theta1_deg_at_AC_min": 33.0,
    "theta3_deg_at_DF_max": 18.53,
    "theta3_deg_at_DF_min": -0.5,
    "KIL_deg_at_KL_max": 58.67,
    "KIL_deg_at_KL_min": 16.2,
    "theta9_deg_at_KL_max": 119.73,
    "theta9_deg_at_KL_min": 162.2,
    "p_y1max_mm": -381.3,
    "front_max_crossing_height_mm": 411.1,
    "p_y2max_mm": -334.5,
    "rear_max_crossing_height_mm": 457.9,
    "ik_300mm_theta1_deg": 36.58,
    "ik_300mm_theta3_deg": 12.05,
    "initial_depth_mm": 792.4,
    # task results (ADAMS/Simulink, §5-6, Figs. 13-17)
    "pid_com_fluctuation_mm": 50.0,
    "conventional_com_fluctuation_mm": 80.0,
    "pid_response_time_s": 0.11,
    "conventional_response_time_s": 0.25,
    "pid_swing_x_deg": 2.0,
    "conventional_swing_x_deg": 9.0,
    "pid_swing_z_deg": 2.0,
    "conventional_swing_z_deg": 5.0,
    "pid_411_swing_x_deg": 3.0,
    "pid_411_swing_z_deg": 2.0,
    "timeline_front_s": 2.5,
    "timeline_middle_s": 5.5,
    "timeline_rear_s": 8.5,
    "timeline_done_s": 10.0,
    # §6: the push rod at its stroke end, and the frame's deflection meanwhile
    "limit_window_start_s": 5.5,
    "limit_window_end_s": 7.5,
    "limit_window_swing_x_deg": 1.5,
    "limit_window_swing_z_deg": 0.6,
}
