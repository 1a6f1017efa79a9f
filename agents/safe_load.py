"""Reading run folders without running code from them (README "Security").

* VecNormalize statistics are written as ``.npz`` (arrays plus a JSON header) and read
  with ``np.load(allow_pickle=False)``: :func:`save_vecnormalize`, :func:`load_vecnormalize`.
* An SB3 model zip's ``data`` member is JSON, but its ``:serialized:`` entries (policy
  class, spaces, schedules, buffers) are cloudpickles. :func:`load_sb3_model` passes a
  replacement for every one of them (SB3's ``custom_objects``), built from the run's
  config and env, so none is unpickled; SB3 reads the weights (``*.pth``) with
  ``torch.load(weights_only=True)``.
* Pickles — a legacy ``vecnormalize.pkl``, a replay buffer, a model entry with no
  replacement — are loaded only with ``trust=True`` (``--trust`` on the command line).
* A folder with a ``SHA256SUMS`` manifest (the shipped agents) is checked against it before
  anything is read; ``pretrained:<algo>`` names the shipped agent (:func:`resolve_run_dir`).
"""

from __future__ import annotations

import hashlib
import inspect
import json
import zipfile
import zlib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

PRETRAINED_PREFIX = "pretrained:"
MANIFEST_FILE = "SHA256SUMS"
VECNORM_SUFFIX = ".npz"
_VN_FIELDS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
_REBUILT_BY_SB3 = frozenset(
    {
        "_last_obs",
        "_last_episode_starts",
        "_last_original_obs",
        "ep_info_buffer",
        "ep_success_buffer",
        "lr_schedule",
        "rollout_buffer_class",
        "replay_buffer_class",
    }
)
"""Serialized model entries SB3 rebuilds itself when they are ``None`` (set-up or learn)."""

_REBUILT_HERE = frozenset({"weights"})
"""Serialized entries :func:`load_sb3_model` rebuilds after loading (ARS's parameter
vector, from the loaded policy)."""

_SCHEDULES = {"delta_std_schedule": "delta_std"}
"""Serialized schedules → the constructor argument they are built from (ARS)."""


class UntrustedFileError(ValueError):
    """Loading this file would unpickle it; pass ``trust=True`` (``--trust``) if you trust it."""


