"""The performance suite: every number side by side, measured in one process, one run.

Usage: ``python -m benchmarks.run [--out-dir benchmarks] [--repeats 3] [--quick]`` or
``swcf bench``.  Writes ``results.json`` (every repeat, medians, min/max, machine info)
and ``results.md`` (the table with each target and pass/fail).

What is measured (medians over ``--repeats`` interleaved rounds; the machine is shared,
so each round measures the raw physics and the envs back to back and the ratios are
formed per round):

* ``raw_mj_step_per_s`` — plain ``mj_step`` of the SWCF-v0 model (same timestep), no
  hydraulics and no env code: ``mujoco.rollout`` replays, from the same states, the
  substep controls that 11 s of random-action SWCF-v0 recorded (``.broad_phase``: the
  same with the model's dynamic collision instead of its explicit contact pairs).
* ``swcf_steps_per_s`` / ``swcf_realtime_factor`` — ``env.step`` with random actions,
  resets included, for SWCF-v0 stroke and valve mode and SWCF-Forest-v1;
  ``physics_efficiency`` = (simulated s per wall s of SWCF) / (that of raw mj_step).
* variants: the 2 ms physics timestep (``physics_timestep=0.002``), the pure-Python
  substep loop (no numba) and the ellipsoid tyre.
* ``ant_v5_steps_per_s`` / ``ant_v5_realtime_factor`` — Gymnasium's Ant-v5, random actions.
* ``pid_episode_wall_s`` — one 11 s PID crossing of the 300 mm step (``agents.policies``),
  env and policy time separately.
* ``ppo_fps_swcf`` / ``ppo_fps_ant`` — SB3 PPO, identical settings, 1 env, n_steps 2048.
* ``vec_speedup_2envs`` — ``gym.make_vec(..., num_envs=2, vectorization_mode="async")``
  env-steps/s over one env's; ``vec_async_parts_us`` splits its step into the workers'
  ``env.step``, the dispatch to them and the collection of their results; beside it,
  not instead of it,
  ``vec_speedup_2envs.swcf_vector``: :class:`swcf_env.vector.SWCFVectorEnv` (one sub-env
  in process, one worker, shared memory) over the same one-env rate.
* ``ppo_fps_vec.*`` — SB3 PPO training env-steps/s over ``--ppo-vec-steps`` steps with
  2 envs (n_steps 512 each) against 1 env (n_steps 1024), the same 1024-step rollout:
  ``subproc2`` (SB3's ``SubprocVecEnv``)
  and ``swcf_vector2`` (:class:`agents.vec_env.SWCFSB3VecEnv`, what
  ``swcf train --vec-env swcf`` uses);
  ``dummy1`` is the 1-env run of the same round.
* ``startup_s.*`` — wall s of a fresh ``swcf --help`` / ``swcf --version`` process, of
  ``import swcf_env`` inside a fresh interpreter (lazy imports), of a whole fresh process
  that makes and resets ``SWCF-v0`` (``first_make_reset``), and of ``swcf evaluate --model``
  with a missing run folder, a bad-path error (``evaluate_missing_model``; medians of 5).
* ``pid_episode.physics_floor_s`` — the PID episode's recorded controls replayed by plain
  ``mj_step``: the physics alone.
* ``hydraulics_us_per_substep`` — :meth:`CylinderBank.step` alone (plain Python), and
  the in-loop overhead of each driver (numba callback, Python) over raw ``mj_step``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import swcf_env  # noqa: F401  (registers the envs)
from swcf_env.model import builder
from swcf_env.params import ASSUMPTIONS

CONTROL_DT = ASSUMPTIONS.control_period
"""Control period of the default env, s."""
EPISODE_S = ASSUMPTIONS.episode_duration
"""Length of one PID crossing episode, s."""

TARGETS: dict[str, tuple[str, float, str]] = {
    "physics_efficiency": (">=", 0.85, "SWCF-v0 stroke sim-s/wall-s ÷ raw mj_step's"),
    "swcf_realtime_factor": (">=", 40.0, "SWCF-v0 stroke, one core"),
    "pid_episode_wall_s": ("<=", 0.4, "one 11 s PID crossing"),
    "pid_episode_wall_s_2ms": ("<=", 0.4, "the same, physics_timestep=0.002 (option)"),
    "pid_episode_over_floor": ("<=", 1.2, "PID episode wall ÷ its physics floor (interleaved)"),
    "ppo_fps_ratio": (">=", 0.6, "ppo_fps_swcf ÷ ppo_fps_ant"),
    "vec_speedup_2envs": (">=", 1.6, "async 2 envs ÷ 1 env"),
    "swcf_help_s": ("<=", 1.0, "`swcf --help`, whole process, s"),
    "swcf_version_s": ("<=", 1.0, "`swcf --version`, whole process, s"),
    "import_swcf_env_s": ("<=", 0.5, "`import swcf_env` in a fresh interpreter, s"),
}
"""name → (comparison, bound, what)."""


# --------------------------------------------------------------------------- helpers
def summary(values: list[float]) -> dict[str, Any]:
    """Median, min, max and all values of a list of repeats."""
    vals = [float(v) for v in values]
    return {
        "median": statistics.median(vals),
        "min": min(vals),
        "max": max(vals),
        "values": vals,
    }


@contextlib.contextmanager
def model_default(name: str, value: Any) -> Iterator[None]:
    """Build models with ``builder.<name> = value`` inside the block (``DEFAULT_TYRE``,
    ``DEFAULT_EXPLICIT_PAIRS``)."""
    old = getattr(builder, name)
    setattr(builder, name, value)
    try:
        yield
    finally:
        setattr(builder, name, old)


def tyre_shape(tyre: str) -> contextlib.AbstractContextManager[None]:
    """Build models with ``tyre`` inside the block (patches :data:`builder.DEFAULT_TYRE`)."""
    return model_default("DEFAULT_TYRE", tyre)


def machine_info() -> dict[str, Any]:
    """CPU model, cores, load and library versions."""
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    import stable_baselines3
    import torch

    try:
        import numba

        numba_version: str | None = numba.__version__
    except ImportError:
        numba_version = None
    from swcf_env.coupling import compiled_callback

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "load_average_at_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "mujoco": mujoco.__version__,
        "gymnasium": gym.__version__,
        "numpy": np.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "numba": numba_version,
        "numba_callback_active": compiled_callback() is not None,
    }


# --------------------------------------------------------------------------- measurements
def record_controls(
    seconds_sim: float,
    physics_timestep: float | None = None,
    seed: int = 0,
    env_id: str = "SWCF-v0",
) -> tuple[Any, list[tuple[np.ndarray, np.ndarray]]]:
    """Run SWCF-v0 (stroke, random actions, resets on termination as in the env
    measurement) for ``seconds_sim`` simulated s and record every substep's ``ctrl``.

    Returns ``(env, segments)``, one ``(initial full-physics state, controls (nstep, nu))``
    per episode: replayed open loop, each is the env's trajectory (to solver warm-start
    rounding; the cylinders' implicit velocity bias lives in the model)."""
    env = gym.make(env_id, physics_timestep=physics_timestep)
    env.reset(seed=seed)  # the forest is generated from the first seeded reset
    env.action_space.seed(seed)
    u = env.unwrapped
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    segments: list[tuple[np.ndarray, np.ndarray]] = []
    steps_left = int(round(seconds_sim / CONTROL_DT))
    episode = 0
    while steps_left > 0:
        if episode:
            env.reset()
        episode += 1
        m, d = u.model, u.data
        state0 = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state0, spec)
        u.physics.ctrl_log = log = []
        while steps_left > 0:
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            steps_left -= 1
            if term or trunc:
                break
        u.physics.ctrl_log = None
        segments.append((state0, np.asarray(log)))
    return env, segments


