"""`orca`: optimal reciprocal collision avoidance in 3D (van den Berg, Guy, Lin, Manocha, ISRR 2009 / 2011).

Exact ORCA of RVO2-3D (Agent.cpp): one half-space per neighbour in velocity space,
{v : (v - (v_i + resp * u)) . n >= 0}, resp = 1/2 for an active neighbour (it takes the other half) and 1 for a
sphere or a frozen drone, with (u, n) from the truncated velocity-obstacle cone (cut-off sphere, cone side, or the
"already colliding" case with the control step); the new velocity is the one closest to v_pref inside the ball
|v| <= v_max and all half-spaces, found with RVO2-3D's incremental linear programs linearProgram1/2/3 and, when they
are infeasible, linearProgram4 (the velocity that minimises the largest penetration). The programs are written per
agent with masked fixed-size loops (lax.fori_loop) and vmapped over the drones, so they jit and vmap over worlds.

ORCA is a velocity-level method; on the acceleration-controlled drone the new velocity is tracked with
a = k_track (v_new - v) (then drag feed-forward and |a| <= a_max). Spheres (static or moving) are agents that do
not reciprocate (RVO2-3D itself has no static obstacles).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from panodp_mjx.baselines import common as C
from panodp_mjx.controllers.base import Observation, goal_velocity_w
from panodp_mjx.sim.norms import clip_norm

RVO_EPS = 1e-5  # RVO_EPSILON of RVO2-3D
_TINY = 1e-12


def _dot(a, b):
    return jnp.sum(a * b, -1)


def _maybe(pred, fn, x):
    """fn(x) if pred else x, as a while loop that runs at most once. Unlike lax.cond, this still skips the work
    under vmap when the predicate is False for every batch element (a batched cond becomes a select)."""
    return jax.lax.while_loop(lambda c: c[0], lambda c: (jnp.zeros_like(c[0]), fn(c[1])), (pred, x))[1]


def _lp1(n, q, valid, plane_no, line_pt, line_dir, radius, opt, dir_opt: bool):
    """linearProgram1: optimum on the line (point, dir) inside the ball and planes [0, plane_no). (ok, result)."""
    k = n.shape[0]
    dot = _dot(line_pt, line_dir)
    disc = dot * dot + radius * radius - _dot(line_pt, line_pt)
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    num = _dot(q - line_pt, n)
    den = n @ line_dir
    use = valid & (jnp.arange(k) < plane_no)
    par = den * den <= RVO_EPS
    t = num / jnp.where(par, 1.0, den)
    t_left = jnp.maximum(-dot - sq, jnp.max(jnp.where(use & ~par & (den >= 0), t, -jnp.inf)))
    t_right = jnp.minimum(-dot + sq, jnp.min(jnp.where(use & ~par & (den < 0), t, jnp.inf)))
    ok = (disc >= 0) & ~jnp.any(use & par & (num > 0)) & (t_left <= t_right)
    if dir_opt:
        res = line_pt + jnp.where(_dot(opt, line_dir) > 0, t_right, t_left) * line_dir
    else:
        res = line_pt + jnp.clip(_dot(line_dir, opt - line_pt), t_left, t_right) * line_dir
    return ok, res


def _lp2(n, q, valid, plane_no, radius, opt, dir_opt: bool):
    """linearProgram2: optimum on plane plane_no inside the ball and planes [0, plane_no). (ok, result)."""
    n0, q0 = n[plane_no], q[plane_no]
    pd = _dot(q0, n0)
    ok = pd * pd <= radius * radius
    prs = jnp.maximum(radius * radius - pd * pd, 0.0)
    center = pd * n0
    if dir_opt:
        pov = opt - _dot(opt, n0) * n0
        l2 = _dot(pov, pov)
        res = jnp.where(l2 <= RVO_EPS, center, center + jnp.sqrt(prs / jnp.maximum(l2, RVO_EPS)) * pov)
    else:
        res = opt + _dot(q0 - opt, n0) * n0
        pr = res - center
        res = jnp.where(_dot(res, res) > radius * radius,
                        center + jnp.sqrt(prs / jnp.maximum(_dot(pr, pr), _TINY)) * pr, res)

    def body(i, st):
        ok, res = st
        ni, qi = n[i], q[i]
        cond = ok & valid[i] & (_dot(ni, qi - res) > 0)
        cr = jnp.cross(ni, n0)
        c2 = _dot(cr, cr)
        par = c2 <= RVO_EPS
        ldir = cr / jnp.sqrt(jnp.maximum(c2, _TINY))
        lnorm = jnp.cross(ldir, n0)
        den = _dot(lnorm, ni)
        lpt = q0 + _dot(qi - q0, ni) / jnp.where(jnp.abs(den) > _TINY, den, _TINY) * lnorm
        ok1, res1 = _lp1(n, q, valid, i, lpt, ldir, radius, opt, dir_opt)
        res = jnp.where(cond & ~par & ok1, res1, res)
        return ok & ~(cond & (par | ~ok1)), res

    return jax.lax.fori_loop(0, plane_no, body, (ok, res))


def _lp3(n, q, valid, count, radius, opt, dir_opt: bool):
    """linearProgram3 over planes [0, count): (result, index of the first plane that failed or K, failed)."""
    k = n.shape[0]
    if dir_opt:
        res = opt * radius
    else:
        o2 = _dot(opt, opt)
        res = jnp.where(o2 > radius * radius, opt / jnp.sqrt(jnp.maximum(o2, _TINY)) * radius, opt)

    def body(i, st):
        res, fail_i, failed = st
        cond = ~failed & valid[i] & (_dot(n[i], q[i] - res) > 0)
        ok2, res2 = _maybe(cond, lambda _: _lp2(n, q, valid, i, radius, opt, dir_opt), (jnp.asarray(True), res))
        res = jnp.where(cond & ok2, res2, res)
        newly = cond & ~ok2
        return res, jnp.where(newly, i, fail_i), failed | newly

    return jax.lax.fori_loop(0, count, body, (res, jnp.asarray(k), jnp.asarray(False)))


def _lp4(n, q, valid, begin, radius, res):
    """linearProgram4: from plane `begin` on, minimise the largest penetration (3D projection of the planes)."""
    k = n.shape[0]

    def body(i, st):
        res, dist = st
        ni, qi = n[i], q[i]
        cond = valid[i] & (i >= begin) & (_dot(ni, qi - res) > dist)
        cr = jnp.cross(n, ni)  # (K, 3): n_j x n_i
        c2 = _dot(cr, cr)
        par = c2 <= RVO_EPS
        same = _dot(n, ni) > 0
        lnorm = jnp.cross(cr, ni)
        den = _dot(lnorm, n)
        pt = qi + (_dot(q - qi, n) / jnp.where(jnp.abs(den) > _TINY, den, _TINY))[:, None] * lnorm
        pt = jnp.where(par[:, None], 0.5 * (qi + q), pt)
        dn = n - ni
        pn = dn / jnp.sqrt(jnp.maximum(_dot(dn, dn), _TINY))[:, None]
        pvalid = valid & (jnp.arange(k) < i) & ~(par & same)
        res3, _, failed = _maybe(cond, lambda _: _lp3(pn, pt, pvalid, i, radius, ni, True),
                                 (res, jnp.asarray(k), jnp.asarray(False)))
        new = jnp.where(failed, res, res3)
        res = jnp.where(cond, new, res)
        dist = jnp.where(cond, _dot(ni, qi - res), dist)
        return res, dist

    res, _ = jax.lax.fori_loop(0, k, body, (res, jnp.zeros((), res.dtype)))
    return res


def solve_velocities(n, q, valid, radius, v_pref):
    """New velocities of all agents: planes n, q (N, K, 3), valid (N, K), speed limits (N,), v_pref (N, 3).

    linearProgram3 runs for every agent; linearProgram4 only if some agent's program was infeasible. Inner
    programs run only when some agent in the batch needs them (`_maybe`), also under a vmap over worlds.
    """
    k = n.shape[1]
    res, fail_i, failed = jax.vmap(lambda n_, q_, v_, r_, o_: _lp3(n_, q_, v_, k, r_, o_, False))(
        n, q, valid, radius, v_pref)

    def fallback(res):
        res4 = jax.vmap(_lp4)(n, q, valid, fail_i, radius, res)
        return jnp.where(failed[:, None], res4, res)

    return _maybe(jnp.any(failed), fallback, res)


def orca_planes(rel_pos, rel_vel, comb_r, tau, dt, v_i, resp):
    """ORCA half-spaces of RVO2-3D. rel_pos = p_j - p_i, rel_vel = v_i - v_j (..., 3); comb_r, tau, resp (...).

    Returns normal n and point q (..., 3) of {v : (v - q) . n >= 0}.
    """
    dist2 = _dot(rel_pos, rel_pos)
    r2 = comb_r * comb_r
    # no collision: cut-off sphere or cone side
    w = rel_vel - rel_pos / tau[..., None]
    wl2 = _dot(w, w)
    dotp = _dot(w, rel_pos)
    cutoff = (dotp < 0) & (dotp * dotp > r2 * wl2)
    wl = jnp.sqrt(jnp.maximum(wl2, _TINY))
    n_cut = w / wl[..., None]
    u_cut = (comb_r / tau - wl)[..., None] * n_cut
    a = dist2
    b = _dot(rel_pos, rel_vel)
    cr = jnp.cross(rel_pos, rel_vel)
    c = _dot(rel_vel, rel_vel) - _dot(cr, cr) / jnp.maximum(dist2 - r2, _TINY)
    t = (b + jnp.sqrt(jnp.maximum(b * b - a * c, 0.0))) / jnp.maximum(a, _TINY)
    w2 = rel_vel - t[..., None] * rel_pos
    w2l = jnp.sqrt(jnp.maximum(_dot(w2, w2), _TINY))
    # rel_vel exactly on the cone axis (exactly head-on) makes w2 = 0 and RVO2-3D divides by zero; take the
    # horizontal perpendicular of rel_pos instead (the neighbour's is the opposite one: both swerve to their right)
    perp = jnp.cross(rel_pos, jnp.array([0.0, 0.0, 1.0], rel_pos.dtype))
    perp = jnp.where(_dot(perp, perp)[..., None] > _TINY, perp, jnp.cross(rel_pos, jnp.array([1.0, 0.0, 0.0])))
    perp = perp / jnp.sqrt(jnp.maximum(_dot(perp, perp), _TINY))[..., None]
    degenerate = w2l <= 1e-4 * jnp.sqrt(jnp.maximum(_dot(rel_vel, rel_vel), 1e-6))
    n_leg = jnp.where(degenerate[..., None], perp, w2 / w2l[..., None])
    u_leg = (comb_r * t - jnp.where(degenerate, 0.0, w2l))[..., None] * n_leg
    # collision: resolve within one step
    w3 = rel_vel - rel_pos / dt
    w3l = jnp.sqrt(jnp.maximum(_dot(w3, w3), _TINY))
    n_col = w3 / w3l[..., None]
    u_col = (comb_r / dt - w3l)[..., None] * n_col
    colliding = dist2 <= r2
    n = jnp.where(colliding[..., None], n_col, jnp.where(cutoff[..., None], n_cut, n_leg))
    u = jnp.where(colliding[..., None], u_col, jnp.where(cutoff[..., None], u_cut, u_leg))
    return n, v_i + resp[..., None] * u


@dataclasses.dataclass(frozen=True)
class ORCA(C.Planner):
    """ORCA parameters (values and reasons in docs/BASELINES.md).

    tau, tau_obs: time horizons for drones / spheres (s). margin: added to the combined radius (m).
    k_track: velocity-tracking gain (1/s) of a = k_track (v_new - v); 6/s is well damped with the 1/12 s lag.
    k_neighbours (RVO2 maxNeighbors default 10), k_obstacles: plane slots. ctrl_dt: the "colliding" step.
    """

    tau: float = 2.0
    tau_obs: float = 1.0
    margin: float = 0.1
    k_track: float = 6.0
    k_neighbours: int = 10
    k_obstacles: int = 8
    ctrl_dt: float = C.CTRL_DT
    name: str = "orca"

    def planes(self, obs: Observation):
        nb = C.neighbours(obs, self.k_neighbours, self.r_sense)
        ob = C.obstacles(obs, self.k_obstacles, self.r_sense)
        r_i = obs.radius[:, None]
        v_i = obs.vel_w[:, None, :]
        rel_pos = -jnp.concatenate([nb.dp, ob.dp], axis=1)
        rel_vel = jnp.concatenate([nb.dv, ob.dv], axis=1)
        comb = r_i + jnp.concatenate([nb.radius, ob.radius], axis=1) + self.margin
        kn, ko = nb.valid.shape[1], ob.valid.shape[1]
        n_drones = obs.pos_w.shape[0]
        tau = jnp.concatenate([jnp.full((n_drones, kn), self.tau), jnp.full((n_drones, ko), self.tau_obs)], 1)
        resp = jnp.concatenate([jnp.where(nb.active, 0.5, 1.0), jnp.ones((n_drones, ko))], axis=1)
        n, q = orca_planes(rel_pos, rel_vel, comb, tau, self.ctrl_dt, v_i, resp)
        return n, q, jnp.concatenate([nb.valid, ob.valid], axis=1)

    def act(self, carry, obs: Observation, rng: jax.Array):
        n, q, valid = self.planes(obs)
        v_new = solve_velocities(n, q, valid, obs.v_max, goal_velocity_w(obs))
        a = clip_norm(self.k_track * (v_new - obs.vel_w), self.a_max)
        return carry, C.command(a, obs, self.a_max, self.drag, self.floor_guard)
