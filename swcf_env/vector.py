"""A vector env for SWCF: one sub-env in this process, the others in worker processes.

:class:`SWCFVectorEnv` is a Gymnasium 1.x :class:`~gymnasium.vector.VectorEnv` (same
spaces, batching, ``NEXT_STEP`` autoreset, infos with ``_key`` masks and seeding as
``gym.make_vec(..., vectorization_mode="async")``), built for small machines where
``AsyncVectorEnv``'s per-step pipe round trips and pickling cost as much as the step:

* sub-env 0 steps in the calling process while the workers step theirs, so two envs
  need one extra process, not two;
* actions, observations, rewards, flags and the numeric info entries go through shared
  memory; only what has no fixed layout (``failure`` text, active ``faults``,
  ``episode_metrics``, reset infos, errors) is pickled through a pipe, on the steps
  that have it;
* a waiting side spins on a sequence counter for at most ``spin_s`` (default 1 ms),
  then blocks on a semaphore, so idle workers (e.g. during a policy update) sleep.

After an interrupt (``KeyboardInterrupt`` or another ``BaseException`` that is not an
``Exception``) inside ``step``, ``reset`` or ``reset_done`` the vector env does not go on
as if nothing happened: it cannot know how far sub-env 0 got (the interrupt may land
inside its physics step) nor which workers' results were read, so ``step`` and
``reset_done`` raise ``RuntimeError`` until ``reset()``, which first drains the workers
(waits for what each was told to do, discards unread results) and then resets every
sub-env; ``close()`` works at any time.  Workers ignore SIGINT: a terminal's Ctrl-C
reaches the whole process group, and only the calling process acts on it.

``gym.make_vec(..., vectorization_mode="vector_entry_point")`` cannot build it:
Gymnasium refuses that mode for specs with ``additional_wrappers`` (SWCF's
``EpisodeMetricsInfo``).  Make it directly::

    from swcf_env.vector import SWCFVectorEnv
    venv = SWCFVectorEnv("SWCF-v0", num_envs=2, action_mode="valve")

Each sub-env is ``gym.make(env_id, **env_kwargs)``, wrappers included.  See
docs/scaling.md for measurements.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import pickle
import signal
import time
import traceback
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

CMD_STEP, CMD_AUTORESET, CMD_RESET, CMD_CLOSE, CMD_NOOP = 1, 2, 3, 4, 5
_ARRAY_KEYS: tuple[tuple[str, int], ...] = (
    ("cylinder_length_m", 6),
    ("joint_angle_rad", 6),
    ("com_position_m", 3),
    ("frame_rpy_rad", 3),
    ("wheel_normal_force_n", 6),
)
_FLOAT_KEYS = (
    "x_position", "x_velocity", "course_progress_m", "reward_forward", "reward_success",
    "reward_com", "reward_tilt", "reward_effort", "reward_end_stop", "reward_tip_over",
)  # fmt: skip
STEP_INFO_KEYS: tuple[str, ...] = (
    *(k for k, _ in _ARRAY_KEYS), *_FLOAT_KEYS[:3], "obstacles_passed", "is_success",
    "action_clipped", "failure", "faults", *_FLOAT_KEYS[3:],
)  # fmt: skip
"""The keys of an ordinary ``SWCF`` step info, in the env's order (shared memory path)."""
_yield = getattr(os, "sched_yield", lambda: None)
"""Spin loops yield the core each round: on a busy machine the process being waited for
may need it."""
_N_PACKED = sum(n for _, n in _ARRAY_KEYS) + len(_FLOAT_KEYS) + 3
_STEP_KEYS_SET = frozenset(STEP_INFO_KEYS)


def is_plain_step_info(info: dict[str, Any]) -> bool:
    """True for a step info with exactly :data:`STEP_INFO_KEYS`, no failure and no
    active fault: everything else in it is numeric and travels in shared memory."""
    return (
        len(info) == len(STEP_INFO_KEYS)
        and info["failure"] is None
        and not info["faults"]
        and info.keys() == _STEP_KEYS_SET
    )


def pack_info(info: dict[str, Any], out: np.ndarray) -> None:
    """Write a plain step info's numbers into ``out`` (:data:`_N_PACKED` floats)."""
    i = 0
    for key, n in _ARRAY_KEYS:
        out[i : i + n] = info[key]
        i += n
    for key in _FLOAT_KEYS:
        out[i] = info[key]
        i += 1
    out[i] = info["is_success"]
    out[i + 1] = info["action_clipped"]
    out[i + 2] = info["obstacles_passed"]


