"""The run folder of ``swcf train``: reading, checking and loading it (README "Security").

A run folder is untrusted input: everything a loader takes from it is read and checked
here, in one place. :func:`open_run_folder` is the one entry point; :func:`load_model`
(evaluation) and :func:`agents.train.train` (``resume``) both go through it.

What is checked, in this order:

* **Paths.** Every file read is a regular file inside the folder (symbolic links are
  followed only to regular files inside it): no directory, device (``/dev/zero``),
  dangling link or file elsewhere; ``model_file`` too.
* **Manifest.** A ``SHA256SUMS`` (``sha256sum`` format; required for ``pretrained:NAME``)
  is bounded in size, its entries are relative paths inside the folder, each listed file
  must match its SHA-256, and every file the loader reads (``config.yaml``, the model, its
  statistics) must be listed: an empty manifest, or one listing only ``config.yaml``,
  is refused.
* **config.yaml** is YAML without tags (``yaml.SafeLoader``), read with a size limit
  (:data:`MAX_YAML_BYTES`) and a limit on aliases (:data:`MAX_YAML_ALIASES`) and on
  the size of what they expand to (:data:`MAX_YAML_NODES`): an alias bomb is refused
  before it is built.
* **Nothing selects code.** The env id (``config.yaml``'s ``env_id``, a model's ``data``
  ``"env"`` string) must be one this package registers or one of Gymnasium's own
  (:func:`allowed_env_ids`); a ``module:Env`` id, which Gymnasium would import, is
  refused, and SB3 never sees the model's ``"env"``. Algorithm, policy and
  ``policy_kwargs`` names are looked up in fixed tables (:mod:`agents.train`); the loader
  imports no module named by the folder.
* **Statistics.** A run whose config records normalisation (``normalize``) needs its
  ``vecnormalize.npz`` (``best_vecnormalize.npz`` beside ``eval/best_model.zip``,
  ``rl_model_vecnormalize_N_steps.npz`` beside a checkpoint).
* **No unpickling without trust.** Statistics are ``.npz`` read with
  ``np.load(allow_pickle=False)``. An SB3 model zip's ``data`` member is JSON, but its
  ``:serialized:`` entries (policy class, spaces, schedules, buffers) are cloudpickles:
  :func:`load_sb3_model` passes a replacement for every one of them (SB3's
  ``custom_objects``), built from the run's config and env, so none is unpickled; SB3
  reads the weights (``*.pth``) with ``torch.load(weights_only=True)``. Pickles — a legacy
  ``vecnormalize.pkl``, a replay buffer, a model entry with no replacement — are loaded
  only with ``trust=True`` (``--trust``).
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
import re
import reprlib
import stat
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import yaml

PRETRAINED_PREFIX = "pretrained:"
MANIFEST_FILE = "SHA256SUMS"
MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.npz"
VECNORM_SUFFIX = ".npz"
CONFIG_FILE = "config.yaml"
CHECKPOINT_PREFIX = "rl_model"

MAX_YAML_BYTES = 1 << 20
"""Largest ``config.yaml`` (or ``--config`` file) read, bytes (the shipped ones: ≈ 1–3 kB)."""
MAX_YAML_ALIASES = 100
"""Most YAML aliases (``*name``) in one file."""
MAX_YAML_NODES = 100_000
"""Most YAML nodes in one file once its aliases are expanded (an alias bomb: billions)."""
MAX_YAML_DEPTH = 50
"""Deepest YAML nesting read (the shipped configs: 4 levels)."""
MAX_MANIFEST_BYTES = 64 << 10
"""Largest ``SHA256SUMS`` read, bytes."""
MAX_QUOTE_CHARS = 200
"""Longest piece of a value an error message quotes (:func:`quote`)."""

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
_ALWAYS_REPLACED = ("policy_class", "observation_space", "action_space", "policy_kwargs")
"""Model entries :func:`load_sb3_model` always builds itself (serialized or not)."""
_FILE_KEYWORDS = frozenset({"xml_file"})
"""``gym.make`` keywords of Gymnasium's own envs that name a file to read."""


