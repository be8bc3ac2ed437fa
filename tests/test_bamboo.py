"""Bamboo-forest layout (seeded, valid MJCF, ray-castable), thin-stalk visibility through stitch + max-pool, and the
wind field's documented statistics (panodp_mjx/sim/bamboo.py, panodp_mjx/sim/wind.py, docs/SCENES.md)."""

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from panodp_mjx.sim import bamboo, dynamics, layouts, mjcf_io, panorama, raycast, scene, wind
from panodp_mjx.config import BambooConfig, DynamicsConfig, PanoramaConfig, SceneConfig, SensorConfig, WindConfig
from panodp_mjx.sim.world import Obstacle, build_world, info_from_model

SMALL = BambooConfig(forest_length_m=8.0, forest_width_m=8.0, stalks_per_m2=0.5, leaves_per_stalk=2)


def small_cfg(**kw):
    return SceneConfig(**{"layout": "bamboo", "n_agents": 8, "seed": 1, "bamboo": SMALL, **kw})


def obstacle_table(world):
    m = world.model
    g = world.info.obstacle_geom
    return m.geom_type[g].copy(), m.geom_pos[g].copy(), m.geom_size[g].copy(), m.geom_quat[g].copy()


# --- layout ------------------------------------------------------------------------------------------------------


def test_same_seed_same_forest_other_seed_other_forest():
    a, b, c = (obstacle_table(layouts.make_scene(small_cfg(seed=s))) for s in (1, 1, 2))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert not (a[1].shape == c[1].shape and np.allclose(a[1], c[1]))


def test_leaf_settings_never_move_stalks():
    with_leaves = layouts.make_scene(small_cfg())
    bare = layouts.make_scene(small_cfg(bamboo=BambooConfig(**{**SMALL.__dict__, "leaves_per_stalk": 0})))
    t1, p1, s1, _ = obstacle_table(with_leaves)
    t0, p0, s0, _ = obstacle_table(bare)
    caps = t1 == mujoco.mjtGeom.mjGEOM_CAPSULE
    np.testing.assert_array_equal(p1[caps], p0)
    np.testing.assert_array_equal(s1[caps], s0)
    assert np.all(t0 == mujoco.mjtGeom.mjGEOM_CAPSULE) and (~caps).sum() > 0


def test_exported_forest_is_valid_mjcf_with_raycastable_geoms_only(tmp_path):
    cfg = small_cfg(yaw_rad=0.4)
    world = layouts.make_scene(cfg)
    path = mjcf_io.write_scene(world, tmp_path / "bamboo.xml")
    model = mujoco.MjModel.from_xml_path(str(path))  # plain MuJoCo loads it
    info = info_from_model(model)
    assert info.n_drones == cfg.n_agents
    np.testing.assert_allclose(info.start_w, world.info.start_w, atol=1e-5)
    np.testing.assert_allclose(info.goal_w, world.info.goal_w, atol=1e-5)
    np.testing.assert_array_equal(info.obstacle_geom, world.info.obstacle_geom)
    sensed = [g for g in range(model.ngeom) if model.geom_group[g] in (0, 1)]
    assert set(int(model.geom_type[g]) for g in sensed) <= set(raycast.SUPPORTED_TYPES)
    raycast.SensedGeoms.from_model(model, info, SensorConfig())  # raises on an unsupported sensed geom
    types = model.geom_type[info.obstacle_geom]
    caps = info.obstacle_geom[types == mujoco.mjtGeom.mjGEOM_CAPSULE]
    lo, hi = SMALL.stalk_diameter_m
    assert np.all((2 * model.geom_size[caps, 0] >= lo - 1e-6) & (2 * model.geom_size[caps, 0] <= hi + 1e-6))
    assert len(caps) >= bamboo.stalk_count(cfg)  # >= one capsule per stalk
    # No stalk or leaf comes within clear_radius_m of a drone's proxy sphere at its start or goal (mj_geomDistance).
    data = mujoco.MjData(model)
    for where in (info.start_w, info.goal_w):
        data.qpos[info.qpos_adr.ravel()] = (where - info.start_w).ravel()
        mujoco.mj_kinematics(model, data)
        gap = min(mujoco.mj_geomDistance(model, data, int(o), int(d), 10.0, None)
                  for o in info.obstacle_geom for d in info.drone_geom)
        assert gap > SMALL.clear_radius_m - cfg.drone_radius_m - 1e-3
    mjx.put_model(model)


