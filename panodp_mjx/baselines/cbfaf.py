"""`cbfaf`: CBF filter with adaptive decay rates on an acceleration field (after Goncalves et al. 2024).

Reconstruction (the paper was not available; docs/BASELINES.md section CBF-AF): the goal velocity field
v_f(p) = v_max sat(g - p) becomes an acceleration field a_f = J_vf(p) v + k_a (v_f(p) - v) (J_vf by jax.jacfwd),
filtered by the HOCBF-QP of `dcbf` with two changes:

* every neighbour is a moving obstacle at constant velocity: agent i enforces the whole pairwise constraint
  (no effort sharing);
* the outer decay rate of every collision constraint is a decision variable, the optimal-decay CBF of Zeng,
  Zhang & Sreenath (ACC 2021): psi1dot + omega_k alpha2 psi1 >= 0 with cost p_omega (omega_k - 1)^2.

Minimising the QP over each omega_k in closed form (infimal convolution of two quadratics) leaves the same QP in a
alone with per-row slack weights rho_k = rho p_omega / (p_omega + rho c_k^2), c_k = alpha2 max(psi1_k, 0) / |g_k|:
a constraint far from its boundary (large psi1) is relaxed by raising its decay rate, one at the boundary
(psi1 -> 0) is hard. This is exact, not an approximation of the adaptive-rate QP.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from panodp_mjx.baselines import common as C
from panodp_mjx.controllers.base import Observation
from panodp_mjx.sim.norms import clip_norm


def _field(p, goal, v_max):
    d = goal - p
    dist = jnp.sqrt(jnp.sum(d * d) + 1e-12)
    return d / dist * jnp.minimum(dist, v_max)


def acceleration_field(obs: Observation, k_a: float) -> jax.Array:
    """a_f = J_vf(p) v + k_a (v_f(p) - v) for the goal field v_f(p) = v_max sat(g - p). (N, 3)."""
    vf = jax.vmap(_field)(obs.pos_w, obs.goal_w, obs.v_max)
    jac = jax.vmap(jax.jacfwd(_field))(obs.pos_w, obs.goal_w, obs.v_max)
    return jnp.einsum("nij,nj->ni", jac, obs.vel_w) + k_a * (vf - obs.vel_w)


@dataclasses.dataclass(frozen=True)
class CBFAF(C.Planner):
    """CBF-AF parameters (values and reasons in docs/BASELINES.md).

    alpha1, alpha2: nominal HOCBF rates (1/s), as D-CBF (frozen 3, 1; `cbfaf_tuned` 3, 3). p_omega: cost of moving a decay multiplier omega_k away
      from 1, in (m/s^2)^2 per unit^2 (normalised rows): small = aggressive (late braking), large = plain HOCBF.
    k_a: acceleration-field tracking gain (1/s). Others as D-CBF.
    """

    alpha1: float = 3.0
    alpha2: float = 1.0
    p_omega: float = 10.0
    alpha_v: float = 2.0
    margin: float = 0.1
    k_a: float = 2.0
    rho: float = 1.0e3
    qp_iters: int = 10
    k_neighbours: int = C.K_NEIGHBOURS
    k_obstacles: int = C.K_OBSTACLES
    name: str = "cbfaf"

    def act(self, carry, obs: Observation, rng: jax.Array):
        nb = C.neighbours(obs, self.k_neighbours, self.r_sense)
        ob = C.obstacles(obs, self.k_obstacles, self.r_sense)
        a_f = clip_norm(acceleration_field(obs, self.k_a), self.a_max)
        r_i = obs.radius[:, None]
        g_nb, b_nb, _, psi_nb = C.hocbf_rows(nb.dp, nb.dv, r_i + nb.radius + self.margin, self.alpha1, self.alpha2)
        g_ob, b_ob, _, psi_ob = C.hocbf_rows(ob.dp, ob.dv, r_i + ob.radius + self.margin, self.alpha1, self.alpha2)
        g_v, b_v = C.speed_row(obs.vel_w, obs.v_max, self.alpha_v)
        n = obs.pos_w.shape[0]
        g_bx, b_bx = C.box_rows(n, self.a_max, obs.pos_w.dtype)
        g = jnp.concatenate([g_nb, g_ob, g_v[:, None], g_bx], axis=1)
        b = jnp.concatenate([b_nb, b_ob, b_v[:, None], b_bx], axis=1)
        valid = jnp.concatenate([nb.valid, ob.valid, jnp.ones((n, 7), bool)], axis=1)
        gn = jnp.linalg.norm(g, axis=-1)
        psi = jnp.concatenate([psi_nb, psi_ob, jnp.zeros((n, 7), g.dtype)], axis=1)
        c = self.alpha2 * jnp.maximum(psi, 0.0) / jnp.maximum(gn, 1e-9)  # normalised d b / d omega
        rho_k = self.rho * self.p_omega / (self.p_omega + self.rho * c * c)
        g, b, _ = C.normalise_rows(g, b, valid)
        a = C.soft_qp(a_f, g, b, rho_k, iters=self.qp_iters)
        return carry, C.command(a, obs, self.a_max, self.drag, self.floor_guard)
