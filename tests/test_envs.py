"""Playground-style envs: jit + vmap of reset / step, shapes, finiteness, zero action hovers, reward = -loss."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from panodp_mjx.learn import envs, losses
from panodp_mjx.sim import observation
from panodp_mjx.errors import ConfigError, InputError

SMALL = dict(sensor={"width": 16, "height": 16, "max_candidates": 16},  # fast ray casting; panorama 24 x 64
             pano={"height": 24, "width": 64, "pool": [2, 2]})
CALM = {"wind_std_mps": [0.0, 0.0, 0.0], "disturbance_std_mps2": 0.0}
W, N = 2, 4


def _finite(tree):
    return all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree_util.tree_leaves(tree)
               if jnp.issubdtype(x.dtype, jnp.floating))


@pytest.fixture(scope="module")
def swap():
    env = envs.make("circle_swap", scene={"n_agents": N, "density": 1.0}, dyn=CALM, episode_steps=15, **SMALL)
    return env, jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))


def test_circle_swap_jit_vmap_shapes_finite_and_zero_action_hovers(swap):
    env, reset, step = swap
    assert env.observation_size == {"panorama": (N, 12, 32), "state": (N, 10)}
    assert env.action_size == 3 * N and env.action_shape == (N, 3)
    s0 = reset(jax.random.split(jax.random.PRNGKey(0), W))
    assert s0.obs["panorama"].shape == (W, N, 12, 32) and s0.obs["state"].shape == (W, N, 10)
    assert s0.reward.shape == (W,) and s0.done.shape == (W,) and _finite((s0.obs, s0.metrics))
    info = env.sim.info
    pos = lambda s: np.asarray(s.data.sim.d.qpos[:, info.qpos_adr])
    s, dones = s0, []
    for _ in range(15):  # one second = the episode_steps limit
        s = step(s, jnp.zeros((W, N, 3)))
        dones.append(np.asarray(s.done).tolist())
    assert _finite((s.obs, s.reward, s.metrics)) and dones == [[0.0] * W] * 14 + [[1.0] * W]
    assert np.max(np.abs(pos(s) - pos(s0))) < 1e-4  # thrust = gravity exactly, no wind: it hovers
    assert np.max(np.abs(np.asarray(s.data.sim.d.qvel[:, info.dof_adr]))) < 1e-4
    # Reward = minus the weighted terms; with zero commands l_acc = l_jrk = 0 and l_v is |v*| through smooth-L1.
    w = env.cfg.loss.weights()
    np.testing.assert_allclose(s.reward, -sum(w[k] * s.metrics[f"l_{k}"] for k in losses.TERMS), rtol=1e-5)
    assert not np.any(s.metrics["l_acc"]) and not np.any(s.metrics["l_jrk"])
    cmd = observation.goal_command_w(jnp.asarray(pos(s0)), s.data.sim.goal_w, s.data.sim.params.v_max)
    v_star = np.linalg.norm(np.asarray(cmd), axis=-1)  # (W, N): the drones have not moved
    np.testing.assert_allclose(s.metrics["l_v"], np.asarray(losses.smooth_l1(v_star)).mean(-1), rtol=1e-4)
    assert np.all(np.asarray(s.metrics["sr"]) == 1.0)
    # A forward command in the yaw frame (drones face their goals at reset) moves every drone toward its goal.
    s = s0
    for _ in range(10):
        s = step(s, jnp.zeros((W, N, 3)).at[..., 0].set(2.0))
    moved, to_goal = pos(s) - pos(s0), np.asarray(s0.data.sim.goal_w) - pos(s0)
    assert np.all(np.sum(moved * to_goal, -1) > 0.5) and np.all(np.asarray(s.metrics["l_acc"]) > 3.0)


def test_actions_of_every_accepted_shape_and_a_wrong_one(swap):
    env, reset, _ = swap
    a = jnp.arange(3 * N, dtype=jnp.float32)
    flat, _ = env._action(a)
    np.testing.assert_array_equal(flat, a.reshape(N, 3))
    accel, v_hat = env._action(jnp.ones((N, 6)).at[:, 3:].set(2.0))
    assert accel.shape == v_hat.shape == (N, 3) and float(v_hat[0, 0]) == 2.0
    # World 0's state, sliced on the host (slicing each leaf with JAX would compile one small program per shape).
    s0 = jax.tree_util.tree_map(lambda x: np.asarray(x)[0], reset(jax.random.split(jax.random.PRNGKey(0), W)))
    with pytest.raises(InputError, match=rf"action must be \({N}, 3\).*got \({N}, 2\)"):
        jax.eval_shape(env.step, s0, jnp.zeros((N, 2)))


def test_train_worlds_fresh_world_per_reset():
    """A fresh training world per reset; step's shapes from tracing (jit + vmap of the same simulation are tested on
    circle_swap above; compiling them again here would double the test's time)."""
    env = envs.make("train_worlds", drones_per_world=4, max_obstacles=4, scene={"train_group_size": [2, 4]}, **SMALL)
    reset = jax.jit(env.reset)
    s = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[reset(k) for k in jax.random.split(jax.random.PRNGKey(1), W)])
    world = s.data.layout
    assert not np.allclose(world.obstacle_pos[0], world.obstacle_pos[1])  # two different worlds
    assert s.obs["panorama"].shape == (W, 4, 12, 32) and _finite((s.obs, s.metrics))
    np.testing.assert_array_equal(s.data.sim.active, world.active)
    margin = np.asarray(s.data.sim.margin)
    assert np.all((margin >= 0.1) & (margin <= 0.3))
    out = jax.eval_shape(jax.vmap(env.step), s, jnp.zeros((W, 4 * 3)))  # flattened actions, as Brax emits
    assert out.obs["panorama"].shape == (W, 4, 12, 32) and out.reward.shape == out.done.shape == (W,)
    assert set(out.metrics) == {f"l_{k}" for k in losses.TERMS} | {"sr", "arrival"}


def test_make_refuses_unknown_names_and_keys():
    with pytest.raises(ConfigError, match="unknown env 'nope'"):
        envs.make("nope")
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['agents'\]"):
        envs.make("circle_swap", agents=4)
    with pytest.raises(ConfigError, match="scene.layout"):
        envs.make("circle_swap", scene={"layout": "train"})
    with pytest.raises(ConfigError, match="drones_per_world"):
        envs.make("train_worlds", drones_per_world=2)


def test_brax_names_and_wrappers(swap):
    """Brax's wrappers read and replace `pipeline_state`: an alias of `data`, so they need no Playground."""
    env, reset, _ = swap
    s0 = reset(jax.random.split(jax.random.PRNGKey(0), W))
    moved = s0.replace(pipeline_state=jax.tree_util.tree_map(lambda x: np.asarray(x) + 1, s0.data))  # host-side
    assert moved.pipeline_state is moved.data and int(moved.data.sim.step[0]) == 1
    brax_training = pytest.importorskip("brax.envs.wrappers.training", reason="brax not installed (optional)")
    wrapped = brax_training.wrap(env, episode_length=6)  # Vmap + Episode + AutoReset, traced only
    state = jax.eval_shape(wrapped.reset, jax.random.split(jax.random.PRNGKey(0), W))
    out = jax.eval_shape(wrapped.step, state, jnp.zeros((W, 3 * N)))
    assert out.obs["panorama"].shape == (W, N, 12, 32) and "episode_metrics" in out.info
