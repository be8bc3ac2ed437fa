"""Yaw frame, attitude from thrust and the 10-D state vector (observation.py)."""

import jax
import jax.numpy as jnp
import numpy as np

from panodp_mjx.sim import observation as ob

G = 9.81


def test_yaw_rotation_round_trip():
    yaw = jnp.array([0.0, np.pi / 2, -2.0, 3.0])
    r = np.asarray(ob.yaw_rotation(yaw))
    assert r.shape == (4, 3, 3)
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-6)
    v = jnp.asarray(np.random.default_rng(0).normal(size=(4, 3)), jnp.float32)
    np.testing.assert_allclose(np.asarray(ob.to_yaw(ob.from_yaw(v, yaw), yaw)), np.asarray(v), atol=1e-6)
    # Facing world +y (yaw 90 deg): world +y is yaw-frame forward, world +x is yaw-frame right (-y).
    y90 = jnp.array([np.pi / 2])
    np.testing.assert_allclose(np.asarray(ob.to_yaw(jnp.array([[0.0, 1.0, 0.0]]), y90)), [[1, 0, 0]], atol=1e-6)
    np.testing.assert_allclose(np.asarray(ob.to_yaw(jnp.array([[1.0, 0.0, 0.0]]), y90)), [[0, -1, 0]], atol=1e-6)
    np.testing.assert_allclose(np.asarray(ob.from_yaw(jnp.array([[1.0, 0.0, 0.0]]), y90)), [[0, 1, 0]], atol=1e-6)


def test_attitude_orthonormal():
    rng = np.random.default_rng(1)
    n = 64
    thrust = rng.normal(size=(n, 3)) * 3.0 + np.array([0.0, 0.0, G])
    thrust[0] = 0.0  # free fall: falls back to z up
    thrust[1] = [1e-9, 0.0, 0.0]
    thrust[2] = [5.0, 0.0, 0.0]  # horizontal along the heading of yaw 0
    thrust[3] = [0.0, 0.0, -G]  # upside down
    yaw = rng.uniform(-np.pi, np.pi, n)
    yaw[2] = 0.0
    r = np.asarray(ob.attitude(jnp.asarray(thrust, jnp.float32), jnp.asarray(yaw, jnp.float32)))
    assert np.isfinite(r).all()
    np.testing.assert_allclose(np.swapaxes(r, -1, -2) @ r, np.broadcast_to(np.eye(3), r.shape), atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-5)
    # z_b is the thrust direction; x_b lies in the plane of the heading and z_b, on the heading's side.
    ok = np.linalg.norm(thrust, axis=-1) > 1e-3
    np.testing.assert_allclose(r[ok, :, 2], thrust[ok] / np.linalg.norm(thrust[ok], axis=-1, keepdims=True),
                               atol=1e-5)
    np.testing.assert_allclose(r[0], np.asarray(ob.yaw_rotation(jnp.asarray(yaw[:1], jnp.float32)))[0], atol=1e-6)
    heading = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(n)], -1)
    gen = np.ones(n, bool)
    gen[:4] = False
    coplanar = np.linalg.det(np.stack([r[gen, :, 0], heading[gen], r[gen, :, 2]], -1))
    np.testing.assert_allclose(coplanar, 0, atol=1e-5)
    assert (np.sum(r[gen, :, 0] * heading[gen], -1) > 0).all()


def test_hover_attitude_is_yaw_rotation():
    yaw = jnp.array([0.0, 0.7, -2.5, np.pi])
    thrust = jnp.tile(jnp.array([0.0, 0.0, G]), (4, 1))
    np.testing.assert_allclose(np.asarray(ob.attitude(thrust, yaw)), np.asarray(ob.yaw_rotation(yaw)), atol=1e-6)


def test_attitude_gradient_finite_at_zero_thrust():
    def f(t):
        return jnp.sum(ob.attitude(t, jnp.zeros(2)) * jnp.arange(9.0).reshape(3, 3))
    g = jax.grad(f)(jnp.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]))
    assert np.isfinite(np.asarray(g)).all()


def test_goal_command():
    pos = jnp.array([[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [2.0, 0.0, 0.0]])
    goal = jnp.array([[10.0, 0.0, 1.0], [1.0, 1.5, 1.0], [2.0, 0.0, 0.0]])
    v_max = jnp.array([2.0, 2.0, 2.0])
    cmd = np.asarray(ob.goal_command_w(pos, goal, v_max))
    np.testing.assert_allclose(cmd, [[2.0, 0, 0], [0, 0.5, 0], [0, 0, 0]], atol=1e-6)
    np.testing.assert_allclose(np.asarray(ob.goal_command_w(pos, goal, 1.0))[0], [1.0, 0, 0], atol=1e-6)
    g = jax.grad(lambda p: jnp.sum(ob.goal_command_w(p, goal, v_max)))(pos)
    assert np.isfinite(np.asarray(g)).all()


def test_state_vector_hand_made():
    yaw = jnp.array([np.pi / 2, 0.0])
    vel_w = jnp.array([[0.0, 2.0, 0.5], [1.0, 0.0, 0.0]])
    cmd_w = jnp.array([[-1.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    # Drone 0 tilts toward its heading (world +y) to accelerate forward; drone 1 hovers.
    thrust = jnp.array([[0.0, 3.0, G], [0.0, 0.0, G]])
    r_wb = ob.attitude(thrust, yaw)
    s = np.asarray(ob.state_vector(vel_w, cmd_w, r_wb, yaw, jnp.array([0.3, 0.5])))
    assert s.shape == (2, ob.STATE_DIM)
    np.testing.assert_allclose(s[0, 0:3], [2.0, 0.0, 0.5], atol=1e-6)
    np.testing.assert_allclose(s[0, 3:6], [0.0, 1.0, 0.0], atol=1e-6)
    tilt = np.array([3.0, 0.0, G]) / np.hypot(3.0, G)  # forward pitch shows as +x of R e_z in the yaw frame
    np.testing.assert_allclose(s[0, 6:9], tilt, atol=1e-6)
    np.testing.assert_allclose(s[0, 9], 0.3, atol=1e-7)
    np.testing.assert_allclose(s[1], [1, 0, 0, 0, 3, 0, 0, 0, 1, 0.5], atol=1e-6)
    s_scalar = ob.state_vector(vel_w, cmd_w, r_wb, yaw, 0.25)
    np.testing.assert_allclose(np.asarray(s_scalar[:, 9]), 0.25)
    batched = jax.jit(jax.vmap(ob.state_vector, in_axes=(0, 0, 0, 0, None)))(
        jnp.stack([vel_w] * 3), jnp.stack([cmd_w] * 3), jnp.stack([r_wb] * 3), jnp.stack([yaw] * 3), 0.3)
    assert batched.shape == (3, 2, ob.STATE_DIM)
