"""Compare two trained models weight by weight: did a rerun reproduce a shipped agent?

Usage: ``python -m agents.compare A B`` where each is a model zip of ``swcf train``
(``RUN/model.zip``, ``RUN/checkpoints/rl_model_N_steps.zip``) or a run folder
(``pretrained:td3`` included; its ``model.zip``). The zips' ``*.pth`` members (every
network, target network and optimiser state) are read with
``torch.load(weights_only=True)``, nothing unpickled, and so are the observation
statistics saved beside each zip (``.npz``). Prints one line per differing tensor and a
verdict; exit status 0 when everything is bitwise equal, 1 when something differs, 2 on a
usage error.
"""

from __future__ import annotations

import argparse
import io
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from agents.safe_load import resolve_run_dir
from agents.train import MODEL_FILE, checkpoint_vecnormalize_path


def model_zip(spec: str | Path) -> Path:
    """The model zip that ``spec`` names: a zip file, or a run folder's ``model.zip``.

    :raises FileNotFoundError: neither exists.
    """
    p = Path(spec)
    if p.is_file():
        return p
    root = resolve_run_dir(spec)
    if (root / MODEL_FILE).is_file():
        return root / MODEL_FILE
    raise FileNotFoundError(f"no model zip at {spec} (a .zip, or a run folder with {MODEL_FILE})")


def model_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every tensor of a model zip's ``*.pth`` members as float64/int arrays, keyed
    ``member/name`` (optimiser states flattened to ``member/state/i/key``); the
    ``.npz`` statistics beside it under ``vecnormalize/…``."""
    import torch

    out: dict[str, np.ndarray] = {}

    def add(prefix: str, value: Any) -> None:
        if isinstance(value, torch.Tensor):
            out[prefix] = value.detach().cpu().numpy()
        elif isinstance(value, dict):
            for k, v in value.items():
                add(f"{prefix}/{k}", v)
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                add(f"{prefix}/{i}", v)
        elif isinstance(value, (int, float, bool)):
            out[prefix] = np.asarray(value)

    try:
        with zipfile.ZipFile(path) as zf:
            for name in sorted(n for n in zf.namelist() if n.endswith(".pth")):
                add(name, torch.load(io.BytesIO(zf.read(name)), weights_only=True))
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(f"{path}: not a readable model zip: {exc}") from exc
    stats = checkpoint_vecnormalize_path(path)
    if stats.is_file():
        with np.load(stats, allow_pickle=False) as f:
            for k in f.files:
                if k != "header":
                    out[f"vecnormalize/{k}"] = f[k]
    return out


def compare(a: Path, b: Path) -> list[tuple[str, float]]:
    """(name, largest absolute difference) of every entry not bitwise equal between the
    two models; ``inf`` where an entry is in one only or the shapes differ."""
    return differences(model_arrays(a), model_arrays(b))


def differences(x: dict[str, np.ndarray], y: dict[str, np.ndarray]) -> list[tuple[str, float]]:
    """:func:`compare` on two :func:`model_arrays` results."""
    diffs = []
    for name in sorted(set(x) | set(y)):
        if name not in x or name not in y or x[name].shape != y[name].shape:
            diffs.append((name, float("inf")))
        elif not np.array_equal(x[name], y[name]):
            d = np.abs(x[name].astype(np.float64) - y[name].astype(np.float64))
            diffs.append((name, float(d.max())))
    return diffs


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (module docstring)."""
    ap = argparse.ArgumentParser(
        prog="python -m agents.compare", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("a", help="model zip or run folder (pretrained:ALGO too)")
    ap.add_argument("b", help="model zip or run folder")
    args = ap.parse_args(argv)
    try:
        a, b = model_zip(args.a), model_zip(args.b)
        x = model_arrays(a)
        diffs = differences(x, model_arrays(b))
    except (FileNotFoundError, ValueError) as exc:
        ap.error(str(exc))
    for name, d in diffs:
        print(f"{name}: max |a - b| = {d:.3e}")
    if diffs:
        print(f"{len(diffs)} of {len(x)} entries differ ({a} vs {b})")
        return 1
    print(f"bitwise equal: all {len(x)} entries ({a} vs {b})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
