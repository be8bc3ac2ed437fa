"""panodp-mjx: MuJoCo-MJX swarm simulator and differentiable-physics trainer for panoramic-depth quadrotor policies."""

__version__ = "0.1.0"
