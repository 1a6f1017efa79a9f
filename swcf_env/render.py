"""Offscreen rendering helpers (headless: EGL or OSMesa).

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when ``mujoco`` is first
imported.  :func:`gl_available` therefore probes the candidate backends
(``MUJOCO_GL`` if set, else ``egl`` then ``osmesa``) in short subprocesses and,
on success, installs that backend's ``GLContext`` in this process, so it works
even after ``mujoco`` was imported without ``MUJOCO_GL``.  It never raises.
"""

from __future__ import annotations

import importlib
import math
import numbers
import operator
import os
import subprocess
import sys
from typing import Any

import mujoco
import numpy as np

_PROBE = "import mujoco\nc = mujoco.GLContext(16, 16)\nc.make_current()\nc.free()\n"
_MODULES = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw"}
_state: dict[str, str | None] = {}


def _probe(backend: str) -> bool:
    env = dict(os.environ, MUJOCO_GL=backend)
    env.pop("PYOPENGL_PLATFORM", None)
    if backend in ("egl", "osmesa"):
        env["PYOPENGL_PLATFORM"] = backend
    try:
        r = subprocess.run(
            [sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=60, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return False
    return r.returncode == 0


def _install(backend: str) -> bool:
    """Make ``backend`` the GL context class mujoco.Renderer uses in this process."""
    try:
        gl_context = importlib.import_module("mujoco.rendering.classic.gl_context")
        current = os.environ.get("MUJOCO_GL", "").lower()
        if current != backend:
            platform = os.environ.get("PYOPENGL_PLATFORM")
            if platform and platform.lower() != backend and backend in ("egl", "osmesa"):
                return False  # PyOpenGL already bound to another platform
            mod = importlib.import_module(_MODULES[backend])
            gl_context.GLContext = mod.GLContext
            os.environ["MUJOCO_GL"] = backend
        ctx = gl_context.GLContext(16, 16)
        ctx.make_current()
        ctx.free()
        return True
    except Exception:  # noqa: BLE001 - any failure means "no GL here"
        return False


def gl_available() -> bool:
    """True if an offscreen OpenGL context can be made (result cached)."""
    if "backend" in _state:
        return _state["backend"] is not None
    env = os.environ.get("MUJOCO_GL", "").lower().strip()
    candidates = [env] if env and env in _MODULES else ["egl", "osmesa"]
    chosen = None
    for backend in candidates:
        if _probe(backend) and _install(backend):
            chosen = backend
            break
    _state["backend"] = chosen
    if candidates == [env]:
        _state["tried"] = f"MUJOCO_GL={env} only, as set; unset it to try egl, then osmesa"
    else:
        _state["tried"] = ", then ".join(candidates)
    return chosen is not None


def gl_backend() -> str | None:
    """The backend :func:`gl_available` settled on (``None`` if none works)."""
    gl_available()
    return _state.get("backend")


def make_renderer(
    model: mujoco.MjModel, width: int = 640, height: int = 480, max_geom: int = 10000
) -> mujoco.Renderer:
    """A :class:`mujoco.Renderer` (pixels; at most ``max_geom`` geoms in its scene) after
    selecting a headless backend.

    Raises ``RuntimeError`` when no OpenGL backend works.  The caller closes it.
    """
    if not gl_available():
        raise RuntimeError(
            f"no OpenGL backend for offscreen rendering (tried {_state['tried']}); "
            "install libegl-mesa0 libgl1-mesa-dri or libosmesa6"
        )
    return mujoco.Renderer(model, height=height, width=width, max_geom=max_geom)


def render_image(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    camera: str | int = "side",
    width: int = 960,
    height: int = 540,
) -> np.ndarray:
    """RGB image (``height``, ``width``, 3) uint8 of ``data`` seen from ``camera``."""
    renderer = make_renderer(model, width, height)
    try:
        renderer.update_scene(data, camera=camera)
        return renderer.render().copy()
    finally:
        renderer.close()


CAMERA_FIELDS = ("type", "fixedcamid", "trackbodyid", "lookat", "distance", "azimuth",
                 "elevation", "orthographic")  # fmt: skip
"""Keys of ``default_camera_config`` (attributes of ``mujoco.MjvCamera``)."""


def check_camera(model: mujoco.MjModel, config: Any) -> None:
    """Raise ValueError unless ``config``'s camera keywords (``camera_id``,
    ``camera_name``, ``default_camera_config``, ``visual_options``) fit ``model``."""
    c, m = config, model
    if c.camera_id is not None and c.camera_id >= m.ncam:
        raise ValueError(f"camera_id must be in [-1, {m.ncam - 1}], got {c.camera_id}")
    cams = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(m.ncam)]
    if c.camera_name is not None and c.camera_name not in cams:
        raise ValueError(f"camera_name must be one of {cams} or None, got {c.camera_name!r}")
    bad = sorted(set(c.default_camera_config or {}) - set(CAMERA_FIELDS))
    if bad:
        raise ValueError(f"default_camera_config keys must be in {CAMERA_FIELDS}, got {bad}")
    for key, value in (c.default_camera_config or {}).items():
        _check_camera_value(m, key, value)
    for flag in c.visual_options or {}:
        try:
            ok = not isinstance(flag, bool) and 0 <= int(flag) < int(mujoco.mjtVisFlag.mjNVISFLAG)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(f"visual_options keys must be mujoco.mjtVisFlag, got {flag!r}")


def _check_camera_value(model: mujoco.MjModel, key: str, value: Any) -> None:
    """Raise ValueError unless ``default_camera_config[key] = value`` is a valid
    ``mujoco.MjvCamera`` setting for ``model`` (ids in range, angles in degrees finite,
    ``distance`` > 0 m, ``lookat`` three finite numbers in m)."""
    name = f"default_camera_config[{key!r}]"
    ints = {
        "type": (0, len(mujoco.mjtCamera.__members__) - 1, "a mujoco.mjtCamera"),
        "fixedcamid": (-1, model.ncam - 1, "a camera id"),
        "trackbodyid": (-1, model.nbody - 1, "a body id"),
        "orthographic": (0, 1, "0 or 1"),
    }
    if key in ints:
        lo, hi, what = ints[key]
        try:
            ok = lo <= operator.index(value) <= hi  # ints, NumPy ints, mujoco's enums
        except TypeError:
            ok = False
        if not ok:
            raise ValueError(f"{name} must be {what}, an int in [{lo}, {hi}], got {value!r}")
        return
    if key == "lookat":
        try:
            point = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            point = np.zeros(0)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ValueError(f"{name} must be three finite numbers (x, y, z) in m, got {value!r}")
        return
    lo = 0.0 if key == "distance" else -math.inf  # azimuth, elevation: degrees
    real = isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)
    if not (real and math.isfinite(value) and value > lo):
        what = "a finite distance > 0 m" if key == "distance" else "a finite angle in degrees"
        raise ValueError(f"{name} must be {what}, got {value!r}")


def camera(model: mujoco.MjModel, config: Any) -> int | str | mujoco.MjvCamera:
    """The camera ``config`` names (``camera_id`` ≥ 0, else ``camera_name``), or MuJoCo's
    free camera with ``default_camera_config`` applied."""
    c = config
    if c.camera_id is not None and c.camera_id >= 0:
        return c.camera_id
    if c.camera_name is not None:
        return c.camera_name
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, cam)
    for k, v in (c.default_camera_config or {}).items():
        if k == "lookat":
            cam.lookat[:] = v
        else:
            setattr(cam, k, v)
    return cam


def scene_option(config: Any) -> mujoco.MjvOption:
    """A ``mujoco.MjvOption`` with ``config.visual_options`` ({mjtVisFlag: bool}) set."""
    opt = mujoco.MjvOption()
    for flag, on in (config.visual_options or {}).items():
        opt.flags[int(flag)] = bool(on)
    return opt


def check_display() -> None:
    """Raise RuntimeError where the passive viewer (GLFW) cannot open a window."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise RuntimeError(
            "render_mode='human' needs a display (DISPLAY or WAYLAND_DISPLAY is unset); "
            "use render_mode='rgb_array' with MUJOCO_GL=egl or osmesa for headless rendering"
        )
