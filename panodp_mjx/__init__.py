"""panodp-mjx: MuJoCo-MJX swarm simulator and differentiable-physics trainer for panoramic-depth quadrotor policies."""

import importlib

from panodp_mjx import _warp_probe

__version__ = "0.1.0"
_warp_probe.install()
_LAZY_MODULES = {"envs": "panodp_mjx.learn.envs"}  # `panodp_mjx.envs.make(...)` after a bare `import panodp_mjx`


def load_policy(directory):
    """An exported policy as a callable `policy(panorama, state10, carry) -> (action6, carry)`.

    See `panodp_mjx.policy.inference.load_policy` (imported here on first use, so `import panodp_mjx` stays light).
    """
    from panodp_mjx.policy.inference import load_policy as _load
    return _load(directory)


def __getattr__(name):
    if name in _LAZY_MODULES:
        return importlib.import_module(_LAZY_MODULES[name])
    raise AttributeError(f"module 'panodp_mjx' has no attribute {name!r}")


__all__ = ["load_policy", "envs", "__version__"]
