"""Strict JSON files: results are written atomically, without NaN / Infinity (null instead), and read with errors
that name the file; the result-file helpers the studies share (`read_json_or_none`, `policy_digest`)."""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from panodp_mjx.errors import FileFormatError
from panodp_mjx.resources import LEARNED_CONTROLLERS, POLICY_CONTROLLERS


def strict(obj: Any) -> Any:
    """`obj` with every non-finite float (and NumPy scalar) replaced by None, so json.dumps(allow_nan=False) holds."""
    if isinstance(obj, dict):
        return {k: strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj: Any, **kwargs) -> str:
    """Strict JSON text of `obj` (non-finite numbers as null)."""
    return json.dumps(strict(obj), allow_nan=False, **kwargs)


def write_json(obj: Any, path: str | os.PathLike, indent: int | None = 2) -> str:
    """Writes strict JSON atomically (temporary file + rename: a killed process never leaves half a file)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        f.write(dumps(obj, indent=indent))
    os.replace(tmp, path)
    return path


def read_json(path: str | os.PathLike) -> Any:
    """The parsed JSON of `path`.

    Raises:
      FileFormatError: missing, unreadable or not JSON (naming the file).
    """
    path = os.fspath(path)
    try:
        with open(path) as f:
            return json.load(f)
    except FileNotFoundError:
        raise FileFormatError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise FileFormatError(f"{path}: cannot read ({getattr(e, 'strerror', None) or e})") from None
    except json.JSONDecodeError as e:
        raise FileFormatError(f"{path}: not valid JSON ({e})") from None


# ---------------------------------------------------------------------------------------------------------------
# Result files of the studies (stress, occlusion): shared here so neither study imports the other's privates.

LEARNED_METHODS = LEARNED_CONTROLLERS  # the studies' name for resources.LEARNED_CONTROLLERS


def read_json_or_none(path: str | os.PathLike) -> Any:
    """The parsed JSON of `path`, or None if it is missing, unreadable or not JSON (a run file to redo)."""
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, json.JSONDecodeError):
        return None


def policy_digest(method: str, controller_kwargs: dict | None = None) -> str | None:
    """sha1 (12 hex) of the weights a policy controller (resources.POLICY_CONTROLLERS) runs (its --checkpoint, else
    the shipped policy); None for the other methods. Part of the run signature, so a new policy never reuses an old
    policy's run files."""
    if method not in POLICY_CONTROLLERS:
        return None
    import hashlib
    from panodp_mjx.resources import policy_dir
    try:
        with open(os.path.join(policy_dir(method, (controller_kwargs or {}).get("checkpoint")), "params.msgpack"),
                  "rb") as f:
            return hashlib.sha1(f.read()).hexdigest()[:12]
    except OSError:
        return None
