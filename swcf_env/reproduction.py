"""The paper-reproduction report: every number the paper prints beside ours.

Rows come from each layer (geometry here; hydraulics and the task add theirs
through :func:`all_rows`).  ``swcf paper`` prints the table, ``swcf paper
--json`` the JSON, and ``swcf docs`` regenerates ``docs/paper-reproduction.md``.
Every ``ours`` value is computed; the printed values come from
:data:`swcf_env.params.PAPER_PRINTED` (and the layers' own printed tables).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable

import mujoco
import numpy as np

from swcf_env import kinematics as kin
from swcf_env.params import ASSUMPTIONS, GEOMETRY, PAPER_PRINTED, Geometry
from swcf_env.report_rows import Row

P = PAPER_PRINTED


def _deg(x: float) -> float:
    return float(np.degrees(x))


def geometry_rows(geometry: Geometry = GEOMETRY) -> list[Row]:
    """Rows for §2: stroke-end angles, initial pose, maximum crossing heights, IK."""
    g = geometry
    rows: list[Row] = []
    ac_lo, ac_hi = g.stroke_range("AC")
    df_lo, df_hi = g.stroke_range("DF")
    kl_lo, kl_hi = g.stroke_range("KL")

    def cos_abc(length: float) -> float:
        return float(np.cos(kin.included_angle("AC", length, g)))

    rows.append(
        Row(
            "cos_ABC_at_AC_max",
            "cos∠ABC at AC = 350 mm (eq. 1)",
            P["cos_ABC_at_AC_max"],
            cos_abc(ac_hi),
            "1",
            "paper rounds to 2 digits",
        )
    )
    rows.append(
        Row(
            "cos_ABC_at_AC_min",
            "cos∠ABC at AC = 250 mm (eq. 1)",
            P["cos_ABC_at_AC_min"],
            cos_abc(ac_lo),
            "1",
            "paper rounds to 2 digits",
        )
    )
    rows.append(
        Row(
            "theta1_deg_at_AC_max",
            "θ1 at AC = 350 mm (eqs. 1, 25)",
            P["theta1_deg_at_AC_max"],
            _deg(kin.cylinder_to_angle("AC", ac_hi, g)),
            "deg",
            "agrees to the paper's rounding",
        )
    )
    rows.append(
        Row(
            "theta1_deg_at_AC_min",
            "θ1 at AC = 250 mm (eqs. 1, 25)",
            P["theta1_deg_at_AC_min"],
            _deg(kin.cylinder_to_angle("AC", ac_lo, g)),
            "deg",
            "agrees to the paper's rounding",
        )
    )
    rows.append(
        Row(
            "theta3_deg_at_DF_max",
            "θ3 at DF = 250 mm (eqs. 1, 25)",
            P["theta3_deg_at_DF_max"],
            _deg(kin.cylinder_to_angle("DF", df_hi, g)),
            "deg",
            "agrees",
        )
    )
    t3min = _deg(kin.cylinder_to_angle("DF", df_lo, g))
    rows.append(
        Row(
            "theta3_deg_at_DF_min",
            "θ3 at DF = 175 mm (eqs. 1, 25)",
            P["theta3_deg_at_DF_min"],
            t3min,
            "deg",
            "printed value does not follow from eqs. 1 and 25 with the printed lengths; "
            "DF would have to be "
            f"{1e3 * float(kin.angle_to_cylinder('DF', np.radians(-0.5), g, clip=True)):.1f}"
            " mm for θ3 = −0.5°; we use the equations",
        )
    )
    kil_hi = _deg(kin.included_angle("KL", kl_hi, g))
    kil_lo = _deg(kin.included_angle("KL", kl_lo, g))
    rows.append(
        Row(
            "KIL_deg_at_KL_max",
            "∠KIL at KL = 550 mm (eq. 1)",
            P["KIL_deg_at_KL_max"],
            kil_hi,
            "deg",
            "printed angle is 0.08° off the cosine law with the printed L_IK, L_IL",
        )
    )
    rows.append(
        Row(
            "KIL_deg_at_KL_min",
            "∠KIL at KL = 350 mm (eq. 1)",
            P["KIL_deg_at_KL_min"],
            kil_lo,
            "deg",
            "printed angle is 0.85° off the cosine law with the printed L_IK, L_IL",
        )
    )
    rows.append(
        Row(
            "theta9_deg_at_KL_max",
            "θ9 at KL = 550 mm (eq. 28)",
            P["theta9_deg_at_KL_max"],
            _deg(kin.cylinder_to_angle("KL", kl_hi, g)),
            "deg",
            "follows the ∠KIL difference above (eq. 28 itself agrees)",
        )
    )
    rows.append(
        Row(
            "theta9_deg_at_KL_min",
            "θ9 at KL = 350 mm (eq. 28)",
            P["theta9_deg_at_KL_min"],
            _deg(kin.cylinder_to_angle("KL", kl_lo, g)),
            "deg",
            "follows the ∠KIL difference above (eq. 28 itself agrees)",
        )
    )

    pose = kin.initial_pose(g)
    lengths = pose.cylinder_lengths(g)
    front0 = kin.front_wheel_center(pose.theta1, pose.theta3, geometry=g)
    rows.append(
        Row(
            "initial_depth_mm",
            "wheel-centre depth at θ1 = 55°, θ3 = 2.95° (eq. 5)",
            P["initial_depth_mm"],
            -1e3 * float(front0[1]),
            "mm",
            "the printed 792.4 mm is eq. 5 rounded up by 0.1 mm",
        )
    )
    rows.append(
        Row(
            "initial_AC_mm",
            "initial AC length implied by θ1 = 55°",
            None,
            1e3 * lengths["AC"],
            "mm",
            "paper prints none; 0.8 mm short of the stroke end",
        )
    )
    rows.append(
        Row(
            "initial_DF_mm",
            "initial DF length implied by θ3 = 2.95°",
            None,
            1e3 * lengths["DF"],
            "mm",
            "paper prints none",
        )
    )
    rows.append(
        Row(
            "initial_theta9_deg",
            "initial θ9 (rear wheel at the same depth)",
            None,
            _deg(pose.theta9),
            "deg",
            "paper prints none; from eq. 24 with depth 792.3 mm",
        )
    )
    rows.append(
        Row(
            "initial_KL_mm",
            "initial KL length implied by that θ9",
            None,
            1e3 * lengths["KL"],
            "mm",
            "paper prints none",
        )
    )

    py1, yf = kin.front_max_crossing_height(g)
    rows.append(
        Row(
            "p_y1max_mm",
            "p_y1max, θ1 min and θ3 max (eq. 26)",
            P["p_y1max_mm"],
            1e3 * py1,
            "mm",
            "agrees",
        )
    )
    rows.append(
        Row(
            "front_max_crossing_height_mm",
            "front maximum crossing height (eq. 27)",
            P["front_max_crossing_height_mm"],
            1e3 * yf,
            "mm",
            "agrees",
        )
    )
    py2, yr = kin.rear_max_crossing_height(g)
    theta9_for_printed = _deg(np.pi - np.arcsin(-P["p_y2max_mm"] * 1e-3 / g.a5))
    rows.append(
        Row(
            "p_y2max_mm",
            "p_y2max = −a5 sin θ9 at θ9 max (eq. 29)",
            P["p_y2max_mm"],
            1e3 * py2,
            "mm",
            "printed value does not follow from eq. 29 with the paper's own θ9 = 162.2° "
            f"({-1e3 * g.a5 * np.sin(np.radians(P['theta9_deg_at_KL_min'])):.1f} mm); "
            f"it needs θ9 = "
            f"{theta9_for_printed:.2f}°; we use the equations",
        )
    )
    rows.append(
        Row(
            "rear_max_crossing_height_mm",
            "rear maximum crossing height (eq. 30)",
            P["rear_max_crossing_height_mm"],
            1e3 * yr,
            "mm",
            "follows p_y2max above",
        )
    )

    ac0, df0 = lengths["AC"], lengths["DF"]
    stroke_used = df_hi - df0  # equal cylinder speeds: DF reaches its end after this stroke
    lift_equal_speed = 1e3 * float(
        kin.front_lift(
            kin.cylinder_to_angle("AC", ac0 - stroke_used, g),
            kin.cylinder_to_angle("DF", df_hi, g),
            g,
        )
    )
    rows.append(
        Row(
            "ik_equal_cylinder_speed_lift_mm",
            "front lift when DF reaches its end with AC and DF at equal speeds",
            None,
            lift_equal_speed,
            "mm",
            "paper prints none; shows that reading cannot reach 300 mm with DF alone at its end",
        )
    )
    t1, t3 = kin.front_ik(0.300, g)
    lift_paper = 1e3 * float(
        kin.front_lift(
            np.radians(P["ik_300mm_theta1_deg"]), np.radians(P["ik_300mm_theta3_deg"]), g
        )
    )
    rows.append(
        Row(
            "ik_300mm_theta1_deg",
            "θ1 lifting the front wheel 300 mm (eq. 19)",
            P["ik_300mm_theta1_deg"],
            _deg(t1),
            "deg",
            "one height, two angles: the paper's 'optimal solution' criterion is not "
            "stated; its pair lifts the wheel "
            f"{lift_paper:.1f} mm by our eq. 19, so it lies on our solution curve; we "
            "pick the equal-rate point",
        )
    )
    rows.append(
        Row(
            "ik_300mm_theta3_deg",
            "θ3 lifting the front wheel 300 mm (eq. 19)",
            P["ik_300mm_theta3_deg"],
            _deg(t3),
            "deg",
            "see θ1 row",
        )
    )
    rows.append(
        Row(
            "ik_300mm_lift_of_paper_pair_mm",
            "lift of the paper's (36.58°, 12.05°) by eq. 5",
            300.0,
            lift_paper,
            "mm",
            "agrees: the printed pair solves eq. 19 once its sign typos are fixed",
        )
    )
    for h_mm, key in ((300.0, "pid_swing_z_deg"), (411.1, "pid_411_swing_z_deg")):
        rows.append(
            Row(
                f"least_pitch_{h_mm:g}mm_deg",
                f"least frame pitch with the middle wheels on a {h_mm:g} mm step "
                "(paper: PID frame swing about Z)",
                P[key],
                _deg(kin.least_pitch_middle_on_step(h_mm * 1e-3, geometry)),
                "deg",
                "the paper's swing cannot hold with its link lengths (and our middle-arm "
                "assumption): the middle wheels reach the step top, the rear wheels still "
                "below, only with the frame pitched at least this far "
                "(kinematics.least_pitch_middle_on_step)",
            )
        )
    rows += middle_arm_sensitivity_rows(geometry)
    return rows


MIDDLE_FRACTIONS: tuple[float, ...] = (0.30, 0.40, 0.50, 0.60)
"""Middle-wheel positions (fraction of the front-to-rear wheel distance) of the
sensitivity rows."""


def middle_arm_sensitivity_rows(geometry: Geometry = GEOMETRY) -> list[Row]:
    """Least pitch (deg) at 300 and 411.1 mm against the assumed middle-wheel position
    (``middle_wheel_fraction``, 30–60 %): how much of the pitch is our middle-arm
    assumption, and how much the paper's link lengths (41-point joint grids)."""
    rows = []
    for frac in MIDDLE_FRACTIONS:
        a = ASSUMPTIONS.replace(middle_wheel_fraction=frac)
        for h_mm in (300.0, 411.1):
            pitch = kin.least_pitch_middle_on_step(h_mm * 1e-3, geometry, a, grid=41)
            rows.append(
                Row(
                    f"least_pitch_{h_mm:g}mm_middle_{100 * frac:g}pct_deg",
                    f"least pitch, {h_mm:g} mm step, middle wheel at {100 * frac:g} % front→rear",
                    None,
                    _deg(pitch),
                    "deg",
                    "assumed 50 %; nearer the front wheels the herringbone lifts the middle "
                    "wheels with less pitch, but even at 30 % it stays above the paper's 2°",
                )
            )
    return rows


