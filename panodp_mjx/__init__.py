"""panodp-mjx: MuJoCo-MJX swarm simulator and differentiable-physics trainer for panoramic-depth quadrotor policies."""

__version__ = "0.1.0"


def load_policy(directory):
    """An exported policy as a callable `policy(panorama, state10, carry) -> (action6, carry)`.

    See `panodp_mjx.inference.load_policy` (imported here on first use, so `import panodp_mjx` stays light).
    """
    from panodp_mjx.inference import load_policy as _load
    return _load(directory)


__all__ = ["load_policy", "__version__"]
