"""Record or compare reference episodes, to show a refactor leaves trajectories alone.

``python benchmarks/trajectory_reference.py record OUT.json`` runs, from seed 0: the PID
crossing of the 300 mm step (``agents.policies.PIDPolicy``, 11 s), a random-action
``SWCF-v0`` episode, 200 random valve-mode steps with drive actions, privileged
observations, observation noise and domain randomisation, 200 random steps of
``SWCF-Forest-v1``, and 200 random stroke steps with every fault kind; it stores each
episode's final ``qpos``/``qvel``, every reward, every observation's sum and the episode
metrics, and SHA-256 digests of every observation's bytes, every ``info`` (keys in order,
each value's type and value: array dtype, shape and bytes, floats bit for bit) and, for
the PID, every action.  ``… compare A.json B.json`` prints the largest absolute
difference per episode (0: bit for bit; a digest that differs counts as inf).  Run
``record`` on both commits (``PYTHONPATH=<checkout>``; with and without ``SWCF_NUMBA=0``),
then ``compare``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import swcf_env  # noqa: F401  (registers the envs)
from agents.policies import PIDPolicy


def _feed(h: Any, value: Any) -> None:
    """Hash ``value`` with its type: arrays by dtype, shape and bytes, floats bit for bit,
    containers entry by entry (dict keys in order)."""
    h.update(type(value).__name__.encode())
    if isinstance(value, np.ndarray):
        h.update(f"{value.dtype.str}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, dict):
        for k, v in value.items():
            h.update(repr(k).encode())
            _feed(h, v)
    elif isinstance(value, list | tuple):
        h.update(str(len(value)).encode())
        for v in value:
            _feed(h, v)
    elif isinstance(value, float):
        h.update(value.hex().encode())
    else:
        h.update(repr(value).encode())


def _episode(
    env: gym.Env, act: Callable[[np.ndarray], Any], seed: int, steps: int | None = None,
    options: dict[str, Any] | None = None,
) -> dict[str, Any]:  # fmt: skip
    obs, info = env.reset(seed=seed, options=options)
    env.action_space.seed(seed)
    obs_h, info_h, act_h = hashlib.sha256(), hashlib.sha256(), hashlib.sha256()
    _feed(obs_h, obs)
    _feed(info_h, info)
    obs_sum, rewards, n = [float(np.sum(obs))], [], 0
    while True:
        a = act(obs)
        _feed(act_h, a)
        obs, r, term, trunc, info = env.step(a)
        _feed(obs_h, obs)
        _feed(info_h, info)
        _feed(info_h, r)
        obs_sum.append(float(np.sum(obs)))
        rewards.append(float(r))
        n += 1
        if term or trunc or (steps is not None and n >= steps):
            break
    u = env.unwrapped
    metrics = info.get("episode_metrics") or u.episode_metrics()
    return {"steps": n, "qpos": u.data.qpos.tolist(), "qvel": u.data.qvel.tolist(),
            "reward": rewards, "obs_sum": obs_sum, "terminated": bool(term),
            "truncated": bool(trunc), "metrics": metrics, "obs_digest": obs_h.hexdigest(),
            "info_digest": info_h.hexdigest(), "action_digest": act_h.hexdigest()}  # fmt: skip


def record() -> dict[str, Any]:
    """The reference episodes (see the module docstring)."""
    out: dict[str, Any] = {}
    env = gym.make("SWCF-v0", obstacle_height=0.30, max_episode_steps=1100, **PIDPolicy.env_kwargs)
    pid = PIDPolicy(env)
    first = [True]

    def pid_act(obs: np.ndarray) -> np.ndarray:
        a, _ = pid.predict(obs, episode_start=np.array([first[0]]))
        first[0] = False
        return a

    out["pid_300mm"] = _episode(env, pid_act, 0)
    env = gym.make("SWCF-v0")
    out["random"] = _episode(env, lambda o: env.action_space.sample(), 0)
    dr = {"friction": 0.2, "mass": 0.1, "supply_pressure": 0.1, "bulk_modulus": 0.1}
    env = gym.make("SWCF-v0", action_mode="valve", drive_mode="action", privileged=True,
                   obs_noise_scale=0.01, domain_randomization=dr)  # fmt: skip
    out["valve_randomised"] = _episode(env, lambda o: env.action_space.sample(), 0, 200)
    env = gym.make("SWCF-Forest-v1")
    out["forest"] = _episode(env, lambda o: env.action_space.sample(), 0, 200)
    env = gym.make("SWCF-v0", obstacle_height=0.30)
    faults = {
        "stuck_valve": {"cylinder": 4, "voltage_v": 3.0, "start_s": 0.5},
        "supply_pressure_drop": {"fraction": 0.3, "start_s": 1.0},
        "leak": {"cylinder": 0, "leakage_m3_s_pa": 2e-11, "start_s": 1.5},
        "sensor": [{"observations": ["roll_pitch"], "start_s": 2.0, "duration_s": 0.5},
                   {"observations": [22], "mode": "noise", "noise_std": 0.05}],
    }  # fmt: skip
    out["faults"] = _episode(
        env, lambda o: 0.3 * env.action_space.sample(), 0, 200, {"faults": faults}
    )
    return out


def max_difference(a: Any, b: Any) -> float:
    """Largest absolute difference between two recorded values (inf: shapes differ)."""
    if isinstance(a, dict):
        keys = set(a) & set(b)
        return max([max_difference(a[k], b[k]) for k in keys] or [0.0])
    if isinstance(a, list):
        if len(a) != len(b):
            return math.inf
        return max([max_difference(x, y) for x, y in zip(a, b, strict=True)] or [0.0])
    if isinstance(a, bool) or a is None or isinstance(a, str):
        return 0.0 if a == b else math.inf
    if isinstance(a, float) and math.isnan(a) and isinstance(b, float) and math.isnan(b):
        return 0.0
    return abs(a - b)


def main() -> None:
    """``record OUT`` or ``compare A B``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("record", "compare"))
    ap.add_argument("files", nargs="+")
    args = ap.parse_args()
    if args.mode == "record":
        with open(args.files[0], "w") as f:
            json.dump(record(), f)
        return
    a, b = (json.loads(Path(p).read_text()) for p in args.files[:2])
    for name in a:
        if name in b:
            d = max_difference(a[name], b[name])
            print(f"{name}: steps {a[name]['steps']} / {b[name]['steps']}, max |diff| {d:.3g}")


if __name__ == "__main__":
    main()
