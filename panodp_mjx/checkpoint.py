"""Checkpoints: Orbax for resumable training state; a small msgpack + JSON export for shipped policies."""

from __future__ import annotations

import json
import os
from typing import Any

import jax
import numpy as np
from flax import serialization

from panodp_mjx.errors import ConfigError

POLICY_FILE = "params.msgpack"
META_FILE = "meta.json"


def save_train_state(directory: str, step: int, state: Any, keep: int = 2) -> str:
    """Saves `state` under directory/ckpt_<step> with Orbax; keeps the newest `keep` checkpoints."""
    import orbax.checkpoint as ocp
    directory = os.path.abspath(directory)
    path = os.path.join(directory, f"ckpt_{step:08d}")
    ckptr = ocp.StandardCheckpointer()
    ckptr.save(path, jax.device_get(state), force=True)
    ckptr.wait_until_finished()
    for old in list_checkpoints(directory)[:-keep]:
        import shutil
        shutil.rmtree(old, ignore_errors=True)
    return path


def list_checkpoints(directory: str) -> list[str]:
    if not os.path.isdir(directory):
        return []
    names = sorted(n for n in os.listdir(directory) if n.startswith("ckpt_") and not n.endswith(".tmp")
                   and "orbax-checkpoint-tmp" not in n)
    return [os.path.join(os.path.abspath(directory), n) for n in names]


def restore_train_state(path: str, target: Any) -> Any:
    """Restores an Orbax checkpoint onto the structure (and dtypes) of `target`."""
    import orbax.checkpoint as ocp
    abstract = jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, jax.device_get(target))
    return ocp.StandardCheckpointer().restore(os.path.abspath(path), abstract)


def export_policy(directory: str, params: Any, meta: dict) -> str:
    """Writes deployable weights (params.msgpack, a few MB) and meta.json (variant, configs, metrics)."""
    os.makedirs(directory, exist_ok=True)
    with open(os.path.join(directory, POLICY_FILE), "wb") as f:
        f.write(serialization.to_bytes(jax.device_get(params)))
    with open(os.path.join(directory, META_FILE), "w") as f:
        json.dump(meta, f, indent=2)
    return directory


def load_policy(directory: str, target_params: Any) -> tuple[Any, dict]:
    """Reads an exported policy directory onto the structure of `target_params`; returns (params, meta)."""
    pfile, mfile = os.path.join(directory, POLICY_FILE), os.path.join(directory, META_FILE)
    for f in (pfile, mfile):
        if not os.path.isfile(f):
            raise ConfigError(f"{directory}: not a policy checkpoint ({os.path.basename(f)} missing)")
    with open(mfile) as f:
        meta = json.load(f)
    with open(pfile, "rb") as f:
        params = serialization.from_bytes(target_params, f.read())
    return params, meta


def read_meta(directory: str) -> dict:
    mfile = os.path.join(directory, META_FILE)
    if not os.path.isfile(mfile):
        raise ConfigError(f"{directory}: not a policy checkpoint ({META_FILE} missing)")
    with open(mfile) as f:
        return json.load(f)
