"""Old home of the safe readers of a run folder; they live in :mod:`agents.run_folder`
now (one module owns the run folder). These names stay importable from here."""

from __future__ import annotations

from agents.run_folder import (
    MANIFEST_FILE,
    PRETRAINED_PREFIX,
    VECNORM_SUFFIX,
    UntrustedFileError,
    find_vecnormalize,
    load_sb3_model,
    load_vecnormalize,
    model_data,
    pretrained_dir,
    resolve_run_dir,
    save_vecnormalize,
    serialized_keys,
    sha256_file,
    verify_manifest,
)

__all__ = [
    "MANIFEST_FILE",
    "PRETRAINED_PREFIX",
    "VECNORM_SUFFIX",
    "UntrustedFileError",
    "find_vecnormalize",
    "load_sb3_model",
    "load_vecnormalize",
    "model_data",
    "pretrained_dir",
    "resolve_run_dir",
    "save_vecnormalize",
    "serialized_keys",
    "sha256_file",
    "verify_manifest",
]