ROW_SOURCES: list[Callable[[], Iterable[Row]]] = [geometry_rows]
"""Row producers, in report order.  Later layers append theirs (see :func:`all_rows`)."""


def all_rows(extra: Iterable[Callable[[], Iterable[Row]]] = ()) -> list[Row]:
    """Every row of the report, from every layer that is installed, plus ``extra``
    sources (higher layers, e.g. the task rows that run the reference policies)."""
    rows: list[Row] = []
    sources = list(ROW_SOURCES)
    try:
        from swcf_env.hydraulics.report import hydraulics_rows
    except ImportError:  # hydraulics layer not present
        hydraulics_rows = None
    if hydraulics_rows is not None:
        sources.append(hydraulics_rows)
        from swcf_env.rig import rig_rows
        from swcf_env.servo_id import loop_rows

        sources += [rig_rows, loop_rows]
    sources.extend(extra)
    for source in sources:
        rows.extend(source())
    return rows


def rows_to_json(rows: Iterable[Row]) -> str:
    """JSON object keyed by row key; each value has at least ``paper`` and ``ours``.
    ``"hydraulic_rig"`` and ``"hydraulic_rig_2ms"`` hold the rig's figures per mechanism
    (:func:`swcf_env.rig.rig_figures`) when the rig rows are in ``rows``."""
    rows = list(rows)
    out: dict[str, object] = {r.key: r.as_dict() for r in rows}
    if any(r.key.startswith("rig.") for r in rows):
        from swcf_env.rig import default_rig_figures

        out["hydraulic_rig"] = default_rig_figures(None)
        out["hydraulic_rig_2ms"] = default_rig_figures(0.002)
    return json.dumps(out, indent=2, ensure_ascii=False)


