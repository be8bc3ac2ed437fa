"""Checkpoints: Orbax for resumable training state; a small msgpack + JSON export for shipped policies."""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
from typing import Any

import jax
from flax import serialization

from panodp_mjx.errors import ConfigError, FileFormatError

POLICY_FILE = "params.msgpack"
META_FILE = "meta.json"
_CKPT_NAME = re.compile(r"^ckpt_(\d+)$")


def checkpoint_step(path: str) -> int:
    """The training step of a checkpoint folder named ckpt_<step>."""
    m = _CKPT_NAME.match(os.path.basename(os.path.normpath(path)))
    if not m:
        raise FileFormatError(f"{path}: not a checkpoint folder name (expected ckpt_<step>)")
    return int(m.group(1))


def save_train_state(directory: str, step: int, state: Any, keep: int = 2) -> str:
    """Saves `state` under directory/ckpt_<step> with Orbax; keeps the newest `keep` checkpoints by step.

    The checkpoint just written is never removed, whatever else the folder holds; only older steps are.
    """
    import orbax.checkpoint as ocp
    directory = os.path.abspath(directory)
    path = os.path.join(directory, f"ckpt_{step:08d}")
    ckptr = ocp.StandardCheckpointer()
    ckptr.save(path, jax.device_get(state), force=True)
    ckptr.wait_until_finished()
    older = [p for p in list_checkpoints(directory) if checkpoint_step(p) < step]
    for old in older[:max(0, len(older) - (keep - 1))]:
        shutil.rmtree(old, ignore_errors=True)
    return path


def list_checkpoints(directory: str) -> list[str]:
    """Finished checkpoint folders ckpt_<step> in `directory`, oldest step first (Orbax temporaries excluded)."""
    if not os.path.isdir(directory):
        return []
    names = [n for n in os.listdir(directory) if _CKPT_NAME.match(n)
             and os.path.isdir(os.path.join(directory, n))]
    names.sort(key=lambda n: int(_CKPT_NAME.match(n).group(1)))
    return [os.path.join(os.path.abspath(directory), n) for n in names]


def restore_train_state(path: str, target: Any) -> Any:
    """Restores an Orbax checkpoint onto the structure (and dtypes) of `target`.

    Raises:
      FileFormatError: the checkpoint is missing, truncated or has another structure (naming the folder).
    """
    import orbax.checkpoint as ocp
    abstract = jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, jax.device_get(target))
    if not os.path.isdir(path):
        raise FileFormatError(f"{path}: no such checkpoint folder")
    try:
        return ocp.StandardCheckpointer().restore(os.path.abspath(path), abstract)
    except Exception as e:  # Orbax / TensorStore raise many types for truncated or foreign files
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise FileFormatError(f"{path}: unreadable checkpoint ({type(e).__name__}: {msg[:300]})") from None


def restore_latest(directory: str, target: Any) -> tuple[Any, str]:
    """Restores the newest readable checkpoint in `directory`; an unreadable newer one is warned about and skipped.

    Returns:
      (state, path of the checkpoint restored).
    Raises:
      FileFormatError: no checkpoint there, or none of them readable.
    """
    ckpts = list_checkpoints(directory)
    if not ckpts:
        raise FileFormatError(f"{directory}: no checkpoint (ckpt_<step>) to restore")
    errors = []
    for path in reversed(ckpts):
        try:
            state = restore_train_state(path, target)
        except FileFormatError as e:
            errors.append(str(e))
            print(f"warning: {e}; falling back to the previous checkpoint", file=sys.stderr, flush=True)
            continue
        if int(state.step) != checkpoint_step(path):
            errors.append(f"{path}: holds step {int(state.step)}, not {checkpoint_step(path)}")
            print(f"warning: {errors[-1]}; falling back to the previous checkpoint", file=sys.stderr, flush=True)
            continue
        return state, path
    raise FileFormatError(f"{directory}: no readable checkpoint ({'; '.join(errors)})")


def set_aside(path: str, label: str) -> str:
    """Renames `path` to `path`.<label> (with a counter if taken) instead of deleting it; returns the new path."""
    base = os.path.normpath(path) + f".{label}"
    new, n = base, 1
    while os.path.exists(new):
        new, n = f"{base}-{n}", n + 1
    os.rename(path, new)
    return new


def export_policy(directory: str, params: Any, meta: dict) -> str:
    """Writes deployable weights (params.msgpack, a few MB) and meta.json (variant, configs, metrics)."""
    os.makedirs(directory, exist_ok=True)
    for name, data in ((POLICY_FILE, serialization.to_bytes(jax.device_get(params))),
                       (META_FILE, json.dumps(meta, indent=2, allow_nan=False).encode())):
        tmp = os.path.join(directory, name + ".tmp")
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, os.path.join(directory, name))
    return directory


def load_policy(directory: str, target_params: Any) -> tuple[Any, dict]:
    """Reads an exported policy directory onto the structure of `target_params`; returns (params, meta).

    Raises:
      FileFormatError: a file missing, unreadable, or weights of another structure (naming the file).
    """
    meta = read_meta(directory)
    pfile = os.path.join(directory, POLICY_FILE)
    if not os.path.isfile(pfile):
        raise FileFormatError(f"{directory}: not a policy checkpoint ({POLICY_FILE} missing)")
    with open(pfile, "rb") as f:
        raw = f.read()
    try:
        params = serialization.from_bytes(target_params, raw)
    except Exception as e:  # msgpack and flax raise several types for truncated or foreign data
        raise FileFormatError(f"{pfile}: not weights of this policy ({type(e).__name__}: "
                              f"{str(e).splitlines()[0][:200] if str(e) else 'no detail'}); variant in meta.json: "
                              f"{meta.get('variant')!r}") from None
    shapes = jax.tree_util.tree_map(lambda x: getattr(x, "shape", None), target_params)
    got = jax.tree_util.tree_map(lambda x: getattr(x, "shape", None), params)
    if jax.tree_util.tree_structure(params) != jax.tree_util.tree_structure(target_params) or shapes != got:
        raise FileFormatError(f"{pfile}: weights of another policy shape (variant in meta.json: "
                              f"{meta.get('variant')!r})")
    return params, meta


def read_meta(directory: str) -> dict:
    """meta.json of an exported policy directory.

    Raises:
      ConfigError: the directory holds no meta.json. FileFormatError: it is not a JSON object.
    """
    mfile = os.path.join(directory, META_FILE)
    if not os.path.isfile(mfile):
        raise ConfigError(f"{directory}: not a policy checkpoint ({META_FILE} missing)")
    try:
        with open(mfile) as f:
            meta = json.load(f)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise FileFormatError(f"{mfile}: not valid JSON ({e})") from None
    if not isinstance(meta, dict):
        raise FileFormatError(f"{mfile}: expected a JSON object, got {type(meta).__name__}")
    return meta
