"""The layering rules, read from the source: swcf_env never imports agents, no module
reads another object's private attributes, the cylinder order is written once, and the
per-step readers use the physics' public read API."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np

from swcf_env.env import SWCFEnv

PKG = Path(__file__).resolve().parents[1] / "swcf_env"
SOURCES = sorted(PKG.rglob("*.py"))
PRIVATE_MODULE_READS = {("_mjcb.py", "_c._control_body"), ("coupling.py", "d._address")}
"""The compiled callback module re-registers coupling's substep body for numba; MuJoCo's
bindings give the C pointer of an ``MjData`` as ``_address`` (for the control callback)."""


def _trees() -> list[tuple[Path, ast.AST]]:
    return [(p, ast.parse(p.read_text(), str(p))) for p in SOURCES]


def test_swcf_env_never_imports_agents() -> None:
    for path, tree in _trees():
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            assert not any(n == "agents" or n.startswith("agents.") for n in names), path


def test_no_module_reads_another_objects_private_attributes() -> None:
    found = []
    for path, tree in _trees():
        for node in ast.walk(tree):
            if not isinstance(node, ast.Attribute) or not node.attr.startswith("_"):
                continue
            if node.attr.startswith("__") and node.attr.endswith("__"):
                continue
            base = node.value
            if isinstance(base, ast.Name) and base.id in ("self", "cls"):
                continue
            if isinstance(base, ast.Name) and base.id in ("np", "numpy", "mujoco"):
                continue  # libraries' own names (np._NoValue etc.)
            where = (path.name, ast.unparse(node))
            if where not in PRIVATE_MODULE_READS:
                found.append(f"{path.relative_to(PKG)}:{node.lineno}: {ast.unparse(node)}")
    assert not found, "\n".join(found)


def test_the_cylinder_order_is_written_once() -> None:
    literal = '("AC", "AC", "DF", "DF", "KL", "KL")'
    hits = [p.name for p in SOURCES if literal in p.read_text()]
    assert hits == ["params.py"]


def test_live_arrays_are_the_copying_readers() -> None:
    """The views the compiled observation reads equal the public copying methods."""
    u = SWCFEnv()
    u.reset(seed=0)
    u.step(np.full(6, 0.3, np.float32))
    p = u.physics
    lv = p.live_arrays()
    assert lv is not None
    np.testing.assert_array_equal(lv.cylinder_length, p.cylinder_lengths())
    np.testing.assert_array_equal(lv.cylinder_velocity, p.cylinder_velocities())
    np.testing.assert_array_equal(lv.qpos[lv.leg_qpos_adr], p.leg_angles())
    np.testing.assert_array_equal(
        lv.qvel[lv.roll_rate_dof : lv.roll_rate_dof + 2], p.roll_pitch_rates()
    )
    np.testing.assert_array_equal(lv.base_position, p.base_position())
    np.testing.assert_array_equal(lv.wheel_normal_force, p.wheel_normal_forces())
    r = lv.frame_xmat.reshape(3, 3)
    roll, pitch, yaw = p.frame_rpy()
    assert np.isclose(roll, np.arctan2(r[2, 1], r[2, 2])) and np.isclose(
        yaw, np.arctan2(r[1, 0], r[0, 0])
    )
    assert np.isclose(pitch, -np.arcsin(r[2, 0]))


def test_making_and_stepping_the_env_imports_neither_control_nor_matplotlib() -> None:
    """python-control (with scipy.signal) and matplotlib are for the reports: the env's
    import path does without them. In a fresh process where importing either fails, the
    env is made, reset and stepped, and neither is loaded afterwards."""
    code = (
        "import sys\n"
        "for name in ('control', 'matplotlib'):\n"
        "    sys.modules[name] = None  # an import of it raises ImportError\n"
        "import gymnasium as gym\n"
        "import swcf_env\n"
        "env = gym.make('SWCF-v0')\n"
        "env.reset(seed=0)\n"
        "env.step(env.action_space.sample())\n"
        "env.close()\n"
        "loaded = [m for m in sys.modules if m.split('.')[0] in ('control', 'matplotlib')\n"
        "          or m.startswith('scipy.signal')]\n"
        "print(sorted(m for m in loaded if sys.modules[m] is not None))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == "[]", proc.stdout