def test_swap_pattern_sides_goals_and_stalk_count():
    cfg = small_cfg(n_agents=9)
    start, goal = bamboo.drone_layout(cfg)
    x_edge = 0.5 * SMALL.forest_length_m + SMALL.entry_gap_m
    assert np.sum(start[:, 0] < 0) == 5 and np.sum(start[:, 0] > 0) == 4
    np.testing.assert_allclose(np.abs(start[:, 0]), x_edge)
    np.testing.assert_allclose(goal[:, 0], -start[:, 0])
    np.testing.assert_allclose(goal[:, 1:], start[:, 1:])
    expected = round(SMALL.stalks_per_m2 * SMALL.forest_length_m * bamboo.forest_width(cfg))
    assert bamboo.stalk_count(cfg) == expected
    assert bamboo.stalk_count(small_cfg(n_agents=9, density=2.0)) == round(2 * expected)


def test_circle_pattern_and_scene_dispatch():
    cfg = small_cfg(bamboo=BambooConfig(**{**SMALL.__dict__, "pattern": "circle"}), n_agents=6)
    world = layouts.make_scene(cfg)
    r = scene.ring_radius(6, cfg)
    np.testing.assert_allclose(np.linalg.norm(world.info.start_w[:, :2], axis=1), r, atol=1e-3)
    np.testing.assert_allclose(world.info.goal_w[:, :2], -world.info.start_w[:, :2], atol=1e-3)
    assert "bamboo" in layouts.SCENE_LAYOUTS


def test_make_gust_box_and_seed():
    cfg = small_cfg()
    g0, g1, g2 = bamboo.make_gust(cfg, 0), bamboo.make_gust(cfg, 0), bamboo.make_gust(cfg, 1)
    np.testing.assert_array_equal(np.asarray(g0.gust_center), np.asarray(g1.gust_center))
    assert not np.allclose(np.asarray(g0.wavevec), np.asarray(g2.wavevec))
    lo, hi = bamboo.forest_box(cfg)
    c = np.asarray(g0.gust_center)
    assert c.shape[0] == round(cfg.bamboo.wind.gust_rate_hz * cfg.bamboo.wind.horizon_s)
    assert np.all(c >= lo - 1e-5) and np.all(c <= hi + 1e-5)
    v = jax.jit(g0.velocity)(jnp.float32(3.0), jnp.asarray(bamboo.drone_layout(cfg)[0], jnp.float32))
    assert v.shape == (cfg.n_agents, 3) and bool(jnp.all(jnp.isfinite(v)))


# --- thin stalks through stitching and the max-pool ---------------------------------------------------------------

SENSOR, PANO = SensorConfig(), PanoramaConfig()
STALK_R = 0.015  # 3 cm stalk
EYE_Z = 2.0


def _stalk_sensor(dist_m):
    """jitted az (rad) -> (camera depth (C,H0,W0), stitched (H,W), pooled psi (h,w)) for one vertical 3 cm stalk
    at horizontal distance dist_m and azimuth az (CCW from the drone's forward +x), no floor."""
    w = build_world(np.array([[0.0, 0.0, EYE_Z]]), np.array([[10.0, 0.0, EYE_Z]]),
                    [Obstacle("capsule", (dist_m, 0.0, EYE_Z), (STALK_R, 3.0))], floor=False)
    mx = mjx.put_model(w.model)
    d0 = dynamics.init_data(mx, w.info, DynamicsConfig())
    geoms = raycast.SensedGeoms.from_model(w.model, w.info, SENSOR)
    stitcher = panorama.Stitcher.create(SENSOR, PANO)
    g = int(w.info.obstacle_geom[0])

    @jax.jit
    def sense(az):
        pos = jnp.stack([dist_m * jnp.cos(az), dist_m * jnp.sin(az), EYE_Z])
        d = d0.replace(geom_xpos=d0.geom_xpos.at[g].set(pos))
        depth = raycast.sense_depth(geoms, mx, d, jnp.array([[0.0, 0.0, EYE_Z]]), jnp.eye(3)[None], SENSOR)[0]
        pano = panorama.stitch(stitcher, depth)
        return depth, pano, panorama.preprocess(pano, PANO)

    return sense


