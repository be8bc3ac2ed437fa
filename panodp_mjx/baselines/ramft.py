"""`ramft`: topological-neighbour flocking with repulsive obstacle avoidance (after Park et al. 2024).

Reconstruction (the paper was not available; docs/BASELINES.md section RAMFT): Olfati-Saber's flocking
algorithm 2 (IEEE TAC 2006) with alpha-agents = the k nearest drones (topological neighbourhood, k = 7 after
Ballerini et al. 2008) instead of a metric radius, beta-agents for the obstacle spheres and a gamma-agent at the
drone's own goal:

  a_i = c1a sum_j phi_alpha(|p_j - p_i|_s) n_ij + c2a sum_j a_ij (v_j - v_i)               (alpha: lattice + alignment)
      + c1b sum_o phi_beta(|ph_o - p_i|_s) nh_io + c2b sum_o b_io (vh_o - v_i)             (beta: obstacles)
      + c_g (v_max sigma1(g_i - p_i) - v_i)                                                (gamma: goal)

with |z|_s the sigma-norm, n_ij = (p_j - p_i) / sqrt(1 + eps |p_j - p_i|^2), a_ij = rho_h(|p_j - p_i|_s / r_alpha),
phi_alpha(z) = rho_h(z / r_alpha) phi(z - d_alpha), phi(z) = ((a + b) sigma1(z + c) + (a - b)) / 2,
phi_beta(z) = rho_h(z / d_beta)(sigma1(z - d_beta) - 1); the beta-agent of sphere (c, R + r_i) is the closest
surface point ph = mu p_i + (1 - mu) c, mu = (R + r_i)/|p_i - c|, moving with vh = mu (I - e e^T) v_i (+ the
sphere's own velocity). The gamma term is Olfati-Saber's -c1g sigma1(p - g) - c2g v with c1g = c_g v_max,
c2g = c_g, so the drone cruises at its own v_max; the sum is then clipped to a_max.
One addition to Olfati-Saber (documented): the separation of a pair grows with its closing speed,
d_ij = d + t_headway max(0, closing speed) (r_ij = r_ratio d_ij; likewise d'_io for a sphere), because no fixed d
both avoided a 3 m/s head-on and avoided stalling at 2 m/s. The "resilient" part of RAMFT (tolerating faulty
neighbours) has no counterpart here (no faulty agents).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from panodp_mjx.baselines import common as C
from panodp_mjx.controllers.base import Observation
from panodp_mjx.sim.norms import clip_norm


def _bump(z, h):
    return jnp.where(z < h, 1.0, jnp.where(z <= 1.0, 0.5 * (1.0 + jnp.cos(math.pi * (z - h) / (1.0 - h))), 0.0))


def _sigma1(z):
    return z / jnp.sqrt(1.0 + z * z)


@dataclasses.dataclass(frozen=True)
class RAMFT(C.Planner):
    """RAMFT parameters (values and reasons in docs/BASELINES.md).

    k_topo: topological neighbours. d_lattice: desired inter-drone distance d (m); r_ratio: r = r_ratio d.
    d_obstacle: beta-interaction range d' from the sphere surface (m). eps: sigma-norm parameter.
    a, b: phi's gains (a = b: symmetric lattice force). h_alpha, h_beta: bump-function plateaus.
    c1_alpha, c1_beta: position gains; c2 = 2 sqrt(c1) (critical damping); c_gamma: goal gain (1/s).
    t_headway: speed-adaptive part of d and d' (s).
    """

    k_topo: int = 7
    d_lattice: float = 1.0
    r_ratio: float = 1.2
    d_obstacle: float = 0.8
    eps: float = 0.1
    a: float = 5.0
    b: float = 5.0
    h_alpha: float = 0.2
    h_beta: float = 0.9
    c1_alpha: float = 5.0
    c1_beta: float = 10.0
    c_gamma: float = 2.0
    t_headway: float = 0.3
    k_obstacles: int = C.K_OBSTACLES
    name: str = "ramft"

    def act(self, carry, obs: Observation, rng: jax.Array):
        eps = self.eps
        sn = lambda d: (jnp.sqrt(1.0 + eps * d * d) - 1.0) / eps  # sigma-norm of a scalar distance
        c_ab = abs(self.a - self.b) / math.sqrt(4.0 * self.a * self.b)
        phi = lambda z: 0.5 * ((self.a + self.b) * _sigma1(z + c_ab) + (self.a - self.b))
        c2_alpha, c2_beta = 2.0 * math.sqrt(self.c1_alpha), 2.0 * math.sqrt(self.c1_beta)

        # alpha-agents: k topological neighbours (within r_s); the bump cuts interaction beyond r = r_ratio d
        nb = C.neighbours(obs, self.k_topo, self.r_sense)
        rel = -nb.dp  # p_j - p_i
        z = C.sigma_norm(rel, eps)
        n_ij = rel / jnp.sqrt(1.0 + eps * jnp.sum(rel * rel, -1, keepdims=True))
        w = nb.valid.astype(rel.dtype)
        # speed-adaptive separation: d_ij = d + t_headway * closing speed (r_ij = r_ratio d_ij)
        closing = jnp.maximum(-jnp.sum(nb.dp * nb.dv, -1) / jnp.maximum(nb.dist, 1e-6), 0.0)
        d_ij = self.d_lattice + self.t_headway * closing
        d_a, r_a = sn(d_ij), sn(self.r_ratio * d_ij)
        f_lat = jnp.sum((w * _bump(z / r_a, self.h_alpha) * phi(z - d_a))[..., None] * n_ij, 1)
        f_align = jnp.sum((w * _bump(z / r_a, self.h_alpha))[..., None] * (-nb.dv), 1)

        # beta-agents: closest surface point of every (inflated) sphere
        ob = C.obstacles(obs, self.k_obstacles, self.r_sense)
        big_r = ob.radius + obs.radius[:, None]
        mu = big_r / jnp.maximum(ob.dist, 1e-6)
        e = ob.dp / jnp.maximum(ob.dist, 1e-6)[..., None]  # from centre to drone
        v_i = obs.vel_w[:, None, :]
        v_o = v_i - ob.dv
        v_rel = v_i - v_o
        vh = v_o + mu[..., None] * (v_rel - jnp.sum(v_rel * e, -1, keepdims=True) * e)
        rel_b = -(1.0 - mu)[..., None] * ob.dp  # ph - p_i
        zb = C.sigma_norm(rel_b, eps)
        closing_b = jnp.maximum(-jnp.sum(ob.dp * ob.dv, -1) / jnp.maximum(ob.dist, 1e-6), 0.0)
        d_b = sn(self.d_obstacle + self.t_headway * closing_b)
        nh = rel_b / jnp.sqrt(1.0 + eps * jnp.sum(rel_b * rel_b, -1, keepdims=True))
        wb = ob.valid.astype(rel.dtype)
        bump_b = _bump(zb / d_b, self.h_beta)
        f_obs = jnp.sum((wb * bump_b * (_sigma1(zb - d_b) - 1.0))[..., None] * nh, 1)
        f_obs_d = jnp.sum((wb * bump_b)[..., None] * (vh - v_i), 1)

        # gamma-agent: the goal
        delta = obs.goal_w - obs.pos_w
        f_goal = self.c_gamma * (obs.v_max[:, None] * _sigma1_vec(delta) - obs.vel_w)

        a = (self.c1_alpha * f_lat + c2_alpha * f_align + self.c1_beta * f_obs + c2_beta * f_obs_d + f_goal)
        return carry, C.command(clip_norm(a, self.a_max), obs, self.a_max, self.drag, self.floor_guard)


def _sigma1_vec(z):
    return z / jnp.sqrt(1.0 + jnp.sum(z * z, -1, keepdims=True))