def raw_mj_step_per_s(
    seconds: float, physics_timestep: float | None = None, env_id: str = "SWCF-v0"
) -> float:
    """Plain ``mj_step`` per wall second of the SWCF-v0 model, no hydraulics, no Python:
    ``mujoco.rollout`` (C, 1 thread) replays the controls that 11 s of random-action
    SWCF-v0 recorded, from the same states — the physics work the env does."""
    from mujoco import rollout

    env, segments = record_controls(EPISODE_S, physics_timestep, env_id=env_id)
    m = env.unwrapped.model
    d = mujoco.MjData(m)
    rollout.rollout(m, d, segments[0][0], segments[0][1][:10])  # warm-up
    n = 0
    t0 = time.perf_counter()
    while True:
        for state0, ctrl in segments:
            rollout.rollout(m, d, state0, ctrl)
            n += ctrl.shape[0]
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            break
    env.close()
    return n / elapsed


def env_steps_per_s(
    env_id: str, seconds: float, backend: str | None = None, **kwargs: Any
) -> tuple[float, float]:
    """(env steps per wall s, control period s) with random actions, resets included."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    if backend is not None:
        env.unwrapped.physics.backend = backend
    env.action_space.seed(0)
    for _ in range(5):  # warm-up (numba kernel load, caches)
        env.step(env.action_space.sample())
    n = 0
    t0 = time.perf_counter()
    while True:
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        n += 1
        if term or trunc:
            env.reset()
            if backend is not None:
                env.unwrapped.physics.backend = backend
        if n % 20 == 0 and time.perf_counter() - t0 >= seconds:
            break
    rate = n / (time.perf_counter() - t0)
    dt = float(env.unwrapped.dt)
    env.close()
    return rate, dt


def hydraulics_us_per_substep(steps: int = 2000) -> float:
    """µs per :meth:`CylinderBank.step` call (six cylinders, the plain-Python
    :func:`~swcf_env.hydraulics.bank.hydraulic_substep` with its sub-cycles)."""
    from swcf_env.hydraulics import CylinderBank

    bank = CylinderBank(ASSUMPTIONS.timestep)
    rng = np.random.default_rng(0)
    u = rng.uniform(-2.0, 2.0, 6)
    v = rng.uniform(-0.05, 0.05, 6)
    bank.step(u, v)
    t0 = time.perf_counter()
    for _ in range(steps):
        bank.step(u, v)
    return (time.perf_counter() - t0) / steps * 1e6


def loop_overhead_us(backend: str, seconds: float, n_sub: int = 200) -> float:
    """In-loop cost of one substep of ``backend`` over plain ``mj_step``, µs, on one and
    the same trajectory: the Python driver records ``n_sub`` steps' ``ctrl`` from a
    random-action state; then ``backend`` runs them from that state and
    ``mujoco.rollout`` replays the recorded controls; the difference per substep."""
    from mujoco import rollout

    env = gym.make("SWCF-v0")
    env.reset(seed=0)
    env.action_space.seed(0)
    u = env.unwrapped
    p, m, d = u.physics, u.model, u.data
    for _ in range(20):
        env.step(env.action_space.sample())
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, s0, spec)
    bank0 = p.bank.state_array()
    p.target_angle[:] = np.clip(p.target_angle + 0.05, p.angle_min, p.angle_max)
    p.ctrl_log = log = []
    p.advance(n_sub, "stroke")
    p.ctrl_log = None
    ctrl = np.asarray(log)
    p.backend = backend
    t_loop: list[float] = []
    t_raw: list[float] = []
    t_end = time.perf_counter() + seconds
    while time.perf_counter() < t_end or len(t_loop) < 3:
        mujoco.mj_setState(m, d, s0, spec)
        p.bank.load_state_array(bank0)
        t0 = time.perf_counter()
        p.advance(n_sub, "stroke")
        t1 = time.perf_counter()
        rollout.rollout(m, d, s0, ctrl)
        t2 = time.perf_counter()
        t_loop.append(t1 - t0)
        t_raw.append(t2 - t1)
    env.close()
    return (statistics.median(t_loop) - statistics.median(t_raw)) / n_sub * 1e6


def timed_episode(
    env: gym.Env, obs: np.ndarray, act: Callable[[np.ndarray], Any]
) -> tuple[float, float, int, dict[str, Any]]:
    """Step ``env`` from ``obs`` with ``act(obs) -> action`` until the episode ends.

    :returns: wall time of the episode (s), the part spent in ``act`` (s), the control
        steps, and the last step's ``info``.
    """
    t_pol, n = 0.0, 0
    t0 = time.perf_counter()
    while True:
        ta = time.perf_counter()
        action = act(obs)
        t_pol += time.perf_counter() - ta
        obs, _, term, trunc, info = env.step(action)
        n += 1
        if term or trunc:
            return time.perf_counter() - t0, t_pol, n, info


def pid_episode(max_repeats: int, **extra_kwargs: Any) -> dict[str, Any]:
    """Wall time of one 11 s PID crossing of the 300 mm step (``agents.policies``), env
    keywords of the policy plus ``extra_kwargs``.

    Falls back to a labelled stand-in (valve mode, frame_skip 10, P control on the leg
    angles toward the reset pose) if :class:`agents.policies.PIDPolicy` is missing.
    """
    try:
        from agents.policies import PIDPolicy
    except ImportError:
        PIDPolicy = None  # noqa: N806
    kwargs: dict[str, Any] = (
        dict(PIDPolicy.env_kwargs)
        if PIDPolicy is not None
        else {"action_mode": "valve", "frame_skip": 10}
    )
    kwargs.update(extra_kwargs)
    ts = kwargs.get("physics_timestep") or ASSUMPTIONS.timestep
    if "frame_skip" in kwargs:  # frame_skip counts physics timesteps: keep the policy's period
        kwargs["frame_skip"] = int(round(kwargs["frame_skip"] * ASSUMPTIONS.timestep / ts))
    dt = kwargs.get("frame_skip", 20) * ts
    env = gym.make("SWCF-v0", max_episode_steps=int(round(EPISODE_S / dt)), **kwargs)
    layout = env.unwrapped.observation_layout
    policy = PIDPolicy(env) if PIDPolicy is not None else None
    replay = pid_physics_floor_s(env, policy, layout)
    walls, env_s, pol_s, floors, ratios, steps, success = [], [], [], [], [], 0, None
    for _ in range(max_repeats):  # A (episode), B (its physics alone), A, B, …
        obs, _ = env.reset(seed=0)
        target = obs[layout.leg_angles].copy()
        if policy is not None:
            policy.reset()

        def act(o: np.ndarray, target: np.ndarray = target) -> Any:
            if policy is not None:
                return policy.predict(o)[0]
            # stand-in: per-step P controller on the leg angles
            return np.clip(5.0 * (target - o[layout.leg_angles]), -1.0, 1.0)

        wall, t_pol, n, info = timed_episode(env, obs, act)
        floor = replay()
        walls.append(wall)
        floors.append(floor)
        ratios.append(wall / floor)
        pol_s.append(t_pol)
        env_s.append(wall - t_pol)
        steps = n
        metrics = info.get("episode_metrics") or {}
        success = metrics.get("success")
    env.close()
    return {
        "physics_floor_s": summary(floors),
        "wall_over_floor": summary(ratios),
        "policy": "agents.policies.PIDPolicy" if policy is not None else "pending: stand-in",
        "label": (
            "PIDPolicy (paper gains), valve mode, frame_skip 10"
            if policy is not None
            else "STAND-IN (PIDPolicy pending): valve mode, frame_skip 10, P control on leg angles"
        ),
        "env_kwargs": kwargs,
        "steps": steps,
        "success": success,
        "wall_s": summary(walls),
        "env_s": summary(env_s),
        "policy_s": summary(pol_s),
    }


def pid_physics_floor_s(env: Any, policy: Any, layout: Any) -> Callable[[], float]:
    """A timer of plain ``mj_step`` for one PID episode (seed 0): the episode is run once
    with its controls recorded (Python driver); the returned function replays them with
    ``mujoco.rollout`` (C, no Python, no hydraulics) from the same state and returns the
    wall s — what the physics alone costs, the floor under ``pid_episode_wall_s``."""
    from mujoco import rollout

    u = env.unwrapped
    obs, _ = env.reset(seed=0)
    target = obs[layout.leg_angles].copy()
    if policy is not None:
        policy.reset()
    m, d = u.model, u.data
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    u.physics.ctrl_log = log = []
    while True:
        if policy is not None:
            action, _ = policy.predict(obs)
        else:
            action = np.clip(5.0 * (target - obs[layout.leg_angles]), -1.0, 1.0)
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            break
    u.physics.ctrl_log = None
    ctrl = np.asarray(log)
    d2 = mujoco.MjData(m)
    rollout.rollout(m, d2, state0, ctrl[:10])  # warm-up

    def replay() -> float:
        t0 = time.perf_counter()
        rollout.rollout(m, d2, state0, ctrl)
        return time.perf_counter() - t0

    return replay


def ppo_fps(env_id: str, total_steps: int, seed: int = 0) -> float:
    """SB3 PPO training env-steps per wall second (1 env, n_steps 2048, CPU, 1 torch thread)."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = gym.make(env_id)
    model = PPO("MlpPolicy", env, n_steps=2048, batch_size=64, seed=seed, device="cpu", verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=total_steps)
    fps = total_steps / (time.perf_counter() - t0)
    env.close()
    return fps


