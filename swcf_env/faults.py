"""Fault injection for :class:`swcf_env.env.SWCFEnv`: hydraulic and sensor faults.

Pass faults to ``env.reset(options={"faults": SPEC})`` (this episode) or to the
constructor, ``gym.make("SWCF-v0", faults=SPEC)`` (every episode whose reset options
name no ``"faults"``).  ``SPEC`` is a mapping of fault kind → parameters (a dict, or a
list of dicts for several faults of one kind), or a sequence of the fault dataclasses
below; every time is episode time, s, counted from the reset (control-step
resolution: a fault starting at ``start_s`` acts from the first control step that
begins at or after it).  The hydraulic faults last to the end of the episode::

    env.reset(options={"faults": {
        "stuck_valve": {"cylinder": 4, "voltage_v": 3.0, "start_s": 0.5},
        "supply_pressure_drop": {"fraction": 0.5, "start_s": 1.0},
        "leak": {"cylinder": 0, "leakage_m3_s_pa": 2e-11},
        "sensor": [{"observations": ["roll_pitch"], "start_s": 2.0, "duration_s": 0.5},
                   {"observations": [22], "mode": "noise", "noise_std": 0.05}],
    }})

* ``stuck_valve`` — ``cylinder`` 0–5, ``voltage_v`` in [−10, 10] V, ``start_s``: the
  valve sees ``voltage_v`` whatever the action (servo or valve command).
* ``supply_pressure_drop`` — ``fraction`` in [0, 1), ``start_s``: P_s → (1 − fraction)·P_s,
  so the stall force A_p·P_s falls by ``fraction``.
* ``leak`` — ``cylinder`` 0–5, ``leakage_m3_s_pa`` in [0, 1e-6] m³/(s·Pa), ``start_s``:
  that cylinder's K_ce' rises by it, so it creeps ``leakage·p_L/A_p`` m/s faster.
* ``sensor`` — ``observations`` (indices or :class:`~swcf_env.env.ObservationLayout`
  field names), ``start_s``, ``duration_s`` (default ∞), ``mode`` ``"zeros"`` (dropout)
  or ``"noise"`` with ``noise_std`` (observation units): in the window
  ``start_s ≤ t < start_s + duration_s`` those entries read 0 or get Gaussian noise.

Bad specs raise ``ValueError``/``TypeError`` naming the kind, the field and the allowed
range.  ``info["faults"]`` lists the faults active at each step (:func:`describe`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from swcf_env.params import ASSUMPTIONS

N_CYLINDERS = 6
SENSOR_MODES = ("zeros", "noise")
TIME_TOL = 1e-9
"""Tolerance of fault start and end times, s."""


@dataclass(frozen=True)
class StuckValve:
    """Valve ``cylinder`` (0–5, cylinder order) stuck at ``voltage_v`` (V) from ``start_s``."""

    cylinder: int
    voltage_v: float
    start_s: float = 0.0
    kind: ClassVar[str] = "stuck_valve"


@dataclass(frozen=True)
class SupplyPressureDrop:
    """The supply pressure falls to ``(1 − fraction)`` of its value from ``start_s`` (s)."""

    fraction: float
    start_s: float = 0.0
    kind: ClassVar[str] = "supply_pressure_drop"


@dataclass(frozen=True)
class Leak:
    """Cylinder ``cylinder`` leaks ``leakage_m3_s_pa`` m³/(s·Pa) more from ``start_s`` (s)."""

    cylinder: int
    leakage_m3_s_pa: float
    start_s: float = 0.0
    kind: ClassVar[str] = "leak"


@dataclass(frozen=True)
class SensorFault:
    """Observation entries ``observations`` (indices or layout names) drop out
    (``mode="zeros"``) or get Gaussian noise of std ``noise_std`` (their units,
    ``mode="noise"``) for ``start_s ≤ t < start_s + duration_s`` (s)."""

    observations: tuple[int | str, ...]
    start_s: float = 0.0
    duration_s: float = math.inf
    mode: str = "zeros"
    noise_std: float = 0.0
    kind: ClassVar[str] = "sensor"

    def active(self, t: float) -> bool:
        """True while the fault acts at episode time ``t`` (s; times within 1 ns of a
        window edge count as on it, so control-step times k·dt land where meant)."""
        return self.start_s - TIME_TOL <= t < self.start_s + self.duration_s - TIME_TOL


Fault = StuckValve | SupplyPressureDrop | Leak | SensorFault
FAULT_TYPES: dict[str, type] = {
    c.kind: c for c in (StuckValve, SupplyPressureDrop, Leak, SensorFault)
}
"""Fault kind (the key in a spec mapping) → dataclass."""


def _number(where: str, value: Any, lo: float, hi: float, *, hi_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{where} must be a number, got {value!r}")
    v = float(value)
    ok = lo <= v < hi if hi_open else lo <= v <= hi
    if math.isnan(v) or not ok or (math.isinf(v) and not math.isinf(hi)):
        rng = f"[{lo:g}, {hi:g}{')' if hi_open else ']'}"
        raise ValueError(f"{where} must be in {rng}, got {value!r}")
    return v


def _cylinder(where: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{where} must be an int cylinder index 0–5, got {value!r}")
    if not 0 <= int(value) < N_CYLINDERS:
        raise ValueError(f"{where} must be a cylinder index in 0–5, got {value!r}")
    return int(value)


def validate(fault: Fault) -> Fault:
    """Check a fault's fields; return a normalised copy (floats, tuple of observations).

    :raises TypeError, ValueError: naming the kind, the field and the allowed range.
    """
    k = fault.kind
    start = _number(f"faults[{k!r}].start_s", fault.start_s, 0.0, math.inf, hi_open=True)
    if isinstance(fault, StuckValve):
        vlim = ASSUMPTIONS.voltage_limit
        return StuckValve(
            _cylinder(f"faults[{k!r}].cylinder", fault.cylinder),
            _number(f"faults[{k!r}].voltage_v (V)", fault.voltage_v, -vlim, vlim),
            start,
        )
    if isinstance(fault, SupplyPressureDrop):
        frac = _number(f"faults[{k!r}].fraction", fault.fraction, 0.0, 1.0, hi_open=True)
        return SupplyPressureDrop(frac, start)
    if isinstance(fault, Leak):
        leak = _number(
            f"faults[{k!r}].leakage_m3_s_pa (m³/(s·Pa))", fault.leakage_m3_s_pa, 0.0, 1e-6
        )
        return Leak(_cylinder(f"faults[{k!r}].cylinder", fault.cylinder), leak, start)
    if isinstance(fault, SensorFault):
        obs = fault.observations
        if isinstance(obs, str | int):
            obs = (obs,)
        if not isinstance(obs, Sequence) or not obs:
            raise TypeError(
                f"faults[{k!r}].observations must be a non-empty list of indices or names, "
                f"got {fault.observations!r}"
            )
        for o in obs:
            if isinstance(o, bool) or not isinstance(o, int | str | np.integer):
                raise TypeError(
                    f"faults[{k!r}].observations entries must be int indices or layout "
                    f"names, got {o!r}"
                )
        dur = _number(f"faults[{k!r}].duration_s", fault.duration_s, 0.0, math.inf)
        if dur == 0.0:
            raise ValueError(f"faults[{k!r}].duration_s must be > 0 s, got {fault.duration_s!r}")
        if fault.mode not in SENSOR_MODES:
            raise ValueError(
                f"faults[{k!r}].mode must be one of {SENSOR_MODES}, got {fault.mode!r}"
            )
        std = _number(f"faults[{k!r}].noise_std", fault.noise_std, 0.0, 1e12)
        if fault.mode == "noise" and std == 0.0:
            raise ValueError(f"faults[{k!r}].noise_std must be > 0 with mode='noise'")
        return SensorFault(
            tuple(o if isinstance(o, str) else int(o) for o in obs), start, dur, fault.mode, std
        )
    raise TypeError(f"not a fault: {fault!r}")  # pragma: no cover - kinds are exhaustive


def _from_mapping(kind: str, params: Any) -> Fault:
    cls = FAULT_TYPES.get(kind)
    if cls is None:
        raise ValueError(f"unknown fault kind {kind!r}; allowed kinds: {sorted(FAULT_TYPES)}")
    if not isinstance(params, Mapping):
        raise TypeError(f"faults[{kind!r}] must be a mapping of parameters, got {params!r}")
    fields = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(params) - set(fields))
    if unknown:
        raise ValueError(f"faults[{kind!r}]: unknown parameters {unknown}; allowed: {fields}")
    required = [
        f.name
        for f in dataclasses.fields(cls)
        if f.default is dataclasses.MISSING and f.name not in params
    ]
    if required:
        raise ValueError(f"faults[{kind!r}]: missing required parameters {required}")
    return validate(cls(**params))


def parse_faults(spec: Any) -> tuple[Fault, ...]:
    """Parse a fault spec (see the module docstring) into validated fault objects.

    ``None`` or an empty mapping/list: no faults.
    """
    if spec is None:
        return ()
    if isinstance(spec, StuckValve | SupplyPressureDrop | Leak | SensorFault):
        return (validate(spec),)
    out: list[Fault] = []
    if isinstance(spec, Mapping):
        for kind, params in spec.items():
            items = params if isinstance(params, list | tuple) else [params]
            out.extend(_from_mapping(kind, p) for p in items)
        return tuple(out)
    if isinstance(spec, Sequence) and not isinstance(spec, str | bytes):
        for item in spec:
            if isinstance(item, StuckValve | SupplyPressureDrop | Leak | SensorFault):
                out.append(validate(item))
            elif isinstance(item, Mapping) and "kind" in item:
                out.append(
                    _from_mapping(item["kind"], {k: v for k, v in item.items() if k != "kind"})
                )
            else:
                raise TypeError(
                    "faults list entries must be fault objects or mappings with 'kind', "
                    f"got {item!r}"
                )
        return tuple(out)
    raise TypeError(f"faults must be a mapping kind → parameters or a list of faults, got {spec!r}")


def observation_indices(fault: SensorFault, layout: Any) -> np.ndarray:
    """The observation indices a sensor fault covers, for an
    :class:`~swcf_env.env.ObservationLayout` (names are its fields)."""
    size = int(layout.size)
    idx: list[int] = []
    names = [f.name for f in dataclasses.fields(layout) if f.name not in ("profile_x", "size")]
    for o in fault.observations:
        if isinstance(o, str):
            if o not in names:
                raise ValueError(
                    f"faults['sensor'].observations: unknown name {o!r}; allowed: {names}"
                )
            where = getattr(layout, o)
            if where is None:
                raise ValueError(
                    f"faults['sensor'].observations: {o!r} is not in this observation "
                    "(valve mode / privileged off)"
                )
            idx.extend(range(size)[where] if isinstance(where, slice) else [int(where)])
        else:
            if not 0 <= o < size:
                raise ValueError(
                    f"faults['sensor'].observations: index {o} outside [0, {size - 1}]"
                )
            idx.append(int(o))
    return np.array(sorted(set(idx)), dtype=np.intp)


def describe(fault: Fault) -> dict[str, Any]:
    """A plain dict of a fault for ``info["faults"]``: ``kind`` plus its fields."""
    return {"kind": fault.kind, **dataclasses.asdict(fault)}


class FaultSchedule:
    """The faults of one episode: switches the hydraulic ones on at their start time
    (through the physics' fault hooks; they stay on until the next reset) and applies the
    sensor ones to observations inside their windows."""

    def __init__(self, faults: tuple[Fault, ...], layout: Any) -> None:
        """``layout``: the env's observation layout (names the sensor faults' entries);
        raises ValueError for an entry not in it, before anything changes."""
        self.faults = faults
        self.started = [False] * len(faults)
        self.sensor = [
            (f, observation_indices(f, layout)) for f in faults if isinstance(f, SensorFault)
        ]

    def start(self, physics: Any, t: float) -> None:
        """Switch on the hydraulic faults whose ``start_s`` ≤ ``t`` (episode time, s, at
        the start of the coming control step)."""
        p = physics
        for i, f in enumerate(self.faults):
            if self.started[i] or f.start_s > t + TIME_TOL:
                continue
            self.started[i] = True
            if isinstance(f, StuckValve):
                ov = p.valve_override
                ov[f.cylinder] = f.voltage_v
                p.set_valve_override(ov)
            elif isinstance(f, SupplyPressureDrop):
                p.set_supply_pressure(p.bank.supply_pressure_pa * (1.0 - f.fraction))
            elif isinstance(f, Leak):
                extra = p.bank.extra_leakage_m3_s_pa
                extra[f.cylinder] += f.leakage_m3_s_pa
                p.set_extra_leakage(extra)

    def corrupt(self, obs: np.ndarray, t: float, rng: np.random.Generator) -> None:
        """Apply the sensor faults active at episode time ``t`` (s) to ``obs`` in place."""
        for f, idx in self.sensor:
            if f.active(t):
                if f.mode == "zeros":
                    obs[idx] = 0.0
                else:
                    obs[idx] += f.noise_std * rng.standard_normal(idx.size)

    def active(self, t: float) -> list[dict[str, Any]]:
        """The faults acting at episode time ``t`` (s), as :func:`describe` dicts."""
        out = []
        for f, started in zip(self.faults, self.started, strict=True):
            if f.active(t) if isinstance(f, SensorFault) else started:
                out.append(describe(f))
        return out
