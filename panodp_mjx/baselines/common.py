"""Shared pieces of the privileged baseline planners (see docs/BASELINES.md).

Everything here works on the drones of **one world** (leading axis N) and is pure JAX: it jits and vmaps over a
world axis. Conventions used by every planner:

* ``dp = p_i - p_other`` and ``dv = v_i - v_other`` (from the other body to drone i).
* Planners compute a desired **net** acceleration ``a_net = dv_i/dt``; `command` adds the drag feed-forward
  ``drag * v`` (the env applies ``-k_drag v`` with k_drag ~ U(0.3, 0.45)) and clips ``|a| <= a_max`` like the env.
* Neighbour and obstacle sets are fixed-size "slots" chosen with ``lax.top_k``; a slot that is not filled (no
  neighbour within r_s, or fewer drones / obstacles than slots) has ``valid = False`` and a far-away dummy
  geometry, so code that forgets the mask still sees nothing close. At least one slot always exists (N = 1 or
  M = 0 give one invalid slot), so reductions over the slot axis never see a zero-size axis.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from panodp_mjx.config import DynamicsConfig, EvalConfig
from panodp_mjx.controllers.base import Observation, ObstacleState, goal_velocity_w
from panodp_mjx.sim.norms import clip_norm

_DYN = DynamicsConfig()
A_MAX = float(_DYN.max_accel_mps2)  # 8.0 m/s^2: the env clips |a_cmd| to this
DRAG = float(sum(_DYN.drag) / 2.0)  # 0.375 1/s: centre of the randomised drag range (0.3, 0.45)
CTRL_DT = float(_DYN.ctrl_dt)  # 1/15 s
R_SENSE = float(EvalConfig().neighbour_radius_m)  # r_s = 24 m (paper Sec. IV Remark: privileged neighbour state
# within r_s = 24 m). The one sensing radius of every privileged planner (`Planner.r_sense`), for neighbours and
# obstacle spheres alike; EvalConfig.neighbour_radius_m is its only definition.
K_NEIGHBOURS = 16  # neighbour slots per drone (nearest first, within r_s)
K_OBSTACLES = 16  # obstacle slots per drone (nearest surface first, within r_s)
FAR = 1.0e3  # dummy distance of an unfilled slot (m)
BIG = 1.0e6  # right-hand side of a disabled constraint row


class Neighbours(NamedTuple):
    """The k nearest other drones of every drone (slots sorted by distance, nearest first). Shapes (N, K, ...)."""

    idx: jax.Array  # (N, K) int32: index j of the neighbour (0 for an invalid slot)
    valid: jax.Array  # (N, K) bool: a real neighbour within r_s
    dp: jax.Array  # (N, K, 3) p_i - p_j
    dv: jax.Array  # (N, K, 3) v_i - v_j
    dist: jax.Array  # (N, K) |p_i - p_j|
    radius: jax.Array  # (N, K) r_j
    active: jax.Array  # (N, K) bool: neighbour j is active (reacts); False = frozen / parked (pure obstacle)


class Obstacles(NamedTuple):
    """The k nearest obstacle spheres of every drone, by surface distance. Shapes (N, K, ...)."""

    valid: jax.Array  # (N, K) bool
    dp: jax.Array  # (N, K, 3) p_i - c_o
    dv: jax.Array  # (N, K, 3) v_i - v_o
    dist: jax.Array  # (N, K) |p_i - c_o| (centre distance)
    radius: jax.Array  # (N, K) R_o


def _dummy_slots(n: int, dtype) -> tuple:
    dp = jnp.zeros((n, 1, 3), dtype).at[..., 0].set(FAR)
    return dp, jnp.zeros((n, 1, 3), dtype), jnp.full((n, 1), FAR, dtype), jnp.zeros((n, 1), dtype)


def pairwise(pos: jax.Array) -> tuple[jax.Array, jax.Array]:
    """All pairs: dp[i, j] = p_i - p_j (N, N, 3) and squared distance (N, N)."""
    dp = pos[:, None, :] - pos[None, :, :]
    return dp, jnp.sum(dp * dp, axis=-1)


def neighbours(obs: Observation, k: int = K_NEIGHBOURS, r_sense: float = R_SENSE) -> Neighbours:
    """k nearest drones within r_s of every drone (exact positions and velocities; inactive drones included)."""
    pos, vel = obs.pos_w, obs.vel_w
    n = pos.shape[0]
    k_eff = min(k, n - 1)
    if k_eff <= 0:
        dp, dv, dist, rad = _dummy_slots(n, pos.dtype)
        z = jnp.zeros((n, 1), bool)
        return Neighbours(jnp.zeros((n, 1), jnp.int32), z, dp, dv, dist, rad, z)
    dp_all, d2 = pairwise(pos)
    mask = (d2 <= r_sense * r_sense) & ~jnp.eye(n, dtype=bool)
    _, idx = jax.lax.top_k(jnp.where(mask, -d2, -jnp.inf), k_eff)
    valid = jnp.take_along_axis(mask, idx, axis=1)
    dp = jnp.take_along_axis(dp_all, idx[..., None], axis=1)
    dv = vel[:, None, :] - vel[idx]
    dp = jnp.where(valid[..., None], dp, jnp.array([FAR, 0.0, 0.0], pos.dtype))
    dv = jnp.where(valid[..., None], dv, 0.0)
    dist = jnp.linalg.norm(dp, axis=-1)
    return Neighbours(idx.astype(jnp.int32), valid, dp, dv, dist, obs.radius[idx], obs.active[idx])


def obstacles(obs: Observation, k: int = K_OBSTACLES, r_sense: float = R_SENSE) -> Obstacles:
    """k nearest obstacle spheres of every drone, ranked by surface distance |p - c| - R, within r_s."""
    pos, vel = obs.pos_w, obs.vel_w
    ob: ObstacleState = obs.obstacles
    n, m = pos.shape[0], ob.pos_w.shape[0]
    k_eff = min(k, m)
    if k_eff <= 0:
        dp, dv, dist, rad = _dummy_slots(n, pos.dtype)
        return Obstacles(jnp.zeros((n, 1), bool), dp, dv, dist, rad)
    dp_all = pos[:, None, :] - ob.pos_w[None, :, :]  # (N, M, 3)
    dist_all = jnp.linalg.norm(dp_all, axis=-1)
    surf = dist_all - ob.radius[None, :]
    mask = surf <= r_sense
    _, idx = jax.lax.top_k(jnp.where(mask, -surf, -jnp.inf), k_eff)
    valid = jnp.take_along_axis(mask, idx, axis=1)
    dp = jnp.take_along_axis(dp_all, idx[..., None], axis=1)
    dp = jnp.where(valid[..., None], dp, jnp.array([FAR, 0.0, 0.0], pos.dtype))
    dv = jnp.where(valid[..., None], vel[:, None, :] - ob.vel_w[idx], 0.0)
    rad = jnp.where(valid, ob.radius[idx], 0.0)
    return Obstacles(valid, dp, dv, jnp.linalg.norm(dp, axis=-1), rad)


def nominal_accel(obs: Observation, k_v: float = 2.0, v_goal: jax.Array | None = None) -> jax.Array:
    """Goal tracking a_nom = k_v (v_goal - v), v_goal = goal direction at speed min(v_max, distance) (N, 3)."""
    if v_goal is None:
        v_goal = goal_velocity_w(obs)
    return k_v * (v_goal - obs.vel_w)


@dataclasses.dataclass(frozen=True)
class Planner:
    """What every privileged planner shares: sensing radius r_s, the env's |a| limit and drag feed-forward, the
    shared floor barrier switch, the controller flags, and a stateless `init` (planners with recurrent state
    override it).

    `floor_guard` (default off, the frozen literature set: no cited law has a floor term) adds `floor_guard` in
    `command`; it was added after a stress run on the reported maps, so only the `<method>_tuned` settings turn it
    on (docs/BASELINES.md "Frozen baselines")."""

    r_sense: float = R_SENSE
    a_max: float = A_MAX
    drag: float = DRAG
    floor_guard: bool = False
    needs_panorama: bool = False
    privileged: bool = True

    def init(self, n_drones: int, rng: jax.Array):
        return ()


FLOOR_MARGIN = 0.3  # m kept between a drone's proxy sphere and the floor by `floor_guard`
FLOOR_ALPHA = 2.0  # 1/s, class-K rates of the floor barrier


def floor_guard(a_net: jax.Array, obs: Observation, margin: float = FLOOR_MARGIN,
                alpha: float = FLOOR_ALPHA) -> jax.Array:
    """Shared floor barrier of every planner (the floor is not in ObstacleState).

    Second-order CBF on h = z - r - margin: a_z >= -2 alpha v_z - alpha^2 h, the one-row closed form (a_z is
    raised just enough). Every planner's paper assumes free 3D space or a ground plane it never approaches.
    """
    h = obs.pos_w[:, 2] - obs.radius - margin
    bound = -2.0 * alpha * obs.vel_w[:, 2] - alpha**2 * h
    return a_net.at[:, 2].set(jnp.maximum(a_net[:, 2], bound))


def command(a_net: jax.Array, obs: Observation, a_max: float = A_MAX, drag: float = DRAG,
            floor: bool = False) -> jax.Array:
    """Net acceleration -> commanded acceleration: floor guard (only if `floor`), drag feed-forward,
    |a| <= a_max, 0 for inactive drones."""
    a = (floor_guard(a_net, obs) if floor else a_net) + drag * obs.vel_w
    a = clip_norm(jnp.nan_to_num(a), a_max)
    return jnp.where(obs.active[:, None], a, 0.0)


def hocbf_rows(dp: jax.Array, dv: jax.Array, dist_safe: jax.Array, alpha1, alpha2):
    """Second-order (HOCBF) collision rows g.a_rel <= b for h = |dp|^2 - D^2 with a_rel = a_i - a_other.

    psi1 = hdot + alpha1 h, psi1dot + alpha2 psi1 >= 0 with hdot = 2 dp.dv, hddot = 2|dv|^2 + 2 dp.a_rel:
    -2 dp.a_rel <= 2|dv|^2 + (alpha1 + alpha2) hdot + alpha1 alpha2 h. Returns g (..., 3), b (...), h, psi1.
    """
    h = jnp.sum(dp * dp, -1) - dist_safe**2
    hdot = 2.0 * jnp.sum(dp * dv, -1)
    g = -2.0 * dp
    b = 2.0 * jnp.sum(dv * dv, -1) + (alpha1 + alpha2) * hdot + alpha1 * alpha2 * h
    return g, b, h, hdot + alpha1 * h


def speed_row(vel: jax.Array, v_max: jax.Array, alpha_v: float):
    """CBF row for h_v = v_max^2 - |v|^2 (relative degree 1): 2 v.a <= alpha_v (v_max^2 - |v|^2). (N,3), (N,)."""
    return 2.0 * vel, alpha_v * (v_max**2 - jnp.sum(vel * vel, -1))


def box_rows(n: int, a_box: float, dtype=jnp.float32):
    """Rows of |a_x|, |a_y|, |a_z| <= a_box: (N, 6, 3), (N, 6)."""
    eye = jnp.eye(3, dtype=dtype)
    g = jnp.concatenate([eye, -eye], axis=0)
    return jnp.broadcast_to(g, (n, 6, 3)), jnp.full((n, 6), a_box, dtype)


def normalise_rows(g: jax.Array, b: jax.Array, valid: jax.Array, eps: float = 1e-9):
    """Unit-norm rows (so one penalty weight means one thing for every row); invalid / zero rows -> (0, BIG)."""
    nrm = jnp.linalg.norm(g, axis=-1)
    ok = valid & (nrm > eps)
    g = jnp.where(ok[..., None], g / jnp.maximum(nrm, eps)[..., None], 0.0)
    b = jnp.where(ok, b / jnp.maximum(nrm, eps), BIG)
    return g, b, ok


def soft_qp(z0: jax.Array, g: jax.Array, b: jax.Array, rho, weight=None, iters: int = 10,
            ls_iters: int = 24) -> jax.Array:
    """Solves the slack QP of a CBF filter for one agent (batch via vmap or leading axes):

        min_z  1/2 sum_d w_d (z_d - z0_d)^2 + 1/2 sum_k rho_k s_k^2   s.t.  g_k.z <= b_k + s_k,

    which is the same as minimising the strongly convex piecewise quadratic
    f(z) = 1/2 |z - z0|_w^2 + 1/2 sum_k rho_k max(0, g_k.z - b_k)^2 (always feasible: the slack absorbs
    infeasibility). Method: semismooth Newton on f (Hessian diag(w) + sum_{active} rho_k g_k g_k^T, an n x n solve)
    with an exact line search: phi(t) = f(z + t dz) is convex piecewise quadratic, so t in [0, 1] is found by
    bisection on phi'(t) (`ls_iters` halvings). f never increases, and once the active set is right the full
    Newton step lands on the exact minimiser (typically 2-5 iterations).

    Args:
      z0: (..., n) nominal; g: (..., K, n) rows; b: (..., K); rho: scalar or (..., K) row weights (0 disables a
        row); weight: scalar, (n,) or (..., n) diagonal objective weights (default 1).
    Returns:
      z (..., n).
    """
    n = z0.shape[-1]
    rho = jnp.broadcast_to(jnp.asarray(rho, z0.dtype), b.shape)
    w = jnp.broadcast_to(jnp.asarray(1.0 if weight is None else weight, z0.dtype), z0.shape)

    def body(_, z):
        r = jnp.einsum("...kn,...n->...k", g, z) - b
        act = jnp.where(r > 0, rho, 0.0)
        grad = w * (z - z0) + jnp.einsum("...kn,...k->...n", g, act * r)
        hess = jnp.einsum("...kn,...k,...km->...nm", g, act, g) + w[..., None] * jnp.eye(n, dtype=z0.dtype)
        dz = jnp.nan_to_num(-jnp.linalg.solve(hess, grad[..., None])[..., 0])
        gd = jnp.einsum("...kn,...n->...k", g, dz)  # d r / d t
        wdz = w * dz

        def dphi(t):  # phi'(t), (...,)
            return (jnp.sum(wdz * (z - z0), -1) + t * jnp.sum(wdz * dz, -1)
                    + jnp.sum(rho * jnp.maximum(r + t[..., None] * gd, 0.0) * gd, -1))

        def bisect(_, lh):
            lo, hi = lh
            mid = 0.5 * (lo + hi)
            pos = dphi(mid) > 0
            return jnp.where(pos, lo, mid), jnp.where(pos, mid, hi)

        one = jnp.ones(z.shape[:-1], z0.dtype)
        lo, hi = jax.lax.fori_loop(0, ls_iters, bisect, (0.0 * one, one))
        t = jnp.where(dphi(one) <= 0, one, 0.5 * (lo + hi))
        return z + t[..., None] * dz

    return jax.lax.fori_loop(0, iters, body, z0)


def sigma_norm(z: jax.Array, eps: float) -> jax.Array:
    """Olfati-Saber sigma-norm (sqrt(1 + eps |z|^2) - 1) / eps over the last axis."""
    return (jnp.sqrt(1.0 + eps * jnp.sum(z * z, -1)) - 1.0) / eps


def fibonacci_sphere(n: int) -> jax.Array:
    """n nearly uniform unit directions (n, 3) (deterministic Fibonacci lattice)."""
    i = jnp.arange(n, dtype=jnp.float32) + 0.5
    z = 1.0 - 2.0 * i / n
    r = jnp.sqrt(jnp.maximum(0.0, 1.0 - z * z))
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    return jnp.stack([r * jnp.cos(phi), r * jnp.sin(phi), z], axis=-1)