# --------------------------------------------------------------------------- pretrained
def pretrained_dir(algo: str) -> Path:
    """Folder of the shipped agent ``algo`` inside the installed package."""
    root = Path(str(resources.files("agents") / "pretrained"))
    names = sorted(p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    if algo not in names:
        raise ValueError(f"no pretrained agent {algo!r}; shipped: {names}")
    return root / algo


def resolve_run_dir(spec: str | Path) -> Path:
    """``pretrained:<algo>`` → the shipped folder (its manifest is required); else the path."""
    text = str(spec)
    if text.startswith(PRETRAINED_PREFIX):
        path = pretrained_dir(text[len(PRETRAINED_PREFIX) :])
        if not (path / MANIFEST_FILE).is_file():
            raise ValueError(f"{path}: the shipped agent has no {MANIFEST_FILE} manifest")
        return path
    return Path(spec)


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def verify_manifest(run_dir: Path) -> list[str]:
    """Check every file listed in ``run_dir/SHA256SUMS`` (``sha256sum`` format).

    :returns: the names checked ([] when there is no manifest).
    :raises ValueError: a listed file is missing or its SHA-256 differs.
    """
    manifest = Path(run_dir) / MANIFEST_FILE
    if not manifest.is_file():
        return []
    names = []
    for n, line in enumerate(manifest.read_text().splitlines(), 1):
        if not line.strip():
            continue
        digest, _, name = line.strip().partition("  ")
        if len(digest) != 64 or not name:
            raise ValueError(f"{manifest}:{n}: expected '<sha256>  <file>', got {line!r}")
        path = Path(run_dir) / name
        if not path.is_file():
            raise ValueError(f"{path} is listed in {manifest} but missing")
        if sha256_file(path) != digest:
            raise ValueError(f"{path}: SHA-256 differs from {manifest}: the file was modified")
        names.append(name)
    return names


# --------------------------------------------------------------------------- VecNormalize
def save_vecnormalize(vn: Any, path: str | Path) -> Path:
    """Write a VecNormalize's running statistics and settings to ``path`` (``.npz``)."""
    path = Path(path)
    if isinstance(vn.obs_rms, dict):
        raise ValueError("VecNormalize of Dict observation spaces is not supported")
    header = {k: getattr(vn, k) for k in _VN_FIELDS}
    np.savez(
        path,
        header=np.array(json.dumps(header)),
        obs_mean=vn.obs_rms.mean,
        obs_var=vn.obs_rms.var,
        obs_count=np.float64(vn.obs_rms.count),
        ret_mean=vn.ret_rms.mean,
        ret_var=vn.ret_rms.var,
        ret_count=np.float64(vn.ret_rms.count),
    )
    return path


def load_vecnormalize(path: str | Path, venv: Any, *, trust: bool = False) -> Any:
    """A ``VecNormalize`` around ``venv`` with the statistics in ``path``.

    ``.npz`` is read without pickles; a ``.pkl`` (SB3's own format) only with ``trust``.

    :raises ValueError: a truncated or malformed file, naming it.
    :raises UntrustedFileError: a pickle without ``trust``.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    path = Path(path)
    if path.suffix != VECNORM_SUFFIX:
        if not trust:
            raise UntrustedFileError(
                f"{path} is a pickle, and unpickling can run code: load it only if you trust "
                "it (--trust); swcf writes statistics as .npz"
            )
        try:
            return VecNormalize.load(str(path), venv)
        except Exception as exc:  # noqa: BLE001 - any unpickling failure is a bad file
            raise ValueError(
                f"VecNormalize statistics {path} are corrupted: {type(exc).__name__}: {exc}"
            ) from exc
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            arrays = {k: np.asarray(z[k], dtype=np.float64) for k in z.files if k != "header"}
        vn = VecNormalize(venv, **{k: header[k] for k in _VN_FIELDS})
        vn.obs_rms.mean, vn.obs_rms.var = arrays["obs_mean"], arrays["obs_var"]
        vn.obs_rms.count = float(arrays["obs_count"])
        vn.ret_rms.mean, vn.ret_rms.var = arrays["ret_mean"], arrays["ret_var"]
        vn.ret_rms.count = float(arrays["ret_count"])
    except (OSError, EOFError, KeyError, ValueError, TypeError, zipfile.BadZipFile) as exc:
        raise ValueError(
            f"VecNormalize statistics {path} are corrupted or truncated: "
            f"{type(exc).__name__}: {exc}"
        ) from exc
    shape = venv.observation_space.shape
    if vn.obs_rms.mean.shape != shape:
        raise ValueError(f"{path}: statistics of shape {vn.obs_rms.mean.shape}, env obs {shape}")
    return vn


def find_vecnormalize(base: Path) -> Path | None:
    """``base`` with suffix ``.npz`` if that exists, else ``.pkl`` if that exists."""
    for suffix in (VECNORM_SUFFIX, ".pkl"):
        p = base.with_suffix(suffix)
        if p.is_file():
            return p
    return None


# --------------------------------------------------------------------------- SB3 models
def model_data(path: Path) -> dict[str, Any]:
    """The JSON ``data`` member of an SB3 model zip (nothing unpickled).

    :raises ValueError: not a readable zip, or no JSON ``data`` member.
    """
    try:
        with zipfile.ZipFile(path) as zf:
            return json.loads(zf.read("data"))
    except KeyError as exc:
        raise ValueError(f"{path}: no 'data' member, so not a stable-baselines3 model") from exc
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable SB3 model zip: {exc}") from exc


def serialized_keys(path: Path) -> list[str]:
    """The ``data`` entries of a model zip that SB3 would unpickle."""
    return [k for k, v in model_data(path).items() if isinstance(v, dict) and ":serialized:" in v]


def load_sb3_model(
    algo_cls: type,
    path: str | Path,
    *,
    observation_space: Any,
    action_space: Any,
    policy: str = "MlpPolicy",
    policy_kwargs: Mapping[str, Any] | None = None,
    algo_kwargs: Mapping[str, Any] | None = None,
    trust: bool = False,
    **load_kwargs: Any,
) -> Any:
    """``algo_cls.load(path, ...)`` with every serialized entry replaced (none unpickled).

    Replacements: the policy class of ``policy``, the given spaces, ``policy_kwargs``,
    ``algo_kwargs`` (the run's config), the constructor defaults, and ``None`` for what SB3
    rebuilds. With ``trust`` the file is loaded as SB3 does (its entries unpickled).

    :raises UntrustedFileError: an entry has no replacement and ``trust`` is False.
    """
    path = Path(path)
    keys = serialized_keys(path)
    defaults = {
        n: p.default
        for n, p in inspect.signature(algo_cls.__init__).parameters.items()
        if p.default is not inspect.Parameter.empty
    }
    given = dict(algo_kwargs or {})
    custom: dict[str, Any] = {}
    missing = []
    for key in keys:
        if key == "policy_class":
            if policy not in algo_cls.policy_aliases:
                raise ValueError(f"{path}: unknown policy {policy!r} for {algo_cls.__name__}")
            custom[key] = algo_cls.policy_aliases[policy]
        elif key == "observation_space":
            custom[key] = observation_space
        elif key == "action_space":
            custom[key] = action_space
        elif key == "policy_kwargs":
            custom[key] = dict(policy_kwargs or {})
        elif key in _REBUILT_BY_SB3 or key in _REBUILT_HERE:
            custom[key] = None
        elif key in _SCHEDULES:
            from stable_baselines3.common.utils import FloatSchedule

            name = _SCHEDULES[key]
            custom[key] = FloatSchedule(given.get(name, defaults.get(name)))
        elif key in given:
            custom[key] = given[key]
        elif key in defaults:
            custom[key] = defaults[key]
        else:
            missing.append(key)
    if missing and not trust:
        raise UntrustedFileError(
            f"{path}: serialized entries {missing} would be unpickled (unpickling can run "
            "code): load it only if you trust it (--trust)"
        )
    model = (
        algo_cls.load(path, **load_kwargs)
        if trust
        else algo_cls.load(path, custom_objects=custom, **load_kwargs)
    )
    if "weights" in keys:
        # ARS: its set-up sets ``weights`` to the (zeroed) initial policy; the loaded
        # policy's parameters are the trained ones, so resume from them
        import torch

        model.weights = torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach()
    return model
