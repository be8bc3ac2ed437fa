"""Dynamics through mjx.step: hover, thrust-lag time constant, drag terminal velocity, gradients, batching."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

from panodp_mjx.sim import dynamics
from panodp_mjx.config import DynamicsConfig
from panodp_mjx.sim.world import build_world

DYN = DynamicsConfig(randomize=False, disturbance_std_mps2=0.0)


def _world(n=2):
    start = np.stack([np.arange(n) * 3.0, np.zeros(n), np.full(n, 2.0)], axis=1)
    return build_world(start, start + np.array([10.0, 0, 0]), floor=True)


def _setup(n=2, lag=12.0, drag=0.4):
    w = _world(n)
    params = dynamics.DroneParams(lag_rate=jnp.full((n,), lag), drag=jnp.full((n,), drag), v_max=jnp.ones((n,)))
    mx = dynamics.apply_params(mjx.put_model(w.model), w.info, params)
    return w, mx, params


_STEPS = {}  # n -> one jitted control step; model, command, wind and drag are arguments (one compile per n)


def _run(w, mx, params, accel, steps, wind=None):
    n = w.info.n_drones
    wind = jnp.zeros((n, 3)) if wind is None else wind
    if n not in _STEPS:  # _world(n) is deterministic: its info is the same for every test
        info = w.info
        _STEPS[n] = jax.jit(lambda mx, d, a, wnd, drag: dynamics.control_step(mx, d, info, DYN, a, wnd,
                                                                              jnp.zeros((n, 3)), drag))
    step = _STEPS[n]
    d = dynamics.init_data(mx, w.info, DYN)
    for _ in range(steps):
        d = step(mx, d, accel, wind, params.drag)
    return d


def test_hover_holds_position():
    w, mx, p = _setup()
    d = _run(w, mx, p, jnp.zeros((2, 3)), 30)  # 2 s
    pos, vel = dynamics.pos_vel(mx, d, w.info)
    np.testing.assert_allclose(pos, w.info.start_w, atol=1e-4)
    np.testing.assert_allclose(vel, 0.0, atol=1e-4)


def test_thrust_lag_time_constant():
    k = 12.0
    w, mx, p = _setup(lag=k)
    a = jnp.array([[0.0, 0.0, 2.0], [1.0, 0.0, 0.0]])
    for steps in (1, 3, 8):
        d = _run(w, mx, p, a, steps)
        t = steps * DYN.ctrl_dt
        thrust = dynamics.thrust_w(d, w.info)
        expected = np.array(a) * (1.0 - np.exp(-k * t)) + np.array([0.0, 0.0, DYN.gravity_mps2])
        np.testing.assert_allclose(thrust, expected, rtol=1e-4, atol=1e-4)


def test_drag_terminal_velocity_and_wind():
    drag = 0.4
    w, mx, p = _setup(drag=drag)
    a = jnp.array([[1.2, 0.0, 0.0], [0.0, 0.0, 0.0]])
    wind = jnp.array([[0.0, 0.0, 0.0], [0.0, 1.5, 0.0]])
    d = _run(w, mx, p, a, 15 * 30, wind=wind)  # 30 s >> 1/drag
    _, vel = dynamics.pos_vel(mx, d, w.info)
    np.testing.assert_allclose(vel[0], [1.2 / drag, 0, 0], rtol=2e-3, atol=2e-3)
    np.testing.assert_allclose(vel[1], [0, 1.5, 0], rtol=2e-3, atol=2e-3)  # drifts with the wind


def test_accel_is_clipped():
    w, mx, p = _setup()
    big = jnp.array([[100.0, 0, 0], [0, 0, 0]])
    d = _run(w, mx, p, big, 30)
    ctrl = d.ctrl[w.info.actuator]
    np.testing.assert_allclose(np.linalg.norm(ctrl[0] - np.array([0, 0, DYN.gravity_mps2])), DYN.max_accel_mps2,
                               rtol=1e-5)


def _rollout_loss(mx, w, params, actions):
    n = w.info.n_drones

    def body(d, a):
        d = dynamics.control_step(mx, d, w.info, DYN, a, jnp.zeros((n, 3)), jnp.zeros((n, 3)), params.drag)
        pos, _ = dynamics.pos_vel(mx, d, w.info)
        return d, jnp.sum((pos - jnp.asarray(w.info.goal_w)) ** 2)

    d0 = dynamics.init_data(mx, w.info, DYN)
    _, losses = jax.lax.scan(body, d0, actions)
    return jnp.sum(losses)


def test_gradient_matches_finite_differences():
    with jax.enable_x64(True):
        w, mx, p = _setup()
        mx = jax.tree_util.tree_map(lambda x: x.astype(jnp.float64) if jnp.issubdtype(x.dtype, jnp.floating)
                                    else x, mx)
        rng = np.random.default_rng(0)
        actions = jnp.asarray(rng.normal(size=(6, 2, 3)), jnp.float64)
        # One compile: the loss of the finite differences is value_and_grad's value (its gradient unused there).
        fg = jax.jit(jax.value_and_grad(lambda a: _rollout_loss(mx, w, p, a)))
        f = lambda a: fg(a)[0]
        g = fg(actions)[1]
        assert np.all(np.isfinite(g))
        eps = 1e-5
        for idx in [(0, 0, 0), (2, 1, 2), (4, 0, 1), (5, 1, 0)]:
            e = jnp.zeros_like(actions).at[idx].set(eps)
            fd = (f(actions + e) - f(actions - e)) / (2 * eps)
            np.testing.assert_allclose(g[idx], fd, rtol=1e-4, atol=1e-6)


def test_gradient_decay_scales_cotangent():
    x = jnp.array([1.0, 2.0])
    g = jax.grad(lambda v: jnp.sum(dynamics.decay_gradient(v, 0.4) ** 2))(x)
    np.testing.assert_allclose(g, 0.4 * 2 * x)
    # decayed through a scan: gradient w.r.t. the initial value shrinks by gamma per step
    def f(v):
        def body(c, _):
            c = dynamics.decay_gradient(c, 0.5)
            return c * 1.0, None
        out, _ = jax.lax.scan(body, v, None, length=3)
        return out
    np.testing.assert_allclose(jax.grad(f)(1.0), 0.125)


def test_param_sampling_ranges_and_vmap_over_worlds():
    cfg = DynamicsConfig()
    p = dynamics.sample_params(jax.random.PRNGKey(0), cfg, 1000)
    for name, (lo, hi) in (("lag_rate", cfg.lag_rate), ("drag", cfg.drag), ("v_max", cfg.max_speed_mps)):
        v = np.asarray(getattr(p, name))
        assert v.min() >= lo and v.max() <= hi and v.std() > 0
    w = _world(2)
    base = mjx.put_model(w.model)
    keys = jax.random.split(jax.random.PRNGKey(1), 3)
    params = jax.vmap(lambda k: dynamics.sample_params(k, cfg, 2))(keys)
    mxs = jax.vmap(lambda q: dynamics.apply_params(base, w.info, q))(params)
    assert mxs.dof_damping.shape == (3, base.dof_damping.shape[0])
    d0 = jax.vmap(lambda m: dynamics.init_data(m, w.info, DYN))(mxs)
    a = jnp.tile(jnp.array([[1.0, 0, 0]]), (3, 2, 1))
    step = jax.vmap(lambda m, d, aa, q: dynamics.control_step(m, d, w.info, DYN, aa, jnp.zeros((2, 3)),
                                                            jnp.zeros((2, 3)), q.drag))
    d1 = jax.jit(step)(mxs, d0, a, params)
    thrust = jax.vmap(lambda d: dynamics.thrust_w(d, w.info))(d1)
    # different lag rates per world and drone give different lagged thrust
    assert np.unique(np.round(np.asarray(thrust[:, :, 0]), 6)).size == 6


@pytest.mark.slow  # four physics variants compiled: end to end
def test_jacobian_and_implicit_damping_options():
    """dyn.jacobian picks MJX's mass-matrix layout (sparse flies the same trajectory as dense); implicit_damping
    false integrates the drag explicitly (mjDSBL_EULERDAMP): a slightly different path, the same terminal
    velocity; unroll_substeps flies the scan's trajectory; an unknown layout is refused by name."""
    import mujoco
    start = np.array([[0.0, 0.0, 2.0], [3.0, 0.0, 2.0]])
    a = jnp.array([[1.2, 0.0, 0.5], [0.0, -0.8, 0.0]])
    drag = 0.4
    out = {}
    for key, kw in {"dense": {"jacobian": "dense"}, "sparse": {"jacobian": "sparse"},
                    "explicit": {"jacobian": "dense", "implicit_damping": False},
                    "unrolled": {"jacobian": "sparse", "unroll_substeps": True}}.items():
        dyn = DynamicsConfig(randomize=False, disturbance_std_mps2=0.0, **kw)
        w = build_world(start, start + 10.0, dyn=dyn)
        want = {"dense": mujoco.mjtJacobian.mjJAC_DENSE, "sparse": mujoco.mjtJacobian.mjJAC_SPARSE}[kw["jacobian"]]
        assert w.model.opt.jacobian == want
        assert bool(w.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP) == (key == "explicit")
        p = dynamics.DroneParams(lag_rate=jnp.full((2,), 12.0), drag=jnp.full((2,), drag), v_max=jnp.ones((2,)))
        mx = dynamics.apply_params(mjx.put_model(w.model), w.info, p)
        info = w.info

        @jax.jit
        def fly(d):
            def body(d, _):
                d = dynamics.control_step(mx, d, info, dyn, a, jnp.zeros((2, 3)), jnp.zeros((2, 3)), p.drag)
                return d, dynamics.pos_vel(mx, d, info)[0]
            return jax.lax.scan(body, d, None, length=15 * 25)  # 25 s >> 1 / drag

        d, path = fly(dynamics.init_data(mx, info, dyn))
        out[key] = (np.asarray(path), np.asarray(dynamics.pos_vel(mx, d, info)[1]))
    np.testing.assert_allclose(out["sparse"][0], out["dense"][0], atol=1e-4)
    np.testing.assert_allclose(out["unrolled"][0], out["sparse"][0], atol=1e-5)
    gap = np.abs(out["explicit"][0] - out["dense"][0]).max()
    assert 1e-4 < gap < 0.05, gap
    for key in out:
        np.testing.assert_allclose(out[key][1], np.asarray(a) / drag, rtol=5e-3, atol=5e-3)
    with pytest.raises(Exception, match="DynamicsConfig.jacobian"):
        DynamicsConfig(jacobian="banded")
    with pytest.raises(Exception, match="DynamicsConfig.unroll_substeps"):
        DynamicsConfig(unroll_substeps="yes")
