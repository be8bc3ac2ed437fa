"""panodp_mjx/sim/env.py: the episode start, observe (margin input; views or panorama), the rollout (its record and its
step limit) and moving obstacles, on small CPU worlds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

from panodp_mjx.sim import dynamics, env as env_lib, layouts, panorama
from panodp_mjx.config import DynamicsConfig, EvalConfig, PanoramaConfig, SceneConfig, SensorConfig
from panodp_mjx.controllers import make
from panodp_mjx.sim.world import Obstacle, build_world

SMALL_SENSOR = SensorConfig(width=16, height=16, max_candidates=16)
SMALL_PANO = PanoramaConfig(height=24, width=64, pool=(2, 2))
DYN = DynamicsConfig()


def _two_drone_world():
    return build_world(np.array([[0.0, 0.0, 2.0], [0.0, 6.0, 2.0]]), np.array([[10.0, 0.0, 2.0], [10.0, 6.0, 2.0]]),
                       [Obstacle("sphere", (3.0, 0.0, 2.0), (0.5,))], floor=True)


def _assert_trees_equal(a, b):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_start_episode_draws_parameters_writes_them_and_resets():
    world = _two_drone_world()
    env = env_lib.Env.create(world, DYN, eval_cfg=EvalConfig(margin_m=0.1))
    base = mjx.put_model(world.model)
    k_par, k_reset = jax.random.split(jax.random.PRNGKey(0))
    mx, state = env_lib.start_episode(env, base, k_par, k_reset, v_max=1.5)
    params = dynamics.sample_params(k_par, DYN, 2, v_max=1.5)
    mx_want = dynamics.apply_params(base, world.info, params)
    _assert_trees_equal(state, env_lib.reset(env, mx_want, k_reset, params))
    np.testing.assert_array_equal(np.asarray(mx.actuator_dynprm), np.asarray(mx_want.actuator_dynprm))
    np.testing.assert_array_equal(np.asarray(mx.dof_damping), np.asarray(mx_want.dof_damping))
    # defaults: the world's goals, every drone, the evaluation margin
    np.testing.assert_allclose(np.asarray(state.params.v_max), 1.5)
    np.testing.assert_allclose(np.asarray(state.goal_w), world.info.goal_w)
    assert bool(jnp.all(state.active)) and not bool(jnp.any(state.frozen))
    np.testing.assert_allclose(np.asarray(state.margin), 0.1)
    # given goals, taking-part mask and margins: a parked drone starts frozen
    goal = jnp.zeros((2, 3)).at[:, 2].set(3.0)
    _, s = env_lib.start_episode(env, base, k_par, k_reset, goal_w=goal, active=jnp.array([True, False]),
                                 margin=jnp.array([0.2, 0.3]))
    np.testing.assert_array_equal(np.asarray(s.goal_w), np.asarray(goal))
    assert np.asarray(s.frozen).tolist() == [False, True]
    np.testing.assert_allclose(np.asarray(s.margin), [0.2, 0.3])


def test_start_rollout_splits_one_key_into_parameters_reset_controller_rollout():
    world = _two_drone_world()
    env = env_lib.Env.create(world, DYN)
    base, ctrl, key = mjx.put_model(world.model), make("goal"), jax.random.PRNGKey(4)
    mx, state, carry, k_run = env_lib.start_rollout(env, base, ctrl, key, v_max=2.0)
    k_par, k_reset, k_ctrl, k_run_want = jax.random.split(key, 4)
    _, want = env_lib.start_episode(env, base, k_par, k_reset, v_max=2.0)
    _assert_trees_equal((state, carry, k_run), (want, ctrl.init(2, k_ctrl), k_run_want))


def test_env_feeds_the_input_margin_not_the_violation_margin():
    world = layouts.make_scene(SceneConfig(n_agents=4, density=0.0, seed=0), DYN)
    key = jax.random.PRNGKey(0)
    for ev, want in ((EvalConfig(margin_m=0.0), 0.0), (EvalConfig(margin_m=0.0, input_margin_m=0.1), 0.1),
                     (EvalConfig(margin_m=0.2), 0.2)):
        env = env_lib.Env.create(world, DYN, eval_cfg=ev)
        mx, state = env_lib.start_episode(env, mjx.put_model(world.model), key, key)
        obs = env_lib.observe(env, mx, state, need_image=False)
        np.testing.assert_allclose(np.asarray(obs.state_vec[:, -1]), want)  # the policy's margin input
        np.testing.assert_allclose(np.asarray(state.margin), ev.margin_m)  # violations use the margin itself


def _forward_sensor():
    return SensorConfig(cam_yaws_deg=(0.0,), fov_deg=79.0, width=16, height=12, max_candidates=16)


@pytest.mark.slow  # two environments sensed and stitched: end to end
def test_env_hands_concat_mlp_the_views_and_the_others_the_panorama():
    world = _two_drone_world()
    env_v = env_lib.Env.create(world, sensor=SMALL_SENSOR, pano=SMALL_PANO, views=True)
    env_p = env_lib.Env.create(world, sensor=SMALL_SENSOR, pano=SMALL_PANO)
    key = jax.random.PRNGKey(0)
    mx, state = env_lib.start_episode(env_v, mjx.put_model(world.model), key, key)
    depth, img = env_lib.sense(env_v, mx, state)
    _, pano_img = env_lib.sense(env_p, mx, state)
    assert img.shape == (2, 32, 8) and pano_img.shape == (2, 12, 32)
    np.testing.assert_array_equal(img, panorama.views_input(depth, SMALL_PANO))
    assert not env_lib.Env.create(world, sensor=_forward_sensor(), pano=SMALL_PANO, views=True).views


@pytest.fixture(scope="module")
def moving():
    """A 15-step rollout (one compile) of the goal controller among moving obstacles: (env, mx, start, run, end)."""
    world = layouts.make_scene(SceneConfig(n_agents=8, density=1.0, seed=0, dynamic_fraction=0.5), DYN)
    ctrl = make("goal")
    env = env_lib.Env.create(world, DYN, eval_cfg=EvalConfig(episode_s=1.0))
    mx, state, carry, key = env_lib.start_rollout(env, mjx.put_model(world.model), ctrl, jax.random.PRNGKey(0))
    run = env_lib.make_rollout(env, ctrl, 15)
    start = (state, carry, key)
    return env, mx, start, run, run(mx, *start, jnp.int32(15))  # an int32 limit, as below: one compile


@pytest.mark.slow  # a whole recorded rollout with moving obstacles: end to end
def test_rollout_records_every_step_and_stops_at_its_limit(moving):
    env, mx, start, run, (end, _, outs) = moving
    pos = lambda s: np.asarray(dynamics.pos_vel(mx, s.d, env.info)[0])
    assert int(end.step) == 15 and outs.pos_w.shape == (15, 8, 3)
    np.testing.assert_array_equal(np.asarray(outs.pos_w[-1]), pos(end))
    # steps at or beyond the limit (traced: the same compile for any limit) leave the state unchanged
    stopped, _, _ = run(mx, *start, jnp.int32(5))
    assert int(stopped.step) == 5
    np.testing.assert_array_equal(pos(stopped), np.asarray(outs.pos_w[4]))


@pytest.mark.slow  # shares that rollout: end to end
def test_moving_obstacles_move_during_a_rollout_and_report_their_velocity(moving):
    env, mx, (state, _, _), _, (state1, _, _) = moving
    info = env.info
    is_mocap = np.asarray(info.obstacle_mocap) >= 0
    assert is_mocap.sum() == info.mocap_motion.shape[0] > 0
    obs0 = env_lib.observe(env, mx, state, need_image=False)
    obs1 = env_lib.observe(env, mx, state1, need_image=False)
    moved = np.linalg.norm(np.asarray(obs1.obstacles.pos_w - obs0.obstacles.pos_w), axis=-1)
    assert np.all(moved[is_mocap] > 1e-3) and np.all(moved[~is_mocap] == 0.0)
    assert np.all(np.linalg.norm(np.asarray(obs1.obstacles.vel_w)[is_mocap], axis=-1) > 0)
    assert float(jnp.max(jnp.abs(state1.d.mocap_pos - state.d.mocap_pos))) > 1e-3
