"""SWCFVectorEnv (swcf_env/vector.py) behaves like Gymnasium's SyncVectorEnv.

Same sub-envs, seeds and actions: identical observations, rewards, termination and
truncation flags and infos (keys, ``_key`` masks, dtypes, values) across episode ends
and NEXT_STEP autoresets; errors in a worker reach the caller; close is idempotent.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import swcf_env  # noqa: F401  (registers the envs)
from swcf_env.vector import STEP_INFO_KEYS, SWCFVectorEnv

KW = {"max_episode_steps": 25}  # short episodes: truncations and autoresets in the test


def _assert_infos_equal(got: dict, want: dict, where: str) -> None:
    assert set(got) == set(want), f"{where}: keys {sorted(set(got) ^ set(want))}"
    for k, w in want.items():
        g = got[k]
        if isinstance(w, dict):
            _assert_infos_equal(g, w, f"{where}/{k}")
            continue
        assert isinstance(g, np.ndarray) and g.dtype == w.dtype, f"{where}/{k}: {g!r} vs {w!r}"
        assert g.shape == w.shape, f"{where}/{k}"
        if w.dtype == object:
            assert [repr(x) for x in g] == [repr(x) for x in w], f"{where}/{k}"
        else:
            np.testing.assert_array_equal(g, w, err_msg=f"{where}/{k}")


def _sync(n: int, **kw: object) -> SyncVectorEnv:
    return SyncVectorEnv([lambda: gym.make("SWCF-v0", **KW, **kw)] * n)


@pytest.mark.parametrize("num_envs", [1, 3])
def test_matches_sync_vector_env_across_autoresets(num_envs: int) -> None:
    ref = _sync(num_envs)
    venv = SWCFVectorEnv("SWCF-v0", num_envs=num_envs, **KW)
    try:
        assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        assert venv.action_space == ref.action_space
        assert venv.observation_space == ref.observation_space
        o1, i1 = venv.reset(seed=11)
        o2, i2 = ref.reset(seed=11)
        np.testing.assert_array_equal(o1, o2)
        _assert_infos_equal(i1, i2, "reset")
        rng = np.random.default_rng(0)
        ends = 0
        for t in range(60):
            a = rng.uniform(-1.2, 1.2, ref.action_space.shape).astype(np.float32)
            got = venv.step(a)
            want = ref.step(a)
            for k, name in enumerate(("obs", "reward", "terminated", "truncated")):
                np.testing.assert_array_equal(got[k], want[k], err_msg=f"step {t} {name}")
                assert got[k].dtype == want[k].dtype, name
            _assert_infos_equal(got[4], want[4], f"step {t}")
            ends += int(np.count_nonzero(want[2] | want[3]))
        assert ends >= num_envs * 2  # two episode ends per sub-env were compared
    finally:
        venv.close()
        ref.close()


def test_fault_infos_and_seed_lists_match_sync() -> None:
    """Non-plain infos (active faults) go through the pipe; seeds given as a list."""
    faults = {"stuck_valve": {"cylinder": 1, "voltage_v": 2.0, "start_s": 0.1}}
    ref = _sync(2, faults=faults)
    venv = SWCFVectorEnv("SWCF-v0", num_envs=2, faults=faults, **KW)
    try:
        np.testing.assert_array_equal(venv.reset(seed=[4, 9])[0], ref.reset(seed=[4, 9])[0])
        a = np.zeros(ref.action_space.shape, np.float32)
        for t in range(12):
            got, want = venv.step(a), ref.step(a)
            np.testing.assert_array_equal(got[0], want[0])
            _assert_infos_equal(got[4], want[4], f"step {t}")
        assert got[4]["faults"][1] and got[4]["faults"][1][0]["kind"] == "stuck_valve"
    finally:
        venv.close()
        ref.close()


def test_worker_errors_reach_the_caller_and_close_is_idempotent() -> None:
    venv = SWCFVectorEnv("SWCF-v0", num_envs=2)
    try:
        venv.reset(seed=0)
        bad = np.zeros(venv.action_space.shape, np.float32)
        bad[1, 2] = np.nan  # row 1 runs in the worker
        with pytest.raises(ValueError, match="finite"):
            venv.step(bad)
        # the env is still usable after the error
        obs, *_ = venv.step(np.zeros(venv.action_space.shape, np.float32))
        assert np.isfinite(obs).all()
    finally:
        venv.close()
        venv.close()
    with pytest.raises(RuntimeError, match="closed"):
        venv.step(np.zeros(venv.action_space.shape, np.float32))


def test_plain_info_keys_are_the_env_step_info_keys() -> None:
    """The shared-memory layout lists exactly the keys of an ordinary step info."""
    env = gym.make("SWCF-v0")
    env.reset(seed=0)
    info = env.step(env.action_space.sample())[4]
    assert tuple(info) == STEP_INFO_KEYS
    env.close()


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        SWCFVectorEnv("SWCF-v0", num_envs=0)
    with pytest.raises(ValueError, match="spin_s"):
        SWCFVectorEnv("SWCF-v0", num_envs=1, spin_s=-1.0)


def test_an_error_in_sub_env_0_reset_does_not_desynchronise_the_workers() -> None:
    """A bad reset option fails in sub-env 0 (in process) and in the worker; the next
    valid reset returns that reset's results, not the old error."""
    ref = _sync(2)
    venv = SWCFVectorEnv("SWCF-v0", num_envs=2, **KW)
    try:
        # (a valid reset first: Gymnasium 1.4's PassiveEnvChecker breaks the first step
        # after a *first* reset that raised, in any env)
        venv.reset(seed=0)
        ref.reset(seed=0)
        with pytest.raises(ValueError, match="unknown fault kind"):
            venv.reset(seed=0, options={"faults": {"no_such_fault": {}}})
        o1, i1 = venv.reset(seed=3)
        o2, i2 = ref.reset(seed=3)
        np.testing.assert_array_equal(o1, o2)
        _assert_infos_equal(i1, i2, "reset after error")
        a = np.zeros(ref.action_space.shape, np.float32)
        for t in range(5):
            got, want = venv.step(a), ref.step(a)
            np.testing.assert_array_equal(got[0], want[0], err_msg=f"step {t}")
            _assert_infos_equal(got[4], want[4], f"step {t}")
    finally:
        venv.close()
        ref.close()