def startup_s(repeats: int = 5) -> dict[str, list[float]]:
    """Wall s of fresh processes: ``swcf --help``, ``swcf --version``, ``python -c pass``
    (the interpreter alone), the first ``gym.make("SWCF-v0")`` + ``reset`` (the whole
    process), ``swcf evaluate --model`` of a missing folder (exit 2, the whole process),
    and ``import swcf_env`` timed inside a fresh interpreter."""
    import shutil
    import subprocess

    swcf = shutil.which("swcf") or str(Path(sys.executable).with_name("swcf"))
    probe = "import time; t = time.perf_counter(); import swcf_env; print(time.perf_counter() - t)"
    make_reset = "import gymnasium as gym, swcf_env; gym.make('SWCF-v0').reset(seed=0)"
    missing = str(Path(tempfile.gettempdir()) / "swcf-benchmark-no-such-run")
    keys = ("swcf_help", "swcf_version", "python_bare", "import_swcf_env", "first_make_reset",
            "evaluate_missing_model")  # fmt: skip
    out: dict[str, list[float]] = {k: [] for k in keys}

    def wall(cmd: list[str], returncode: int = 0) -> float:
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, check=False, capture_output=True)
        if proc.returncode != returncode:
            raise RuntimeError(f"{cmd} exited {proc.returncode}: {proc.stderr[-500:]!r}")
        return time.perf_counter() - t0

    for _ in range(repeats):
        out["swcf_help"].append(wall([swcf, "--help"]))
        out["swcf_version"].append(wall([swcf, "--version"]))
        out["python_bare"].append(wall([sys.executable, "-c", "pass"]))
        out["first_make_reset"].append(wall([sys.executable, "-c", make_reset]))
        out["evaluate_missing_model"].append(wall([swcf, "evaluate", "--model", missing], 2))
        proc = subprocess.run(
            [sys.executable, "-c", probe], check=True, capture_output=True, text=True
        )
        out["import_swcf_env"].append(float(proc.stdout.strip()))
    return out


