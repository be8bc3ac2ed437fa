"""Baseline planners (panodp_mjx/baselines) in the real MJX env on small CPU scenes.

Per planner there is ONE jitted rollout (env.start_rollout + env.make_rollout, 300 steps = 20 s, no wind or noise,
colliders frozen), vmapped over seven worlds written into one 32-drone, 4-sphere template
(train_worlds.train_template; the drones a scene does not use are parked, inactive, 1 km away): five 2-drone scenes
and two random 32-drone swaps. The barrier values and clearances are computed from the recorded positions over every
pair of drones, parked and frozen ones included (the env's own clearance leaves drones that take no part out).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

from panodp_mjx.sim import env as env_lib, train_worlds
from panodp_mjx.baselines import BASELINES, common as C
from panodp_mjx.config import DynamicsConfig, EvalConfig
from panodp_mjx.controllers.base import CONTROLLER_NAMES, Observation, ObstacleState, make
from panodp_mjx.sim.world import build_world

NAMES = ("dcbf", "ramft", "cbfaf", "hilcbf", "dwa", "apf", "orca")
CBF = ("dcbf", "cbfaf", "hilcbf")
SYMMETRY_BREAKING = ("dwa", "orca")  # arrive even from an exactly symmetric head-on (others stop safely: deadlock)
V_TEST = 2.0
STEPS = 300  # 20 s
N_SLOTS, M_SLOTS = 32, 4
RADIUS = 0.15  # m, every drone's collision sphere
PAIR = ("head_on_1cm", "head_on_exact", "sphere", "frozen_drone", "head_on_3mps")
SWAP = ("swap32_a", "swap32_b")
IDX = {k: i for i, k in enumerate(PAIR + SWAP)}
DYN = DynamicsConfig(disturbance_std_mps2=0.0, wind_std_mps=(0.0, 0.0, 0.0))


# ---------------------------------------------------------------------------------------------------------------
# Scenes.


class Scene(NamedTuple):
    pos: np.ndarray  # (N, 3) start
    goal: np.ndarray  # (N, 3)
    v_max: np.ndarray  # (N,)
    obs_pos: np.ndarray  # (M, 3) sphere centres
    obs_radius: np.ndarray  # (M,)
    active: np.ndarray  # (N,) bool: takes part (False = parked or frozen from the start, an obstacle for the others)


def _scene(pos, goal, v_max=V_TEST, obs_pos=None, obs_radius=None, active=None) -> Scene:
    pos = np.asarray(pos, np.float32)
    n = pos.shape[0]
    if obs_pos is None:  # one far-away sphere
        obs_pos, obs_radius = [[0.0, 0.0, -1000.0]], [1.0]
    return Scene(pos, np.asarray(goal, np.float32), np.broadcast_to(np.asarray(v_max, np.float32), (n,)).copy(),
                 np.asarray(obs_pos, np.float32).reshape(-1, 3), np.asarray(obs_radius, np.float32),
                 np.ones(n, bool) if active is None else np.asarray(active, bool))


def _head_on(offset: float = 0.01, v_max: float = V_TEST, sep: float = 10.0, z: float = 2.0) -> Scene:
    """Two drones sep apart swapping along x; drone 1 is shifted by `offset` in y (0 = exactly symmetric)."""
    h = sep / 2
    return _scene([[-h, 0.0, z], [h, offset, z]], [[h, 0.0, z], [-h, offset, z]], v_max)


def _sphere_on_path(v_max: float = V_TEST, sep: float = 10.0, z: float = 2.0, r_obs: float = 1.0,
                    offset: float = 0.1) -> Scene:
    """Drone 0 flies 10 m along x through a sphere of radius r_obs at the midpoint (centre offset by `offset` in y
    to break the mirror symmetry); drone 1 hovers at its goal 100 m away (beyond r_s)."""
    h = sep / 2
    park = [0.0, 100.0, z]
    return _scene([[-h, 0.0, z], park], [[h, 0.0, z], park], v_max, obs_pos=[[0.0, offset, z]], obs_radius=[r_obs])


def _frozen_on_path(v_max: float = V_TEST, sep: float = 10.0, z: float = 2.0, offset: float = 0.1) -> Scene:
    """Drone 0 flies 10 m along x; drone 1 is frozen (takes no part) at the midpoint, `offset` off the line."""
    h = sep / 2
    mid = [0.0, offset, z]
    return _scene([[-h, 0.0, z], mid], [[h, 0.0, z], mid], v_max, active=[True, False])


def _random_swap(n: int = 32, seed: int = 0, n_spheres: int = 4, ring: float = 8.0, v_max: float = V_TEST) -> Scene:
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
    return _scene(pos, goal, vm, obs_pos=sp, obs_radius=rs.uniform(0.4, 1.0, n_spheres))


def _pad(sc: Scene, n: int = N_SLOTS, m: int = M_SLOTS) -> Scene:
    """The scene in n drone and m sphere slots: extra drones parked (inactive, goal = position) 30 m apart on a line
    1 km away, extra spheres 1 km below."""
    k, j = n - sc.pos.shape[0], m - sc.obs_pos.shape[0]
    park = np.stack([1000.0 + 30.0 * np.arange(k), np.zeros(k), np.full(k, 2.0)], -1).astype(np.float32)
    far = np.tile(np.array([[0.0, 0.0, -1000.0]], np.float32), (j, 1))
    cat = lambda a, b: np.concatenate([a, np.asarray(b, a.dtype)], axis=0)
    return Scene(cat(sc.pos, park), cat(sc.goal, park), cat(sc.v_max, np.ones(k)), cat(sc.obs_pos, far),
                 cat(sc.obs_radius, np.ones(j)), cat(sc.active, np.zeros(k, bool)))


def _scenes() -> Scene:
    pair = [_head_on(0.01), _head_on(0.0), _sphere_on_path(), _frozen_on_path(), _head_on(0.01, 3.0)]
    swap = [_random_swap(32, seed=0), _random_swap(32, seed=1)]
    return Scene(*(np.stack(x) for x in zip(*[_pad(s) for s in pair + swap])))


def _layouts(sc: Scene) -> train_worlds.TrainWorlds:
    """The scenes as training-world layouts of the template (W = number of scenes)."""
    w = sc.pos.shape[0]
    return train_worlds.TrainWorlds(
        body_pos=jnp.asarray(sc.pos), goal_w=jnp.asarray(sc.goal), obstacle_pos=jnp.asarray(sc.obs_pos),
        obstacle_radius=jnp.asarray(sc.obs_radius), obstacle_active=jnp.ones(sc.obs_radius.shape, bool),
        active=jnp.asarray(sc.active), yaw=jnp.zeros(w), pattern=jnp.zeros(w, jnp.int32),
        max_speed=jnp.asarray(sc.v_max), side_distance=jnp.zeros(w))


class Trace(NamedTuple):
    pos: np.ndarray  # (W, T, N, 3) after each step
    accel: np.ndarray  # (W, T, N, 3) commanded (clipped, zero for frozen drones)
    arrived: np.ndarray  # (W, T, N)
    frozen: np.ndarray  # (W, T, N)
    h_pair: np.ndarray  # (W, T) min over drone pairs of |dp|^2 - (2 r)^2
    clear_pair: np.ndarray  # (W, T) min over drone pairs of centre distance - 2 r
    h_obs: np.ndarray  # (W, T) min over drones and spheres of |p - c|^2 - (R + r)^2


def _barriers(pos: np.ndarray, sc: Scene):
    """(h_pair, clear_pair, h_obs) (W, T) from positions (W, T, N, 3), every pair of drones included."""
    n = pos.shape[2]
    dp = pos[:, :, :, None] - pos[:, :, None]
    d2 = np.sum(dp * dp, -1)
    off = ~np.eye(n, dtype=bool)
    h_pair = np.where(off, d2 - (2 * RADIUS) ** 2, np.inf).min(axis=(-2, -1))
    clear = np.where(off, np.sqrt(d2) - 2 * RADIUS, np.inf).min(axis=(-2, -1))
    do = pos[:, :, :, None] - sc.obs_pos[:, None, None]
    h_obs = (np.sum(do * do, -1) - (sc.obs_radius[:, None, None] + RADIUS) ** 2).min(axis=(-2, -1))
    return h_pair, clear, h_obs


@functools.lru_cache(maxsize=None)
def _run(name):
    """Trace and scenes of the seven worlds under planner `name`."""
    sc = _scenes()
    template = train_worlds.train_template(n_drones=N_SLOTS, max_obstacles=M_SLOTS, dyn=DYN, drone_radius=RADIUS)
    base = mjx.put_model(template.model)
    ctrl = make(name)
    env = env_lib.Env.create(template, DYN)
    rollout = env_lib.make_rollout(env, ctrl, STEPS)

    def one(tw, key):
        mx = train_worlds.apply_train_world(base, template.info, tw)
        mx, state, carry, k_run = env_lib.start_rollout(env, mx, ctrl, key, v_max=tw.max_speed, goal_w=tw.goal_w,
                                                        active=tw.active)
        _, _, out = rollout(mx, state, carry, k_run)
        return out.pos_w, out.accel_cmd_w, out.arrived, out.frozen

    keys = jax.random.split(jax.random.PRNGKey(0), sc.pos.shape[0])
    pos, accel, arrived, frozen = (np.asarray(x) for x in jax.jit(jax.vmap(one))(_layouts(sc), keys))
    return Trace(pos, accel, arrived, frozen, *_barriers(pos, sc)), sc


def test_registry_and_protocol():
    assert set(NAMES) <= set(CONTROLLER_NAMES) and set(BASELINES) == set(NAMES)
    for name in NAMES:
        c = make(name)
        assert c.name == name and c.needs_panorama is False and c.privileged is True
        assert dataclasses.is_dataclass(c) and type(c) is BASELINES[name]
        with pytest.raises(dataclasses.FrozenInstanceError):
            c.name = "x"
    assert make("dcbf", alpha1=3.0).alpha1 == 3.0


# apf (a potential field) in the default suite; the other six (35–50 s each on two cores) in the slow tier
# (`make test-slow`).
DEFAULT_SCENES = ("apf",)


@pytest.mark.parametrize("name", [n if n in DEFAULT_SCENES else pytest.param(n, marks=pytest.mark.slow) for n in NAMES])
def test_scenes(name):
    tr, sc = _run(name)
    assert tr.pos.shape == (7, STEPS, N_SLOTS, 3)
    assert np.all(np.isfinite(tr.accel)) and np.all(np.isfinite(tr.pos)), f"{name}: non-finite command"
    arrived = tr.arrived.any(axis=1)  # (W, N) within the arrive radius at some step
    for scene in PAIR:
        w = IDX[scene]
        assert tr.clear_pair[w].min() > 0.0, f"{name} {scene}: drones collided ({tr.clear_pair[w].min():.3f} m)"
        assert tr.h_obs[w].min() > 0.0, f"{name} {scene}: hit the sphere (h = {tr.h_obs[w].min():.3f})"
        assert np.array_equal(tr.frozen[w, -1], ~sc.active[w]), f"{name} {scene}: a drone was frozen"
    assert np.all(arrived[IDX["head_on_1cm"], :2]), f"{name}: head-on (1 cm) did not arrive"
    assert arrived[IDX["sphere"], 0], f"{name}: did not get around the sphere"
    assert np.abs(tr.pos[IDX["sphere"], :, 0, 1:] - sc.pos[IDX["sphere"], 0, 1:]).max() > 1.0  # went around (r = 1 m)
    assert arrived[IDX["frozen_drone"], 0], f"{name}: did not get around the frozen drone"
    if name in SYMMETRY_BREAKING:
        assert np.all(arrived[IDX["head_on_exact"], :2]), f"{name}: exact head-on did not arrive"
    if name in CBF:  # h >= 0 at every control step (drone pairs and spheres) on the pair scenes
        w = [IDX[s] for s in PAIR]
        assert tr.h_pair[w].min() >= 0.0 and tr.h_obs[w].min() >= 0.0
    # the random 32-drone swaps: no NaN (above) and progress toward the goals
    for scene in SWAP:
        w = IDX[scene]
        dist = lambda t: np.linalg.norm(tr.pos[w, t] - sc.goal[w], axis=-1).mean()
        assert dist(-1) < 0.8 * dist(0), f"{name} {scene}: no progress"


def test_soft_qp_stationary():
    rs = np.random.default_rng(0)
    z0 = rs.normal(size=(512, 3)) * 4
    g = rs.normal(size=(512, 16, 3))
    g /= np.linalg.norm(g, axis=-1, keepdims=True)
    b = rs.normal(size=(512, 16)) - 0.5  # many active / conflicting rows
    rho = 1e3
    z = np.asarray(C.soft_qp(jnp.float32(z0), jnp.float32(g), jnp.float32(b), rho))
    r = np.einsum("bkn,bn->bk", g, z) - b
    grad = (z - z0) + rho * np.einsum("bkn,bk->bn", g, np.maximum(r, 0.0))
    assert np.max(np.linalg.norm(grad, axis=1) / (1.0 + np.abs(z - z0).max(axis=1))) < 2e-3


def test_orca_lp_is_projection_when_feasible():
    from scipy.optimize import minimize
    from panodp_mjx.baselines.orca import solve_velocities
    rs = np.random.default_rng(1)
    bsz, k = 40, 10
    n = rs.normal(size=(bsz, k, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    q = -n * rs.uniform(0.05, 1.0, (bsz, k, 1))  # the origin is strictly feasible
    valid = rs.uniform(size=(bsz, k)) < 0.8
    vp = rs.normal(size=(bsz, 3)) * 3
    r = np.full(bsz, 2.0)
    v = np.asarray(solve_velocities(jnp.float32(n), jnp.float32(q), jnp.asarray(valid), jnp.float32(r),
                                    jnp.float32(vp)))
    for i in range(bsz):
        cons = [{"type": "ineq", "fun": (lambda x, j=j: n[i, j] @ (x - q[i, j]))} for j in range(k) if valid[i, j]]
        cons.append({"type": "ineq", "fun": lambda x: r[i] ** 2 - x @ x})
        ref = minimize(lambda x: np.sum((x - vp[i]) ** 2), np.zeros(3), constraints=cons, method="SLSQP",
                       options=dict(ftol=1e-12, maxiter=500)).x
        assert np.linalg.norm(ref - v[i]) < 1e-3


def test_dwa_apf_ignore_v_max():
    """The paper: DWA and APF-CPP use internally fixed velocity parameters (speed-invariant results)."""
    sc = _head_on(0.01, 1.0)
    ob = ObstacleState(jnp.asarray(sc.obs_pos), jnp.zeros_like(jnp.asarray(sc.obs_pos)), jnp.asarray(sc.obs_radius))
    kw = dict(state_vec=jnp.zeros((2, 10)), yaw=jnp.zeros(2), pos_w=jnp.asarray(sc.pos), vel_w=jnp.full((2, 3), 0.3),
              goal_w=jnp.asarray(sc.goal), radius=jnp.full(2, RADIUS), active=jnp.asarray(sc.active), obstacles=ob,
              t=0.0)
    for name in ("dwa", "apf"):
        act = jax.jit(jax.vmap(lambda vm, c=make(name): c.act((), Observation(v_max=vm, **kw), None)[1]))
        a = np.asarray(act(jnp.stack([jnp.full(2, 0.75), jnp.full(2, 3.25)])))
        np.testing.assert_allclose(a[0], a[1])


def test_degenerate_sizes_one_drone_no_obstacles():
    """N = 1 (no neighbour) and M = 0 (no sphere): one invalid slot each, finite commands."""
    obs = Observation(jnp.zeros((1, 10)), jnp.zeros(1), jnp.array([[0.0, 0.0, 2.0]]), jnp.zeros((1, 3)),
                      jnp.array([[5.0, 0.0, 2.0]]), jnp.full(1, 2.0), jnp.full(1, 0.15), jnp.ones(1, bool),
                      ObstacleState(jnp.zeros((0, 3)), jnp.zeros((0, 3)), jnp.zeros((0,))), 0.0)
    for name in NAMES:
        c = make(name)
        _, a = jax.jit(c.act)(c.init(1, jax.random.PRNGKey(0)), obs, jax.random.PRNGKey(1))
        assert a.shape == (1, 3) and np.all(np.isfinite(np.asarray(a))) and float(a[0, 0]) > 0.5


def test_frozen_defaults_and_tuned_variants():
    """Frozen baselines: `<name>` = literature / default set, `<name>_tuned` = the settings chosen on reported maps."""
    from panodp_mjx.baselines import PLANNER_NAMES, TUNED, TUNED_NAMES, base_name
    from panodp_mjx.config import EvalConfig
    assert set(TUNED) == set(BASELINES) and TUNED_NAMES == tuple(f"{n}_tuned" for n in BASELINES)
    assert TUNED_NAMES == tuple(n for n in CONTROLLER_NAMES if n.endswith("_tuned"))  # one list, checked
    assert set(PLANNER_NAMES) <= set(CONTROLLER_NAMES)
    for name in NAMES:
        frozen, tuned = make(name), make(name + "_tuned")
        assert type(tuned) is type(frozen) and tuned.name == name + "_tuned" and base_name(tuned.name) == name
        assert frozen.floor_guard is False and tuned.floor_guard is True  # no cited law has a floor term
        diff = {k for k, v in dataclasses.asdict(frozen).items() if dataclasses.asdict(tuned)[k] != v}
        assert "name" in diff and diff <= set(TUNED[name]) | {"name"}, (name, diff)  # only the tuned fields differ
        for k, v in TUNED[name].items():
            assert getattr(tuned, k) == v
        # the paper's privilege: one sensing radius r_s = 24 m for every planner, frozen or tuned
        assert frozen.r_sense == tuned.r_sense == C.R_SENSE == EvalConfig().neighbour_radius_m == 24.0
    # D-CBF / CBF-AF: the GCBF+ dec_share_cbf rates (inner 3, outer 1 /s) frozen; 3, 3 /s tuned
    for name in ("dcbf", "cbfaf"):
        assert (make(name).alpha1, make(name).alpha2) == (3.0, 1.0)
        assert (make(name + "_tuned").alpha1, make(name + "_tuned").alpha2) == (3.0, 3.0)
    assert make("dcbf_tuned", alpha2=2.0).alpha2 == 2.0  # overrides still apply on top of either set
    assert base_name("dcbf") == "dcbf" and base_name("panodp") == "panodp"


def test_floor_guard_only_when_switched_on():
    obs = Observation(jnp.zeros((1, 10)), jnp.zeros(1), jnp.array([[0.0, 0.0, 0.5]]), jnp.array([[0.0, 0.0, -1.0]]),
                      jnp.array([[5.0, 0.0, 0.5]]), jnp.full(1, 2.0), jnp.full(1, 0.15), jnp.ones(1, bool),
                      ObstacleState(jnp.zeros((0, 3)), jnp.zeros((0, 3)), jnp.zeros((0,))), 0.0)
    a_net = jnp.array([[0.0, 0.0, -3.0]])  # diving towards the floor 0.35 m below the proxy sphere
    off = np.asarray(C.command(a_net, obs))
    on = np.asarray(C.command(a_net, obs, floor=True))
    np.testing.assert_allclose(off, np.asarray(a_net + C.DRAG * obs.vel_w), atol=1e-6)  # literature law unchanged
    assert on[0, 2] > off[0, 2] + 1.0  # the barrier raises a_z


def test_docs_name_every_frozen_parameter_and_tuned_row():
    import os
    from panodp_mjx.baselines import TUNED
    doc = open(os.path.join(os.path.dirname(__file__), "..", "docs", "BASELINES.md")).read()
    frozen = doc[doc.index("## Frozen baselines"):]
    skip = {"name", "needs_panorama", "privileged", "a_max", "drag", "ctrl_dt", "qp_iters"}
    for name, cls in BASELINES.items():
        assert f"`{name}_tuned`" in frozen, name
        section = frozen[frozen.index(f"### `{name}`"):]
        section = section[:section.index("\n### ", 1)] if "\n### " in section[1:] else section
        for f in dataclasses.fields(cls):
            if f.name not in skip:
                assert f"`{f.name}`" in section, (name, f.name)
        for k in TUNED[name]:
            assert f"`{k}`" in section, (name, k)


def test_goal_controller_collides_head_on():
    """The reference without avoidance fails the head-on pair that every planner passes (the tests above can fail):
    a whole evaluation episode (studies.episode.run_episode) of a 2-drone world."""
    from panodp_mjx.studies import episode
    start = np.array([[0.0, 0.0, 2.0], [10.0, 0.01, 2.0]])
    res = episode.run_episode(build_world(start, start[::-1].copy()), make("goal"), seed=0, dyn=DYN,
                              ev=EvalConfig(speed_mps=2.0, episode_s=6.0), progress=False)
    assert res.metrics["sr"] == 0.0
    # both first violations are with the other drone (no obstacle; the floor is 2 m below)
    assert (res.metrics["n_first_drone"], res.metrics["n_first_obstacle"], res.metrics["n_first_floor"]) == (2, 0, 0)
