"""Baseline planners (panodp_mjx/baselines) on small CPU scenes.

The dynamics come from tests/_harness.py, a jitted double-integrator stand-in for the MJX env (thrust lag, drag,
|a| clipping, 4 substeps at 15 Hz, freeze on collision); the lead switches these tests to the env once it exists.
Per planner there is ONE jitted, vmapped rollout (300 steps = 20 s) over seven worlds padded to 32 drones and 4
spheres (padding: parked, inactive drones 1 km away): five 2-drone scenes and two random 32-drone swaps.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import _harness as H
from panodp_mjx.baselines import BASELINES, common as C
from panodp_mjx.controllers.base import CONTROLLER_NAMES, Observation, ObstacleState, make

NAMES = ("dcbf", "ramft", "cbfaf", "hilcbf", "dwa", "apf", "orca")
CBF = ("dcbf", "cbfaf", "hilcbf")
SYMMETRY_BREAKING = ("dwa", "orca")  # arrive even from an exactly symmetric head-on (others stop safely: deadlock)
V_TEST = 2.0
STEPS = 300  # 20 s
PAIR = ("head_on_1cm", "head_on_exact", "sphere", "frozen_drone", "head_on_3mps")
SWAP = ("swap32_a", "swap32_b")
IDX = {k: i for i, k in enumerate(PAIR + SWAP)}


def _worlds():
    pair = [H.head_on(0.01, V_TEST), H.head_on(0.0, V_TEST), H.sphere_on_path(V_TEST, offset=0.1),
            H.frozen_on_path(V_TEST), H.head_on(0.01, 3.0)]
    swap = [H.random_swap(32, seed=0), H.random_swap(32, seed=1)]
    return H.stack([H.pad(s, 32, 4) for s in pair + swap])


@functools.lru_cache(maxsize=None)
def _run(name):
    sc = _worlds()
    tr = jax.jit(jax.vmap(functools.partial(H.rollout, make(name), n_steps=STEPS)))(sc)
    return jax.device_get(tr), jax.device_get(sc)


def test_registry_and_protocol():
    assert set(NAMES) <= set(CONTROLLER_NAMES) and set(BASELINES) == set(NAMES)
    for name in NAMES:
        c = make(name)
        assert c.name == name and c.needs_panorama is False and c.privileged is True
        assert dataclasses.is_dataclass(c) and type(c) is BASELINES[name]
        with pytest.raises(dataclasses.FrozenInstanceError):
            c.name = "x"
    assert make("dcbf", alpha1=3.0).alpha1 == 3.0


@pytest.mark.parametrize("name", NAMES)
def test_scenes(name):
    tr, sc = _run(name)
    assert tr.pos.shape == (7, STEPS, 32, 3)
    assert np.all(tr.finite) and np.all(np.isfinite(tr.pos)), f"{name}: non-finite command"
    arr = H.arrival_step(tr)  # (W, N)
    # a parked / frozen drone is never commanded (its command is irrelevant: zero)
    for w in range(tr.accel.shape[0]):
        assert np.all(tr.accel[w][:, ~np.asarray(sc.active[w])] == 0.0)
    assert np.all(tr.accel[IDX["frozen_drone"], :, 1] == 0.0)
    for scene in PAIR:
        w = IDX[scene]
        assert tr.clear_pair[w].min() > 0.0, f"{name} {scene}: drones collided ({tr.clear_pair[w].min():.3f} m)"
        assert tr.h_obs[w].min() > 0.0, f"{name} {scene}: hit the sphere (h = {tr.h_obs[w].min():.3f})"
        assert np.array_equal(tr.active[w, -1], sc.active[w]), f"{name} {scene}: a drone was frozen"
    assert np.all(arr[IDX["head_on_1cm"], :2] >= 0), f"{name}: head-on (1 cm) did not arrive"
    assert arr[IDX["sphere"], 0] >= 0, f"{name}: did not get around the sphere"
    assert np.abs(tr.pos[IDX["sphere"], :, 0, 1:]).max() > 1.0  # it really went around (r = 1 m)
    assert arr[IDX["frozen_drone"], 0] >= 0, f"{name}: did not get around the frozen drone"
    if name in SYMMETRY_BREAKING:
        assert np.all(arr[IDX["head_on_exact"], :2] >= 0), f"{name}: exact head-on did not arrive"
    if name in CBF:  # h >= 0 at every control step (drone pairs and spheres) on the pair scenes
        w = [IDX[s] for s in PAIR]
        assert tr.h_pair[w].min() >= 0.0 and tr.h_obs[w].min() >= 0.0
    # the random 32-drone swaps: no NaN (above) and progress toward the goals
    for scene in SWAP:
        w = IDX[scene]
        assert np.mean(tr.dist_goal[w, -1]) < 0.8 * np.mean(tr.dist_goal[w, 0]), f"{name} {scene}: no progress"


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
    sc = H.head_on(0.01, 1.0)
    ob = ObstacleState(sc.obs_pos, sc.obs_vel, sc.obs_radius)
    kw = dict(state_vec=jnp.zeros((2, 10)), yaw=jnp.zeros(2), pos_w=sc.pos, vel_w=jnp.full((2, 3), 0.3),
              goal_w=sc.goal, radius=sc.radius, active=sc.active, obstacles=ob, t=0.0)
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
    """Issue #17 item 4: `<name>` = literature / default set, `<name>_tuned` = the settings chosen on reported maps."""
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
