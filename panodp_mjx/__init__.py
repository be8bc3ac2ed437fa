"""panodp-mjx: MuJoCo-MJX swarm simulator and differentiable-physics trainer for panoramic-depth quadrotor policies."""

from panodp_mjx import _warp_probe

__version__ = "0.1.0"
_warp_probe.install()