def ppo_fps_vec(kind: str, total_steps: int, seed: int = 0) -> float:
    """SB3 PPO training env-steps/s on SWCF-v0 with ``kind`` = ``dummy1`` (1 env, n_steps
    1024), ``subproc2`` or ``swcf_vector2`` (2 envs, n_steps 512): batch 64, CPU, 1 thread."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    torch.set_num_threads(1)
    make = lambda: gym.make("SWCF-v0")  # noqa: E731
    if kind == "dummy1":
        venv, n_steps = DummyVecEnv([make]), 1024
    elif kind == "subproc2":
        venv, n_steps = SubprocVecEnv([make, make]), 512
    elif kind == "swcf_vector2":
        from agents.vec_env import SWCFSB3VecEnv

        venv, n_steps = SWCFSB3VecEnv("SWCF-v0", 2), 512
    else:
        raise ValueError(f"kind must be dummy1, subproc2 or swcf_vector2, got {kind!r}")
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=64, seed=seed, device="cpu")
    t0 = time.perf_counter()
    model.learn(total_timesteps=total_steps)
    fps = model.num_timesteps / (time.perf_counter() - t0)
    venv.close()
    return fps


def vector_rate(venv: Any, seconds: float) -> float:
    """Env-steps/s of a vector env with random actions (autoresets included); closes it."""
    num = int(venv.num_envs)
    venv.reset(seed=0)
    venv.action_space.seed(0)
    for _ in range(5):
        venv.step(venv.action_space.sample())
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        venv.step(venv.action_space.sample())
        n += num
    rate = n / (time.perf_counter() - t0)
    venv.close()
    return rate


def vec_rates(seconds: float) -> tuple[float, float]:
    """(env-steps/s of 1 env, of ``make_vec`` async with 2 envs), random actions."""
    return tuple(  # type: ignore[return-value]
        vector_rate(
            gym.make_vec("swcf_env:SWCF-v0", num_envs=num, vectorization_mode=mode), seconds
        )
        for num, mode in ((1, "sync"), (2, "async"))
    )


class _StampStep(gym.Wrapper):
    """Puts the worker's ``perf_counter`` at the start and end of ``env.step`` into the
    info (``_t0``, ``_t1``, s): the clock is system-wide, so the parent can place the
    worker's step inside its own ``step_async``/``step_wait``."""

    def step(self, action: Any) -> tuple:
        t0 = time.perf_counter()
        out = self.env.step(action)
        out[4]["_t0"], out[4]["_t1"] = t0, time.perf_counter()
        return out


