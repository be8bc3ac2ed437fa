"""The qpos-table cache of mjx_trace: the same traced program, each table computed once per model."""

import jax
from mujoco import mjx
from mujoco.mjx._src import scan

import panodp_mjx.sim.dynamics  # noqa: F401  (installs the cache)
from panodp_mjx.sim import mjx_trace, scene
from panodp_mjx.config import SceneConfig


def test_cache_is_installed_and_keeps_the_traced_program():
    assert mjx_trace.install() and mjx_trace.install()  # idempotent
    assert scan._q_jointid.__wrapped_by_panodp__ and scan._q_bodyid.__wrapped_by_panodp__
    w = scene.circle_swap(SceneConfig(n_agents=24, density=1.0, seed=0))
    mx = mjx.put_model(w.model)
    d = mjx.make_data(mx)
    calls = {"n": 0}
    original = scan._q_jointid.__wrapped__

    def counting(m):
        calls["n"] += 1
        return original(m)

    cached = scan._q_jointid
    try:
        scan._q_jointid = mjx_trace._cached(counting)
        with_cache = jax.jit(mjx.step).lower(mx, d).as_text()
        assert calls["n"] == 1 and w.model.nu == 3 * 24  # once per model, not once per actuator
        scan._q_jointid, scan._q_bodyid = original, scan._q_bodyid.__wrapped__
        without = jax.jit(mjx.step).lower(mx, d).as_text()
    finally:
        scan._q_jointid = cached
        mjx_trace.install()
    assert with_cache == without
    other = scene.circle_swap(SceneConfig(n_agents=8, density=1.0, seed=1))
    assert len(scan._q_jointid(mjx.put_model(other.model))) == other.model.nq  # another model: its own table
