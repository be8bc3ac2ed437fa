"""Stitching operator S, camera failure and preprocessing (panorama.py) against analytic scenes."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from panodp_mjx.sim import cameras, panorama
from panodp_mjx.config import PanoramaConfig, SensorConfig, forward_sensor, replace

SENSOR = SensorConfig()
PANO = PanoramaConfig()


@pytest.fixture(scope="module")
def st():
    return panorama.Stitcher.create(SENSOR, PANO)


@pytest.fixture(scope="module")
def rp():
    return panorama.reprojection(SENSOR, PANO)


def _render(depth_of_dir):
    """Camera images (C, H0, W0) and analytic panorama (H, W) of a scene given as depth(unit body direction)."""
    return (depth_of_dir(cameras.camera_dirs_b(SENSOR).astype(np.float64)),
            depth_of_dir(panorama.pano_dirs_b(PANO).astype(np.float64)))


def _cylinder(radius):
    return lambda d: radius / np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)


def _plane_x(x0, d_max):
    def depth(d):
        with np.errstate(divide="ignore"):
            t = np.where(d[..., 0] > 1e-9, x0 / np.maximum(d[..., 0], 1e-9), np.inf)
        return np.minimum(t, d_max)
    return depth


def _smooth(d):
    return 6.0 + 2.0 * d[..., 0] + 1.5 * d[..., 1] + 0.5 * d[..., 2] + 0.7 * d[..., 0] * d[..., 1]


def test_blend_weights(rp, st):
    blend, valid = rp["blend"], rp["valid"]
    assert blend.shape == (SENSOR.n_cams, PANO.height, PANO.width)
    assert (blend.sum(axis=0) > 0).all(), "every panorama pixel needs a camera with positive weight"
    theta, _ = panorama.pano_angles(PANO)
    alpha = math.radians(SENSOR.fov_deg)
    cols_per_cam = PANO.width // SENSOR.n_cams
    for k, phi_k in enumerate(panorama.cam_azimuths(SENSOR)):
        rel = panorama.wrap_angle(theta - phi_k)
        outside = np.abs(rel) >= alpha / 2
        assert (blend[k][:, outside] == 0).all()
        expected = np.broadcast_to(np.cos(np.pi * rel / alpha) ** 2, blend[k].shape)
        np.testing.assert_allclose(blend[k][valid[k]], expected[valid[k]], atol=1e-12)
        # Columns u and (2 c_k - 1 - u) mirror each other about the camera centre (phi_k on a column boundary).
        c_k = int(round(phi_k / (2 * np.pi) * PANO.width))
        mirror = (2 * c_k - 1 - np.arange(PANO.width)) % PANO.width
        np.testing.assert_allclose(blend[k], blend[k][:, mirror], atol=1e-12)
        assert c_k % cols_per_cam == 0
    # Every camera is valid over all rows of its own quarter (up to the 45-degree overlap midpoint); only the top
    # and bottom corners beyond it leave the image vertically (c_y outside [0, H0]).
    for k, phi_k in enumerate(panorama.cam_azimuths(SENSOR)):
        rel = np.abs(panorama.wrap_angle(theta - phi_k))
        assert valid[k][:, rel <= np.pi / SENSOR.n_cams].all()
        assert not valid[k][:, rel >= alpha / 2].any()
    w = np.asarray(st.weight)
    assert (w >= 0).all()
    np.testing.assert_allclose(w.sum(-1), 1.0, atol=1e-5)
    assert st.index.shape == (PANO.height, PANO.width, 8), "at most two cameras overlap -> 2 slots x 4 corners"


def test_camera_azimuth_convention():
    # Camera at body yaw +90 deg (left) is at clockwise azimuth 270 deg; yaw 270 (right) at 90 deg.
    np.testing.assert_allclose(np.degrees(panorama.cam_azimuths(SENSOR)), [0.0, 270.0, 180.0, 90.0])
    d = panorama.pano_dirs_b(PANO)
    u_right = PANO.width // 4  # theta ~ 90 deg clockwise = body -y
    assert d[PANO.height // 2, u_right, 1] < -0.99
    assert d[0, 0, 2] > 0 and d[-1, 0, 2] < 0, "top rows look up, bottom rows down"


def test_pano_pixel_direction_matches_dominant_camera_ray(rp):
    """The direction of every panorama pixel is the ray of its dominant camera at (c_x, c_y)."""
    pano_d = panorama.pano_dirs_b(PANO).astype(np.float64)
    k_dom = np.argmax(rp["blend"], axis=0)  # (H, W)
    cx = np.take_along_axis(rp["cx"], k_dom[None], 0)[0]
    cy = np.take_along_axis(rp["cy"], k_dom[None], 0)[0]
    f = SENSOR.focal_px
    ray_cam = np.stack([(cx - SENSOR.width / 2) / f, (cy - SENSOR.height / 2) / f, np.ones_like(cx)], -1)
    ray_cam /= np.linalg.norm(ray_cam, axis=-1, keepdims=True)
    rot = np.stack([cameras.cam_to_body(y) for y in SENSOR.cam_yaws_deg])[k_dom]  # (H, W, 3, 3)
    ray_b = np.einsum("hwij,hwj->hwi", rot, ray_cam)
    np.testing.assert_allclose(ray_b, pano_d, atol=1e-9)
    # Every camera (not just the dominant one) that is valid at a pixel agrees.
    for k, yaw in enumerate(SENSOR.cam_yaws_deg):
        v = rp["valid"][k]
        rc = np.stack([(rp["cx"][k] - SENSOR.width / 2) / f, (rp["cy"][k] - SENSOR.height / 2) / f,
                       np.ones(v.shape)], -1)
        rb = (rc / np.linalg.norm(rc, axis=-1, keepdims=True)) @ cameras.cam_to_body(yaw).T
        np.testing.assert_allclose(rb[v], pano_d[v], atol=1e-9)


def test_gather_convention_matches_cameras_py(st):
    """Stitching the per-pixel ray directions of cameras.py reproduces the panorama directions.

    This checks the +0.5 pixel-centre convention and the flat gather indices end to end.
    """
    dirs = cameras.camera_dirs_b(SENSOR)  # (C, H0, W0, 3)
    stitched = jnp.stack([panorama.stitch(st, jnp.asarray(dirs[..., i])) for i in range(3)], -1)
    err = np.abs(np.asarray(stitched) - panorama.pano_dirs_b(PANO)).max()
    assert err < 2e-3, err  # measured 3.4e-4; a half-pixel shift of the sample grid gives 1.9e-2


@pytest.mark.parametrize("scene", ["cylinder", "plane"])
def test_analytic_scene(st, scene):
    if scene == "cylinder":
        imgs, ref = _render(_cylinder(3.0))
        mask = np.ones(ref.shape, bool)
    else:
        imgs, ref = _render(_plane_x(5.0, SENSOR.d_max_m))
        mask = ref < 15.0  # away from the d_max clamp edge, where bilinear mixes hit and no-hit pixels
        assert mask.sum() > 0.15 * mask.size
    out = np.asarray(panorama.stitch(st, jnp.asarray(imgs, jnp.float32)))
    assert out.dtype == np.float32 and out.shape == (PANO.height, PANO.width)
    rel = np.abs(out - ref)[mask] / ref[mask]
    assert rel.max() < 0.005, rel.max()  # measured 2e-4 (cylinder), 2.5e-3 (plane); a half-pixel shift gives 1-5 %


def test_seam_continuity(st):
    imgs, ref = _render(_smooth)
    out = np.asarray(panorama.stitch(st, jnp.asarray(imgs, jnp.float32)))
    neighbour = np.abs(np.diff(out, axis=1)).max(axis=1)  # per row, over interior column pairs
    seam = np.abs(out[:, 0] - out[:, -1])
    assert (seam <= neighbour + 1e-4).all()
    ref_seam = np.abs(ref[:, 0] - ref[:, -1])
    np.testing.assert_allclose(seam, ref_seam, atol=2e-2)


def test_yaw_rotation_shifts_columns(st):
    """Yawing the drone by 2 pi k / W (CCW) moves the panorama by k columns (to the right)."""
    k = 5
    delta = 2 * np.pi * k / PANO.width
    c, s = np.cos(delta), np.sin(delta)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    world_scene = _smooth
    rotated = lambda d_b: world_scene(d_b @ rz.T)  # body dirs -> world dirs
    imgs0, ref0 = _render(world_scene)
    imgs1, ref1 = _render(rotated)
    np.testing.assert_allclose(ref1, np.roll(ref0, k, axis=1), atol=1e-9)
    out0 = np.asarray(panorama.stitch(st, jnp.asarray(imgs0, jnp.float32)))
    out1 = np.asarray(panorama.stitch(st, jnp.asarray(imgs1, jnp.float32)))
    np.testing.assert_allclose(out1, np.roll(out0, k, axis=1), atol=3e-2)


def test_camera_failure(st, rp):
    imgs, _ = _render(_cylinder(3.0))
    imgs = jnp.asarray(imgs, jnp.float32)
    base = np.asarray(panorama.stitch(st, imgs))
    blend = rp["blend"]
    for k in range(SENSOR.n_cams):
        failed = np.arange(SENSOR.n_cams) == k
        out = np.asarray(panorama.stitch(st, panorama.fail_cameras(imgs, failed, 100.0)))
        only_k = (blend[k] > 0) & (np.delete(blend, k, axis=0).sum(0) == 0)
        not_k = blend[k] == 0
        overlap = ~only_k & ~not_k
        assert only_k.sum() > 0 and overlap.sum() > 0
        np.testing.assert_allclose(out[only_k], 100.0, rtol=1e-6)
        np.testing.assert_array_equal(out[not_k], base[not_k])
        assert (out[overlap] > base[overlap]).all() and (out[overlap] < 100.0).all()
    # Per-drone failure masks broadcast over the drone axis.
    batch = jnp.stack([imgs, imgs])
    failed = jnp.array([[True, False, False, False], [False, False, False, False]])
    out = panorama.fail_cameras(batch, failed, 100.0)
    assert float(out[0, 0].min()) == 100.0 and bool(jnp.all(out[1] == imgs))


def test_stitch_batched_jit(st):
    imgs, _ = _render(_cylinder(2.0))
    batch = jnp.broadcast_to(jnp.asarray(imgs, jnp.float32), (2, 3, *imgs.shape))
    out = jax.jit(panorama.stitch)(st, batch)  # the Stitcher is a pytree: passed as an argument
    assert out.shape == (2, 3, PANO.height, PANO.width) and out.dtype == jnp.float32
    single = panorama.stitch(st, jnp.asarray(imgs, jnp.float32))
    np.testing.assert_allclose(np.asarray(out[1, 2]), np.asarray(single), rtol=1e-6)
    vm = jax.vmap(lambda d: panorama.stitch(st, d))(batch[0])
    np.testing.assert_allclose(np.asarray(vm), np.asarray(out[0]), rtol=1e-6)
    fn = jax.jit(lambda d, key: panorama.panorama_input(st, d, PANO, key, failed=jnp.array([0, 1, 0, 0], bool)))
    assert fn(batch, jax.random.PRNGKey(0)).shape == (2, 3, 12, 64)


def _numpy_stitch(st, depth):
    """The stitching operator written out: pano[..., v, u] = sum_k w[v, u, k] * depth_flat[..., idx[v, u, k]]
    (bilinear) or, for "min", the blend of each camera's nearest positive-weight corner."""
    flat = np.asarray(depth, np.float64).reshape(*depth.shape[:-3], -1)
    idx, w = np.asarray(st.index), np.asarray(st.weight, np.float64)
    samples = flat[..., idx]  # (..., H, W, K)
    if not st.nearest:
        return (samples * w).sum(-1)
    c = samples.reshape(*samples.shape[:-1], -1, 4)
    w4 = w.reshape(*w.shape[:-1], -1, 4)
    near = np.where(w4 > 0, c, np.inf).min(-1)
    sw = w4.sum(-1)
    return (np.where(sw > 0, near, 0.0) * sw).sum(-1)