def test_an_error_in_row_0_with_a_fault_active_keeps_worker_infos_current() -> None:
    """NaN in row 0 while a fault is active (worker infos go through the pipe): the worker
    stepped, so from then on its info must be that of its own current step, compared with
    a lone env given the same actions (the failed call's row-1 action included)."""
    faults = {"stuck_valve": {"cylinder": 1, "voltage_v": 2.0, "start_s": 0.0}}
    venv = SWCFVectorEnv("SWCF-v0", num_envs=2, faults=faults, **KW)
    lone = gym.make("SWCF-v0", faults=faults, **KW)
    try:
        venv.reset(seed=[0, 1])
        lone.reset(seed=1)
        rng = np.random.default_rng(2)
        for t in range(12):
            a = rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
            if t == 4:
                a[0, 0] = np.nan
                with pytest.raises(ValueError, match="finite"):
                    venv.step(a)
                lone.step(a[1])  # the worker did step
                continue
            _, _, term, trunc, info = venv.step(a)
            _, _, lterm, ltrunc, linfo = lone.step(a[1])
            np.testing.assert_array_equal(
                info["cylinder_length_m"][1], linfo["cylinder_length_m"], err_msg=f"step {t}"
            )
            assert repr(info["faults"][1]) == repr(linfo["faults"]), f"step {t}"
            assert not (lterm or ltrunc or term[1] or trunc[1])
    finally:
        venv.close()
        lone.close()


def _interrupt_once(env: gym.Env) -> None:
    """Make sub-env 0's next step raise KeyboardInterrupt after its physics advanced (so
    its state moved on while the caller saw no result), once."""
    physics = env.unwrapped.physics
    advance = physics.advance

    def advance_then_interrupt(*args: object, **kwargs: object) -> object:
        physics.advance = advance
        advance(*args, **kwargs)
        raise KeyboardInterrupt

    physics.advance = advance_then_interrupt


@pytest.mark.parametrize("at_step", [1, 2])
def test_after_a_keyboard_interrupt_in_sub_env_0s_step_only_reset_goes_on(at_step: int) -> None:
    """Ctrl-C inside sub-env 0's step (at_step 2: the step that truncates, whose worker
    infos go through the pipe): the interrupt reaches the caller; step and reset_done
    then raise until reset(), after which every row equals that of a vector env that was
    never interrupted, stepped with the same actions from the same seeds."""
    kw = {"max_episode_steps": 3}
    venv = SWCFVectorEnv("SWCF-v0", num_envs=3, **kw)
    ref = SWCFVectorEnv("SWCF-v0", num_envs=3, **kw)
    try:
        rng = np.random.default_rng(4)
        venv.reset(seed=0)
        for t in range(at_step + 1):
            a = rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
            if t == at_step:
                _interrupt_once(venv.env)
                with pytest.raises(KeyboardInterrupt):
                    venv.step(a)
            else:
                venv.step(a)
        with pytest.raises(RuntimeError, match=r"step\(\) was interrupted.*reset\(\)"):
            venv.step(a)
        with pytest.raises(RuntimeError, match="interrupted"):
            venv.reset_done(np.ones(3, bool))
        got, want = venv.reset(seed=7), ref.reset(seed=7)
        np.testing.assert_array_equal(got[0], want[0])
        _assert_infos_equal(got[1], want[1], "reset")
        for t in range(8):  # across two autoresets
            a = rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
            got, want = venv.step(a), ref.step(a)
            for g, w in zip(got[:4], want[:4], strict=True):
                np.testing.assert_array_equal(g, w, err_msg=f"step {t}")
            _assert_infos_equal(got[4], want[4], f"step {t}")
    finally:
        venv.close()
        ref.close()
    assert venv.closed


def test_close_works_right_after_an_interrupt_and_workers_ignore_sigint() -> None:
    import multiprocessing as mp
    import os
    import signal

    venv = SWCFVectorEnv("SWCF-v0", num_envs=2)
    try:
        venv.reset(seed=0)
        workers = [p for p in mp.active_children() if p.name.startswith("SWCFVectorEnv-")]
        assert len(workers) == 1
        os.kill(workers[0].pid, signal.SIGINT)  # as a terminal's Ctrl-C reaches the group
        a = np.zeros(venv.action_space.shape, np.float32)
        venv.step(a)  # the worker is alive and answers
        assert workers[0].is_alive()
        _interrupt_once(venv.env)
        with pytest.raises(KeyboardInterrupt):
            venv.step(a)
    finally:
        venv.close()
    assert not workers[0].is_alive()
    with pytest.raises(RuntimeError, match="closed"):
        venv.reset()
