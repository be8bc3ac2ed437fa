"""`apf`: attractive / repulsive artificial potential field (the APF part of APF-CPP, Wang et al., RA-L 2024).

APF-CPP is a grid coverage path planner; only its potential-field idea carries over to point-to-point swarm
navigation, so this is the textbook field it builds on (Khatib 1986), a documented reconstruction
(docs/BASELINES.md section APF):

  F_att = -k_att (p - g)                              if |p - g| <= d_star
        = -k_att d_star (p - g) / |p - g|             otherwise (conic: bounded pull)
  F_rep = sum_{rho < rho0} k_rep (1/rho - 1/rho0) / rho^2 * grad rho,
          rho = |p_i - p_j| - r_i - r_j (drones), |p_i - c| - R - r_i (spheres), grad rho = unit vector away
  a     = F_att + F_rep - k_d v   (then |a| <= a_max)

Velocity parameters are fixed inside the planner (the paper: "DWA and APF-CPP use internally fixed velocity
parameters", hence speed-invariant results): the cruise speed is k_att d_star / k_d whatever the drone's v_max.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from panodp_mjx.baselines import common as C
from panodp_mjx.controllers.base import Observation
from panodp_mjx.sim.norms import clip_norm


@dataclasses.dataclass(frozen=True)
class APF(C.Planner):
    """APF parameters (values and reasons in docs/BASELINES.md).

    k_att: attraction gain (1/s^2); d_star: switch to the conic well (m); k_d: damping (1/s). Cruise speed
      k_att d_star / k_d = 1.5 m/s (fixed, mid-range of the benchmark's U(0.75, 3.25)).
    k_rep: repulsion gain (m^3/s^2); rho0: influence distance of a surface (m); rho_min: floor on rho in the
      force (m), which keeps it finite at contact.
    """

    k_att: float = 1.0
    d_star: float = 2.25
    k_d: float = 1.5
    k_rep: float = 1.0
    rho0: float = 1.5
    rho_min: float = 0.05
    k_neighbours: int = C.K_NEIGHBOURS
    k_obstacles: int = C.K_OBSTACLES
    name: str = "apf"

    def _rep(self, dp, dist, surf, valid):
        rho = jnp.maximum(surf, self.rho_min)
        mag = jnp.where(valid & (surf < self.rho0), self.k_rep * (1.0 / rho - 1.0 / self.rho0) / rho**2, 0.0)
        return jnp.sum(mag[..., None] * dp / jnp.maximum(dist, 1e-6)[..., None], axis=1)

    def act(self, carry, obs: Observation, rng: jax.Array):
        delta = obs.pos_w - obs.goal_w
        dist = jnp.linalg.norm(delta, axis=-1, keepdims=True)
        f_att = -self.k_att * delta * jnp.minimum(1.0, self.d_star / jnp.maximum(dist, 1e-6))
        nb = C.neighbours(obs, self.k_neighbours, self.r_sense)
        ob = C.obstacles(obs, self.k_obstacles, self.r_sense)
        r_i = obs.radius[:, None]
        f_rep = self._rep(nb.dp, nb.dist, nb.dist - r_i - nb.radius, nb.valid)
        f_rep += self._rep(ob.dp, ob.dist, ob.dist - r_i - ob.radius, ob.valid)
        a = f_att + f_rep - self.k_d * obs.vel_w
        return carry, C.command(clip_norm(a, self.a_max), obs, self.a_max, self.drag, self.floor_guard)