@pytest.mark.parametrize("mode", ["bilinear", "min"])
def test_policy_input_equals_stitch_then_preprocess(mode):
    """panorama_input (pixel axes leading, the training path) = preprocess(stitch(.)) with the same noise, for
    batched, jitted and vmapped calls; stitch itself equals the operator written out in numpy."""
    s = panorama.Stitcher.create(SENSOR, replace(PANO, stitch=mode))
    depth = jax.random.uniform(jax.random.PRNGKey(5), (2, 3, 4, SENSOR.height, SENSOR.width), minval=0.2,
                               maxval=30.0)
    np.testing.assert_allclose(np.asarray(panorama.stitch(s, depth)), _numpy_stitch(s, np.asarray(depth)),
                               rtol=1e-5, atol=1e-5)
    failed = jnp.array([0, 0, 1, 0], bool)
    key = jax.random.PRNGKey(9)
    ref = panorama.preprocess(panorama.stitch(s, panorama.fail_cameras(depth, failed)), PANO, key)
    got = jax.jit(lambda d, k: panorama.panorama_input(s, d, PANO, k, failed=failed))(depth, key)
    assert got.shape == ref.shape == (2, 3, 12, 64)
    np.testing.assert_allclose(np.asarray(got), np.asarray(ref), rtol=1e-6, atol=1e-6)
    vm = jax.vmap(lambda d: panorama.panorama_input(s, d, PANO))(depth)  # no noise: = preprocess without rng
    np.testing.assert_allclose(np.asarray(vm), np.asarray(panorama.preprocess(panorama.stitch(s, depth), PANO)),
                               rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="stitcher expects"):
        panorama.panorama_input(s, depth[..., :-1], PANO)