def vec_async_parts_us(seconds: float) -> dict[str, float]:
    """Where a ``make_vec(..., "async")`` step of 2 envs spends its time, µs (medians):
    ``step`` (parent, ``step_async`` + ``step_wait``), ``worker_step`` (``env.step`` in
    a worker), ``dispatch`` (parent's ``step_async`` start → the later worker's start:
    pickling, pipe, wake-up) and ``collect`` (the later worker's end → ``step_wait``
    returns: pickled results, wake-up, info merging, observation copy)."""
    venv = gym.make_vec(
        "swcf_env:SWCF-v0", num_envs=2, vectorization_mode="async", wrappers=[_StampStep]
    )
    venv.reset(seed=0)
    venv.action_space.seed(0)
    rows = []
    t_end = time.perf_counter() + seconds
    while time.perf_counter() < t_end or len(rows) < 20:
        a = venv.action_space.sample()
        s0 = time.perf_counter()
        venv.step_async(a)
        _, _, _, _, info = venv.step_wait()
        s1 = time.perf_counter()
        m0, m1 = info.get("__t0"), info.get("__t1")
        if m0 is not None and m1 is not None and m0.all() and m1.all():  # no autoreset step
            t0, t1 = info["_t0"], info["_t1"]
            rows.append((s1 - s0, float(np.mean(t1 - t0)), t0.max() - s0, s1 - t1.max()))
    venv.close()
    med = np.median(np.asarray(rows), axis=0) * 1e6
    return dict(zip(("step", "worker_step", "dispatch", "collect"), med.tolist(), strict=True))


def swcf_vector_rate(seconds: float, num_envs: int = 2) -> float:
    """Env-steps/s of :class:`swcf_env.vector.SWCFVectorEnv` (sub-env 0 in this process,
    the other in a worker over shared memory), random actions, autoresets included."""
    from swcf_env.vector import SWCFVectorEnv

    return vector_rate(SWCFVectorEnv("SWCF-v0", num_envs=num_envs), seconds)


def _process_worker(seconds: float, queue: Any) -> None:
    """Child of :func:`independent_processes_rate`: one env, random actions."""
    rate, _ = env_steps_per_s("SWCF-v0", seconds)
    queue.put(rate)


