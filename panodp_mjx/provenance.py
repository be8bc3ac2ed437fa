"""Provenance stamps recorded in every result file: the run's date, wall-clock time, device and package versions."""
from __future__ import annotations

import datetime


def today() -> str:
    """The run's date (ISO, local clock)."""
    return datetime.date.today().isoformat()


def now() -> str:
    """Wall-clock time to the second (ISO), for 'written' stamps."""
    return datetime.datetime.now().isoformat(timespec="seconds")


def device_kind() -> str:
    """'platform:device kind' of the default JAX device, e.g. 'gpu:NVIDIA H100 80GB HBM3' or 'cpu:cpu'."""
    import jax
    d = jax.devices()[0]
    return f"{d.platform}:{d.device_kind}"


# Packages whose versions a result depends on (physics, autodiff, policy); recorded in every result file.
VERSIONED = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "flax", "optax", "numpy")


def versions() -> dict:
    """{package: installed version (None if absent)} for VERSIONED, plus 'python'."""
    import platform
    from importlib import metadata
    out = {}
    for name in VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    out["python"] = platform.python_version()
    return out