def test_uncovered_cameras_rejected():
    with pytest.raises(ValueError, match="uncovered"):
        panorama.Stitcher.create(forward_sensor(), PANO)


def test_preprocess_clamp_and_psi():
    cfg = PANO
    d = jnp.array([[0.1, 0.3, 1.0, 3.0], [5.0, 24.0, 50.0, 100.0]], jnp.float32)
    out = panorama.preprocess(d, replace(cfg, pool=(1, 1), height=2, width=4))
    ref = cfg.beta / np.clip(np.asarray(d), cfg.d_min_m, cfg.d_max_m) - cfg.gamma
    np.testing.assert_allclose(np.asarray(out), ref, rtol=1e-6)
    assert out.dtype == jnp.float32
    np.testing.assert_allclose(float(out[0, 0]), 3.0 / 0.3 - 0.6, rtol=1e-6)
    np.testing.assert_allclose(float(out[1, 3]), 3.0 / 24.0 - 0.6, rtol=1e-6)


def test_preprocess_pool_picks_nearest():
    rng = np.random.default_rng(0)
    d = rng.uniform(0.1, 40.0, (3, PANO.height, PANO.width)).astype(np.float32)
    out = np.asarray(panorama.preprocess(jnp.asarray(d), PANO))
    p0, p1 = PANO.pool
    assert out.shape == (3, PANO.height // p0, PANO.width // p1)
    nearest = d.reshape(3, PANO.height // p0, p0, PANO.width // p1, p1).min(axis=(2, 4))
    ref = PANO.beta / np.clip(nearest, PANO.d_min_m, PANO.d_max_m) - PANO.gamma
    np.testing.assert_allclose(out, ref, rtol=1e-5)


def test_preprocess_noise_only_with_rng():
    d = jnp.full((PANO.height, PANO.width), 5.0)
    a, b = panorama.preprocess(d, PANO), panorama.preprocess(d, PANO)
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_allclose(np.asarray(a), PANO.beta / 5.0 - PANO.gamma, rtol=1e-6)
    n1 = panorama.preprocess(d, PANO, jax.random.PRNGKey(1))
    n2 = panorama.preprocess(d, PANO, jax.random.PRNGKey(2))
    assert not np.allclose(np.asarray(n1), np.asarray(a)) and not np.allclose(np.asarray(n1), np.asarray(n2))
    unpooled = replace(PANO, pool=(1, 1))
    eps = np.asarray(panorama.preprocess(d, unpooled, jax.random.PRNGKey(3))) - (PANO.beta / 5.0 - PANO.gamma)
    assert abs(eps.std() - PANO.noise_std) < 0.1 * PANO.noise_std and abs(eps.mean()) < 0.1 * PANO.noise_std


def test_thin_near_feature_survives_pool():
    # A 3 cm pole at 1.2 m subtends 0.025 rad ~ one panorama column (2 pi / 256 = 0.0245 rad).
    col_rad = 2 * np.pi / PANO.width
    dist = 0.03 / col_rad
    d = np.full((PANO.height, PANO.width), 10.0, np.float32)
    u = 37
    d[8:40, u] = dist
    out = np.asarray(panorama.preprocess(jnp.asarray(d), PANO))
    p0, p1 = PANO.pool
    near = PANO.beta / dist - PANO.gamma
    far = PANO.beta / 10.0 - PANO.gamma
    np.testing.assert_allclose(out[8 // p0:40 // p0, u // p1], near, rtol=1e-5)
    others = np.delete(out, u // p1, axis=1)
    np.testing.assert_allclose(others, far, rtol=1e-5)
    # Average pooling would have diluted it to a quarter of the contrast.
    assert near - far > 3.9 * ((near + 3 * far) / 4 - far)


def test_forward_input():
    sensor = forward_sensor()
    depth = jnp.full((5, 1, sensor.height, sensor.width), 8.0).at[:, 0, 20, 30].set(1.0)
    out = jax.jit(lambda x: panorama.forward_input(x, PANO))(depth)
    assert out.shape == (5, 12, 16) and out.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(out[:, 5, 7]), PANO.beta / 1.0 - PANO.gamma, rtol=1e-6)
    with pytest.raises(ValueError):
        panorama.forward_input(jnp.zeros((5, 4, 48, 64)), PANO)


def test_min_stitch_is_nearest_corner_never_farther_than_bilinear(st):
    """stitch = "min": on images that are flat per camera both modes agree exactly; on random images "min" is
    never farther than bilinear, and a thin near line on a far background keeps its range (bilinear mixes it
    with the background)."""
    st_min = panorama.Stitcher.create(SENSOR, replace(PANO, stitch="min"))
    flat = jnp.broadcast_to(jnp.asarray([3.0, 7.0, 11.0, 19.0], jnp.float32)[:, None, None],
                            (4, SENSOR.height, SENSOR.width))
    np.testing.assert_allclose(panorama.stitch(st_min, flat), panorama.stitch(st, flat), rtol=1e-6)
    rnd = jax.random.uniform(jax.random.PRNGKey(3), (4, SENSOR.height, SENSOR.width), minval=0.5, maxval=24.0)
    lo, bi = np.asarray(panorama.stitch(st_min, rnd)), np.asarray(panorama.stitch(st, rnd))
    assert (lo <= bi + 1e-4).all() and (lo < bi - 0.1).mean() > 0.5
    line = np.full((4, SENSOR.height, SENSOR.width), 24.0, np.float32)
    line[0, :, 40] = 5.0  # a one-pixel vertical stalk in the front camera, off its centre
    lo, bi = (np.asarray(panorama.stitch(s, jnp.asarray(line))) for s in (st_min, st))
    row, seen_lo, seen_bi = PANO.height // 2, lo[PANO.height // 2] < 23.9, bi[PANO.height // 2] < 23.9
    assert seen_lo.sum() >= 2 and (seen_lo == seen_bi).all()  # the same panorama columns touch the stalk...
    np.testing.assert_allclose(lo[row][seen_lo], 5.0, atol=1e-4)  # ...min reads its range in every one
    assert np.sort(bi[row][seen_bi])[1] > 12.0  # bilinear: all but the nearest column read it metres too far


def test_stitch_mode_is_validated():
    with pytest.raises(Exception, match="PanoramaConfig.stitch"):
        PanoramaConfig(stitch="nearest")
