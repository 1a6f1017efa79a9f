"""The paper's metrics as defined once in swcf_env.task, on signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from swcf_env.task import EpisodeRecorder, prescribed_com_profile, transition_response_times

DT = 0.01


def test_the_profile_rises_a_third_of_the_step_per_wheel_pair() -> None:
    t = np.arange(0.0, 10.0, DT)
    z = prescribed_com_profile(t, 1.0, 0.3, 2.0, [3.0, 5.0, 8.0])
    assert z[t < 2.0] == pytest.approx(1.0)
    assert np.interp(3.0, t, z) == pytest.approx(1.1)
    assert np.interp(5.0, t, z) == pytest.approx(1.2)
    assert z[t > 8.0] == pytest.approx(1.3)
    assert np.interp(4.0, t, z) == pytest.approx(1.15)  # linear between the corners


def test_a_contact_after_the_first_transition_starts_the_profile_there() -> None:
    t = np.arange(0.0, 6.0, DT)
    z = prescribed_com_profile(t, 1.0, 0.3, 4.0, [3.0])  # "contact" after the pass
    assert np.interp(2.9, t, z) == pytest.approx(1.0)
    assert z[-1] == pytest.approx(1.1)


def test_response_time_is_the_return_into_the_band_after_each_transition() -> None:
    t = np.arange(0.0, 6.0, DT)
    dev = np.zeros_like(t)
    dev[(t >= 1.0) & (t < 1.4)] = 0.02  # 0.4 s outside ±5 mm after the transition at 1 s
    dev[t >= 5.5] = 0.02  # never back: counts to the end
    times = transition_response_times(t, dev, [1.0, 3.0, 5.5], 0.005)
    assert times[0] == pytest.approx(0.4, abs=DT)
    assert times[1] == 0.0
    assert times[2] == pytest.approx(t[-1] - 5.5, abs=DT)
    # a wider band the same excursion never leaves
    assert transition_response_times(t, dev, [1.0], 0.05) == [0.0]


def test_the_recorder_reduces_a_clean_crossing_to_its_bumps() -> None:
    """A CoM that follows the prescribed profile plus one 40 mm bump: fluctuation 40 mm,
    whatever the crossing's length (no window to tune)."""
    for stretch in (1.0, 2.0):
        rec = EpisodeRecorder(dt=DT, rise_m=0.3)
        t = np.arange(0.0, 10.0 * stretch, DT)
        marks = [3.0 * stretch, 5.0 * stretch, 8.0 * stretch]
        base = prescribed_com_profile(t, 1.0, 0.3, 2.0 * stretch, marks)
        bump = np.where(np.abs(t - 4.0 * stretch) < 0.1, 0.04, 0.0)
        for k, tk in enumerate(t):
            past = sum(tk >= m for m in marks)
            rec.record(tk, base[k] + bump[k], 0.0, 0.0, np.full(6, 1800.0),
                       tk >= 2.0 * stretch, past == 3, past)  # fmt: skip
        m = rec.metrics()
        assert m["com_fluctuation_mm"] == pytest.approx(40.0, abs=0.5)
        assert m["contact_fraction"] == {"front": 1.0, "middle": 1.0, "rear": 1.0}
        assert m["mean_wheel_load_n"]["middle"] == pytest.approx(1800.0)


def test_airborne_fraction_counts_steps_with_every_wheel_off() -> None:
    """10 of 100 steps with all six wheels at ≤ 50 N (two of them at exactly 50 N), and
    5 with only five wheels off: the fraction is 0.10."""
    rec = EpisodeRecorder(dt=DT, rise_m=0.3)
    for k in range(100):
        f = np.full(6, 1800.0)
        if k < 8:
            f[:] = 0.0
        elif k < 10:
            f[:] = 50.0
        elif k < 15:
            f[:5] = 0.0  # one wheel still down: not airborne
        rec.record(k * DT, 1.0, 0.0, 0.0, f, False, False)
    assert rec.metrics()["airborne_fraction"] == pytest.approx(0.10)