def _fmt(x: float | None) -> str:
    """A report cell: up to 4 decimals below 10, 2 from 10 on (decided on the rounded
    value, so that 10 − 1e-15 and 10 + 1e-15 print alike), 4 significant digits outside
    [1e-3, 1e6)."""
    if x is None:
        return "—"
    ax = abs(x)
    if ax != 0 and (ax < 1e-3 or ax >= 1e6):
        return f"{x:.4g}"
    return f"{x:.4f}".rstrip("0").rstrip(".") if round(ax, 4) < 10 else f"{x:.2f}"


def rows_to_markdown(rows: Iterable[Row]) -> str:
    """One markdown table per section."""
    out: list[str] = []
    section = None
    for r in rows:
        if r.section != section:
            section = r.section
            out += [
                "",
                f"### {section.capitalize()}",
                "",
                "| key | quantity | paper | ours | difference | unit | note |",
                "|---|---|---|---|---|---|---|",
            ]
        out.append(
            f"| `{r.key}` | {r.quantity} | {_fmt(r.paper)} | {_fmt(r.ours)} | "
            f"{_fmt(r.difference)} | {r.unit} | {r.note} |"
        )
    return "\n".join(out).lstrip("\n") + "\n"


def disagreements(rows: list[Row]) -> str:
    """The numbered list of disagreements, every number taken from ``rows``."""
    v = {r.key: r for r in rows}

    def o(key: str, fmt: str = ".2f") -> str:
        return format(v[key].ours, fmt)

    def p(key: str, fmt: str = ".2f") -> str:
        return format(v[key].paper, fmt)

    g = GEOMETRY
    py_paper_theta = -1e3 * g.a5 * np.sin(np.radians(P["theta9_deg_at_KL_min"]))
    eq19_arg = (g.base_height - 0.3 + g.a1 * np.sin(np.radians(P["ik_300mm_theta1_deg"]))) / g.a3
    return f"""\
## Disagreements with the paper's own equations, and our choices

1. **θ3 at DF = 175 mm.** Eqs. 1 and 25 with the printed L_DE, L_EF and mounting angles
   give {o("theta3_deg_at_DF_min")}°, not the printed {p("theta3_deg_at_DF_min")}°. The upper
   end ({o("theta3_deg_at_DF_max")}° vs {p("theta3_deg_at_DF_max")}°) agrees, so the equations
   and lengths are right and the printed lower end is not. We use the equations.
2. **∠KIL and θ9 at the KL stroke ends.** The cosine law with the printed L_IK, L_IL gives
   ∠KIL = {o("KIL_deg_at_KL_max")}° and {o("KIL_deg_at_KL_min")}°, not
   {p("KIL_deg_at_KL_max")}° and {p("KIL_deg_at_KL_min")}°; eq. 28 itself is applied
   consistently by the paper. We use the cosine law.
3. **p_y2max and the rear maximum crossing height (eqs. 29–30).** −a5 sin θ9 with the
   paper's own θ9 = {P["theta9_deg_at_KL_min"]}° is {py_paper_theta:.1f} mm, not
   {p("p_y2max_mm", ".1f")} mm; with our θ9 = {o("theta9_deg_at_KL_min")}° it is
   {o("p_y2max_mm", ".1f")} mm, so the rear leg alone lifts its wheel
   {o("rear_max_crossing_height_mm", ".1f")} mm, not {p("rear_max_crossing_height_mm", ".1f")} mm.
4. **Sign typos in eq. 19 (third line) and eq. 24.** Eq. 19 prints
   θ3 = arcsin((792.4 − Y_F + a1 sin θ1)/a3) + θ1, whose argument is {eq19_arg:.3f} (> 1) at
   the paper's own 300 mm solution; solving eq. 5 gives
   θ3 = θ1 − arcsin((792.4 − Y_F − a1 sin θ1)/a3), which the paper's pair satisfies
   (it lifts the wheel {o("ik_300mm_lift_of_paper_pair_mm")} mm). Eq. 24's θ10 = −arcsin(...)
   is likewise the branch θ10 = 180° − arcsin((792.4 − Y_F)/a6) inside the leg's range.
5. **Where the rear articulation is.** Table 1 and eqs. 9–10 put articulation 9/10 at
   x = +L1, eqs. 22–24 at −L1. With +L1 and θ9 in [{o("theta9_deg_at_KL_max")}°,
   {o("theta9_deg_at_KL_min")}°] the "rear" wheel would stand between the front articulation
   and the front wheel; with −L1 it trails backward-down as Fig. 3 shows. We use x = −L1
   (DH joint 9 with a = −L1).
6. **The front-leg IK criterion.** "AC and DF moving at the same speed" does not reproduce
   the printed ({p("ik_300mm_theta1_deg")}°, {p("ik_300mm_theta3_deg")}°): at equal cylinder
   speeds DF reaches its stroke end when the wheel has risen only
   {o("ik_equal_cylinder_speed_lift_mm", ".1f")} mm; equal angle rates give
   ({o("ik_300mm_theta1_deg")}°, {o("ik_300mm_theta3_deg")}°). We use equal angle rates
   towards the crossing corner (θ1 min, θ3 max), documented in `kinematics.front_ik`.
7. **The initial depth.** Eq. 5 at θ1 = 55°, θ3 = 2.95° gives {o("initial_depth_mm")} mm; the
   paper prints {p("initial_depth_mm", ".1f")} mm. We use the computed depth as the reference of
   Y_F (eq. 19) so that a zero crossing height is the initial pose; the paper's 411.1 mm
   (eq. 27) subtracts the rounded 792.4 mm and rounded stroke-end angles.
"""


