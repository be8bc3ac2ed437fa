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
from panodp_mjx.sim.norms import clip_norm


@dataclasses.dataclass(frozen=True)
class HILCBF(C.Planner):
    """HIL-CBF parameters (values and reasons in docs/BASELINES.md).

    barrier: "braking" (default) = collective barrier over the braking-aware pairwise barriers
      h_e = sqrt(2 a_b (|dp| - D)) + dp.dv / |dp| (relative degree 1 in the accelerations), condition
      Bdot + alpha B >= 0; "hocbf" = collective barrier over h_e = |dp|^2 - D^2 lifted with
      Bddot + (alpha1 + alpha2) Bdot + alpha1 alpha2 B >= 0 (kept for reference: it brakes too late at >= 3 m/s,
      see docs/BASELINES.md).
    alpha: class-K rate of the "braking" condition (1/s). a_brake: braking deceleration budget of one drone in
      h_e (m/s^2); a pair of drones shares 2 a_brake, a drone and a sphere a_brake.
    p_exp: exponent p of the smooth minimum (s/m for "braking", 1/m^2 for "hocbf").
    alpha1, alpha2: rates of the "hocbf" variant (1/s).
    k_consensus, eps_sign: slack consensus gain (authors' k0 = 1), in units of the per-edge budget alpha / |E| per
      second, and width of the saturated sign. a_tol: an agent with |a_i| < a_tol takes no part (no constraint,
      y_i = 0), like the authors' a_i = 0 test; without it the tiny far-field a_i blow c_i up.
    margin: added to r_i + r_j in D (m). k_v: nominal gain. k_obstacles, r_sense: sphere slots, r_s.
    """

    barrier: str = "braking"
    alpha: float = 2.0
    a_brake: float = 3.0
    p_exp: float = 2.0
    alpha1: float = 1.0
    alpha2: float = 1.0
    k_consensus: float = 1.0
    eps_sign: float = 0.2
    a_tol: float = 1.0e-3
    margin: float = 0.1
    k_v: float = 2.0
    k_obstacles: int = C.K_OBSTACLES
    ctrl_dt: float = C.CTRL_DT
    name: str = "hilcbf"

    def __post_init__(self):
        if self.barrier not in ("braking", "hocbf"):
            raise ValueError(f"HILCBF.barrier: {self.barrier!r} is not 'braking' or 'hocbf'")

    def init(self, n_drones: int, rng: jax.Array):
        return jnp.zeros((n_drones,), jnp.float32)  # consensus slack y_i

    def _edge_terms(self, dp, dv, dist_safe, a_b):
        """Per edge: E_e, gradient coefficient g_e (d(-condition)/d a_i = g_e), drift_e (all but the constant)."""
        p = self.p_exp
        if self.barrier == "braking":
            d = jnp.sqrt(jnp.sum(dp * dp, -1) + 1e-12)
            nhat = dp / d[..., None]
            ddot = jnp.sum(nhat * dv, -1)
            root = jnp.sqrt(2.0 * a_b * jnp.maximum(d - dist_safe, 1e-4))
            h = root + ddot
            e = jnp.exp(-jnp.maximum(p * h, -30.0))
            hdot0 = a_b * ddot / root + (jnp.sum(dv * dv, -1) - ddot**2) / d  # hdot without the acceleration part
            return e, -p * e[..., None] * nhat, -p * e * hdot0, self.alpha
        k1, k0 = self.alpha1 + self.alpha2, self.alpha1 * self.alpha2
        h = jnp.sum(dp * dp, -1) - dist_safe**2
        hd = 2.0 * jnp.sum(dp * dv, -1)
        e = jnp.exp(-jnp.maximum(p * h, -30.0))
        drift = -p * e * (2.0 * jnp.sum(dv * dv, -1) - p * hd**2 + k1 * hd)
        return e, -2.0 * p * e[..., None] * dp, drift, k0

    def shares(self, obs: Observation):
        """Agent shares (A (N, 3), b (N,)), consensus adjacency (N, N), collective barrier B, budget unit k0/|E|."""
        pos, vel, act = obs.pos_w, obs.vel_w, obs.active
        n = pos.shape[0]
        dp, d2 = C.pairwise(pos)
        dv = vel[:, None] - vel[None]
        near = (d2 <= self.r_sense**2) & ~jnp.eye(n, dtype=bool)
        edge = near & (act[:, None] | act[None, :])  # a pair of frozen drones cannot change anything
        both = act[:, None] & act[None, :]
        # share of agent i in edge (i, j): 1/2 if both act, 1 if j is frozen, 0 if i is frozen
        w = jnp.where(act[:, None], jnp.where(both, 0.5, 1.0), 0.0) * edge
        a_b = jnp.where(both, 2.0 * self.a_brake, self.a_brake)
        dp_safe = jnp.where(near[..., None], dp, C.FAR)  # keep the diagonal / far pairs finite
        e, g, drift, k0 = self._edge_terms(dp_safe, dv, obs.radius[:, None] + obs.radius[None] + self.margin, a_b)
        e = jnp.where(edge, e, 0.0)
        ob = C.obstacles(obs, self.k_obstacles, self.r_sense)
        eo, go, drifto, _ = self._edge_terms(ob.dp, ob.dv, obs.radius[:, None] + ob.radius + self.margin,
                                             self.a_brake)
        eo = jnp.where(ob.valid, eo, 0.0)
        n_edges = jnp.sum(edge) / 2 + jnp.sum(ob.valid)
        inv_e = 1.0 / jnp.maximum(n_edges, 1.0)
        a_vec = jnp.sum(jnp.where(edge[..., None], g, 0.0), 1) + jnp.sum(jnp.where(ob.valid[..., None], go, 0.0), 1)
        b = jnp.sum(jnp.where(edge, w * (drift - k0 * (inv_e - e)), 0.0), 1) + jnp.sum(
            jnp.where(ob.valid, drifto - k0 * (inv_e - eo), 0.0), 1)
        a_vec = jnp.where(act[:, None], a_vec, 0.0)
        adj = near & both
        big_b = 1.0 - jnp.sum(jnp.triu(e, 1)) - jnp.sum(eo)
        return a_vec, b, adj, big_b, k0 * inv_e

    def act(self, y, obs: Observation, rng: jax.Array):
        a_nom = clip_norm(C.nominal_accel(obs, self.k_v), self.a_max)
        a_vec, b, adj, _, unit = self.shares(obs)
        aa = jnp.sum(a_vec * a_vec, -1)
        engaged = (aa > self.a_tol**2) & obs.active  # the authors skip agents with a_i = 0
        adj = adj & engaged[:, None] & engaged[None, :]
        lap = jnp.diag(jnp.sum(adj, 1).astype(y.dtype)) - adj.astype(y.dtype)
        y = jnp.where(engaged, y, 0.0)
        c = jnp.where(engaged, (lap @ y + jnp.sum(a_vec * a_nom, -1) + b) / jnp.where(engaged, aa, 1.0), 0.0)
        a = a_nom - jnp.maximum(c, 0.0)[:, None] * a_vec
        y_new = y - self.k_consensus * unit * self.ctrl_dt * jnp.clip(lap @ c / self.eps_sign, -1.0, 1.0)
        return jnp.where(engaged, y_new, 0.0), C.command(a, obs, self.a_max, self.drag, self.floor_guard)
