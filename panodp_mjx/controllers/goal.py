"""`goal`: goal-seeking velocity tracking with no avoidance (the reference controller)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from panodp_mjx.controllers.base import Observation, goal_velocity_w, register


@dataclasses.dataclass(frozen=True)
class GoalController:
    """a_cmd = k_v (v_goal - v), v_goal = goal direction at speed min(v_max, distance)."""

    gain: float = 2.0
    name: str = "goal"
    needs_panorama: bool = False
    privileged: bool = True  # reads its own goal and position only; no neighbour state

    def init(self, n_drones: int, rng: jax.Array):
        return ()

    def act(self, carry, obs: Observation, rng: jax.Array):
        return carry, self.gain * (goal_velocity_w(obs) - obs.vel_w)


@register("goal")
def _make(**kwargs) -> GoalController:
    return GoalController(**kwargs)