def markdown_report(rows: list[Row] | None = None) -> str:
    """The whole of ``docs/paper-reproduction.md``."""
    rows = all_rows() if rows is None else rows
    head = (
        "# Paper reproduction report\n\n"
        "Generated by `swcf docs` (do not edit by hand). Every *ours* value is computed by\n"
        "`swcf_env` from the paper's inputs; *paper* is the value the paper prints.\n"
        f"The simulated rows (`task.*`) come from MuJoCo {mujoco.__version__}; other MuJoCo\n"
        'versions give slightly different contact-rich crossings (README, "Our crossings").\n\n'
    )
    return head + rows_to_markdown(rows) + "\n" + disagreements(rows)


def text_table(rows: Iterable[Row]) -> str:
    """A plain-text table for the terminal."""
    rows = list(rows)
    header = ("key", "paper", "ours", "diff", "unit")
    data = [(r.key, _fmt(r.paper), _fmt(r.ours), _fmt(r.difference), r.unit) for r in rows]
    widths = [max(len(h), *(len(d[i]) for d in data)) for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    section = None
    for r, d in zip(rows, data, strict=True):
        if r.section != section:
            section = r.section
            lines.append(f"[{section}]")
        lines.append("  ".join(c.ljust(w) for c, w in zip(d, widths, strict=True)))
        if r.note and r.difference is not None and abs(r.difference) > 0:
            lines.append("    ↳ " + r.note)
    return "\n".join(lines)
