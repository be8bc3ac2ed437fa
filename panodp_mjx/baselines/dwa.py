"""`dwa`: dynamic-window sampling of acceleration directions (after Yasuda et al. 2023; Fox et al. 1997).

Documented reconstruction (docs/BASELINES.md section DWA). Yasuda et al. check admissibility with sigma-point-like
stochastic rollouts; with the exact (privileged) states given here that reduces to Fox-style DWA on the 3D double
integrator:

* candidates: a in {0} U {m a_max d_l}, d_l = n_dirs directions on a Fibonacci sphere, m in `magnitudes`;
* rollout: hold a for t_hold (speed clipped to the planner's fixed v_ref: v1 = clip(v0 + a t_hold)), then coast
  at v1 to the horizon T; neighbours and spheres move at constant velocity;
* admissible: clearance (surface distance) along the rollout > 0 and |v1|^2 / (2 a_brake) < that clearance;
* score: w_goal (|p0 - g| - |p_T - g|) / (v_ref T) + w_clear min(clear, c_max) / c_max + w_speed |v1| / v_ref;
* command: the net acceleration (v1 - v0) / t_hold of the best admissible candidate (max braking if none).

Velocity parameters are fixed inside the planner (v_ref), as the paper states for DWA, whatever the drone's v_max.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from panodp_mjx.baselines import common as C
from panodp_mjx.controllers.base import Observation
from panodp_mjx.sim.norms import clip_norm


@dataclasses.dataclass(frozen=True)
class DWA(C.Planner):
    """DWA parameters (values and reasons in docs/BASELINES.md).

    v_ref: fixed internal cruise / speed limit (m/s). n_dirs, magnitudes: candidate set (1 + n_dirs * len(m)).
    t_hold, horizon, n_t: rollout timing (s) and number of checked instants after the hold.
    a_brake: deceleration assumed by the braking-distance test (m/s^2), half of a_max for the thrust lag.
    w_goal, w_clear, w_speed: score weights; c_max: clearance saturation (m).
    """

    v_ref: float = 1.5
    n_dirs: int = 32
    magnitudes: tuple = (0.25, 0.5, 1.0)
    t_hold: float = 0.2
    horizon: float = 1.5
    n_t: int = 10
    a_brake: float = 4.0
    w_goal: float = 1.0
    w_clear: float = 0.2
    w_speed: float = 0.1
    c_max: float = 2.0
    k_neighbours: int = 8
    k_obstacles: int = 8
    name: str = "dwa"

    def candidates(self) -> jax.Array:
        d = C.fibonacci_sphere(self.n_dirs)
        a = jnp.concatenate([jnp.zeros((1, 3))] + [m * self.a_max * d for m in self.magnitudes], axis=0)
        return a  # (Cand, 3)

    def act(self, carry, obs: Observation, rng: jax.Array):
        cand = self.candidates()
        v0 = obs.vel_w[:, None, :]
        v1 = clip_norm(v0 + self.t_hold * cand[None], self.v_ref)  # (N, Cand, 3)
        p1 = 0.5 * (v0 + v1) * self.t_hold  # relative to p_i
        nb = C.neighbours(obs, self.k_neighbours, self.r_sense)
        ob = C.obstacles(obs, self.k_obstacles, self.r_sense)
        # the others relative to p_i at time t: q(t) = -dp + v_o t, with v_o = v_i - dv
        q0 = -jnp.concatenate([nb.dp, ob.dp], axis=1)  # (N, K, 3)
        vo = obs.vel_w[:, None, :] - jnp.concatenate([nb.dv, ob.dv], axis=1)
        rad = obs.radius[:, None] + jnp.concatenate([nb.radius, ob.radius], axis=1)
        valid = jnp.concatenate([nb.valid, ob.valid], axis=1)
        times = self.t_hold + (self.horizon - self.t_hold) * jnp.arange(self.n_t + 1) / self.n_t

        def clear_at(t):
            p = p1 + v1 * (t - self.t_hold)  # (N, Cand, 3)
            q = q0 + vo * t  # (N, K, 3)
            d2 = (jnp.sum(p * p, -1)[..., None] + jnp.sum(q * q, -1)[:, None, :]
                  - 2.0 * jnp.einsum("ncx,nkx->nck", p, q))
            surf = jnp.sqrt(jnp.maximum(d2, 0.0)) - rad[:, None, :]
            return jnp.min(jnp.where(valid[:, None, :], surf, C.FAR), axis=-1)  # (N, Cand)

        clear = jax.lax.fori_loop(1, self.n_t + 1, lambda k, m: jnp.minimum(m, clear_at(times[k])),
                                  clear_at(times[0]))
        speed1 = jnp.linalg.norm(v1, axis=-1)
        ok = (clear > 0.0) & (speed1**2 / (2.0 * self.a_brake) < clear)
        goal = (obs.goal_w - obs.pos_w)[:, None, :]
        p_t = p1 + v1 * (self.horizon - self.t_hold)
        prog = (jnp.linalg.norm(goal, axis=-1) - jnp.linalg.norm(goal - p_t, axis=-1)) / (self.v_ref * self.horizon)
        score = (self.w_goal * prog + self.w_clear * jnp.minimum(clear, self.c_max) / self.c_max
                 + self.w_speed * speed1 / self.v_ref)
        best = jnp.argmax(jnp.where(ok, score, -jnp.inf), axis=-1)
        a_best = (jnp.take_along_axis(v1, best[:, None, None], axis=1)[:, 0] - obs.vel_w) / self.t_hold
        brake = -clip_norm(obs.vel_w / self.t_hold, self.a_max)
        a = jnp.where(jnp.any(ok, axis=-1)[:, None], a_best, brake)
        return carry, C.command(a, obs, self.a_max, self.drag, self.floor_guard)
