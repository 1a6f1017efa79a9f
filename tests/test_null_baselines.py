"""The task fails for trivial policies: the legs, not the wheels' traction, cross the step.

Fast (default run): a representative subset on seed 0 — the zero action, the poses that
came closest in the full sweep, uniform random, untrained PPO and SAC.  Slow: the whole
suite (27 constant poses, random, PPO, SAC) on seeds 0–4 at 300 and 411.1 mm.
"""

from __future__ import annotations

import pytest

from agents.null_baselines import (
    NULL_POLICIES,
    constant_poses,
    null_suite,
    policy_crosses,
    pose_crosses,
)

HEIGHTS = (0.30, 0.4111)
REPRESENTATIVE_POSES = [
    (0.0, 0.0, 0.0),  # legs held at their reset lengths
    (0.6, -0.6, -0.6),  # front leg out, herringbone in, rear leg down
    (-0.6, 0.6, 0.6),  # the opposite corner
]


def test_the_suite_has_27_constant_poses_left_equal_right() -> None:
    poses = constant_poses()
    assert len(poses) == 27 and len(set(poses)) == 27
    assert (0.0, 0.0, 0.0) in poses


@pytest.mark.parametrize("height", HEIGHTS)
@pytest.mark.parametrize("pose", REPRESENTATIVE_POSES)
def test_a_constant_pose_crosses_neither_step(pose, height: float) -> None:
    assert not pose_crosses(pose, height, seed=0)


@pytest.mark.parametrize("name", NULL_POLICIES)
def test_random_and_untrained_networks_do_not_cross_300mm(name: str) -> None:
    assert not policy_crosses(name, 0.30, seed=0)


def test_the_wheels_alone_climb_a_low_step() -> None:
    """The other side of the same physics: a constant pose does get over a 100 mm step
    (the wheels climb low steps on traction; the suite's failures are the step, not a
    chassis that cannot move)."""
    assert pose_crosses((0.0, 0.0, 0.0), 0.10, seed=0)


@pytest.mark.slow
def test_the_whole_null_suite_almost_never_crosses_on_five_seeds() -> None:
    """The 30 null baselines on seeds 0–4 at both steps (300 episodes): at most 2 cross,
    none at 411.1 mm, and no baseline on more than 1 of its 5 seeds (the PID: 5 of 5 at
    300 mm, and at least 9 of 20 at 411.1 mm, test_policies). Measured on one AMD EPYC:
    none crosses under MuJoCo 4.1.0; under 4.2.0 the untrained PPO network crosses 300 mm
    on seed 4 (1 of seeds 0–19), a network that reacts to the step's profile by chance.
    Which null episode falls on the wrong side of the contact arithmetic's last bits moves
    with the release, so the claim is a rate, not "none of 300" (docs/reliability.md)."""
    result = null_suite(HEIGHTS, seeds=range(5))
    crossed = {k: v for k, v in result.items() if any(v.values())}
    assert sum(n for v in result.values() for n in v.values()) <= 2, crossed
    assert all(v[0.4111] == 0 and v[0.30] <= 1 for v in result.values()), crossed
