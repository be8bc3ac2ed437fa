"""A tiny jitted double-integrator stand-in for the MJX env, used by the baseline tests until the env exists.

It mimics `dynamics.control_step` of docs/ARCHITECTURE.md: control period dt = 1/15 s, |a_cmd| clipped to
a_max = 8 m/s^2, first-order thrust lag (rate 12 /s) and linear drag 0.375 /s, integrated with semi-implicit Euler
in 4 substeps; no wind, no noise. A drone that collides (with a drone or an obstacle sphere) is frozen in place and
marked inactive, like the eval env's freeze_on_collision; it stays an obstacle for the others.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from panodp_mjx.controllers.base import Observation, ObstacleState

CTRL_DT = 1.0 / 15.0
N_SUB = 4
LAG = 12.0
DRAG = 0.375
A_MAX = 8.0
ARRIVE_M = 1.0


class Scene(NamedTuple):
    pos: jax.Array  # (N, 3) start
    goal: jax.Array  # (N, 3)
    v_max: jax.Array  # (N,)
    radius: jax.Array  # (N,)
    obs_pos: jax.Array  # (M, 3)
    obs_vel: jax.Array  # (M, 3)
    obs_radius: jax.Array  # (M,)
    active: jax.Array  # (N,) bool: initial status (False = frozen / parked, an obstacle for the others)


class Trace(NamedTuple):
    pos: jax.Array  # (T, N, 3) after each step
    h_pair: jax.Array  # (T,) min over drone pairs of |dp|^2 - (r_i + r_j)^2
    h_obs: jax.Array  # (T,) min over drones and spheres of |p - c|^2 - (R + r)^2
    clear_pair: jax.Array  # (T,) min centre distance minus (r_i + r_j)
    dist_goal: jax.Array  # (T, N)
    active: jax.Array  # (T, N)
    accel: jax.Array  # (T, N, 3) commanded (clipped)
    finite: jax.Array  # (T,) all commands finite


def scene(pos, goal, v_max=2.0, radius=0.15, obs_pos=None, obs_radius=None, obs_vel=None, active=None) -> Scene:
    pos = np.asarray(pos, np.float32)
    n = pos.shape[0]
    if obs_pos is None:  # one far-away sphere keeps every scene's M equal (stack / vmap over scenes)
        obs_pos, obs_radius = [[0.0, 0.0, -1000.0]], [1.0]
    obs_pos = np.asarray(obs_pos, np.float32).reshape(-1, 3)
    obs_vel = np.zeros_like(obs_pos) if obs_vel is None else np.asarray(obs_vel, np.float32)
    return Scene(jnp.asarray(pos), jnp.asarray(np.asarray(goal, np.float32)),
                 jnp.full((n,), v_max, jnp.float32) if np.ndim(v_max) == 0 else jnp.asarray(v_max, jnp.float32),
                 jnp.full((n,), radius, jnp.float32), jnp.asarray(obs_pos), jnp.asarray(obs_vel),
                 jnp.asarray(np.asarray(obs_radius, np.float32)),
                 jnp.ones((n,), bool) if active is None else jnp.asarray(np.asarray(active, bool)))


def stack(scenes) -> Scene:
    return jax.tree.map(lambda *x: jnp.stack(x), *scenes)


def _h(pos, sc: Scene, obs_pos):
    n = pos.shape[0]
    dp = pos[:, None] - pos[None]
    d2 = jnp.sum(dp * dp, -1)
    rr = sc.radius[:, None] + sc.radius[None]
    off = ~jnp.eye(n, dtype=bool)
    h_pair = jnp.where(off, d2 - rr**2, jnp.inf)
    clear = jnp.where(off, jnp.sqrt(d2) - rr, jnp.inf)
    do = pos[:, None] - obs_pos[None]
    h_obs = jnp.sum(do * do, -1) - (sc.obs_radius[None] + sc.radius[:, None]) ** 2
    return h_pair, clear, h_obs


def rollout(ctrl, sc: Scene, n_steps: int, rng: jax.Array | None = None) -> Trace:
    """Runs `ctrl` for n_steps control steps on one world; pure and jittable, vmap over scenes for many worlds."""
    n = sc.pos.shape[0]
    rng = jax.random.PRNGKey(0) if rng is None else rng
    carry0 = ctrl.init(n, rng)
    h_sub = CTRL_DT / N_SUB
    alpha = 1.0 - np.exp(-LAG * h_sub)

    def step(state, k):
        pos, vel, acc, active, carry, key = state
        t = k * CTRL_DT
        obs_pos = sc.obs_pos + sc.obs_vel * t
        obs = Observation(
            state_vec=jnp.zeros((n, 10)), yaw=jnp.zeros((n,)), pos_w=pos, vel_w=vel, goal_w=sc.goal,
            v_max=sc.v_max, radius=sc.radius, active=active,
            obstacles=ObstacleState(pos_w=obs_pos, vel_w=sc.obs_vel, radius=sc.obs_radius), t=t)
        key, sub = jax.random.split(key)
        carry, a_cmd = ctrl.act(carry, obs, sub)
        finite = jnp.all(jnp.isfinite(a_cmd))
        nrm = jnp.linalg.norm(a_cmd, axis=-1, keepdims=True)
        a_cmd = a_cmd * jnp.minimum(1.0, A_MAX / jnp.maximum(nrm, 1e-9))
        for _ in range(N_SUB):
            acc = acc + (a_cmd - acc) * alpha
            vel = vel + h_sub * (acc - DRAG * vel)
            vel = jnp.where(active[:, None], vel, 0.0)
            pos = pos + h_sub * vel
        h_pair, clear, h_obs = _h(pos, sc, sc.obs_pos + sc.obs_vel * (t + CTRL_DT))
        hit = jnp.any(h_pair < 0, axis=1) | jnp.any(h_obs < 0, axis=1)
        active = active & ~hit
        vel = jnp.where(active[:, None], vel, 0.0)
        acc = jnp.where(active[:, None], acc, 0.0)
        out = (pos, jnp.min(h_pair), jnp.min(h_obs), jnp.min(clear), jnp.linalg.norm(pos - sc.goal, axis=-1),
               active, a_cmd, finite)
        return (pos, vel, acc, active, carry, key), out

    z = jnp.zeros_like(sc.pos)
    state0 = (sc.pos, z, z, sc.active, carry0, rng)
    _, outs = jax.lax.scan(step, state0, jnp.arange(n_steps))
    return Trace(*outs)


def arrival_step(tr: Trace, radius: float = ARRIVE_M) -> np.ndarray:
    """First step index at which each drone is within `radius` of its goal (-1 if never). (..., N)."""
    d = np.asarray(tr.dist_goal)
    hit = d < radius
    first = np.argmax(hit, axis=-2)
    return np.where(hit.any(axis=-2), first, -1)


def head_on(offset: float = 0.01, v_max: float = 2.0, sep: float = 10.0, z: float = 2.0) -> Scene:
    """Two drones sep apart swapping along x; drone 1 is shifted by `offset` in y (0 = exactly symmetric)."""
    h = sep / 2
    return scene([[-h, 0.0, z], [h, offset, z]], [[h, 0.0, z], [-h, offset, z]], v_max)


def sphere_on_path(v_max: float = 2.0, sep: float = 10.0, z: float = 2.0, r_obs: float = 1.0,
                   offset: float = 0.01) -> Scene:
    """Drone 0 flies 10 m along x through a sphere of radius r_obs at the midpoint (centre offset by `offset` in y
    to break the mirror symmetry); drone 1 is parked 100 m away (beyond r_s, keeps N = 2)."""
    h = sep / 2
    park = [0.0, 100.0, z]
    return scene([[-h, 0.0, z], park], [[h, 0.0, z], park], v_max,
                 obs_pos=[[0.0, offset, z]], obs_radius=[r_obs])


def frozen_on_path(v_max: float = 2.0, sep: float = 10.0, z: float = 2.0, offset: float = 0.1) -> Scene:
    """Drone 0 flies 10 m along x; drone 1 is frozen (inactive) at the midpoint, `offset` off the line."""
    h = sep / 2
    mid = [0.0, offset, z]
    return scene([[-h, 0.0, z], mid], [[h, 0.0, z], mid], v_max, active=[True, False])


def pad(sc: Scene, n: int, m: int) -> Scene:
    """Pads a scene to n drones and m spheres (so scenes of different sizes stack into one vmapped batch): extra
    drones are parked (inactive, goal = position) 30 m apart on a line 1 km away, extra spheres 1 km below."""
    k, j = n - sc.pos.shape[0], m - sc.obs_pos.shape[0]
    assert k >= 0 and j >= 0
    park = np.stack([1000.0 + 30.0 * np.arange(k), np.zeros(k), np.full(k, 2.0)], -1).astype(np.float32)
    far = np.tile(np.array([[0.0, 0.0, -1000.0]], np.float32), (j, 1))
    cat = lambda a, b_: jnp.concatenate([a, jnp.asarray(b_, a.dtype)], axis=0)
    return Scene(cat(sc.pos, park), cat(sc.goal, park), cat(sc.v_max, np.ones(k)), cat(sc.radius, np.full(k, 0.15)),
                 cat(sc.obs_pos, far), cat(sc.obs_vel, np.zeros((j, 3))), cat(sc.obs_radius, np.ones(j)),
                 cat(sc.active, np.zeros(k, bool)))


def random_swap(n: int = 32, seed: int = 0, n_spheres: int = 4, ring: float = 8.0, v_max: float = 2.0) -> Scene:
    """n drones on a jittered ring (two layers) flying to their antipodes, a few spheres near the centre."""
    rs = np.random.default_rng(seed)
    th = np.linspace(0, 2 * np.pi, n, endpoint=False) + rs.uniform(-0.05, 0.05, n)
    zz = np.where(np.arange(n) % 2 == 0, 2.0, 3.5) + rs.uniform(-0.1, 0.1, n)
    rad = ring + rs.uniform(-0.3, 0.3, n)
    pos = np.stack([rad * np.cos(th), rad * np.sin(th), zz], -1)
    goal = np.stack([-rad * np.cos(th), -rad * np.sin(th), zz], -1)
    sp = rs.uniform(-3, 3, (n_spheres, 3))
    sp[:, 2] = rs.uniform(1.5, 4.0, n_spheres)
    vm = rs.uniform(0.75, v_max, n)
    return scene(pos, goal, vm, obs_pos=sp, obs_radius=rs.uniform(0.4, 1.0, n_spheres))
