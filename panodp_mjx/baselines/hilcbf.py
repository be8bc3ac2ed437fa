"""`hilcbf`: distributed collective HOCBF with consensus slack (after Fernandez-Ayala, Tan, Dimarogonas, ICRA 2023).

The authors' method (code: ViktorNfa/master_thesis_kth, python_simulator/distributed) merges every constraint of
the team into one collective barrier B = 1 - sum_e exp(-p h_e) (B >= 0 implies every h_e >= 0), splits the
condition on B into one affine constraint per agent, a_i.u_i + b_i + (L y)_i <= 0, and moves slack y between
agents by consensus (sum_i (L y)_i = 0, so the shares always add up to the collective condition). Each agent then
applies the closed-form projection u_i = u_nom - max(0, c_i) a_i, c_i = ((L y)_i + a_i.u_nom + b_i) / |a_i|^2, and
y <- y - k0 dt sat(L c / eps). Their robots are single integrators; here the barrier is lifted to acceleration
(higher order, docs/BASELINES.md section HIL-CBF): with k1 = alpha1 + alpha2, k0 = alpha1 alpha2 the collective
condition is Bddot + k1 Bdot + k0 B >= 0, and with E_e = exp(-p h_e)

  Bdot = sum_e p E_e hdot_e,  Bddot = sum_e p E_e (hddot_e - p hdot_e^2),  hddot_e = 2|dv_e|^2 + 2 dp_e.(a_i - a_j).

Agent i's share: a_i = -sum_{e ni i} 2 p E_e dp_e and
b_i = sum_{e ni i} w_e [-p E_e (2|dv_e|^2 - p hdot_e^2 + k1 hdot_e) - k0 (1/|E| - E_e)], w_e = 1/2 for a pair of
active drones, 1 for a sphere or a frozen drone (whose own share nobody enforces). Edges: all drone pairs within
r_s (dense N x N masks, symmetric, so L is a true Laplacian) and the k nearest spheres of every drone within r_s.
The human-in-the-loop input of the paper is absent (no operator): u_nom is goal tracking.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from panodp_mjx.baselines import common as C
from panodp_mjx.controllers.base import Observation


@dataclasses.dataclass(frozen=True)
class HILCBF:
    """HIL-CBF parameters (values and reasons in docs/BASELINES.md).

    alpha1, alpha2: HOCBF rates on the collective barrier (1/s).
    p_exp: exponent p of the smooth minimum (1/m^2, since h is in m^2).
    k_consensus, eps_sign: slack consensus gain (authors' k0 = 1) and width of the saturated sign.
    margin: added to r_i + r_j in h_e (m). k_v: nominal gain. k_obstacles, r_sense: sphere slots, r_s.
    """

    alpha1: float = 1.0
    alpha2: float = 1.0
    p_exp: float = 4.0
    k_consensus: float = 1.0
    eps_sign: float = 0.2
    margin: float = 0.1
    k_v: float = 2.0
    k_obstacles: int = C.K_OBSTACLES
    r_sense: float = C.R_SENSE
    ctrl_dt: float = C.CTRL_DT
    a_max: float = C.A_MAX
    drag: float = C.DRAG
    name: str = "hilcbf"
    needs_panorama: bool = False
    privileged: bool = True

    def init(self, n_drones: int, rng: jax.Array):
        return jnp.zeros((n_drones,), jnp.float32)  # consensus slack y_i

    def shares(self, obs: Observation):
        """(A (N, 3), b (N,), adjacency (N, N) of the consensus graph, B) of the collective condition."""
        pos, vel, act = obs.pos_w, obs.vel_w, obs.active
        n = pos.shape[0]
        p, k1, k0 = self.p_exp, self.alpha1 + self.alpha2, self.alpha1 * self.alpha2
        dp, d2 = C.pairwise(pos)
        dv = vel[:, None] - vel[None]
        near = (d2 <= self.r_sense**2) & ~jnp.eye(n, dtype=bool)
        edge = near & (act[:, None] | act[None, :])  # a pair of frozen drones cannot change anything
        rr = obs.radius[:, None] + obs.radius[None] + self.margin
        h = d2 - rr**2
        hd = 2.0 * jnp.sum(dp * dv, -1)
        e = jnp.where(edge, jnp.exp(-p * h), 0.0)
        # share of agent i in edge (i, j): 1/2 if both act, 1 if j is frozen, 0 if i is frozen
        w = jnp.where(act[:, None], jnp.where(act[None, :], 0.5, 1.0), 0.0) * edge
        ob = C.obstacles(obs, self.k_obstacles, self.r_sense)
        ho = jnp.sum(ob.dp**2, -1) - (obs.radius[:, None] + ob.radius + self.margin) ** 2
        hdo = 2.0 * jnp.sum(ob.dp * ob.dv, -1)
        eo = jnp.where(ob.valid, jnp.exp(-p * ho), 0.0)
        n_edges = jnp.sum(edge) / 2 + jnp.sum(ob.valid)
        inv_e = 1.0 / jnp.maximum(n_edges, 1.0)

        def drift(ee, hh_dot, dvv):
            return -p * ee * (2.0 * jnp.sum(dvv * dvv, -1) - p * hh_dot**2 + k1 * hh_dot)

        a_vec = -2.0 * p * (jnp.sum((e * edge)[..., None] * dp, 1) + jnp.sum(eo[..., None] * ob.dp, 1))
        b = jnp.sum(w * (drift(e, hd, dv) - k0 * (inv_e - e)), 1) + jnp.sum(
            jnp.where(ob.valid, drift(eo, hdo, ob.dv) - k0 * (inv_e - eo), 0.0), 1)
        a_vec = jnp.where(act[:, None], a_vec, 0.0)
        adj = near & act[:, None] & act[None, :]
        big_b = 1.0 - jnp.sum(jnp.triu(e * edge, 1)) - jnp.sum(eo)
        return a_vec, b, adj, big_b

    def act(self, y, obs: Observation, rng: jax.Array):
        a_nom = C.clip_norm(C.nominal_accel(obs, self.k_v), self.a_max)
        a_vec, b, adj, _ = self.shares(obs)
        lap = jnp.diag(jnp.sum(adj, 1).astype(y.dtype)) - adj.astype(y.dtype)
        aa = jnp.sum(a_vec * a_vec, -1)
        has = aa > 1e-12
        c = jnp.where(has, (lap @ y + jnp.sum(a_vec * a_nom, -1) + b) / jnp.where(has, aa, 1.0), 0.0)
        a = a_nom - jnp.maximum(c, 0.0)[:, None] * a_vec
        y_new = y - self.k_consensus * self.ctrl_dt * jnp.clip(lap @ c / self.eps_sign, -1.0, 1.0)
        y_new = jnp.where(has & obs.active, y_new, 0.0)
        return y_new, C.command(a, obs, self.a_max, self.drag)
