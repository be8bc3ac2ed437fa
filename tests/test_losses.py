"""The six loss terms of Eq. (loss) and the Table-I diagnostics (panodp_mjx/learn/losses.py), on hand-made inputs."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from panodp_mjx.learn import losses as L
from panodp_mjx.errors import ConfigError


def _loss_inputs(t=6, b=2, **kw):
    z3, z = jnp.zeros((t, b, 3)), jnp.zeros((t, b))
    base = dict(vel_w=z3, vel_des_w=z3, vel_yaw=z3, vel_est_yaw=z3, accel_w=z3, dist_drone=z + 5.0,
                v_app_drone=z, dist_obj=z + 5.0, v_app_obj=z, active=jnp.ones((b,), bool))
    base.update(kw)
    return L.LossInputs(**base)


def test_smooth_l1_and_running_average():
    np.testing.assert_allclose(L.smooth_l1(jnp.array([0.0, 0.5, 2.0, -3.0])), [0.0, 0.125, 1.5, 2.5])
    np.testing.assert_allclose(L.smooth_l1(jnp.array(0.5), beta=2.0), 0.0625)
    x = jax.random.normal(jax.random.PRNGKey(0), (40, 2, 3))
    ref = np.stack([np.asarray(x)[max(0, k - 29):k + 1].mean(0) for k in range(40)])
    np.testing.assert_allclose(L.running_average(x, 30), ref, rtol=1e-5, atol=1e-5)


def test_velocity_term():
    cfg = L.LossConfig()
    v = jax.random.normal(jax.random.PRNGKey(1), (35, 2, 3))
    inp = _loss_inputs(t=35, vel_w=v, vel_des_w=L.running_average(v, 30))
    assert float(L.term_v(inp, cfg)) == pytest.approx(0.0, abs=1e-6)
    g = jax.grad(lambda vv: L.term_v(inp.replace(vel_w=vv), cfg))(jnp.zeros_like(v))
    assert bool(jnp.all(jnp.isfinite(g)))
    # constant velocity error (3, 4, 0) -> |err| = 5 -> smooth-L1 = 4.5; error 0.6 along x -> 0.18
    const = jnp.broadcast_to(jnp.array([3.0, 4.0, 0.0]), (35, 2, 3))
    assert float(L.term_v(_loss_inputs(t=35, vel_w=const), cfg)) == pytest.approx(4.5)
    small = jnp.broadcast_to(jnp.array([0.6, 0.0, 0.0]), (35, 2, 3))
    assert float(L.term_v(_loss_inputs(t=35, vel_w=small), cfg)) == pytest.approx(0.18)


def test_other_terms_and_total():
    cfg, dt = L.LossConfig(), 1.0 / 15.0
    t, b = 5, 2
    acc = jnp.broadcast_to(jnp.array([1.0, 2.0, 2.0]), (t, b, 3))
    inp = _loss_inputs(t=t, b=b, accel_w=acc, vel_yaw=jnp.ones((t, b, 3)),
                       dist_drone=jnp.zeros((t, b)), v_app_drone=jnp.full((t, b), 2.0),
                       dist_obj=jnp.full((t, b), 0.5), v_app_obj=jnp.full((t, b), 4.0))
    total, terms = L.total_loss(inp, cfg, dt)
    assert set(terms) == set(L.TERMS)
    assert float(terms["jrk"]) == 0.0  # constant acceleration
    assert float(terms["acc"]) == pytest.approx(9.0)
    assert float(terms["v_hat"]) == pytest.approx(1.0)
    assert float(terms["col"]) == pytest.approx(2.0 * np.log(2.0), rel=1e-6)
    assert float(terms["obj"]) == pytest.approx(4.0 * 0.25)
    expect = sum(cfg.weights()[k] * float(terms[k]) for k in L.TERMS)
    assert float(total) == pytest.approx(expect, rel=1e-6)
    # jerk of a ramp: (a_t - a_{t-1}) / dt = 1.5 along x -> |.|^2 = 2.25, also with a previous command
    ramp = jnp.arange(t, dtype=jnp.float32)[:, None, None] * jnp.array([0.1, 0.0, 0.0]) + jnp.zeros((t, b, 3))
    assert float(L.term_jrk(inp.replace(accel_w=ramp), 1 / 15.0)) == pytest.approx(2.25, rel=1e-5)
    prev = jnp.array([[-0.1, 0.0, 0.0]] * b)
    assert float(L.term_jrk(inp.replace(accel_w=ramp, accel_prev_w=prev), 1 / 15.0)) == pytest.approx(2.25, rel=1e-5)
    # masking: an inactive drone with a huge value does not count
    big = acc.at[:, 1].set(100.0)
    masked = inp.replace(accel_w=big, active=jnp.array([True, False]))
    assert float(L.term_acc(masked)) == pytest.approx(9.0)


def test_table_metrics():
    cfg, dt = L.LossConfig(), 0.5
    t, b = 4, 2
    vel = jnp.broadcast_to(jnp.array([3.0, 4.0, 0.0]), (t, b, 3))
    acc = jnp.zeros((t, b, 3)).at[:, :, 0].set(jnp.array([0.0, 1.0, 3.0, 6.0])[:, None])
    dist = jnp.ones((t, b)).at[2, 1].set(-0.1)  # drone 1 violates once
    inp = _loss_inputs(t=t, b=b, vel_w=vel, accel_w=acc, dist_drone=dist)
    m = L.table_metrics(inp, altitude=jnp.full((t, b), -1.0).at[:, 0].set(2.0), cfg=cfg, dt=dt)
    assert float(m["succ"]) == pytest.approx(0.5)
    assert float(m["speed"]) == pytest.approx(5.0)
    assert float(m["ar"]) == pytest.approx(2.5)
    assert float(m["jerk"]) == pytest.approx(np.mean([1, 2, 3]) / dt)
    assert float(m["snap"]) == pytest.approx(1.0 / dt ** 2)
    assert float(m["acc"]) == pytest.approx(2.5)
    assert float(m["g_aff"]) == pytest.approx(2.0)
    assert set(m) == {"succ", "ar", "col", "l_v", "l_obj", "jerk", "snap", "acc", "g_aff", "speed", "snap_dir",
                      "g_aff_ref"}


def test_loss_config_errors():
    with pytest.raises(ConfigError, match="LossConfig.avg_window"):
        L.LossConfig(avg_window=0)
    with pytest.raises(ConfigError, match="LossConfig.w_col"):
        L.LossConfig(w_col=-1.0)


# ---------------------------------------------------------------------------------------------------------------
# Table-I definitions (hand-computed trajectories; docs/TRAINING.md "Fidelity to the paper").


def test_table_snap_is_the_second_difference_of_the_thrust_axis():
    dt, g = 0.5, L.GRAVITY_MPS2
    theta = np.array([0.0, 0.1, 0.3, 0.6])  # tilt of the thrust axis in the x-z plane
    accel = jnp.asarray(np.stack([g * np.tan(theta), 0 * theta, 0 * theta], -1)[:, None], jnp.float32)
    u = np.stack([np.sin(theta), np.zeros(4), np.cos(theta)], -1)
    np.testing.assert_allclose(L.thrust_direction(accel)[:, 0], u, atol=1e-6)
    d2 = u[2:] - 2 * u[1:-1] + u[:-2]
    want = np.mean(np.sum((d2 / dt ** 2) ** 2, -1))
    m = L.table_metrics(_loss_inputs(t=4, b=1, accel_w=accel), jnp.full((4, 1), 2.0), L.LossConfig(), dt, altitude_ref=2.0)
    assert float(m["snap_dir"]) == pytest.approx(want, rel=1e-4)
    # a constant-direction thrust of changing magnitude has no snap (gravity-aligned commands)
    vert = jnp.zeros((4, 1, 3)).at[:, 0, 2].set(jnp.array([0.0, 1.0, 3.0, 6.0]))
    m = L.table_metrics(_loss_inputs(t=4, b=1, accel_w=vert), jnp.full((4, 1), 2.0), L.LossConfig(), dt)
    assert float(m["snap_dir"]) == pytest.approx(0.0, abs=1e-6)


def test_table_jerk_acc_are_the_loss_terms_and_g_aff_is_relative_to_the_reference():
    dt = 0.5
    acc = jnp.zeros((4, 2, 3)).at[:, :, 0].set(jnp.array([0.0, 1.0, 3.0, 6.0])[:, None])
    inp = _loss_inputs(t=4, b=2, accel_w=acc)
    terms = L.loss_terms(inp, L.LossConfig(), dt)
    assert float(terms["jrk"]) == pytest.approx(np.mean(np.square([1, 2, 3])) / dt ** 2)  # Table-I Jerk
    assert float(terms["acc"]) == pytest.approx(np.mean(np.square([0, 1, 3, 6])))  # Table-I Acc.
    alt = jnp.array([[2.0, 1.0], [2.5, 1.5], [3.0, 2.0], [1.0, 2.4]])
    m = L.table_metrics(inp, alt, L.LossConfig(), dt, altitude_ref=2.0)
    assert float(m["g_aff_ref"]) == pytest.approx((0.25 + 1.0 + 0.16) / 8)  # relu(z - 2)^2 over 8 steps
    assert float(m["g_aff"]) == pytest.approx(float(jnp.mean(alt ** 2)))  # the old height-above-floor value