def independent_processes_rate(k: int, seconds: float) -> float:
    """Summed env-steps/s of ``k`` processes each stepping its own SWCF-v0 (no lockstep,
    no pipes per step): the ceiling any vector env can reach on this machine."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_process_worker, args=(seconds, queue)) for _ in range(k)]
    for p in procs:
        p.start()
    rates = [queue.get() for _ in procs]
    for p in procs:
        p.join()
    return float(sum(rates))


# --------------------------------------------------------------------------- the run
def run_startup(runs: dict[str, list[float]], log: Callable[[str], None] = print) -> None:
    """Append the ``startup_s.*`` rows to ``runs``."""
    log("start-up: swcf --help / --version, import swcf_env, first make + reset, a bad path")
    for key, values in startup_s().items():
        runs.setdefault(f"startup_s.{key}", []).extend(values)


def run_ppo_vec(
    runs: dict[str, list[float]], steps: int, repeats: int, log: Callable[[str], None] = print
) -> None:
    """Append the ``ppo_fps_vec.*`` rows (interleaved rounds) and their ratios to ``runs``."""
    for r in range(repeats):
        log(f"PPO with vector envs {r + 1}/{repeats}: dummy1, subproc2, swcf_vector2")
        fps = {}
        for k in ("dummy1", "subproc2", "swcf_vector2"):
            fps[k] = ppo_fps_vec(k, steps, seed=r)
            log(f"  {k}: {fps[k]:.0f} env-steps/s")
        for k, v in fps.items():
            runs.setdefault(f"ppo_fps_vec.{k}", []).append(v)
        runs.setdefault("ppo_fps_vec.subproc2_over_dummy1", []).append(
            fps["subproc2"] / fps["dummy1"]
        )
        runs.setdefault("ppo_fps_vec.swcf_vector2_over_dummy1", []).append(
            fps["swcf_vector2"] / fps["dummy1"]
        )
        runs.setdefault("ppo_fps_vec.swcf_vector2_over_subproc2", []).append(
            fps["swcf_vector2"] / fps["subproc2"]
        )


def run_only(groups: list[str], ppo_steps: int, repeats: int, out_dir: Path) -> Path:
    """Run only ``groups`` (``startup``, ``ppo_vec``); write ``results_only.json`` and
    ``results_only.md`` into ``out_dir`` (the full suite's files are left as they are)."""
    t0 = time.perf_counter()
    runs: dict[str, list[float]] = {}
    if "startup" in groups:
        run_startup(runs)
    if "ppo_vec" in groups:
        run_ppo_vec(runs, ppo_steps, repeats)
    res = {
        "machine": machine_info(),
        "groups": groups,
        "settings": {"ppo_steps": ppo_steps, "repeats": repeats},
        "results": {k: summary(v) for k, v in runs.items()},
        "wall_s_total": time.perf_counter() - t0,
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "results_only.json").write_text(json.dumps(res, indent=2) + "\n")
    lines = [
        f"# Partial benchmark run (`python -m benchmarks.run --only {','.join(groups)}`)",
        "",
        f"Load average at start: {res['machine']['load_average_at_start']}; "
        f"{res['wall_s_total']:.0f} s.",
        "",
        "| measurement | median | [min – max] |",
        "|---|---|---|",
    ]
    for k, v in res["results"].items():
        lines.append(f"| `{k}` | {_fmt(v['median'])} | [{_fmt(v['min'])} – {_fmt(v['max'])}] |")
    md = out_dir / "results_only.md"
    md.write_text("\n".join(lines) + "\n")
    print(md.read_text())
    return md


def run_suite(
    repeats: int = 3,
    seconds: float = 2.0,
    ppo_steps: int = 20_000,
    ppo_repeats: int | None = None,
    log: Callable[[str], None] = print,
    ppo_vec_steps: int = 10_000,
) -> dict[str, Any]:
    """Measure everything (module docstring); return the results dict."""
    t_start = time.perf_counter()
    res: dict[str, Any] = {"machine": machine_info()}
    res["settings"] = {
        "repeats": repeats,
        "seconds_per_measurement": seconds,
        "ppo_steps": ppo_steps,
        "ppo_repeats": ppo_repeats or repeats,
        "ppo_vec_steps": ppo_vec_steps,
    }
    runs: dict[str, list[float]] = {}

    def add(key: str, value: float) -> None:
        runs.setdefault(key, []).append(float(value))

    for r in range(repeats):
        log(f"round {r + 1}/{repeats}: raw mj_step, SWCF, Ant")
        raw1 = raw_mj_step_per_s(seconds)
        add("raw_mj_step_per_s", raw1)
        rawf = raw_mj_step_per_s(seconds, env_id="SWCF-Forest-v1")
        add("raw_mj_step_per_s.forest", rawf)
        for name, env_id, kw in (
            ("stroke", "SWCF-v0", {"action_mode": "stroke"}),
            ("valve", "SWCF-v0", {"action_mode": "valve"}),
            ("forest", "SWCF-Forest-v1", {}),
        ):
            rate, dt = env_steps_per_s(env_id, seconds, **kw)
            add(f"swcf_steps_per_s.{name}", rate)
            add(f"swcf_realtime_factor.{name}", rate * dt)
            raw = rawf if name == "forest" else raw1
            add(f"physics_efficiency.{name}", rate * dt / (raw * ASSUMPTIONS.timestep))
        with model_default("DEFAULT_EXPLICIT_PAIRS", False):  # the broad phase instead
            add("raw_mj_step_per_s.broad_phase", raw_mj_step_per_s(seconds))
        rate, dt = env_steps_per_s("SWCF-v0", seconds, backend="python")
        add("swcf_steps_per_s.stroke_python_loop", rate)
        add("physics_efficiency.stroke_python_loop", rate * dt / (raw1 * ASSUMPTIONS.timestep))
        add("swcf_realtime_factor.stroke_python_loop", rate * dt)
        # the 2 ms physics timestep
        raw2 = raw_mj_step_per_s(seconds, physics_timestep=0.002)
        add("raw_mj_step_per_s.timestep_2ms", raw2)
        rate, dt = env_steps_per_s("SWCF-v0", seconds, physics_timestep=0.002)
        add("swcf_steps_per_s.stroke_2ms", rate)
        add("swcf_realtime_factor.stroke_2ms", rate * dt)
        add("physics_efficiency.stroke_2ms", rate * dt / (raw2 * 0.002))
        # the ellipsoid tyre
        with tyre_shape("ellipsoid"):
            rawe = raw_mj_step_per_s(seconds)
            add("raw_mj_step_per_s.ellipsoid", rawe)
            rate, dt = env_steps_per_s("SWCF-v0", seconds)
            add("swcf_steps_per_s.stroke_ellipsoid", rate)
            add("swcf_realtime_factor.stroke_ellipsoid", rate * dt)
            add("physics_efficiency.stroke_ellipsoid", rate * dt / (rawe * ASSUMPTIONS.timestep))
            raw2e = raw_mj_step_per_s(seconds, physics_timestep=0.002)
            rate, dt = env_steps_per_s("SWCF-v0", seconds, physics_timestep=0.002)
            add("raw_mj_step_per_s.ellipsoid_2ms", raw2e)
            add("swcf_steps_per_s.stroke_ellipsoid_2ms", rate)
            add("swcf_realtime_factor.stroke_ellipsoid_2ms", rate * dt)
            add("physics_efficiency.stroke_ellipsoid_2ms", rate * dt / (raw2e * 0.002))
        ant, ant_dt = env_steps_per_s("Ant-v5", seconds)
        add("ant_v5_steps_per_s", ant)
        add("ant_v5_realtime_factor", ant * ant_dt)
        add("hydraulics_us_per_substep", hydraulics_us_per_substep())
        for b in ("numba", "python"):
            from swcf_env.coupling import compiled_callback

            if b == "numba" and compiled_callback() is None:
                continue
            add(f"loop_overhead_us_per_substep.{b}", loop_overhead_us(b, 0.5 * seconds))

    log("PID crossing episodes (1 ms and 2 ms physics timestep)")
    res["pid_episode"] = pid_episode(repeats)
    res["pid_episode_2ms"] = pid_episode(repeats, physics_timestep=0.002)

    log("vector env: 1 env vs make_vec async 2 envs")
    for _ in range(repeats):
        one, two = vec_rates(seconds)
        add("vec_steps_per_s.1env", one)
        add("vec_steps_per_s.2envs_async", two)
        add("vec_speedup_2envs", two / one)
        custom = swcf_vector_rate(seconds)
        add("vec_steps_per_s.2envs_swcf_vector", custom)
        add("vec_speedup_2envs.swcf_vector", custom / one)
        for part, us in vec_async_parts_us(seconds).items():
            add(f"vec_async_parts_us.{part}", us)
        p1 = independent_processes_rate(1, seconds)
        p2 = independent_processes_rate(2, seconds)
        add("independent_processes_speedup_2", p2 / p1)

    run_startup(runs, log)
    run_ppo_vec(runs, ppo_vec_steps, ppo_repeats or repeats, log)

    n_ppo = ppo_repeats or repeats
    for r in range(n_ppo):
        log(f"PPO {r + 1}/{n_ppo}: SWCF-v0 and Ant-v5, {ppo_steps} steps each")
        fs = ppo_fps("SWCF-v0", ppo_steps, seed=r)
        fa = ppo_fps("Ant-v5", ppo_steps, seed=r)
        add("ppo_fps_swcf", fs)
        add("ppo_fps_ant", fa)
        add("ppo_fps_ratio", fs / fa)

    res["results"] = {k: summary(v) for k, v in runs.items()}
    med = {k: v["median"] for k, v in res["results"].items()}
    pid_wall = res["pid_episode"]["wall_s"]["median"]
    headline = {
        "raw_mj_step_per_s": med["raw_mj_step_per_s"],
        "swcf_steps_per_s": med["swcf_steps_per_s.stroke"],
        "swcf_realtime_factor": med["swcf_realtime_factor.stroke"],
        "physics_efficiency": med["physics_efficiency.stroke"],
        "ant_v5_steps_per_s": med["ant_v5_steps_per_s"],
        "ant_v5_realtime_factor": med["ant_v5_realtime_factor"],
        "pid_episode_wall_s": pid_wall,
        "pid_episode_wall_s_2ms": res["pid_episode_2ms"]["wall_s"]["median"],
        "pid_episode_over_floor": res["pid_episode"]["wall_over_floor"]["median"],
        "ppo_fps_swcf": med["ppo_fps_swcf"],
        "ppo_fps_ant": med["ppo_fps_ant"],
        "ppo_fps_ratio": med["ppo_fps_ratio"],
        "vec_speedup_2envs": med["vec_speedup_2envs"],
        "hydraulics_us_per_substep": med["hydraulics_us_per_substep"],
        "swcf_help_s": med["startup_s.swcf_help"],
        "swcf_version_s": med["startup_s.swcf_version"],
        "import_swcf_env_s": med["startup_s.import_swcf_env"],
    }
    res["headline"] = headline
    res["targets"] = {}
    for name, (op, bound, what) in TARGETS.items():
        value = headline[name]
        ok = value >= bound if op == ">=" else value <= bound
        res["targets"][name] = {"value": value, "op": op, "bound": bound, "pass": ok, "what": what}
    res["wall_s_total"] = time.perf_counter() - t_start
    return res


def _fmt(x: float) -> str:
    if x >= 1000:
        return f"{x:,.0f}"
    if x >= 10:
        return f"{x:.1f}"
    return f"{x:.3f}"


def to_markdown(res: dict[str, Any]) -> str:
    """The results as a Markdown document (targets table, all measurements, machine)."""
    mach = res["machine"]
    lines = [
        "# Benchmark results (`python -m benchmarks.run` / `swcf bench`)",
        "",
        f"One process, one run; medians of {res['settings']['repeats']} interleaved rounds "
        f"(PPO: {res['settings']['ppo_repeats']}), [min – max] in brackets. Machine: "
        f"{mach['cpu']}, {mach['cores']} cores (shared; load average at start "
        f"{', '.join(f'{x:.2f}' for x in mach['load_average_at_start'] or [])}). "
        "Hydraulic loop: "
        f"{'numba control callback' if mach['numba_callback_active'] else 'Python'}.",
        "",
        "## Targets",
        "",
        "| target | value | bound | pass |",
        "|---|---|---|---|",
    ]
    for name, t in res["targets"].items():
        lines.append(
            f"| `{name}` ({t['what']}) | {_fmt(t['value'])} | {t['op']} {_fmt(t['bound'])} | "
            f"{'PASS' if t['pass'] else 'FAIL'} |"
        )
    lines += ["", "## All measurements", "", "| measurement | median | [min – max] |"]
    lines.append("|---|---|---|")
    for k, v in res["results"].items():
        lines.append(f"| `{k}` | {_fmt(v['median'])} | [{_fmt(v['min'])} – {_fmt(v['max'])}] |")
    for key in ("pid_episode", "pid_episode_2ms"):
        pe = res[key]
        lines += [
            "",
            f"## PID crossing episode (`{key}`)",
            "",
            f"{pe['label']}; env keywords {pe['env_kwargs']}; {pe['steps']} steps; "
            f"success: {pe['success']}.",
            "",
            "``physics_floor_s``: plain ``mj_step`` (mujoco.rollout) replaying the episode's "
            "recorded controls — the physics alone.",
            "",
            "| part | median s | [min – max] |",
            "|---|---|---|",
        ]
        for part in ("wall_s", "env_s", "policy_s", "physics_floor_s", "wall_over_floor"):
            s = pe[part]
            lines.append(f"| {part} | {s['median']:.3f} | [{s['min']:.3f} – {s['max']:.3f}] |")
    lines += [
        "",
        "## Machine",
        "",
        *(f"* {k}: {v}" for k, v in mach.items()),
        "",
        f"Whole run: {res['wall_s_total']:.0f} s.",
        "",
    ]
    return "\n".join(lines)


README_START = "<!-- benchmark-table:start (written by benchmarks/run.py) -->"
README_END = "<!-- benchmark-table:end -->"
"""Markers of the README block :func:`write` replaces with :func:`readme_table`."""


def readme_table(res: dict[str, Any]) -> str:
    """The README's performance table: each target with its value, bound, verdict and
    the numbers that explain it (from the same results)."""
    med = {k: v["median"] for k, v in res["results"].items()}
    t = res["targets"]
    pe, pe2 = res["pid_episode"], res["pid_episode_2ms"]
    notes = {
        "physics_efficiency": (
            f"min {_fmt(res['results']['physics_efficiency.stroke']['min'])} over the rounds; "
            f"valve mode {_fmt(med['physics_efficiency.valve'])}"
        ),
        "swcf_realtime_factor": (
            f"raw `mj_step` {_fmt(med['raw_mj_step_per_s'])}/s caps it at "
            f"{_fmt(med['raw_mj_step_per_s'] * ASSUMPTIONS.timestep)}; valve mode "
            f"{_fmt(med['swcf_realtime_factor.valve'])}; "
            f"{_fmt(med['swcf_realtime_factor.stroke_2ms'])} at 2 ms"
        ),
        "pid_episode_wall_s": (
            f"the physics alone (recorded controls, plain `mj_step`): "
            f"{pe['physics_floor_s']['median']:.2f} s"
        ),
        "pid_episode_wall_s_2ms": f"physics alone {pe2['physics_floor_s']['median']:.2f} s",
        "pid_episode_over_floor": (
            f"min {pe['wall_over_floor']['min']:.2f}; each episode followed by its replay"
        ),
        "ppo_fps_ratio": (
            f"{_fmt(med['ppo_fps_swcf'])} / {_fmt(med['ppo_fps_ant'])} fps (SWCF / Ant-v5)"
        ),
        "vec_speedup_2envs": (
            f"worker `env.step` {med['vec_async_parts_us.worker_step']:.0f} µs (one env alone "
            f"{1e6 / med['swcf_steps_per_s.stroke']:.0f} µs) + dispatch "
            f"{med['vec_async_parts_us.dispatch']:.0f} + collect "
            f"{med['vec_async_parts_us.collect']:.0f} µs; `SWCFVectorEnv` "
            f"{_fmt(med['vec_speedup_2envs.swcf_vector'])}; two independent processes "
            f"{_fmt(med['independent_processes_speedup_2'])}"
        ),
    }
    if "startup_s.python_bare" in med:
        bare = f"the bare interpreter (`python -c pass`) {med['startup_s.python_bare']:.2f} s"
        notes["swcf_help_s"] = notes["swcf_version_s"] = bare
    if "ppo_fps_vec.swcf_vector2" in med:
        notes["ppo_fps_ratio"] += (
            f"; 2 envs: SubprocVecEnv {_fmt(med['ppo_fps_vec.subproc2'])}, SWCFSB3VecEnv "
            f"{_fmt(med['ppo_fps_vec.swcf_vector2'])}, 1 env {_fmt(med['ppo_fps_vec.dummy1'])}"
        )
    lines = ["| target | value | bound | | what else the run shows |", "|---|---|---|---|---|"]
    for name, x in t.items():
        op = "≥" if x["op"] == ">=" else "≤"
        lines.append(
            f"| `{name}` ({x['what']}) | {_fmt(x['value'])} | {op} {_fmt(x['bound'])} | "
            f"{'pass' if x['pass'] else 'fail'} | {notes.get(name, '')} |"
        )
    return "\n".join(lines) + "\n"


def update_readme(readme: Path, res: dict[str, Any]) -> bool:
    """Replace the block between :data:`README_START` and :data:`README_END` in
    ``readme`` by :func:`readme_table`; False (file untouched) if the markers are not
    there."""
    if not readme.is_file():
        return False
    text = readme.read_text(encoding="utf-8")
    i, j = text.find(README_START), text.find(README_END)
    if i < 0 or j < i:
        return False
    body = text[: i + len(README_START)] + "\n" + readme_table(res) + text[j:]
    readme.write_text(body, encoding="utf-8")
    return True


def write(res: dict[str, Any], out_dir: Path) -> tuple[Path, Path]:
    """Write ``results.json`` and ``results.md`` into ``out_dir``; when ``out_dir`` is
    the repository's ``benchmarks/``, also the README's table (:func:`update_readme`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    pj, pm = out_dir / "results.json", out_dir / "results.md"
    pj.write_text(json.dumps(res, indent=2) + "\n")
    pm.write_text(to_markdown(res))
    here = Path(__file__).resolve().parent
    if out_dir.resolve() == here:
        update_readme(here.parent / "README.md", res)
    return pj, pm


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the suite (shared by ``python -m benchmarks.run`` and ``swcf bench``)."""
    parser.add_argument("--out-dir", default=str(Path(__file__).resolve().parent))
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds (≥ 3)")
    parser.add_argument("--seconds", type=float, default=2.0, help="wall s per measurement")
    parser.add_argument("--ppo-steps", type=int, default=20_000)
    parser.add_argument("--ppo-repeats", type=int, default=None, help="default: --repeats")
    parser.add_argument(
        "--ppo-vec-steps", type=int, default=10_000, help="steps per PPO vector-env run"
    )
    parser.add_argument(
        "--quick", action="store_true", help="smoke run: 1 round, 0.3 s, 2048 PPO steps"
    )
    parser.add_argument(
        "--only",
        default=None,
        help="comma-separated groups (startup, ppo_vec): run just those, write results_only.*",
    )


def run(args: argparse.Namespace) -> int:
    """Run the suite with parsed ``args``; print the Markdown; return 0."""
    if args.quick:
        args.repeats, args.seconds, args.ppo_steps, args.ppo_repeats = 1, 0.3, 2048, 1
        args.ppo_vec_steps = 2048
    if getattr(args, "only", None):
        groups = [g.strip() for g in args.only.split(",") if g.strip()]
        unknown = sorted(set(groups) - {"startup", "ppo_vec"})
        if unknown:
            print(f"--only: unknown groups {unknown}; choose startup, ppo_vec", file=sys.stderr)
            return 2
        run_only(groups, args.ppo_vec_steps, args.ppo_repeats or args.repeats, Path(args.out_dir))
        return 0
    res = run_suite(
        args.repeats,
        args.seconds,
        args.ppo_steps,
        args.ppo_repeats,
        ppo_vec_steps=args.ppo_vec_steps,
    )
    pj, pm = write(res, Path(args.out_dir))
    print(to_markdown(res))
    print(f"wrote {pj} and {pm}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m benchmarks.run``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
