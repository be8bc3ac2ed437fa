"""Policy network variants (shapes, parameter counts, circular equivariance, memory); the loss terms are in
test_losses.py."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from panodp_mjx.policy import network as P
from panodp_mjx.config import PanoramaConfig, from_dict, to_dict
from panodp_mjx.errors import ConfigError

B = 3


@pytest.fixture(scope="module")
def nets():
    out = {}
    for i, v in enumerate(P.VARIANTS):
        cfg = P.policy_config(v)
        out[v] = (cfg, P.init_params(cfg, jax.random.PRNGKey(i)))
    return out


def _inputs(cfg, seed=0, batch=B):
    k1, k2 = jax.random.split(jax.random.PRNGKey(seed))
    img = jax.random.uniform(k1, (batch,) + cfg.input_hw, minval=-0.5, maxval=9.4)
    state = jax.random.normal(k2, (batch, P.STATE_DIM))
    return img, state


# ---------------------------------------------------------------------------------------------------------------
# Config.


def test_default_configs():
    assert P.policy_config("panodp").input_hw == (12, 64)
    assert P.policy_config("dpd").input_hw == (12, 16)
    for v in P.VARIANTS:
        assert P.PolicyConfig(variant=v) == P.policy_config(v)
        assert P.policy_config(v).n_features == (238 if v == "concat_mlp" else 1024)
    assert P.policy_config("panodp").azimuth_stride == 8
    small = P.policy_config("panodp", pano=PanoramaConfig(height=24, width=128, pool=(2, 2)))
    assert small.input_hw == (12, 64)


def test_config_round_trip_hashable():
    for v in P.VARIANTS:
        cfg = P.policy_config(v)
        back = from_dict(P.PolicyConfig, json.loads(json.dumps(to_dict(cfg))))
        assert back == cfg and hash(back) == hash(cfg)


@pytest.mark.parametrize("kwargs, field", [
    (dict(variant="cnn"), "variant"),
    (dict(hidden=0), "hidden"),
    (dict(leaky_slope=1.5), "leaky_slope"),
    (dict(conv_channels=(32, 64)), "conv_kernels"),
    (dict(input_hw=(12, 60)), "conv_pad_w"),  # 60 columns are not divisible by the azimuth strides
    (dict(input_hw=(2, 64)), "conv_kernels"),
    (dict(conv_dtype="float16"), "conv_dtype"),
])
def test_config_errors_name_field(kwargs, field):
    with pytest.raises(ConfigError, match=f"PolicyConfig.{field}"):
        P.PolicyConfig(**kwargs)


# ---------------------------------------------------------------------------------------------------------------
# Network.


def test_param_counts(nets):
    counts = {v: P.param_count(p) for v, (_, p) in nets.items()}
    print("\nparameter counts:", counts)
    assert counts["dpd"] == 514_496  # the DPD reference network, exactly
    assert abs(counts["panodp"] - 514_000) < 2_000
    assert abs(counts["dpd"] - counts["panodp"]) / counts["panodp"] < 0.01
    assert counts["no_circular"] == counts["panodp"]
    assert abs(counts["concat_mlp"] - counts["panodp"]) / counts["panodp"] < 0.01
    assert counts["no_gru"] == counts["panodp"] - P.param_count(nets["panodp"][1]["gru"]) + 192 * 193


@pytest.mark.parametrize("variant", P.VARIANTS)
def test_shapes_and_small_init(nets, variant):
    cfg, params = nets[variant]
    img, state = _inputs(cfg)
    carry, acc, vel = P.apply(params, cfg, P.initial_carry(cfg, B), img, state)
    assert carry.shape == (B, cfg.hidden) and acc.shape == (B, 3) and vel.shape == (B, 3)
    assert carry.dtype == acc.dtype == vel.dtype == jnp.float32
    assert float(jnp.max(jnp.abs(acc))) < 0.5  # output layer initialised at scale 0.01
    # any leading batch shape
    c2, a2, _ = P.apply(params, cfg, P.initial_carry(cfg, (1, B)), img[None], state[None])
    assert c2.shape == (1, B, cfg.hidden)
    np.testing.assert_allclose(a2[0], acc, atol=1e-6)


def test_bad_input_shape_raises(nets):
    cfg, params = nets["panodp"]
    with pytest.raises(ValueError, match="image"):
        P.apply(params, cfg, P.initial_carry(cfg, B), jnp.zeros((B, 12, 16)), jnp.zeros((B, 10)))


def test_circular_equivariance(nets):
    cfg, params = nets["panodp"]
    img, _ = _inputs(cfg, seed=3)
    s = cfg.azimuth_stride
    f = P.features(params, cfg, img)
    assert f.shape == (B, 1, 8, 128)
    for k in (1, 3):
        fr = P.features(params, cfg, jnp.roll(img, k * s, axis=-1))
        np.testing.assert_allclose(fr, jnp.roll(f, k, axis=-2), rtol=1e-5, atol=1e-5)
    # zero azimuth padding breaks it (same weights, same shapes)
    zcfg = P.policy_config("no_circular")
    fz = P.features(params, zcfg, img)
    fzr = P.features(params, zcfg, jnp.roll(img, s, axis=-1))
    assert float(jnp.max(jnp.abs(fzr - jnp.roll(fz, 1, axis=-2)))) > 1e-2


def test_gru_memory_and_no_gru(nets):
    cfg, params = nets["panodp"]
    img, state = _inputs(cfg)
    c0 = P.initial_carry(cfg, B)
    c1, a1, _ = P.apply(params, cfg, c0, img, state)
    c2, a2, _ = P.apply(params, cfg, c1, img, state)
    assert float(jnp.max(jnp.abs(c1 - c0))) > 1e-3
    assert float(jnp.max(jnp.abs(a2 - a1))) > 1e-7
    ncfg, nparams = nets["no_gru"]
    rand = jax.random.normal(jax.random.PRNGKey(5), c0.shape)
    n0 = P.apply(nparams, ncfg, c0, img, state)
    n1 = P.apply(nparams, ncfg, rand, img, state)
    np.testing.assert_array_equal(n0[1], n1[1])
    np.testing.assert_array_equal(n0[2], n1[2])
    assert float(jnp.max(jnp.abs(n1[0]))) == 0.0


def test_jit_grad_through_steps(nets):
    cfg, params = nets["panodp"]
    t = 3
    k1, k2 = jax.random.split(jax.random.PRNGKey(7))
    imgs = jax.random.uniform(k1, (t, B) + cfg.input_hw)
    states = jax.random.normal(k2, (t, B, P.STATE_DIM))

    @jax.jit
    def loss(p):
        def step(c, xs):
            c, a, v = P.apply(p, cfg, c, *xs)
            return c, jnp.sum(a ** 2) + jnp.sum(v ** 2)
        _, ls = jax.lax.scan(step, P.initial_carry(cfg, B), (imgs, states))
        return jnp.sum(ls)

    val, g = jax.value_and_grad(loss)(params)
    leaves = jax.tree_util.tree_leaves(g)
    assert np.isfinite(float(val)) and all(bool(jnp.all(jnp.isfinite(x))) for x in leaves)
    assert float(jnp.abs(g["encoder"]["conv0"]["kernel"]).sum()) > 0
    assert float(jnp.abs(g["gru"]["hr"]["kernel"]).sum()) > 0  # carry path reached


@pytest.mark.parametrize("variant", ["panodp", "dpd"])
def test_bfloat16_convolutions(nets, variant):
    """conv_dtype="bfloat16": same weights (float32), float32 outputs, close to float32 convolutions but not equal
    (the operands really are rounded), gradients reach the kernels in float32."""
    cfg, params = nets[variant]
    low = P.PolicyConfig(**{**to_dict(cfg), "conv_dtype": "bfloat16"})
    assert low.network_fields() == cfg.network_fields()
    img, state = _inputs(cfg, seed=3)
    f32 = P.features(params, cfg, img)
    f16 = P.features(params, low, img)
    assert f16.dtype == jnp.float32 and f16.shape == f32.shape
    err = float(jnp.max(jnp.abs(f16 - f32)) / jnp.max(jnp.abs(f32)))
    assert 1e-5 < err < 2e-2, err
    c0 = P.initial_carry(cfg, B)
    _, a32, _ = P.apply(params, cfg, c0, img, state)
    _, a16, _ = P.apply(params, low, c0, img, state)
    np.testing.assert_allclose(a16, a32, rtol=0.05, atol=0.05 * float(jnp.max(jnp.abs(a32))))
    g = jax.grad(lambda p: jnp.sum(P.apply(p, low, c0, img, state)[1] ** 2))(params)
    k = g["encoder"]["conv0"]["kernel"]
    assert k.dtype == jnp.float32 and bool(jnp.all(jnp.isfinite(k))) and float(jnp.abs(k).sum()) > 0


def test_reset_carry():
    h = jnp.ones((4, 5))
    out = P.reset_carry(h, jnp.array([True, False, True, False]))
    np.testing.assert_array_equal(out, np.array([[0.0] * 5, [1.0] * 5, [0.0] * 5, [1.0] * 5]))
