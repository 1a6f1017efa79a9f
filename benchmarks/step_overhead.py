"""What the env and the PID policy cost per step beyond the physics, finely interleaved.

``python -m benchmarks.step_overhead [--seconds 8] [--pid-repeats 4] [--json OUT]`` measures,
in one process:

* ``stroke``: ``SWCF-v0`` (stroke mode, random actions, resets included) against plain
  ``mj_step`` (``mujoco.rollout``) replaying the substep controls the same env recorded,
  from the recorded states, in chunks of about 1000 substeps each, alternating
  (env, raw, env, raw, …) so that both share the machine's noise: µs per 20 ms control
  step of each, and ``physics_efficiency`` (simulated s per wall s of the env ÷ that of
  the replay) from the summed times and per chunk pair (median, min, max);
* ``pid``: the 11 s PID crossing of the 300 mm step (``agents.policies.PIDPolicy``,
  seed 0) alternating with the replay of its recorded controls (its physics floor):
  wall ÷ floor per repeat, and the policy's own µs per control step.

``python -m benchmarks.step_overhead --parts [--rounds 4]`` measures only :func:`parts`: a
control step of the env against the bare control loop (action map and compiled hydraulic
loop, nothing else) and plain ``mj_step`` from the same states, and the reset's cost.

``python benchmarks/step_overhead.py --compare DIR_A DIR_B [--rounds 4]`` runs this file in
fresh processes alternately for two checkouts (``PYTHONPATH`` = each) and prints both
sides' medians (the machine is shared: compare sides only within one run).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from mujoco import rollout

CHUNK_SUBSTEPS = 1000
"""Substeps of plain ``mj_step`` per replay chunk (50 control steps of the env)."""


def _spread(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def _replay_chunks(
    model: Any, segments: list[tuple[np.ndarray, np.ndarray]]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(start state, controls)`` chunks of :data:`CHUNK_SUBSTEPS` substeps of the
    episodes :func:`benchmarks.run.record_controls` recorded, each chunk's start state
    from the open-loop replay of its episode."""
    d = mujoco.MjData(model)
    chunks = []
    for s0, ctrl in segments:
        states, _ = rollout.rollout(model, d, s0, ctrl)
        states = states.reshape(ctrl.shape[0], -1)
        for a in range(0, ctrl.shape[0] - CHUNK_SUBSTEPS + 1, CHUNK_SUBSTEPS):
            start = s0 if a == 0 else states[a - 1]
            chunks.append((np.array(start), ctrl[a : a + CHUNK_SUBSTEPS]))
    return chunks


def stroke(seconds: float, seed: int = 0) -> dict[str, Any]:
    """The ``stroke`` measurement (module docstring) over about ``seconds`` wall s."""
    from benchmarks.run import record_controls  # here: --compare's parent runs by path

    env, segments = record_controls(22.0, seed=seed)
    u = env.unwrapped
    ts = float(u.model.opt.timestep)
    chunks = _replay_chunks(u.model, segments)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    m, d = u.model, mujoco.MjData(u.model)
    rollout.rollout(m, d, chunks[0][0], chunks[0][1][:10])  # warm-up
    per_chunk = CHUNK_SUBSTEPS // u.physics.frame_skip
    t_env = t_raw = 0.0
    n_env = n_raw = 0
    ratios = []
    t_end = time.perf_counter() + seconds
    k = 0
    while time.perf_counter() < t_end or k < 4:
        t0 = time.perf_counter()
        for _ in range(per_chunk):
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                env.reset()
        t1 = time.perf_counter()
        s0, ctrl = chunks[k % len(chunks)]
        rollout.rollout(m, d, s0, ctrl)
        t2 = time.perf_counter()
        t_env += t1 - t0
        t_raw += t2 - t1
        n_env += per_chunk
        n_raw += ctrl.shape[0]
        ratios.append((per_chunk * u.dt / (t1 - t0)) / (ctrl.shape[0] * ts / (t2 - t1)))
        k += 1
    env.close()
    env_us = t_env / n_env * 1e6
    raw_us = t_raw / n_raw * 1e6 * (u.dt / ts)
    return {
        "env_us_per_step": env_us,
        "raw_us_per_step": raw_us,
        "outside_physics_us_per_step": env_us - raw_us,
        "physics_efficiency": raw_us / env_us,
        "physics_efficiency_per_chunk": _spread(ratios),
        "chunks": k,
    }