class _Shared:
    """The shared-memory blocks of one vector env and numpy views of them."""

    def __init__(self, ctx: Any, num_envs: int, act_dim: int, obs_dim: int) -> None:
        self.sizes = (num_envs, act_dim, obs_dim)
        self.raw = {
            "actions": ctx.RawArray("d", num_envs * act_dim),
            "obs": ctx.RawArray("d", num_envs * obs_dim),
            "reward": ctx.RawArray("d", num_envs),
            "flags": ctx.RawArray("b", num_envs * 3),  # terminated, truncated, info kind
            "info": ctx.RawArray("d", num_envs * _N_PACKED),
            "seq": ctx.RawArray("q", num_envs * 5),  # see _SEQ … _MAIN_SLEEP
        }
        self.views()

    def views(self) -> None:
        n, a, o = self.sizes
        r = self.raw
        self.actions = np.frombuffer(r["actions"], np.float64).reshape(n, a)
        self.obs = np.frombuffer(r["obs"], np.float64).reshape(n, o)
        self.reward = np.frombuffer(r["reward"], np.float64)
        self.flags = np.frombuffer(r["flags"], np.int8).reshape(n, 3)
        self.info = np.frombuffer(r["info"], np.float64).reshape(n, _N_PACKED)
        self.seq = np.frombuffer(r["seq"], np.int64).reshape(n, 5)

    def __getstate__(self) -> dict[str, Any]:
        return {"sizes": self.sizes, "raw": self.raw}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.sizes, self.raw = state["sizes"], state["raw"]
        self.views()


_SEQ, _DONE, _CMD, _SLEEP, _MAIN_SLEEP = 0, 1, 2, 3, 4
"""Columns of the shared ``seq`` block: command counter, done counter, command, worker
waits (blocked on its command semaphore), main waits (blocked on the done semaphore)."""