class UntrustedFileError(ValueError):
    """Loading this file would unpickle it; pass ``trust=True`` (``--trust``) if you trust it."""


# --------------------------------------------------------------------------- quoting, YAML
_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother = 3, 80, 80
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 8


def quote(value: Any, limit: int = MAX_QUOTE_CHARS) -> str:
    """A ``repr`` of ``value`` for an error message: depth, items and length bounded, so a
    huge or deeply nested value (an expanded alias bomb) costs nothing to quote."""
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def one_line(text: object, limit: int = 500) -> str:
    """``text`` on one line (whitespace runs → one space), at most ``limit`` characters."""
    flat = " ".join(str(text).split())
    return flat if len(flat) <= limit else flat[: limit - 1] + "…"


class _BoundedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` counting aliases as it composes (before anything is built)."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.n_aliases = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self.n_aliases += 1
            if self.n_aliases > MAX_YAML_ALIASES:
                raise yaml.YAMLError(f"more than {MAX_YAML_ALIASES} aliases")
        return super().compose_node(parent, index)


def _expanded_size(root: yaml.Node) -> tuple[int, int]:
    """(nodes, depth) of the composed graph with every alias expanded (a shared node is
    counted each time it is reached), computed once per distinct node, without recursion."""

    def kids(node: yaml.Node) -> list[yaml.Node]:
        if isinstance(node, yaml.SequenceNode):
            return list(node.value)
        if isinstance(node, yaml.MappingNode):
            return [n for pair in node.value for n in pair]
        return []

    order: list[yaml.Node] = []
    stack, seen = [root], set()
    while stack:
        node = stack.pop()
        if id(node) not in seen:
            seen.add(id(node))
            order.append(node)
            stack.extend(kids(node))
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    for node in reversed(order):  # children before parents
        below = kids(node)
        size[id(node)] = 1 + sum(size.get(id(k), 1) for k in below)
        depth[id(node)] = 1 + max((depth.get(id(k), 1) for k in below), default=0)
    return size[id(root)], depth[id(root)]


def read_yaml(path: str | Path) -> Any:
    """A YAML file read safely and bounded: at most :data:`MAX_YAML_BYTES`, no tags,
    :data:`MAX_YAML_ALIASES` aliases, :data:`MAX_YAML_NODES` nodes once expanded,
    :data:`MAX_YAML_DEPTH` levels.

    :raises ValueError: too large, invalid YAML, an alias bomb (naming ``path``).
    :raises OSError: the file cannot be read.
    """
    p = Path(path)
    with open(p, "rb") as f:
        raw = f.read(MAX_YAML_BYTES + 1)
    if len(raw) > MAX_YAML_BYTES:
        raise ValueError(f"{p}: larger than {MAX_YAML_BYTES} bytes, not read")
    try:
        loader = _BoundedLoader(raw.decode("utf-8"))
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            n, depth = _expanded_size(node)
            if n > MAX_YAML_NODES:
                raise yaml.YAMLError(f"it expands to {n} nodes (more than {MAX_YAML_NODES})")
            if depth > MAX_YAML_DEPTH:
                raise yaml.YAMLError(f"nested {depth} levels deep (more than {MAX_YAML_DEPTH})")
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except UnicodeDecodeError as exc:
        raise ValueError(f"{p}: not UTF-8 text ({exc.reason})") from exc
    except (yaml.YAMLError, RecursionError) as exc:
        why = "nested too deeply" if isinstance(exc, RecursionError) else one_line(exc, 300)
        raise ValueError(f"{p}: invalid YAML: {why}") from exc


# --------------------------------------------------------------------------- paths
def inside(root: Path, name: str | Path, *, what: str = "file") -> Path:
    """``root/name`` when it is a regular file inside ``root`` (links followed, but only
    to regular files inside it).

    :raises ValueError: absolute, outside ``root`` (``..``, a link elsewhere), or not a
        regular file (a directory, a device, a dangling link); the message names it.
    :raises FileNotFoundError: it does not exist.
    """
    rel = Path(name)
    path = rel if rel.is_absolute() else Path(root) / rel
    real_root = Path(root).resolve()
    real = path.resolve()
    if not real.is_relative_to(real_root):
        raise ValueError(f"{what} {path} is outside the run folder {root}")
    if path.is_symlink() and not real.exists():
        raise ValueError(f"{what} {path} is a dangling link")
    try:
        mode = os.stat(real).st_mode
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} not found: {path}") from None
    if not stat.S_ISREG(mode):
        raise ValueError(f"{what} {path} is not a regular file")
    return path


def _relative_name(root: Path, path: Path) -> str:
    """``path`` relative to ``root`` as a POSIX string (as a manifest lists it)."""
    try:
        return Path(path).relative_to(root).as_posix()
    except ValueError:
        return Path(path).resolve().relative_to(Path(root).resolve()).as_posix()


# --------------------------------------------------------------------------- pretrained
def pretrained_dir(algo: str) -> Path:
    """Folder of the shipped agent ``algo`` inside the installed package."""
    root = Path(str(resources.files("agents") / "pretrained"))
    names = sorted(p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    if algo not in names:
        raise ValueError(f"no pretrained agent {quote(algo)}; shipped: {names}")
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


def existing_run_dir(spec: str | Path) -> Path:
    """:func:`resolve_run_dir`, which must be a folder: the first check of every load, cheap
    enough for a command line to make before it imports the learners.

    :raises FileNotFoundError: no such folder.
    """
    root = resolve_run_dir(spec)
    if not root.is_dir():
        raise FileNotFoundError(f"run folder not found: {root}")
    return root


# --------------------------------------------------------------------------- manifest
def sha256_file(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_manifest(run_dir: Path) -> dict[str, str] | None:
    """``run_dir/SHA256SUMS`` as name → hex digest (``None`` when there is none).

    :raises ValueError: too large, a malformed line, or a name that is absolute or has
        ``..`` (it would point outside the folder).
    """
    manifest = Path(run_dir) / MANIFEST_FILE
    if not manifest.exists() and not manifest.is_symlink():
        return None
    inside(run_dir, MANIFEST_FILE, what="manifest")
    with open(manifest, "rb") as f:
        raw = f.read(MAX_MANIFEST_BYTES + 1)
    if len(raw) > MAX_MANIFEST_BYTES:
        raise ValueError(f"{manifest}: larger than {MAX_MANIFEST_BYTES} bytes, not read")
    entries: dict[str, str] = {}
    for n, line in enumerate(raw.decode("utf-8", "replace").splitlines(), 1):
        if not line.strip():
            continue
        digest, _, name = line.strip().partition("  ")
        name = name.removeprefix("*")  # sha256sum's binary-mode mark
        if not re.fullmatch(r"[0-9a-f]{64}", digest) or not name:
            raise ValueError(f"{manifest}:{n}: expected '<sha256>  <file>', got {quote(line)}")
        pure = PurePosixPath(name)
        if pure.is_absolute() or ".." in pure.parts or "\\" in name:
            raise ValueError(f"{manifest}:{n}: {quote(name)} points outside the folder")
        entries[pure.as_posix()] = digest
    return entries


def verify_manifest(run_dir: Path, required: tuple[str, ...] = ()) -> list[str]:
    """Check every file listed in ``run_dir/SHA256SUMS`` and that ``required`` (the files
    a loader reads, relative POSIX names) are listed.

    :returns: the names checked ([] when there is no manifest).
    :raises ValueError: a listed file is missing, outside the folder or differs, or a
        required file is not listed.
    """
    entries = read_manifest(run_dir)
    if entries is None:
        return []
    check_digests(run_dir, entries)
    require_listed(run_dir, entries, required)
    return list(entries)


def check_digests(run_dir: Path, entries: Mapping[str, str]) -> None:
    """Each listed file is a regular file inside ``run_dir`` with the listed SHA-256.

    :raises ValueError: naming the file.
    """
    manifest = Path(run_dir) / MANIFEST_FILE
    for name, digest in entries.items():
        try:
            path = inside(run_dir, name, what=f"{name} (listed in {MANIFEST_FILE})")
        except FileNotFoundError:
            missing = Path(run_dir) / name
            raise ValueError(f"{missing} is listed in {manifest} but missing") from None
        if sha256_file(path) != digest:
            raise ValueError(f"{path}: SHA-256 differs from {manifest}: the file was modified")


def require_listed(run_dir: Path, entries: Mapping[str, str], required: tuple[str, ...]) -> None:
    """Every name of ``required`` (files a loader reads) is listed in the manifest.

    :raises ValueError: naming those that are not.
    """
    unlisted = [r for r in required if r not in entries]
    if unlisted:
        raise ValueError(
            f"{Path(run_dir) / MANIFEST_FILE} does not list {unlisted}, which the loader "
            "reads: every file read from a folder with a manifest must be listed"
        )


# --------------------------------------------------------------------------- env ids
def package_env_ids() -> list[str]:
    """The env ids this package registers (``swcf_env`` and ``agents.residual``)."""
    import swcf_env
    from agents.residual import RESIDUAL_ENV_ID

    return sorted({*swcf_env.ENV_IDS, RESIDUAL_ENV_ID})


def allowed_env_ids() -> frozenset[str]:
    """Env ids a run folder may name: :func:`package_env_ids` and Gymnasium's own
    registered envs (entry points in ``gymnasium.envs``). No ``module:`` prefix."""
    import gymnasium as gym

    own = {
        env_id
        for env_id, spec in gym.registry.items()
        if isinstance(spec.entry_point, str) and spec.entry_point.startswith("gymnasium.envs.")
    }
    return frozenset(own | set(package_env_ids()))


def check_env_id(env_id: Any, *, source: str) -> str:
    """``env_id`` when a run folder may name it (:func:`allowed_env_ids`).

    :raises ValueError: anything else, e.g. ``"module:Env"`` (Gymnasium would import
        ``module``), naming ``source``.
    """
    if isinstance(env_id, str) and ":" not in env_id and env_id in allowed_env_ids():
        return env_id
    why = " (a 'module:' prefix would import that module)" if ":" in str(env_id) else ""
    raise ValueError(
        f"{source}: env id {quote(env_id)} is not registered by swcf-env "
        f"{package_env_ids()} or Gymnasium{why}"
    )


def check_env_kwargs(env_kwargs: Any, env_id: str, *, source: str) -> dict[str, Any]:
    """A run folder's ``env_kwargs``: a mapping with string keys, none naming a file.

    :raises ValueError: naming ``source``.
    """
    if env_kwargs is None:
        return {}
    if not isinstance(env_kwargs, Mapping):
        raise ValueError(f"{source}: env_kwargs must be a mapping, got {quote(env_kwargs)}")
    bad = [quote(k) for k in env_kwargs if not isinstance(k, str) or not k.isidentifier()]
    if bad:
        raise ValueError(f"{source}: env_kwargs keys must be names, got {', '.join(bad)}")
    files = sorted(_FILE_KEYWORDS & set(env_kwargs))
    if files:
        raise ValueError(f"{source}: env_kwargs {files} of {env_id} name a file to read")
    return dict(env_kwargs)


# --------------------------------------------------------------------------- file names
def checkpoint_vecnormalize_path(model_path: str | Path) -> Path:
    """The VecNormalize file that belongs to a model or checkpoint zip.

    ``DIR/model.zip`` → ``DIR/vecnormalize.npz``; ``DIR/best_model.zip`` →
    ``DIR/best_vecnormalize.npz``;
    ``.../rl_model_2048_steps.zip`` → ``.../rl_model_vecnormalize_2048_steps.npz``.
    """
    p = Path(model_path)
    m = re.fullmatch(rf"{CHECKPOINT_PREFIX}_(\d+)_steps\.zip", p.name)
    if m:
        return p.with_name(f"{CHECKPOINT_PREFIX}_vecnormalize_{m.group(1)}_steps.npz")
    if p.name == "best_model.zip":
        return p.with_name("best_vecnormalize.npz")
    return p.with_name(VECNORM_FILE)


def replay_buffer_path(model_path: Path) -> Path:
    """The replay buffer (a pickle) saved beside a model or checkpoint zip."""
    m = re.fullmatch(rf"{CHECKPOINT_PREFIX}_(\d+)_steps\.zip", model_path.name)
    if m:
        return model_path.with_name(f"{CHECKPOINT_PREFIX}_replay_buffer_{m.group(1)}_steps.pkl")
    return model_path.with_name("replay_buffer.pkl")


def find_vecnormalize(base: Path) -> Path | None:
    """``base`` with suffix ``.npz`` if that exists, else ``.pkl`` if that exists (links
    and non-files count as existing: :func:`inside` then refuses them)."""
    for suffix in (VECNORM_SUFFIX, ".pkl"):
        p = base.with_suffix(suffix)
        if p.exists() or p.is_symlink():
            return p
    return None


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
                f"VecNormalize statistics {path} are corrupted: {type(exc).__name__}: "
                f"{one_line(exc, 200)}"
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
            f"{type(exc).__name__}: {one_line(exc, 200)}"
        ) from exc
    shape = venv.observation_space.shape
    if vn.obs_rms.mean.shape != shape:
        raise ValueError(f"{path}: statistics of shape {vn.obs_rms.mean.shape}, env obs {shape}")
    return vn


# --------------------------------------------------------------------------- SB3 model zips
def model_data(path: Path) -> dict[str, Any]:
    """The JSON ``data`` member of an SB3 model zip (nothing unpickled).

    :raises ValueError: not a readable zip, no JSON ``data`` member, or not a JSON object.
    """
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data"))
    except KeyError as exc:
        raise ValueError(f"{path}: no 'data' member, so not a stable-baselines3 model") from exc
    except RecursionError as exc:
        raise ValueError(f"{path}: its 'data' member is nested too deeply") from exc
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable SB3 model zip: {one_line(exc, 200)}") from exc
    if not isinstance(data, dict):
        raise ValueError(
            f"{path}: its 'data' member is a JSON {type(data).__name__}, not an object"
        )
    return data


def serialized_keys(path: Path) -> list[str]:
    """The ``data`` entries of a model zip that SB3 would unpickle."""
    return [k for k, v in model_data(path).items() if isinstance(v, dict) and ":serialized:" in v]


def resolve_checkpoint(path: str | Path) -> Path:
    """A run folder → its ``model.zip``; a ``.zip`` → itself (must exist)."""
    p = Path(path)
    if p.is_dir():
        p = p / MODEL_FILE
    if not p.is_file():
        raise FileNotFoundError(f"checkpoint not found: {p}")
    return p


def check_checkpoint(path: Path) -> None:
    """Raise ``ValueError`` naming ``path`` unless it is a complete SB3 model zip.

    Reads the whole archive (CRC of every member) and needs SB3's ``data`` member, so a
    truncated or corrupted checkpoint (e.g. a save killed half-way) is reported before
    any env is built, with the checkpoints beside it to pick instead.
    """

    def fail(why: str) -> ValueError:
        others = sorted(q.name for q in path.parent.glob("*.zip") if q != path)
        hint = f"; other checkpoints in {path.parent}: {others}" if others else ""
        return ValueError(f"checkpoint {path} is corrupted or truncated ({why}){hint}")

    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
            names = zf.namelist()
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError) as exc:
        raise fail(f"not a readable zip archive: {type(exc).__name__}: {exc}") from exc
    if bad is not None:
        raise fail(f"member {bad!r} fails its CRC check")
    if "data" not in names:
        raise fail(f"no 'data' member, so not a stable-baselines3 model; members {names}")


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
    rebuilds. The model's own ``"env"`` entry is checked (:func:`check_env_id`) and never
    handed to SB3 (which would ``gym.make`` it). With ``trust`` the entries are unpickled
    as SB3 does.

    :raises UntrustedFileError: an entry has no replacement and ``trust`` is False.
    :raises ValueError: the file cannot be loaded as an ``algo_cls`` model (naming it).
    """
    path = Path(path)
    data = model_data(path)
    if isinstance(data.get("env"), str):
        check_env_id(data["env"], source=f"{path} ('env' of its data)")
    keys = [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]
    # the entries rebuilt here are replaced even when the file stores them as plain JSON
    keys += [k for k in _ALWAYS_REPLACED if k in data and k not in keys]
    defaults = {
        n: p.default
        for n, p in inspect.signature(algo_cls.__init__).parameters.items()
        if p.default is not inspect.Parameter.empty
    }
    given = dict(algo_kwargs or {})
    custom: dict[str, Any] = {"env": None}
    missing = []
    for key in keys:
        if key == "policy_class":
            if policy not in algo_cls.policy_aliases:
                raise ValueError(f"{path}: unknown policy {quote(policy)} for {algo_cls.__name__}")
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
            f"{path}: serialized entries {quote(missing)} would be unpickled (unpickling can "
            "run code): load it only if you trust it (--trust)"
        )
    try:
        objects = {"env": None} if trust else custom
        model = algo_cls.load(path, custom_objects=objects, **load_kwargs)
    except UntrustedFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - whatever a malformed file raises inside SB3/torch
        raise ValueError(
            f"{path} could not be loaded as a {algo_cls.__name__} model: "
            f"{type(exc).__name__}: {one_line(exc, 300)}"
        ) from exc
    if getattr(model, "ep_success_buffer", 0) is None:
        # rebuilt together with ep_info_buffer on the next learn() (ARS saves that one as
        # a plain list, which SB3 would keep, and then finds no success buffer)
        model.ep_info_buffer = None
    if "weights" in keys:
        # ARS: its set-up sets ``weights`` to the (zeroed) initial policy; the loaded
        # policy's parameters are the trained ones, so resume from them
        import torch

        model.weights = torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach()
    return model


# --------------------------------------------------------------------------- the run folder
def read_run_config(run_dir: str | Path) -> dict[str, Any]:
    """``config.yaml`` of a run folder written by ``swcf train`` (bounded: :func:`read_yaml`).

    :raises FileNotFoundError: there is none.
    :raises ValueError: not a regular file inside the folder, bad YAML, or not a run config.
    """
    p = Path(run_dir) / CONFIG_FILE
    if not p.exists() and not p.is_symlink():
        raise FileNotFoundError(f"{p} not found (is {run_dir} a run folder of swcf train?)")
    inside(Path(run_dir), CONFIG_FILE, what="run config")
    data = read_yaml(p)
    if not isinstance(data, dict) or "algo" not in data:
        raise ValueError(f"{p}: not a swcf train config (no 'algo')")
    hyper = data.get("hyperparams")
    if hyper is not None and not isinstance(hyper, dict):
        raise ValueError(f"{p}: hyperparams must be a mapping, got {quote(hyper)}")
    return data


def run_dir_of(path: str | Path) -> Path:
    """The run folder a model or checkpoint zip belongs to (``RUN/model.zip``,
    ``RUN/checkpoints/…``, ``RUN/eval/best_model.zip``); a folder is itself."""
    p = resolve_run_dir(path)
    if p.is_dir():
        return p
    run = p.parent
    return run.parent if run.name in ("checkpoints", "eval") else run


@dataclass
class RunFolder:
    """A checked run folder: what :func:`open_run_folder` found and verified."""

    root: Path
    algo: str
    env_id: str
    model_path: Path
    vecnormalize_path: Path | None
    config: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    normalized: bool = False
    """The run's config records observation normalisation (its statistics are required)."""
    manifest: list[str] = field(default_factory=list)
    """Files checked against ``SHA256SUMS`` ([] without one)."""
    block: Any = None
    """The hyperparameters parsed (:class:`agents.train.TrainConfig`)."""


def open_run_folder(
    spec: str | Path,
    *,
    algo: str | None = None,
    model_file: str | Path = MODEL_FILE,
    trust: bool = False,
) -> RunFolder:
    """Check a run folder and say what to load from it (the one entry point).

    :param spec: a folder written by ``swcf train``, or ``pretrained:<algo>``.
    :param algo: needed only when the folder has no ``config.yaml``.
    :param model_file: the model inside the folder (default ``model.zip``), e.g.
        ``eval/best_model.zip``; its statistics are the ones beside it.
    :param trust: a legacy ``.pkl`` statistics file may be used (it is unpickled later).
    :raises FileNotFoundError: no folder, no config (and no ``algo``), no model.
    :raises ValueError: any check of the module docstring fails, naming the file.
    """
    root = existing_run_dir(spec)
    from agents.train import ALGOS, parse_block

    pretrained = str(spec).startswith(PRETRAINED_PREFIX)
    entries = read_manifest(root)
    if pretrained and entries is None:
        raise ValueError(f"{root}: the shipped agent has no {MANIFEST_FILE} manifest")
    has_config = (root / CONFIG_FILE).exists() or (root / CONFIG_FILE).is_symlink()
    if entries is not None:  # every listed file checked, config.yaml listed, before it is read
        check_digests(root, entries)
        require_listed(root, entries, (CONFIG_FILE,) if has_config else ())
    source = str(root / CONFIG_FILE)
    if has_config:
        cfg = read_run_config(root)
    elif algo is None:
        raise FileNotFoundError(f"{source} not found (is {root} a run folder of swcf train?)")
    else:
        cfg = {"algo": algo, "env_id": "SWCF-v0", "hyperparams": {}}
    name = algo or cfg["algo"]
    if not isinstance(name, str) or name not in ALGOS:
        raise ValueError(f"{root}: unknown algo {quote(name)}; expected one of {sorted(ALGOS)}")
    env_id = check_env_id(cfg.get("env_id", "SWCF-v0"), source=source)
    hyper = dict(cfg.get("hyperparams") or {})
    env_kwargs = check_env_kwargs(hyper.get("env_kwargs"), env_id, source=source)
    block = parse_block(
        {"n_timesteps": 1, "policy": "MlpPolicy", **hyper}, name, env_id, source=source
    )

    model_path = inside(root, model_file, what="model")
    check_checkpoint(model_path)
    vn_path = find_vecnormalize(checkpoint_vecnormalize_path(model_path))
    if vn_path is not None:
        inside(root, _relative_name(root, vn_path), what="VecNormalize statistics")
        if vn_path.suffix != VECNORM_SUFFIX and not trust:
            raise UntrustedFileError(
                f"{vn_path} is a pickle, and unpickling can run code: load it only if you "
                "trust it (--trust); swcf writes statistics as .npz"
            )
    elif block.normalize:
        raise FileNotFoundError(
            f"{checkpoint_vecnormalize_path(model_path)} not found: the run normalises "
            f"observations ({source}), and without its statistics the model would run on "
            "un-normalised observations"
        )
    if entries is not None:
        read = [_relative_name(root, model_path)]
        if has_config:
            read.append(CONFIG_FILE)
        if vn_path is not None:
            read.append(_relative_name(root, vn_path))
        require_listed(root, entries, tuple(read))
    return RunFolder(
        root=root,
        algo=name,
        env_id=env_id,
        model_path=model_path,
        vecnormalize_path=vn_path,
        config=cfg,
        env_kwargs=env_kwargs,
        normalized=bool(block.normalize),
        manifest=list(entries or {}),
        block=block,
    )


def open_checkpoint(spec: str | Path, *, algo: str, trust: bool = False) -> RunFolder:
    """The model ``train(resume=spec)`` continues: a run folder's ``model.zip``,
    ``pretrained:NAME``, or a checkpoint zip (``RUN/checkpoints/rl_model_N_steps.zip``),
    checked as :func:`open_run_folder` checks (manifest, statistics, paths).

    :param algo: the algorithm of the run being trained (used where the folder has no
        ``config.yaml``).
    """
    root = resolve_run_dir(spec)
    if root.is_dir():
        return open_run_folder(spec, algo=algo, trust=trust)
    if not root.is_file():
        raise FileNotFoundError(f"checkpoint not found: {root}")
    run = run_dir_of(root)
    return open_run_folder(run, algo=algo, model_file=model_file_in(run, root), trust=trust)


def model_file_in(run_dir: Path, model_path: str | Path) -> str:
    """``model_path`` (a zip the user named) relative to ``run_dir``.

    :raises ValueError: it is outside ``run_dir``.
    """
    try:
        return _relative_name(run_dir, Path(model_path))
    except ValueError:
        raise ValueError(f"model {model_path} is outside the run folder {run_dir}") from None


@dataclass
class LoadedModel:
    """A trained model and its frozen observation normalisation, usable as a policy."""

    model: Any
    vecnormalize: Any
    algo: str
    env_id: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    run_dir: Path | None = None
    config: dict[str, Any] = field(default_factory=dict)

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's ``predict`` on the normalised observation."""
        obs = observation
        if self.vecnormalize is not None:
            obs = self.vecnormalize.normalize_obs(np.asarray(observation))
        return self.model.predict(
            obs, state=state, episode_start=episode_start, deterministic=deterministic
        )


def frozen_vecnormalize(
    path: str | Path, observation_space: Any, action_space: Any, *, trust: bool = False
) -> Any:
    """VecNormalize statistics frozen (``training=False``, ``norm_reward=False``) for
    these spaces: ``.npz`` (a ``.pkl`` only with ``trust``: :func:`load_vecnormalize`)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    class _SpacesOnly(gym.Env):
        def __init__(self) -> None:
            self.observation_space = observation_space
            self.action_space = action_space

    vn = load_vecnormalize(path, DummyVecEnv([_SpacesOnly]), trust=trust)
    vn.training = False
    vn.norm_reward = False
    return vn


def env_spaces(env_id: str, env_kwargs: Mapping[str, Any], *, source: str) -> tuple[Any, Any]:
    """Observation and action space of ``gym.make(env_id, **env_kwargs)``.

    :raises ValueError: the env refuses the keywords (naming ``source``).
    """
    from agents.train import gym_make

    try:
        env = gym_make(env_id, **env_kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{source}: env_kwargs {quote(dict(env_kwargs))} of {env_id}: {one_line(exc, 300)}"
        ) from exc
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def load_model(
    run_dir: str | Path,
    *,
    algo: str | None = None,
    model_file: str | Path = MODEL_FILE,
    trust: bool = False,
) -> LoadedModel:
    """Load ``run_dir/model.zip`` (algo from ``config.yaml``) with its VecNormalize frozen,
    after every check of :func:`open_run_folder`.

    Nothing is unpickled unless ``trust``: the model's serialized entries are rebuilt from
    ``config.yaml`` and the env's spaces, the statistics are ``.npz``.

    :param run_dir: a folder written by ``swcf train``, or ``pretrained:<algo>``.
    :param algo: needed only when the folder has no ``config.yaml``.
    :param model_file: e.g. ``eval/best_model.zip`` or ``checkpoints/rl_model_N_steps.zip``
        (inside the folder); the VecNormalize file next to it is used.
    :raises ValueError: a corrupted file, a failed check, or a pickle without ``trust``.
    """
    from agents.train import ALGOS

    run = open_run_folder(run_dir, algo=algo, model_file=model_file, trust=trust)
    obs_space, act_space = env_spaces(run.env_id, run.env_kwargs, source=str(run.root))
    model = load_sb3_model(
        ALGOS[run.algo],
        run.model_path,
        observation_space=obs_space,
        action_space=act_space,
        policy=run.block.policy,
        policy_kwargs=run.block.policy_kwargs,
        algo_kwargs=run.block.algo_kwargs,
        trust=trust,
        device="cpu",
    )
    vn = (
        frozen_vecnormalize(
            run.vecnormalize_path, model.observation_space, model.action_space, trust=trust
        )
        if run.vecnormalize_path is not None
        else None
    )
    return LoadedModel(
        model=model,
        vecnormalize=vn,
        algo=run.algo,
        env_id=run.env_id,
        env_kwargs=run.env_kwargs,
        run_dir=run.root,
        config=run.config,
    )