def _psi_depth(psi):
    return PANO.beta / (np.asarray(psi) + PANO.gamma)


def test_thin_stalk_on_a_camera_ray_survives_the_max_pool():
    """A 3 cm stalk at 5 m on the ray of a pixel centre is in the camera image, the stitched panorama and the
    pooled policy input; the pool keeps the stitched panorama's nearest reading of its window exactly."""
    c = 40  # a pixel column right of the front camera's centre: image x right = clockwise = negative azimuth
    az = -math.atan((c + 0.5 - SENSOR.width / 2) / SENSOR.focal_px)
    depth, pano, pooled = (np.asarray(x) for x in _stalk_sensor(5.0)(jnp.float32(az)))
    assert abs(depth[0, SENSOR.height // 2, c] - (5.0 - STALK_R)) < 0.02
    seen = pano < SENSOR.d_max_m - 1e-3
    assert seen.any()
    read = _psi_depth(pooled.max())
    assert read < 12.0, f"pooled panorama reads the stalk at {read:.1f} m"
    ph, pw = PANO.pool
    window = pano.reshape(pano.shape[0] // ph, ph, pano.shape[1] // pw, pw).min(axis=(1, 3))
    np.testing.assert_allclose(_psi_depth(pooled), np.clip(window, PANO.d_min_m, PANO.d_max_m), rtol=1e-4)


def test_thin_stalk_visibility_is_limited_by_camera_sampling_not_by_pooling():
    """Sweeping a 3 cm stalk over one camera sector: the pooled input shows it exactly where the stitched panorama
    does (pooling loses nothing), and that is where a camera ray hits it: ~ stalk width / pixel pitch at 5 m
    (about 20 %), every azimuth at 0.7 m. Thin far structures alias (docs/SCENES.md)."""
    az = np.radians(np.linspace(0.0, 90.0, 241)).astype(np.float32)
    frac = {}
    for dist in (0.7, 5.0):
        sense = _stalk_sensor(dist)
        hit_cam, hit_pano, hit_pool = [], [], []
        for a in az:
            depth, pano, pooled = sense(jnp.float32(a))
            hit_cam.append(float(depth.min()) < SENSOR.d_max_m - 1e-3)
            hit_pano.append(float(pano.min()) < SENSOR.d_max_m - 1e-3)
            hit_pool.append(_psi_depth(float(pooled.max())) < SENSOR.d_max_m - 1e-3)
        np.testing.assert_array_equal(hit_pool, hit_pano)
        assert np.mean(hit_pano) <= np.mean(hit_cam) + 1e-9
        frac[dist] = np.mean(hit_pool)
    assert frac[0.7] == 1.0
    pitch = 1.0 / SENSOR.focal_px  # rad per pixel at the image centre (largest pitch)
    assert 0.5 * (2 * STALK_R / 5.0) / pitch < frac[5.0] < 0.4


# --- wind statistics ------------------------------------------------------------------------------------------------

WIND = WindConfig(gust_rate_hz=0.0)


def _samples(cfg, seeds, n, rng, box=20.0, horizon=100.0):
    out = []
    for s in seeds:
        f = wind.make_field(cfg, s)
        p = rng.uniform(-box, box, (n, 3)).astype(np.float32)
        t = rng.uniform(0.0, horizon, n).astype(np.float32)
        out.append(np.asarray(f.turbulence(jnp.asarray(t), jnp.asarray(p))))
    return np.concatenate(out)


def test_wind_mean_and_std_over_realisations():
    v = _samples(WIND, range(120), 64, np.random.default_rng(0))
    np.testing.assert_allclose(v.mean(0), WIND.mean_mps, atol=0.08)
    np.testing.assert_allclose(v.std(0), WIND.std_mps, rtol=0.06)
    c = np.corrcoef(v.T)
    assert np.all(np.abs(c[np.triu_indices(3, 1)]) < 0.06)  # components uncorrelated


def test_wind_single_realisation_is_ergodic():
    v = _samples(WIND, [7], 20000, np.random.default_rng(1), box=300.0, horizon=2000.0)
    np.testing.assert_allclose(v.mean(0), WIND.mean_mps, atol=0.05)
    np.testing.assert_allclose(v.std(0), WIND.std_mps, rtol=0.08)


@pytest.mark.parametrize("kind", ["space", "time"])
def test_wind_correlation_matches_and_decays(kind):
    rng = np.random.default_rng(2)
    scale = WIND.corr_length_m if kind == "space" else WIND.corr_time_s
    lags = np.array([0.0, 1.0, 2.0, 3.0]) * scale
    mean, std = np.asarray(WIND.mean_mps), np.asarray(WIND.std_mps)
    est = []
    for lag in lags:
        acc = []
        for s in range(60):
            f = wind.make_field(WIND, 100 + s)
            p = rng.uniform(-30, 30, (64, 3)).astype(np.float32)
            t = rng.uniform(0, 50, 64).astype(np.float32)
            if kind == "space":
                u = rng.normal(size=(64, 3))
                p2, t2 = p + lag * u / np.linalg.norm(u, axis=1, keepdims=True), t
            else:
                p2, t2 = p, t + lag
            a = (np.asarray(f.turbulence(jnp.asarray(t), jnp.asarray(p))) - mean) / std
            b = (np.asarray(f.turbulence(jnp.asarray(t2, jnp.float32), jnp.asarray(p2, jnp.float32))) - mean) / std
            acc.append(np.mean(a * b, axis=0))
        est.append(np.mean(acc))
    r, s = (lags, 0.0) if kind == "space" else (0.0, lags)
    np.testing.assert_allclose(est, wind.correlation(r, s, WIND), atol=0.07)
    assert est[0] > est[1] > est[2] and abs(est[3]) < 0.1


def test_gust_profile_and_advection():
    cfg = WindConfig(std_mps=(0.0, 0.0, 0.0), mean_mps=(1.0, 0.0, 0.0), gust_rate_hz=1.0, horizon_s=1.0,
                     gust_amplitude_mps=(2.0, 2.0), gust_duration_s=2.0, gust_radius_m=4.0)
    f = wind.make_field(cfg, 3, (0, 0, 0), (1, 1, 1))
    t0, c = float(f.gust_t0[0]), np.asarray(f.gust_center[0])
    mean = np.asarray(cfg.mean_mps)

    def gust(t, p):
        return np.asarray(f.gusts(jnp.float32(t), jnp.asarray(np.asarray(p, np.float32)[None])))[0]

    np.testing.assert_allclose(gust(t0 - 0.1, c), 0.0, atol=1e-6)  # before onset
    np.testing.assert_allclose(gust(t0 + 2.1, c), 0.0, atol=1e-6)  # after T
    peak = gust(t0 + 1.0, c + mean * 1.0)  # centre carried by the mean wind, half-way through T
    assert abs(np.linalg.norm(peak) - 2.0) < 1e-3 and abs(peak[2]) < 1e-6
    off = gust(t0 + 1.0, c + mean + np.array([0.0, 4.0, 0.0]))  # one gust radius aside
    np.testing.assert_allclose(np.linalg.norm(off), 2.0 * math.exp(-0.5), rtol=1e-3)
    total = np.asarray(f.velocity(jnp.float32(t0 + 1.0), jnp.asarray((c + mean)[None], jnp.float32)))[0]
    np.testing.assert_allclose(total, mean + peak, atol=1e-5)