def pid(repeats: int) -> dict[str, Any]:
    """The ``pid`` measurement (module docstring), ``repeats`` episode/floor pairs."""
    from agents.policies import PIDPolicy

    env = gym.make("SWCF-v0", obstacle_height=0.30, max_episode_steps=1100, **PIDPolicy.env_kwargs)
    u = env.unwrapped
    policy = PIDPolicy(env)
    m = u.model
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS

    from benchmarks.run import timed_episode  # here: --compare's parent runs by path

    def episode(log: list[np.ndarray] | None) -> tuple[float, float, int, bool]:
        obs, _ = env.reset(seed=0)
        policy.reset()
        u.physics.ctrl_log = log
        wall, t_pol, n, info = timed_episode(env, obs, lambda o: policy.predict(o)[0])
        u.physics.ctrl_log = None
        return wall, t_pol, n, bool((info.get("episode_metrics") or {}).get("success"))

    env.reset(seed=0)
    s0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, u.data, s0, spec)
    log: list[np.ndarray] = []
    _, _, steps, success = episode(log)
    ctrl = np.asarray(log)
    d = mujoco.MjData(m)
    rollout.rollout(m, d, s0, ctrl[:10])
    walls, floors, ratios, pol_us = [], [], [], []
    for _ in range(repeats):
        wall, t_pol, _, _ = episode(None)
        t0 = time.perf_counter()
        rollout.rollout(m, d, s0, ctrl)
        floor = time.perf_counter() - t0
        walls.append(wall)
        floors.append(floor)
        ratios.append(wall / floor)
        pol_us.append(t_pol / steps * 1e6)
    env.close()
    return {
        "steps": steps,
        "success": success,
        "wall_s": _spread(walls),
        "floor_s": _spread(floors),
        "wall_over_floor": _spread(ratios),
        "policy_us_per_step": _spread(pol_us),
        "outside_physics_us_per_step": _spread(
            [(w - f) / steps * 1e6 for w, f in zip(walls, floors, strict=True)]
        ),
    }


PARTS_STEPS = 50
"""Control steps per chunk of :func:`parts` (1000 substeps at the default 20 ms period)."""


def parts(rounds: int, seed: int = 0) -> dict[str, Any]:
    """Where a stroke-mode control step's time goes, from the same start states.

    Each round runs :data:`PARTS_STEPS` random-action steps from a seeded reset three
    ways, interleaved: ``env`` (``env.step`` through the registered wrappers), ``bare``
    (the same actions through :class:`swcf_env.actions.ActionMap` and
    ``ChassisPhysics.advance`` only: the action map and the compiled hydraulic loop,
    no observation, task, info or wrappers) and ``raw`` (plain ``mj_step``,
    ``mujoco.rollout``, replaying the controls the env recorded). Resets are not in
    these times; ``reset_ms`` is one seeded reset with the default reset noise (the
    settle it simulates), and ``reset_us_per_step`` spreads it over the mean episode
    length of random actions (``episode_steps``). µs per control step, medians over
    rounds; ``physics_efficiency`` = raw ÷ each side."""
    from swcf_env.actions import ActionMap

    env = gym.make("SWCF-v0")
    u = env.unwrapped
    m = u.model
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    rng = np.random.default_rng(seed)
    n_chunks = 8
    chunks = []
    for k in range(n_chunks):
        acts = rng.uniform(-1.0, 1.0, size=(PARTS_STEPS, 6))
        env.reset(seed=seed + k)
        s0 = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, u.data, s0, spec)
        # a ctrl_log runs the Python driver, the same trajectory as the compiled one
        # (tests/test_fast_path.py); its controls are what plain mj_step replays
        u.physics.ctrl_log = log = []
        for a in acts:
            env.step(a)
        u.physics.ctrl_log = None
        chunks.append((seed + k, acts, s0, np.asarray(log)))
    d = mujoco.MjData(m)

    def run_env(k: int) -> float:
        sd, acts, _, _ = chunks[k]
        env.reset(seed=sd)
        t0 = time.perf_counter()
        for a in acts:
            env.step(a)
        return time.perf_counter() - t0

    def run_bare(k: int) -> float:
        sd, acts, _, _ = chunks[k]
        env.reset(seed=sd)
        p = u.physics
        amap = ActionMap(p, "stroke", False)
        t0 = time.perf_counter()
        for a in acts:
            amap.apply(a)
            p.advance(p.frame_skip, "stroke")
        return time.perf_counter() - t0

    def run_raw(k: int) -> float:
        _, _, s0, ctrl = chunks[k]
        t0 = time.perf_counter()
        rollout.rollout(m, d, s0, ctrl)
        return time.perf_counter() - t0

    def run_reset(k: int) -> float:
        t0 = time.perf_counter()
        env.reset(seed=1000 + k)
        return time.perf_counter() - t0

    for f in (run_env, run_bare, run_raw):
        f(0)
    times: dict[str, list[float]] = {"env": [], "bare": [], "raw": [], "reset": []}
    for r in range(rounds):
        for k in range(n_chunks):
            times["env"].append(run_env(k) / PARTS_STEPS * 1e6)
            times["raw"].append(run_raw(k) / PARTS_STEPS * 1e6)
            times["bare"].append(run_bare(k) / PARTS_STEPS * 1e6)
            times["reset"].append(run_reset(r * n_chunks + k) * 1e3)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    lengths, n = [], 0
    while len(lengths) < 20:  # the env truncates every episode at 11 s
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        n += 1
        if term or trunc:
            lengths.append(n)
            n = 0
            env.reset()
    env.close()
    med = {k: statistics.median(v) for k, v in times.items()}
    ep = float(np.mean(lengths))
    return {
        "env_us_per_step": med["env"],
        "bare_us_per_step": med["bare"],
        "raw_us_per_step": med["raw"],
        "physics_efficiency": {"env": med["raw"] / med["env"], "bare": med["raw"] / med["bare"]},
        "reset_ms": med["reset"],
        "episode_steps": ep,
        "reset_us_per_step": med["reset"] * 1e3 / ep,
        "samples": len(times["env"]),
    }


