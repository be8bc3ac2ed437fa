"""Controller interface: what every policy or planner sees (Observation) and returns (world-frame acceleration)."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Protocol

import jax
import jax.numpy as jnp
from flax import struct

from panodp_mjx.errors import ConfigError
from panodp_mjx.resources import POLICY_CONTROLLERS

# The last seven are the pre-freeze settings of the privileged planners (panodp_mjx.baselines.TUNED_NAMES; a test
# keeps the two lists equal): reference rows, never ranked.
CONTROLLER_NAMES = ("goal", "panodp", "dpd", "no_gru", "no_circular", "concat_mlp", "dcbf", "ramft", "cbfaf",
                    "hilcbf", "dwa", "apf", "orca", "dcbf_tuned", "ramft_tuned", "cbfaf_tuned", "hilcbf_tuned",
                    "dwa_tuned", "apf_tuned", "orca_tuned")
# `make` keyword arguments of the learned controllers: {keyword: the controllers it applies to}.
POLICY_OPTIONS = {"checkpoint": POLICY_CONTROLLERS, "camera_width": POLICY_CONTROLLERS,
                  "backend": POLICY_CONTROLLERS, "stitch": ("panodp", "no_gru", "no_circular")}


def policy_kwargs(controller: str, options: dict, name: Callable[[str], str] = lambda key: key) -> dict:
    """The `make(controller, **kwargs)` keywords among `options` ({POLICY_OPTIONS key: value or None}).

    Args:
      name: how an error names an option (e.g. its command-line flag, or `Class.field:`).
    Raises:
      ConfigError: an option given (not None) for a controller it does not apply to, naming the option and the
        controllers it applies to.
    """
    kwargs = {}
    for key, value in options.items():
        if value is None:
            continue
        if controller not in POLICY_OPTIONS[key]:
            raise ConfigError(f"{name(key)} applies to {', '.join(POLICY_OPTIONS[key])}, not {controller!r}")
        kwargs[key] = value
    return kwargs


@struct.dataclass
class ObstacleState:
    """Obstacles as bounding spheres in the world frame (privileged planners only).

    pos_w (M, 3), vel_w (M, 3), radius (M,). Non-sphere geoms are given their bounding sphere; the floor is not
    included (planners keep altitude through their goal term).
    """

    pos_w: jax.Array
    vel_w: jax.Array
    radius: jax.Array


@struct.dataclass
class Observation:
    """Everything a controller may read at one control step, for the N drones of one world.

    Onboard (all controllers): state_vec (N, 10) (paper Eq. state_vec), yaw (N,), panorama (N, h, w) pooled
    policy input or None, depth (N, C, H0, W0) metres or None.
    Privileged (classical planners only; a learned policy must not read them): pos_w, vel_w, goal_w (N, 3),
    v_max (N,), radius (N,), active (N,) (False = frozen after a collision or parked), obstacles, t (s).
    """

    state_vec: jax.Array
    yaw: jax.Array
    pos_w: jax.Array
    vel_w: jax.Array
    goal_w: jax.Array
    v_max: jax.Array
    radius: jax.Array
    active: jax.Array
    obstacles: ObstacleState
    t: jax.Array
    panorama: jax.Array | None = None
    depth: jax.Array | None = None


class Controller(Protocol):
    """A decentralised controller for the drones of one world.

    Attributes:
      name: registry name.
      needs_panorama: the env must compute the panorama (sensing) for it.
      privileged: it reads neighbour / obstacle state (documented in results tables).
    Methods:
      init(n_drones, rng) -> carry: per-episode recurrent state (a pytree; () if none).
      act(carry, obs, rng) -> (carry, accel_cmd_w (N, 3)): desired acceleration, world frame, m/s^2.
    Both must be pure and jittable; the same code serves one world or, under vmap, many.
    """

    name: str
    needs_panorama: bool
    privileged: bool

    def init(self, n_drones: int, rng: jax.Array) -> Any: ...

    def act(self, carry: Any, obs: Observation, rng: jax.Array) -> tuple[Any, jax.Array]: ...


_REGISTRY: dict[str, Callable[..., Controller]] = {}


def register(name: str):
    """Decorator: registers a factory `f(**kwargs) -> Controller` under `name`."""
    def deco(fn):
        _REGISTRY[name] = fn
        return fn
    return deco


def make(name: str, **kwargs) -> Controller:
    """Builds the controller called `name` (see CONTROLLER_NAMES)."""
    _load_all()
    if name not in _REGISTRY:
        raise ValueError(f"controller {name!r} is not available; choose one of {sorted(_REGISTRY)}")
    return _REGISTRY[name](**kwargs)


def _load_all() -> None:
    import importlib
    for mod in ("panodp_mjx.controllers.goal", "panodp_mjx.baselines", "panodp_mjx.policy.controller"):
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as e:
            if e.name != mod:
                raise


def goal_velocity_w(obs: Observation) -> jax.Array:
    """Speed-clamped goal-directed velocity command (N, 3), world frame."""
    from panodp_mjx.sim.observation import goal_command_w
    return goal_command_w(obs.pos_w, obs.goal_w, obs.v_max)