def _worker(
    index: int, env_fn: Any, shared: _Shared, sem_cmd: Any, sem_done: Any, pipe: Any, spin_s: float
) -> None:
    """Worker loop: wait for a command, run it on the sub-env, publish the result."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the calling process's
    env = pickle.loads(env_fn)()
    seq, flags = shared.seq, shared.flags
    obs_row, info_row = shared.obs[index], shared.info[index]
    sleep_flags = seq[:, _SLEEP]
    last = 0
    while True:
        _wait_cmd(seq, index, last, sleep_flags, sem_cmd, spin_s)
        last = int(seq[index, _SEQ])
        cmd = int(seq[index, _CMD])
        try:
            if cmd == CMD_CLOSE:
                env.close()
                seq[index, _DONE] = last
                return
            if cmd == CMD_NOOP:  # a partial reset of other sub-envs
                flags[index, 2] = 0
                seq[index, _DONE] = last
                if seq[index, _MAIN_SLEEP]:
                    sem_done.release()
                continue
            if cmd == CMD_STEP:
                obs, reward, term, trunc, info = env.step(shared.actions[index])
            elif cmd == CMD_AUTORESET:
                obs, info = env.reset()
                reward, term, trunc = 0.0, False, False
            else:  # CMD_RESET: seed and options come through the pipe, tagged with the
                # command's number (an interrupted reset may have left older ones there)
                tag = -1
                while tag != last:
                    tag, seed, options = pipe.recv()
                obs, info = env.reset(seed=seed, options=options)
                reward, term, trunc = 0.0, False, False
            obs_row[:] = obs
            shared.reward[index] = reward
            plain = cmd == CMD_STEP and is_plain_step_info(info)
            flags[index, 0], flags[index, 1], flags[index, 2] = term, trunc, 0 if plain else 1
            if plain:
                pack_info(info, info_row)
            else:
                pipe.send(("info", info))
        except Exception as exc:  # noqa: BLE001 - handed to the main process, re-raised there
            flags[index, 2] = 2
            try:
                pipe.send(("error", exc))
            except Exception:  # noqa: BLE001 - an unpicklable exception: send its text
                pipe.send(("error", RuntimeError(traceback.format_exc())))
        seq[index, _DONE] = last
        if seq[index, _MAIN_SLEEP]:  # the main process sleeps on this worker
            sem_done.release()


def _wait_cmd(
    seq: np.ndarray, index: int, last: int, sleep_flags: np.ndarray, sem: Any, spin_s: float
) -> None:
    """Worker side: until the command counter moves past ``last``."""
    if seq[index, _SEQ] != last:
        return
    clock = time.perf_counter
    t_end = clock() + spin_s
    while seq[index, _SEQ] == last:
        _yield()
        if clock() > t_end:
            sleep_flags[index] = 1
            while seq[index, _SEQ] == last:
                sem.acquire(timeout=0.01)
            sleep_flags[index] = 0
            return


class _EnvFactory:
    """Picklable ``gym.make(env_id, **kwargs)``."""

    def __init__(self, env_id: str, kwargs: dict[str, Any]) -> None:
        self.env_id, self.kwargs = env_id, kwargs

    def __call__(self) -> gym.Env:
        import swcf_env  # noqa: F401  (registers the ids in a spawned worker)

        return gym.make(self.env_id, **self.kwargs)


class SWCFVectorEnv(VectorEnv):
    """``num_envs`` copies of ``gym.make(env_id, **env_kwargs)``: sub-env 0 in this
    process, sub-envs 1 … n−1 in worker processes over shared memory (module docstring).

    Autoreset: ``NEXT_STEP`` (the Gymnasium default): the step after an episode ended
    resets that sub-env and returns its first observation, reward 0 and its reset info.
    ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i`` (or ``seed[i]`` for a list).
    ``spin_s``: how long a waiting side spins before it blocks, s; ``context``: the
    :mod:`multiprocessing` start method (default: the platform's).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        env_id: str = "SWCF-v0",
        num_envs: int = 2,
        *,
        spin_s: float = 1e-3,
        context: str | None = None,
        **env_kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an int ≥ 1, got {num_envs!r}")
        if not (isinstance(spin_s, int | float) and 0.0 <= spin_s <= 1.0):
            raise ValueError(f"spin_s must be in [0, 1] s, got {spin_s!r}")
        factory = _EnvFactory(env_id, dict(env_kwargs))
        self.env = factory()
        self.num_envs = num_envs
        self.single_action_space = self.env.action_space
        self.single_observation_space = self.env.observation_space
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.metadata = {**self.env.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self.render_mode = self.env.render_mode
        self.spin_s = float(spin_s)
        act_dim = int(np.prod(self.single_action_space.shape))
        obs_dim = int(np.prod(self.single_observation_space.shape))
        ctx = mp.get_context(context)
        self._shared = sh = _Shared(ctx, num_envs, act_dim, obs_dim)
        self._sem_cmd = [ctx.Semaphore(0) for _ in range(num_envs)]
        self._sem_done = [ctx.Semaphore(0) for _ in range(num_envs)]
        self._pipes: list[Any] = [None]
        self._procs: list[Any] = [None]
        blob = pickle.dumps(factory)
        for i in range(1, num_envs):
            here, there = ctx.Pipe()
            p = ctx.Process(
                target=_worker,
                args=(i, blob, sh, self._sem_cmd[i], self._sem_done[i], there, self.spin_s),
                daemon=True,
                name=f"SWCFVectorEnv-worker-{i}",
            )
            p.start()
            there.close()
            self._pipes.append(here)
            self._procs.append(p)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._seq = 0
        self._interrupted: str | None = None
        """The call an interrupt stopped (``"step"`` …) until ``reset()`` drains."""
        self.closed = False

    # ------------------------------------------------------------------ protocol
    def _send(self, cmds: list[int]) -> None:
        """Post command ``cmds[i]`` to each worker ``i ≥ 1`` under a new number."""
        self._seq += 1
        self._post(cmds)

    def _post(self, cmds: list[int]) -> None:
        """Post command ``cmds[i]`` to each worker ``i ≥ 1`` under the number ``_seq``
        (after its data is in)."""
        seq = self._shared.seq
        for i in range(1, self.num_envs):
            seq[i, _CMD] = cmds[i]
            seq[i, _SEQ] = self._seq
            if seq[i, _SLEEP] == 1:
                self._sem_cmd[i].release()

    def _collect(self, i: int) -> Any:
        """Wait for worker ``i``'s result; return its pipe message if it sent one."""
        seq = self._shared.seq
        if seq[i, _DONE] != self._seq:
            clock = time.perf_counter
            t_end = clock() + self.spin_s
            while seq[i, _DONE] != self._seq:
                _yield()
                if clock() > t_end:
                    seq[i, _MAIN_SLEEP] = 1
                    while seq[i, _DONE] != self._seq:
                        self._sem_done[i].acquire(timeout=0.01)
                        if not self._procs[i].is_alive() and seq[i, _DONE] != self._seq:
                            raise RuntimeError(f"SWCFVectorEnv worker {i} died")
                    seq[i, _MAIN_SLEEP] = 0
                    break
        kind = int(self._shared.flags[i, 2])
        if kind == 0:
            return None
        tag, payload = self._pipes[i].recv()
        if tag == "error":
            raise payload
        return payload

    # ------------------------------------------------------------------ VectorEnv API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-env (``seed`` + i each, or a list of seeds); after an interrupt,
        drain the workers first (module docstring)."""
        self._check_open(resetting=True)
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(
                    f"seed list must have num_envs={self.num_envs} entries, got {len(seeds)}"
                )
        if self._interrupted is not None:
            self._drain()
        with self._interruptible("reset"):
            return self._reset(seeds, options)

    def _reset(
        self, seeds: list[int | None], options: dict[str, Any] | None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        self._seq += 1
        for i in range(1, self.num_envs):
            self._pipes[i].send((self._seq, seeds[i], options))
        self._post([CMD_RESET] * self.num_envs)
        sh = self._shared
        errors: list[Exception] = []
        infos: dict[str, Any] = {}
        try:
            obs0, info0 = self.env.reset(seed=seeds[0], options=options)
            infos = self._add_info({}, info0, 0)
            sh.obs[0] = obs0
        except Exception as exc:  # noqa: BLE001 - drain every worker first, then raise
            errors.append(exc)
        for i in range(1, self.num_envs):
            try:
                infos = self._add_info(infos, self._collect(i), i)
            except Exception as exc:  # noqa: BLE001 - collect every worker, then raise
                errors.append(exc)
        if errors:
            raise errors[0]
        self._autoreset[:] = False
        return sh.obs.copy(), infos

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env (``NEXT_STEP`` autoreset) and batch the results."""
        self._check_open()
        n = self.num_envs
        actions = np.asarray(actions)
        if actions.shape[0] != n:
            raise ValueError(f"actions must have num_envs={n} rows, got shape {actions.shape}")
        with self._interruptible("step"):
            return self._step(actions)

    def _step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        sh = self._shared
        n = self.num_envs
        auto = self._autoreset
        if n > 1:
            sh.actions[1:] = actions[1:].reshape(n - 1, -1)
            self._send([CMD_AUTORESET if a else CMD_STEP for a in auto.tolist()])
        errors: list[Exception] = []
        extra: list[tuple[int, dict[str, Any]]] = []
        try:
            if auto[0]:
                obs0, info0 = self.env.reset()
                r0, t0, tr0 = 0.0, False, False
            else:
                obs0, r0, t0, tr0, info0 = self.env.step(actions[0])
            sh.obs[0] = obs0
            sh.reward[0] = r0
            sh.flags[0, 0], sh.flags[0, 1] = t0, tr0
            plain0 = not auto[0] and is_plain_step_info(info0)
            if plain0:
                pack_info(info0, sh.info[0])
            else:
                extra.append((0, info0))
        except Exception as exc:  # noqa: BLE001 - drain every worker first, then raise
            errors.append(exc)
        failed = [False] * n
        for i in range(1, n):
            try:
                msg = self._collect(i)
            except Exception as exc:  # noqa: BLE001 - collect every worker, then raise
                errors.append(exc)
                failed[i] = True
                continue
            if msg is not None:
                extra.append((i, msg))
        if errors:
            # Workers that did step keep their episode bookkeeping (their next step
            # autoresets if this one ended the episode); the failed ones are unchanged.
            for i in range(1, n):
                if not failed[i]:
                    self._autoreset[i] = bool(sh.flags[i, 0] or sh.flags[i, 1])
            raise errors[0]
        terminated = sh.flags[:, 0].astype(bool)
        truncated = sh.flags[:, 1].astype(bool)
        plain = np.ones(n, dtype=bool)
        for i, _ in extra:
            plain[i] = False
        infos = self._plain_infos(plain) if plain.any() else {}
        for i, info in extra:
            infos = self._add_info(infos, info, i)
        self._autoreset = terminated | truncated
        return sh.obs.copy(), sh.reward.copy(), terminated, truncated, infos

    def reset_done(self, mask: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the sub-envs where ``mask`` is True now (unseeded, as an autoreset), so a
        caller can autoreset in the same step (SB3's convention); the others keep their
        state. Returns every row's current observation and the reset rows' infos."""
        self._check_open()
        mask = np.asarray(mask, dtype=bool).reshape(self.num_envs)
        with self._interruptible("reset_done"):
            return self._reset_done(mask)

    def _reset_done(self, mask: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        sh = self._shared
        if self.num_envs > 1:
            self._send([CMD_AUTORESET if m else CMD_NOOP for m in mask.tolist()])
        errors: list[Exception] = []
        infos: dict[str, Any] = {}
        if mask[0]:
            try:
                obs0, info0 = self.env.reset()
                sh.obs[0] = obs0
                infos = self._add_info(infos, info0, 0)
            except Exception as exc:  # noqa: BLE001 - drain every worker first, then raise
                errors.append(exc)
        for i in range(1, self.num_envs):
            try:
                msg = self._collect(i)
            except Exception as exc:  # noqa: BLE001 - collect every worker, then raise
                errors.append(exc)
                continue
            if mask[i] and msg is not None:
                infos = self._add_info(infos, msg, i)
        self._autoreset[mask] = False
        if errors:
            raise errors[0]
        return sh.obs.copy(), infos

    def _plain_infos(self, rows: np.ndarray) -> dict[str, Any]:
        """The batched infos of the sub-envs ``rows`` (bool mask) with plain step infos,
        laid out as :meth:`VectorEnv._add_info` lays them out (zeros and mask False
        elsewhere)."""
        n = self.num_envs
        packed = self._shared.info
        every = bool(rows.all())
        infos: dict[str, Any] = {}
        col = 0
        values: dict[str, Any] = {}
        for key, k in _ARRAY_KEYS:
            values[key] = packed[:, col : col + k].copy()
            col += k
        for key in _FLOAT_KEYS:
            values[key] = packed[:, col].copy()
            col += 1
        values["is_success"] = packed[:, col] != 0.0
        values["action_clipped"] = packed[:, col + 1].astype(int)
        values["obstacles_passed"] = packed[:, col + 2].astype(int)
        none = np.full(n, None, dtype=object)
        faults = np.full(n, None, dtype=object)
        for i in np.flatnonzero(rows).tolist():
            faults[i] = []
        values["failure"], values["faults"] = none, faults
        mask = rows.copy()
        for key in STEP_INFO_KEYS:
            arr = values[key]
            if not every and arr.dtype != object:
                arr[~rows] = 0
            infos[key] = arr
            infos[f"_{key}"] = mask.copy()
        return infos

    def _check_open(self, resetting: bool = False) -> None:
        if self.closed:
            raise RuntimeError("SWCFVectorEnv is closed")
        if self._interrupted is not None and not resetting:
            raise RuntimeError(
                f"SWCFVectorEnv.{self._interrupted}() was interrupted, so the sub-envs' "
                "states are unknown: call reset() (it drains the workers first) or close()"
            )

    @contextlib.contextmanager
    def _interruptible(self, call: str) -> Any:
        """Mark the env interrupted when ``call`` ends by a ``BaseException`` that is not
        an ``Exception`` (KeyboardInterrupt, SystemExit …); errors drain as they go."""
        try:
            yield
        except Exception:
            raise
        except BaseException:
            self._interrupted = call
            raise

    def _drain(self, timeout_s: float = 60.0) -> None:
        """Wait until every worker has done the last command posted to it and discard its
        unread results; raise RuntimeError (the env stays interrupted) when a worker died
        or does not answer within ``timeout_s``."""
        seq = self._shared.seq
        for i in range(1, self.num_envs):
            t_end = time.perf_counter() + timeout_s
            seq[i, _MAIN_SLEEP] = 1
            while seq[i, _DONE] != seq[i, _SEQ]:
                if not self._procs[i].is_alive():
                    raise RuntimeError(
                        f"SWCFVectorEnv worker {i} died after an interrupt: close() this "
                        "vector env and make a new one"
                    )
                if time.perf_counter() > t_end:
                    raise RuntimeError(
                        f"SWCFVectorEnv worker {i} did not finish its command within "
                        f"{timeout_s} s after an interrupt: close() this vector env"
                    )
                self._sem_done[i].acquire(timeout=0.01)
            seq[i, _MAIN_SLEEP] = 0
            while self._sem_done[i].acquire(block=False):
                pass
            while self._pipes[i].poll():
                self._pipes[i].recv()
        self._interrupted = None

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the workers and close every sub-env (safe to call twice)."""
        if getattr(self, "closed", True):
            return
        self.closed = True
        if self.num_envs > 1:
            with contextlib.suppress(Exception):
                self._send([CMD_CLOSE] * self.num_envs)
            for p in self._procs[1:]:
                p.join(timeout=5.0)
                if p.is_alive():
                    p.terminate()
                    p.join(timeout=1.0)
            for pipe in self._pipes[1:]:
                pipe.close()
        self.env.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()
