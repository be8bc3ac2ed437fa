"""panodp_mjx/sim/norms.py: the shared safe norm and norm clip."""

import jax
import jax.numpy as jnp
import numpy as np

from panodp_mjx.sim.norms import clip_norm, safe_norm


def test_safe_norm_is_the_norm_with_a_zero_gradient_at_zero():
    x = jax.random.normal(jax.random.PRNGKey(0), (5, 4, 3))
    np.testing.assert_allclose(safe_norm(x), jnp.linalg.norm(x, axis=-1), rtol=1e-6)
    np.testing.assert_allclose(safe_norm(x, axis=0), jnp.linalg.norm(x, axis=0), rtol=1e-6)
    assert float(safe_norm(jnp.zeros(3))) == 0.0
    g = jax.grad(lambda v: safe_norm(v))(jnp.zeros(3))
    np.testing.assert_array_equal(np.asarray(g), 0.0)


def test_clip_norm_scales_long_rows_only_and_takes_a_limit_per_row():
    x = jnp.array([[3.0, 4.0, 0.0], [0.3, 0.4, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(clip_norm(x, 1.0), [[0.6, 0.8, 0.0], [0.3, 0.4, 0.0], [0.0, 0.0, 0.0]], rtol=1e-6)
    np.testing.assert_allclose(clip_norm(x, jnp.array([2.5, 0.25, 1.0])),
                               [[1.5, 2.0, 0.0], [0.15, 0.2, 0.0], [0.0, 0.0, 0.0]], rtol=1e-6)
    # a limit per leading index broadcasts over the rows of a (N, K, 3) array, as the planners use it
    y = jnp.ones((2, 4, 3)) * 10.0
    out = clip_norm(y, jnp.array([[1.0], [2.0]]))
    np.testing.assert_allclose(np.linalg.norm(np.asarray(out), axis=-1), [[1.0] * 4, [2.0] * 4], rtol=1e-6)
