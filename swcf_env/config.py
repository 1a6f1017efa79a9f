"""The env's keywords: one table of what each accepts, and the frozen config built from it.

:data:`KEYWORDS` is the single place a keyword's type and range are written;
:func:`make_config` checks every keyword against it and returns an :class:`EnvConfig`.
Numbers accept Python and numpy scalars (``np.float32(0.3)``, ``np.int64(10)``) and are
stored as Python ``float``/``int``; bools are not numbers here. A wrong type raises
``TypeError``, a value out of range ``ValueError``, both naming the keyword and its range.
SI units (m, s, rad, N).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from swcf_env.params import ASSUMPTIONS
from swcf_env.physics import MAX_TIMESTEP, MIN_TIMESTEP
from swcf_env.task import MAX_REWARD_WEIGHT, RewardWeights
from swcf_env.terrain import MAX_OBSTACLE_HEIGHT

TERRAINS = ("step", "forest")
ACTION_MODES = ("stroke", "valve")
DRIVE_MODES = ("constant", "action")
RENDER_MODES = ("human", "rgb_array", "depth_array")
DR_KEYS = ("friction", "mass", "supply_pressure", "bulk_modulus")
"""Keys of ``domain_randomization`` (relative spreads in [0, 1))."""
MAX_FRAME_SKIP = 1000
"""Most physics substeps per control step."""
MAX_CONTROL_PERIOD = 1.0
"""Longest control period ``frame_skip × physics_timestep``, s."""


@dataclass(frozen=True)
class Keyword:
    """One validated keyword: ``kind`` is ``"real"``, ``"int"``, ``"bool"``, ``"choice"``,
    ``"str"``, ``"mapping"`` or ``"any"`` (checked by its owner); numbers lie in
    ``[lo, hi]`` (``lo_open``/``hi_open``: excluded); ``none``: ``None`` allowed;
    ``terrain``: the only terrain it applies to (else ``None``)."""

    kind: str
    default: Any
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[Any, ...] = ()
    none: bool = False
    unit: str = ""
    terrain: str | None = None

    def range_text(self) -> str:
        """The allowed values, as error messages state them."""
        if self.kind == "choice":
            return f"one of {self.choices}"
        if self.kind in ("real", "int"):
            lb = "(" if self.lo_open else "["
            rb = ")" if self.hi_open else "]"
            unit = f" {self.unit}" if self.unit else ""
            what = "an int" if self.kind == "int" else "a finite number"
            return f"{what} in {lb}{self.lo}, {self.hi}{rb}{unit}"
        return {"bool": "a bool", "str": "a str", "mapping": "a dict"}.get(self.kind, "")


_W = RewardWeights()
KEYWORDS: dict[str, Keyword] = {
    "terrain": Keyword("choice", "step", choices=TERRAINS),
    "obstacle_height": Keyword("real", 0.30, 0.0, MAX_OBSTACLE_HEIGHT, unit="m", terrain="step"),
    "obstacle_distance": Keyword(
        "real", ASSUMPTIONS.obstacle_distance, 0.0, 100.0, lo_open=True, unit="m", terrain="step"
    ),
    "course_length": Keyword("real", 2.0, 1.0, 100.0, unit="m", terrain="forest"),
    "action_mode": Keyword("choice", "stroke", choices=ACTION_MODES),
    "drive_mode": Keyword("choice", "constant", choices=DRIVE_MODES),
    "frame_skip": Keyword("int", None, 1, MAX_FRAME_SKIP, none=True),
    "physics_timestep": Keyword("real", None, MIN_TIMESTEP, MAX_TIMESTEP, none=True, unit="s"),
    **{
        f.name: Keyword("real", getattr(_W, f.name), 0.0, MAX_REWARD_WEIGHT)
        for f in dataclasses.fields(RewardWeights)
    },
    "reset_noise_scale": Keyword("real", ASSUMPTIONS.reset_angle_noise, 0.0, unit="rad"),
    "reset_position_noise": Keyword("real", ASSUMPTIONS.reset_position_noise, 0.0, 0.5, unit="m"),
    "profile_points": Keyword("int", 101, 1, 10_000),
    "profile_start": Keyword("real", -2.0, unit="m"),
    "profile_spacing": Keyword("real", 0.05, 0.0, 1.0, lo_open=True, unit="m"),
    "privileged": Keyword("bool", False),
    "obs_noise_scale": Keyword("real", 0.0, 0.0),
    "domain_randomization": Keyword("mapping", None, none=True),
    "tip_over_angle": Keyword(
        "real", math.radians(35.0), 0.0, math.pi / 2, lo_open=True, hi_open=True, unit="rad"
    ),
    "render_mode": Keyword("choice", None, choices=RENDER_MODES, none=True),
    "width": Keyword("int", 640, 1, 1920, unit="pixels"),
    "height": Keyword("int", 480, 1, 1080, unit="pixels"),
    "camera_name": Keyword("str", "side", none=True),
    "camera_id": Keyword("int", None, -1, 1000, none=True),
    "default_camera_config": Keyword("mapping", None, none=True),
    "max_geom": Keyword("int", 1000, 1, 100_000),
    "visual_options": Keyword("mapping", None, none=True),
    "faults": Keyword("any", None, none=True),
}
"""Every keyword of :class:`swcf_env.env.SWCFEnv`: its kind, default and range."""


def check_keyword(name: str, value: Any) -> Any:
    """``value`` checked against :data:`KEYWORDS[name]`; numbers returned as Python
    ``float``/``int``, mappings as ``dict``. TypeError / ValueError name the keyword."""
    kw = KEYWORDS[name]
    if value is None:
        if kw.none:
            return None
        raise TypeError(f"{name} must be {kw.range_text()}, got None")
    if kw.kind in ("real", "int"):
        is_int = isinstance(value, numbers.Integral)
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
            raise TypeError(f"{name} must be {kw.range_text()}, got {value!r}")
        if kw.kind == "int" and not is_int:
            raise TypeError(f"{name} must be {kw.range_text()}, got {value!r}")
        v: float | int = int(value) if kw.kind == "int" else float(value)
        ok = math.isfinite(v)
        ok = ok and (v > kw.lo if kw.lo_open else v >= kw.lo)
        ok = ok and (v < kw.hi if kw.hi_open else v <= kw.hi)
        if not ok:
            raise ValueError(f"{name} must be {kw.range_text()}, got {value!r}")
        return v
    if kw.kind == "bool":
        if not isinstance(value, bool | np.bool_):
            raise TypeError(f"{name} must be a bool, got {value!r}")
        return bool(value)
    if kw.kind == "choice":
        if not isinstance(value, str):
            raise TypeError(f"{name} must be {kw.range_text()}, got {value!r}")
        if value not in kw.choices:
            raise ValueError(f"{name} must be {kw.range_text()}, got {value!r}")
        return value
    if kw.kind == "str":
        if not isinstance(value, str):
            raise TypeError(f"{name} must be a str or None, got {value!r}")
        return value
    if kw.kind == "mapping":
        if not isinstance(value, Mapping):
            raise TypeError(f"{name} must be a dict or None, got {value!r}")
        return dict(value)
    return value


@dataclass(frozen=True)
class EnvConfig:
    """The validated keywords of one env (SI units; see :data:`KEYWORDS`).

    ``frame_skip`` is the number of ``physics_timestep`` substeps per control step
    (as in Gymnasium's ``MujocoEnv``): resolved here, so ``dt = frame_skip × timestep``.
    """

    terrain: str
    obstacle_height: float
    obstacle_distance: float
    course_length: float
    action_mode: str
    drive_mode: str
    frame_skip: int
    physics_timestep: float
    weights: RewardWeights
    reset_noise_scale: float
    reset_position_noise: float
    profile_points: int
    profile_start: float
    profile_spacing: float
    privileged: bool
    obs_noise_scale: float
    domain_randomization: Mapping[str, float]
    tip_over_angle: float
    render_mode: str | None
    width: int
    height: int
    camera_name: str | None
    camera_id: int | None
    default_camera_config: Mapping[str, Any] | None
    max_geom: int
    visual_options: Mapping[Any, bool] | None
    faults: Any

    @property
    def dt(self) -> float:
        """Control period, s."""
        return self.frame_skip * self.physics_timestep


def other_terrain_keywords(given: Mapping[str, Any], terrain: str) -> list[str]:
    """Names in ``given`` that apply only to a terrain other than ``terrain``."""
    return sorted(n for n in given if n in KEYWORDS and KEYWORDS[n].terrain not in (None, terrain))


def make_config(given: Mapping[str, Any]) -> EnvConfig:
    """Check the keywords ``given`` (the rest take :data:`KEYWORDS` defaults) and build
    the config. Raises TypeError for an unknown keyword or a wrong type, ValueError for a
    value out of range, or a keyword of the other terrain."""
    unknown = sorted(set(given) - set(KEYWORDS))
    if unknown:
        raise TypeError(f"unknown keyword(s) {unknown}; allowed: {sorted(KEYWORDS)}")
    v = {name: check_keyword(name, given.get(name, kw.default)) for name, kw in KEYWORDS.items()}
    for name in given:
        only = KEYWORDS[name].terrain
        if only is not None and v["terrain"] != only:
            raise ValueError(f"{name} applies to terrain={only!r} only, not {v['terrain']!r}")
    ts = v["physics_timestep"] if v["physics_timestep"] is not None else ASSUMPTIONS.timestep
    fs = v["frame_skip"]
    if fs is None:  # the default 20 ms control period
        ratio = ASSUMPTIONS.control_period / ts
        fs = int(round(ratio))
        if abs(ratio - fs) > 1e-6:
            raise ValueError(
                f"physics_timestep={ts!r} s does not divide the default control period "
                f"{ASSUMPTIONS.control_period} s; give frame_skip as well"
            )
    if fs * ts > MAX_CONTROL_PERIOD + 1e-12:
        raise ValueError(
            f"frame_skip × physics_timestep must be ≤ {MAX_CONTROL_PERIOD} s (the control "
            f"period), got {fs} × {ts} s"
        )
    dr = v["domain_randomization"] or {}
    bad = sorted(set(dr) - set(DR_KEYS))
    if bad:
        raise ValueError(f"domain_randomization keys must be in {list(DR_KEYS)}, got {bad}")
    spreads = {k: _spread(k, s) for k, s in dr.items()}
    if v["camera_name"] is not None and v["camera_id"] is not None and "camera_name" in given:
        raise ValueError("give camera_name or camera_id, not both")
    weights = RewardWeights(**{f.name: v[f.name] for f in dataclasses.fields(RewardWeights)})
    fields = {f.name for f in dataclasses.fields(EnvConfig)}
    rest = {k: x for k, x in v.items() if k in fields}
    rest.update(frame_skip=fs, physics_timestep=ts, domain_randomization=spreads, weights=weights)
    if v["camera_id"] is not None:
        rest["camera_name"] = None
    return EnvConfig(**rest)


def _spread(key: str, value: Any) -> float:
    """A relative spread of ``domain_randomization[key]`` in [0, 1)."""
    name = f"domain_randomization[{key!r}]"
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number in [0, 1), got {value!r}")
    s = float(value)
    if not (math.isfinite(s) and 0.0 <= s < 1.0):
        raise ValueError(f"{name} must be in [0, 1), got {value!r}")
    return s