def compare(dirs: list[str], rounds: int, seconds: float, pid_repeats: int) -> dict[str, Any]:
    """Run this file for each checkout in ``dirs`` in turn, ``rounds`` times."""
    here = str(Path(__file__).resolve())
    out: dict[str, list[dict[str, Any]]] = {d: [] for d in dirs}
    for r in range(rounds):
        for d in dirs:
            env = {**os.environ, "PYTHONPATH": d}
            cmd = [sys.executable, here, "--seconds", str(seconds), "--pid-repeats",
                   str(pid_repeats)]  # fmt: skip
            res = subprocess.run(cmd, cwd=d, env=env, capture_output=True, text=True, check=True)
            out[d].append(json.loads(res.stdout.strip().splitlines()[-1]))
            print(f"round {r + 1}/{rounds} {d}: {out[d][-1]}", file=sys.stderr)
    summary: dict[str, Any] = {}
    for d, runs in out.items():
        summary[d] = {
            f"{group}.{key}": _spread([x[group][key] if not isinstance(x[group][key], dict)
                                       else x[group][key]["median"] for x in runs])
            for group, keys in (
                ("stroke", ("physics_efficiency", "env_us_per_step", "raw_us_per_step",
                            "outside_physics_us_per_step")),
                ("pid", ("wall_over_floor", "policy_us_per_step",
                         "outside_physics_us_per_step")),
            )
            for key in keys
        }  # fmt: skip
    return {"runs": out, "summary": summary}


def main() -> None:
    """Measure one checkout (``--json``) or compare several (``--compare``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=8.0, help="wall s of the stroke pairs")
    ap.add_argument("--pid-repeats", type=int, default=4)
    ap.add_argument("--json", type=Path, help="also write the result here")
    ap.add_argument("--compare", nargs="+", metavar="CHECKOUT")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument(
        "--parts", action="store_true", help="only the env / bare loop / raw split (parts())"
    )
    args = ap.parse_args()
    if args.parts:
        import swcf_env  # noqa: F401  (registers the envs)

        res = parts(args.rounds)
        print(json.dumps(res))
    elif args.compare:
        res = compare(args.compare, args.rounds, args.seconds, args.pid_repeats)
        for d, s in res["summary"].items():
            print(d)
            for key, v in s.items():
                print(f"  {key:38s} median {v['median']:9.3f}  min {v['min']:9.3f}  "
                      f"max {v['max']:9.3f}")  # fmt: skip
    else:
        import swcf_env  # noqa: F401  (registers the envs)

        res = {"stroke": stroke(args.seconds), "pid": pid(args.pid_repeats)}
        print(json.dumps(res))
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
