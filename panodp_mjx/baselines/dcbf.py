"""`dcbf`: distributed HOCBF safety filter with reciprocal effort sharing (Mestres, Nieto-Granda, Cortes, RA-L 2024).

Reconstruction (see docs/BASELINES.md section D-CBF): the paper's constraint-mismatch variables y_ij, which make the
distributed QPs converge to the centralised one, are not implemented (their update law was not available); with
y_ij = 0 every agent enforces a fixed half of each pairwise constraint, the GCBF+ re-implementation of this
baseline. Per drone i and control step:

    min_{a, s}  |a - a_nom|^2 + rho |s|^2   s.t.
      j in N_i:  -2 dp_ij.a <= w_ij [2|dv_ij|^2 + (alpha1 + alpha2) hdot_ij + alpha1 alpha2 h_ij] + s_j
      o in O_i:  -2 dp_io.a <= 2|dv_io|^2 + (alpha1 + alpha2) hdot_io + alpha1 alpha2 h_io + s_o
      speed:      2 v_i.a <= alpha_v (v_max^2 - |v_i|^2) + s_v
      box:        |a_x|, |a_y|, |a_z| <= a_max + s

with h = |dp|^2 - D^2, D = r_i + r_j (+ margin), w_ij = 1/2 for an active neighbour (it enforces the other half)
and 1 for a frozen one (it will not react), a_nom = k_v (v_goal - v).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from panodp_mjx.baselines import common as C
from panodp_mjx.controllers.base import Observation
from panodp_mjx.sim.norms import clip_norm


def hocbf_filter_rows(obs: Observation, nb: C.Neighbours, ob: C.Obstacles, alpha1, alpha2, margin: float,
                      share: float, alpha_v: float, a_box: float):
    """Rows (N, K, 3), (N, K), valid (N, K) of the D-CBF QP (normalised); also returns the raw h, psi1 pieces."""
    r_i = obs.radius[:, None]
    g_nb, b_nb, h_nb, psi_nb = C.hocbf_rows(nb.dp, nb.dv, r_i + nb.radius + margin, alpha1, alpha2)
    w = jnp.where(nb.active, share, 1.0)
    g_ob, b_ob, h_ob, psi_ob = C.hocbf_rows(ob.dp, ob.dv, r_i + ob.radius + margin, alpha1, alpha2)
    g_v, b_v = C.speed_row(obs.vel_w, obs.v_max, alpha_v)
    g_bx, b_bx = C.box_rows(obs.pos_w.shape[0], a_box, obs.pos_w.dtype)
    n = obs.pos_w.shape[0]
    g = jnp.concatenate([g_nb, g_ob, g_v[:, None], g_bx], axis=1)
    b = jnp.concatenate([w * b_nb, b_ob, b_v[:, None], b_bx], axis=1)
    valid = jnp.concatenate([nb.valid, ob.valid, jnp.ones((n, 7), bool)], axis=1)
    return C.normalise_rows(g, b, valid)


@dataclasses.dataclass(frozen=True)
class DCBF(C.Planner):
    """D-CBF parameters (values and reasons in docs/BASELINES.md).

    alpha1, alpha2: HOCBF class-K rates (1/s). Frozen default 3, 1: the GCBF+ `dec_share_cbf` values for its 3D
      double integrator (inner rate 3 in `pwise_cbf_linear_drone_`, outer `alpha` = 1). `dcbf_tuned` keeps 3, 3,
      chosen on a reported map (docs/BASELINES.md "Frozen baselines").
    alpha_v: rate of the speed CBF h_v = v_max^2 - |v|^2.
    margin: added to r_i + r_j inside h (m); absorbs the 1/12 s thrust lag and the 1/15 s zero-order hold that
      the continuous-time CBF condition ignores.
    share: fraction of a pairwise constraint one active agent enforces (1/2: reciprocal split, y_ij = 0).
    k_v: nominal velocity-tracking gain (1/s). rho: slack weight per unit (normalised) row violation.
    k_neighbours, k_obstacles, r_sense: neighbour / obstacle slots within r_s = 24 m.
    """

    alpha1: float = 3.0
    alpha2: float = 1.0
    alpha_v: float = 2.0
    margin: float = 0.1
    share: float = 0.5
    k_v: float = 2.0
    rho: float = 1.0e3
    qp_iters: int = 10
    k_neighbours: int = C.K_NEIGHBOURS
    k_obstacles: int = C.K_OBSTACLES
    name: str = "dcbf"

    def act(self, carry, obs: Observation, rng: jax.Array):
        nb = C.neighbours(obs, self.k_neighbours, self.r_sense)
        ob = C.obstacles(obs, self.k_obstacles, self.r_sense)
        a_nom = clip_norm(C.nominal_accel(obs, self.k_v), self.a_max)
        g, b, _ = hocbf_filter_rows(obs, nb, ob, self.alpha1, self.alpha2, self.margin, self.share, self.alpha_v,
                                    self.a_max)
        a = C.soft_qp(a_nom, g, b, self.rho, iters=self.qp_iters)
        return carry, C.command(a, obs, self.a_max, self.drag, self.floor_guard)
