"""Smoke test of docs/scaling.md's GPU-simulator claim on the CPU: MuJoCo Warp runs the
env's step-terrain model (explicit contact pairs, cylinder tyres against the step box,
condim 6, spatial tendons with the implicit velocity bias) and follows MuJoCo C.

MuJoCo Warp is the optional ``warp`` extra (``pip install "swcf-env[warp]"``, versions
matching ``mujoco``). Marked ``warp``: ``make test-warp`` (``.ci/run`` stage 5) runs it in a
venv with the extra; the default run deselects it, and without Warp it is skipped. Warp
compiles its kernels on first use (minutes on a cold cache).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from swcf_env.physics import ChassisPhysics
from swcf_env.terrain import StepTerrain


@pytest.mark.warp
def test_mujoco_warp_follows_mujoco_on_the_step_model() -> None:
    """From the settled reset, 0.3 s of driving with the cylinder forces held: Warp's
    float32 trajectory stays within 0.1 mm (base) and 1 mrad (legs) of MuJoCo C."""
    wp = pytest.importorskip("warp")
    mjw = pytest.importorskip("mujoco_warp")
    wp.config.quiet = True
    p = ChassisPhysics(StepTerrain(obstacle_height=0.3), frame_skip=20, backend="python")
    p.reset()
    m, d = p.model, p.data
    assert m.npair > 0  # the env's model, explicit pairs included
    d.ctrl[p._drive_act] = 3.0  # rad/s, the paper's wheel speed
    ref = mujoco.MjData(m)
    mujoco.mj_copyData(ref, m, d)
    n = 300
    with wp.ScopedDevice("cpu"):
        wm = mjw.put_model(m)
        wd = mjw.put_data(m, d, nconmax=64, njmax=512)
        for _ in range(n):
            mjw.step(wm, wd)
        q = wd.qpos.numpy()[0].astype(float)
    for _ in range(n):
        mujoco.mj_step(m, ref)
    assert np.isfinite(q).all()
    assert ref.qpos[0] > d.qpos[0] + 0.1  # it drove forward (> 10 cm in 0.3 s)
    np.testing.assert_allclose(q[:3], ref.qpos[:3], rtol=0, atol=1e-4)
    np.testing.assert_allclose(q[p._leg_qpos], ref.qpos[p._leg_qpos], rtol=0, atol=1e-3)
